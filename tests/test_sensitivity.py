"""Sobol' indices: the Ishigami function's exact values, the non-finite guard, convergence on
nested prefixes, and the study's outputs pivoted from the stored tables."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from SALib.sample import sobol as salib_sobol
from SALib.test_functions import Ishigami

from sfuq.analyses.common import sobol_outputs
from sfuq.analyses.sobol import plot_convergence, plot_s2_heatmap, plot_sobol_bars, sobol_study
from sfuq.errors import SfuqError
from sfuq.outputs import SOBOL_OUTPUTS
from sfuq.sampling import SaltelliDesign, saltelli_step
from sfuq.stats.nonfinite import check_finite
from sfuq.stats.sobol import sobol_convergence, sobol_indices

PROBLEM = {"names": ["x1", "x2", "x3"], "num_vars": 3, "bounds": [[-math.pi, math.pi]] * 3}


def _ishigami_exact(a: float = 7.0, b: float = 0.1) -> dict[str, np.ndarray]:
    """Exact variance decomposition of the Ishigami function (Ishigami & Homma 1990; Saltelli
    et al. 2008, "Global Sensitivity Analysis: The Primer", Sec. 4.9)."""
    v1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = 8 * b**2 * math.pi**8 / 225
    v = v1 + v2 + v13
    return {"S1": np.array([v1, v2, 0.0]) / v, "ST": np.array([v1 + v13, v2, v13]) / v,
            "S13": v13 / v}


def test_exact_ishigami_values_are_the_published_ones():
    ex = _ishigami_exact()
    # the values quoted in SALib's documentation, to the printed digits
    np.testing.assert_allclose(ex["S1"], [0.3139, 0.4424, 0.0], atol=5e-5)
    np.testing.assert_allclose(ex["ST"], [0.5576, 0.4424, 0.2437], atol=5e-5)


@pytest.fixture(scope="module")
def ishigami_design():
    x = salib_sobol.sample(PROBLEM, 1024, calc_second_order=True, seed=42)
    return x, Ishigami.evaluate(x)


def _tolerance(conf):
    # the estimate should lie within 3 confidence half-widths (95%) of the exact value; the
    # small floor covers half-widths that are themselves estimated from 100 resamples
    return 3.0 * np.asarray(conf) + 0.01


def test_ishigami_first_and_total_order():
    x1 = salib_sobol.sample(PROBLEM, 1024, calc_second_order=False, seed=42)
    r = sobol_indices(PROBLEM, Ishigami.evaluate(x1), n_base=1024, second_order=False, rng=1,
                      output_name="ishigami")
    ex = _ishigami_exact()
    t = r.indices
    assert list(t["parameter"]) == ["x1", "x2", "x3"] and r.n_base == 1024
    assert np.all(np.abs(t["S1"] - ex["S1"]) <= _tolerance(t["S1_conf"]))
    assert np.all(np.abs(t["ST"] - ex["ST"]) <= _tolerance(t["ST_conf"]))
    assert r.second_order is None and r.nonfinite["n_nonfinite"] == 0


def test_ishigami_second_order(ishigami_design):
    _, y = ishigami_design
    r = sobol_indices(PROBLEM, y, n_base=1024, second_order=True, rng=2,
                      output_name="ishigami")
    ex = _ishigami_exact()
    s2 = r.second_order.set_index(["parameter_1", "parameter_2"])
    exact = {("x1", "x2"): 0.0, ("x1", "x3"): ex["S13"], ("x2", "x3"): 0.0}
    for pair, value in exact.items():
        assert abs(s2.loc[pair, "S2"] - value) <= _tolerance(s2.loc[pair, "S2_conf"])
    m = r.s2_matrix()
    assert m.loc["x3", "x1"] == m.loc["x1", "x3"] and np.isnan(m.loc["x2", "x2"])
    assert isinstance(plot_s2_heatmap(r), Figure)


def test_groups_follow_salib():
    prob = dict(PROBLEM, groups=["g12", "g12", "x3"])
    x = salib_sobol.sample(prob, 512, calc_second_order=False, seed=4)
    assert saltelli_step(2, False) == 4 and x.shape[0] == 512 * 4
    r = sobol_indices(prob, Ishigami.evaluate(x), n_base=512, second_order=False, rng=3)
    t = r.indices.set_index("parameter")
    ex = _ishigami_exact()
    assert list(t.index) == ["g12", "x3"]
    assert abs(t.loc["g12", "S1"] - (ex["S1"][0] + ex["S1"][1])) <= _tolerance(
        t.loc["g12", "S1_conf"])
    assert abs(t.loc["g12", "ST"] - 1.0 + ex["S1"][2]) <= _tolerance(t.loc["g12", "ST_conf"])


def test_rng_is_spec7(ishigami_design):
    _, y = ishigami_design
    a = sobol_indices(PROBLEM, y, n_base=1024, second_order=True, rng=0).indices
    b = sobol_indices(PROBLEM, y, n_base=1024, second_order=True,
                      rng=np.random.default_rng(0)).indices
    c = sobol_indices(PROBLEM, y, n_base=1024, second_order=True, rng=1).indices
    pd.testing.assert_frame_equal(a, b)  # seed 0 is honoured, not dropped as by `if seed:`
    assert not np.allclose(a["S1_conf"], c["S1_conf"])
    np.testing.assert_array_equal(a["S1"], c["S1"])  # point estimates do not use rng


def test_nonfinite_guard_names_output_and_samples(ishigami_design):
    _, y = ishigami_design
    bad = y.copy()
    bad[[17, 3, 4000]] = [np.nan, np.inf, -np.inf]
    with pytest.raises(SfuqError) as err:
        sobol_indices(PROBLEM, bad, n_base=1024, second_order=True, output_name="ceiling_1bar")
    msg = str(err.value)
    assert msg.startswith("ceiling_1bar: 3 of 8192")
    assert "[3, 17, 4000]" in msg and "NaN 1, +inf 1, -inf 1" in msg
    labels = np.arange(bad.size) + 1000
    with pytest.raises(SfuqError, match=r"first bad samples \[1003, 1017, 5000\]"):
        check_finite(bad, labels=labels)


def test_nonfinite_clip_rule_is_applied_and_recorded():
    y = np.array([1.0, np.inf, 3.0, np.inf])
    out, rec = check_finite(y, output_name="c", nonfinite="clip:100")
    np.testing.assert_array_equal(out, [1.0, 100.0, 3.0, 100.0])
    assert rec == {"output": "c", "rule": "clip:100", "n": 4, "n_nonfinite": 2,
                   "n_replaced": 2}
    assert np.isinf(y[1])  # the input is not modified
    with pytest.raises(SfuqError, match="NaN 1"):
        check_finite(np.array([1.0, np.nan]), nonfinite="clip:100")
    for rule in ("clip", "clip:inf", "clip:x", "drop"):
        with pytest.raises(SfuqError, match="nonfinite rule"):
            check_finite(y, nonfinite=rule)


def test_bad_design_length_and_constant_output():
    with pytest.raises(SfuqError, match="11 outputs, but a Saltelli design of N = 2"):
        sobol_indices(PROBLEM, np.ones(11), n_base=2, second_order=False)
    r = sobol_indices(PROBLEM, np.full(50, 2.0), n_base=10, second_order=False)
    assert r.constant and r.indices[["S1", "ST"]].isna().all().all()
    with pytest.raises(SfuqError, match="num_vars = 2 but 3 names"):
        sobol_indices(dict(PROBLEM, num_vars=2), np.ones(50), n_base=10, second_order=False)


def test_convergence_on_nested_prefixes(texts_inside):
    x = salib_sobol.sample(PROBLEM, 512, calc_second_order=False, seed=7)
    y = Ishigami.evaluate(x)
    c = sobol_convergence(PROBLEM, y, n_base=512, second_order=False, min_base=16, rng=5,
                          output_name="ishigami")
    sizes = sorted(c.table["n_base"].unique())
    assert sizes == [16, 32, 64, 128, 256, 512]
    assert set(c.table["n_rows"] // c.table["n_base"]) == {5}
    # each prefix's point estimates are those of the first n base samples' rows
    for n in (32, 512):
        direct = sobol_indices(PROBLEM, y[: n * 5], n_base=n, second_order=False, rng=0).indices
        got = c.table[c.table["n_base"] == n]
        np.testing.assert_allclose(got["ST"], direct["ST"], rtol=1e-12)
    worst = c.table.groupby("n_base")["ST_conf"].max()
    assert worst.iloc[-1] < worst.iloc[0]
    assert c.worst_half_width == pytest.approx(
        c.table[c.table["n_base"] == 512][["S1_conf", "ST_conf"]].to_numpy().max())
    assert not c.met  # 512 base samples do not reach 0.05 on Ishigami
    loose = sobol_convergence(PROBLEM, y, n_base=512, second_order=False, target=1.0, rng=5)
    assert loose.met and loose.summary()["n_base"] == 512
    assert isinstance(texts_inside(plot_convergence(c)), Figure)


def test_convergence_non_power_of_two_ends_at_full_n():
    y = np.random.default_rng(0).random(5 * 48)
    c = sobol_convergence(PROBLEM, y, n_base=48, second_order=False, min_base=8, rng=0)
    assert sorted(c.table["n_base"].unique()) == [8, 16, 32, 48]


def _sobol_tables(n_rows: int = 40):
    s = np.arange(n_rows)
    pts = [(1.0, 1.0), (4.0, 1.0), (10.0, 1.0), (0.5, 10.0), (2.0, 1.0)]
    rows = []
    for m, p in pts:
        rows.append(pd.DataFrame({
            "sample": s, "planet_mass": m, "surface_pressure": p, "x1": s * 0.1,
            "launch_mass": 1e5 * m**2 * (1 + s), "engine_demand": m * (1 + s),
            "drag_fraction": 0.01 * p + 1e-4 * s,
        }))
    points = pd.concat(rows, ignore_index=True).sample(frac=1.0, random_state=1)
    ceilings = pd.DataFrame({"sample": s, "surface_pressure": 1.0, "ceiling": 11.0 + 0.01 * s})
    return points, ceilings


def test_sobol_outputs_pivot_by_sample():
    points, ceilings = _sobol_tables()
    out = sobol_outputs(points, ceilings)
    assert list(out.columns) == [spec.name for spec in SOBOL_OUTPUTS]
    assert list(out.index) == list(range(40))
    s = np.arange(40)
    np.testing.assert_allclose(out["log10_launch_mass_4ME_1bar"], np.log10(1.6e6 * (1 + s)))
    np.testing.assert_allclose(out["engine_demand_10ME_1bar"], 10 * (1 + s))
    np.testing.assert_allclose(out["drag_fraction_0.5ME_10bar"], 0.1 + 1e-4 * s)
    np.testing.assert_allclose(out["ceiling_1bar"], 11 + 0.01 * s)


def test_sobol_outputs_missing_and_duplicates():
    points, ceilings = _sobol_tables()
    no10 = points[points["planet_mass"] != 10.0]
    with pytest.raises(SfuqError, match="planet_mass = 10 Earth masses"):
        sobol_outputs(no10, ceilings)
    out = sobol_outputs(no10, ceilings, skip_missing=True)
    assert "engine_demand_10ME_1bar" in out.attrs["skipped"]
    assert "ceiling_1bar" in out.columns
    out = sobol_outputs(points, None, skip_missing=True)
    assert "the ceilings table is needed" in out.attrs["skipped"]["ceiling_1bar"]
    dup = pd.concat([points, points.head(3)])
    with pytest.raises(SfuqError, match="more than once"):
        sobol_outputs(dup, ceilings)


def test_sobol_study_keeps_going_past_a_bad_output(texts_inside):
    prob = {"names": ["a", "b"], "num_vars": 2}
    x = salib_sobol.sample(dict(prob, bounds=[[0, 1]] * 2), 64, calc_second_order=False, seed=1)
    good = x[:, 0] + 0.1 * x[:, 1]
    censored = good.copy()
    censored[5] = np.inf
    nan = good.copy()
    nan[9] = np.nan
    outs = pd.DataFrame({"good": good, "censored": censored, "nan": nan},
                        index=pd.RangeIndex(len(good), name="sample"))
    res = sobol_study(prob, outs, n_base=64, second_order=False,
                      nonfinite={"censored": "clip:1.1"}, num_resamples=20, rng=0)
    assert isinstance(res["nan"], SfuqError) and "first bad samples [9]" in str(res["nan"])
    r, c = res["censored"]
    assert r.nonfinite["n_replaced"] == 1 and c.table["n_base"].max() == 64
    r, c = res["good"]
    # the convergence's full-N row is the study's own analysis (not a second bootstrap of it),
    # and its smaller N are the prefixes of the design
    last = c.table[c.table["n_base"] == 64].reset_index(drop=True)
    cols = ["parameter", "S1", "S1_conf", "ST", "ST_conf"]
    pd.testing.assert_frame_equal(last[cols], r.indices[cols].reset_index(drop=True))
    assert c.worst_half_width == pytest.approx(r.indices[["S1_conf", "ST_conf"]].to_numpy().max())
    half = sobol_indices(prob, good[: 32 * 4], n_base=32, second_order=False, num_resamples=20)
    row = c.table[c.table["n_base"] == 32].set_index("parameter")
    np.testing.assert_allclose(row["S1"], half.indices.set_index("parameter")["S1"])
    ind = pd.concat([res[k][0].indices for k in ("good", "censored")])
    assert r.indices.set_index("parameter").loc["a", "ST"] > 0.9
    fig = texts_inside(plot_sobol_bars(ind))
    assert isinstance(fig, Figure) and fig.axes[0].get_ylabel() == "Sobol' index [-]"
    with pytest.raises(SfuqError, match="samples must be 0..N-1"):
        sobol_study(prob, outs.iloc[1:], n_base=64, second_order=False)


def test_the_design_record_decides_the_layout_never_the_length():
    """D = 6, a SALib-default (second-order) design of N = 1024: its 14336 rows also divide by
    D + 2 = 8, which let the old guess read it as a first-order design of N = 1792."""
    names = [f"x{i}" for i in range(6)]
    prob = {"names": names, "num_vars": 6, "bounds": [[0, 1]] * 6}
    x = salib_sobol.sample(prob, 1024, seed=8)  # SALib's default: calc_second_order=True
    y = x[:, 0] + 2 * x[:, 1] + 3 * x[:, 2]
    assert y.size == 1024 * 14 and y.size % 8 == 0
    problem = {"names": names, "num_vars": 6}
    with pytest.raises(SfuqError, match="14336 outputs, but a Saltelli design of N = 1024"):
        sobol_indices(problem, y, n_base=1024, second_order=False)
    with pytest.raises(TypeError):  # no default layout to fall back on
        sobol_indices(problem, y)
    r = sobol_indices(problem, y, n_base=1024, second_order=True, num_resamples=50, rng=0)
    exact = np.array([1, 4, 9, 0, 0, 0]) / 14.0  # Var = (1 + 4 + 9) / 12 for U(0, 1) inputs
    t = r.indices
    assert np.all(np.abs(t["S1"] - exact) <= 3 * t["S1_conf"] + 0.01)
    design = SaltelliDesign(tuple(names), 1024, True)
    assert design.rows == y.size and SaltelliDesign.from_record(design.record()) == design
    with pytest.raises(SfuqError, match="rows"):
        SaltelliDesign.from_record(dict(design.record(), rows=14000))
