"""The split by model choice of a run too large to keep its values exactly (above
:data:`sfuq.analyses.common.EXACT_LIMIT` samples, here lowered so that a small run takes that
path): the reductions keep one histogram per value of each uncertain choice, and the
``*_by_model`` tables come from them, within the sketch's relative accuracy of the exact
per-choice quantiles of the stored rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PRIORS = ROOT / "priors" / "default.toml"

STUDY = """priors = "{priors}"
seed = 11
{model}
[ceiling]
sampler = "{sampler}"
samples = 64
pressures = [0.5, 2.0]
[map]
sampler = "mc"
samples = 24
planet_mass = [1.0, 4.0, 9.0]
surface_pressure = [0.5, 2.0]
[execution]
chunk_size = 40
"""

MODEL = """[model]
staging = {choices = ["reliability", "idealized"], weights = [0.5, 0.5]}"""

LIMIT = 8
"""The exact limit of these runs [samples]: every run here is above it."""


def _run(base: Path, model: bool, sampler: str) -> Path:
    from sfuq.runner import run_study

    path = base / "s.toml"
    path.write_text(STUDY.format(priors=DEFAULT_PRIORS, model=MODEL if model else "",
                                 sampler=sampler))
    run_study(load_study(path), base / "out", n_jobs=1, quiet=True)
    return base / "out"


DRAWN: dict[str, list] = {}
"""The figure jobs of each report of :func:`large` (its results folder -> the jobs)."""


@pytest.fixture(scope="module", params=["mc", "sobol"])
def large(request, tmp_path_factory):
    """A study with an uncertain staging run and reported with the exact limit lowered
    (``mc``: one replicate, order-statistic intervals; ``sobol``: 8 replicates); the report's
    figures are drawn, their jobs kept in :data:`DRAWN`."""
    import sfuq.analyses.common as acommon
    import sfuq.report as report

    mp = pytest.MonkeyPatch()
    mp.setattr(acommon, "EXACT_LIMIT", LIMIT)
    jobs = []
    draw = report._draw
    mp.setattr(report, "_draw", lambda job: jobs.append(job) or draw(job))
    try:
        out = _run(tmp_path_factory.mktemp("large"), True, request.param)
        res = report.build_report(out, figures=True, n_jobs=1, n_boot=20)
    finally:
        mp.undo()
    assert not res["failures"]
    DRAWN[str(out)] = jobs
    return out, res


def _choice_rows(out: Path, code: int) -> pd.DataFrame:
    from sfuq.results import load_run

    t = load_run(out, "ceiling", "ceilings")
    part = t[t["model_staging"] == code].reset_index(drop=True)
    assert 0 < len(part) < len(t)
    return part


def _within_alpha(got, exact, alpha):
    got, exact = np.asarray(got, dtype=float), np.asarray(exact, dtype=float)
    inf = np.isinf(exact)
    np.testing.assert_array_equal(np.isinf(got), inf)
    err = np.abs(got[~inf] - exact[~inf])
    assert np.all(err <= alpha * np.abs(exact[~inf]) * (1 + 1e-12)), (got, exact)


@pytest.mark.parametrize("name", ["spread", "boundaries"])
def test_the_large_run_keeps_no_values_but_a_summary_per_choice(large, name):
    from sfuq.analyses import ANALYSES
    from sfuq.report import merged_state
    from sfuq.results import load_manifest

    out, _ = large
    analysis = next(a for a in ANALYSES if a.name == name)
    state, source = merged_state(out, load_manifest(out), analysis)
    assert source == "reductions" and "values" not in state
    assert set(state["by_model"]) == {"model_staging.0", "model_staging.1"}
    n = sum(s["n"] for s in state["by_model"].values())
    np.testing.assert_array_equal(n, state["n"])  # every ceiling in one choice's summary


def test_ceiling_spread_by_model_of_a_large_run_is_within_the_sketch_bound(large):
    from sfuq.analyses import spread

    out, res = large
    by = pd.read_csv(out / "tables" / "ceiling_spread_by_model.csv")
    assert "log-bucket histogram" in res["markdown"].read_text()
    assert set(by["model_value"]) == {"reliability", "idealized"}
    assert list(by.columns[:3]) == ["choice", "model_code", "model_value"]
    pooled = pd.read_csv(out / "tables" / "ceiling_spread.csv")
    assert [c for c in by.columns[3:]] == list(pooled.columns)
    for code in (0, 1):
        part = _choice_rows(out, code)
        got = by[by["model_code"] == code].reset_index(drop=True)
        for j, (p, g) in enumerate(part.groupby("surface_pressure")):
            assert got["surface_pressure"][j] == p and got["n"][j] == len(g)
            x = g["ceiling"].to_numpy()
            for q in (0.05, 0.25, 0.5, 0.75, 0.95):
                _within_alpha([got[spread.quantile_column(q)][j]], [np.quantile(x, q)],
                              spread.ALPHA)
            # counts are exact
            assert got["p_below_10"][j] == pytest.approx(np.mean(x < 10.0), abs=1e-15)
            assert got["n_censored"][j] == np.isinf(x).sum()
            assert got["mean_uncensored"][j] == pytest.approx(x[np.isfinite(x)].mean(),
                                                             rel=1e-12)


def test_envelope_boundaries_by_model_of_a_large_run_are_within_the_sketch_bound(large):
    from sfuq.analyses.boundaries import ALPHA, DEFAULT_LEVELS, exact_boundaries

    out, _ = large
    by = pd.read_csv(out / "tables" / "envelope_boundaries_by_model.csv")
    for code in (0, 1):
        part = _choice_rows(out, code)
        ref = exact_boundaries(part[["surface_pressure", "ceiling", "floor"]])
        got = by[by["model_code"] == code].reset_index(drop=True)
        np.testing.assert_array_equal(got["n"], ref["n"])
        for p in DEFAULT_LEVELS:
            for side in ("mass_at", "lower_mass_at"):
                _within_alpha(got[f"{side}_{p:g}"], ref[f"{side}_{p:g}"], ALPHA)


def test_map_cells_by_model_of_a_large_run_counts_every_choice(large):
    from sfuq.results import load_run

    out, _ = large
    by = pd.read_csv(out / "tables" / "map_cells_by_model.csv")
    pts = load_run(out, "map", "points")
    for code in (0, 1):
        part = pts[pts["model_staging"] == code]
        ref = part.groupby(["planet_mass", "surface_pressure"])["spacefaring"].agg(
            ["size", "mean"]).reset_index()
        got = by[by["model_code"] == code].reset_index(drop=True)
        np.testing.assert_array_equal(got["n"], ref["size"])
        np.testing.assert_allclose(got["p_spacefaring"], ref["mean"], rtol=1e-12)


def test_map_cells_by_model_adds_the_pooled_columns_of_each_choices_rows(large):
    """The feasible probability, its limits, n_feasible and the medians of each choice are
    the pooled map table's computation (reduction, merge, table) run on that choice's stored
    points as one replicate; the launch-mass median within the sketch's accuracy of the exact
    median of the rows, the feasible probability the rows' share."""
    from sfuq.analyses.maps import ALPHA, SPLIT_COLUMNS, Map, map_table
    from sfuq.report import run_info
    from sfuq.results import load_manifest, load_run

    out, _ = large
    by = pd.read_csv(out / "tables" / "map_cells_by_model.csv")
    pooled = pd.read_csv(out / "tables" / "map_cells.csv")
    assert list(by.columns[:10]) == [
        "choice", "model_code", "model_value", "planet_mass", "surface_pressure", "n",
        "p_spacefaring", "p_spacefaring_se", "p_spacefaring_low", "p_spacefaring_high"]
    assert list(by.columns[10:]) == list(SPLIT_COLUMNS)
    assert set(SPLIT_COLUMNS) <= set(pooled.columns)
    pts = load_run(out, "map", "points")
    info = {k: v for k, v in run_info(load_manifest(out), "map").items()
            if k not in ("model", "replicates")}
    maps = Map()
    keys = ["planet_mass", "surface_pressure"]
    for code in (0, 1):
        part = pts[pts["model_staging"] == code]
        assert 0 < len(part) < len(pts)
        cols = {c: part[c].to_numpy() for c in part.columns}
        ref = maps.map_table(maps.merge(iter([maps.reduce({"points": cols}, info)]), info))
        got = by[by["model_code"] == code].merge(ref[keys], on=keys)
        ref = got[keys].merge(ref, on=keys, how="left")
        assert len(got) == len(by[by["model_code"] == code]) == len(ref)
        pd.testing.assert_frame_equal(got[list(SPLIT_COLUMNS)].reset_index(drop=True),
                                      ref[list(SPLIT_COLUMNS)].reset_index(drop=True),
                                      check_dtype=False, rtol=1e-12)
        exact = got[keys].merge(map_table(part), on=keys, how="left")
        np.testing.assert_array_equal(got["n_feasible"], exact["n_feasible"])
        np.testing.assert_allclose(got["feasible_probability"], exact["feasible_probability"],
                                   rtol=1e-12)
        lm = exact["median_launch_mass_t"].to_numpy()
        np.testing.assert_array_equal(np.isnan(got["median_launch_mass_t"]), np.isnan(lm))
        ok = ~np.isnan(lm)
        assert np.all(np.abs(got["median_launch_mass_t"].to_numpy()[ok] - lm[ok])
                      <= ALPHA * lm[ok] * (1 + 1e-9))


def test_a_large_run_without_model_choices_stores_no_split(tmp_path, monkeypatch):
    """With every choice fixed the reductions are those of today: no per-choice keys, the
    same tables."""
    import sfuq.analyses.common as acommon
    from sfuq.results import iter_reductions

    monkeypatch.setattr(acommon, "EXACT_LIMIT", LIMIT)
    out = _run(tmp_path, False, "mc")
    for arrays in iter_reductions(out, "ceiling"):
        assert arrays and not any("by_model." in k or "/model." in k for k in arrays)


def test_the_per_choice_summaries_do_not_depend_on_the_workers(large, tmp_path, monkeypatch):
    """The same study on two worker threads stores the same reductions, per-choice summaries
    included, bit for bit."""
    import sfuq.analyses.common as acommon
    from sfuq.results import iter_reductions
    from sfuq.runner import run_study

    out, _ = large
    monkeypatch.setattr(acommon, "EXACT_LIMIT", LIMIT)
    again = tmp_path / "again"
    text = (out.parent / "s.toml").read_text()
    (tmp_path / "s.toml").write_text(text)
    run_study(load_study(tmp_path / "s.toml"), again, n_jobs=2, backend="threads", quiet=True)
    for run in ("ceiling", "map"):
        a, b = list(iter_reductions(out, run)), list(iter_reductions(again, run))
        assert len(a) == len(b)
        assert any(k.startswith("spread/by_model.") for k in a[0]) or run == "map"
        for x, y in zip(a, b, strict=True):
            assert set(x) == set(y)
            for k in x:
                np.testing.assert_array_equal(x[k], y[k], err_msg=k)


def _curve_quantile(line, q: float) -> float:
    """The smallest x at which an ECDF step line reaches ``q`` (inf if it never does)."""
    x, y = line.get_xdata(), line.get_ydata()
    at = np.flatnonzero(y >= q - 1e-12)
    return float(x[at[0]]) if at.size else np.inf


def test_the_ceiling_ecdf_of_a_large_run_draws_each_choice_from_its_histogram(large):
    """The report's ECDF of a run above the exact limit has one curve per choice beside the
    pooled one at each pressure, each within the sketch's relative accuracy of the exact
    ECDF quantiles of that choice's stored ceilings."""
    from sfuq.analyses import spread
    from sfuq.results import load_run

    out, res = large
    assert not res["failures"]
    (job,) = [j for j in DRAWN[str(out)] if j[0].endswith("ceiling_ecdf.png")]
    _, fn, args, kwargs, _ = job
    assert kwargs["splits"] == [("staging = reliability", "model_staging", 0),
                                ("staging = idealized", "model_staging", 1)]
    assert set(kwargs["by_choice"]) == {"model_staging.0", "model_staging.1"}
    assert "model_staging" not in args[0]  # the pooled curve is the pooled histogram's
    lines = fn(*args, **kwargs).axes[0].get_lines()
    steps = [ln for ln in lines if ln.get_drawstyle() == "steps-post"]
    t = load_run(out, "ceiling", "ceilings")
    groups = list(t.groupby("surface_pressure"))
    assert len(steps) == 3 * len(groups)  # per pressure: all samples, then each choice
    for k, (_, g) in enumerate(groups):
        pooled, *parts = steps[3 * k: 3 * k + 3]
        assert parts[0].get_linestyle() != parts[1].get_linestyle()
        for ln, x in [(pooled, g["ceiling"].to_numpy())] + [
                (ln, g[g["model_staging"] == code]["ceiling"].to_numpy())
                for code, ln in enumerate(parts)]:
            assert ln.get_ydata()[-1] == pytest.approx(np.isfinite(x).mean(), abs=1e-12)
            for q in (0.05, 0.25, 0.5, 0.75, 0.95):
                exact = np.quantile(x, q, method="inverted_cdf")
                _within_alpha([_curve_quantile(ln, q)], [exact], spread.ALPHA)
    assert "each from that choice's own histogram" in res["markdown"].read_text()
