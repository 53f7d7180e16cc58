"""Compiled inner loops of the patch features (numba), one candidate per parallel iteration.

:mod:`agents.perception.patches` owns the geometry and the maths; these loops only make them fast:

* :func:`copy_windows`: a patch is a 24x24 window of a group's resampled grid (dense
  groups); copy it out and normalise it in one pass.
* :func:`sample_grids`: resample the grids of dense groups from the source map.
* :func:`sample_patches`: sample a patch's 576 points straight from the source map (sparse
  groups, whose grid would be mostly unused), then normalise it.

They write rows of the ``(N, 4032)`` output (or the grids) in place, so nothing is gathered
or scattered in Python. Each is compiled once, serial and without the GIL, over a range of
its work list; a batch of at least :data:`PARALLEL_MIN_SAMPLES` of work is split over the
scoring workers (:func:`grasp_env.util.threads.run_range`), a smaller one runs on the
calling thread. Every item is computed by the same serial code either way, so the split
never changes a value.
"""

from __future__ import annotations

import numba
import numpy as np

from agents.perception.spec import DEPTH_CHANNEL, FEATURE_CHANNELS, PATCH_SIZE
from grasp_env.util.threads import SCORING_WORKERS, run_parts, run_range

# numba freezes these module globals into the compiled code and its disk cache, which only
# notices changes to this file; warm_up() checks the cached kernels against the spec.
PATCH = PATCH_SIZE
PIXELS = PATCH * PATCH
CHANNELS = len(FEATURE_CHANNELS)  # Y U V depth nx ny nz
SOURCE_CHANNELS = CHANNELS + 1  # ... and the depth validity, which is resampled with them
DEPTH = DEPTH_CHANNEL

# Copying a window out of a grid and normalising it costs about as much as this many point
# samples (measured on the 2-core development machine; only speed depends on it).
WINDOW_COST_SAMPLES = 120
# Handing a part of a batch to a sleeping worker thread costs about 0.1 ms on the
# development machine, the cost of some 15,000 point samples on one core. Smaller batches (a
# pyramid's refinement windows) run on the calling thread.
PARALLEL_MIN_SAMPLES = 30_000


# Reassociation lets LLVM vectorise the patch sums (the order of a float sum changes its last
# bits only); nothing else is relaxed, so NaN/inf handling and rounding of products stay IEEE.
_SUMS = {"reassoc"}


@numba.njit(cache=True, fastmath=_SUMS)
def _normalise(dst, chroma, y_std_floor, chroma_neutral, chroma_gain, inverse_depth_scale):
    """:func:`agents.perception.patches.normalize_patches` of one flattened patch, in place.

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


@numba.njit(cache=True, nogil=True)
def _copy_windows(grids, offsets, shapes, group_of, starts, rows, out, normalise, y_std_floor,
                  inverse_depth_scale, start, stop):
    for k in range(start, stop):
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


def copy_windows(grids, offsets, shapes, group_of, starts, rows, out, normalise, y_std_floor,
                 inverse_depth_scale):
    """``out[rows[k]]`` = the 24x24 window at ``starts[k]`` (row, column) of a grid.

    ``grids`` is a flat float32 buffer of channel-major ``(7, h, w)`` grids of patch values
    (U and V already normalised when ``normalise``): grid ``g`` starts at ``offsets[g]`` and
    has shape ``shapes[g]``; rectangle ``k`` belongs to grid ``group_of[k]``.
    """
    run_range(lambda start, stop: _copy_windows(grids, offsets, shapes, group_of, starts, rows,
                                                out, normalise, y_std_floor,
                                                inverse_depth_scale, start, stop),
              len(rows), split=len(rows) * WINDOW_COST_SAMPLES >= PARALLEL_MIN_SAMPLES)


@numba.njit(cache=True, inline="always")
def _axis(i, fraction, n):
    """Bilinear taps along one axis, zero-padded: ``(cell, w0, w1)``.

    The sample lies between pixels ``i`` and ``i + 1`` at ``fraction``. ``cell`` is clamped
    so that pixels ``cell`` and ``cell + 1`` both exist, and ``w0``, ``w1`` are their weights:
    a tap outside the map weighs 0, so no load ever needs a bound check.
    """
    one, zero = np.float32(1.0), np.float32(0.0)
    cell = min(max(i, 0), n - 2)
    w0 = (one - fraction) if i == cell else (fraction if i + 1 == cell else zero)
    w1 = (one - fraction) if i == cell + 1 else (fraction if i + 1 == cell + 1 else zero)
    return cell, w0, w1


@numba.njit(cache=True, inline="always")
def _taps(width, height, px, py):
    """Offset (in floats) of the top-left tap of an ``(H, W, 8)`` map and the 4 weights."""
    fx, fy = np.floor(px), np.floor(py)
    cx, wx0, wx1 = _axis(np.int64(fx), np.float32(px - fx), width)
    cy, wy0, wy1 = _axis(np.int64(fy), np.float32(py - fy), height)
    top = (np.uint64(cy) * np.uint64(width) + np.uint64(cx)) * np.uint64(SOURCE_CHANNELS)
    return top, wx0 * wy0, wx1 * wy0, wx0 * wy1, wx1 * wy1


@numba.njit(cache=True, inline="always")
def _interpolate(flat, top, row_stride, channel, w00, w10, w01, w11):
    """One channel of the bilinear sample whose taps start at ``top``."""
    right = np.uint64(SOURCE_CHANNELS)
    c = np.uint64(channel)
    bottom = top + row_stride
    return (w00 * flat[top + c] + w10 * flat[top + right + c]
            + w01 * flat[bottom + c] + w11 * flat[bottom + right + c])


@numba.njit(cache=True, nogil=True)
def _sample_grids(source, geometry, shapes, offsets, row_group, row_index, row_span, grids,
                  min_valid, chroma, chroma_neutral, chroma_gain, row_start, row_stop):
    """:func:`sample_grids` over rows ``row_start <= t < row_stop`` of the work list.

    Per row, the taps of all its nodes are found first (a loop LLVM vectorises), then each
    node's 8 source channels are interpolated and written to the 7 planes. (Sampling into a
    node-major scratch row and writing the planes from it afterwards took 2.5x longer.)
    """
    height, width = source.shape[0], source.shape[1]
    flat = source.reshape(-1)
    row_stride = np.uint64(width * SOURCE_CHANNELS)
    right = np.uint64(SOURCE_CHANNELS)
    one, zero = np.float32(1.0), np.float32(0.0)
    max_cols = 0
    for g in range(len(shapes)):
        max_cols = max(max_cols, shapes[g, 1])
    tops = np.empty(max_cols, np.uint64)
    weights = np.empty((4, max_cols), np.float32)
    values = np.empty(SOURCE_CHANNELS, np.float32)
    for t in range(row_start, row_stop):
        g, r = row_group[t], row_index[t]
        lo, nodes = row_span[t, 0], row_span[t, 1] - row_span[t, 0]
        x0 = geometry[g, 0] + r * geometry[g, 4]
        y0 = geometry[g, 1] + r * geometry[g, 5]
        ux, uy = geometry[g, 2], geometry[g, 3]
        for c in range(nodes):
            column = lo + c  # node (r, column) at x0 + column * ux: one rounding per point
            top, w00, w10, w01, w11 = _taps(width, height, x0 + column * ux,
                                            y0 + column * uy)
            tops[c] = top
            weights[0, c], weights[1, c] = w00, w10
            weights[2, c], weights[3, c] = w01, w11
        plane = np.uint64(shapes[g, 0] * shapes[g, 1])
        first = np.uint64(offsets[g] + r * shapes[g, 1] + lo)
        for c in range(nodes):
            top = tops[c]
            bottom = top + row_stride
            w00, w10, w01, w11 = weights[0, c], weights[1, c], weights[2, c], weights[3, c]
            for n in range(SOURCE_CHANNELS):
                k = np.uint64(n)
                values[n] = (w00 * flat[top + k] + w10 * flat[top + right + k]
                             + w01 * flat[bottom + k] + w11 * flat[bottom + right + k])
            support = values[CHANNELS]  # the normalised convolution's gain
            gain = one / support if support >= min_valid else zero
            at = first + np.uint64(c)
            grids[at] = values[0]
            for n in range(1, DEPTH):
                value = values[n]
                if chroma:
                    value = (value - chroma_neutral) * chroma_gain
                grids[at + np.uint64(n) * plane] = value
            for n in range(DEPTH, CHANNELS):
                grids[at + np.uint64(n) * plane] = values[n] * gain


def sample_grids(source, geometry, shapes, offsets, row_group, row_index, row_span, grids,
                 min_valid, chroma, chroma_neutral, chroma_gain):
    """Resample grids of patch values from ``source`` (as :func:`sample_patches` samples).

    Grid ``g`` (shape ``shapes[g]``, channel-major, flat in ``grids`` from ``offsets[g]``) has
    node ``(r, c)`` at source point ``(x, y) + c (ux, uy) + r (vx, vy)``, ``geometry[g]`` =
    ``(x, y, ux, uy, vx, vy)``. Row ``t`` of the work list is row ``row_index[t]`` of grid
    ``row_group[t]``, of which only columns ``row_span[t, 0] <= c < row_span[t, 1]`` are
    sampled (the rest of the row is left as it was). Depth and normals get the normalised
    convolution, U and V (with ``chroma``) their constant normalisation.
    """
    done = np.concatenate([[0], np.cumsum(row_span[:, 1] - row_span[:, 0])])
    nodes = int(done[-1])
    bounds = [0, len(row_group)]
    if nodes >= PARALLEL_MIN_SAMPLES:  # parts of equal node counts (rows differ in length)
        bounds[1:1] = np.searchsorted(done, [nodes * i // SCORING_WORKERS
                                             for i in range(1, SCORING_WORKERS)]).tolist()
    run_parts(lambda start, stop: _sample_grids(source, geometry, shapes, offsets, row_group,
                                                row_index, row_span, grids, min_valid, chroma,
                                                chroma_neutral, chroma_gain, start, stop),
              bounds)


@numba.njit(cache=True)
def covered_spans(shapes, first_row, group_of, starts):
    """Per grid row, the columns ``[low, high)`` that some 24x24 window covers.

    Grid ``g`` has rows ``first_row[g] ..`` in the result; window ``k`` of grid
    ``group_of[k]`` starts at ``starts[k]`` (row, column). Rows no window covers get
    ``low == high``. The windows of a group lie on a lattice closer than 24 nodes, so what
    they cover of a row is one interval: for a turned group's grid (the bounding box of a
    turned area) about 30% of the nodes are never read and need not be sampled.
    """
    total = first_row[-1] + shapes[-1, 0]
    spans = np.empty((total, 2), np.int64)
    for g in range(len(shapes)):
        for r in range(shapes[g, 0]):
            spans[first_row[g] + r, 0] = shapes[g, 1]
            spans[first_row[g] + r, 1] = 0
    for k in range(len(group_of)):
        g = group_of[k]
        for r in range(starts[k, 0], starts[k, 0] + PATCH):
            at = first_row[g] + r
            spans[at, 0] = min(spans[at, 0], starts[k, 1])
            spans[at, 1] = max(spans[at, 1], starts[k, 1] + PATCH)
    for t in range(total):
        spans[t, 1] = max(spans[t, 1], spans[t, 0])
    return spans


@numba.njit(cache=True, nogil=True)
def _sample_patches(source, geometry, rows, out, min_valid, normalise, y_std_floor,
                    chroma_neutral, chroma_gain, inverse_depth_scale, start, stop):
    height, width = source.shape[0], source.shape[1]
    flat = source.reshape(-1)
    row_stride = np.uint64(width * SOURCE_CHANNELS)
    one, zero = np.float32(1.0), np.float32(0.0)
    for k in range(start, stop):
        dst = out[rows[k]]
        x0, y0 = geometry[k, 0], geometry[k, 1]
        ux, uy, vx, vy = geometry[k, 2], geometry[k, 3], geometry[k, 4], geometry[k, 5]
        for j in range(PATCH):
            for i in range(PATCH):
                top, w00, w10, w01, w11 = _taps(width, height, x0 + i * ux + j * vx,
                                                y0 + i * uy + j * vy)
                support = _interpolate(flat, top, row_stride, CHANNELS, w00, w10, w01, w11)
                gain = one / support if support >= min_valid else zero
                p = j * PATCH + i
                for n in range(CHANNELS):
                    v = _interpolate(flat, top, row_stride, n, w00, w10, w01, w11)
                    dst[n * PIXELS + p] = v * gain if n >= DEPTH else v
        if normalise:
            _normalise(dst, True, y_std_floor, chroma_neutral, chroma_gain, inverse_depth_scale)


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
    run_range(lambda start, stop: _sample_patches(source, geometry, rows, out, min_valid,
                                                  normalise, y_std_floor, chroma_neutral,
                                                  chroma_gain, inverse_depth_scale, start, stop),
              len(rows), split=len(rows) * PIXELS >= PARALLEL_MIN_SAMPLES)
