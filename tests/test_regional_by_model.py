"""The regional sensitivity split by an uncertain model choice: every per-choice table is the
pooled analysis run on the samples of that choice alone (a run of those samples only), and a
study without an uncertain choice writes no per-choice table."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses import regional as rg

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("structural_fraction", "isp_upper", "isp_lower")
CHOICES = ["reliability", "idealized"]


def synthetic(n: int, seed: int = 3):
    """Three U(0, 1) inputs and a staging code; the ceiling at 1 bar is 10 + 10 x3 under the
    first choice and 10 + 10 x1 under the second (censored above 19.5), at 10 bar 10 + 10 x2:
    the parameter that matters differs between the choices."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3))
    code = (rng.random(n) < 0.4).astype(np.int8)
    c1 = 10.0 + 10.0 * np.where(code == 0, x[:, 2], x[:, 0])
    c1 = np.where(c1 > 19.5, np.inf, c1)
    return x, code, np.column_stack([c1, 10.0 + 10.0 * x[:, 1]])


def columns(x, code, c, rows, with_code=True):
    pressures = np.array([1.0, 10.0])
    cols = {"sample": np.repeat(rows, 2), "surface_pressure": np.tile(pressures, rows.size)}
    for j, name in enumerate(NAMES):
        cols[name] = np.repeat(x[rows, j], 2)
    cols["ceiling"] = c[rows].ravel()
    cols["ceiling_binding"] = np.ones(2 * rows.size, dtype=np.int8)
    if with_code:
        cols["model_staging"] = np.repeat(code[rows], 2)
    return {"ceilings": cols}


def info(samples: int, model: bool = True) -> dict:
    out = {"pressures": [1.0, 10.0], "samples": samples,
           "regional": {"targets": [12.0, 15.0], "bins": rg.BINS,
                        "grid": {n: [0.0, 1.0] for n in NAMES}}}
    if model:
        out["model"] = {"ascent": {"value": "budget"},
                        "staging": {"choices": CHOICES, "weights": [0.6, 0.4],
                                    "column": "model_staging", "index": 3}}
    return out


def merged(x, code, c, rows, model=True, chunks=4, samples=None):
    a = rg.Regional()
    i = info(samples or rows.size, model)
    parts = [a.reduce(columns(x, code, c, r, model), i) for r in np.array_split(rows, chunks)]
    return a.merge(iter(parts[::-1]), i)


def _serial(fn, tasks):
    return [fn(t) for t in tasks]


@pytest.fixture(scope="module")
def case():
    n = 1200
    x, code, c = synthetic(n)
    return x, code, c, merged(x, code, c, np.arange(n))


def test_the_filtering_per_choice_is_the_filtering_of_that_choices_samples(case):
    x, code, c, state = case
    got = rg.regional_by_model(state, info(x.shape[0]), (12.0, 15.0))
    assert got is not None
    ks, reqs = got
    for k, value in enumerate(CHOICES):
        rows = np.flatnonzero(code == k)
        alone = merged(x, code, c, rows, model=False)  # a run of those samples only
        ref_ks, ref_req, _ = rg.filtering(alone, (12.0, 15.0))
        for got_t, ref in ((ks, ref_ks), (reqs, ref_req)):
            part = got_t[got_t["model_code"] == k].reset_index(drop=True)
            assert (part["choice"] == "staging").all() and (part["model_value"] == value).all()
            pd.testing.assert_frame_equal(part.drop(columns=["choice", "model_code",
                                                             "model_value"]), ref)
        # the known answer: at 1 bar the first choice's ceiling is x3's, the second's x1's
        at = ks[(ks["model_code"] == k) & (ks["surface_pressure"] == 1.0)
                & (ks["target"] == 15.0)].set_index("parameter")["ks"]
        assert at.idxmax() == ("isp_lower" if k == 0 else "structural_fraction")
        assert reqs[reqs["model_code"] == k]["n"].iloc[0] == rows.size
    # the pooled table mixes both: its leading parameter at 1 bar is one of the two
    assert set(ks["model_value"]) == set(CHOICES)


def test_above_the_exact_limit_the_filtering_per_choice_is_that_of_its_histograms(
        monkeypatch):
    """A run recorded with 10^9 samples keeps histograms: those of each choice equal the
    histograms of a run of that choice's samples alone, and so do the tables."""
    monkeypatch.setattr(rg, "SUBSAMPLE", 300)  # fewer than each choice's samples
    n = 1500
    x, code, c = synthetic(n, seed=8)
    big = 10**9
    state = merged(x, code, c, np.arange(n), samples=big)
    assert not state["exact"] and state["sample"].size == 300
    ks, reqs = rg.regional_by_model(state, info(big), (12.0, 15.0))
    for k in (0, 1):
        rows = np.flatnonzero(code == k)
        # the samples of one choice alone, renumbered so that the kept first ones are theirs
        alone = rg.Regional().merge(iter([rg.Regional().reduce(
            columns(x[rows], code[rows], c[rows], np.arange(rows.size), False),
            info(big, False))]), info(big, False))
        assert not alone["exact"]
        sub = rg.histogram_subset(state, "model_staging", k)
        np.testing.assert_array_equal(sub["hist_all"], alone["hist_all"])
        np.testing.assert_array_equal(sub["hist_reach"], alone["hist_reach"])
        ref_ks, ref_req, _ = rg.filtering(alone, (12.0, 15.0))
        for got_t, ref in ((ks, ref_ks), (reqs, ref_req)):
            part = got_t[got_t["model_code"] == k].reset_index(drop=True)
            pd.testing.assert_frame_equal(part.drop(columns=["choice", "model_code",
                                                             "model_value"]), ref)
    # the pooled histograms are those of a run without the choice's blocks
    plain = merged(x, code, c, np.arange(n), model=False, samples=big)
    np.testing.assert_array_equal(state["hist_all"], plain["hist_all"])
    np.testing.assert_array_equal(state["hist_reach"], plain["hist_reach"])


def test_the_moment_tables_per_choice_are_the_pooled_estimators_on_each_choice(case):
    x, code, c, state = case
    analyses = {"delta_samples": 128, "delta_resamples": 3, "pawn_samples": 300,
                "pawn_slides": 5}
    y = np.minimum(state["ceiling"][:, 0], 100.0)
    rsa, mi, skipped = rg.moments_by_model(state, info(x.shape[0]), analyses, y, 1.0, 0.95,
                                           np.random.default_rng(11), _serial)
    assert not skipped
    children = np.random.default_rng(11).spawn(2)
    for k, child in enumerate(children):
        keep = code == k
        xs, ys = x[keep], np.minimum(c[keep, 0], 100.0)
        n_pawn = min(300, ys.size)
        (r, pawn), deltas, null = rg.delta_and_pawn(
            list(NAMES), xs, ys, 128, n_pawn, 3, 5, 0.95, child, _serial, replicates=1,
            samples=ys.size, first=[("rsa", list(NAMES), xs, ys, rg.RSA_BINS),
                                    ("pawn", list(NAMES), xs[:n_pawn], ys[:n_pawn], 5)])
        ref = rg._moment_table(list(NAMES), deltas, pawn, None, 1.0, null, 0.95)
        part = mi[mi["model_code"] == k].reset_index(drop=True)
        assert part["parameter"].iloc[-1] == rg.DUMMY  # each choice has its null baseline
        pd.testing.assert_frame_equal(
            part.drop(columns=["choice", "model_code", "model_value", "n_delta", "n_pawn"]),
            ref)
        assert (part["n_pawn"] == n_pawn).all() and (part["n_delta"] == 128).all()
        pd.testing.assert_frame_equal(
            rsa[rsa["model_code"] == k].drop(columns=["choice", "model_code", "model_value"])
            .reset_index(drop=True), r)
    # the parameter that matters per choice leads its delta
    for k, lead in ((0, "isp_lower"), (1, "structural_fraction")):
        part = mi[(mi["model_code"] == k) & (mi["parameter"] != rg.DUMMY)]
        assert part.loc[part["delta"].idxmax(), "parameter"] == lead


def test_a_choice_with_too_few_samples_is_left_out_and_said_so():
    n = 300
    x, code, c = synthetic(n)
    code = np.where(np.arange(n) < 20, 1, 0).astype(np.int8)  # 20 samples of the second
    state = merged(x, code, c, np.arange(n))
    y = np.minimum(state["ceiling"][:, 0], 100.0)
    _, mi, skipped = rg.moments_by_model(
        state, info(n), {"delta_samples": 64, "delta_resamples": 2, "pawn_slides": 5}, y, 1.0,
        0.95, np.random.default_rng(1), _serial)
    assert skipped == ["staging = idealized (20 samples)"]
    assert set(mi["model_value"]) == {"reliability"}


def test_no_uncertain_choice_no_split(case):
    x, code, c, _ = case
    state = merged(x, code, c, np.arange(x.shape[0]), model=False)
    assert rg.regional_by_model(state, info(x.shape[0], False), (12.0,)) is None
    assert rg.moments_by_model(state, info(x.shape[0], False), {}, state["ceiling"][:, 0],
                               1.0, 0.95, np.random.default_rng(1), _serial) is None


STUDY = """priors = "priors/default.toml"
seed = 5
{model}
[ceiling]
sampler = "mc"
samples = 160
pressures = [1.0]

[analyses]
rsa_targets = [9.0, 11.5]
delta_samples = 64
delta_resamples = 3
pawn_samples = 100
pawn_slides = 5
"""

BY_MODEL = ("regional_ks_by_model", "regional_requirements_by_model",
            "regional_rsa_salib_by_model", "moment_independent_by_model")


@pytest.mark.parametrize("model", [
    '[model]\nstaging = {choices = ["reliability", "idealized"], weights = [0.5, 0.5]}',
    '[model]\nstaging = "idealized"'])
def test_the_report_writes_the_tables_per_choice_only_with_an_uncertain_choice(tmp_path,
                                                                                model):
    from sfuq.report import build_report
    from sfuq.results import load_run
    from sfuq.runner import run_study
    from sfuq.study import load_study

    (tmp_path / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    (tmp_path / "s.toml").write_text(STUDY.format(model=model))
    run_study(load_study(tmp_path / "s.toml"), tmp_path / "out", quiet=True, n_jobs=1)
    res = build_report(tmp_path / "out", tmp_path / "r", figures=False, n_jobs=1, n_boot=20)
    assert not res["failures"]
    tables = tmp_path / "r" / "tables"
    uncertain = "choices" in model
    for name in BY_MODEL:
        assert (tables / f"{name}.csv").exists() == uncertain, name
    text = res["markdown"].read_text()
    assert ("regional_requirements_by_model" in text) == uncertain
    if not uncertain:
        return
    t = load_run(tmp_path / "out", "ceiling", "ceilings")
    reqs = pd.read_csv(tables / "regional_requirements_by_model.csv")
    pooled = pd.read_csv(tables / "regional_requirements.csv")
    for k in (0, 1):
        part = reqs[reqs["model_code"] == k]
        sub = t[t["model_staging"] == k]
        for target in (9.0, 11.5):
            r = part[part["target"] == target].iloc[0]
            assert r["n"] == len(sub)
            assert r["n_reach"] == int((sub["ceiling"] > target).sum())
    # the blocks hold every sample once
    assert reqs.groupby("model_code")["n"].first().sum() == pooled["n"].iloc[0]
    mi = pd.read_csv(tables / "moment_independent_by_model.csv")
    assert (mi.groupby("model_code")["parameter"].last() == rg.DUMMY).all()
