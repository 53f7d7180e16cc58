"""The calibrated threshold: the lowest score whose trials above lift 90% of the time."""

import numpy as np
import pytest

from agents.learning.calibration import MIN_TRIALS, calibrate_threshold


def test_the_threshold_is_the_lowest_score_precise_enough():
    rng = np.random.default_rng(0)
    scores = rng.normal(size=2000)
    labels = (rng.random(2000) < 1 / (1 + np.exp(-3 * scores))).astype(np.uint8)
    record = calibrate_threshold(scores, labels)
    t = record["score"]
    above = scores >= t
    assert labels[above].mean() >= 0.9 and record["trials_above"] == above.sum()
    # Any lower distinct score lets in trials that bring precision below 0.9.
    lower = np.sort(scores[scores < t])[::-1][:50]
    assert all(labels[scores >= s].mean() < 0.9 for s in lower)
    assert record["recall"] == pytest.approx(labels[above].sum() / labels.sum())


def test_no_threshold_when_nothing_is_precise_enough():
    scores = np.arange(100.0)
    labels = np.zeros(100, np.uint8)
    labels[::3] = 1
    assert calibrate_threshold(scores, labels)["score"] is None
    # A perfect ranking, but too few positives for MIN_TRIALS trials at 0.9: none either.
    labels = (scores >= 100 - (MIN_TRIALS - 3)).astype(np.uint8)
    assert calibrate_threshold(scores, labels)["score"] is None
    labels = (scores >= 50).astype(np.uint8)
    assert calibrate_threshold(scores, labels)["score"] == 45.0  # 50 of 55 above: 0.909


def test_ties_count_above_and_bad_input_is_refused():
    scores = np.array([1.0] * 30 + [0.0] * 30)
    labels = np.array([1] * 28 + [0] * 2 + [0] * 30, np.uint8)
    assert calibrate_threshold(scores, labels)["score"] == 1.0
    with pytest.raises(ValueError, match="shape"):
        calibrate_threshold([1.0, 2.0], [1])
    with pytest.raises(ValueError, match="0 or 1"):
        calibrate_threshold([1.0], [2])
    with pytest.raises(ValueError, match="finite"):
        calibrate_threshold([np.nan], [1])
