"""Finger clearance: can the open gripper come down to a candidate's grasp height?

An evaluator scores the 24 x 24 patch inside a rectangle; it never sees the ground
where the open pads come down beside it. In clutter that ground is often a neighbour,
and the descent stops on it. Grasp planners check this before they score (Dex-Net's and
VGN's collision checks); this is that check on the depth image alone, with the robot's
hand (a :class:`grasp_env.hand.HandGeometry`: the default robot's, or
``FingerClearance(hand)`` / :meth:`FingerClearance.for_robot` for another).

For a rectangle it predicts what the grasp script will do, by the grasp rule of
:mod:`grasp_env.hand` (its numba kernel, :mod:`grasp_env.hand_kernel`): the surface height
read from the rectangle's central strip (the env's samples, rounding and percentile: fewer
samples move that percentile by centimetres where the strip straddles an edge), the grasp
placed where the rectangle's rays meet that height, the pads the hand's ``grasp_depth``
below it (never below its pad floor), the jaws opened as
:meth:`~grasp_env.hand.HandGeometry.half_opening` says. The rectangle is clear when
no more than one sample of either pad's footprint, nor of the palm's, lies under a
surface above that pad's (palm's) bottom.

"Under" is read from a top view of the depth image: every pixel's 3-D point, binned by
where it stands on the table plane (2 mm cells, the highest point of each). Looking along
the camera rays instead would mistake the object being grasped for an obstacle wherever
the view is slanted: a pad beside its far side is hidden behind its top, and the ray past
a pad beside its near side runs on into its flank. A cell nothing was seen in (a shadow,
a Kinect hole, the far side of a tall object) is no obstacle; a strip without depth is no
grasp (the env could not place it), and neither is a rectangle wider than the jaws open.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from grasp_env import hand_kernel
from grasp_env.gripper import gripper_geometry
from grasp_env.hand import SAMPLES, HandGeometry
from grasp_env.util.threads import SCORING_WORKERS, run_parts

# Footprint sample spacing (metres): a pad's grid finds a 1 cm scissor blade, the palm's
# (which only tall neighbours reach) anything 1.5 cm wide.
PAD_SPACING = 0.006
PALM_SPACING = 0.015
# Top-view cells (metres): a pixel of a Kinect 0.8 m away covers 1.5 mm of the table.
TOP_VIEW_CELL = 0.002
# Points this far (metres) above or below the table are left out of the top view (the
# floor, the arm); and it spans at most this many cells a side (the cells grow beyond).
TOP_VIEW_HEIGHT_RANGE = 0.5
TOP_VIEW_MAX_CELLS = 2048
# With bounds, the check reads the pixels of neighbours up to this tall (metres; the search
# area's own height limit) around the rectangles.
NEIGHBOUR_HEIGHT = 0.3
# Batches this large are split over the scoring workers, as the patch features are.
PARALLEL_MIN_RECTANGLES = 512


class ClearanceParameters(NamedTuple):
    """The numbers the kernels read (:meth:`FingerClearance.parameters`), by name: a numba
    named tuple of floats (metres but ``min_hits`` and the fractions)."""

    grasp_depth: float
    pad_floor: float
    pad_half_height: float
    max_opening: float
    opening_margin: float
    pad_thickness: float
    pad_length: float
    palm_height: float
    palm_half_x: float
    palm_half_y: float
    palm_half_z: float
    tolerance: float
    min_hits: float


class SampleCounts(NamedTuple):
    """Sample grids (along, across the closing axis) of the surface strip, a pad's
    footprint and the palm's (:meth:`FingerClearance.sample_counts`)."""

    strip_along: int
    strip_across: int
    pad_along: int
    pad_across: int
    palm_along: int
    palm_across: int


@dataclass(frozen=True)
class FingerClearance:
    """The clearance rule for one hand.

    Attributes:
        gripper: The hand (:class:`~grasp_env.hand.HandGeometry`); None = the
            default robot's (read on first use).
        tolerance: Heights up to this far above a pad's (or the palm's) bottom count as
            clear: Kinect depth noise at 0.8 m is ~2 mm. (The grasp script calls a descent
            blocked when it stops 8 mm short; a surface that far up would already stop
            it, so the check is the stricter of the two.)
        min_hits: A footprint is blocked when at least this many of its samples lie under a
            surface too high, so that one speckle does not veto a grasp.
    """

    gripper: HandGeometry | None = None
    tolerance: float = 0.004
    min_hits: int = 2

    def __post_init__(self):
        if not isinstance(self.tolerance, int | float) or not np.isfinite(self.tolerance) \
                or self.tolerance < 0:
            raise ValueError(f"clearance tolerance must be >= 0 metres, got {self.tolerance!r}")
        if isinstance(self.min_hits, bool) or not isinstance(self.min_hits, int | float) \
                or int(self.min_hits) != self.min_hits or self.min_hits < 1:
            raise ValueError(f"clearance min_hits must be an integer >= 1, got {self.min_hits!r}")
        if self.gripper is not None and not isinstance(self.gripper, HandGeometry):
            raise ValueError(f"clearance gripper must be a HandGeometry, got {self.gripper!r}")

    @classmethod
    def for_robot(cls, robot: str, **kwargs) -> FingerClearance:
        """The rule for the hand of the robot registered as ``robot``
        (:func:`grasp_env.robots.make_robot`; loads its model)."""
        from grasp_env.robots import make_robot

        return cls(make_robot(robot).hand, **kwargs)

    def geometry(self) -> HandGeometry:
        """The hand's sizes and grasp rule."""
        return self.gripper if self.gripper is not None else gripper_geometry()

    def parameters(self) -> ClearanceParameters:
        """The numbers :func:`_check` reads."""
        g = self.geometry()
        return ClearanceParameters(
            grasp_depth=float(g.grasp_depth), pad_floor=float(g.pad_floor),
            pad_half_height=float(g.pad_height / 2), max_opening=float(g.max_opening),
            opening_margin=float(g.opening_margin), pad_thickness=float(g.pad_thickness),
            pad_length=float(g.pad_length), palm_height=float(g.palm_height),
            palm_half_x=float(g.palm_half_size[0]), palm_half_y=float(g.palm_half_size[1]),
            palm_half_z=float(g.palm_half_size[2]), tolerance=float(self.tolerance),
            min_hits=float(self.min_hits))

    def sample_counts(self) -> SampleCounts:
        """Sample grids (along, across) of the strip, a pad's footprint and the palm's; the
        footprints' samples at most their spacing apart."""
        g = self.geometry()

        def grid(a, b, spacing):
            return [int(np.ceil(a / spacing)) + 1, int(np.ceil(b / spacing)) + 1]

        return SampleCounts(*(int(n) for n in (
            *SAMPLES, *grid(g.pad_thickness, g.pad_length, PAD_SPACING),
            *grid(2 * g.palm_half_size[0], 2 * g.palm_half_size[1], PALM_SPACING))))

    def lowest_limit(self) -> float:
        """The lowest height (metres) a footprint is held to: a pad at the floor's bottom,
        plus the tolerance."""
        g = self.geometry()
        return float(g.pad_floor - g.pad_height / 2 + self.tolerance)

    def reach(self) -> float:
        """How far (metres, on the table) a footprint reaches from a grasp's centre."""
        return self.geometry().footprint_reach

    def view(self, depth: np.ndarray, intrinsics: np.ndarray, plane,
             bounds=None) -> ClearanceView | None:
        """The check on one depth image whose table is ``plane`` (camera frame, as
        :class:`~agents.search.area.SearchArea` gives it), for rectangles that lie inside
        ``bounds`` (inclusive pixels ``(x0, y0, x1, y1)``; None: anywhere in the image);
        None without a plane."""
        if plane is None:
            return None
        return ClearanceView(self, depth, intrinsics, np.asarray(plane, dtype=np.float64),
                             bounds)


class ClearanceView:
    """:class:`FingerClearance` on one depth image: ``view(rectangles) -> (N,) bool``,
    True where the gripper can come down to the rectangle's grasp height (rectangles in
    full-image pixels)."""

    def __init__(self, rule: FingerClearance, depth, intrinsics, plane, bounds=None):
        depth = np.ascontiguousarray(depth, dtype=np.float32)
        intrinsics = np.asarray(intrinsics, np.float64)
        self.plane = np.asarray(plane, np.float64)
        self.camera = np.array([intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2],
                                intrinsics[1, 2]])
        self.basis = _table_basis(self.plane[:3])
        self.bounds = _pixels_seen(depth.shape, bounds, rule.reach(), self.camera,
                                   float(self.plane[3]))
        self.heights, self.top, self.top_frame = _views(depth, self.camera, self.plane,
                                                        self.basis, self.bounds,
                                                        rule.lowest_limit())
        self.parameters = rule.parameters()
        self.samples = rule.sample_counts()

    def surface_heights(self, rectangles) -> np.ndarray:
        """``(N,)`` height above the table (metres) of the surface each rectangle's jaws close
        around, as the env reads it (NaN where its strip has no reading)."""
        return hand_kernel.strip_surfaces(self.heights, _checked(rectangles), 0, 0, -np.inf,
                                          hand_kernel.QUANTILE)

    def __call__(self, rectangles) -> np.ndarray:
        rectangles = _checked(rectangles)
        arguments = (self.heights, self.top, self.top_frame, self.camera, self.plane,
                     self.basis, rectangles, self.parameters, self.samples)
        out = np.zeros(len(rectangles), np.bool_)
        # Interleaved parts, one per scoring worker: neighbouring rectangles are blocked (and
        # cheap) together, so contiguous halves would not balance.
        parts = SCORING_WORKERS if len(rectangles) >= PARALLEL_MIN_RECTANGLES else 1
        run_parts(lambda first, stop: _clear(*arguments, out, first, parts), range(parts + 1))
        return out


def _checked(rectangles) -> np.ndarray:
    """``(N, 5)`` contiguous float64 rectangles; ValueError when any is not finite."""
    rectangles = np.ascontiguousarray(np.asarray(rectangles, np.float64).reshape(-1, 5))
    if not np.all(np.isfinite(rectangles)):
        raise ValueError("clearance: rectangles must be finite [cx, cy, angle, width, height]")
    return rectangles


def _pixels_seen(shape, bounds, reach: float, camera, table_distance: float):
    """The pixels the check reads for rectangles that lie inside ``bounds``: those grown by
    the footprints' reach, in pixels of a neighbour :data:`NEIGHBOUR_HEIGHT` tall (nearer
    the camera, so bigger), within the image."""
    rows, cols = shape
    if bounds is None:
        return (0, 0, cols - 1, rows - 1)
    x0, y0, x1, y1 = (int(b) for b in bounds)
    nearest = max(table_distance - NEIGHBOUR_HEIGHT, 0.05)

    def grow(focal, centre, low, high):
        # The footprints' reach, plus the parallax of a tall neighbour's top: off the
        # optical axis it shows up this much further out than its foot.
        off_axis = max(abs(low - centre), abs(high - centre))
        return int(np.ceil((focal * reach + off_axis * NEIGHBOUR_HEIGHT) / nearest)) + 1

    gx, gy = grow(camera[0], camera[2], x0, x1), grow(camera[1], camera[3], y0, y1)
    return (max(x0 - gx, 0), max(y0 - gy, 0), min(x1 + gx, cols - 1), min(y1 + gy, rows - 1))


def _table_basis(normal: np.ndarray) -> np.ndarray:
    """``(2, 3)`` orthonormal axes of the table plane (camera frame)."""
    seed = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = seed - (seed @ normal) * normal
    first /= np.linalg.norm(first)
    return np.stack([first, np.cross(normal, first)])


def _views(depth, camera, plane, basis, bounds, lowest: float):
    """The height map (every pixel's height above the table inside ``bounds``, NaN without a
    reading or outside) and the top view of those pixels (the highest point seen in each
    table cell, NaN where none was) with its frame ``(x0, y0, cell)``: cell ``(i, j)`` holds
    the points whose table coordinates (``basis @ point``) lie in
    ``[x0 + j cell, x0 + (j + 1) cell) x [y0 + i cell, y0 + (i + 1) cell)``. The top view
    holds only points above ``lowest``, the lowest limit a footprint is held to: nothing
    lower can block, and the table's own pixels, most of the image, need no binning."""
    heights = np.full(depth.shape, np.nan, np.float32)
    low, high = _deproject(depth, camera, plane, basis, *bounds, lowest, heights)
    if not np.all(np.isfinite(low)):
        return heights, np.full((1, 1), np.nan, np.float32), np.array([0.0, 0.0, 1.0])
    span = float(np.max(high - low))
    cell = max(TOP_VIEW_CELL, span / (TOP_VIEW_MAX_CELLS - 2))
    # Cells on a fixed lattice (multiples of the cell size), so that which pixels the view
    # holds does not move the cell boundaries.
    low = np.floor(low / cell) * cell
    frame = np.array([low[0], low[1], cell])
    shape = (int((high[1] - low[1]) / cell) + 1, int((high[0] - low[0]) / cell) + 1)
    return heights, _top_view(depth, heights, camera, basis, *bounds, lowest, frame,
                              *shape), frame


@numba.njit(cache=True, inline="always")
def _raised(h, lowest):
    """Whether a point of height ``h`` goes into the top view (False for NaN)."""
    return h > lowest and h <= TOP_VIEW_HEIGHT_RANGE


@numba.njit(cache=True)
def _deproject(depth, camera, plane, basis, u0, v0, u1, v1, lowest, heights):
    """Fill ``heights`` inside the inclusive pixel box with each pixel's height above the
    table; returns the lowest and highest table coordinates of the points
    :func:`_raised` keeps (inf and -inf when there are none)."""
    fx, fy, cx, cy = camera[0], camera[1], camera[2], camera[3]
    low = np.full(2, np.inf)
    high = np.full(2, -np.inf)
    for v in range(v0, v1 + 1):
        for u in range(u0, u1 + 1):
            z = depth[v, u]
            if not (z > 0 and z < np.inf):
                continue
            x, y = (u - cx) / fx * z, (v - cy) / fy * z
            h = plane[0] * x + plane[1] * y + plane[2] * z + plane[3]
            heights[v, u] = h
            if _raised(h, lowest):
                for k in range(2):
                    coord = basis[k, 0] * x + basis[k, 1] * y + basis[k, 2] * z
                    low[k] = min(low[k], coord)
                    high[k] = max(high[k], coord)
    return low, high


@numba.njit(cache=True)
def _top_view(depth, heights, camera, basis, u0, v0, u1, v1, lowest, frame, rows, cols):
    """The highest of the points in each table cell (see :func:`_views`)."""
    fx, fy, cx, cy = camera[0], camera[1], camera[2], camera[3]
    top = np.full((rows, cols), np.nan, np.float32)
    x0, y0, cell = frame[0], frame[1], frame[2]
    for v in range(v0, v1 + 1):
        for u in range(u0, u1 + 1):
            h = heights[v, u]
            if not _raised(h, lowest):
                continue
            z = depth[v, u]
            x, y = (u - cx) / fx * z, (v - cy) / fy * z
            j = int((basis[0, 0] * x + basis[0, 1] * y + basis[0, 2] * z - x0) / cell)
            i = int((basis[1, 0] * x + basis[1, 1] * y + basis[1, 2] * z - y0) / cell)
            if 0 <= i < rows and 0 <= j < cols and not top[i, j] >= h:
                top[i, j] = h
    return top


@numba.njit(cache=True, inline="always")
def _on_ray(camera, plane, x, y, height):
    """Camera-frame point ``(X, Y, Z)`` where the ray of pixel ``(x, y)`` is ``height``
    above the table."""
    rx, ry = (x - camera[2]) / camera[0], (y - camera[3]) / camera[1]
    slope = plane[0] * rx + plane[1] * ry + plane[2]
    if slope == 0:  # a ray parallel to the table never reaches that height
        return np.nan, np.nan, np.nan
    t = (height - plane[3]) / slope
    return t * rx, t * ry, t




@numba.njit(cache=True, inline="always")
def _blocked(top, frame, centre_x, centre_y, axis_x, axis_y, extent_a, extent_b, samples_a,
             samples_b, limit, enough):
    """Whether at least ``enough`` points of a ``samples_a x samples_b`` grid over a box on
    the table (table coordinates: centre, unit ``axis``, ``extent_a`` along it, ``extent_b``
    across it) lie in top-view cells whose highest point is above ``limit``."""
    x0, y0, cell = frame[0], frame[1], frame[2]
    rows, cols = top.shape
    count = 0
    for i in range(samples_a):
        s = (i / (samples_a - 1) - 0.5) * extent_a if samples_a > 1 else 0.0
        for j in range(samples_b):
            t = (j / (samples_b - 1) - 0.5) * extent_b if samples_b > 1 else 0.0
            x = centre_x + s * axis_x - t * axis_y
            y = centre_y + s * axis_y + t * axis_x
            c, r = int(np.floor((x - x0) / cell)), int(np.floor((y - y0) / cell))
            if 0 <= r < rows and 0 <= c < cols and top[r, c] > limit:  # NaN: nothing seen
                count += 1
                if count >= enough:
                    return True
    return False


@numba.njit(cache=True, inline="always")
def _check(heights, top, frame, camera, plane, basis, rectangle, p, samples, buffer):
    """Whether one rectangle is clear (see the module docstring; ``p``: a
    :class:`ClearanceParameters`, ``samples``: a :class:`SampleCounts`)."""
    max_opening, pad_thickness, tolerance = p.max_opening, p.pad_thickness, p.tolerance
    surface = hand_kernel.strip_surface(heights, rectangle, 0, 0, -np.inf,
                                        hand_kernel.QUANTILE, buffer)
    if not surface == surface:
        return False  # nothing under the rectangle: the env cannot place this grasp
    cx, cy, angle, width = rectangle[0], rectangle[1], rectangle[2], rectangle[3]
    ax, ay = np.cos(angle), -np.sin(angle)  # the closing axis (rectangles.closing_direction)
    # The grasp: centre and closing axis where the rectangle's rays meet the surface, in
    # table coordinates.
    x, y, z = _on_ray(camera, plane, cx, cy, surface)
    xa, ya, za = _on_ray(camera, plane, cx - 0.5 * width * ax, cy - 0.5 * width * ay, surface)
    xb, yb, zb = _on_ray(camera, plane, cx + 0.5 * width * ax, cy + 0.5 * width * ay, surface)
    centre_x = basis[0, 0] * x + basis[0, 1] * y + basis[0, 2] * z
    centre_y = basis[1, 0] * x + basis[1, 1] * y + basis[1, 2] * z
    dx, dy, dz = xb - xa, yb - ya, zb - za
    along_x = basis[0, 0] * dx + basis[0, 1] * dy + basis[0, 2] * dz
    along_y = basis[1, 0] * dx + basis[1, 1] * dy + basis[1, 2] * dz
    opening = np.sqrt(along_x**2 + along_y**2)  # both ends at one height: all of it lies flat
    if not opening > 0 or hand_kernel.too_wide(opening, max_opening):
        return False  # the env refuses a grasp wider than the jaws open (too_wide)
    axis_x, axis_y = along_x / opening, along_y / opening
    pad_centre = hand_kernel.grasp_height(surface, p.grasp_depth, p.pad_floor)
    pad_bottom = pad_centre - p.pad_half_height
    reach = hand_kernel.pad_reach(opening, p.opening_margin, max_opening, pad_thickness)
    for side in (-1.0, 1.0):
        if _blocked(top, frame, centre_x + side * reach * axis_x, centre_y + side * reach * axis_y,
                    axis_x, axis_y, pad_thickness, p.pad_length, samples.pad_along,
                    samples.pad_across, pad_bottom + tolerance, p.min_hits):
            return False
    palm_bottom = pad_centre + p.palm_height - p.palm_half_z
    return not _blocked(top, frame, centre_x, centre_y, axis_x, axis_y, 2 * p.palm_half_x,
                        2 * p.palm_half_y, samples.palm_along, samples.palm_across,
                        palm_bottom + tolerance, p.min_hits)


@numba.njit(cache=True, nogil=True)
def _clear(heights, top, frame, camera, plane, basis, rectangles, p, samples, out, first,
           stride):
    """``out[k]`` = :func:`_check` of rectangles ``k = first, first + stride, ...``."""
    buffer = np.empty(samples.strip_along * samples.strip_across)
    for k in range(first, len(rectangles), stride):
        out[k] = _check(heights, top, frame, camera, plane, basis, rectangles[k], p, samples,
                        buffer)
