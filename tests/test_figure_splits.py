"""Figures and the grid boundaries split by an uncertain model choice: the ceiling's density,
the feasible and engine maps, the grid-interpolated envelope boundaries, the regional ECDFs and
the moment-independent indices. Each per-choice curve, panel or row is the pooled computation
run on the rows of that choice alone; a study whose choices are all fixed draws and writes
none of them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses import regional as rg
from sfuq.analyses import spread

ROOT = Path(__file__).resolve().parents[1]

RECORD = {"ascent": {"choices": ["budget", "integrated"], "weights": [0.5, 0.5],
                     "column": "model_ascent", "index": 8},
          "staging": {"choices": ["reliability"], "weights": [1.0]}}


def _ceilings(n=90, seed=5):
    """Ceilings at two pressures [bar], the integrated ascent's 2 Earth masses lower, a few
    censored [Earth masses]."""
    rng = np.random.default_rng(seed)
    code = rng.integers(0, 2, n).astype(np.int8)
    c = np.where(code == 1, 7.0, 9.0) + 4.0 * rng.random(n)
    c[:4] = np.inf
    one = pd.DataFrame({"surface_pressure": 1.0, "ceiling": c,
                        "ceiling_binding": np.ones(n, dtype=np.int8), "model_ascent": code})
    return pd.concat([one, one.assign(surface_pressure=10.0, ceiling=c + 1)],
                     ignore_index=True)


def _by_gid(ax, prefix: str) -> dict[str, object]:
    """The artists of ``ax`` whose gid starts with ``prefix``, keyed by the rest."""
    return {a.get_gid()[len(prefix):]: a for a in ax.get_children()
            if isinstance(a.get_gid(), str) and a.get_gid().startswith(prefix)}


# --- the ceiling's density per choice -------------------------------------------------------


def _check_density_panels(fig, data: pd.DataFrame, parts: dict[int, pd.DataFrame]):
    """Every panel of a distribution figure: one density and one histogram per choice,
    each that of the choice's rows (``parts[code]``, weighted when they have ``weight``)."""
    axes = [ax for ax in fig.axes if ax.get_visible()]
    pressures = sorted(data["surface_pressure"].unique())
    assert len(axes) == len(pressures)
    for ax, p in zip(axes, pressures, strict=True):
        assert ax.get_title().startswith(f"{p:g} bar")
        dens, hist = _by_gid(ax, "density:"), _by_gid(ax, "histogram:")
        assert set(dens) == {"all samples", "budget", "integrated"}
        assert set(hist) == {"budget", "integrated"}
        edges = spread._panel_edges(data[data["surface_pressure"] == p], "ceiling")
        for code, value in enumerate(("budget", "integrated")):
            g = parts[code][parts[code]["surface_pressure"] == p]
            x = g["ceiling"].to_numpy()
            w = g["weight"].to_numpy() if "weight" in g else np.ones(x.size)
            fin = np.isfinite(x)
            want, _ = np.histogram(x[fin], bins=edges, weights=w[fin], density=True)
            got = hist[value].get_data()
            np.testing.assert_array_equal(got.edges, edges)
            np.testing.assert_allclose(got.values, want, rtol=1e-12)
            gx, gy = dens[value].get_data()
            ref = spread.density_curve(x[fin], w[fin])
            np.testing.assert_array_equal(gx, ref[0])
            np.testing.assert_allclose(gy, ref[1], rtol=1e-12)
            # a density of its own uncensored samples: it integrates to 1 (to its tails)
            assert np.trapezoid(gy, gx) == pytest.approx(1.0, abs=5e-3)
            censored = w[~fin].sum() / w.sum()
            labels = ax.get_legend_handles_labels()[1]
            assert f"{value} (n = {w.sum():.0f}, {censored:.0%} censored)" in labels
    return axes


def test_the_density_per_choice_is_the_density_of_each_choices_rows(texts_inside):
    t = _ceilings()
    splits = spread.ecdf_splits(t, {"model": RECORD})
    fig = texts_inside(spread.plot_ceiling_distribution_by_model(t, splits))
    parts = {code: t[t["model_ascent"] == code] for code in (0, 1)}
    axes = _check_density_panels(fig, t, parts)
    # the integrated ascent's density sits 2 Earth masses below the budget's
    dens = _by_gid(axes[0], "density:")
    mean = {v: np.trapezoid(dens[v].get_data()[0] * dens[v].get_data()[1],
                            dens[v].get_data()[0]) for v in ("budget", "integrated")}
    assert mean["budget"] - mean["integrated"] == pytest.approx(2.0, abs=0.5)
    # the published ceilings are marked in every panel
    for ax in axes:
        assert set(spread.REFERENCE_MASSES.values()) <= set(ax.get_legend_handles_labels()[1])


def test_a_density_curve_is_the_kernel_estimate_and_that_of_its_histogram_when_large(
        monkeypatch):
    from scipy.stats import gaussian_kde

    x = np.random.default_rng(2).normal(10.0, 1.0, 500)
    gx, gy = spread.density_curve(x)
    np.testing.assert_allclose(gy, gaussian_kde(x)(gx), rtol=1e-10)
    assert gx[0] < x.min() and gx[-1] > x.max()
    assert spread.density_curve(np.full(5, 3.0)) is None
    assert spread.density_curve(np.array([1.0, 2.0])) is None
    # counts are frequencies: each value twice is the estimate of the values repeated
    rx, ry = spread.density_curve(np.repeat(x[:50], 2))
    wx, wy = spread.density_curve(x[:50], np.full(50, 2.0))
    np.testing.assert_array_equal(rx, wx)
    np.testing.assert_allclose(wy, ry, rtol=1e-10)
    # above DENSITY_BINS values: the estimate of the binned values, each moved by at most
    # half a bin, so the density moves by at most the kernel's largest slope times that
    monkeypatch.setattr(spread, "DENSITY_BINS", 100)
    bx, by = spread.density_curve(x)
    h = np.std(x, ddof=1) * x.size ** -0.2
    half = np.ptp(x) / 100 / 2
    slope = np.exp(-0.5) / (h * h * np.sqrt(2 * np.pi))  # of one kernel / h, the most
    np.testing.assert_allclose(bx, gx, rtol=0, atol=1e-12)
    assert np.max(np.abs(by - gy)) <= slope * half * (1 + 1e-9)


def test_a_density_curve_leaves_out_the_non_finite_values_and_their_weights():
    x = np.random.default_rng(3).normal(10.0, 1.0, 40)
    w = np.arange(1.0, 41.0)
    bad = np.concatenate([x, [np.nan, np.inf, -np.inf]])
    fx, fy = spread.density_curve(x, w)
    gx, gy = spread.density_curve(bad, np.concatenate([w, [5.0, 6.0, 7.0]]))
    np.testing.assert_array_equal(gx, fx)
    np.testing.assert_array_equal(gy, fy)
    assert np.isfinite(spread.density_curve(bad)[1]).all()

def test_the_density_per_choice_of_a_large_run_reads_each_choices_histogram(texts_inside):
    """A run too large to keep its ceilings draws each choice from its own histogram: the
    weighted rows of each value's histogram hold that value's samples (every count exact, the
    values within the histogram's relative accuracy), and the figure's curves are theirs."""
    t = _ceilings(400, seed=9)
    info = {"pressures": [1.0, 10.0], "samples": 10**9, "model": RECORD}
    a = spread.Spread()
    chunks = np.array_split(np.arange(400), 3)
    cols = [{"ceilings": {k: np.concatenate([t[k].to_numpy()[i], t[k].to_numpy()[400 + i]])
                          for k in t.columns}} for i in chunks]
    state = a.merge(iter([a.reduce(c, info) for c in cols]), info)
    assert "values" not in state
    data, splits, by_choice = spread.ecdf_inputs(state, info)
    assert set(by_choice) == {"model_ascent.0", "model_ascent.1"}
    for code in (0, 1):
        rows = t[t["model_ascent"] == code]
        frame = by_choice[f"model_ascent.{code}"]
        for p in (1.0, 10.0):
            x = np.sort(rows[rows["surface_pressure"] == p]["ceiling"].to_numpy())
            f = frame[frame["surface_pressure"] == p].sort_values("ceiling")
            assert f["weight"].sum() == x.size
            assert f[np.isinf(f["ceiling"])]["weight"].sum() == np.isinf(x).sum()
            rep = np.repeat(f["ceiling"].to_numpy(), f["weight"].to_numpy().astype(int))
            fin = np.isfinite(x)
            assert np.all(np.abs(rep[fin] - x[fin]) <= spread.ALPHA * x[fin] * (1 + 1e-12))
    fig = texts_inside(spread.plot_ceiling_distribution_by_model(data, splits,
                                                                 by_choice=by_choice))
    _check_density_panels(fig, data, {code: by_choice[f"model_ascent.{code}"]
                                      for code in (0, 1)})


# --- the regional figures per choice --------------------------------------------------------

NAMES = ("structural_fraction", "isp_upper", "isp_lower")


def _regional_state(n=600, seed=3):
    """Three U(0, 1) inputs; at 1 bar the ceiling is 10 + 10 x3 under the first staging rule
    and 10 + 10 x1 under the second (the parameter that matters differs), at 10 bar
    10 + 10 x2."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3))
    code = (rng.random(n) < 0.45).astype(np.int8)
    c = np.column_stack([10.0 + 10.0 * np.where(code == 0, x[:, 2], x[:, 0]),
                         10.0 + 10.0 * x[:, 1]])

    def cols(rows, with_code=True):
        out = {"sample": np.repeat(rows, 2), "surface_pressure": np.tile([1.0, 10.0],
                                                                         rows.size)}
        for j, name in enumerate(NAMES):
            out[name] = np.repeat(x[rows, j], 2)
        out["ceiling"] = c[rows].ravel()
        out["ceiling_binding"] = np.ones(2 * rows.size, dtype=np.int8)
        if with_code:
            out["model_staging"] = np.repeat(code[rows], 2)
        return {"ceilings": out}

    def info(model=True):
        out = {"pressures": [1.0, 10.0], "samples": n}
        if model:
            out["model"] = {"staging": {"choices": ["reliability", "idealized"],
                                        "weights": [0.55, 0.45], "column": "model_staging",
                                        "index": 3}}
        return out

    def merged(rows, model=True):
        a = rg.Regional()
        return a.merge(iter([a.reduce(cols(r, model), info(model))
                             for r in np.array_split(rows, 3)]), info(model))

    return x, code, c, merged, info


def test_the_regional_ecdfs_per_choice_are_the_filtering_of_each_choices_samples(
        texts_inside):
    x, code, c, merged, info = _regional_state()
    state = merged(np.arange(x.shape[0]))
    parts = rg.filtering_by_model(state, info(), (15.0,))
    assert [(k, v) for k, _, v, _ in parts] == [("staging", "reliability"),
                                                ("staging", "idealized")]
    by = [(f"{k} = {v}", [cv for cv in cvs if cv["pressure"] == 1.0])
          for k, _, v, (_, _, cvs) in parts]
    fig = texts_inside(rg.plot_regional_ecdfs_by_model(by, 15.0, 1.0))
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == len(NAMES)
    for k, value in enumerate(("reliability", "idealized")):
        rows = np.flatnonzero(code == k)
        _, _, ref = rg.filtering(merged(rows, model=False), (15.0,))  # those samples alone
        ref = [cv for cv in ref if cv["pressure"] == 1.0]
        for ax, cv in zip(axes, ref, strict=True):
            assert ax.get_xlabel().startswith(cv["parameter"])
            for side in ("reach", "miss"):
                line = _by_gid(ax, f"{side}:")[f"staging = {value}"]
                np.testing.assert_array_equal(line.get_xdata(), cv["grid"])
                np.testing.assert_array_equal(line.get_ydata(), cv[side])
            assert f"{value}: D = {cv['ks']:.3f}" in ax.get_title()
    # the legend gives each choice's two sides with their counts
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    n0 = int((c[code == 0, 0] > 15.0).sum())
    assert f"staging = reliability: ceiling > 15 (n = {n0})" in texts and len(texts) == 4
    # the distance names the parameter that matters under each choice
    ks = {v: {cv["parameter"]: cv["ks"] for cv in cvs} for v, cvs in
          ((lab.split(" = ")[1], cvs) for lab, cvs in by)}
    assert max(ks["reliability"], key=ks["reliability"].get) == "isp_lower"
    assert max(ks["idealized"], key=ks["idealized"].get) == "structural_fraction"


def test_above_the_exact_limit_the_regional_ecdfs_per_choice_are_those_of_its_histograms(
        monkeypatch):
    """A run recorded with 10^9 samples keeps histograms: each choice's curves (on the bin
    edges) are those of a run of that choice's samples alone, and the figure draws them."""
    monkeypatch.setattr(rg, "SUBSAMPLE", 100)
    x, code, c, merged, info = _regional_state(500, seed=8)
    big = {**info(), "samples": 10**9,
           "regional": {"targets": [15.0], "bins": 64, "grid": {n: [0.0, 1.0] for n in NAMES}}}
    a = rg.Regional()

    def cols(rows, keep_code=True):
        out = {"sample": np.repeat(np.arange(rows.size), 2),
               "surface_pressure": np.tile([1.0, 10.0], rows.size)}
        for j, name in enumerate(NAMES):
            out[name] = np.repeat(x[rows, j], 2)
        out["ceiling"] = c[rows].ravel()
        out["ceiling_binding"] = np.ones(2 * rows.size, dtype=np.int8)
        if keep_code:
            out["model_staging"] = np.repeat(code[rows], 2)
        return {"ceilings": out}

    state = a.merge(iter([a.reduce(cols(np.arange(500)), big)]), big)
    assert not state["exact"]
    parts = rg.filtering_by_model(state, big, (15.0,))
    plain = {k: v for k, v in big.items() if k != "model"}
    for _, k, _, (_, _, curves) in parts:
        rows = np.flatnonzero(code == k)
        alone = a.merge(iter([a.reduce(cols(rows, False), plain)]), plain)
        _, _, ref = rg.filtering(alone, (15.0,))
        assert len(curves) == len(ref)
        for cv, want in zip(curves, ref, strict=True):
            for f in ("grid", "reach", "miss"):
                np.testing.assert_array_equal(cv[f], want[f])
            assert cv["n_reach"] == want["n_reach"] and cv["ks"] == want["ks"]
    by = [(f"staging = {v}", [cv for cv in cvs if cv["pressure"] == 1.0])
          for _, _, v, (_, _, cvs) in parts]
    ax = rg.plot_regional_ecdfs_by_model(by, 15.0, 1.0).axes[0]
    line = _by_gid(ax, "reach:")["staging = idealized"]
    np.testing.assert_array_equal(line.get_ydata(), by[1][1][0]["reach"])


def _serial(fn, tasks):
    return [fn(t) for t in tasks]


def test_the_moment_figure_per_choice_draws_each_choices_indices_and_null_bound(texts_inside):
    x, code, c, merged, info = _regional_state()
    state = merged(np.arange(x.shape[0]))
    analyses = {"delta_samples": 128, "delta_resamples": 3, "pawn_samples": 200,
                "pawn_slides": 5}
    y = state["ceiling"][:, 0]
    _, mi, skipped = rg.moments_by_model(state, info(), analyses, y, 1.0, 0.95,
                                         np.random.default_rng(4), _serial)
    assert not skipped
    fig = texts_inside(rg.plot_moment_independent_by_model(mi, 1.0,
                                                           null_upper=mi.attrs["null_upper"]))
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 2
    for k, (ax, child) in enumerate(zip(axes, np.random.default_rng(4).spawn(2),
                                        strict=True)):
        keep = code == k
        xs, ys = x[keep], c[keep, 0]
        (_, pawn), deltas, null = rg.delta_and_pawn(
            list(NAMES), xs, ys, 128, 200, 3, 5, 0.95, child, _serial, replicates=1,
            samples=ys.size, first=[("rsa", list(NAMES), xs, ys, rg.RSA_BINS),
                                    ("pawn", list(NAMES), xs[:200], ys[:200], 5)])
        ref = rg._moment_table(list(NAMES), deltas, pawn, None, 1.0, null, 0.95)
        value = ("reliability", "idealized")[k]
        assert ax.get_title().startswith(f"staging = {value}")
        bars = [p for p in ax.patches if type(p).__name__ == "Rectangle"]
        heights = np.array([b.get_height() for b in bars])
        np.testing.assert_allclose(heights, np.r_[ref["delta"], ref["pawn_median"]],
                                   rtol=1e-12)
        assert [t.get_text() for t in ax.get_xticklabels()] == [*NAMES, rg.DUMMY]
        dotted = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
        assert len(dotted) == 1
        assert dotted[0].get_ydata()[0] == pytest.approx(ref.attrs["null_upper"], rel=1e-12)
        assert mi.attrs["null_upper"][("staging", k)] == pytest.approx(
            ref.attrs["null_upper"], rel=1e-12)


# --- a study's report: the maps, the boundaries and every figure per choice ------------------

STUDY = """priors = "priors/default.toml"
seed = 5
{model}
[ceiling]
sampler = "mc"
samples = 160
pressures = [1.0, 3.0]

[map]
sampler = "mc"
samples = 40
planet_mass = [1.0, 4.0, 9.0, 14.0]
surface_pressure = [1.0, 10.0]

[analyses]
rsa_targets = [9.0, 11.5]
delta_samples = 64
delta_resamples = 3
pawn_samples = 100
pawn_slides = 5

[execution]
chunk_size = 60
"""

UNCERTAIN = '[model]\nstaging = {choices = ["reliability", "idealized"], weights = [0.5, 0.5]}'

FIGURES = ("ceiling_distribution", "map_probability", "map_feasible", "map_launch_mass",
           "map_engines", "regional_ecdf_9", "regional_ecdf_11p5", "moment_independent")


@pytest.fixture(scope="module", params=["uncertain", "fixed"])
def study(request, tmp_path_factory, checked_report):
    from sfuq.runner import run_study
    from sfuq.study import load_study

    base = tmp_path_factory.mktemp("figsplit")
    (base / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    model = UNCERTAIN if request.param == "uncertain" else '[model]\nstaging = "idealized"'
    (base / "s.toml").write_text(STUDY.format(model=model))
    run_study(load_study(base / "s.toml"), base / "out", n_jobs=1, quiet=True)
    res, drawn, cut = checked_report(base / "out", base / "r", figures=True, n_boot=20)
    assert not res["failures"]
    return request.param == "uncertain", base / "out", base / "r", res, drawn, cut


def test_the_figures_per_choice_are_drawn_only_with_an_uncertain_choice_next_to_theirs(
        study):
    uncertain, _, r, res, drawn, cut = study
    assert not cut, cut
    text = res["markdown"].read_text()
    images = [ln for ln in text.splitlines() if ln.startswith("![")]
    for name in FIGURES:
        assert f"{name}.png" in drawn
        assert (f"{name}_by_model.png" in drawn) == uncertain, name
        if uncertain:  # the next figure of the report after its pooled counterpart
            at = next(i for i, ln in enumerate(images) if f"(figures/{name}.png)" in ln)
            assert f"(figures/{name}_by_model.png)" in images[at + 1], name
        else:
            assert f"{name}_by_model" not in text
    assert not [n for n in drawn if "_by_model" in n] or uncertain


def test_the_grid_boundaries_per_choice_are_those_of_each_choices_map(study):
    from sfuq.analyses.maps import envelope_boundaries, map_table
    from sfuq.results import load_run

    uncertain, out, r, res, _, _ = study
    path = r / "tables" / "envelope_boundaries_grid_by_model.csv"
    assert path.exists() == uncertain
    if not uncertain:
        assert not list((r / "tables").glob("*_by_model.csv"))
        return
    by = pd.read_csv(path)
    pooled = pd.read_csv(r / "tables" / "envelope_boundaries_grid.csv")
    assert list(pooled.columns[:1]) == ["surface_pressure"]
    assert list(by.columns) == ["choice", "model_code", "model_value", "surface_pressure",
                                "n_min", *pooled.columns[1:]]
    pts = load_run(out, "map", "points")
    for code, value in enumerate(("reliability", "idealized")):
        part = pts[pts["model_staging"] == code]
        assert 0 < len(part) < len(pts)
        ref = envelope_boundaries(map_table(part))  # the pooled table of that choice's rows
        got = by[by["model_code"] == code].reset_index(drop=True)
        assert (got["choice"] == "staging").all() and (got["model_value"] == value).all()
        pd.testing.assert_frame_equal(got[list(ref.columns)], ref, check_dtype=False,
                                      rtol=1e-12)
        # the fewest samples of the choice in a cell of the grid per pressure (0 in a cell
        # none of them reached)
        cells = map_table(part).set_index(["planet_mass", "surface_pressure"])["n"]
        grid = pd.MultiIndex.from_product(
            [np.unique(map_table(pts)["planet_mass"]), np.unique(part["surface_pressure"])],
            names=cells.index.names)
        fewest = cells.reindex(grid, fill_value=0).groupby(level="surface_pressure").min()
        np.testing.assert_array_equal(got["n_min"], fewest.loc[got["surface_pressure"]])
    # the two choices' boundaries differ: the split says something
    assert not np.allclose(by[by["model_code"] == 0]["mass_at_0.5"],
                           by[by["model_code"] == 1]["mass_at_0.5"], equal_nan=True)
    text = res["markdown"].read_text()
    # after the pooled table, and after the paragraph and the table its caption cites
    at = text.index("envelope_boundaries_grid_by_model.csv")
    assert text.index("envelope_boundaries_grid.csv") < at
    assert text.index("the table `map_cells_by_model` gives each cell's") < at
    assert text.index("map_cells_by_model.csv") < at


def test_the_feasible_and_engine_maps_per_choice_are_each_choices_cells(study, texts_inside):
    """A panel per choice, its cells that choice's share of feasible samples and median
    engine count of the stored points (the map table of that choice's rows)."""
    from matplotlib.collections import QuadMesh

    from sfuq.analyses.maps import (
        map_table,
        plot_median_map_by_model,
        plot_probability_map_by_model,
        to_grid,
    )
    from sfuq.results import load_run

    uncertain, out, r, _, _, _ = study
    if not uncertain:
        return
    t = pd.read_csv(r / "tables" / "map_cells.csv")
    by = pd.read_csv(r / "tables" / "map_cells_by_model.csv")
    pts = load_run(out, "map", "points")
    for fig, value in (
            (plot_probability_map_by_model(t, by, value="feasible_probability",
                                           title="feasible"), "feasible_probability"),
            (plot_median_map_by_model(t, by, "median_engines",
                                      label="median first-stage engines [-]"),
             "median_engines")):
        texts_inside(fig)
        panels = [ax for ax in fig.axes if any(isinstance(c, QuadMesh)
                                                for c in ax.get_children())
                  and ax.get_title()]
        assert [ax.get_title() for ax in panels] == ["staging = reliability",
                                                     "staging = idealized"]
        for code, ax in enumerate(panels):
            ref = map_table(pts[pts["model_staging"] == code])
            _, _, z = to_grid(ref, value)
            mesh = next(c for c in ax.get_children() if isinstance(c, QuadMesh))
            got = np.ma.filled(np.ma.asarray(mesh.get_array(), dtype=float), np.nan)
            np.testing.assert_allclose(got.reshape(z.shape), z, rtol=1e-12, equal_nan=True)
    # feasibility differs between the staging rules somewhere on the grid
    f = by.pivot_table(index=["planet_mass", "surface_pressure"], columns="model_code",
                       values="feasible_probability")
    assert (f[0] != f[1]).any()


def test_the_report_draws_the_moment_figure_per_choice_from_its_table(study, tmp_path,
                                                                       monkeypatch):
    """The bars the report draws per choice are the deltas and PAWN medians of its table
    ``moment_independent_by_model``, a panel per choice value."""
    import sfuq.report as report

    uncertain, out, r, res, _, _ = study
    if not uncertain:
        assert not (r / "tables" / "moment_independent_by_model.csv").exists()
        return
    info = json.loads((out / "manifest.json").read_text())["runs"]["ceiling"]
    assert info["model"]["staging"]["column"] == "model_staging"
    assert "Figure (regional_ecdf_9_by_model)" in res["markdown"].read_text()
    figs = {}

    def draw(job):  # draw only the figure read here, in this process
        path, fn, args, kwargs, _ = job
        if Path(path).stem == "moment_independent_by_model":
            figs["mi"] = fn(*args, **kwargs)
        return path

    monkeypatch.setattr(report, "_draw", draw)
    monkeypatch.setattr(report.Report, "html", lambda self, title: "")
    report.build_report(out, tmp_path / "r", n_jobs=1, figures=True, n_boot=20)
    mi = pd.read_csv(tmp_path / "r" / "tables" / "moment_independent_by_model.csv")
    pd.testing.assert_frame_equal(mi, pd.read_csv(r / "tables" /
                                                  "moment_independent_by_model.csv"))
    axes = [ax for ax in figs["mi"].axes if ax.get_visible()]
    assert len(axes) == 2
    for ax, value in zip(axes, ("reliability", "idealized"), strict=True):
        assert ax.get_title().startswith(f"staging = {value}")
        g = mi[mi["model_value"] == value].set_index("parameter")
        names = [t.get_text() for t in ax.get_xticklabels()]
        assert sorted(names) == sorted(g.index)
        bars = [p for p in ax.patches if type(p).__name__ == "Rectangle"]
        heights = np.array([b.get_height() for b in bars])
        np.testing.assert_allclose(heights, np.r_[g.loc[names, "delta"],
                                                  g.loc[names, "pawn_median"]], rtol=1e-12)


def test_n_min_per_choice_counts_a_cell_no_sample_of_the_value_reached_as_zero():
    from sfuq.analyses.maps import envelope_boundaries_by_model

    rows = []
    for code, value in enumerate(("a", "b")):
        for mass in (1.0, 2.0, 4.0):
            if value == "b" and mass == 4.0:
                continue  # no sample of "b" in that cell
            rows.append({"choice": "staging", "model_code": code, "model_value": value,
                         "planet_mass": mass, "surface_pressure": 1.0,
                         "p_spacefaring": 1.0 - mass / 5.0, "n": 3 + code})
    got = envelope_boundaries_by_model(pd.DataFrame(rows))
    assert got["n_min"].tolist() == [3, 0]
