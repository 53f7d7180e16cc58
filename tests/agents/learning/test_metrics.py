"""agents.learning.metrics: ROC AUC, threshold figures, top-1 per scene, Wilson, and the
calibrated threshold (the lowest score whose trials above lift 90% of the time)."""

import numpy as np
import pytest

from agents.learning.metrics import (
    MIN_TRIALS,
    calibrate_threshold,
    group_ids,
    roc_auc,
    threshold_metrics,
    top1_precision,
    wilson_interval,
)


def pairwise_auc(scores, labels):
    pos, neg = scores[labels == 1], scores[labels == 0]
    diff = pos[:, None] - neg[None, :]
    return (diff > 0).mean() + 0.5 * (diff == 0).mean()


def test_roc_auc_matches_pairwise_definition_with_ties():
    rng = np.random.default_rng(0)
    scores = rng.integers(0, 5, size=200).astype(float)  # many ties
    labels = (rng.random(200) < 0.3).astype(np.uint8)
    assert roc_auc(scores, labels) == pytest.approx(pairwise_auc(scores, labels))
    assert roc_auc(np.array([0.1, 0.9]), np.array([0, 1])) == 1.0
    assert roc_auc(np.array([0.9, 0.1]), np.array([0, 1])) == 0.0
    assert np.isnan(roc_auc(np.array([0.1, 0.2]), np.array([1, 1])))


def test_threshold_metrics():
    metrics = threshold_metrics(np.array([2.0, -1.0, 0.5, -3.0]), np.array([1, 1, 0, 0]))
    assert metrics == {"accuracy": 0.5, "precision": 0.5, "recall": 0.5}


def test_top1_precision_takes_best_scored_rectangle_of_each_scene():
    scores = np.array([0.2, 0.9, 0.1, 5.0, 4.0, -1.0, -2.0])
    labels = np.array([0, 1, 0, 0, 1, 0, 0])
    groups = np.array([0, 0, 0, 1, 1, 2, 2])
    result = top1_precision(scores, labels, groups)
    assert result == {
        "precision": pytest.approx(1 / 3),
        "groups": 3,
        "achievable": pytest.approx(2 / 3),
    }


def test_group_ids_distinguish_seed_and_index_pairs():
    ids = group_ids(np.array([1, 1, 2, 2, 1]), np.array([0, 1, 0, 0, 0]))
    assert ids[0] == ids[4] and ids[2] == ids[3]
    assert len({ids[0], ids[1], ids[2]}) == 3


def test_the_benchmarks_use_this_wilson_interval():
    from benchmarks import stats

    assert stats.wilson_interval is wilson_interval
    assert wilson_interval(0, 0) is None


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
