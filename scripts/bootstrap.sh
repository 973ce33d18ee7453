#!/usr/bin/env bash
# Set up hoap_drake on a fresh Debian machine (idempotent), then run the main job or the tests.
#
#   bash scripts/bootstrap.sh run  [hoap-drake run arguments]   # the main job (default scenario)
#   bash scripts/bootstrap.sh test [pytest arguments]           # the test suite
#
# What it does, each step only when needed: installs the system libraries (libusb-1.0-0 for
# Open3D; python3-venv where Python lacks venv; in test mode, chromium for the browser test)
# with apt-get, creates the virtual environment
# .venv in the repository, and installs the package with its test extra into it.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

mode="${1:-}"
case "$mode" in
  run|test) shift ;;
  *) echo "usage: bash scripts/bootstrap.sh run|test [arguments]" >&2; exit 2 ;;
esac

PYTHON="${PYTHON:-python3}"
if ! command -v "$PYTHON" >/dev/null 2>&1; then
  echo "bootstrap: $PYTHON not found; install Python 3.10-3.12 (Debian: apt-get install python3)" >&2
  exit 1
fi

apt_packages=()
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  apt_packages+=(libusb-1.0-0)
fi
if ! "$PYTHON" -c 'import ensurepip, venv' >/dev/null 2>&1; then
  apt_packages+=(python3-venv)
fi
# Headless Chromium for the browser test (tests/scenarios/test_browser.py), tests only.
if [ "$mode" = test ] && ! command -v chromium >/dev/null 2>&1 \
    && ! command -v chromium-browser >/dev/null 2>&1; then
  apt_packages+=(chromium)
fi
if ((${#apt_packages[@]})); then
  echo "bootstrap: installing system packages: ${apt_packages[*]}"
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${apt_packages[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  echo "bootstrap: creating .venv"
  "$PYTHON" -m venv .venv
fi
stamp=".venv/.hoap_drake_installed"
want="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ] || ! .venv/bin/python -c 'import hoap_drake, pydrake, open3d' >/dev/null 2>&1; then
  echo "bootstrap: installing hoap_drake and its dependencies into .venv"
  .venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade pip
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -e ".[test]"
  echo "$want" > "$stamp"
fi

if [ "$mode" = run ]; then
  exec .venv/bin/hoap-drake run "$@"
else
  exec .venv/bin/python -m pytest "$@"
fi
