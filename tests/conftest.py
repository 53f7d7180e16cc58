"""Shared test set-up: headless rendering and modest thread counts on 2-core CI."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

# Before any test module imports torch, so that OpenMP's passive waiting takes effect (and
# agents does not warn that it came too late).
import agents  # noqa: E402,F401
