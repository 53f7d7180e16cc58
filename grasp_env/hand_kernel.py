"""The grasp rule's numba kernel: :mod:`grasp_env.hand`'s rule, compiled for the search
agents' inner loops (the finger clearance reads it for every candidate, the CNN's crops
for every rectangle). The numpy reference is :mod:`grasp_env.hand`; a test holds the two
equal on random scenes, tilted cameras included. Importing this module loads numba (not
MuJoCo); the env itself needs only the reference.
"""

from __future__ import annotations

import numba
import numpy as np

from grasp_env.hand import CENTRAL_STRIP, SAMPLES, SURFACE_PERCENTILE

STRIP_FRACTION_ALONG, STRIP_FRACTION_ACROSS = (float(f) for f in CENTRAL_STRIP)
STRIP_ALONG, STRIP_ACROSS = (int(n) for n in SAMPLES)
QUANTILE = SURFACE_PERCENTILE / 100.0
"""The rule's percentile as a quantile (of heights)."""
DEPTH_QUANTILE = (100.0 - SURFACE_PERCENTILE) / 100.0
"""The same surface read in camera depth (a camera looking down: height falls as depth
grows)."""


@numba.njit(cache=True, inline="always")
def _select(values, count, rank):
    """The ``rank``-th smallest of ``values[:count]`` (reorders them; Hoare's selection)."""
    lo, hi = 0, count - 1
    while lo < hi:
        pivot = values[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while values[i] < pivot:
                i += 1
            while values[j] > pivot:
                j -= 1
            if i <= j:
                values[i], values[j] = values[j], values[i]
                i += 1
                j -= 1
        if rank <= j:
            hi = j
        elif rank >= i:
            lo = i
        else:
            break
    return values[rank]


@numba.njit(cache=True, inline="always")
def percentile(values, count, quantile):
    """``np.percentile(values[:count], 100 quantile)`` (linear interpolation; reorders
    ``values``); NaN for no values (``count`` 0), as :func:`grasp_env.hand.strip_percentile`
    gives an empty strip."""
    if count == 0:
        return np.nan
    rank = quantile * (count - 1)
    low = int(np.floor(rank))
    below = _select(values, count, low)
    if low + 1 >= count:
        return below
    above = values[low + 1]  # selection left only larger values above ``low``
    for i in range(low + 2, count):
        above = min(above, values[i])
    return below + (rank - low) * (above - below)


@numba.njit(cache=True, inline="always")
def _linspace_half(i, n):
    """``np.linspace(-0.5, 0.5, n)[i]``, bit for bit."""
    if n == 1:
        return -0.5
    return 0.5 if i == n - 1 else i * (1.0 / (n - 1)) + -0.5


@numba.njit(cache=True, inline="always")
def _value_at(image, x, y, origin_x, origin_y, floor):
    """The value of the whole frame's pixel nearest ``(x, y)`` (``np.rint``, as the env
    rounds) in ``image``, which starts at the frame's integer ``origin``; NaN outside it or
    where the value is not finite and above ``floor``."""
    u, v = int(np.rint(x)) - origin_x, int(np.rint(y)) - origin_y
    rows, cols = image.shape
    if u < 0 or v < 0 or u >= cols or v >= rows:
        return np.nan
    h = image[v, u]
    if h > floor and h < np.inf:
        return h
    return np.nan


@numba.njit(cache=True, inline="always")
def strip_surface(image, rectangle, origin_x, origin_y, floor, quantile, buffer):
    """:func:`grasp_env.hand.strip_surface` of one rectangle (the frame's pixels minus
    ``origin``); ``buffer`` holds at least ``STRIP_ALONG * STRIP_ACROSS`` floats."""
    cx, cy, angle, width, height = rectangle[0], rectangle[1], rectangle[2], rectangle[3], \
        rectangle[4]
    cx, cy = cx + origin_x, cy + origin_y
    ax, ay = np.cos(angle), -np.sin(angle)  # rectangles.closing_direction
    count = 0
    # The points in the reference's own float operations (np.linspace, then s along + t
    # across, then the centre), so that they round to the same pixels at .5 ties.
    for i in range(STRIP_ALONG):
        s = _linspace_half(i, STRIP_ALONG) * width * STRIP_FRACTION_ALONG
        for j in range(STRIP_ACROSS):
            t = _linspace_half(j, STRIP_ACROSS) * height * STRIP_FRACTION_ACROSS
            h = _value_at(image, (s * ax + t * -ay) + cx, (s * ay + t * ax) + cy, origin_x,
                          origin_y, floor)
            if h == h:
                buffer[count] = h
                count += 1
    return percentile(buffer, count, quantile)  # NaN for an empty strip


@numba.njit(cache=True)
def strip_surfaces(image, rectangles, origin_x, origin_y, floor, quantile):
    """:func:`strip_surface` of every rectangle (``(N, 5)`` float64)."""
    out = np.empty(len(rectangles))
    buffer = np.empty(STRIP_ALONG * STRIP_ACROSS)
    for k in range(len(rectangles)):
        out[k] = strip_surface(image, rectangles[k], origin_x, origin_y, floor, quantile,
                               buffer)
    return out


@numba.njit(cache=True, inline="always")
def grasp_height(surface, grasp_depth, pad_floor):
    """:meth:`grasp_env.hand.HandGeometry.grasp_height` over a table at height 0."""
    return max(surface - grasp_depth, pad_floor)


@numba.njit(cache=True, inline="always")
def pad_reach(opening, opening_margin, max_opening, pad_thickness):
    """:meth:`grasp_env.hand.HandGeometry.pad_reach`: the open pads' centres this far
    from the TCP."""
    return min(0.5 * (opening + opening_margin), 0.5 * max_opening) + 0.5 * pad_thickness


@numba.njit(cache=True, inline="always")
def too_wide(opening, max_opening):
    """:meth:`grasp_env.hand.HandGeometry.too_wide`."""
    return opening > max_opening
