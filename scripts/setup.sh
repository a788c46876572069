#!/usr/bin/env bash
# Set up a development environment from nothing: system compilers, a virtualenv in .venv, and ifpc
# installed into it as a user gets it (a regular install of this checkout, bundled robots included).
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
command -v cc >/dev/null 2>&1 || need_apt+=(gcc)
command -v g++ >/dev/null 2>&1 || need_apt+=(g++)
command -v clang >/dev/null 2>&1 || need_apt+=(clang)
command -v cmake >/dev/null 2>&1 || need_apt+=(cmake)
# callgrind instruction counts of the speed benchmarks (benchmarks/speed_table.py, tests/benchmarks)
command -v valgrind >/dev/null 2>&1 || need_apt+=(valgrind)
# Cortex-M4F cross compiler and its C library (firmware/cross_compile.py, tests/firmware)
if ! command -v arm-none-eabi-gcc >/dev/null 2>&1; then
  need_apt+=(gcc-arm-none-eabi libnewlib-arm-none-eabi)
elif [ ! -e /usr/include/newlib/math.h ]; then
  need_apt+=(libnewlib-arm-none-eabi)
fi
# Offscreen rendering for `ifpc sim --video` (MUJOCO_GL=egl, CPU-only through Mesa's llvmpipe):
# libEGL (+ the Mesa EGL vendor it pulls in), libOpenGL for PyOpenGL, and Mesa's DRI drivers (swrast)
if command -v dpkg-query >/dev/null 2>&1; then
  for pkg in libegl1 libopengl0 libgl1-mesa-dri; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_apt+=("$pkg")
  done
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    echo "setup: installing ${need_apt[*]} (apt)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}" >/dev/null
  else
    echo "setup: missing ${need_apt[*]}; install them with your package manager (tests that need them will fail)" >&2
  fi
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
# Dependencies once, then the package itself afresh, so the installed copy is this checkout.
# setuptools builds in build/lib and never empties it: a deleted module would linger there and be
# installed, so its build folders go first (build/firmware and other tools' folders stay).
rm -rf build/lib build/bdist.*
.venv/bin/python -m pip install -q ".[test]"
.venv/bin/python -m pip install -q --no-deps --force-reinstall .
echo "setup: ready (. .venv/bin/activate)"
