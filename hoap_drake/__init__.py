"""HOAP-3 humanoid postural control learned from demonstration, on Drake.

The method is the thesis of González-Fierro (UC3M, 2014); each chapter lives in its own
subpackage (`robot`, `walking`, `learning`, `control`, `perception`, `planning`), and scenarios
wire them into Drake diagrams around a MultibodyPlant of HOAP-3 with contact.
"""

__version__ = "0.1.0"
