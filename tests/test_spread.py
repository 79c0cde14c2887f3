"""Ceiling spread: quantiles with censoring, bootstrap intervals, binomial errors, figures."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from sfuq.analyses.spread import (
    ceiling_quantiles,
    ceiling_spread,
    plot_ceiling_distribution,
    plot_ceiling_ecdf,
)
from sfuq.errors import SfuqError
from sfuq.stats.intervals import binomial_proportion, bootstrap_quantiles, censored_quantile

PROBS = [0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0]


@pytest.mark.parametrize("n", [1, 2, 7, 100, 1001])
def test_quantiles_match_numpy_without_censoring(n):
    x = np.random.default_rng(n).lognormal(np.log(11.5), 0.2, n)
    np.testing.assert_allclose(censored_quantile(x, PROBS), np.quantile(x, PROBS),
                               rtol=1e-12, atol=0)


@pytest.mark.parametrize("n_censored", [0, 1, 5, 50, 99, 100])
def test_censored_quantiles_exact_below_and_inf_above(n_censored):
    rng = np.random.default_rng(n_censored)
    x = rng.normal(11.5, 1.5, 100)
    x[rng.choice(100, n_censored, replace=False)] = np.inf
    probs = np.linspace(0, 1, 41)
    got = censored_quantile(x, probs)
    # A huge finite stand-in for inf: wherever numpy's interpolation does not touch it, the
    # quantile is exact; wherever it does, ours must say inf.
    ref = np.quantile(np.where(np.isinf(x), 1e300, x), probs)
    touched = ref > 1e200
    assert np.all(np.isinf(got[touched]))
    np.testing.assert_allclose(got[~touched], ref[~touched], rtol=1e-12)


def test_bootstrap_interval_brackets_estimate_and_is_reproducible():
    x = np.random.default_rng(1).normal(size=500)
    est, lo, hi = bootstrap_quantiles(x, [0.05, 0.5, 0.95], n_boot=400, rng=11)
    np.testing.assert_allclose(est, np.quantile(x, [0.05, 0.5, 0.95]), rtol=1e-12)
    assert np.all(lo <= est) and np.all(est <= hi) and np.all(lo < hi)
    again = bootstrap_quantiles(x, [0.05, 0.5, 0.95], n_boot=400, rng=11)
    np.testing.assert_array_equal(np.r_[lo, hi], np.r_[again[1], again[2]])
    # seed 0 is a seed (not "no seed"), and a Generator gives the same stream as its seed
    a = bootstrap_quantiles(x, [0.5], n_boot=50, rng=0)
    b = bootstrap_quantiles(x, [0.5], n_boot=50, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(np.r_[a], np.r_[b])
    # batching does not change the result
    c = bootstrap_quantiles(x, [0.5], n_boot=50, rng=0, max_elements=700)
    np.testing.assert_array_equal(np.r_[a], np.r_[c])


def test_bootstrap_interval_covers_true_quantile():
    """Coverage of the 90% percentile interval of the median of N(0, 1) samples (true 0)."""
    rng = np.random.default_rng(2024)
    reps, hits = 200, 0
    for child in rng.spawn(reps):
        x = child.normal(size=80)
        _, lo, hi = bootstrap_quantiles(x, [0.5], n_boot=300, conf_level=0.9, rng=child)
        hits += int(lo[0] <= 0.0 <= hi[0])
    # Binomial sampling error of the coverage over 200 replications is 0.021; allow 4 sigma
    # below and the small conservatism of the percentile interval for a median above.
    assert 0.9 - 4 * 0.0212 <= hits / reps <= 0.99


def test_bootstrap_censored_interval_reaches_inf():
    x = np.r_[np.linspace(9, 13, 90), np.full(10, np.inf)]
    est, lo, hi = bootstrap_quantiles(x, [0.5, 0.95], n_boot=200, rng=3)
    assert np.isfinite(est[0]) and np.isfinite(hi[0])
    assert np.isinf(est[1]) and np.isinf(hi[1])


def test_binomial_proportion():
    r = binomial_proportion(np.array([0, 3, 10]), 10, conf_level=0.95)
    np.testing.assert_allclose(r["p"], [0.0, 0.3, 1.0])
    np.testing.assert_allclose(r["se"], [0.0, np.sqrt(0.3 * 0.7 / 10), 0.0])
    # Wilson interval with zero successes: [0, z^2 / (n + z^2)]
    z = 1.959963984540054
    assert r["low"][0] == pytest.approx(0.0, abs=1e-15)
    assert r["high"][0] == pytest.approx(z**2 / (10 + z**2), rel=1e-12)
    assert r["high"][2] == pytest.approx(1.0, abs=1e-15)
    assert np.all(r["low"] <= r["p"]) and np.all(r["p"] <= r["high"])


def _ceilings():
    c1 = np.array([9.0, 9.5, 10.5, 11.0, 11.6, 12.0, 13.0, np.inf])
    b1 = ["engines", "engines", "launch_mass", "engines", "engines", "staging", "engines", "none"]
    c2 = np.array([8.0, 10.0, 11.4, 11.5, 11.7, 12.5])
    b2 = ["engines"] * 4 + ["launch_mass"] * 2
    return pd.DataFrame({
        "sample": np.r_[np.arange(8), np.arange(6)],
        "surface_pressure": np.r_[np.full(8, 1.0), np.full(6, 0.1)],
        "ceiling": np.r_[c1, c2],
        "ceiling_binding": pd.Categorical(b1 + b2),
    }), c1, c2


def test_ceiling_spread_known_sample():
    df, c1, c2 = _ceilings()
    s = ceiling_spread(df, n_boot=200, rng=5).set_index("surface_pressure")
    assert list(s.index) == [0.1, 1.0]
    r = s.loc[1.0]
    assert r["n"] == 8 and r["n_censored"] == 1 and r["censored_share"] == 1 / 8
    fin = c1[np.isfinite(c1)]
    assert r["mean_uncensored"] == pytest.approx(fin.mean(), rel=1e-12)
    assert r["std_uncensored"] == pytest.approx(fin.std(ddof=1), rel=1e-12)
    assert r["q50"] == pytest.approx(11.3)  # position (n - 1) 0.5 = 3.5: between 11.0 and 11.6
    assert np.isinf(r["q95"])  # (n - 1) 0.95 = 6.65 interpolates towards the censored value
    assert r["q05"] == pytest.approx(np.quantile(np.where(np.isinf(c1), 1e300, c1), 0.05))
    assert r["p_below_10"] == 2 / 8  # 9.0, 9.5; the censored sample is not below
    assert r["p_below_10_se"] == pytest.approx(np.sqrt(0.25 * 0.75 / 8))
    assert r["p_below_11.5"] == 4 / 8
    assert r["share_engines"] == 5 / 8 and r["share_launch_mass"] == 1 / 8
    assert r["share_staging"] == 1 / 8 and r["share_none"] == 1 / 8
    r = s.loc[0.1]
    assert r["n_censored"] == 0 and r["q50"] == pytest.approx(np.quantile(c2, 0.5))
    assert r["p_below_11.5"] == 3 / 6  # 11.5 itself is not below
    assert s.attrs["censoring"].startswith("quantiles keep +inf")


def test_ceiling_spread_reproducible_and_per_pressure_streams():
    df, _, _ = _ceilings()
    a = ceiling_spread(df, n_boot=100, rng=9)
    b = ceiling_spread(df, n_boot=100, rng=9)
    pd.testing.assert_frame_equal(a, b)
    q = ceiling_quantiles(df, [0.05, 0.5], n_boot=100, rng=9)
    assert list(q.columns) == ["surface_pressure", "prob", "quantile", "ci_low", "ci_high",
                               "censored"]
    # the long form uses the same per-pressure children, so the intervals agree
    qa = q[(q["surface_pressure"] == 1.0) & (q["prob"] == 0.5)].iloc[0]
    assert qa["quantile"] == a.loc[a["surface_pressure"] == 1.0, "q50"].iloc[0]


def test_ceiling_spread_rejects_nan():
    df, _, _ = _ceilings()
    df.loc[3, "ceiling"] = np.nan
    with pytest.raises(SfuqError, match="ceiling at 1 bar: 1 NaN"):
        ceiling_spread(df, n_boot=10)
    with pytest.raises(SfuqError, match="column 'ceiling' missing"):
        ceiling_spread(df.drop(columns="ceiling"))


def test_figures_have_units(texts_inside):
    df, _, _ = _ceilings()
    for fig in (plot_ceiling_distribution(df), plot_ceiling_ecdf(df)):
        assert isinstance(texts_inside(fig), Figure)
        ax = fig.axes[0]
        assert "[Earth masses]" in ax.get_xlabel()
        assert "[" in ax.get_ylabel()
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any("Hippke" in t for t in labels) and any("11.5" in t for t in labels)
