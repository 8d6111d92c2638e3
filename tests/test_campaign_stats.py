"""Failure statistics of a campaign against scipy and closed forms (core.mc_stats)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from flv_ros.core.mc_stats import clopper_pearson, failure_record, runs_needed


@pytest.mark.parametrize("k,n", [(0, 1), (0, 20), (1, 20), (7, 20), (20, 20), (3, 1000),
                                 (0, 3688), (250, 1000)])
def test_clopper_pearson_equals_scipy_exact_interval(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    lo, hi = clopper_pearson(k, n)
    assert lo == pytest.approx(ci.low, rel=1e-9, abs=1e-15)
    assert hi == pytest.approx(ci.high, rel=1e-9, abs=1e-15)


def test_clopper_pearson_closed_forms_at_the_edges():
    # k = 0: upper = 1 - (alpha/2)^(1/n); k = n: lower = (alpha/2)^(1/n)
    for n in (1, 5, 100, 3000):
        assert clopper_pearson(0, n)[1] == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-12)
        assert clopper_pearson(n, n)[0] == pytest.approx(0.025 ** (1 / n), rel=1e-12)


def test_runs_needed_with_no_failure_is_the_closed_form():
    for target in (0.1, 0.01, 0.001, 1e-4):
        n = runs_needed(0, 500, target)
        assert n == math.ceil(math.log(0.025) / math.log(1 - target))
        assert clopper_pearson(0, n)[1] <= target < clopper_pearson(0, n - 1)[1]
    assert runs_needed(0, 1, 0.001) == 3688


def test_runs_needed_at_the_observed_fraction():
    """2 failures in 1000 (0.2 %) against a 1 % bound: at the first N that is a multiple
    of 500 (a whole count of 0.2 % failures) at or above the answer, scipy's exact
    interval is below 1 %; at the last multiple below it, above."""
    n = runs_needed(2, 1000, 0.01)
    assert n is not None and 500 < n < 100000
    above = -(-n // 500) * 500
    below = (n - 1) // 500 * 500
    ci = stats.binomtest(above // 500, above).proportion_ci(method="exact")
    assert ci.high <= 0.01
    ci = stats.binomtest(below // 500, below).proportion_ci(method="exact")
    assert ci.high > 0.01
    assert runs_needed(10, 1000, 0.01) is None  # observed 1 % is not below the bound
    assert runs_needed(20, 1000, 0.01) is None


def test_failure_record_counts_unstable_runs():
    st = np.array([True] * 18 + [False] * 2)
    rec = failure_record(st, 0.05)
    assert rec["failures"] == 2 and rec["n"] == 20 and rec["failure_fraction"] == 0.1
    assert rec["interval"] == list(clopper_pearson(2, 20)) and rec["target_met"] is False
    assert rec["runs_needed"] is None
