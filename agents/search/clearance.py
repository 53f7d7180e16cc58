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
        self.depth = np.ascontiguousarray(depth, dtype=np.float32)
        rows, cols = self.depth.shape
        intrinsics = np.asarray(intrinsics, np.float64)
        self.along_u, self.along_v = plane_terms(intrinsics, plane, rows, cols)
        self.camera = np.array([intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2],
                                intrinsics[1, 2]])
        self.plane = np.asarray(plane, np.float64)
        self.parameters = rule.parameters()

    def __call__(self, rectangles) -> np.ndarray:
        rectangles = np.ascontiguousarray(np.asarray(rectangles, np.float64).reshape(-1, 5))
        return _clear(self.depth, self.along_u, self.along_v, self.camera, self.plane,
                      rectangles, self.parameters, SAMPLES)


@numba.njit(cache=True, inline="always")
def _pixel_height(depth, along_u, along_v, offset, x, y):
    """Height above the table of what the pixel nearest ``(x, y)`` sees; NaN outside the
    image or without a reading."""
    u, v = int(np.floor(x + 0.5)), int(np.floor(y + 0.5))
    rows, cols = depth.shape
    if u < 0 or v < 0 or u >= cols or v >= rows:
        return np.nan
    z = depth[v, u]
    if not (z > 0 and z < np.inf):
        return np.nan
    return (along_u[u] + along_v[v]) * z + offset


@numba.njit(cache=True, inline="always")
def _on_ray(camera, plane, x, y, height):
    """Camera-frame point ``(X, Y, Z)`` where the ray of pixel ``(x, y)`` is ``height``
    above the table."""
    fx, fy, cx, cy = camera[0], camera[1], camera[2], camera[3]
    rx, ry = (x - cx) / fx, (y - cy) / fy
    t = (height - plane[3]) / (plane[0] * rx + plane[1] * ry + plane[2])
    return t * rx, t * ry, t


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


@numba.njit(cache=True)
def _hits(depth, along_u, along_v, camera, plane, centre, axis, across, extent_a, extent_b,
          spacing, height, limit, enough):
    """Whether at least ``enough`` points of a grid at most ``spacing`` apart over a
    horizontal box (``extent_a`` along ``axis``, ``extent_b`` along ``across``, camera frame,
    centred on ``centre`` and put at ``height`` above the table) see, along their pixel's
    ray, a surface above ``limit``."""
    fx, fy, cx, cy = camera[0], camera[1], camera[2], camera[3]
    samples = (int(np.ceil(extent_a / spacing)) + 1, int(np.ceil(extent_b / spacing)) + 1)
    lift = height - (plane[0] * centre[0] + plane[1] * centre[1] + plane[2] * centre[2]
                     + plane[3])
    base_x = centre[0] + lift * plane[0]
    base_y = centre[1] + lift * plane[1]
    base_z = centre[2] + lift * plane[2]
    count = 0
    for i in range(samples[0]):
        s = (i / (samples[0] - 1) - 0.5) * extent_a if samples[0] > 1 else 0.0
        for j in range(samples[1]):
            t = (j / (samples[1] - 1) - 0.5) * extent_b if samples[1] > 1 else 0.0
            px = base_x + s * axis[0] + t * across[0]
            py = base_y + s * axis[1] + t * across[1]
            pz = base_z + s * axis[2] + t * across[2]
            if pz <= 0:
                continue
            seen = _pixel_height(depth, along_u, along_v, plane[3], fx * px / pz + cx,
                                 fy * py / pz + cy)
            if seen > limit:  # False for NaN: no reading is no obstacle
                count += 1
                if count >= enough:
                    return True
    return False


@numba.njit(cache=True)
def _clear(depth, along_u, along_v, camera, plane, rectangles, p, strip):
    """The loop of :meth:`ClearanceView.__call__` (``p`` = :meth:`FingerClearance.parameters`).

    Geometry in the camera frame, heights along the table normal ``plane[:3]``: the grasp
    is placed as :func:`grasp_env.geometry.grasp_pose.rectangle_to_pose` places it, and each
    footprint is looked at along the rays through it, at its bottom and (pads) its top.
    """
    (grasp_depth, pad_floor, pad_half_height, half_open_max, opening_margin, pad_thickness,
     pad_length, palm_height, palm_half_x, palm_half_y, palm_half_z, tolerance, min_hits,
     strip_along, strip_across, quantile, pad_spacing, palm_spacing) = p
    enough = int(min_hits)
    normal = plane[:3]
    n = len(rectangles)
    out = np.zeros(n, np.bool_)
    heights = np.empty(strip[0] * strip[1])
    centre, axis, across = np.empty(3), np.empty(3), np.empty(3)
    for k in range(n):
        cx, cy, angle, width, height = rectangles[k]
        ax, ay = np.cos(angle), -np.sin(angle)  # the closing axis (rectangles.closing_direction)
        # The surface the jaws close around: the strip's high percentile, as the env reads it.
        count = 0
        for i in range(strip[0]):
            s = (i / (strip[0] - 1) - 0.5) * width * strip_along
            for j in range(strip[1]):
                t = (j / (strip[1] - 1) - 0.5) * height * strip_across
                h = _pixel_height(depth, along_u, along_v, plane[3],
                                  cx + s * ax - t * ay, cy + s * ay + t * ax)
                if h == h:
                    heights[count] = h
                    count += 1
        if count == 0:
            continue  # nothing under the rectangle: the env cannot place this grasp
        surface = _percentile(heights, count, quantile)
        # The grasp: centre and closing axis where the rectangle's rays meet the surface.
        centre[0], centre[1], centre[2] = _on_ray(camera, plane, cx, cy, surface)
        xa, ya, za = _on_ray(camera, plane, cx - 0.5 * width * ax, cy - 0.5 * width * ay,
                             surface)
        xb, yb, zb = _on_ray(camera, plane, cx + 0.5 * width * ax, cy + 0.5 * width * ay,
                             surface)
        opening = np.sqrt((xb - xa) ** 2 + (yb - ya) ** 2 + (zb - za) ** 2)
        if not opening > 0:
            continue
        axis[0], axis[1], axis[2] = (xb - xa) / opening, (yb - ya) / opening, (zb - za) / opening
        across[0] = normal[1] * axis[2] - normal[2] * axis[1]
        across[1] = normal[2] * axis[0] - normal[0] * axis[2]
        across[2] = normal[0] * axis[1] - normal[1] * axis[0]
        pad_centre = max(surface - grasp_depth, pad_floor)
        pad_bottom = pad_centre - pad_half_height
        reach = min(0.5 * (opening + opening_margin), half_open_max) + 0.5 * pad_thickness
        blocked = False
        for side in (-1.0, 1.0):
            foot = centre + side * reach * axis
            for level in (pad_bottom, pad_bottom + 2 * pad_half_height):
                if not blocked and _hits(depth, along_u, along_v, camera, plane, foot, axis,
                                         across, pad_thickness, pad_length, pad_spacing, level,
                                         pad_bottom + tolerance, enough):
                    blocked = True
        if not blocked:
            palm_bottom = pad_centre + palm_height - palm_half_z
            blocked = _hits(depth, along_u, along_v, camera, plane, centre, axis, across,
                            2 * palm_half_x, 2 * palm_half_y, palm_spacing, palm_bottom,
                            palm_bottom + tolerance, enough)
        out[k] = not blocked
    return out
