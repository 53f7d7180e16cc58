"""Shared test set-up: headless rendering and modest thread counts on 2-core CI."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
