"""Tests for the Cornell rectangle metric, against hand-computed cases."""

import numpy as np
import pytest

from grasp_env.geometry.metrics import (
    angle_difference,
    as_rectangle,
    grasp_matches,
    match_rectangles,
    rectangle_accuracy,
    rectangle_iou,
    rectangle_ious,
)

SQUARE = [0.0, 0.0, 0.0, 100.0, 100.0]


def square_at(x, angle_deg=0.0):
    return [x, 0.0, np.radians(angle_deg), 100.0, 100.0]


def test_identical_rectangles_have_iou_one():
    rect = [320.0, 240.0, 0.7, 60.0, 25.0]
    assert rectangle_iou(rect, rect) == pytest.approx(1.0)


def test_axis_aligned_known_overlap():
    # 40x20 at origin vs 40x20 shifted by (10, 5): overlap 30 x 15 = 450,
    # union 800 + 800 - 450 = 1150.
    a = [0.0, 0.0, 0.0, 40.0, 20.0]
    b = [10.0, 5.0, 0.0, 40.0, 20.0]
    assert rectangle_iou(a, b) == pytest.approx(450.0 / 1150.0)


def test_disjoint_rectangles_have_iou_zero():
    assert rectangle_iou(SQUARE, square_at(150.0)) == 0.0


def test_rectangle_rotated_90_degrees_about_its_centre():
    # 30 x 20 and its 90-degree turn share a 20 x 20 square: 400 / (600 + 600 - 400).
    a = [50.0, 50.0, 0.0, 30.0, 20.0]
    b = [50.0, 50.0, np.pi / 2, 30.0, 20.0]
    assert rectangle_iou(a, b) == pytest.approx(0.5)
    # Overlap is large but the jaws are perpendicular: not a match.
    assert not grasp_matches(b, [a])


def test_square_rotated_45_degrees_gives_regular_octagon():
    # Unit squares at 0 and 45 degrees intersect in an octagon of area 2 (sqrt 2 - 1).
    octagon = 2.0 * (np.sqrt(2.0) - 1.0)
    a = [0.0, 0.0, 0.0, 1.0, 1.0]
    b = [0.0, 0.0, np.pi / 4, 1.0, 1.0]
    assert rectangle_iou(a, b) == pytest.approx(octagon / (2.0 - octagon))


def test_angle_difference_wraps_mod_180():
    assert angle_difference(np.radians(89.0), np.radians(-89.0)) == pytest.approx(2.0)
    assert angle_difference(np.radians(10.0), np.radians(100.0)) == pytest.approx(90.0)
    assert angle_difference(np.radians(-80.0), np.radians(80.0)) == pytest.approx(20.0)
    many = angle_difference(np.radians([0.0, 45.0, 179.0]), 0.0)
    np.testing.assert_allclose(many, [0.0, 45.0, 1.0])


def test_angle_tolerance_boundary():
    truth = [square_at(0.0, 0.0)]
    assert grasp_matches(square_at(0.0, 29.0), truth)
    assert not grasp_matches(square_at(0.0, 31.0), truth)
    # The same across the +-90 degree wrap of the jaw axis.
    assert grasp_matches(square_at(0.0, -75.0), [square_at(0.0, 76.0)])


def test_iou_threshold_boundary_is_strict():
    # 100x100 squares shifted by d overlap (100 - d) * 100; IoU is exactly 0.25 at d = 60.
    assert rectangle_iou(SQUARE, square_at(60.0)) == pytest.approx(0.25, abs=1e-12)
    assert not grasp_matches(square_at(60.0), [SQUARE])
    assert grasp_matches(square_at(59.9), [SQUARE])
    assert not grasp_matches(square_at(60.1), [SQUARE])


def test_match_against_many_truths_takes_any():
    truths = np.array([square_at(300.0), square_at(0.0, 60.0), square_at(20.0, 10.0)])
    result = match_rectangles(SQUARE, truths)
    np.testing.assert_array_equal(result.matches, [False, False, True])
    assert result.matched
    # Each entry equals the one-to-one IoU.
    np.testing.assert_allclose(result.ious, [rectangle_iou(SQUARE, t) for t in truths])
    # Best IoU only counts truths within the angle tolerance (the 60-degree one overlaps more).
    assert result.best_iou == pytest.approx(result.ious[2])
    assert result.ious[1] > result.ious[2]


def test_no_truths_never_match():
    assert not grasp_matches(SQUARE, np.zeros((0, 5)))
    assert rectangle_ious(SQUARE, []).shape == (0,)


def test_rectangle_accuracy_counts_correct_images():
    predictions = [SQUARE, square_at(0.0), square_at(0.0, 45.0)]
    truths = [[square_at(10.0)], [square_at(90.0)], [square_at(0.0, 0.0), square_at(5.0, 40.0)]]
    assert rectangle_accuracy(predictions, truths) == pytest.approx(2.0 / 3.0)


@pytest.mark.parametrize(
    "bad",
    [[0.0, 0.0, 0.0, 10.0], [0.0, np.nan, 0.0, 10.0, 10.0], [0.0, 0.0, 0.0, -1.0, 10.0],
     [0.0, 0.0, 0.0, 10.0, 0.0], [0.0, 0.0, np.inf, 10.0, 10.0]],
)
def test_bad_rectangles_raise(bad):
    with pytest.raises(ValueError):
        rectangle_iou(bad, SQUARE)
    with pytest.raises(ValueError):
        grasp_matches(SQUARE, [SQUARE, bad])


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="predictions"):
        rectangle_accuracy([SQUARE, SQUARE], [[SQUARE]])
    with pytest.raises(ValueError):
        rectangle_accuracy(np.zeros((0, 5)), [])
    with pytest.raises(ValueError, match="angle_tolerance_deg"):
        grasp_matches(SQUARE, [SQUARE], angle_tolerance_deg=-1.0)
    with pytest.raises(ValueError, match="iou_threshold"):
        grasp_matches(SQUARE, [SQUARE], iou_threshold=1.5)
    with pytest.raises(ValueError, match="shape"):
        as_rectangle(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="finite"):
        angle_difference(np.nan, 0.0)
