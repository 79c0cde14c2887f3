"""The compiled bootstrap sums of the Sobol' estimators (:mod:`sfuq.stats.sobol_sums`) against
numpy's reductions of the resampled arrays they replace, and SALib's analysis at a design of
thousands of rows: the same numbers, bit for bit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sfuq.stats.sobol import salib_sobol_analyze
from sfuq.stats.sobol_sums import first_total_sums


@pytest.mark.parametrize(("n", "d", "resamples"), [(1, 1, 2), (7, 3, 5), (3000, 4, 100),
                                                    (20000, 2, 17)])
def test_the_sums_are_numpys(n, d, resamples):
    rng = np.random.default_rng(n + d)
    scale = 10.0 ** rng.uniform(-3, 3, n)  # terms of many magnitudes: the order shows
    a, b = rng.standard_normal(n) * scale, rng.standard_normal(n) * scale
    ab = rng.standard_normal((n, d)) * scale[:, None]
    r = rng.integers(n, size=(n, resamples)).astype(np.int32)
    var, s1, st, lo, hi = first_total_sums(a, b, ab, r)
    ar, br = a[r], b[r]
    assert np.array_equal(var, np.var(np.r_[ar, br], axis=0))
    for j in range(d):
        abj = ab[:, j][r]
        assert np.array_equal(s1[j] / n, np.mean(br * (abj - ar), axis=0))
        assert np.array_equal(0.5 * (st[j] / n), 0.5 * np.mean((ar - abj) ** 2, axis=0))
    assert (lo, hi) == (min(ar.min(), br.min()), max(ar.max(), br.max()))


@pytest.mark.parametrize("second", [False, True])
def test_salib_numbers_on_a_larger_design(second):
    from SALib.analyze import sobol as salib
    from SALib.sample import sobol as salib_sample

    problem = {"names": ["a", "b", "c"], "num_vars": 3, "bounds": [[0, 1]] * 3}
    x = salib_sample.sample(problem, 2048, calc_second_order=second, seed=5)
    y = np.exp(x[:, 0]) + 3 * x[:, 1] ** 3 * x[:, 2] + 0.1 * x[:, 2]
    prob = {k: v for k, v in problem.items() if k != "bounds"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = salib.analyze(prob, y, calc_second_order=second, num_resamples=100, seed=4)
    ours = salib_sobol_analyze(prob, y, calc_second_order=second, num_resamples=100,
                               conf_level=0.95, seed=4)
    for k in ["S1", "S1_conf", "ST", "ST_conf"] + (["S2", "S2_conf"] if second else []):
        assert np.array_equal(np.asarray(ref[k]), ours[k], equal_nan=True), k
