"""The robustness study's statistics count every run (issue 18.3): checked on a synthetic set
of runs with failures against scipy's binomial intervals and explicit order statistics."""

from __future__ import annotations

import numpy as np
import pytest

from par4_pino.analysis.studies._common import (
    failure_rate,
    quantiles_of_all,
    scores_of_all_runs,
    wilson_interval,
)
from par4_pino.analysis.studies.robustness import (
    N_METRICS,
    _paired,
    interference_failures,
)

stats = pytest.importorskip("scipy.stats")


@pytest.mark.parametrize(("k", "n"), [(0, 20), (3, 20), (10, 20), (20, 20), (109, 200), (1, 7)])
def test_wilson_interval_is_scipys(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    np.testing.assert_allclose(wilson_interval(k, n), (ci.low, ci.high), rtol=1e-12, atol=1e-15)


def test_bad_counts_are_refused():
    for k, n in ((3, 2), (-1, 5), (0, 0)):
        with pytest.raises(ValueError, match="need 0 <= failed <= n"):
            wilson_interval(k, n)


def _synthetic(seed: int = 4, n: int = 41, failed: int = 13):
    rng = np.random.default_rng(seed)
    x = rng.lognormal(-7.0, 0.5, (n, 4))
    ok = np.ones(n, dtype=bool)
    ok[rng.choice(n, failed, replace=False)] = False
    x[~ok] = np.nan  # what a failed run carries
    return x, ok


def test_quantiles_count_the_failures_as_the_worst_runs():
    """The median over all 41 runs with 13 failures is the 21st smallest score (inverted CDF,
    ceil(0.5·41) = 21), not the median of the 28 survivors; the 95 % quantile (39th) is a
    failure."""
    x, ok = _synthetic()
    worst = np.max(scores_of_all_runs(x, ok), axis=1)
    assert np.all(np.isposinf(worst[~ok])) and np.all(np.isfinite(worst[ok]))
    order = np.sort(worst)
    q = quantiles_of_all(worst)
    assert q[0] == order[int(np.ceil(0.05 * 41)) - 1]
    assert q[1] == order[20] and q[1] > np.median(worst[ok])
    assert np.isposinf(q[2])
    # the survivors-only median the issue criticised is smaller: the bias is real here
    rate = failure_rate(ok)
    assert (rate["failed"], rate["runs"]) == (13, 41) and rate["rate"] == pytest.approx(13 / 41)
    ci = stats.binomtest(13, 41).proportion_ci(method="wilson")
    np.testing.assert_allclose(rate["ci95"], (ci.low, ci.high), rtol=1e-12)


def test_paired_comparison_over_all_plants():
    inf = np.inf
    a = np.array([1.0, 1.0, inf, inf, 2.0, 1.0])
    b = np.array([2.0, inf, 1.0, inf, 1.0, 1.005])
    r = _paired(a, b)
    # better: plant 0 (smaller), 1 (b failed); worse: 2 (a failed), 4; tie: 3 (both), 5 (< 1 %)
    assert (r["better"], r["worse"], r["tie"]) == (2 / 6, 2 / 6, 2 / 6)
    assert (r["plants"], r["both_ran"]) == (6, 3)


def test_interference_sweep_is_each_runs_gap_range():
    m = np.full((4, N_METRICS), 1.0)
    m[:, 13:15] = [[0.001, 0.1], [0.0004, 0.1], [0.01, 0.3], [np.nan, np.nan]]
    m[1, 12] = 0.0  # the study's limits (0.5 mm) refused run 1
    np.testing.assert_array_equal(interference_failures(m, 5e-4, 0.55), [0, 1, 0, 1])
    np.testing.assert_array_equal(interference_failures(m, 2e-3, 0.55), [1, 1, 0, 1])
    np.testing.assert_array_equal(interference_failures(m, 1e-4, 0.2), [0, 0, 1, 1])
    m[0, 15] = 0.0  # a drift fails whatever the limits
    assert interference_failures(m, 1e-9, 10.0)[0]
