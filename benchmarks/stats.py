"""Statistics the reports share: Wilson intervals of rates, bootstrap intervals of speed-ups,
the exact McNemar test of two agents' outcomes on the same scenes, medians with their IQR.

Pure functions of lists of numbers; the bootstrap draws from a generator seeded by its
caller, so a report is the same every time it is written from the same runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agents.learning.metrics import wilson_interval

__all__ = ["mcnemar_exact", "median_iqr", "speedup_interval", "wilson_interval"]

BOOTSTRAP_RESAMPLES = 2000


def median_iqr(values: Sequence[float]) -> tuple[float, float, float] | None:
    """``(median, first quartile, third quartile)`` of ``values``; None if there are none."""
    if not len(values):
        return None
    q1, median, q3 = np.percentile(np.asarray(values, dtype=np.float64), [25, 50, 75])
    return float(median), float(q1), float(q3)


def speedup_interval(base: Sequence[float], other: Sequence[float], seed: int = 0,
                     resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95
                     ) -> tuple[float, float, float] | None:
    """The speed-up ``median(base) / median(other)`` of paired samples (``base[i]`` and
    ``other[i]`` timed on the same scene) with a percentile bootstrap interval: scenes are
    resampled with replacement, both agents' times together, ``resamples`` times.

    Returns ``(speed-up, low, high)``, or None without pairs or with a zero median.
    """
    base, other = np.asarray(base, dtype=np.float64), np.asarray(other, dtype=np.float64)
    if base.shape != other.shape:
        raise ValueError(f"paired samples differ in length: {base.shape} vs {other.shape}")
    if not len(base) or np.median(other) <= 0:
        return None
    point = float(np.median(base) / np.median(other))
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(base), size=(resamples, len(base)))
    ratios = np.median(base[picks], axis=1) / np.maximum(np.median(other[picks], axis=1), 1e-300)
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(ratios, [tail, 100 - tail])
    return point, float(low), float(high)


def mcnemar_exact(a: Sequence[bool], b: Sequence[bool]) -> dict:
    """The exact (binomial) McNemar test of paired outcomes: ``a[i]`` and ``b[i]`` are two
    agents' lift outcomes on scene ``i``.

    Only discordant scenes count: ``a_only`` (a lifted, b did not) and ``b_only``. Under the
    null hypothesis (the same success rate) each discordant scene goes either way with
    probability 1/2; the two-sided p-value is twice the smaller binomial tail, capped at 1.
    """
    if len(a) != len(b):
        raise ValueError(f"paired outcomes differ in length: {len(a)} vs {len(b)}")
    a_only = sum(bool(x) and not bool(y) for x, y in zip(a, b, strict=True))
    b_only = sum(bool(y) and not bool(x) for x, y in zip(a, b, strict=True))
    n = a_only + b_only
    tail = sum(math.comb(n, k) for k in range(min(a_only, b_only) + 1)) / 2**n if n else 1.0
    return {"pairs": len(a), "a_only": a_only, "b_only": b_only,
            "p_value": float(min(1.0, 2 * tail))}
