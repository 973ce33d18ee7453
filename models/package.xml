<?xml version="1.0"?>
<package format="2">
  <name>hoap_drake</name>
  <version>0.1.0</version>
  <description>Models of hoap_drake: the Fujitsu HOAP-3 humanoid and its world, authored from the manual.</description>
  <maintainer email="hoap-drake@example.org">hoap_drake</maintainer>
  <license>BSD-3-Clause</license>
</package>
