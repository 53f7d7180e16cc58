#!/usr/bin/env bash
# One-command set-up on a fresh Debian machine: EGL/Mesa for headless rendering (if
# missing), a virtualenv in .venv, the pinned versions of constraints.txt (the CPU build of
# torch first), the project and its test, Ray and video extras (their tests run in the suite),
# and the search kernels compiled (a warm-up, so that the first run compiles nothing).
set -euo pipefail
cd "$(dirname "$0")"

need=()
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri libglvnd0; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${need[@]}"
fi

[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# Every package at the version of constraints.txt (the figures' versions). The CPU build of
# torch first, from PyTorch's CPU index (PyPI's torch is a multi-GB CUDA build); TORCH_INDEX=""
# takes it from pip's configured indexes instead (e.g. a local wheel).
TORCH_INDEX=${TORCH_INDEX-https://download.pytorch.org/whl/cpu}
.venv/bin/python -m pip install -q -c constraints.txt --no-deps \
  ${TORCH_INDEX:+--extra-index-url "$TORCH_INDEX"} torch
.venv/bin/python -m pip install -q -c constraints.txt -e ".[test,ray,video]"
# Compile the search kernels (numba) into their disk cache now: a first run would otherwise
# spend tens of seconds of its first scene compiling them (agents/warm_up.py).
.venv/bin/python -m agents.warm_up
echo "set up: activate with '. .venv/bin/activate'"
