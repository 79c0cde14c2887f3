"""Report tables and figures split by an uncertain model choice: envelope boundaries and the
probability map, against the pooled estimators applied to the rows of each choice."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PRIORS = ROOT / "priors" / "default.toml"

STUDY = """priors = "{priors}"
seed = 7
{model}
[ceiling]
sampler = "mc"
samples = 48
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


@pytest.fixture(scope="module", params=["model", "none"])
def run(request, tmp_path_factory):
    from sfuq.runner import run_study

    base = tmp_path_factory.mktemp("splits")
    path = base / "s.toml"
    path.write_text(STUDY.format(priors=DEFAULT_PRIORS,
                                 model=MODEL if request.param == "model" else ""))
    study = load_study(path)
    run_study(study, base / "out", n_jobs=1, quiet=True)
    return request.param == "model", base / "out"


@pytest.fixture(scope="module")
def report(run, tmp_path_factory):
    """The run's report, figures drawn (the tests of its figures and of its tables read the
    same report)."""
    from sfuq.report import build_report

    model, out = run
    r = tmp_path_factory.mktemp("report")
    res = build_report(out, r, figures=True, n_jobs=1, n_boot=20)
    assert not res["failures"]
    return model, out, r


def test_envelope_boundaries_by_model_are_the_pooled_estimator_on_each_choices_rows(report):
    from sfuq.analyses.boundaries import exact_boundaries
    from sfuq.results import load_run

    model, out, r = report
    path = r / "tables" / "envelope_boundaries_by_model.csv"
    if not model:
        assert not path.exists()
        return
    info = json.loads((out / "manifest.json").read_text())["runs"]["ceiling"]
    assert info["model"]["staging"]["column"] == "model_staging"
    by = pd.read_csv(path)
    pooled = pd.read_csv(r / "tables" / "envelope_boundaries.csv")
    t = load_run(out, "ceiling", "ceilings")
    assert set(by["model_value"]) == {"reliability", "idealized"}
    assert len(by) == 2 * len(pooled)
    cols = [c for c in pooled.columns if c in by.columns]
    assert "mass_at_0.5" in cols and "lower_mass_at_0.5_high" in cols
    for code, value in enumerate(["reliability", "idealized"]):
        part = t[t["model_staging"] == code].reset_index(drop=True)
        assert 0 < len(part) < len(t)
        ref = exact_boundaries(part[["surface_pressure", "ceiling", "floor"]])
        got = by[by["model_code"] == code].reset_index(drop=True)
        assert (got["choice"] == "staging").all() and (got["model_value"] == value).all()
        pd.testing.assert_frame_equal(got[list(ref.columns)], ref, check_dtype=False)
    # the blocks hold every sample once
    np.testing.assert_array_equal(by.groupby("surface_pressure")["n"].sum().to_numpy(),
                                  pooled["n"].to_numpy())


def test_the_probability_map_by_model_is_drawn_only_with_an_uncertain_choice(report):
    model, out, r = report
    text = (r / "report.md").read_text()
    png = r / "figures" / "map_probability_by_model.png"
    assert ("map_probability_by_model" in text) == model
    assert png.exists() == model
    assert (r / "figures" / "map_probability.png").exists()
    mass = r / "figures" / "map_launch_mass_by_model.png"
    table = r / "tables" / "map_cells_by_model.csv"
    assert mass.exists() == table.exists() == model
    if model:  # each the next figure after its pooled one
        images = [ln for ln in text.splitlines() if ln.startswith("![")]
        for name in ("map_probability", "map_launch_mass"):
            at = next(i for i, ln in enumerate(images) if f"(figures/{name}.png)" in ln)
            assert f"(figures/{name}_by_model.png)" in images[at + 1], name
    else:
        assert "map_launch_mass_by_model" not in text


def test_the_transition_by_model_is_the_transition_of_each_choices_samples(report):
    """Each row: the share of that choice's samples with floor <= M < ceiling at the row's
    pressure, from the stored ceilings of the map run (the pooled rows likewise)."""
    from sfuq.results import load_run
    from sfuq.stats.intervals import probability_interval

    model, out, r = report
    path = r / "tables" / "map_transition_by_model.csv"
    pooled = pd.read_csv(r / "tables" / "map_transition.csv")
    if not model:
        assert not path.exists()
        return
    by = pd.read_csv(path)
    t = load_run(out, "map", "ceilings")
    assert set(by["model_value"]) == {"reliability", "idealized"}
    for (code, p), g in by.groupby(["model_code", "surface_pressure"]):
        sub = t[(t["model_staging"] == code) & (t["surface_pressure"] == p)]
        assert 0 < len(sub) < len(t[t["surface_pressure"] == p])
        m = g["planet_mass"].to_numpy()
        np.testing.assert_array_equal(
            m, np.unique(pooled[pooled["surface_pressure"] == p]["planet_mass"]))
        inside = ((sub["floor"].to_numpy()[None, :] <= m[:, None])
                  & (m[:, None] < sub["ceiling"].to_numpy()[None, :]))
        hits = inside.sum(axis=1)
        np.testing.assert_array_equal(g["probability"], hits / len(sub))
        assert (g["n"] == len(sub)).all()
        iv = probability_interval(hits[None, :], np.full((1, m.size), len(sub)), 0.95,
                                  iid=True)
        np.testing.assert_allclose(g["low"], np.ravel(iv["low"]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(g["high"], np.ravel(iv["high"]), rtol=0, atol=1e-15)


def test_the_maps_merged_reductions_keep_each_crossings_choice(run):
    """The map's reductions of chunks of its tables keep each crossing's code in the order of
    the crossings, and the merged reduction (its combine) merges into the same state."""
    from sfuq.analyses.registry import get
    from sfuq.results import load_run, numpy_columns

    model, out = run
    info = json.loads((out / "manifest.json").read_text())["runs"]["map"]
    a = get("map")
    points, ceilings = load_run(out, "map", "points"), load_run(out, "map", "ceilings")
    parts = []
    for rows in np.array_split(np.arange(info["samples"]), 3):
        chunk = {"points": numpy_columns(points[points["sample"].isin(rows)]),
                 "ceilings": numpy_columns(ceilings[ceilings["sample"].isin(rows)])}
        parts.append(a.reduce(chunk, info))
    direct = a.merge(iter(parts), info)["crossings"]
    again = a.merge(iter([a.combine(iter(parts[:2]), info), parts[2]]), info)["crossings"]
    if not model:
        assert not direct.get("model") and not again.get("model")
        return
    codes = direct["model"]["model_staging"]
    c = np.concatenate([ceilings[ceilings["sample"].isin(r)]["ceiling"].to_numpy()
                        for r in np.array_split(np.arange(info["samples"]), 3)])
    np.testing.assert_array_equal(direct["values"][0], c)
    want = np.concatenate([ceilings[ceilings["sample"].isin(r)]["model_staging"].to_numpy()
                           for r in np.array_split(np.arange(info["samples"]), 3)])
    np.testing.assert_array_equal(codes, want)
    np.testing.assert_array_equal(again["model"]["model_staging"], codes)
    for x, y in zip(direct["values"], again["values"], strict=True):
        np.testing.assert_array_equal(x, y)


def test_the_shift_table_by_model_is_written_only_with_an_uncertain_choice(report):
    from sfuq.analyses.spread import shift_table
    from sfuq.priors import load_priors

    model, out, r = report
    path = r / "tables" / "ceiling_shift_by_model.csv"
    assert path.exists() == model
    if not model:
        return
    by = pd.read_csv(path)
    manifest = json.loads((out / "manifest.json").read_text())
    priors = load_priors(DEFAULT_PRIORS)
    for code, value in enumerate(["reliability", "idealized"]):
        ref = shift_table(priors, [0.5, 1.0, 2.0], {**manifest, "staging": value})
        got = by[by["model_code"] == code].drop(columns=["choice", "model_code",
                                                        "model_value"])
        pd.testing.assert_frame_equal(got.reset_index(drop=True), pd.read_csv(
            pd.io.common.StringIO(ref.to_csv(index=False))), check_dtype=False)
    assert "ceiling_shift_by_model" in (r / "report.md").read_text()


@pytest.fixture(scope="module")
def replicated(tmp_path_factory):
    """A run with an uncertain choice whose map has 4 independent replicates, and its report."""
    from sfuq.report import build_report
    from sfuq.runner import run_study

    base = tmp_path_factory.mktemp("splits_reps")
    path = base / "s.toml"
    path.write_text(STUDY.format(priors=DEFAULT_PRIORS, model=MODEL).replace(
        "[map]\nsampler = \"mc\"\nsamples = 24\n", "[map]\nsampler = \"mc\"\nsamples = 48\n"
        "replicates = 4\n"))
    run_study(load_study(path), base / "out", n_jobs=1, quiet=True)
    res = build_report(base / "out", base / "r", figures=False, n_jobs=1, n_boot=20)
    assert not res["failures"]
    return base / "out", base / "r"


def test_the_transition_by_model_with_replicates_is_each_choices_replicate_counts(replicated):
    """With replicates, each row's interval is that of the replicates' counts of the choice's
    samples with floor <= M < ceiling at the row's pressure, from the stored ceilings."""
    from sfuq.analyses.spread import replicate_of
    from sfuq.results import load_run
    from sfuq.stats.intervals import probability_interval

    out, r = replicated
    info = json.loads((out / "manifest.json").read_text())["runs"]["map"]
    assert info["replicates"] == 4
    by = pd.read_csv(r / "tables" / "map_transition_by_model.csv")
    t = load_run(out, "map", "ceilings")
    t = t.assign(rep=replicate_of(t["sample"], info))
    assert set(by["model_value"]) == {"reliability", "idealized"}
    methods = set()
    for (code, p), g in by.groupby(["model_code", "surface_pressure"]):
        sub = t[(t["model_staging"] == code) & (t["surface_pressure"] == p)]
        reps = np.unique(sub["rep"])
        assert reps.size >= 2 and 0 < len(sub) < len(t[t["surface_pressure"] == p])
        assert (g["n"] == len(sub)).all()
        # each replicate's floors and ceilings, in the order of the replicates
        per_rep = [(s["floor"].to_numpy(), s["ceiling"].to_numpy())
                   for _, s in sub.groupby("rep")]
        n = sub.groupby("rep").size().to_numpy()
        for m, row in zip(g["planet_mass"], g.itertuples(), strict=True):
            hits = np.array([((f <= m) & (m < c)).sum() for f, c in per_rep])
            assert row.probability == hits.sum() / n.sum()
            iv = probability_interval(hits, n, 0.95, iid=True)
            methods.add(iv["method"])
            np.testing.assert_allclose([row.low, row.high], [iv["low"], iv["high"]],
                                       rtol=0, atol=1e-15)
    # the replicates' spread is used where they differ (inside the transition)
    assert any("agree" not in x for x in methods) and len(methods) > 1
