"""Compiled loops of :func:`agents.perception.channels.channel_map` (numba): one pass per step.

:mod:`agents.perception.channels` owns the maths; here it is written as per-pixel loops,
because on the small crops a pyramid search maps (a refinement window is about 100 x 100
pixels) the two dozen whole-image numpy operations it takes otherwise cost more in calls
than in arithmetic.
The loops are float32 without fast-math; a normal may differ from a numpy version of the
same formula in its last bit (the order of the length's sums).
"""

from __future__ import annotations

import numba
import numpy as np

from agents.perception.spec import DEPTH_CHANNEL, NORMAL_CHANNEL

# Output channels: Y U V depth nx ny nz (numba freezes these globals at compile time;
# patches.warm_up() checks the cached kernels against the spec).
DEPTH = DEPTH_CHANNEL
NORMAL = NORMAL_CHANNEL


@numba.njit(cache=True)
def weighted_points(depth, fx, fy, cx, cy, out):
    """``out[v, u]`` = ``(z x_ray, z y_ray, z, valid)`` of the (H, W) depth; 0 where missing.

    ``depth`` is float32 metres, missing readings 0, negative or non-finite; the rays are
    ``(u - cx) / fx`` and ``(v - cy) / fy``. Returns the clean depth (0 where missing).
    """
    rows, cols = depth.shape
    clean = np.empty((rows, cols), np.float32)
    zero, one = np.float32(0.0), np.float32(1.0)
    for v in range(rows):
        ray_y = (np.float32(v) - cy) / fy
        for u in range(cols):
            z = depth[v, u]
            ok = np.isfinite(z) and z > 0
            z = z if ok else zero
            clean[v, u] = z
            out[v, u, 0] = z * ((np.float32(u) - cx) / fx)
            out[v, u, 1] = z * ray_y
            out[v, u, 2] = z
            out[v, u, 3] = one if ok else zero
    return clean


@numba.njit(cache=True)
def assemble(yuv, clean_depth, blurred, radius, min_support, out):
    """Fill the ``(H, W, 7)`` map ``out``: Y U V / 255, depth and unit normals.

    ``blurred`` holds the Gaussian-smoothed :func:`weighted_points`; a point is its first three
    channels over the fourth (the support). The normal at ``(v, u)`` is the cross product of
    the point differences across ``+-radius`` pixels in v and u; it is 0 at the border, where
    the depth is missing, where any of the five points lacks ``min_support``, or where the
    cross product vanishes.
    """
    rows, cols = clean_depth.shape
    scale = np.float32(1.0 / 255.0)
    floor = np.float32(1e-6)
    zero = np.float32(0.0)
    points = np.empty((rows, cols, 3), np.float32)
    for v in range(rows):
        for u in range(cols):
            for c in range(3):
                out[v, u, c] = np.float32(yuv[v, u, c]) * scale
            out[v, u, DEPTH] = clean_depth[v, u]
            for c in range(3):
                out[v, u, NORMAL + c] = zero
            support = max(blurred[v, u, 3], floor)
            for c in range(3):
                points[v, u, c] = blurred[v, u, c] / support
    for v in range(radius, rows - radius):
        for u in range(radius, cols - radius):
            if clean_depth[v, u] <= 0:
                continue
            if (blurred[v, u, 3] < min_support or blurred[v, u + radius, 3] < min_support
                    or blurred[v, u - radius, 3] < min_support
                    or blurred[v + radius, u, 3] < min_support
                    or blurred[v - radius, u, 3] < min_support):
                continue
            au0 = points[v, u + radius, 0] - points[v, u - radius, 0]
            au1 = points[v, u + radius, 1] - points[v, u - radius, 1]
            au2 = points[v, u + radius, 2] - points[v, u - radius, 2]
            av0 = points[v + radius, u, 0] - points[v - radius, u, 0]
            av1 = points[v + radius, u, 1] - points[v - radius, u, 1]
            av2 = points[v + radius, u, 2] - points[v - radius, u, 2]
            # along_v x along_u points towards the camera (-z for a fronto-parallel plane).
            nx = av1 * au2 - av2 * au1
            ny = av2 * au0 - av0 * au2
            nz = av0 * au1 - av1 * au0
            length = np.float32(np.sqrt(nx * nx + ny * ny + nz * nz))
            if not length > 1e-12:
                continue
            inverse = np.float32(1.0) / length
            out[v, u, NORMAL] = nx * inverse
            out[v, u, NORMAL + 1] = ny * inverse
            out[v, u, NORMAL + 2] = nz * inverse
