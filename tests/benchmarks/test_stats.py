"""benchmarks.stats: Wilson intervals, the bootstrap speed-up interval, exact McNemar."""

import numpy as np
import pytest

from benchmarks.stats import mcnemar_exact, median_iqr, speedup_interval, wilson_interval


@pytest.mark.parametrize("successes, n, low, high", [
    (0, 1, 0.0, 0.7935),   # one failure: nearly anything is possible
    (10, 10, 0.7225, 1.0),  # all lifted in 10: still not above 72% with confidence
    (5, 10, 0.2366, 0.7634),
    (57, 60, 0.8630, 0.9829),
])
def test_wilson_interval_known_values(successes, n, low, high):
    interval = wilson_interval(successes, n)
    assert interval == pytest.approx((low, high), abs=1e-4)
    assert 0.0 <= interval[0] <= successes / n <= interval[1] <= 1.0


def test_no_trials_no_interval():
    assert wilson_interval(0, 0) is None
    assert median_iqr([]) is None
    assert speedup_interval([], []) is None


def test_median_iqr():
    assert median_iqr([1, 2, 3, 4, 5]) == (3.0, 2.0, 4.0)


def test_speedup_interval_holds_the_ratio_and_is_seeded():
    rng = np.random.default_rng(0)
    base = rng.lognormal(0.0, 0.3, 60)
    other = base / 5 * rng.lognormal(0.0, 0.1, 60)
    point, low, high = speedup_interval(base, other, seed=1)
    assert low < point < high and 4.0 < point < 6.0 and low > 3.5 and high < 7.0
    assert speedup_interval(base, other, seed=1) == (point, low, high)
    wider = speedup_interval(base[:8], other[:8], seed=1)
    assert wider[2] - wider[1] > high - low  # fewer scenes, a wider interval
    with pytest.raises(ValueError, match="differ in length"):
        speedup_interval(base, other[:5])


@pytest.mark.parametrize("a_only, b_only, p", [
    (0, 0, 1.0),
    (5, 0, 0.0625),       # 2 * 0.5**5
    (10, 2, 0.03857),     # scipy.stats.binomtest(2, 12).pvalue
    (3, 3, 1.0),
])
def test_mcnemar_exact_known_values(a_only, b_only, p):
    both = 7
    a = [True] * both + [True] * a_only + [False] * b_only + [False] * 4
    b = [True] * both + [False] * a_only + [True] * b_only + [False] * 4
    result = mcnemar_exact(a, b)
    assert result["a_only"] == a_only and result["b_only"] == b_only
    assert result["pairs"] == len(a)
    assert result["p_value"] == pytest.approx(p, abs=1e-4)
