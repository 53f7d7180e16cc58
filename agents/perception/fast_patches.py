"""The fast path of :func:`agents.perception.patches.patch_features` (``fast=True``): whole
batches in a few compiled calls.

The patches are those of the reference path (same grid anchoring, same rounded centres, see
:mod:`agents.perception.patches`), computed differently. Per anti-aliasing blur, one crop of the map
is blurred; then dense (angle, size) groups get their grids resampled in one parallel call
and their windows copied out in another, and sparse groups (few rectangles spread wide) have
their patch pixels sampled directly in a third. The geometry of every group is computed with
array operations over the whole batch, so a layer with dozens of groups costs no more Python
than one with a single group.
"""

from __future__ import annotations

import cv2
import numpy as np

from agents.perception import spec
from agents.perception.patch_kernel import (
    WINDOW_COST_SAMPLES,
    copy_windows,
    covered_spans,
    sample_grids,
    sample_patches,
)
from agents.perception.sampling import antialias_sigma, blur_crop_bounds
from grasp_env.geometry.rectangles import closing_direction

PATCH = spec.PATCH_SIZE
# A dense group costs its grid's nodes plus WINDOW_COST_SAMPLES per rectangle, a sparse one
# 576 samples per rectangle.


def _source(channels: np.ndarray) -> np.ndarray:
    """``(H, W, 8)`` float32: the 7 channels and the depth validity (what is resampled)."""
    valid = (channels[..., spec.DEPTH_CHANNEL] > 0).astype(np.float32)
    return np.ascontiguousarray(np.concatenate([channels.astype(np.float32, copy=False),
                                                valid[..., None]], axis=2))


def _blurred_crop(source: np.ndarray, sigma: float, low, high):
    """``source`` blurred with ``sigma`` over ``[low, high)`` (x, y), and the crop's corner.

    The crop is :func:`agents.perception.sampling.blur_crop_bounds`, so inside ``[low, high)``
    it equals the blurred whole map. A region that misses the map gives a 2x2 map of zeros far away.
    """
    rows, cols = source.shape[:2]
    bounds = blur_crop_bounds(sigma, low[0], low[1], high[0], high[1], cols, rows)
    if bounds is None:
        return np.zeros((2, 2, source.shape[2]), np.float32), (-(10**9), -(10**9))
    x0, y0, x1, y1 = bounds
    crop = source[y0:y1, x0:x1]
    if sigma > 0:
        crop = cv2.GaussianBlur(crop, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    # The kernels need 2 x 2 pixels; a zero pad reads as the outside of the map does.
    pad = ((0, max(0, 2 - crop.shape[0])), (0, max(0, 2 - crop.shape[1])), (0, 0))
    return np.ascontiguousarray(np.pad(crop, pad) if any(p[1] for p in pad) else crop), (x0, y0)


class _BatchGeometry:
    """Grid placement of every rectangle and every group, computed over the whole batch.

    ``order`` sorts the rectangles by group; group ``g`` is ``order[bounds[g]:bounds[g+1]]``.
    """

    def __init__(self, rectangles: np.ndarray, order: np.ndarray, bounds: np.ndarray,
                 origin: np.ndarray):
        self.origin = origin  # the map's pixel (0, 0) in the image the grids are anchored to
        self.order = order
        self.bounds = bounds
        r = rectangles[self.order]
        along = closing_direction(r[:, 2])
        across = np.stack([-along[:, 1], along[:, 0]], axis=1)
        self.step_x = along * (r[:, 3:4] / PATCH)  # image step of one grid node along x
        self.step_y = across * (r[:, 4:5] / PATCH)
        # Image pixel centre p (map pixel p - origin) sits at grid coordinate
        # frame @ (p + 0.5), frame = the rows along * 24 / width and across * 24 / height (the
        # reference path's arithmetic, so centres round alike); grid node g lies at image
        # point inv(frame) @ (g + 0.5) - 0.5.
        frame = np.stack([along * (PATCH / r[:, 3:4]), across * (PATCH / r[:, 4:5])], axis=1)
        centre_grid = np.einsum("nij,nj->ni", frame, r[:, 0:2] + origin + 0.5)
        self.start = np.rint(centre_grid - PATCH / 2).astype(np.int64)  # column, row
        starts = self.bounds[:-1]
        self.lo = np.minimum.reduceat(self.start, starts, axis=0)
        self.hi = np.maximum.reduceat(self.start, starts, axis=0) + PATCH
        self.shape = np.ascontiguousarray((self.hi - self.lo)[:, ::-1])  # rows, columns
        self.sizes = np.diff(self.bounds)
        self.group_of_sorted = np.repeat(np.arange(len(self.sizes)), self.sizes)
        self.first_of_group = starts
        self.sigma = antialias_sigma(r[starts, 3], r[starts, 4])

    def point(self, grid_xy: np.ndarray, members: np.ndarray) -> np.ndarray:
        """Map point of grid node ``grid_xy`` in the frame of sorted rectangle ``members``."""
        g = grid_xy + 0.5
        return (g[:, 0:1] * self.step_x[members] + g[:, 1:2] * self.step_y[members] - 0.5
                - self.origin)

    def patch_geometry(self, members: np.ndarray) -> np.ndarray:
        """``(n, 6)``: image point of patch pixel (0, 0) and the steps, sorted rectangles."""
        first = self.point(self.start[members].astype(np.float64), members)
        return np.hstack([first, self.step_x[members], self.step_y[members]])

    def footprint(self, members: np.ndarray):
        """Integer ``[low, high)`` image bounds (x, y) of every bilinear tap of ``members``."""
        first = self.point(self.start[members].astype(np.float64), members)
        span_x, span_y = (PATCH - 1) * self.step_x[members], (PATCH - 1) * self.step_y[members]
        # Per axis the corners lie at first + {0, a, b, a + b} (a, b: the spans' components),
        # so their extremes are first + min(a, 0) + min(b, 0) and first + max(a, 0) + max(b, 0).
        # (numpy's min over a stack of the corners was 20x slower.)
        low, high = np.empty(2, np.int64), np.empty(2, np.int64)
        for axis in range(2):
            a, b, f = span_x[:, axis], span_y[:, axis], first[:, axis]
            low[axis] = np.floor((f + np.minimum(a, 0.0) + np.minimum(b, 0.0)).min())
            high[axis] = np.floor((f + np.maximum(a, 0.0) + np.maximum(b, 0.0)).max()) + 2
        return low, high


def fast_patches(channels: np.ndarray, rectangles: np.ndarray, order: np.ndarray,
                 bounds: np.ndarray, out: np.ndarray, normalise: bool,
                 origin: np.ndarray) -> None:
    """Patches of validated, angle-wrapped ``rectangles`` into ``out`` (see module doc).

    ``order[bounds[g]:bounds[g + 1]]`` are the rectangles of group ``g`` (those sharing
    angle, width and height), see :func:`agents.perception.sampling.group_order`. ``origin`` is the
    map's pixel (0, 0) in the image the grids are anchored to.
    """
    if len(rectangles) == 0:
        return
    source = _source(channels)
    batch = _BatchGeometry(rectangles, order, bounds, origin)
    nodes = batch.shape[:, 0] * batch.shape[:, 1]
    dense = nodes + WINDOW_COST_SAMPLES * batch.sizes < PATCH * PATCH * batch.sizes
    group_of_sorted = batch.group_of_sorted
    constants = dict(y_std_floor=spec.Y_STD_FLOOR, depth=np.float32(1.0 / spec.DEPTH_SCALE_M),
                     neutral=np.float32(spec.CHROMA_NEUTRAL), gain=np.float32(spec.CHROMA_GAIN),
                     min_valid=np.float32(spec.MIN_VALID_FRACTION))
    for sigma in np.unique(batch.sigma):
        in_blur = batch.sigma == sigma
        members = np.flatnonzero(in_blur[group_of_sorted])
        crop, corner = _blurred_crop(source, float(sigma), *batch.footprint(members))
        offset = np.array([corner[0], corner[1], 0, 0, 0, 0], dtype=np.float64)
        dense_groups = np.flatnonzero(in_blur & dense)
        if len(dense_groups):
            _dense(batch, dense_groups, crop, offset, out, normalise, constants)
        sparse = members[~dense[group_of_sorted[members]]]
        if len(sparse):
            sample_patches(crop, batch.patch_geometry(sparse) - offset, batch.order[sparse],
                           out, constants["min_valid"], normalise, constants["y_std_floor"],
                           constants["neutral"], constants["gain"], constants["depth"])


def _dense(batch: _BatchGeometry, groups: np.ndarray, crop: np.ndarray, offset: np.ndarray,
           out: np.ndarray, normalise: bool, constants: dict) -> None:
    """Resample the grids of ``groups`` (indices into the batch's groups), copy the windows."""
    shapes = np.ascontiguousarray(batch.shape[groups])
    planes = shapes[:, 0] * shapes[:, 1] * len(spec.FEATURE_CHANNELS)
    offsets = np.concatenate([[0], np.cumsum(planes)[:-1]]).astype(np.int64)
    grids = np.empty(int(planes.sum()), dtype=np.float32)
    firsts = batch.first_of_group[groups]
    origin = batch.point(batch.lo[groups].astype(np.float64), firsts)
    geometry = np.hstack([origin, batch.step_x[firsts], batch.step_y[firsts]]) - offset
    # The sorted rectangles of these groups, and each one's group among them.
    position = np.full(len(batch.sizes), -1, np.int64)
    position[groups] = np.arange(len(groups))
    members = np.flatnonzero(position[batch.group_of_sorted] >= 0)
    group_of = position[batch.group_of_sorted[members]]
    starts = np.ascontiguousarray((batch.start[members] - batch.lo[groups][group_of])[:, ::-1])
    # Only the nodes some window reads are sampled (see covered_spans).
    first_row = np.concatenate([[0], np.cumsum(shapes[:, 0])[:-1]]).astype(np.int64)
    spans = covered_spans(shapes, first_row, group_of, starts)
    used = np.flatnonzero(spans[:, 1] > spans[:, 0])
    row_group = np.repeat(np.arange(len(groups)), shapes[:, 0])[used]
    row_index = used - first_row[row_group]
    sample_grids(crop, geometry, shapes, offsets, row_group, row_index,
                 np.ascontiguousarray(spans[used]), grids, constants["min_valid"], normalise,
                 constants["neutral"], constants["gain"])
    copy_windows(grids, offsets, shapes, group_of, starts, batch.order[members], out,
                 normalise, constants["y_std_floor"], constants["depth"])
