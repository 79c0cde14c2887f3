"""Probability maps: binomial errors, envelope boundaries on a map with a known boundary,
feasible-only medians, contours, and the sensitivity map whose dominant parameter switches."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.contour import ContourSet
from matplotlib.figure import Figure
from SALib.sample import sobol as salib_sobol

from sfuq.analyses.maps import (
    envelope_boundaries,
    map_table,
    plot_median_map,
    plot_probability_map,
    to_grid,
)
from sfuq.analyses.sensitivity_map import (
    dominant_parameter,
    map_outputs,
    plot_dominant_map,
    plot_sensitivity_maps,
    sensitivity_map,
)
from sfuq.errors import SfuqError

MASSES = np.geomspace(0.1, 30.0, 60)
PRESSURES = np.array([0.1, 1.0, 10.0])
WIDTH = 0.15  # logistic width in ln(mass)


def m50(pressure):
    """Known 0.5 crossing [Earth masses] of the synthetic map at each pressure [bar]."""
    return 11.5 * (1.0 - 0.03 * np.log10(pressure))


def logistic(mass, pressure):
    return 1.0 / (1.0 + np.exp((np.log(mass) - np.log(m50(pressure))) / WIDTH))


def mass_at(level, pressure):
    """Exact mass where the logistic equals ``level``."""
    return m50(pressure) * np.exp(WIDTH * np.log(1.0 / level - 1.0))


def _points(n: int = 2000) -> pd.DataFrame:
    """n samples per cell, with exactly round(p n) of them spacefaring."""
    rows = []
    for p in PRESSURES:
        for m in MASSES:
            k = int(round(logistic(m, p) * n))
            sf = np.arange(n) < k
            rows.append(pd.DataFrame({
                "sample": np.arange(n), "planet_mass": m, "surface_pressure": p,
                "spacefaring": sf, "feasible": sf,
                "launch_mass": np.where(sf, 1e6 * m**2, 1e12), "engines": np.where(sf, 7, 500),
            }))
    return pd.concat(rows, ignore_index=True)


@pytest.fixture(scope="module")
def table():
    return map_table(_points())


def test_probability_and_binomial_error():
    df = pd.DataFrame({
        "planet_mass": [1.0] * 10 + [2.0] * 4, "surface_pressure": 1.0,
        "spacefaring": [True] * 3 + [False] * 7 + [True] * 4,
    })
    t = map_table(df).set_index("planet_mass")
    assert t.loc[1.0, "n"] == 10 and t.loc[1.0, "probability"] == 0.3
    assert t.loc[1.0, "probability_se"] == pytest.approx(np.sqrt(0.3 * 0.7 / 10), rel=1e-12)
    assert t.loc[2.0, "probability"] == 1.0 and t.loc[2.0, "probability_se"] == 0.0
    with pytest.raises(SfuqError, match="'spacefaring'"):
        map_table(df.drop(columns="spacefaring"))


def test_medians_over_feasible_samples_only(table):
    t = table.set_index(["surface_pressure", "planet_mass"])
    m = MASSES[10]
    row = t.loc[(1.0, m)]
    # infeasible samples carry absurd launch masses; the median must ignore them
    assert row["median_launch_mass_t"] == pytest.approx(1e6 * m**2 / 1e3, rel=1e-12)
    assert row["median_engines"] == 7
    none = map_table(pd.DataFrame({
        "planet_mass": 20.0, "surface_pressure": 1.0, "spacefaring": [False] * 3,
        "feasible": [False] * 3, "launch_mass": [1e9] * 3, "engines": [300] * 3}))
    assert none["n_feasible"].iloc[0] == 0 and np.isnan(none["median_launch_mass_t"].iloc[0])
    assert none["feasible_probability"].iloc[0] == 0.0


def test_envelope_boundaries_recover_known_crossings(table):
    b = envelope_boundaries(table).set_index("surface_pressure")
    assert list(b.columns) == ["mass_at_0.95", "mass_at_0.5", "mass_at_0.05"]
    step = np.log(MASSES[1] / MASSES[0])
    for p in PRESSURES:
        for level in (0.95, 0.5, 0.05):
            got = b.loc[p, f"mass_at_{level:g}"]
            # linear interpolation of a logistic between grid points, plus the 1/n rounding
            # of the counts: well inside a tenth of a grid step in log mass
            assert abs(np.log(got / mass_at(level, p))) < 0.1 * step, (p, level)


def test_envelope_first_downward_crossing_and_edge_cases():
    m = np.array([0.1, 0.2, 0.5, 1.0, 2.0, 5.0])
    rows = [
        (1.0, [0.0, 0.8, 1.0, 1.0, 0.4, 0.0]),   # rises (geophysics), then falls
        (2.0, [1.0, 1.0, 1.0, 1.0, 1.0, 0.97]),  # never falls below 0.95 on the grid
        (3.0, [0.2, 0.3, 0.4, 0.3, 0.2, 0.1]),   # never reaches 0.5
    ]
    df = pd.DataFrame([{"planet_mass": mi, "surface_pressure": p, "probability": v}
                       for p, vals in rows for mi, v in zip(m, vals, strict=True)])
    b = envelope_boundaries(df).set_index("surface_pressure")
    # 0.5 falls between 1 (p = 1.0) and 2 Earth masses (p = 0.4): t = 0.5 / 0.6 in log mass
    assert b.loc[1.0, "mass_at_0.5"] == pytest.approx(np.exp(np.log(2.0) * 0.5 / 0.6))
    assert np.isinf(b.loc[2.0, "mass_at_0.95"])
    assert np.isnan(b.loc[3.0, "mass_at_0.5"])
    assert b.loc[3.0, "mass_at_0.05"] == np.inf


def test_to_grid_layout(table):
    m, p, z = to_grid(table, "probability")
    np.testing.assert_allclose(m, MASSES)
    np.testing.assert_allclose(p, PRESSURES)
    assert z.shape == (3, MASSES.size)
    np.testing.assert_allclose(z[1], np.round(logistic(MASSES, 1.0) * 2000) / 2000)


def test_probability_map_contours(table, texts_inside):
    fig = texts_inside(plot_probability_map(table))
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert ax.get_xlabel() == "planet mass [Earth masses]"
    assert ax.get_ylabel() == "surface pressure [bar]"
    assert "[-]" in fig.axes[1].get_ylabel()  # the colour bar
    cs = [c for c in ax.collections if isinstance(c, ContourSet)]
    assert len(cs) == 1
    np.testing.assert_allclose(cs[0].levels, [0.05, 0.5, 0.95])
    assert len(ax.texts) >= 3  # contour labels
    # the 0.5 contour runs along the known boundary (matplotlib interpolates linearly in mass)
    verts = np.concatenate(cs[0].allsegs[1])
    step = MASSES[1] / MASSES[0]
    assert np.all(np.abs(np.log(verts[:, 0] / m50(verts[:, 1]))) < np.log(step))


def test_median_map(table, texts_inside):
    fig = texts_inside(plot_median_map(table, "median_launch_mass_t",
                                       label="median launch mass [t]"))
    assert fig.axes[1].get_ylabel() == "median launch mass [t]"
    assert "feasible" in fig.axes[0].get_title()


def _switching_design(n: int = 512):
    problem = {"names": ["isp_lower", "structural_fraction", "drag_coefficient"],
               "num_vars": 3, "bounds": [[0.0, 1.0]] * 3}
    x = salib_sobol.sample(problem, n, calc_second_order=False, seed=3)
    masses = np.geomspace(0.5, 16.0, 6)
    pressures = np.array([0.1, 1.0, 10.0])
    w = 1.0 / (1.0 + np.exp(-2.0 * np.log(masses / 3.0)))  # weight of isp_lower grows with mass
    drag = 0.1 * np.log10(pressures) ** 2
    y = (x[:, 0, None, None] * w[None, :, None] + x[:, 1, None, None] * (1 - w)[None, :, None]
         + x[:, 2, None, None] * drag[None, None, :])
    return problem, y, masses, pressures, w, drag


def test_sensitivity_map_dominant_parameter_switches(texts_inside):
    problem, y, masses, pressures, w, drag = _switching_design()
    smap = sensitivity_map(problem, y, masses, pressures, n_base=y.shape[0] // 5, num_resamples=50,
                           rng=0)
    assert len(smap) == masses.size * pressures.size * 3
    # exact total-order indices of a sum of independent uniforms: weight^2 / sum of weights^2
    for (m, p), g in smap.groupby(["planet_mass", "surface_pressure"]):
        i = int(np.argmin(np.abs(masses - m)))
        j = int(np.argmin(np.abs(pressures - p)))
        wts = np.array([w[i], 1 - w[i], drag[j]]) ** 2
        exact = wts / wts.sum()
        got = g.set_index("parameter").loc[problem["names"]]
        assert np.all(np.abs(got["ST"].to_numpy() - exact)
                      <= 3 * got["ST_conf"].to_numpy() + 0.02)
    dom = dominant_parameter(smap).set_index(["planet_mass", "surface_pressure"])
    for p in pressures:
        assert dom.loc[(masses[0], p), "dominant"] == "structural_fraction"
        assert dom.loc[(masses[-1], p), "dominant"] == "isp_lower"
    assert (dom["dominant_index"] >= dom["runner_up_index"]).all()
    assert isinstance(texts_inside(plot_sensitivity_maps(smap)), Figure)
    fig = texts_inside(plot_dominant_map(dominant_parameter(smap)))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["isp lower", "structural fraction"]


def test_sensitivity_map_shape_check_and_constant_cell():
    problem, y, masses, pressures, _, _ = _switching_design(64)
    with pytest.raises(SfuqError, match="do not match the grid"):
        sensitivity_map(problem, y, masses[:-1], pressures, n_base=y.shape[0] // 5)
    y2 = y.copy()
    y2[:, 0, 0] = 1.0
    y2[:, 1, 1] = np.nan
    with pytest.raises(SfuqError, match="at 1 Earth masses, 1 bar"):
        sensitivity_map(problem, y2, masses, pressures, n_base=y2.shape[0] // 5,
                        num_resamples=10)
    y2[:, 1, 1] = 0.0
    smap2 = sensitivity_map(problem, y2, masses, pressures, n_base=y2.shape[0] // 5,
                            num_resamples=10)
    dom = dominant_parameter(smap2)
    first = dom[(dom["planet_mass"] == masses[0]) & (dom["surface_pressure"] == pressures[0])]
    assert first["dominant"].iloc[0] == "none"


def test_map_outputs_roundtrip():
    problem, y, masses, pressures, _, _ = _switching_design(16)
    n = y.shape[0]
    s, mi, pj = np.meshgrid(np.arange(n), masses, pressures, indexing="ij")
    df = pd.DataFrame({"sample": s.ravel(), "planet_mass": mi.ravel(),
                       "surface_pressure": pj.ravel(), "engine_demand": 10.0 ** y.ravel()})
    got, m, p = map_outputs(df.sample(frac=1.0, random_state=0))
    np.testing.assert_allclose(got, y, rtol=1e-12)
    np.testing.assert_allclose(m, masses)
    with pytest.raises(SfuqError, match="full grid"):
        map_outputs(df.iloc[1:])


def test_sensitivity_map_on_error_nan_marks_the_cell():
    problem, y, masses, pressures, _, _ = _switching_design(64)
    y2 = y.copy()
    y2[:, 1, 1] = np.nan
    y2[:, 0, 0] = 1.0
    smap = sensitivity_map(problem, y2, masses, pressures, n_base=y2.shape[0] // 5,
                           num_resamples=10, on_error="nan")
    cells = smap.drop_duplicates(["planet_mass", "surface_pressure"]).set_index(
        ["planet_mass", "surface_pressure"])["status"]
    assert cells.loc[(masses[1], pressures[1])].startswith("log10_engine_demand at 1 Earth")
    assert cells.loc[(masses[0], pressures[0])] == "constant"
    assert (cells.drop([(masses[1], pressures[1]), (masses[0], pressures[0])])
            == "analysed").all()
    bad = smap[(smap["planet_mass"] == masses[1]) & (smap["surface_pressure"] == pressures[1])]
    assert len(bad) == 3 and bad[["S1", "ST"]].isna().all().all()
    with pytest.raises(SfuqError, match="on_error"):
        sensitivity_map(problem, y, masses, pressures, n_base=y.shape[0] // 5,
                        on_error="skip")


def test_map_outputs_cap_clips_before_the_log():
    problem, y, masses, pressures, _, _ = _switching_design(16)
    n = y.shape[0]
    s, mi, pj = np.meshgrid(np.arange(n), masses, pressures, indexing="ij")
    demand = 10.0 ** y.ravel()
    demand[::7] = np.inf  # no vehicle exists
    df = pd.DataFrame({"sample": s.ravel(), "planet_mass": mi.ravel(),
                       "surface_pressure": pj.ravel(), "engine_demand": demand})
    cap = float(np.median(demand[np.isfinite(demand)]))
    got, _, _ = map_outputs(df, cap=cap)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got.max(), np.log10(cap))
    np.testing.assert_allclose(got.ravel(), np.log10(np.minimum(demand, cap)), rtol=1e-12)
    raw, _, _ = map_outputs(df)
    assert np.isposinf(raw).sum() == np.isinf(demand).sum()


# --------------------------------------------------------------------------------------------
# One formula for the per-cell intervals: the report's map_cells and map_table


def test_map_table_of_a_single_replicate_has_wilson_limits():
    df = pd.DataFrame({
        "planet_mass": [1.0] * 10 + [2.0] * 4, "surface_pressure": 1.0,
        "spacefaring": [True] * 3 + [False] * 7 + [True] * 4,
    })
    t = map_table(df).set_index("planet_mass")
    z = 1.959963984540054
    # P = 1 of 4 samples: Wilson's lower limit n / (n + z^2), never 1
    assert t.loc[2.0, "probability_low"] == pytest.approx(4 / (4 + z**2), rel=1e-12)
    assert t.loc[2.0, "probability_high"] == 1.0
    assert (t["interval"] == "wilson").all()
    assert t.attrs["se"].startswith("binomial")


def _tiny_map(tmp_path):
    from pathlib import Path

    from sfuq.runner import run_study
    from sfuq.study import load_study

    root = Path(__file__).resolve().parents[1]
    study = tmp_path / "s.toml"
    study.write_text(
        f'priors = "{root / "priors" / "default.toml"}"\nseed = 7\n[map]\nsampler = "sobol"\n'
        "samples = 128\nplanet_mass = [1.0, 8.0, 10.0, 12.0]\nsurface_pressure = [1.0]\n"
        "crossings = false\n")
    out = tmp_path / "out"
    manifest = run_study(load_study(study), out, quiet=True)
    return out, manifest["runs"]["map"]


def test_report_and_map_table_give_the_same_intervals(tmp_path):
    from sfuq.analyses import for_run
    from sfuq.analyses.base import unprefixed
    from sfuq.analyses.maps import Map
    from sfuq.report import build_report
    from sfuq.results import iter_reductions, load_run

    out, info = _tiny_map(tmp_path)
    assert info["replicates"] == 8
    a = [x for x in for_run("map") if x.name == "map"][0]
    state = a.merge(iter([unprefixed(a.name, r) for r in iter_reductions(out, "map")]), info)
    merged = Map().map_table(state)
    direct = map_table(load_run(out, "map", "points"), info=info)
    cols = ["planet_mass", "surface_pressure", "n", "probability", "probability_se",
            "probability_low", "probability_high", "interval", "feasible_probability",
            "feasible_probability_se", "feasible_probability_low",
            "feasible_probability_high", "n_feasible"]
    pd.testing.assert_frame_equal(merged[cols], direct[cols], check_exact=True,
                                  check_dtype=False)
    assert merged.attrs["se"] == direct.attrs["se"]
    # the replicates' spread where they differ, the pooled count's Wilson limits where they
    # agree (P = 0 or 1 here: the grid spans the transition)
    assert set(merged["interval"]) == {"replicates", "wilson"}
    assert (merged["probability_high"] > merged["probability_low"]).all()
    ones = merged[merged["probability"] == 1.0]
    assert len(ones) and (ones["probability_low"] < 1.0).all()
    # without the run record the helper takes the samples as one replicate: binomial errors
    iid = map_table(load_run(out, "map", "points"))
    p, n = iid["probability"], iid["n"]
    np.testing.assert_allclose(iid["probability_se"], np.sqrt(p * (1 - p) / n), rtol=1e-12)
    # the report's table is the same
    build_report(out, figures=False, n_jobs=1)
    cells = pd.read_csv(out / "tables" / "map_cells.csv")
    np.testing.assert_allclose(cells["probability_low"], merged["probability_low"],
                               rtol=1e-15)
    assert list(cells["interval"]) == list(merged["interval"])

def test_transition_curves_are_the_share_of_samples_inside_their_envelope(texts_inside):
    """P(spacefaring) against mass from the crossing masses is, at every mass and drawn
    pressure, the share of samples with floor <= M < ceiling, inside its interval; with
    replicates the interval is theirs; the figure fits its frame."""
    from sfuq.analyses.maps import plot_transition, transition_curves
    from sfuq.stats.intervals import probability_interval

    rng = np.random.default_rng(5)
    pressures = np.array([0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0])
    n = 400
    g = np.repeat(np.arange(pressures.size), n)
    c = rng.normal(9.0, 1.5, g.size) - 0.2 * g
    c[::97] = np.inf  # censored above: inside at every mass
    f = rng.uniform(0.08, 0.09, g.size)
    got = transition_curves({"values": (c, f, g), "replicate": None}, pressures)
    drawn = sorted(got["surface_pressure"].unique())
    assert len(drawn) == 5 and drawn[0] == 0.1 and drawn[-1] == 100.0
    for p, d in got.groupby("surface_pressure"):
        at = g == int(np.flatnonzero(pressures == p)[0])
        m = d["planet_mass"].to_numpy()
        want = ((f[at][None, :] <= m[:, None]) & (m[:, None] < c[at][None, :])).mean(axis=1)
        np.testing.assert_allclose(d["probability"], want, rtol=0, atol=1e-15)
        assert (d["low"] <= d["probability"]).all() and (d["probability"] <= d["high"]).all()
        # the curve spans the transition: from near 1 down to near 0
        assert want[0] > 0.97 and want[-1] < 0.03 + 1 / 97
        k = int(np.argmin(np.abs(want - 0.5)))
        pi = probability_interval(int(round(want[k] * at.sum())), int(at.sum()))
        assert (d["low"].iloc[k], d["high"].iloc[k]) == (pi["low"], pi["high"])
    rep = np.tile(np.arange(4), g.size // 4)
    with_reps = transition_curves({"values": (c, f, g), "replicate": rep}, pressures)
    assert "replicates" in with_reps.attrs["method"]
    np.testing.assert_array_equal(with_reps["probability"], got["probability"])
    assert transition_curves({"values": (np.full(3, np.inf), f[:3], g[:3]), "replicate": None},
                             pressures) is None
    assert transition_curves({"n": 1}, pressures) is None
    texts_inside(plot_transition(got))
