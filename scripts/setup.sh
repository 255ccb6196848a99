#!/usr/bin/env bash
# Create .venv (if needed) and install quadturn with its test extras and the robot models. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test,robots]"
# Headless Chromium for the report rendering test (tests/test_report*.py); only when missing and apt is usable.
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null 2>&1; then SUDO="sudo"; fi
  { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium chromium-driver \
      >/dev/null; } || echo "setup.sh: could not install chromium (the report rendering test will be skipped)" >&2
fi
