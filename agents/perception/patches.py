"""The evaluator's 7-channel features of grasp rectangles (paper Sec. IV, after Lenz et al. 2015).

Pipeline: :func:`~agents.perception.channels.channel_map` turns one RGB-D frame into an
``(H, W, 7)`` map (Y U V, depth, surface normal), :func:`extract_patches` resamples every
candidate rectangle of that map to a 24x24 patch in the rectangle's own frame, and
:func:`normalize_patches` turns the patches into the 4,032-long input vectors of the
network. :func:`patch_features` does both, chunk-wise.

Patch geometry. Patch column ``i`` and row ``j`` (0..23) sample the image point
``c + (i - 11.5) * width / 24 * d + (j - 11.5) * height / 24 * n`` where ``c`` is the centre,
``d = closing_direction(angle)`` and ``n = (-d_y, d_x)`` (the across direction of
:func:`grasp_env.geometry.rectangles.rectangle_corners`), so patch corner (0, 0) is the
rectangle's corner ``p0``, patch x runs ``p0 -> p1`` (closing direction) and patch y runs
``p1 -> p2``. Angles are wrapped first: a rectangle and the same one turned by pi are one
rectangle and give one patch.

Sampling. All rectangles sharing (angle, width, height) form a group, and every patch is cut
from the group's grid: the (pre-blurred) map resampled in the rectangles' frame at patch-pixel
pitch. That grid is anchored to the image, not to the batch, so a patch never depends on the
other candidates; a centre is rounded to the nearest grid node, i.e. moved by at most half a
patch pixel along each axis. When the map is a crop, ``origin`` (its pixel (0, 0) in the
whole image) anchors the grid to the whole image, so a rectangle gets the same patch from
any crop that holds its context. The centre is exact when ``(24 / width) * d . (c + 0.5)`` and
``(24 / height) * n . (c + 0.5)`` are integers (e.g. an axis-aligned 48 x 36 rectangle at
``cx + 0.5`` even and ``cy + 0.5`` a multiple of 3). Shrinking is anti-aliased with an
isotropic Gaussian pre-blur whose variance equals that of the box (area) filter of the
stronger shrink, see :func:`antialias_sigma`; interpolation is bilinear. Outside the image
everything reads 0.

Two implementations give these patches. The reference one (the default, which the stored
training features were made with) warps each group's grid with ``cv2.warpAffine`` and copies
the windows out. The fast one (``patch_features(..., fast=True)``, what the search agents
use; :mod:`agents.perception.fast_patches`) resamples all grids of a batch in a few compiled
parallel calls and samples sparse groups point by point; it agrees with the reference to float32
rounding of the sampling coordinates.

Missing depth. Depth 0 means missing, both in the map and in the patches. Depth and normal
channels are resampled by normalised convolution with the depth-validity mask, so missing pixels
do not drag values towards 0; a patch pixel whose support is less than half valid reads 0.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from agents.perception.channels import channel_map
from agents.perception.fast_patches import fast_patches
from agents.perception.patch_kernel import copy_windows, finish_grid
from agents.perception.sampling import antialias_sigma, blur_crop_bounds, check_origin, group_order
from agents.perception.spec import (
    CHROMA_GAIN,
    CHROMA_NEUTRAL,
    DEPTH_CHANNEL,
    DEPTH_SCALE_M,
    FEATURE_CHANNELS,
    FEATURE_DIM,
    MIN_VALID_FRACTION,
    NORMAL_CHANNEL,
    PATCH_SIZE,
    Y_STD_FLOOR,
)
from grasp_env.geometry.rectangles import closing_direction, wrap_angle

# ----------------------------------------------------------------------------- validation


def _check_channels(channels: np.ndarray) -> np.ndarray:
    channels = np.asarray(channels)
    if channels.ndim != 3 or channels.shape[2] != len(FEATURE_CHANNELS):
        raise ValueError(f"channels must be a (H, W, 7) array, got shape {channels.shape}")
    if not np.issubdtype(channels.dtype, np.floating):
        raise ValueError(f"channels must be floating, got {channels.dtype}")
    if channels.shape[0] < 1 or channels.shape[1] < 1:
        raise ValueError(f"channels must not be empty, got shape {channels.shape}")
    return channels


def _check_rectangles(rectangles: np.ndarray) -> np.ndarray:
    rectangles = np.asarray(rectangles)
    if rectangles.ndim != 2 or rectangles.shape[1] != 5:
        raise ValueError(f"rectangles must be a (N, 5) array, got shape {rectangles.shape}")
    if not (np.issubdtype(rectangles.dtype, np.floating) or
            np.issubdtype(rectangles.dtype, np.integer)):
        raise ValueError(f"rectangles must be numeric, got {rectangles.dtype}")
    rectangles = rectangles.astype(np.float64)
    if not np.all(np.isfinite(rectangles)):
        raise ValueError("rectangles must be finite")
    if np.any(rectangles[:, 3:5] <= 0):
        raise ValueError("rectangles must have positive width and height")
    return rectangles


# ----------------------------------------------------------------------------- patch extraction


class _SourceMaps:
    """The 8 resampled channels (7 + depth validity) as two 4-channel maps (OpenCV's fast path).

    ``[Y, U, V, depth]`` and ``[nx, ny, nz, valid]``. Pre-blurred maps are served per sigma:
    as crops while little has been asked for, from one full-map blur once the crops requested
    for that sigma add up to the map's area (the values are the same either way).
    """

    def __init__(self, channels: np.ndarray):
        planes = cv2.split(np.asarray(channels, dtype=np.float32))
        valid = (planes[DEPTH_CHANNEL] > 0).astype(np.float32)
        self.maps = (cv2.merge(planes[0:4]), cv2.merge([*planes[4:7], valid]))
        self.height, self.width = planes[0].shape
        self._full_blur = {}
        self._requested_area = {}

    @staticmethod
    def _blur(maps, sigma: float):
        if sigma <= 0:
            return list(maps)
        return [cv2.GaussianBlur(m, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
                for m in maps]

    def blurred_crop(self, sigma: float, x0: int, y0: int, x1: int, y1: int):
        """Both maps pre-blurred with ``sigma`` over ``[x0, x1) x [y0, y1)`` (clipped).

        The crop is :func:`blur_crop_bounds`. Returns the two crops and the crop's top-left
        corner, or None when the region misses the image.
        """
        bounds = blur_crop_bounds(sigma, x0, y0, x1, y1, self.width, self.height)
        if bounds is None:
            return None
        cx0, cy0, cx1, cy1 = bounds
        if sigma not in self._full_blur:
            area = self._requested_area.get(sigma, 0) + (cx1 - cx0) * (cy1 - cy0)
            self._requested_area[sigma] = area
            if area < self.width * self.height:
                crops = [m[cy0:cy1, cx0:cx1] for m in self.maps]
                return self._blur(crops, sigma), cx0, cy0
            self._full_blur[sigma] = self._blur(self.maps, sigma)
        return [m[cy0:cy1, cx0:cx1] for m in self._full_blur[sigma]], cx0, cy0


class _Workspace:
    """Buffers reused across the groups of one call: the warp output and the channel grid."""

    def __init__(self):
        self._warped = [np.empty(0, dtype=np.float32), np.empty(0, dtype=np.float32)]
        self._grid = np.empty(0, dtype=np.float32)

    @staticmethod
    def _view(buffer: np.ndarray, shape):
        size = int(np.prod(shape))
        if buffer.size < size:
            buffer = np.empty(max(size, 2 * buffer.size), dtype=np.float32)
        return buffer, buffer[:size].reshape(shape)

    def warped(self, which: int, height: int, width: int) -> np.ndarray:
        """Warp destination ``which`` (0 or 1), ``(height, width, 4)``."""
        self._warped[which], view = self._view(self._warped[which], (height, width, 4))
        return view

    def grid(self, height: int, width: int) -> np.ndarray:
        """A channel-major ``(7, height, width)`` grid of patch values."""
        self._grid, view = self._view(self._grid, (len(FEATURE_CHANNELS), height, width))
        return view


class _GroupGrid:
    """Where the patches of rectangles sharing (angle, width, height) lie on their grid.

    The grid has patch-pixel pitch in the rectangles' frame and is anchored to the image;
    every patch is the 24x24 window at its rounded centre (see the module docstring).
    """

    def __init__(self, rects: np.ndarray, origin: np.ndarray):
        self.origin = origin  # the map's pixel (0, 0) in the image the grid is anchored to
        angle, width, height = rects[0, 2], rects[0, 3], rects[0, 4]
        self.sigma = antialias_sigma(width, height)
        d = closing_direction(angle)
        n = np.array([-d[1], d[0]])
        scale = np.array([PATCH_SIZE / width, PATCH_SIZE / height])
        self.frame = np.stack([d, n]) * scale[:, None]  # image edge coords -> grid coords
        # Grid node (i, j) is centred at grid coordinate (i + 0.5, j + 0.5); image pixel
        # centre p (map pixel p - origin) sits at grid coordinate frame @ (p + 0.5).
        centre_grid = (rects[:, 0:2] + origin + 0.5) @ self.frame.T
        self.start = np.rint(centre_grid - PATCH_SIZE / 2).astype(np.int64)  # column, row
        self.lo = self.start.min(axis=0)
        self.hi = self.start.max(axis=0) + PATCH_SIZE
        self.height = int(self.hi[1] - self.lo[1])
        self.width = int(self.hi[0] - self.lo[0])

    def image_bounds(self, lo, hi) -> tuple[int, int, int, int]:
        """Image pixels ``[x0, x1) x [y0, y1)`` whose bilinear taps grid nodes lo..hi use."""
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        image = corners @ np.linalg.inv(self.frame).T - 0.5 - self.origin
        x0, y0 = np.floor(image.min(axis=0)).astype(int) - 1
        x1, y1 = np.ceil(image.max(axis=0)).astype(int) + 2
        return int(x0), int(y0), int(x1), int(y1)

    def warp(self, source: _SourceMaps, work: _Workspace, chroma: bool) -> np.ndarray | None:
        """The finished ``(7, height, width)`` grid, or None when it misses the image."""
        crop = source.blurred_crop(self.sigma, *self.image_bounds(self.lo, self.hi))
        if crop is None:
            return None
        planes, crop_x, crop_y = crop
        # Affine map: crop pixel centre q -> grid centre
        # frame @ (q + crop + origin + 0.5) - lo - 0.5.
        offset = np.array([crop_x, crop_y]) + self.origin + 0.5
        matrix = np.hstack([self.frame, (self.frame @ offset - self.lo - 0.5)[:, None]])
        warped = [work.warped(i, self.height, self.width) for i in range(2)]
        for m, dst in zip(planes, warped, strict=True):
            cv2.warpAffine(m, matrix, (self.width, self.height), dst=dst,
                           flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        # Normalised convolution done once on the grid (whose pixels are the patch pixels).
        grid = work.grid(self.height, self.width)
        finish_grid(*warped, grid, np.float32(MIN_VALID_FRACTION), chroma,
                    np.float32(CHROMA_NEUTRAL), np.float32(CHROMA_GAIN))
        return grid

    def window_starts(self) -> np.ndarray:
        """``(n, 2)`` (row, column) of each patch's window in the grid."""
        return np.ascontiguousarray((self.start - self.lo)[:, ::-1])


def _write_outside(out: np.ndarray, rows: np.ndarray, normalise: bool) -> None:
    """Patches that miss the image entirely: every value reads 0 (then normalised)."""
    out[rows] = 0.0
    if normalise:
        uv = slice(PATCH_SIZE * PATCH_SIZE, 3 * PATCH_SIZE * PATCH_SIZE)
        out[rows, uv] = (np.float32(0.0) - np.float32(CHROMA_NEUTRAL)) * np.float32(CHROMA_GAIN)


def _groups(rectangles: np.ndarray):
    """Indices (increasing) of the rectangles of each distinct (wrapped angle, width, height)."""
    if len(rectangles) == 0:
        return []
    order, bounds = group_order(rectangles)
    return np.split(order, bounds[1:-1])


def _prepare(channels, rectangles):
    channels = _check_channels(channels)
    rectangles = _check_rectangles(rectangles).copy()
    rectangles[:, 2] = wrap_angle(rectangles[:, 2])
    return channels, rectangles


def extract_patches(channels: np.ndarray, rectangles: np.ndarray, origin=None) -> np.ndarray:
    """Resample each rectangle's region of a channel map to a 24x24 patch in its own frame.

    Parameters
    ----------
    channels : (H, W, 7) floating
        Output of :func:`channel_map`.
    rectangles : (N, 5)
        ``[cx, cy, angle, width, height]`` in pixels of ``channels``; may reach outside the image.
    origin : (x, y), optional
        Where pixel (0, 0) of ``channels`` lies in the image the patch grids are anchored to
        (default ``(0, 0)``: the map is the whole image). See the module docstring.

    Returns
    -------
    (N, 7, 24, 24) float32
        Raw patches (channel, patch y = across, patch x = closing direction). Depth 0 marks
        missing depth (no valid support, or outside the image); it is the validity mask that
        :func:`normalize_patches` uses. No NaN or inf.
    """
    channels, rectangles = _prepare(channels, rectangles)
    out = np.empty((len(rectangles), FEATURE_DIM), dtype=np.float32)
    _sample_groups(channels, rectangles, out, normalise=False, fast=False,
                   origin=check_origin(origin))
    return out.reshape(len(rectangles), len(FEATURE_CHANNELS), PATCH_SIZE, PATCH_SIZE)


def _sample_groups(channels: np.ndarray, rectangles: np.ndarray, out: np.ndarray,
                   normalise: bool, fast: bool, origin: np.ndarray) -> None:
    """Raw (or, with ``normalise``, normalised) flattened patches of all rectangles into out;
    ``origin`` as :func:`_check_origin` returns it."""
    if fast:
        fast_patches(channels, rectangles, *group_order(rectangles), out, normalise, origin)
        return
    groups = _groups(rectangles)
    source = _SourceMaps(channels)
    work = _Workspace()
    one_grid = np.zeros(1, dtype=np.int64)
    for rows in groups:
        plan = _GroupGrid(rectangles[rows], origin)
        grid = plan.warp(source, work, chroma=normalise)
        if grid is None:
            _write_outside(out, rows, normalise)
            continue
        shape = np.array([[plan.height, plan.width]], dtype=np.int64)
        copy_windows(grid.reshape(-1), one_grid, shape, np.zeros(len(rows), np.int64),
                     plan.window_starts(), rows, out, normalise, Y_STD_FLOOR,
                     np.float32(1.0 / DEPTH_SCALE_M))


# ----------------------------------------------------------------------------- normalisation


def _check_patches(patches: np.ndarray) -> np.ndarray:
    patches = np.asarray(patches)
    expected = (len(FEATURE_CHANNELS), PATCH_SIZE, PATCH_SIZE)
    if patches.ndim != 4 or patches.shape[1:] != expected:
        raise ValueError(f"patches must be a (N, 7, 24, 24) array, got shape {patches.shape}")
    if not np.issubdtype(patches.dtype, np.floating):
        raise ValueError(f"patches must be floating, got {patches.dtype}")
    if not np.all(np.isfinite(patches)):
        raise ValueError("patches must be finite")
    return patches


def _normalize(patches: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Normalise validated ``(N, 7, 24, 24)`` patches into ``out`` ((N, 4032) float32).

    ``out`` is a new array if None; it is returned.
    """
    n = len(patches)
    src = patches.reshape(n, len(FEATURE_CHANNELS), -1)
    if out is None:
        out = np.empty((n, FEATURE_DIM), dtype=np.float32)
    dst = out.reshape(n, len(FEATURE_CHANNELS), -1)
    y = src[:, 0]
    mean = y.mean(axis=1, keepdims=True)
    var = np.square(y).mean(axis=1, keepdims=True) - np.square(mean)
    gain = 1.0 / np.maximum(np.sqrt(np.maximum(var, 0.0)), np.float32(Y_STD_FLOOR))
    np.subtract(y, mean, out=dst[:, 0])
    dst[:, 0] *= gain
    np.subtract(src[:, 1:3], np.float32(CHROMA_NEUTRAL), out=dst[:, 1:3])
    dst[:, 1:3] *= np.float32(CHROMA_GAIN)
    depth = src[:, DEPTH_CHANNEL]
    valid = depth > 0
    count = np.count_nonzero(valid, axis=1)[:, None]
    mean = depth.sum(axis=1, keepdims=True) / np.maximum(count, 1).astype(np.float32)
    np.subtract(depth, mean, out=dst[:, DEPTH_CHANNEL])
    dst[:, DEPTH_CHANNEL] *= valid
    dst[:, DEPTH_CHANNEL] *= np.float32(1.0 / DEPTH_SCALE_M)
    dst[:, 4:7] = src[:, 4:7]
    return out


def normalize_patches(patches: np.ndarray) -> np.ndarray:
    """Per-patch normalisation of raw patches into network inputs.

    The scheme (per patch, after Lenz et al.: centre depth on the patch, bring channels to
    comparable, roughly unit ranges):

    * Y: minus its patch mean, divided by ``max(patch std, 0.05)`` (lighting invariance; the
      floor keeps flat patches from amplifying noise).
    * U, V: ``(value - 128/255) * 4``: absolute chroma is kept (colour identifies objects),
      saturated colours land near +-1.
    * depth: valid pixels (depth > 0) minus the patch's valid mean, divided by 0.02 m, so a
      2 cm step reads 1; missing depth reads 0.
    * normals: unchanged (unit components in [-1, 1], 0 where unknown).

    Parameters
    ----------
    patches : (N, 7, 24, 24) floating
        Output of :func:`extract_patches`.

    Returns
    -------
    (N, 4032) float32
        Flattened channel-major: index ``c * 576 + row * 24 + column``.
    """
    return _normalize(_check_patches(patches))


def patch_features(channels: np.ndarray, rectangles: np.ndarray,
                   out: np.ndarray | None = None, fast: bool = False,
                   origin=None) -> np.ndarray:
    """``normalize_patches(extract_patches(channels, rectangles))``, the evaluator's input.

    Works group by group and chunk by chunk so the patches stay in cache; the result equals the
    two-step composition.

    Parameters
    ----------
    channels, rectangles, origin
        As for :func:`extract_patches`.
    out : (N, 4032) float32 C-contiguous array, optional
        Buffer to write into. Reusing one across calls saves the page faults of a fresh
        16 kB per candidate, a large share of the cost.
    fast : bool
        False (default): the reference implementation, which the stored training features
        were made with. True: the compiled batch implementation
        (:mod:`agents.perception.fast_patches`),
        several times faster on search batches; raw values differ from the reference by
        float32 rounding of the sampling coordinates (<= ~1e-5), i.e. up to ~5e-4 after the
        x20 (Y) and x50 (depth) gains.

    Returns
    -------
    (N, 4032) float32
        ``out`` when given.
    """
    channels, rectangles = _prepare(channels, rectangles)
    origin = check_origin(origin)
    shape = (len(rectangles), FEATURE_DIM)
    if out is None:
        out = np.empty(shape, dtype=np.float32)
    elif out.shape != shape or out.dtype != np.float32 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float32 array of shape {shape}")
    _sample_groups(channels, rectangles, out, normalise=True, fast=fast, origin=origin)
    return out


@functools.cache
def warm_up() -> None:
    """Compile (or load from numba's cache) the feature kernels, so a timed call does not.

    The first call in a process otherwise pays ~1 s to load them, ~15 s to compile them
    when no cache exists. Later calls return at once.
    """
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.7, 0.8, (40, 60)).astype(np.float32)
    channel_map(rng.integers(0, 256, (40, 60, 3), dtype=np.uint8), depth,
                np.array([[50.0, 0, 30], [0, 50.0, 20], [0, 0, 1]]))
    # A small batch and a large one: the large one is split over the scoring workers.
    for scale, dense_count, sparse_count in ((1, 80, 2), (5, 800, 60)):
        rows, cols = 40 * scale, 60 * scale
        channels = rng.random((rows, cols, len(FEATURE_CHANNELS)), dtype=np.float32)
        dense = np.column_stack([rng.uniform(10, cols - 10, dense_count),
                                 rng.uniform(10, rows - 10, dense_count),
                                 np.full(dense_count, 0.3), np.full(dense_count, 30.0),
                                 np.full(dense_count, 20.0)])
        # One group of small rectangles spread over the map: sampled point by point.
        sparse = np.column_stack([np.linspace(5, cols - 5, sparse_count),
                                  np.linspace(5, rows - 5, sparse_count),
                                  np.ones(sparse_count), np.full(sparse_count, 10.0),
                                  np.full(sparse_count, 8.0)])
        rectangles = np.vstack([dense, sparse])
        for fast in (False, True):
            patch_features(channels, rectangles, fast=fast)
        extract_patches(channels, rectangles)
    _check_compiled_constants()


def _check_compiled_constants() -> None:
    """Fail loudly if numba's disk cache holds kernels compiled with other spec constants.

    The kernels read the patch size and channel positions from :mod:`agents.perception.spec`
    as compile-time constants, and numba's cache notices changes to a kernel's own file
    only. A flat, evenly coloured map has known features, which kernels with stale
    constants do not reproduce.
    """
    rows, cols = 64, 64
    rgb = np.full((rows, cols, 3), (90, 140, 200), np.uint8)
    depth = np.full((rows, cols), 0.8, np.float32)
    k = np.array([[100.0, 0.0, (cols - 1) / 2], [0.0, 100.0, (rows - 1) / 2], [0.0, 0.0, 1.0]])
    channels = channel_map(rgb, depth, k)
    centre = channels[rows // 2, cols // 2]
    normal = slice(NORMAL_CHANNEL, NORMAL_CHANNEL + 3)
    expected_normal = np.array([0.0, 0.0, -1.0], np.float32)  # facing the camera
    problems = []
    if not (np.isclose(centre[DEPTH_CHANNEL], 0.8) and np.allclose(centre[normal],
                                                                     expected_normal, atol=1e-4)):
        problems.append("channel map")
    features = np.empty((len(FEATURE_CHANNELS), PATCH_SIZE * PATCH_SIZE), np.float32)
    features[:] = np.asarray(centre, np.float32)[:, None]
    expected = normalize_patches(features.reshape(1, len(FEATURE_CHANNELS), PATCH_SIZE,
                                                  PATCH_SIZE))
    rectangle = np.array([[cols / 2, rows / 2, 0.0, PATCH_SIZE, PATCH_SIZE]])
    for fast in (False, True):
        if not np.allclose(patch_features(channels, rectangle, fast=fast), expected, atol=1e-4):
            problems.append(f"patch features (fast={fast})")
    if problems:
        raise RuntimeError(
            f"numba's cached kernels disagree with agents.perception.spec ({', '.join(problems)}):"
            " they were compiled with other constants; delete the __pycache__ folder of "
            "agents/perception and run again")
