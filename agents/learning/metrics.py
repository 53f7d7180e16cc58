"""The figures every training report and benchmark report computes: ROC AUC, accuracy /
precision / recall at a threshold, top-1 precision per scene, the Wilson interval of a rate,
and the calibrated "nothing graspable" threshold. Pure functions of arrays (no torch).

The threshold (:func:`calibrate_threshold`): the paper calls a rectangle graspable above a
score, VGN ends a round when no grasp's predicted quality reaches its threshold. Here the
threshold is set on validation trials (scenes of the training data kept out of fitting, never
the test split): the lowest score ``t`` at which the trials scoring at least ``t`` lift in at
least :data:`TARGET_PRECISION` of cases (precision >= 0.9: a grasp the agent still dares is
nine times in ten a success). It is in the evaluator's own score units and is stored in its
weight file's metadata (``summary["threshold"]``: the score, the rule, and its precision and
recall on the validation trials); a search whose best candidate scores below it answers
``found=False`` when the agent is made with ``threshold="calibrated"``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MIN_TRIALS", "RULE", "TARGET_PRECISION", "calibrate_threshold", "group_ids", "roc_auc",
           "threshold_metrics", "top1_precision", "wilson_interval"]


def roc_auc(scores, labels) -> float:
    """Area under the ROC curve (Mann-Whitney U with average ranks for ties).

    Returns NaN when only one class is present.
    """
    scores, labels = np.asarray(scores, np.float64), np.asarray(labels).astype(bool)
    n_pos = int(labels.sum())
    n_neg = labels.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    # Imported here: scipy.stats takes a second or more, and the benchmarks that import
    # this module for the Wilson interval never rank.
    from scipy.stats import rankdata

    ranks = rankdata(scores)  # 1-based, ties share their average rank
    return float((ranks[labels].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def threshold_metrics(scores: np.ndarray, labels: np.ndarray, threshold: float = 0.0) -> dict:
    """Accuracy, precision and recall of ``score > threshold`` (phi > 0 is P > 0.5)."""
    predicted = np.asarray(scores) > threshold
    labels = np.asarray(labels).astype(bool)
    true_pos = int((predicted & labels).sum())
    return {
        "accuracy": float((predicted == labels).mean()),
        "precision": true_pos / int(predicted.sum()) if predicted.any() else float("nan"),
        "recall": true_pos / int(labels.sum()) if labels.any() else float("nan"),
    }


def group_ids(*keys: np.ndarray) -> np.ndarray:
    """Dense integer id per row for the distinct combinations of ``keys``."""
    stacked = np.stack([np.asarray(k) for k in keys], axis=1)
    return np.unique(stacked, axis=0, return_inverse=True)[1].reshape(-1)


def top1_precision(scores: np.ndarray, labels: np.ndarray, groups: np.ndarray) -> dict:
    """How often the top-scored rectangle of each group (scene) is a successful grasp.

    Returns:
        ``precision`` over all groups, ``groups`` (count), and ``achievable``: the share
        of groups holding at least one positive (the best any scorer can reach).
    """
    scores, labels, groups = map(np.asarray, (scores, labels, groups))
    order = np.lexsort((-scores, groups))  # by group, best score first
    sorted_groups = groups[order]
    first = np.flatnonzero(np.r_[True, sorted_groups[1:] != sorted_groups[:-1]])
    any_positive = np.maximum.reduceat(labels[order].astype(np.int64), first)
    return {
        "precision": float(labels[order[first]].mean()),
        "groups": int(first.size),
        "achievable": float(any_positive.mean()),
    }


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float] | None:
    """Wilson score interval (95% by default) of a rate of ``successes`` in ``n`` trials; None
    without trials. Unlike the normal approximation it stays inside [0, 1] and is sound for
    rates near 0 or 1 and small ``n``, the lift rates of this benchmark."""
    if n <= 0:
        return None
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


TARGET_PRECISION = 0.9
MIN_TRIALS = 20
"""Fewer validation trials above the threshold than this are too few to trust."""
RULE = (f"lowest validation score t with precision(score >= t) >= {TARGET_PRECISION} over "
        f"at least {MIN_TRIALS} trials")


def calibrate_threshold(scores, labels, target: float = TARGET_PRECISION) -> dict:
    """The threshold record of validation ``scores`` and 0/1 ``labels``.

    Returns:
        ``score`` (None when no threshold reaches ``target`` on enough trials), ``rule``,
        ``target_precision``, and at the threshold ``precision``, ``recall`` and
        ``trials_above`` (counts on the validation trials), ``validation_trials``.

    Raises:
        ValueError: Shapes differ, labels not 0/1, or non-finite scores.
    """
    scores = np.asarray(scores, np.float64).reshape(-1)
    labels = np.asarray(labels).reshape(-1)
    if scores.shape != labels.shape:
        raise ValueError(f"scores {scores.shape} and labels {labels.shape} differ in shape")
    if not np.isin(labels, (0, 1)).all():
        raise ValueError("labels must be 0 or 1")
    if not np.all(np.isfinite(scores)):
        raise ValueError("scores must be finite")
    record = {"score": None, "rule": RULE, "target_precision": float(target),
              "validation_trials": int(scores.size), "precision": None, "recall": None,
              "trials_above": 0}
    positives = int(labels.sum())
    if scores.size == 0 or positives == 0:
        return record
    order = np.argsort(-scores, kind="stable")
    ranked, hits = scores[order], np.cumsum(labels[order])
    counts = np.arange(1, scores.size + 1)
    # Only cut between distinct scores: every trial tied with the threshold counts above it.
    last_of_value = np.r_[ranked[1:] != ranked[:-1], True]
    precision = hits / counts
    ok = np.flatnonzero(last_of_value & (precision >= target) & (counts >= MIN_TRIALS))
    if len(ok) == 0:
        return record
    k = int(ok[-1])  # the most trials still precise enough: the lowest such threshold
    record.update(score=float(ranked[k]), precision=float(precision[k]),
                  recall=float(hits[k] / positives), trials_above=int(counts[k]))
    return record
