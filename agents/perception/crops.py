"""Grasp-aligned crops of an RGB-D frame: what the CNN evaluator sees of a rectangle.

A crop is a ``CROP_SIZE x CROP_SIZE`` image centred on the rectangle and turned with it:
crop x runs along the closing direction ``d = closing_direction(angle)``, crop y across it
(``n = (-d_y, d_x)``, the patches' and :func:`~grasp_env.geometry.rectangles.rectangle_corners`'
convention), so crop pixel ``(i, j)`` samples the image point

    c + ((i + 0.5) / S - 0.5) * span * d + ((j + 0.5) / S - 0.5) * span * n,
    span = CROP_SPAN * width.

Scale: a fixed multiple of the rectangle's width (the opening), not a fixed metric size:
the jaws then always sit at the same crop columns (``S / 2 +- S / (2 CROP_SPAN)``) and what
matters for a parallel-jaw grasp, how the object under them compares with the opening, is
read at one scale; the crop reaches ``(CROP_SPAN - 1) / 2`` of the opening beyond each pad,
where the fingers come down. The metric size the crop lost is given back as two numbers per
rectangle (:data:`SCALARS`): the opening and the jaw size in metres at the grasp height. A
rectangle and the same one turned by pi are one grasp: their crops are each other turned by
pi (the network is trained with both).

Channels (:data:`CHANNELS`): ``height``, the depth relative to the grasp height, in units
of :data:`HEIGHT_SCALE_M` and positive towards the camera (above the surface the jaws close
around), clipped to +-:data:`HEIGHT_CLIP`, 0 where nothing was read; ``valid``, the share of
the bilinear support with a depth reading; then (with colour) red, green, blue in
``[-0.5, 0.5]``. The grasp height is the grasp rule's surface (:mod:`grasp_env.hand`, its
kernel :func:`grasp_env.hand_kernel.strip_surface`: the central strip's samples, rounding
and percentile), read here in camera depth: the complementary percentile of the depths (the
camera looks down at the table, so height above it falls as depth grows). Under a tilted
camera that differs a little from the env's percentile of world heights; the crops keep it
because the shipped CNN was trained on it and the crop carries no camera pose.
A rectangle whose strip has no reading gets NaN (the env would refuse that grasp as
``no_depth``).

Sampling is bilinear, depth by normalised convolution with its validity (holes do not drag
it towards 0); outside the frame everything reads 0. The kernels (numba) run parallel over
rectangles for large batches; about 10 us a candidate with colour on one core here.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

from grasp_env import hand_kernel
from grasp_env.util.threads import run_range

CROP_SIZE = 32
"""Crop side, pixels."""
CROP_SPAN = 1.5
"""Crop side over the rectangle's width (the opening)."""
HEIGHT_SCALE_M = 0.02
"""Metres per unit of the height channel."""
HEIGHT_CLIP = 5.0
"""Heights beyond +-this many units (10 cm) read as that."""
DEPTH_CHANNELS = ("height", "valid")
COLOUR_CHANNELS = ("red", "green", "blue")
SCALARS = ("opening_m", "jaw_m")
"""Per-rectangle numbers beside the crop: width and height in metres at the grasp height."""
# Batches at least this large are split over the scoring workers (a hand-off costs ~0.1 ms).
PARALLEL_MIN_CROPS = 64


def channels(colour: bool) -> tuple[str, ...]:
    """The crop channels, with or without colour."""
    return DEPTH_CHANNELS + (COLOUR_CHANNELS if colour else ())


@numba.njit(cache=True)
def _padded_source(rgb, depth, colour):
    """``(H + 2, W + 2, C)`` float32 of what the crops interpolate, with a border of zeros:
    the depth validity, depth x validity and (with colour) r, g, b / 255 - 0.5 (so outside
    the frame reads mid-grey). Bilinear sums of these need no test per neighbour."""
    rows, cols = depth.shape
    planes = 5 if colour else 2
    out = np.zeros((rows + 2, cols + 2, planes), np.float32)
    for y in range(rows):
        for x in range(cols):
            z = depth[y, x]
            if np.isfinite(z) and z > 0:
                out[y + 1, x + 1, 0] = 1.0
                out[y + 1, x + 1, 1] = z
            if colour:
                for c in range(3):
                    out[y + 1, x + 1, 2 + c] = rgb[y, x, c] / np.float32(255.0) - np.float32(0.5)
    return out


@numba.njit(cache=True, nogil=True)
def _crop_kernel(source, depth, corner, origin, rectangles, focal, out, scalars, surface,
                 start, stop):
    rows, cols = depth.shape
    # The window (``source``, ``depth``) starts at frame pixel ``corner``. A crop's sampling
    # points are computed from the fraction of its centre alone, and only whole pixels are
    # added to index the window: its values then depend on the rectangle, not on the window
    # its batch needed nor on the crop of the frame it was given (``origin``).
    left, up = corner[0], corner[1]
    size = out.shape[2]
    planes = source.shape[2]
    strip = np.empty(hand_kernel.STRIP_ALONG * hand_kernel.STRIP_ACROSS)  # scratch of a part
    window_rectangle = np.empty(5)
    for r in range(start, stop):
        cx, cy, angle, width, height = (rectangles[r, 0], rectangles[r, 1], rectangles[r, 2],
                                        rectangles[r, 3], rectangles[r, 4])
        dx, dy = np.cos(angle), -np.sin(angle)
        nx, ny = -dy, dx
        # The grasp height (as camera depth): the grasp rule's strip, rounded in the whole
        # frame's pixels (np.rint rounds ties to even, so not shift-invariant).
        window_rectangle[:] = rectangles[r]
        window_rectangle[0] -= left  # exact: integers off a float of no smaller magnitude
        window_rectangle[1] -= up
        top = hand_kernel.strip_surface(depth, window_rectangle, origin[0], origin[1], 0.0,
                                        hand_kernel.DEPTH_QUANTILE, strip)
        if not top == top:
            surface[r] = np.nan
            out[r] = 0.0
            scalars[r, 0] = 0.0
            scalars[r, 1] = 0.0
            continue
        surface[r] = top
        scalars[r, 0] = width * top / focal[0]
        scalars[r, 1] = height * top / focal[1]
        pitch = width * CROP_SPAN / size
        # Crop pixel (i, j) samples corner + i * step_i + j * step_j (pixel centres).
        ix, iy = pitch * dx, pitch * dy
        jx, jy = pitch * nx, pitch * ny
        whole_x, whole_y = np.floor(cx), np.floor(cy)  # exact, as are the fractions
        x_first = (cx - whole_x) - (size - 1) / 2.0 * (ix + jx)
        y_first = (cy - whole_y) - (size - 1) / 2.0 * (iy + jy)
        column_shift = np.int64(whole_x) - left + 1  # + 1: the source's border of zeros
        row_shift = np.int64(whole_y) - up + 1
        for j in range(size):
            x = x_first + j * jx
            y = y_first + j * jy
            for i in range(size):
                if i > 0:
                    x += ix
                    y += iy
                floor_x, floor_y = np.floor(x), np.floor(y)
                # source[y0, x0] holds the point's floor pixel (the window's pixel y0 - 1,
                # x0 - 1), source[y0 + 1, x0 + 1] the opposite tap.
                x0 = np.int64(floor_x) + column_shift
                y0 = np.int64(floor_y) + row_shift
                if x0 < 0 or y0 < 0 or x0 > cols or y0 > rows:  # both taps outside
                    for c in range(planes):
                        out[r, c, j, i] = 0.0
                    continue
                fx = x - floor_x
                fy = y - floor_y
                x0 += 1  # the old convention below: taps at [y0 - 1, x0 - 1] .. [y0, x0]
                y0 += 1
                w00 = (1.0 - fx) * (1.0 - fy)
                w01 = fx * (1.0 - fy)
                w10 = (1.0 - fx) * fy
                w11 = fx * fy
                weight = (w00 * source[y0 - 1, x0 - 1, 0] + w01 * source[y0 - 1, x0, 0]
                          + w10 * source[y0, x0 - 1, 0] + w11 * source[y0, x0, 0])
                if weight > 1e-6:
                    total = (w00 * source[y0 - 1, x0 - 1, 1] + w01 * source[y0 - 1, x0, 1]
                             + w10 * source[y0, x0 - 1, 1] + w11 * source[y0, x0, 1])
                    h = (top - total / weight) / HEIGHT_SCALE_M
                    out[r, 0, j, i] = min(max(h, -HEIGHT_CLIP), HEIGHT_CLIP)
                else:
                    out[r, 0, j, i] = 0.0
                out[r, 1, j, i] = weight
                for c in range(2, planes):
                    out[r, c, j, i] = (w00 * source[y0 - 1, x0 - 1, c]
                                       + w01 * source[y0 - 1, x0, c]
                                       + w10 * source[y0, x0 - 1, c] + w11 * source[y0, x0, c])


def _checked_frame(rgb, depth, intrinsics, colour: bool):
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.dtype.kind != "f" or min(depth.shape) < 1:
        raise ValueError(f"depth must be a non-empty (H, W) float array, got {depth.shape} "
                         f"{depth.dtype}")
    if colour:
        rgb = np.asarray(rgb)
        if rgb.shape != (*depth.shape, 3) or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be a {(*depth.shape, 3)} uint8 array beside the depth, "
                             f"got {rgb.shape} {rgb.dtype}")
    else:
        rgb = np.zeros((1, 1, 3), np.uint8)
    k = np.asarray(intrinsics, dtype=np.float64)
    if k.shape != (3, 3) or not np.all(np.isfinite(k)) or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ValueError(f"intrinsics must be a finite (3, 3) pinhole with positive focal "
                         f"lengths, got {k.tolist() if k.size == 9 else k.shape}")
    return (np.ascontiguousarray(rgb), np.ascontiguousarray(depth, dtype=np.float32),
            np.array([k[0, 0], k[1, 1]]))


def grasp_crops(rgb, depth, intrinsics, rectangles, colour: bool = True,
                size: int = CROP_SIZE, origin=(0, 0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp-aligned crops of ``rectangles`` (``(N, 5)``, the frame's pixels).

    Args:
        rgb: ``(H, W, 3)`` uint8 (ignored without colour).
        depth: ``(H, W)`` metres, 0 (or non-finite) where nothing was read.
        intrinsics: ``(3, 3)`` pinhole of these pixels (its focal lengths give the metres).
        rectangles: ``[cx, cy, angle, width, height]`` rows; width and height positive.
        colour: Add the red, green and blue channels.
        size: Crop side in pixels.
        origin: Integer ``(x, y)`` of this frame's pixel (0, 0) in the whole frame, when it
            is a part of one: the strip's samples round there, as the env rounds them.

    Returns:
        ``crops`` ``(N, C, size, size)`` float32 (:func:`channels`), ``scalars`` ``(N, 2)``
        float32 (:data:`SCALARS`) and ``surface`` ``(N,)`` float32: the grasp height as
        camera depth (metres), NaN where the strip has no reading (then the crop and
        scalars are 0).

    Raises:
        ValueError: Malformed frame or rectangles (non-finite, width or height <= 0).
    """
    rgb, depth, focal = _checked_frame(rgb, depth, intrinsics, colour)
    rectangles = np.ascontiguousarray(np.asarray(rectangles, dtype=np.float64).reshape(-1, 5))
    if not np.all(np.isfinite(rectangles)):
        raise ValueError("rectangles must be finite [cx, cy, angle, width, height] rows")
    if len(rectangles) and (rectangles[:, 3:5].min() <= 0):
        raise ValueError("rectangles must have a positive width and height")
    origin = np.asarray(origin, np.float64).reshape(-1)
    if origin.shape != (2,) or not np.all(origin == np.round(origin)):
        raise ValueError(f"origin must be two integers, got {origin.tolist()}")
    if int(size) != size or size < 2:
        raise ValueError(f"crop size must be an integer >= 2, got {size!r}")
    n = len(rectangles)
    out = np.empty((n, len(channels(colour)), int(size), int(size)), np.float32)
    scalars = np.empty((n, len(SCALARS)), np.float32)
    surface = np.empty(n, np.float32)
    if n == 0:
        return out, scalars, surface
    # Only the part of the frame the crops touch is prepared (a search may hand the whole
    # frame as the context of a small window).
    reach = np.ceil(np.max(rectangles[:, 3] * CROP_SPAN / np.sqrt(2.0)
                           + np.hypot(rectangles[:, 3], rectangles[:, 4]) / 2)) + 2
    rows, cols = depth.shape
    x0 = int(np.clip(np.floor(rectangles[:, 0].min() - reach), 0, cols - 1))
    x1 = int(np.clip(np.ceil(rectangles[:, 0].max() + reach), 0, cols - 1))
    y0 = int(np.clip(np.floor(rectangles[:, 1].min() - reach), 0, rows - 1))
    y1 = int(np.clip(np.ceil(rectangles[:, 1].max() + reach), 0, rows - 1))
    window = np.s_[y0 : y1 + 1, x0 : x1 + 1]
    sub_depth = np.ascontiguousarray(depth[window])
    source = _padded_source(rgb[window] if colour else rgb, sub_depth, bool(colour))
    corner = np.array([x0, y0], np.int64)
    whole = np.array([x0 + origin[0], y0 + origin[1]], np.int64)  # the window in the image
    run_range(lambda start, stop: _crop_kernel(source, sub_depth, corner, whole, rectangles,
                                               focal, out, scalars, surface, start, stop),
              n, split=n >= PARALLEL_MIN_CROPS)
    return out, scalars, surface


@functools.cache
def warm_up() -> None:
    """Compile (or load from numba's cache) the crop kernel, with and without colour, so
    that no timed search pays for it."""
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.7, 0.8, (48, 64)).astype(np.float32)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    k = np.array([[500.0, 0, 32], [0, 500.0, 24], [0, 0, 1]])
    for count in (1, PARALLEL_MIN_CROPS):
        rects = np.tile([32.0, 24.0, 0.3, 20.0, 12.0], (count, 1))
        for colour in (False, True):
            grasp_crops(rgb, depth, k, rects, colour=colour)
