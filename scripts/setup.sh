#!/usr/bin/env bash
# Create .venv (if needed) and install quadturn with its test extras and the robot models. Idempotent.
# --test-tools (scripts/test.sh) also installs the Debian packages some tests need (below).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test,robots]"
# Byte-compile the checkout's modules, as pip does for a regular install: an editable one leaves it to the first
# import, which PYTHONDONTWRITEBYTECODE=1 prevents, and then every command compiles them again (0.13 s of a run).
.venv/bin/python -m compileall -q modules
if [ "${1:-}" != "--test-tools" ]; then
  exit 0
fi
# From Debian, only what is missing and only where apt is usable (the tests that need them skip otherwise):
# headless Chromium for the report rendering test (tests/test_report*.py); the win64 and aarch64-linux cross
# compilers, wine64 and qemu-user for `quadturn fmu build --platforms` and tests/test_fmu_platforms.py; libtbb12 for
# ecospy.
CROSS=()
command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || CROSS+=(gcc-mingw-w64-x86-64)
{ command -v wine64 >/dev/null 2>&1 || [ -x /usr/lib/wine/wine64 ]; } || CROSS+=(wine64)
command -v aarch64-linux-gnu-gcc >/dev/null 2>&1 || CROSS+=(gcc-aarch64-linux-gnu libc6-dev-arm64-cross)
command -v qemu-aarch64 >/dev/null 2>&1 || CROSS+=(qemu-user)
ldconfig -p 2>/dev/null | grep -q "libtbb.so.12 " || CROSS+=(libtbb12)  # ecospy's library (tests/test_libcosim.py)
if { ! command -v chromium >/dev/null 2>&1 || [ ${#CROSS[@]} -gt 0 ]; } && command -v apt-get >/dev/null 2>&1; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null 2>&1; then SUDO="sudo"; fi
  $SUDO apt-get update -qq || true
  if ! command -v chromium >/dev/null 2>&1; then
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium chromium-driver >/dev/null \
      || echo "setup.sh: could not install chromium (the report rendering test will be skipped)" >&2
  fi
  if [ ${#CROSS[@]} -gt 0 ]; then
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${CROSS[@]}" >/dev/null \
      || echo "setup.sh: could not install ${CROSS[*]} (the tests that need them will be skipped)" >&2
  fi
fi
