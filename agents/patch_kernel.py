"""Compiled inner loops of the patch features (numba), one candidate per parallel iteration.

:mod:`agents.features` owns the geometry and the maths; these loops only make them fast:

* :func:`copy_windows`: a patch is a 24x24 window of a group's resampled grid (dense
  groups); copy it out and normalise it in one pass.
* :func:`sample_patches`: sample a patch's 576 points straight from the source map (sparse
  groups, whose grid would be mostly unused), then normalise it.

Both write rows of the ``(N, 4032)`` output in place, so nothing is gathered or scattered in
Python and every core works.
"""

from __future__ import annotations

import numba
import numpy as np

PATCH = 24
PIXELS = PATCH * PATCH
CHANNELS = 7  # Y U V depth nx ny nz
SOURCE_CHANNELS = 8  # ... and the depth validity, which is resampled with them
DEPTH = 3


# Reassociation lets LLVM vectorise the patch sums (the order of a float sum changes its last
# bits only); nothing else is relaxed, so NaN/inf handling and rounding of products stay IEEE.
_SUMS = {"reassoc"}


@numba.njit(cache=True, fastmath=_SUMS)
def _normalise(dst, chroma, y_std_floor, chroma_neutral, chroma_gain, inverse_depth_scale):
    """:func:`agents.features.normalize_patches` of one flattened patch, in place.

    ``chroma=False`` leaves U and V alone (already normalised on the grid).
    """
    total = 0.0  # float64 sums: E[y^2] - E[y]^2 cancels badly in float32
    squares = 0.0
    for p in range(PIXELS):
        v = np.float64(dst[p])
        total += v
        squares += v * v
    mean = total / PIXELS
    std = np.sqrt(max(squares / PIXELS - mean * mean, 0.0))
    mean32 = np.float32(mean)
    gain32 = np.float32(1.0 / max(std, y_std_floor))
    for p in range(PIXELS):
        dst[p] = (dst[p] - mean32) * gain32
    if chroma:
        for p in range(PIXELS, 3 * PIXELS):
            dst[p] = (dst[p] - chroma_neutral) * chroma_gain
    count = 0
    total = 0.0
    for p in range(DEPTH * PIXELS, (DEPTH + 1) * PIXELS):
        if dst[p] > 0:
            count += 1
            total += dst[p]
    mean32 = np.float32(total / max(count, 1))
    for p in range(DEPTH * PIXELS, (DEPTH + 1) * PIXELS):
        if dst[p] > 0:  # missing depth stays 0
            dst[p] = (dst[p] - mean32) * inverse_depth_scale


@numba.njit(cache=True, parallel=True)
def finish_grid(colour_depth, normals_valid, grid, min_valid, chroma, chroma_neutral,
                chroma_gain):
    """Channel-major patch values ``grid`` ((7, H, W)) from the two warped (H, W, 4) maps.

    ``colour_depth`` holds Y U V depth, ``normals_valid`` nx ny nz and the resampled depth
    validity. Depth and normals are divided by the validity (normalised convolution), or 0
    where it is below ``min_valid``; with ``chroma`` U and V get their constant normalisation.
    """
    one = np.float32(1.0)
    for r in numba.prange(grid.shape[1]):
        for c in range(grid.shape[2]):
            support = normals_valid[r, c, 3]
            gain = one / support if support >= min_valid else np.float32(0.0)
            grid[0, r, c] = colour_depth[r, c, 0]
            if chroma:
                grid[1, r, c] = (colour_depth[r, c, 1] - chroma_neutral) * chroma_gain
                grid[2, r, c] = (colour_depth[r, c, 2] - chroma_neutral) * chroma_gain
            else:
                grid[1, r, c] = colour_depth[r, c, 1]
                grid[2, r, c] = colour_depth[r, c, 2]
            grid[3, r, c] = colour_depth[r, c, 3] * gain
            for n in range(3):
                grid[4 + n, r, c] = normals_valid[r, c, n] * gain


@numba.njit(cache=True, parallel=True)
def copy_windows(grids, offsets, shapes, group_of, starts, rows, out, normalise, y_std_floor,
                 inverse_depth_scale):
    """``out[rows[k]]`` = the 24x24 window at ``starts[k]`` (row, column) of a grid.

    ``grids`` is a flat float32 buffer of channel-major ``(7, h, w)`` grids of patch values
    (U and V already normalised when ``normalise``): grid ``g`` starts at ``offsets[g]`` and
    has shape ``shapes[g]``; rectangle ``k`` belongs to grid ``group_of[k]``.
    """
    for k in numba.prange(len(rows)):
        dst = out[rows[k]]
        g = group_of[k]
        width = shapes[g, 1]
        plane = shapes[g, 0] * width
        first = offsets[g] + starts[k, 0] * width + starts[k, 1]
        for c in range(CHANNELS):
            for j in range(PATCH):
                src = np.uint64(first + c * plane + j * width)
                base = np.uint64(c * PIXELS + j * PATCH)
                for i in range(PATCH):
                    dst[base + np.uint64(i)] = grids[src + np.uint64(i)]
        if normalise:
            _normalise(dst, False, y_std_floor, 0.0, 1.0, inverse_depth_scale)


@numba.njit(cache=True, parallel=True)
def sample_grids(source, geometry, shapes, offsets, row_group, row_index, grids, min_valid,
                 chroma, chroma_neutral, chroma_gain):
    """Resample grids of patch values from ``source`` (as :func:`sample_patches` samples).

    Grid ``g`` (shape ``shapes[g]``, channel-major, flat in ``grids`` from ``offsets[g]``) has
    node ``(r, c)`` at source point ``(x, y) + c (ux, uy) + r (vx, vy)``, ``geometry[g]`` =
    ``(x, y, ux, uy, vx, vy)``. Row ``t`` of the work list is row ``row_index[t]`` of grid
    ``row_group[t]``. Depth and normals get the normalised convolution, U and V (with
    ``chroma``) their constant normalisation.
    """
    height, width = source.shape[0], source.shape[1]
    flat = source.reshape(-1)
    one = np.float32(1.0)
    for t in numba.prange(len(row_group)):
        g, r = row_group[t], row_index[t]
        x0, y0, ux, uy, vx, vy = geometry[g]
        columns = shapes[g, 1]
        plane = shapes[g, 0] * columns
        first = offsets[g] + r * columns
        acc = np.empty(SOURCE_CHANNELS, dtype=np.float32)
        for c in range(columns):
            _bilinear(flat, height, width, x0 + c * ux + r * vx, y0 + c * uy + r * vy, acc)
            support = acc[CHANNELS]
            gain = one / support if support >= min_valid else np.float32(0.0)
            at = first + c
            grids[at] = acc[0]
            if chroma:
                grids[at + plane] = (acc[1] - chroma_neutral) * chroma_gain
                grids[at + 2 * plane] = (acc[2] - chroma_neutral) * chroma_gain
            else:
                grids[at + plane] = acc[1]
                grids[at + 2 * plane] = acc[2]
            for n in range(DEPTH, CHANNELS):
                grids[at + n * plane] = acc[n] * gain


@numba.njit(cache=True, inline="always")
def _tap(flat, height, width, x, y, weight, acc):
    if 0 <= x < width and 0 <= y < height:  # outside the map everything reads 0
        base = np.uint64((y * width + x) * SOURCE_CHANNELS)
        for c in range(SOURCE_CHANNELS):
            acc[c] += weight * flat[base + np.uint64(c)]


@numba.njit(cache=True, inline="always")
def _bilinear(flat, height, width, px, py, acc):
    """The 8 channels of an ``(height, width, 8)`` map (``flat``) at ``(px, py)`` into acc.

    Pixel centres sit at integer coordinates; taps outside the map read 0.
    """
    one = np.float32(1.0)
    fx, fy = np.floor(px), np.floor(py)
    ax, ay = np.float32(px - fx), np.float32(py - fy)
    w00, w10 = (one - ax) * (one - ay), ax * (one - ay)
    w01, w11 = (one - ax) * ay, ax * ay
    ix, iy = int(fx), int(fy)
    if 0 <= ix and ix + 1 < width and 0 <= iy and iy + 1 < height:
        # All four taps inside: unsigned offsets, no bound or sign checks.
        right = np.uint64(SOURCE_CHANNELS)
        top = (np.uint64(iy) * np.uint64(width) + np.uint64(ix)) * right
        bottom = top + np.uint64(width) * right
        for c in range(SOURCE_CHANNELS):
            uc = np.uint64(c)
            acc[c] = (w00 * flat[top + uc] + w10 * flat[top + right + uc]
                      + w01 * flat[bottom + uc] + w11 * flat[bottom + right + uc])
    else:
        acc[:] = 0.0
        _tap(flat, height, width, ix, iy, w00, acc)
        _tap(flat, height, width, ix + 1, iy, w10, acc)
        _tap(flat, height, width, ix, iy + 1, w01, acc)
        _tap(flat, height, width, ix + 1, iy + 1, w11, acc)


@numba.njit(cache=True, parallel=True)
def sample_patches(source, geometry, rows, out, min_valid, normalise, y_std_floor,
                   chroma_neutral, chroma_gain, inverse_depth_scale):
    """``out[rows[k]]`` = the patch of rectangle ``k`` sampled from ``source``.

    ``source`` is a C-contiguous ``(H, W, 8)`` float32 map (the 7 channels and the depth
    validity). ``geometry[k]`` is ``(x, y, ux, uy, vx, vy)``: source coordinates (pixel
    centres at integers) of patch pixel (0, 0) and the steps along patch x and y. Bilinear,
    0 outside the map; depth and normals are divided by the sampled validity (normalised
    convolution), or 0 where it is below ``min_valid``; then, with ``normalise``, the patch
    becomes a network input.
    """
    height, width = source.shape[0], source.shape[1]
    flat = source.reshape(-1)
    one = np.float32(1.0)
    for k in numba.prange(len(rows)):
        dst = out[rows[k]]
        x0, y0, ux, uy, vx, vy = geometry[k]
        values = np.empty(PIXELS * SOURCE_CHANNELS, dtype=np.float32)
        for j in range(PATCH):
            for i in range(PATCH):
                at = (j * PATCH + i) * SOURCE_CHANNELS
                _bilinear(flat, height, width, x0 + i * ux + j * vx, y0 + i * uy + j * vy,
                          values[at:at + SOURCE_CHANNELS])
        for p in range(PIXELS):  # channel-last samples -> channel-major patch
            at = p * SOURCE_CHANNELS
            support = values[at + CHANNELS]
            gain = one / support if support >= min_valid else np.float32(0.0)
            for c in range(DEPTH):
                dst[c * PIXELS + p] = values[at + c]
            for c in range(DEPTH, CHANNELS):
                dst[c * PIXELS + p] = values[at + c] * gain
        if normalise:
            _normalise(dst, True, y_std_floor, chroma_neutral, chroma_gain, inverse_depth_scale)
