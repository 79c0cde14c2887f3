"""Regional sensitivity of the ceiling: the filtering split and the KS statistic against scipy on
a synthetic ceiling whose behavioural region is known, the requirements table on that known
case, the histogram path above the exact limit against the exact one (KS bracket, quantiles
within a bin), order-free merges, the [analyses] keys, and the report's tables from a study
against a direct computation."""

from __future__ import annotations

import math
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sfuq.analyses import regional as rg
from sfuq.analyses.common import ceiling_clip
from sfuq.errors import InputFileError
from sfuq.report import build_report
from sfuq.results import load_run
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("structural_fraction", "isp_upper", "isp_lower")  # columns of the synthetic table
TARGETS = (12.0, 15.0)


def synthetic(n: int, seed: int = 1):
    """Three U(0, 1) inputs; at 1 bar the ceiling is 10 + 10 x3 (x3 = isp_lower), censored
    (inf) where x3 > 0.95; at 10 bar it is 10 + 10 x1 (x1 = structural_fraction). So the
    ceiling at 1 bar exceeds a target M < 19.5 exactly where x3 > (M - 10) / 10."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3))
    c1 = np.where(x[:, 2] > 0.95, np.inf, 10.0 + 10.0 * x[:, 2])
    c10 = 10.0 + 10.0 * x[:, 0]
    return x, np.column_stack([c1, c10])


def columns(x, c, rows, shuffle=None):
    """The ceilings table of samples ``rows`` (one row per sample and pressure)."""
    pressures = np.array([1.0, 10.0])
    s = np.repeat(rows, 2)
    cols = {"sample": s, "surface_pressure": np.tile(pressures, rows.size)}
    for j, name in enumerate(NAMES):
        cols[name] = np.repeat(x[rows, j], 2)
    cols["ceiling"] = c[rows].ravel()
    cols["ceiling_binding"] = np.ones(s.size, dtype=np.int8)
    if shuffle is not None:
        order = shuffle.permutation(s.size)
        cols = {k: v[order] for k, v in cols.items()}
    return {"ceilings": cols}


def info(samples: int) -> dict:
    return {"pressures": [1.0, 10.0], "samples": samples,
            "regional": {"targets": list(TARGETS), "bins": rg.BINS,
                         "grid": {n: [0.0, 1.0] for n in NAMES}}}


def merged(x, c, samples, order=None, chunks=5):
    a = rg.Regional()
    rng = np.random.default_rng(9)
    parts = [a.reduce(columns(x, c, r, rng), info(samples))
             for r in np.array_split(np.arange(x.shape[0]), chunks)]
    if order is not None:
        parts = [parts[i] for i in order]
    return a.merge(iter(parts), info(samples))


# --- the exact path -----------------------------------------------------------------------------


def test_filtering_split_and_ks_against_scipy_on_a_known_region():
    n = 4000
    x, c = synthetic(n)
    state = merged(x, c, n, order=[3, 0, 4, 1, 2])
    assert state["exact"] and np.array_equal(state["x"], x) and np.array_equal(
        state["ceiling"], c)
    ks, req, curves = rg.filtering(state, TARGETS)
    for p, j, driver in ((1.0, 0, 2), (10.0, 1, 0)):
        for target in TARGETS:
            threshold = (target - 10.0) / 10.0
            reach = x[:, driver] > threshold  # the known behavioural region
            assert np.array_equal(reach, c[:, j] > target)
            for i, name in enumerate(NAMES):
                row = ks[(ks["surface_pressure"] == p) & (ks["target"] == target)
                         & (ks["parameter"] == name)].iloc[0]
                ref = stats.ks_2samp(x[reach, i], x[~reach, i])
                assert (row["n_reach"], row["n_miss"]) == (reach.sum(), (~reach).sum())
                assert row["ks"] == ref.statistic and row["ks_upper"] == ref.statistic
                assert row["p_value"] == ref.pvalue
            # the driver separates the two groups completely; the others do not
            drv = ks[(ks["surface_pressure"] == p) & (ks["target"] == target)
                     & (ks["parameter"] == NAMES[driver])]
            assert drv["ks"].iloc[0] == 1.0
            others = ks[(ks["surface_pressure"] == p) & (ks["target"] == target)
                        & (ks["parameter"] != NAMES[driver])]
            assert (others["ks"] < 0.1).all()
    assert len(curves) == 2 * len(TARGETS) * len(NAMES)


def test_requirements_table_on_the_known_case():
    """P(ceiling > M) = 1 - (M - 10) / 10 and, among the samples that reach M, the driver is
    uniform on ((M - 10) / 10, 1) and the other inputs uniform on (0, 1): the table's
    quantiles are numpy's of the filtered sample, within five standard errors of those."""
    n = 20000
    x, c = synthetic(n, seed=2)
    state = merged(x, c, n)
    _, req, _ = rg.filtering(state, TARGETS, conf_level=0.9)
    for target in TARGETS:
        a = (target - 10.0) / 10.0
        reach = x[:, 2] > a
        for i, name in enumerate(NAMES):
            row = req[(req["surface_pressure"] == 1.0) & (req["target"] == target)
                      & (req["parameter"] == name)].iloc[0]
            p = 1.0 - a
            se = math.sqrt(p * (1 - p) / n)
            assert row["n_reach"] == reach.sum() and row["p_reach"] == reach.mean()
            assert abs(row["p_reach"] - p) < 5 * se
            assert row["p_reach_se"] == pytest.approx(math.sqrt(reach.mean() * (1 - reach.mean())
                                                                / n))
            assert row["p_reach_low"] < row["p_reach"] < row["p_reach_high"]
            q = np.quantile(x[reach, i], [0.05, 0.5, 0.95])
            np.testing.assert_array_equal(row[["q05", "q50", "q95"]].to_numpy(dtype=float), q)
            np.testing.assert_array_equal(row[["q05_all", "q50_all", "q95_all"]]
                                          .to_numpy(dtype=float),
                                          np.quantile(x[:, i], [0.05, 0.5, 0.95]))
            lo, width = (a, 1.0 - a) if i == 2 else (0.0, 1.0)
            for prob, got in zip((0.05, 0.5, 0.95), q, strict=True):
                # sample quantile of a uniform: standard error width sqrt(p(1-p)/n_reach)
                tol = 5 * width * math.sqrt(prob * (1 - prob) / reach.sum())
                assert abs(got - (lo + width * prob)) < tol


def test_a_target_no_sample_reaches_is_stated_not_computed():
    x, c = synthetic(500)
    ks, req, _ = rg.filtering(merged(x, c, 500), (25.0,))
    # at 1 bar the censored samples (x3 > 0.95) reach every target; at 10 bar none reaches 25
    at10 = ks[ks["surface_pressure"] == 10.0]
    assert (at10["n_reach"] == 0).all() and at10["ks"].isna().all()
    assert (at10["status"] == "no sample reaches the target").all()
    assert (req[req["surface_pressure"] == 10.0]["p_reach"] == 0.0).all()
    at1 = ks[ks["surface_pressure"] == 1.0]
    assert (at1["n_reach"] == (x[:, 2] > 0.95).sum()).all()


# --- the histogram path above the exact limit ----------------------------------------------------


def test_histogram_path_brackets_the_exact_ks_and_merges_in_any_order(monkeypatch):
    monkeypatch.setattr(rg, "SUBSAMPLE", 1000)  # fewer than the samples: histograms needed
    n = 30000
    x, c = synthetic(n, seed=3)
    exact = merged(x, c, n)
    big = merged(x, c, 10**9, order=[4, 2, 0, 1, 3])
    again = merged(x, c, 10**9)
    assert not big["exact"]
    assert np.array_equal(big["hist_all"], again["hist_all"])
    assert np.array_equal(big["hist_reach"], again["hist_reach"])
    assert big["hist_all"].sum() == n * len(NAMES)
    # the first SUBSAMPLE samples are kept exactly
    assert np.array_equal(big["sample"], np.arange(min(n, rg.SUBSAMPLE)))
    ks_e, req_e, _ = rg.filtering(exact, TARGETS)
    ks_h, req_h, _ = rg.filtering(big, TARGETS)
    assert np.array_equal(ks_h["n_reach"], ks_e["n_reach"])
    assert np.array_equal(req_h["p_reach"], req_e["p_reach"])
    assert np.all(ks_h["ks"] <= ks_e["ks"] + 1e-12)
    assert np.all(ks_e["ks"] <= ks_h["ks_upper"] + 1e-12)
    # the bracket is narrow on 1024 bins: at most the largest share of a bin in either group
    assert np.all(ks_h["ks_upper"] - ks_h["ks"] < 0.02)
    for r in ks_h.itertuples():
        en = round(r.n_reach * r.n_miss / (r.n_reach + r.n_miss))
        assert r.p_value == pytest.approx(stats.kstwo.sf(r.ks, en), rel=1e-12)
    width = 1.0 / rg.BINS
    for col in ("q05", "q50", "q95", "q05_all", "q50_all", "q95_all"):
        assert np.all(np.abs(req_h[col] - req_e[col]) <= width * (1 + 1e-9)), col


def test_ks_from_histograms_brackets_scipy():
    rng = np.random.default_rng(4)
    a, b = rng.normal(0.0, 1.0, 700), rng.normal(0.3, 1.2, 1100)
    edges = np.concatenate([[-np.inf], np.linspace(-4, 4, 61), [np.inf]])
    ha = np.histogram(a, edges)[0]
    hb = np.histogram(b, edges)[0]
    lo, hi = rg.ks_from_histograms(ha, hb)
    d = stats.ks_2samp(a, b).statistic
    assert lo <= d <= hi and hi - lo < 0.1
    assert rg.ks_from_histograms(ha, ha) == (0.0, pytest.approx(max(ha) / ha.sum()))
    assert all(math.isnan(v) for v in rg.ks_from_histograms(ha, np.zeros_like(ha)))


def test_bins_cover_the_support_and_its_outside():
    v = np.array([-0.5, 0.0, 0.0004, 0.5, 1.0, 1.5])
    assert rg._bin(v, 0.0, 1.0, 1024).tolist() == [0, 1, 1, 513, 1024, 1025]
    edges = rg._edges(0.0, 1.0, 1024)
    assert edges.size == 1024 + 3 and edges[0] == -np.inf and edges[-1] == np.inf


# --- options --------------------------------------------------------------------------------------


BAD_OPTIONS = [
    ('rsa_targets = "ten"', "analyses.rsa_targets"),
    ("rsa_targets = [10.0, -1.0]", "analyses.rsa_targets"),
    ("rsa_targets = []", "analyses.rsa_targets"),
    ("delta_samples = 10", "analyses.delta_samples"),
    ("delta_resamples = 1", "analyses.delta_resamples"),
    ("pawn_samples = 1.5", "analyses.pawn_samples"),
    ("pawn_slides = 1000", "analyses.pawn_slides"),
]


def test_every_documented_option_is_checked():
    assert {k for k, _, _ in rg.OPTIONS} == {key.split(".")[1] for _, key in BAD_OPTIONS}


@pytest.mark.parametrize("line,key", BAD_OPTIONS)
def test_bad_analysis_options_name_the_key(tmp_path, line, key):
    (tmp_path / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    path = tmp_path / "s.toml"
    path.write_text(textwrap.dedent(f"""\
        priors = "priors/default.toml"
        seed = 0
        [ceiling]
        samples = 8
        pressures = [1.0]
        [analyses]
        {line}
        """))
    with pytest.raises(InputFileError) as err:
        load_study(path)
    assert key in str(err.value) and "s.toml" in str(err.value)


# --- from a study ---------------------------------------------------------------------------------


STUDY = """\
name = "reg"
priors = "priors/default.toml"
seed = 11

[ceiling]
sampler = "sobol"
samples = 256
pressures = [1.0, 10.0]

[execution]
chunk_size = 2000

[analyses]
rsa_targets = [9.0, 11.5]
delta_samples = 128
delta_resamples = 5
pawn_samples = 200
pawn_slides = 5
"""


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    base = tmp_path_factory.mktemp("regional")
    (base / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    (base / "s.toml").write_text(STUDY)
    study = load_study(base / "s.toml")
    out = base / "out"
    run_study(study, out, quiet=True)
    a = build_report(out, base / "a", figures=False, n_jobs=1)
    b = build_report(out, base / "b", figures=False, n_jobs=2)
    assert not a["failures"] and not b["failures"]
    return study, out, base


def test_report_tables_equal_a_direct_computation(reported):
    study, out, base = reported
    t = load_run(out, "ceiling", "ceilings")
    ks = pd.read_csv(base / "a" / "tables" / "regional_ks.csv")
    assert sorted(ks["target"].unique()) == [9.0, 11.5]
    for (p, target, name), row in ks.set_index(["surface_pressure", "target",
                                                "parameter"]).iterrows():
        g = t[t["surface_pressure"] == p].sort_values("sample")
        reach = g["ceiling"].to_numpy() > target
        v = g[name].to_numpy()
        if min(reach.sum(), (~reach).sum()) < rg.MIN_SIDE:  # a thin split: skipped
            assert math.isnan(row["ks"]) and row["status"].startswith("skipped")
            continue
        ref = stats.ks_2samp(v[reach], v[~reach])
        assert row["ks"] == pytest.approx(ref.statistic, rel=1e-15)
        assert row["p_value"] == pytest.approx(ref.pvalue, rel=1e-12)
    # PAWN on the first pawn_samples samples at 1 bar, censored ceilings at the clip
    from SALib.analyze import pawn

    g = t[t["surface_pressure"] == 1.0].sort_values("sample").iloc[:200]
    names = list(study.priors.sampled)
    clip = ceiling_clip({}, {"runs": {"ceiling": {"ceiling_search": {
        "mass_range": [0.1, 100.0]}}}})
    y = np.minimum(g["ceiling"].to_numpy(), clip)
    ref = pawn.analyze({"num_vars": len(names), "names": names}, g[names].to_numpy(), y, S=5)
    mi = pd.read_csv(base / "a" / "tables" / "moment_independent.csv")
    assert mi["parameter"].iloc[-1] == rg.DUMMY  # the null baseline, last
    dummy, mi = mi.iloc[-1], mi.iloc[:-1]
    np.testing.assert_allclose(mi["pawn_median"], ref["median"], rtol=1e-12)
    assert mi["delta"].between(-0.5, 1.5).all() and "ST" not in mi  # no Sobol' run
    assert set(mi["rank_delta"]) <= set(range(1, len(names) + 1))
    assert math.isnan(dummy["rank_delta"]) and dummy["delta"] > 0
    # 256 samples hold no independent blocks of 128: SALib's half-width, with its caveat
    np.testing.assert_allclose(mi["delta_low"], mi["delta"] - mi["delta_conf"], rtol=1e-12)
    above = mi["delta"] > dummy["delta"] + dummy["delta_conf"]
    assert list(mi["above_null"]) == list(above)
    md = (base / "a" / "report.md").read_text()
    assert "1.6 to 2.9 times wider" in md and "Null baseline" in md


def test_report_numbers_do_not_depend_on_the_workers(reported):
    _, _, base = reported
    for name in ("regional_ks", "regional_requirements", "regional_rsa_salib",
                 "moment_independent"):
        pd.testing.assert_frame_equal(pd.read_csv(base / "a" / "tables" / f"{name}.csv"),
                                      pd.read_csv(base / "b" / "tables" / f"{name}.csv"),
                                      obj=name)


def test_the_run_records_the_histogram_grid(reported):
    study, out, _ = reported
    import json

    rec = json.loads((out / "manifest.json").read_text())["runs"]["ceiling"]["regional"]
    assert rec["targets"] == [9.0, 11.5] and rec["bins"] == rg.BINS
    assert rec["grid"]["isp_lower"] == [300.0, 360.0]  # the uniform prior's support
    assert set(rec["grid"]) == set(study.priors.sampled)


def test_histogram_grids_cover_every_prior_of_a_wide_file():
    """Bounded priors get their support, unbounded ones (lognormal) the interval holding all
    but 1e-9 of the mass in each tail; a sample of the priors falls inside the grid but for
    such tails."""
    from sfuq.priors import load_priors
    from sfuq.sampling import sample

    priors = load_priors(ROOT / "priors" / "wide.toml")
    x = sample(priors, 4096, "mc", rng=5)
    for j, name in enumerate(priors.sampled):
        lo, hi = rg._support(priors[name])
        low, high, _, _ = priors[name].support
        assert math.isfinite(lo) and math.isfinite(hi) and lo < hi
        if math.isfinite(low):
            assert lo == low
        if math.isfinite(high):
            assert hi == high
        assert ((x[:, j] >= lo) & (x[:, j] <= hi)).all(), name


# --- caveats with numbers ----------------------------------------------------------------------


def test_a_split_with_ten_samples_on_one_side_is_skipped():
    # at 10 bar the ceiling is 10 + 10 x1: of 2000 samples, exactly 10 exceed the target
    x, c = synthetic(2000, seed=4)
    target = float(np.sort(c[:, 1])[-11])
    ks, req, curves = rg.filtering(merged(x, c, 2000), (target, 12.0))
    thin = ks[(ks["surface_pressure"] == 10.0) & (ks["target"] == target)]
    assert (thin["n_reach"] == 10).all() and thin["ks"].isna().all()
    assert thin["p_value"].isna().all() and thin["ks_upper"].isna().all()
    assert thin["status"].str.startswith("skipped: 10 sample(s) reach the target").all()
    assert thin["status"].str.contains(f"fewer than {rg.MIN_SIDE} on one side").all()
    r = req[(req["surface_pressure"] == 10.0) & (req["target"] == target)]
    assert r[["q05", "q50", "q95"]].isna().all().all()  # quantiles of 10 samples: not given
    assert (r["p_reach"] == 10 / 2000).all() and (r["p_reach_low"] > 0).all()
    # the wide split beside it is computed as before
    wide = ks[(ks["surface_pressure"] == 10.0) & (ks["target"] == 12.0)]
    assert wide["ks"].notna().all() and (wide["status"] == "").all()
    assert [cv["skipped"] for cv in curves if cv["target"] == target
            and cv["pressure"] == 10.0] == [True] * 3
    assert rg.MIN_SIDE == 50
    lines = rg.summary_lines({"regional": {"ks": ks, "requirements": req, "reference": 10.0,
                                           "targets": (target, 12.0)}})
    assert any("skipped at 10 bar" in ln and "fewer than 50 samples" in ln for ln in lines)
    assert not any(f"{target:g} Earth masses (P =" in ln for ln in lines)


def _serial(fn, tasks):
    return [fn(t) for t in tasks]


NAMES2 = ["structural_fraction", "isp_upper"]


@pytest.fixture(scope="module")
def delta_of_x1():
    """y = x1 + small noise, x2 without effect: 5 blocks of 512 independent draws."""
    rng = np.random.default_rng(1)
    n = 2560
    x = rng.random((n, 2))
    y = x[:, 0] + 0.05 * rng.normal(size=n)
    head, deltas, null = rg.delta_and_pawn(
        NAMES2, x, y, 512, 512, 5, 5, 0.95, np.random.default_rng(3), _serial, replicates=1,
        samples=n, first=[("pawn", NAMES2, x[:512], y[:512], 5)])
    return x, y, head, deltas, null


def test_the_dummy_adds_a_null_row_and_changes_no_other_delta(delta_of_x1):
    x, y, head, deltas, null = delta_of_x1
    # the parameters' seeds are the first draw of the generator, as without the dummy
    seeds = np.random.default_rng(3).integers(1, 2**31 - 1, size=2)
    for i, name in enumerate(NAMES2):
        alone = rg._salib_task(("delta", [name], x[:512, [i]], y[:512], (5, 0.95,
                                                                         int(seeds[i]))))
        assert deltas[i] == alone
    mi = rg._moment_table(NAMES2, deltas, head[0], None, 1.0, null, 0.95)
    assert list(mi["parameter"]) == [*NAMES2, rg.DUMMY]
    assert list(mi["rank_delta"][:2]) == [1.0, 2.0] and mi["rank_delta"].isna().iloc[2]
    np.testing.assert_array_equal(mi["delta"][:2], [d["delta"] for d in deltas])
    # y = x1: x1 lies above the null baseline, x2 (no effect) does not, and the dummy's delta
    # is where x2's is, within the two intervals (both measure the estimator's bias alone)
    assert mi["above_null"].tolist()[:2] == [True, False]
    dum, x2 = mi.iloc[2], mi.iloc[1]
    assert dum["delta_low"] < x2["delta"] < dum["delta_high"]
    assert x2["delta_low"] < dum["delta"] < x2["delta_high"]
    assert 0.0 < dum["delta"] < 0.15 and mi.iloc[0]["delta"] > 0.5
    assert "5 blocks" in mi.attrs["delta_interval"]
    # the null threshold: the dummy's 95% prediction bound from its 5 block estimates
    e = np.concatenate([[dum["delta"]], null["blocks"][:, -1]])
    cut = e.mean() + stats.t.ppf(0.975, 4) * e.std(ddof=1) * math.sqrt(1 + 1 / 5)
    assert mi.attrs["null_upper"] == pytest.approx(cut, rel=1e-12)
    assert list(mi["above_null"][:2]) == list(mi["delta"][:2] > cut)
    lines = rg.summary_lines({"moment_independent": mi})
    assert "delta: structural_fraction (only 1 above the null baseline)" in lines[0]
    assert rg.DUMMY not in lines[0]


def test_delta_limits_come_from_the_spread_of_the_blocks(delta_of_x1):
    _, _, _, deltas, null = delta_of_x1
    main = np.array([d["delta"] for d in deltas] + [null["delta"]["delta"]])
    e = np.vstack([main, null["blocks"]])
    assert e.shape == (5, 3)
    half = stats.t.ppf(0.975, 4) * e.std(axis=0, ddof=1)
    low, high, sd = rg.delta_limits(main, np.zeros(3), null["blocks"])
    np.testing.assert_allclose(low, main - half, rtol=1e-14)
    np.testing.assert_allclose(high, main + half, rtol=1e-14)
    # without blocks: SALib's half-width, and the table says it is too narrow
    conf = np.array([d["delta_conf"] for d in deltas] + [null["delta"]["delta_conf"]])
    low, high, sd = rg.delta_limits(main, conf, None)
    np.testing.assert_array_equal(low, main - conf)
    assert np.isnan(sd).all()
    mi = rg._moment_table(NAMES2, deltas, {"median": [0, 0], "minimum": [0, 0],
                                           "maximum": [0, 0]}, None, 1.0,
                          dict(null, blocks=np.zeros((0, 3))), 0.95)
    assert "1.6 to 2.9 times wider" in mi.attrs["delta_interval"]


def test_delta_blocks_are_independent_replicates_or_consecutive_blocks():
    starts, text = rg.delta_blocks(2048, 32768, 8, 32768)
    assert starts == [0, 4096, 8192, 12288, 16384] and "independent replicates" in text
    starts, text = rg.delta_blocks(2048, 32768, 1, 32768)
    assert starts == [0, 2048, 4096, 6144, 8192] and "independent draws" in text
    starts, text = rg.delta_blocks(2048, 16384, 4, 16384)  # too few replicates
    assert starts == [0, 2048, 4096, 6144, 8192] and "not strictly independent" in text
    assert rg.delta_blocks(128, 256, 8, 256) == ([0], "")


def test_filtering_under_correlated_priors_says_dependence_confounds_it():
    manifest = {"priors": {"resolved": {"correlation": {
        "method": "spearman", "pairs": [["isp_upper", "isp_lower", 0.3],
                                        ["drag_coefficient", "thrust_to_weight", 0.0]]}}}}
    assert rg.correlated_pairs(manifest) == [("isp_upper", "isp_lower", 0.3)]
    text = rg._dependence_text(manifest)
    assert "isp_upper ~ isp_lower (0.3)" in text and "confounds" in text
    assert "drag_coefficient" not in text
    assert rg._dependence_text({"priors": {"resolved": {}}}) == ""
    x, c = synthetic(500)
    ks, req, _ = rg.filtering(merged(x, c, 500), TARGETS)
    reg = {"ks": ks, "requirements": req, "reference": 1.0, "targets": TARGETS}
    assert "confounds" in rg.summary_lines({"regional": dict(reg, correlated=True)})[0]
    assert "confounds" not in rg.summary_lines({"regional": reg})[0]


@pytest.mark.parametrize(("na", "nb"), [(12000, 20768), (30000, 2768), (40, 900), (5, 10001)])
def test_ks_of_sorted_samples_is_scipys(na, nb):
    """The KS distance and p-value of two sorted samples: scipy's ks_2samp, bit for bit (the
    asymptotic p-value above scipy's exact limit, scipy itself below it), ties included."""
    rng = np.random.default_rng(na + nb)
    a = np.sort(np.round(rng.normal(0.0, 1.0, na), 2))
    b = np.sort(np.round(rng.normal(0.05, 1.1, nb), 2))
    ref = stats.ks_2samp(a, b)
    assert rg.ks_2samp_sorted(a, b) == (float(ref.statistic), float(ref.pvalue))
