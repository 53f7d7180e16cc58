"""The search area (the paper's patch image I), found from the depth image alone.

The table is the dominant plane in the depth image: fit it with a seeded,
vectorised RANSAC plus a least-squares refinement, keep the pixels clearly
above it, drop the blobs too small to be objects (sensor-noise specks), and
take the bounding box of the rest plus a margin. With nothing above the table
the area falls back to the whole valid image (the grasp then misses, but the
search never crashes).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np


@dataclass(frozen=True)
class AreaConfig:
    """How the search area is found.

    Attributes:
        min_height: Pixels higher than this above the table (metres) belong to objects.
            Kinect noise at 0.8 m is ~2 mm, so 8 mm is well clear of it.
        max_height: Pixels higher than this (metres) are ignored (e.g. the arm).
        inlier_distance: RANSAC inlier band around the plane (metres).
        iterations: RANSAC plane hypotheses, evaluated in one batch.
        stride: Pixel stride of the subsample the plane is fitted on.
        score_points: Hypotheses are ranked on an evenly spaced subset of at most this many
            of those points (the winner is then refined on all of them): the ranking only
            needs the inlier fraction, which a thousand points estimate to a few percent.
        min_pixels: Connected blobs (8-connected) smaller than this are noise, not objects
            (the 1-5 px specks of sensor noise). No morphological opening comes first: it
            would erase thin parts (scissor blades, a comb's teeth).
        margin: Pixels added around the objects' bounding box.
        seed: Seed of the RANSAC sampler (the same depth gives the same area).
    """

    min_height: float = 0.008
    max_height: float = 0.30
    inlier_distance: float = 0.004
    iterations: int = 64
    stride: int = 8
    score_points: int = 1200
    min_pixels: int = 20
    margin: int = 8
    seed: int = 0

    def __post_init__(self):
        if not 0 < self.min_height < self.max_height:
            raise ValueError(
                f"AreaConfig needs 0 < min_height < max_height, got {self.min_height}, "
                f"{self.max_height}"
            )
        if self.inlier_distance <= 0:
            raise ValueError(f"AreaConfig.inlier_distance must be > 0, got {self.inlier_distance}")
        for name in ("iterations", "stride", "score_points", "min_pixels"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"AreaConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.margin < 0:
            raise ValueError(f"AreaConfig.margin must be >= 0, got {self.margin}")


@dataclass(frozen=True)
class SearchArea:
    """Inclusive pixel box ``[x0, x1] x [y0, y1]`` of grasp centres, full-image pixels.

    Attributes:
        x0, y0, x1, y1: Box corners (inclusive).
        mask: ``(H, W)`` bool, pixels on objects (all False when none was found).
        found: Whether anything above the table was found.
        plane: Table plane ``(a, b, c, d)`` in the camera frame, ``a x + b y + c z + d = 0``
            with unit normal and ``d > 0`` (the camera side is positive), or None.
    """

    x0: int
    y0: int
    x1: int
    y1: int
    mask: np.ndarray | None = None
    found: bool = False
    plane: np.ndarray | None = None

    def __post_init__(self):
        if self.x1 < self.x0 or self.y1 < self.y0:
            raise ValueError(f"empty search area {self.bounds}")

    @property
    def bounds(self) -> tuple[int, int, int, int]:
        """``(x0, y0, x1, y1)``, inclusive."""
        return self.x0, self.y0, self.x1, self.y1

    @property
    def width(self) -> int:
        """Number of pixel columns."""
        return self.x1 - self.x0 + 1

    @property
    def height(self) -> int:
        """Number of pixel rows."""
        return self.y1 - self.y0 + 1

    def grown_to(self, min_size: int, image_shape) -> SearchArea:
        """The area grown symmetrically to at least ``min_size`` pixels a side, inside the image."""
        rows, cols = image_shape[:2]
        x0, x1 = _grow_interval(self.x0, self.x1, min_size, cols)
        y0, y1 = _grow_interval(self.y0, self.y1, min_size, rows)
        return SearchArea(x0, y0, x1, y1, self.mask, self.found, self.plane)

    def padded_bounds(self, pad: int, image_shape) -> tuple[int, int, int, int]:
        """Inclusive box grown by ``pad`` pixels and clipped to the image."""
        rows, cols = image_shape[:2]
        return (
            max(self.x0 - pad, 0),
            max(self.y0 - pad, 0),
            min(self.x1 + pad, cols - 1),
            min(self.y1 + pad, rows - 1),
        )


def _grow_interval(lo: int, hi: int, size: int, limit: int) -> tuple[int, int]:
    missing = size - (hi - lo + 1)
    if missing <= 0:
        return lo, hi
    lo -= missing // 2
    hi += missing - missing // 2
    shift = max(0, -lo) - max(0, hi - (limit - 1))
    return max(lo + shift, 0), min(hi + shift, limit - 1)


def fit_plane_ransac(points: np.ndarray, inlier_distance: float, iterations: int, rng,
                     score_points: int | None = None):
    """Dominant plane of ``(N, 3)`` points: batched RANSAC, then least squares on the inliers.

    The hypotheses are ranked on every ``ceil(N / score_points)``-th point (all points for
    None); the least-squares refinement uses the best one's inliers among all points.

    Returns:
        ``(4,)`` plane ``(a, b, c, d)`` with unit normal and ``d >= 0``, or None when
        there are too few points or only degenerate samples.
    """
    if len(points) < 3:
        return None
    triples = rng.integers(0, len(points), size=(iterations, 3))
    every = 1 if score_points is None else max(1, -(-len(points) // int(score_points)))
    points = np.ascontiguousarray(points, dtype=np.float64)
    normal, offset = _ransac(points, triples, float(inlier_distance), every)
    if not np.isfinite(offset):
        return None
    if offset < 0:
        normal, offset = -normal, -offset
    return np.append(normal, offset)


@numba.njit(cache=True)
def _ransac(points, triples, inlier_distance, every):
    """The loops of :func:`fit_plane_ransac`: hypotheses from the point ``triples``, ranked by
    their inliers among every ``every``-th point; the best refined by least squares (the
    normal of least variance of its inliers). ``offset`` is NaN when nothing fits."""
    best_count, best = -1, np.zeros(4)
    plane = np.zeros(4)
    for h in range(len(triples)):
        a, b, c = points[triples[h, 0]], points[triples[h, 1]], points[triples[h, 2]]
        normal = np.cross(b - a, c - a)
        norm = np.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
        if not norm > 1e-12:
            continue
        plane[:3] = normal / norm
        plane[3] = -(plane[0] * a[0] + plane[1] * a[1] + plane[2] * a[2])
        count = 0
        for i in range(0, len(points), every):
            count += _distance(plane, points, i) < inlier_distance
        if count > best_count:
            best_count, best = count, plane.copy()
    if best_count < 0:
        return best[:3], np.nan
    inliers = np.array([i for i in range(len(points))
                        if _distance(best, points, i) < inlier_distance])
    if len(inliers) < 3:
        return best[:3], np.nan
    support = points[inliers]
    centroid = support.sum(axis=0) / len(support)
    centred = support - centroid
    normal = np.linalg.eigh(centred.T @ centred)[1][:, 0]  # ascending: least variance first
    return normal, -(normal[0] * centroid[0] + normal[1] * centroid[1]
                     + normal[2] * centroid[2])


@numba.njit(cache=True, inline="always")
def _distance(plane, points, i):
    """|distance| of point ``i`` from ``plane`` (a, b, c, d)."""
    return abs(plane[0] * points[i, 0] + plane[1] * points[i, 1] + plane[2] * points[i, 2]
               + plane[3])


def plane_terms(intrinsics: np.ndarray, plane: np.ndarray, rows: int, cols: int):
    """Per-column and per-row float32 terms of the height of pixel (v, u) above the plane.

    height = (along_u[u] + along_v[v]) z + d: the signed distance (metres, camera side
    positive) of the pixel's 3D point.
    """
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    # n . (z (u - cx) / fx, z (v - cy) / fy, z) + d, separable in u and v.
    along_u = (plane[0] * (np.arange(cols) - cx) / fx).astype(np.float32)
    along_v = (plane[1] * (np.arange(rows) - cy) / fy + plane[2]).astype(np.float32)
    return along_u, along_v


@numba.njit(cache=True)
def _raised_pixels(depth, along_u, along_v, offset, low, high):
    """uint8 mask of valid pixels whose height (see :func:`plane_terms`) is in ``(low, high)``.

    One float32 pass over the image (a depth is valid when finite and > 0), plus whether
    each row and each column has such a pixel.
    """
    rows, cols = depth.shape
    raised = np.zeros((rows, cols), np.uint8)
    any_row = np.zeros(rows, np.bool_)
    any_col = np.zeros(cols, np.bool_)
    for v in range(rows):
        for u in range(cols):
            z = depth[v, u]
            height = (along_u[u] + along_v[v]) * z + offset
            if z > 0 and z < np.inf and height > low and height < high:
                raised[v, u] = 1
                any_row[v] = True
                any_col[u] = True
    return raised, any_row, any_col


def _valid(depth: np.ndarray) -> np.ndarray:
    """Pixels with a depth reading: finite and > 0."""
    return np.isfinite(depth) & (depth > 0)


def _object_pixels(depth, intrinsics, config: AreaConfig):
    """``(mask, plane, box)``: the pixels of objects standing on the table, the table plane
    (or None) and the mask's inclusive ``(x0, y0, x1, y1)`` bounding box (None when empty)."""
    rows, cols = depth.shape
    sub = depth[:: config.stride, :: config.stride]
    sub_v, sub_u = np.nonzero(_valid(sub))  # row-major, as a boolean mask orders them
    z = sub[sub_v, sub_u].astype(np.float64)
    u, v = sub_u * config.stride, sub_v * config.stride
    x = (u - intrinsics[0, 2]) / intrinsics[0, 0] * z
    y = (v - intrinsics[1, 2]) / intrinsics[1, 1] * z
    points = np.stack([x, y, z], axis=1)
    rng = np.random.default_rng(config.seed)
    plane = fit_plane_ransac(points, config.inlier_distance, config.iterations, rng,
                             config.score_points)
    mask = np.zeros((rows, cols), dtype=bool)
    if plane is None:
        return mask, None, None
    opened, any_row, any_col = _raised_pixels(
        depth, *plane_terms(intrinsics, plane, rows, cols), np.float32(plane[3]),
        np.float32(config.min_height), np.float32(config.max_height))
    rows_on, cols_on = np.flatnonzero(any_row), np.flatnonzero(any_col)
    if len(rows_on) == 0:
        return mask, plane, None
    # Label only the bounding box of the candidate pixels: cheaper than the whole image.
    y0, x0 = rows_on[0], cols_on[0]
    box = np.s_[y0 : rows_on[-1] + 1, x0 : cols_on[-1] + 1]
    _, labels, stats, _ = cv2.connectedComponentsWithStats(opened[box], connectivity=8)
    big = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= config.min_pixels)
    big = big[big != 0]  # label 0 is the background
    if len(big) == 0:
        return mask, plane, None
    mask[box] = np.isin(labels, big)
    # The mask's bounding box is the union of its components' boxes.
    left, top = stats[big, cv2.CC_STAT_LEFT], stats[big, cv2.CC_STAT_TOP]
    right = left + stats[big, cv2.CC_STAT_WIDTH] - 1
    bottom = top + stats[big, cv2.CC_STAT_HEIGHT] - 1
    return mask, plane, (int(x0 + left.min()), int(y0 + top.min()), int(x0 + right.max()),
                         int(y0 + bottom.max()))


def find_search_area(depth, intrinsics, config: AreaConfig | None = None) -> SearchArea:
    """Search area of one depth image: objects' bounding box plus margin, or the valid image.

    Args:
        depth: ``(H, W)`` metres, 0 (or non-finite) where the sensor has no reading.
        intrinsics: ``(3, 3)`` pinhole matrix.
        config: Thresholds; defaults to :class:`AreaConfig`.
    """
    config = config or AreaConfig()
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {depth.shape}")
    intrinsics = np.asarray(intrinsics, dtype=np.float64)
    mask, plane, box = _object_pixels(depth, intrinsics, config)
    if box is not None:
        x0, y0, x1, y1 = SearchArea(*box, mask, True, plane).padded_bounds(config.margin,
                                                                           depth.shape)
        return SearchArea(x0, y0, x1, y1, mask, True, plane)
    valid = _valid(depth)
    if not valid.any():
        rows, cols = depth.shape
        return SearchArea(0, 0, cols - 1, rows - 1, mask, False, plane)
    ys = np.flatnonzero(valid.any(axis=1))
    xs = np.flatnonzero(valid.any(axis=0))
    return SearchArea(int(xs[0]), int(ys[0]), int(xs[-1]), int(ys[-1]), mask, False, plane)
