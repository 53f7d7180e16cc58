"""Per-pixel evaluator channels of an RGB-D frame: Y, U, V, depth and the surface normal."""

from __future__ import annotations

import cv2
import numpy as np

from agents.perception import channel_kernel
from agents.perception.spec import FEATURE_CHANNELS, MIN_VALID_FRACTION

# Surface normals: masked Gaussian smoothing of points, then differences across +-radius.
NORMAL_SMOOTHING_SIGMA_PX = 1.5
NORMAL_DIFF_RADIUS_PX = 2


def _check_image_pair(rgb: np.ndarray, depth: np.ndarray, intrinsics: np.ndarray):
    rgb = np.asarray(rgb)
    depth = np.asarray(depth)
    intrinsics = np.asarray(intrinsics)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be a (H, W, 3) uint8 array, got {rgb.shape} {rgb.dtype}")
    if not np.issubdtype(depth.dtype, np.floating) or depth.shape != rgb.shape[:2]:
        raise ValueError(
            f"depth must be a floating (H, W) array in metres matching rgb {rgb.shape[:2]}, "
            f"got {depth.shape} {depth.dtype}"
        )
    if intrinsics.shape != (3, 3) or not np.all(np.isfinite(intrinsics)):
        raise ValueError(f"intrinsics must be a finite 3x3 matrix, got shape {intrinsics.shape}")
    if intrinsics[0, 0] <= 0 or intrinsics[1, 1] <= 0:
        raise ValueError("intrinsics must have positive focal lengths fx, fy")
    return rgb, depth, intrinsics.astype(np.float64)



def channel_map(rgb: np.ndarray, depth: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Per-pixel evaluator channels of one RGB-D frame.

    Surface normals: the deprojected points are smoothed by normalised convolution with the
    validity mask (a weighted centroid of real points, so holes neither pull depth towards 0
    nor bend a plane), then the normal is the cross product of the point differences across
    ``+-NORMAL_DIFF_RADIUS_PX`` pixels in v and u (loops in
    :mod:`agents.perception.channel_kernel`).

    Parameters
    ----------
    rgb : (H, W, 3) uint8
        Colour image, RGB order.
    depth : (H, W) floating
        Planar depth in metres; ``0``, negative or non-finite values mean missing.
    intrinsics : (3, 3)
        Pinhole matrix of this image (scale it for pyramid layers).

    Returns
    -------
    (H, W, 7) float32
        ``FEATURE_CHANNELS``: Y, U, V (OpenCV BT.601 ``RGB2YUV`` divided by 255, so in [0, 1]
        with neutral chroma at 128/255), depth (metres, 0 where missing) and the camera-frame
        unit surface normal pointing towards the camera (0 where it cannot be estimated).
    """
    rgb, depth, intrinsics = _check_image_pair(rgb, depth, intrinsics)
    if depth.shape[0] <= 2 * NORMAL_DIFF_RADIUS_PX or depth.shape[1] <= 2 * NORMAL_DIFF_RADIUS_PX:
        raise ValueError(f"depth must be larger than {2 * NORMAL_DIFF_RADIUS_PX} pixels per side, "
                         f"got {depth.shape}")
    depth = np.ascontiguousarray(depth, dtype=np.float32)
    fx, fy, cx, cy = (np.float32(intrinsics[i, j]) for i, j in ((0, 0), (1, 1), (0, 2), (1, 2)))
    weighted = np.empty((*depth.shape, 4), np.float32)
    clean_depth = channel_kernel.weighted_points(depth, fx, fy, cx, cy, weighted)
    blurred = cv2.GaussianBlur(weighted, (0, 0), NORMAL_SMOOTHING_SIGMA_PX,
                               borderType=cv2.BORDER_REPLICATE)
    yuv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2YUV)
    out = np.empty((*depth.shape, len(FEATURE_CHANNELS)), np.float32)
    channel_kernel.assemble(yuv, clean_depth, blurred, NORMAL_DIFF_RADIUS_PX,
                            np.float32(MIN_VALID_FRACTION), out)
    return out
