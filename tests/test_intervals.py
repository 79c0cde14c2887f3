"""The one rule for probabilities (sfuq.stats.intervals.probability_interval) and the binomial
intervals under it, against closed forms and scipy.stats.binomtest."""

import math

import numpy as np
import pytest
from scipy.stats import binomtest

from sfuq.errors import SfuqError
from sfuq.stats.intervals import binomial_proportion, probability_interval, replicate_interval

Z95 = 1.959963984540054  # normal quantile of 0.975

CASES = [(0, 1), (0, 10), (1, 10), (3, 10), (10, 10), (0, 2048), (7, 2048), (2047, 2048),
         (2048, 2048), (500, 1000)]


@pytest.mark.parametrize("k,n", CASES)
@pytest.mark.parametrize("conf", [0.9, 0.95, 0.99])
def test_binomial_intervals_equal_scipy_binomtest(k, n, conf):
    ci = binomtest(k, n).proportion_ci(confidence_level=conf, method="wilson")
    r = binomial_proportion(k, n, conf_level=conf)
    assert float(r["low"]) == pytest.approx(ci.low, abs=1e-12)
    assert float(r["high"]) == pytest.approx(ci.high, abs=1e-12)
    ci = binomtest(k, n).proportion_ci(confidence_level=conf, method="exact")
    r = binomial_proportion(k, n, conf_level=conf, method="clopper-pearson")
    assert float(r["low"]) == pytest.approx(ci.low, abs=1e-10)
    assert float(r["high"]) == pytest.approx(ci.high, abs=1e-10)


def test_binomial_interval_hand_values_at_zero_and_n():
    n = 10
    w = binomial_proportion(np.array([0, n]), n)
    # Wilson at k = 0: [0, z^2 / (n + z^2)]; at k = n: [n / (n + z^2), 1]
    np.testing.assert_allclose(w["high"][0], Z95**2 / (n + Z95**2), rtol=1e-12)
    np.testing.assert_allclose(w["low"][1], n / (n + Z95**2), rtol=1e-12)
    assert w["low"][0] == 0.0 and w["high"][1] == 1.0
    c = binomial_proportion(np.array([0, n]), n, method="clopper-pearson")
    # Clopper-Pearson at k = 0: [0, 1 - (alpha/2)^(1/n)]; at k = n: [(alpha/2)^(1/n), 1]
    np.testing.assert_allclose(c["high"][0], 1.0 - 0.025 ** (1.0 / n), rtol=1e-12)
    np.testing.assert_allclose(c["low"][1], 0.025 ** (1.0 / n), rtol=1e-12)


def test_binomial_proportion_refuses_an_unknown_method_and_level():
    with pytest.raises(SfuqError, match="clopper-pearson"):
        binomial_proportion(1, 10, method="agresti")
    with pytest.raises(SfuqError, match="conf_level"):
        binomial_proportion(1, 10, conf_level=1.0)


def test_replicates_that_agree_at_one_get_the_pooled_wilson_interval():
    # the sobol sampler's 8 replicates of 256 all spacefaring: their spread is 0
    r = probability_interval([256] * 8, [256] * 8)
    assert r["p"] == 1.0 and r["high"] == 1.0
    assert r["low"] == pytest.approx(2048 / (2048 + Z95**2), rel=1e-12)
    assert "agree exactly" in r["method"]
    r0 = probability_interval([0] * 8, [256] * 8, method="clopper-pearson")
    assert r0["low"] == 0.0
    assert r0["high"] == pytest.approx(1.0 - 0.025 ** (1.0 / 2048), rel=1e-12)


def test_replicates_that_differ_give_their_student_t_interval():
    k = np.array([250, 251, 256, 240, 256, 256, 256, 256])
    n = np.full(8, 256)
    r = probability_interval(k, n)
    se, lo, hi = replicate_interval(k / n)
    assert r["p"] == pytest.approx(k.sum() / n.sum(), rel=1e-15)
    assert r["se"] == se and r["low"] == lo and r["high"] == min(1.0, hi)
    assert r["method"] == "Student-t interval from 8 independent replicates"


def test_one_count_is_wilson_and_a_qmc_replicate_is_labelled_approximate():
    r = probability_interval(3, 10)
    w = binomial_proportion(3, 10)
    assert (r["low"], r["high"], r["se"]) == (float(w["low"]), float(w["high"]),
                                             float(w["se"]))
    assert r["method"] == "Wilson score interval"
    assert "approximates" in probability_interval(3, 10, iid=False)["method"]


def test_many_probabilities_at_once_equal_one_at_a_time():
    rng = np.random.default_rng(5)
    n = rng.integers(1, 40, size=(4, 30))
    k = rng.binomial(n, rng.choice([0.0, 0.02, 0.5, 0.98, 1.0], size=30))
    many = probability_interval(k, n)
    for j in range(30):
        one = probability_interval(k[:, j], n[:, j])
        for key in ("p", "se", "low", "high"):
            assert many[key][j] == pytest.approx(one[key], rel=1e-12, abs=1e-15)
        assert many["method"][j] == one["method"]


@pytest.mark.parametrize("method", ["wilson", "clopper-pearson"])
def test_never_zero_width(method):
    rng = np.random.default_rng(11)
    for reps in (1, 2, 8):
        n = rng.integers(1, 300, size=(reps, 200))
        p = rng.choice([0.0, 1e-3, 0.3, 0.999, 1.0], size=200)
        k = rng.binomial(n, p)
        r = probability_interval(k, n, method=method)
        assert np.all(r["high"] > r["low"])
        assert np.all((r["low"] <= r["p"]) & (r["p"] <= r["high"]))
        assert np.all((r["low"] >= 0.0) & (r["high"] <= 1.0))


def test_no_sample_gives_nan():
    r = probability_interval(0, 0)
    assert math.isnan(r["p"]) and math.isnan(r["low"]) and math.isnan(r["high"])


def test_p_below_of_replicates_that_agree_is_not_certain():
    import pandas as pd

    from sfuq.analyses.spread import ceiling_spread

    # 4 replicates of 8 ceilings, all below 10 Earth masses and none below 5: P(ceiling < 10)
    # is 1 and P(ceiling < 5) is 0 in every replicate, so their spread is 0
    rng = np.random.default_rng(3)
    c = rng.uniform(6.0, 9.5, 32)
    df = pd.DataFrame({"surface_pressure": 1.0, "ceiling": c, "replicate": np.repeat(range(4), 8),
                       "sample": np.arange(32)})
    r = ceiling_spread(df, thresholds=(5.0, 10.0, 8.0), n_boot=50, rng=1).iloc[0]
    assert r["p_below_10"] == 1.0 and r["p_below_10_high"] == 1.0
    assert r["p_below_10_low"] == pytest.approx(32 / (32 + Z95**2), rel=1e-12)
    assert r["p_below_5"] == 0.0 and r["p_below_5_low"] == 0.0
    assert r["p_below_5_high"] == pytest.approx(Z95**2 / (32 + Z95**2), rel=1e-12)
    # where they differ, their Student-t interval, as before
    k = [np.count_nonzero(c[8 * i:8 * i + 8] < 8.0) for i in range(4)]
    se, lo, hi = replicate_interval(np.array(k) / 8)
    assert r["p_below_8_se"] == pytest.approx(se, rel=1e-12)
    assert r["p_below_8_low"] == pytest.approx(max(0.0, lo), rel=1e-12)
