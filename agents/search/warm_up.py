"""Warm-up searches: what a search compiles or allocates on first use is paid before the clock.

The first search in a process pays for numba kernels (loaded from numba's disk cache, or
compiled when there is none: seconds), torch's first call and the scoring threads. An
explicit warm-up of each kernel misses whichever one nobody listed; one search of a small
synthetic scene runs every step a real search runs, with the same array types, so it
compiles what the real one would. :meth:`agents.search.base.SearchAgent.load` runs it once
per agent class and process.
"""

from __future__ import annotations

import threading

import numpy as np

# The synthetic scene: a camera 0.8 m above a table (the env's Kinect intrinsics) and one
# 3 cm tall block a gripper can close around.
FRAME = (480, 640)
FOCAL_PX = 525.0
TABLE_M = 0.8
BLOCK_M = 0.03
BLOCK_PX = (16, 24)  # rows, columns

_WARMED: set = set()
_LOCK = threading.Lock()


def warm_up_observation() -> dict:
    """A synthetic observation (``rgb``, ``depth``, ``intrinsics``, the env's dtypes): a
    table 0.8 m away with a 3 cm block on it, a few pixels without a reading. Fresh arrays
    every call (the same values: no randomness)."""
    rows, cols = FRAME
    intrinsics = np.array([[FOCAL_PX, 0.0, (cols - 1) / 2], [0.0, FOCAL_PX, (rows - 1) / 2],
                           [0.0, 0.0, 1.0]], np.float32)
    depth = np.full(FRAME, TABLE_M, np.float32)
    rgb = np.empty((*FRAME, 3), np.uint8)
    rgb[:] = (150, 140, 130)
    rgb[::7, ::5] = (120, 112, 104)  # some texture, so no patch is flat
    top, left = (rows - BLOCK_PX[0]) // 2, (cols - BLOCK_PX[1]) // 2
    block = np.s_[top : top + BLOCK_PX[0], left : left + BLOCK_PX[1]]
    depth[block] = TABLE_M - BLOCK_M
    rgb[block] = (200, 60, 40)
    depth[top - 3, left : left + 6] = 0.0  # a sensor hole at the block's edge
    return {"rgb": rgb, "depth": depth, "intrinsics": intrinsics}


def warm_up_search(agent) -> None:
    """Run ``agent.search`` once on :func:`warm_up_observation`, unless an agent of the same
    class already did in this process (the kernels it compiled are the process's)."""
    key = type(agent)
    with _LOCK:
        if key in _WARMED:
            return
    agent.search(warm_up_observation())
    with _LOCK:
        _WARMED.add(key)

