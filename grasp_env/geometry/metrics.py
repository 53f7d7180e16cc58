"""The rectangle metric of the grasping literature.

A predicted grasp rectangle counts as correct when, for at least one
ground-truth positive rectangle,

* the jaw angles differ by at most 30 degrees (angles are taken mod 180
  degrees, since a jaw axis has no direction), and
* the Jaccard index (intersection over union) of the two rotated rectangles
  exceeds 0.25.

This is the metric of Jiang, Moseson & Saxena (ICRA 2011) used by Lenz, Lee &
Saxena (IJRR 2015) and later work on the Cornell dataset. The IoU here is the
exact area of the polygon intersection (shapely), not a pixel count as in
some public implementations, so it does not depend on rasterisation.

Rectangles are ``[cx, cy, angle, width, height]`` as in
:mod:`grasp_env.geometry.rectangles` (pixels, radians).
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from grasp_env.geometry.rectangles import rectangle_corners, wrap_angle

ANGLE_TOLERANCE_DEG = 30.0
IOU_THRESHOLD = 0.25


def as_rectangle(rectangle, name: str = "rectangle") -> np.ndarray:
    """Validate one rectangle and return it as a float ``(5,)`` array.

    Raises
    ------
    ValueError
        If it is not of shape ``(5,)``, has a non-finite entry, or a
        non-positive width or height.
    """
    r = np.asarray(rectangle, dtype=np.float64)
    if r.shape != (5,):
        raise ValueError(
            f"{name} must have shape (5,) [cx, cy, angle, width, height], got {r.shape}"
        )
    _check_values(r[None], name)
    return r


def as_rectangles(rectangles, name: str = "rectangles") -> np.ndarray:
    """Validate many rectangles and return them as a float ``(N, 5)`` array (``N`` may be 0).

    Raises
    ------
    ValueError
        If the array is not of shape ``(N, 5)``, has a non-finite entry, or a
        non-positive width or height.
    """
    r = np.asarray(rectangles, dtype=np.float64)
    if r.size == 0:
        return np.zeros((0, 5))
    if r.ndim != 2 or r.shape[1] != 5:
        raise ValueError(f"{name} must have shape (N, 5), got {r.shape}")
    _check_values(r, name)
    return r


def _check_values(r: np.ndarray, name: str) -> None:
    bad_value = ~np.isfinite(r).all(axis=1)
    if bad_value.any():
        rows = np.flatnonzero(bad_value).tolist()
        raise ValueError(f"{name} has non-finite values at rows {rows}")
    bad_size = (r[:, 3] <= 0) | (r[:, 4] <= 0)
    if bad_size.any():
        rows = np.flatnonzero(bad_size).tolist()
        raise ValueError(f"{name} needs positive width and height; rows {rows} are not")


def _polygons(rectangles: np.ndarray) -> np.ndarray:
    """Shapely polygons of ``(N, 5)`` rectangles, built in one vectorised call."""
    return shapely.polygons(rectangle_corners(rectangles))


def rectangle_iou(a, b) -> float:
    """Intersection over union of two rotated rectangles, by exact polygon intersection."""
    return float(rectangle_ious(as_rectangle(a, "a"), as_rectangle(b, "b")[None])[0])


def rectangle_ious(prediction, truths) -> np.ndarray:
    """IoU of one rectangle ``(5,)`` against each of ``truths`` ``(N, 5)``; returns ``(N,)``."""
    prediction = as_rectangle(prediction, "prediction")
    truths = as_rectangles(truths, "truths")
    if len(truths) == 0:
        return np.zeros(0)
    polygons = _polygons(np.vstack([prediction[None], truths]))
    intersection = shapely.area(shapely.intersection(polygons[0], polygons[1:]))
    union = prediction[3] * prediction[4] + truths[:, 3] * truths[:, 4] - intersection
    return intersection / union


def angle_difference(a, b) -> np.ndarray:
    """Absolute difference of jaw angles, mod 180 degrees.

    Parameters
    ----------
    a, b
        Jaw angles in **radians** (as stored in rectangles); scalars or
        broadcastable arrays.

    Returns
    -------
    numpy.ndarray or float
        The difference in **degrees**, in ``[0, 90]``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("angle_difference: angles must be finite")
    return np.degrees(np.abs(wrap_angle(a - b)))


@dataclass(frozen=True)
class RectangleMatch:
    """How one predicted rectangle compares with a set of ground-truth rectangles.

    Attributes
    ----------
    ious : numpy.ndarray
        ``(N,)`` IoU with each truth.
    angle_differences_deg : numpy.ndarray
        ``(N,)`` jaw-angle difference with each truth, degrees in ``[0, 90]``.
    matches : numpy.ndarray
        ``(N,)`` bool, both criteria met for that truth.
    best_iou : float
        Largest IoU among truths within the angle tolerance (0 if none).
    """

    ious: np.ndarray
    angle_differences_deg: np.ndarray
    matches: np.ndarray
    best_iou: float

    @property
    def matched(self) -> bool:
        """Whether the prediction is correct under the rectangle metric."""
        return bool(self.matches.any())


def match_rectangles(
    prediction,
    truths,
    angle_tolerance_deg: float = ANGLE_TOLERANCE_DEG,
    iou_threshold: float = IOU_THRESHOLD,
) -> RectangleMatch:
    """Compare one prediction ``(5,)`` with all ``truths`` ``(N, 5)`` at once.

    A truth matches when ``angle difference <= angle_tolerance_deg`` and
    ``IoU > iou_threshold``. An empty ``truths`` matches nothing.
    """
    if not 0.0 <= angle_tolerance_deg <= 90.0:
        raise ValueError(f"angle_tolerance_deg must be in [0, 90], got {angle_tolerance_deg}")
    if not 0.0 <= iou_threshold < 1.0:
        raise ValueError(f"iou_threshold must be in [0, 1), got {iou_threshold}")
    prediction = as_rectangle(prediction, "prediction")
    truths = as_rectangles(truths, "truths")
    ious = rectangle_ious(prediction, truths)
    angles = angle_difference(prediction[2], truths[:, 2])
    angle_ok = angles <= angle_tolerance_deg
    best_iou = float(ious[angle_ok].max()) if angle_ok.any() else 0.0
    return RectangleMatch(ious, angles, angle_ok & (ious > iou_threshold), best_iou)


def grasp_matches(
    prediction,
    truths,
    angle_tolerance_deg: float = ANGLE_TOLERANCE_DEG,
    iou_threshold: float = IOU_THRESHOLD,
) -> bool:
    """The Cornell rectangle metric: is ``prediction`` correct against positives ``truths``?"""
    return match_rectangles(prediction, truths, angle_tolerance_deg, iou_threshold).matched


def rectangle_accuracy(
    predictions,
    truths_per_image: Sequence,
    angle_tolerance_deg: float = ANGLE_TOLERANCE_DEG,
    iou_threshold: float = IOU_THRESHOLD,
) -> float:
    """Fraction of images whose single predicted rectangle is correct.

    Parameters
    ----------
    predictions
        ``(K, 5)``, the top-ranked rectangle of each of ``K`` images.
    truths_per_image
        ``K`` arrays of ground-truth positives, each ``(N_i, 5)``. An image
        without positives counts as a miss.
    """
    predictions = as_rectangles(predictions, "predictions")
    if len(predictions) == 0:
        raise ValueError("rectangle_accuracy needs at least one prediction")
    if len(truths_per_image) != len(predictions):
        raise ValueError(
            f"got {len(predictions)} predictions but {len(truths_per_image)} sets of truths"
        )
    hits = [
        grasp_matches(p, t, angle_tolerance_deg, iou_threshold)
        for p, t in zip(predictions, truths_per_image, strict=True)
    ]
    return float(np.mean(hits))
