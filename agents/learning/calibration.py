"""The calibrated "nothing graspable" threshold of a learned evaluator.

The paper calls a rectangle graspable above a score, VGN ends a round when no grasp's
predicted quality reaches its threshold. Here the threshold is set on validation trials
(scenes of the training data kept out of fitting, never the test split): the lowest score
``t`` at which the trials scoring at least ``t`` lift in at least :data:`TARGET_PRECISION`
of cases (precision >= 0.9: a grasp the agent still dares is nine times in ten a success).
It is in the evaluator's own score units and is stored in its weight file's metadata
(``summary["threshold"]``: the score, the rule, and its precision and recall on the
validation trials); a search whose best candidate scores below it answers ``found=False``
when the agent is made with ``threshold="calibrated"``.
"""

from __future__ import annotations

import numpy as np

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
