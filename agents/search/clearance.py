"""Finger clearance: can the open gripper come down to a candidate's grasp height?

An evaluator scores the 24 x 24 patch inside a rectangle; it never sees the ground
where the open pads come down beside it. In clutter that ground is often a neighbour,
and the descent stops on it. Grasp planners check this before they score (Dex-Net's and
VGN's collision checks); this is that check on the depth image alone, with the gripper's
own sizes (:func:`grasp_env.gripper.gripper_geometry`, read from its model).

For a rectangle it predicts what the grasp script will do: the surface height is read
from the rectangle's central strip (the samples and percentile of
:func:`grasp_env.geometry.grasp_pose.surface_height`: fewer samples move that percentile
by centimetres where the strip straddles an edge), the grasp is placed where the
rectangle's rays meet that height, the pads go :data:`~grasp_env.gripper.GRASP_DEPTH`
below it (never below the pad floor), opened to the rectangle's width plus
:data:`~grasp_env.gripper.OPENING_MARGIN`. The rectangle is clear when no more than one
sample of either pad's footprint, nor of the palm's, sees a surface above that pad's
(palm's) bottom, looking along the camera rays through the footprint (at the pad's bottom
and top: near the image edge the rays are slanted, and a footprint read at the surface's
pixels would miss the side of a tall neighbour by a centimetre). Heights are measured
above the table plane the search area found; missing depth counts as clear (a shadow says
nothing), a strip without depth as blocked (the env could not place that grasp).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from agents.search.area import plane_terms
from grasp_env.geometry.grasp_pose import CENTRAL_STRIP, SAMPLES, SURFACE_PERCENTILE
from grasp_env.gripper import GRASP_DEPTH, OPENING_MARGIN, GripperGeometry

# Footprint sample spacing (metres): a pad's grid finds a 1 cm scissor blade, the palm's
# (which only tall neighbours reach) anything 1.5 cm wide.
PAD_SPACING = 0.006
PALM_SPACING = 0.015


@dataclass(frozen=True)
class FingerClearance:
    """The clearance rule for one gripper.

    Attributes:
        gripper: The gripper's sizes; None = the simulated one's (read on first use).
        tolerance: Heights up to this far above a pad's (or the palm's) bottom count as
            clear: Kinect depth noise at 0.8 m is ~2 mm, and a pad that grazes a surface
            still reaches its height.
        min_hits: A footprint is blocked when at least this many of its samples stand too
            high, so that one speckle does not veto a grasp.
    """

    gripper: GripperGeometry | None = None
    tolerance: float = 0.004
    min_hits: int = 2

    def __post_init__(self):
        if not np.isfinite(self.tolerance) or self.tolerance < 0:
            raise ValueError(f"clearance tolerance must be >= 0 metres, got {self.tolerance!r}")
        if isinstance(self.min_hits, bool) or int(self.min_hits) != self.min_hits \
                or self.min_hits < 1:
            raise ValueError(f"clearance min_hits must be an integer >= 1, got {self.min_hits!r}")

    def geometry(self) -> GripperGeometry:
        """The gripper's sizes."""
        if self.gripper is not None:
            return self.gripper
        from grasp_env.gripper import gripper_geometry

        return gripper_geometry()

    def parameters(self) -> np.ndarray:
        """The numbers :func:`_clear` reads, in its order."""
        g = self.geometry()
        return np.array([
            GRASP_DEPTH, g.pad_floor, g.pad_height / 2, g.max_opening / 2, OPENING_MARGIN,
            g.pad_thickness, g.pad_length, g.palm_height, *g.palm_half_size,
            self.tolerance, self.min_hits, *CENTRAL_STRIP, SURFACE_PERCENTILE / 100.0,
            PAD_SPACING, PALM_SPACING,
        ], dtype=np.float64)

    def view(self, depth: np.ndarray, intrinsics: np.ndarray, plane) -> ClearanceView | None:
        """The check on one depth image whose table is ``plane`` (camera frame, as
        :class:`~agents.search.area.SearchArea` gives it); None without a plane."""
        if plane is None:
            return None
        return ClearanceView(self, depth, intrinsics, np.asarray(plane, dtype=np.float64))


class ClearanceView:
    """:class:`FingerClearance` on one depth image: ``view(rectangles) -> (N,) bool``,
    True where the gripper can come down to the rectangle's grasp height (rectangles in
    full-image pixels)."""

    def __init__(self, rule: FingerClearance, depth, intrinsics, plane):
        depth = np.ascontiguousarray(depth, dtype=np.float32)
        intrinsics = np.asarray(intrinsics, np.float64)
        self.plane = np.asarray(plane, np.float64)
        self.heights = _height_map(depth, *plane_terms(intrinsics, self.plane, *depth.shape),
                                   np.float32(self.plane[3]))
        self.camera = np.array([intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2],
                                intrinsics[1, 2]])
        self.parameters = rule.parameters()
        self.samples = _sample_counts(self.parameters)

    def __call__(self, rectangles) -> np.ndarray:
        rectangles = np.ascontiguousarray(np.asarray(rectangles, np.float64).reshape(-1, 5))
        arguments = (self.heights, self.camera, self.plane, rectangles, self.parameters,
                     self.samples)
        if len(rectangles) < PARALLEL_MIN_RECTANGLES:
            return _clear(*arguments)
        # A few chunks per thread: rectangles blocked early cost less than clear ones.
        return _clear_parallel(*arguments, 4 * numba.get_num_threads())


# Batches this large are checked on numba's threads, as the patch features are computed.
PARALLEL_MIN_RECTANGLES = 512


@numba.njit(cache=True)
def _height_map(depth, along_u, along_v, offset):
    """float32 height above the table of every pixel (:func:`~agents.search.area.plane_terms`),
    NaN where the depth has no reading."""
    rows, cols = depth.shape
    out = np.empty((rows, cols), np.float32)
    for v in range(rows):
        for u in range(cols):
            z = depth[v, u]
            out[v, u] = (along_u[u] + along_v[v]) * z + offset if z > 0 and z < np.inf \
                else np.nan
    return out


@numba.njit(cache=True, inline="always")
def _height_at(heights, x, y):
    """The height the pixel nearest ``(x, y)`` sees; NaN outside the image."""
    u, v = int(np.floor(x + 0.5)), int(np.floor(y + 0.5))
    rows, cols = heights.shape
    if u < 0 or v < 0 or u >= cols or v >= rows:
        return np.nan
    return heights[v, u]


@numba.njit(cache=True, inline="always")
def _on_ray(camera, plane, x, y, height):
    """Camera-frame point ``(X, Y, Z)`` where the ray of pixel ``(x, y)`` is ``height``
    above the table."""
    rx, ry = (x - camera[2]) / camera[0], (y - camera[3]) / camera[1]
    t = (height - plane[3]) / (plane[0] * rx + plane[1] * ry + plane[2])
    return t * rx, t * ry, t


@numba.njit(cache=True, inline="always")
def _project(camera, x, y, z):
    """Pixel of camera-frame point ``(x, y, z)``."""
    return camera[0] * x / z + camera[2], camera[1] * y / z + camera[3]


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
def _percentile(values, count, quantile):
    """``np.percentile(values[:count], 100 quantile)`` (linear interpolation)."""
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
def _blocked(heights, camera, plane, centre_x, centre_y, centre_z, axis_x, axis_y, axis_z,
             extent_a, extent_b, samples_a, samples_b, height, limit, enough):
    """Whether at least ``enough`` points of a ``samples_a x samples_b`` grid over a horizontal box
    (``extent_a`` along ``axis``, ``extent_b`` along ``across``, camera frame, centred on
    ``centre``, put ``height`` above the table) see, along their pixel's ray, a surface
    above ``limit``.

    The box's pixels are stepped through linearly from its projected centre and axes: a
    few centimetres of a horizontal plane project affinely to well under a pixel.
    """
    lift = height - (plane[0] * centre_x + plane[1] * centre_y + plane[2] * centre_z
                     + plane[3])
    x0, y0, z0 = centre_x + lift * plane[0], centre_y + lift * plane[1], \
        centre_z + lift * plane[2]
    # across = normal x axis: horizontal, square to the closing axis
    across_x = plane[1] * axis_z - plane[2] * axis_y
    across_y = plane[2] * axis_x - plane[0] * axis_z
    across_z = plane[0] * axis_y - plane[1] * axis_x
    if z0 <= 0:
        return False
    u0, v0 = _project(camera, x0, y0, z0)
    ua, va = _project(camera, x0 + extent_a * axis_x, y0 + extent_a * axis_y,
                      z0 + extent_a * axis_z)
    ub, vb = _project(camera, x0 + extent_b * across_x, y0 + extent_b * across_y,
                      z0 + extent_b * across_z)
    ua, va, ub, vb = ua - u0, va - v0, ub - u0, vb - v0  # pixels per box extent
    count = 0
    for i in range(samples_a):
        s = i / (samples_a - 1) - 0.5 if samples_a > 1 else 0.0
        for j in range(samples_b):
            t = j / (samples_b - 1) - 0.5 if samples_b > 1 else 0.0
            if _height_at(heights, u0 + s * ua + t * ub, v0 + s * va + t * vb) > limit:
                count += 1  # (False for NaN: no reading is no obstacle)
                if count >= enough:
                    return True
    return False


@numba.njit(cache=True, inline="always")
def _check(heights, camera, plane, rectangle, p, samples, buffer):
    """Whether one rectangle is clear (see the module docstring; ``p`` =
    :meth:`FingerClearance.parameters`).

    Geometry in the camera frame, heights along the table normal ``plane[:3]``: the grasp
    is placed as :func:`grasp_env.geometry.grasp_pose.rectangle_to_pose` places it, and each
    footprint is looked at along the rays through it, at its bottom and (pads) its top.
    """
    grasp_depth, pad_floor, pad_half_height, half_open_max, opening_margin = p[0:5]
    pad_thickness, pad_length, palm_height, palm_half_x, palm_half_y = p[5:10]
    palm_half_z, tolerance, enough, strip_along, strip_across, quantile = p[10:16]
    cx, cy, angle, width, height = rectangle
    ax, ay = np.cos(angle), -np.sin(angle)  # the closing axis (rectangles.closing_direction)
    # The surface the jaws close around: the strip's high percentile, as the env reads it.
    count = 0
    for i in range(samples[0]):
        s = (i / (samples[0] - 1) - 0.5) * width * strip_along
        for j in range(samples[1]):
            t = (j / (samples[1] - 1) - 0.5) * height * strip_across
            h = _height_at(heights, cx + s * ax - t * ay, cy + s * ay + t * ax)
            if h == h:
                buffer[count] = h
                count += 1
    if count == 0:
        return False  # nothing under the rectangle: the env cannot place this grasp
    surface = _percentile(buffer, count, quantile)
    # The grasp: centre and closing axis where the rectangle's rays meet the surface.
    x, y, z = _on_ray(camera, plane, cx, cy, surface)
    xa, ya, za = _on_ray(camera, plane, cx - 0.5 * width * ax, cy - 0.5 * width * ay, surface)
    xb, yb, zb = _on_ray(camera, plane, cx + 0.5 * width * ax, cy + 0.5 * width * ay, surface)
    opening = np.sqrt((xb - xa) ** 2 + (yb - ya) ** 2 + (zb - za) ** 2)
    if not opening > 0:
        return False
    axis_x, axis_y, axis_z = (xb - xa) / opening, (yb - ya) / opening, (zb - za) / opening
    pad_centre = max(surface - grasp_depth, pad_floor)
    pad_bottom = pad_centre - pad_half_height
    reach = min(0.5 * (opening + opening_margin), half_open_max) + 0.5 * pad_thickness
    for side in (-1.0, 1.0):
        foot_x, foot_y = x + side * reach * axis_x, y + side * reach * axis_y
        foot_z = z + side * reach * axis_z
        for level in (pad_bottom, pad_bottom + 2 * pad_half_height):
            if _blocked(heights, camera, plane, foot_x, foot_y, foot_z, axis_x, axis_y,
                        axis_z, pad_thickness, pad_length, samples[2], samples[3], level,
                        pad_bottom + tolerance, enough):
                return False
    palm_bottom = pad_centre + palm_height - palm_half_z
    return not _blocked(heights, camera, plane, x, y, z, axis_x, axis_y, axis_z,
                        2 * palm_half_x,
                        2 * palm_half_y, samples[4], samples[5], palm_bottom,
                        palm_bottom + tolerance, enough)


def _sample_counts(p) -> np.ndarray:
    """Sample grids (along, across) of the strip, a pad's footprint and the palm's, as one
    int64 array of six: the footprints' samples at most their spacing apart."""
    pad_thickness, pad_length, palm_half_x, palm_half_y = p[5], p[6], p[8], p[9]
    pad_spacing, palm_spacing = p[16], p[17]

    def grid(a, b, spacing):
        return [int(np.ceil(a / spacing)) + 1, int(np.ceil(b / spacing)) + 1]

    return np.array([*SAMPLES, *grid(pad_thickness, pad_length, pad_spacing),
                     *grid(2 * palm_half_x, 2 * palm_half_y, palm_spacing)], np.int64)


@numba.njit(cache=True)
def _clear(heights, camera, plane, rectangles, p, samples):
    """:func:`_check` of every rectangle (``samples``: :func:`_sample_counts`)."""
    out = np.zeros(len(rectangles), np.bool_)
    buffer = np.empty(samples[0] * samples[1])
    for k in range(len(rectangles)):
        out[k] = _check(heights, camera, plane, rectangles[k], p, samples, buffer)
    return out


@numba.njit(cache=True, parallel=True)
def _clear_parallel(heights, camera, plane, rectangles, p, samples, chunks):
    """:func:`_clear` on numba's threads, in ``chunks`` runs of rectangles."""
    n = len(rectangles)
    out = np.zeros(n, np.bool_)
    for chunk in numba.prange(chunks):
        buffer = np.empty(samples[0] * samples[1])
        for k in range(chunk * n // chunks, (chunk + 1) * n // chunks):
            out[k] = _check(heights, camera, plane, rectangles[k], p, samples, buffer)
    return out
