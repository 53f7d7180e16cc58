"""The thread pools a search runs on, and the settings in effect (recorded with timings).

A search uses three pools on the same cores: torch's (the evaluator network), numba's (the
patch features and channel map) and OpenCV's.
"""

from __future__ import annotations

import os
import sys

# Whether torch was already loaded when agents was imported (set by agents/__init__.py).
TORCH_BEFORE_AGENTS = "torch" in sys.modules


def thread_settings() -> dict:
    """The thread settings in effect, for results files and speed reports."""
    import cv2
    import numba

    settings = {
        "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
        "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY"),
        "numba_threads": numba.get_num_threads(),
        "opencv_threads": cv2.getNumThreads(),
    }
    if "torch" in sys.modules:
        import torch

        settings["torch_threads"] = torch.get_num_threads()
        settings["torch_interop_threads"] = torch.get_num_interop_threads()
    return settings
