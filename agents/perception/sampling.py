"""Where patches are sampled: the rules both patch paths share.

Rectangles sharing (wrapped angle, width, height) form a group (:func:`group_order`); each
group is sampled from a grid pre-blurred by :func:`antialias_sigma` over the crop that
:func:`blur_crop_bounds` gives. See :mod:`agents.perception.patches` for the geometry.
"""

from __future__ import annotations

import numpy as np

from agents.perception.spec import PATCH_SIZE


def antialias_sigma(width, height):
    """Std (pixels) of the isotropic Gaussian pre-blur for a ``width x height`` rectangle.

    The stronger shrink ``k = max(width, height) / 24`` sets it: the Gaussian gets the variance
    ``(k**2 - 1) / 12`` of a k-pixel box (area) filter beyond one pixel; 0 when not shrinking.
    Scalars give a float, arrays an array.
    """
    k = np.maximum(width, height) / PATCH_SIZE
    sigma = np.sqrt(np.maximum(k * k - 1.0, 0.0) / 12.0)
    return float(sigma) if np.ndim(sigma) == 0 else sigma


def _blur_radius(sigma: float) -> int:
    # OpenCV's kernel size for float images: round(8 sigma + 1) | 1.
    return 0 if sigma <= 0 else (int(round(sigma * 8 + 1)) | 1) // 2


def blur_crop_bounds(sigma: float, x0: int, y0: int, x1: int, y1: int, width: int,
                     height: int) -> tuple[int, int, int, int] | None:
    """``[x0, x1) x [y0, y1)`` grown by the blur kernel's radius, clipped to the map.

    Blurring that crop gives, inside the region, the values of the blurred whole map (at the
    map's edges both replicate the border). None when the region misses the map.
    """
    margin = _blur_radius(sigma)
    cx0, cy0 = max(0, int(x0) - margin), max(0, int(y0) - margin)
    cx1, cy1 = min(width, int(x1) + margin), min(height, int(y1) + margin)
    return None if cx1 <= cx0 or cy1 <= cy0 else (cx0, cy0, cx1, cy1)


def group_order(rectangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(order, bounds)``: ``order[bounds[g]:bounds[g + 1]]`` are the indices (increasing) of
    the rectangles of the ``g``-th distinct (wrapped angle, width, height)."""
    order = np.lexsort(rectangles[:, [4, 3, 2]].T)  # by angle, then width, then height; stable
    keys = rectangles[order, 2:5]
    change = np.flatnonzero(np.any(keys[1:] != keys[:-1], axis=1)) + 1
    return order, np.concatenate([[0], change, [len(rectangles)]]).astype(np.int64)


def check_origin(origin) -> np.ndarray:
    if origin is None:
        return np.zeros(2)
    try:
        values = np.asarray(origin, dtype=np.float64)
    except (TypeError, ValueError):
        values = np.full(2, np.nan)
    if values.shape != (2,) or not np.all(np.isfinite(values)):
        raise ValueError(f"origin must be a finite (x, y) pair, got {origin!r}")
    return values
