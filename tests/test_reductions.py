"""Analyses as per-chunk reductions plus a merge: each against the exact computation on the
stored points, merges in another order, the sketch's error bound, a report from reductions only,
SALib's numbers from the bounded-memory bootstrap, and the refusal of a study too big to draw."""

from __future__ import annotations

import json
import math
import shutil
import warnings

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses import ANALYSES, for_run, maps, sensitivity_map, spread
from sfuq.analyses.base import pack, unpack, unprefixed
from sfuq.cli import main as cli_main
from sfuq.errors import SfuqError
from sfuq.report import build_report
from sfuq.results import iter_reductions, load_run
from sfuq.runner import run_study
from sfuq.stats import intervals
from sfuq.stats.sketch import LogHistogram, int_histogram_quantile
from sfuq.study import load_study

SMOKE = "studies/smoke.toml"


# --- the sketch --------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 3, 10, 257, 20000])
@pytest.mark.parametrize("alpha", [1e-4, 5e-3, 0.05])
def test_log_histogram_quantiles_within_relative_alpha(n, alpha):
    rng = np.random.default_rng(n)
    x = np.exp(rng.normal(3.0, 2.0, size=(3, n)))
    x[1, ::5] = np.inf  # censored values sort above every finite value
    g = np.repeat(np.arange(3), n)
    h = LogHistogram.from_values(x.ravel(), g, 3, alpha)
    probs = [0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0]
    est = h.quantile(probs)
    exact = np.array([intervals.censored_quantile(row, probs) for row in x])
    assert np.array_equal(np.isinf(est), np.isinf(exact))
    fin = np.isfinite(exact)
    assert np.all(np.abs(est[fin] - exact[fin]) <= alpha * exact[fin] * (1 + 1e-12))
    assert np.array_equal(h.n, [n, n, n])
    assert h.n_inf[1] == len(range(0, n, 5))


def test_log_histogram_merge_is_exact_and_order_free():
    rng = np.random.default_rng(1)
    x = np.exp(rng.normal(0.0, 3.0, size=5000))
    g = rng.integers(0, 7, size=x.size)
    whole = LogHistogram.from_values(x, g, 7, 1e-3)
    parts = [LogHistogram.from_values(x[i::4], g[i::4], 7, 1e-3) for i in range(4)]
    a = parts[0].merge(parts[1]).merge(parts[2]).merge(parts[3])
    b = parts[3].merge(parts[1].merge(parts[0])).merge(parts[2])
    for h in (a, b):
        for f in ("group", "bucket", "count", "n_inf"):
            assert np.array_equal(getattr(h, f), getattr(whole, f))
    back = LogHistogram.from_arrays(unpack(pack(whole.to_arrays("h"))), "h")
    assert np.array_equal(back.count, whole.count) and back.alpha == whole.alpha


@pytest.mark.parametrize("batch", [1, 700, 1 << 22])
def test_batched_histogram_sums_equal_merging_one_by_one(batch):
    """HistogramSum and PairSum fold parts a batch at a time: the same histogram as merging
    the parts one by one, whatever the batch size and the order of the parts."""
    from sfuq.analyses.planets import sum_pairs
    from sfuq.stats.sketch import HistogramSum, PairSum

    rng = np.random.default_rng(4)
    x = np.exp(rng.normal(0.0, 2.0, size=6000))
    x[::97] = np.inf
    g = rng.integers(0, 11, size=x.size)
    parts = [LogHistogram.from_values(x[i::9], g[i::9], 11, 1e-3) for i in range(9)]
    one_by_one = parts[0]
    for h in parts[1:]:
        one_by_one = one_by_one.merge(h)
    for order in (range(9), [8, 3, 0, 5, 1, 7, 2, 6, 4]):
        acc = HistogramSum(batch)
        for i in order:
            acc.add(parts[i])
        h = acc.result()
        for f in ("group", "bucket", "count", "n_inf"):
            assert np.array_equal(getattr(h, f), getattr(one_by_one, f)), f
    v = rng.integers(0, 10**15, size=3000)  # engine-like values, too large to encode
    gv = rng.integers(0, 5, size=v.size)
    v[::3] = v[0]
    ps = PairSum(batch, fold=sum_pairs)
    for i in range(6):
        ps.add(gv[i::6], v[i::6], np.ones(v[i::6].size, dtype=np.int64))
    for a, b in zip(ps.result(), sum_pairs(gv, v, np.ones(v.size, dtype=np.int64)),
                    strict=True):
        assert np.array_equal(a, b)
    assert HistogramSum(batch).result() is None


def test_packed_reductions_round_trip_smaller_and_repeatable():
    """pack stores large int64 arrays narrowed and compressed; unpack gives back the same
    arrays, dtype included; equal reductions give equal bytes; files of the earlier,
    uncompressed format still read."""
    import io
    import time

    rng = np.random.default_rng(0)
    arrays = {
        "map/bucket": np.sort(rng.integers(-300, 3000, 50_000)),  # fits int16
        "map/count": rng.integers(0, 5, 50_000),  # fits int8
        "map/big": np.full(1000, 2**40),  # needs int64
        "map/small": np.arange(3),  # too small to narrow
        "map/codes": np.arange(500, dtype=np.int8),  # not int64: kept
        "map/x": rng.random(1000),
        "map/flag": rng.random(1000) < 0.5,
        "map/alpha": np.float64(0.005),
    }
    data = pack(arrays)
    back = unpack(data)
    assert sorted(back) == sorted(arrays)
    for k, a in arrays.items():
        assert back[k].dtype == np.asarray(a).dtype and np.array_equal(back[k], a), k
    plain = io.BytesIO()
    np.savez(plain, **arrays)
    assert len(data) < len(plain.getvalue()) / 3
    time.sleep(2.1)  # zip time stamps have a 2-second resolution
    assert pack(arrays) == data
    old = unpack(plain.getvalue())
    assert all(np.array_equal(old[k], a) for k, a in arrays.items())


@pytest.mark.parametrize("bad", [np.nan, -np.inf, 0.0, -1.0])
def test_log_histogram_refuses_values_it_cannot_hold(bad):
    with pytest.raises(SfuqError, match="not positive"):
        LogHistogram.from_values([1.0, bad], [0, 0], 1, 0.01)


def test_integer_histogram_quantiles_are_exact():
    rng = np.random.default_rng(2)
    counts = rng.integers(0, 6, size=(5, 12))
    counts[3] = 0
    probs = [0.0, 0.1, 0.5, 0.9, 1.0]
    est = int_histogram_quantile(counts, probs)
    for gi in range(5):
        data = np.repeat(np.arange(12), counts[gi])
        if data.size:
            assert np.array_equal(est[gi], np.quantile(data, probs))
        else:
            assert np.isnan(est[gi]).all()


# --- quantile intervals ------------------------------------------------------------------------


def test_order_statistic_interval_covers_at_its_level():
    """Coverage of the distribution-free interval of the 5% and 50% quantiles of a uniform
    sample, against its conf_level, with a tolerance of four binomial standard errors."""
    rng = np.random.default_rng(3)
    n, reps, conf = 401, 2000, 0.9
    for p in (0.05, 0.5):
        lo, hi = intervals.order_statistic_interval(n, p, conf)
        x = np.sort(rng.random((reps, n)), axis=1)
        upper = x[:, hi - 1] if hi <= n else np.full(reps, np.inf)
        covered = np.mean((x[:, lo - 1] <= p) & (p <= upper))
        se = math.sqrt(conf * (1 - conf) / reps)
        assert covered >= conf - 4 * se


def test_large_samples_use_order_statistic_intervals():
    n = spread.BOOTSTRAP_LIMIT + 1
    rng = np.random.default_rng(4)
    t = pd.DataFrame({"surface_pressure": 1.0, "ceiling": rng.normal(10, 1, n)})
    s = spread.ceiling_spread(t, n_boot=10, rng=0)
    assert "order-statistic" in s.attrs["interval"]
    x = np.sort(t["ceiling"].to_numpy())
    lo, hi = intervals.order_statistic_interval(n, 0.5, 0.95)
    assert s["q50_low"].iloc[0] == x[lo - 1] and s["q50_high"].iloc[0] == x[hi - 1]
    small = spread.ceiling_spread(t.iloc[:1000], n_boot=10, rng=0)
    assert "bootstrap" in small.attrs["interval"]


def test_spread_from_histogram_matches_exact_spread_within_alpha():
    rng = np.random.default_rng(5)
    n = 3000
    c = rng.normal(10, 1.5, 2 * n)
    c[::37] = np.inf
    p = np.repeat([1.0, 10.0], n)
    codes = np.where(np.isinf(c), 0, rng.integers(1, 4, 2 * n)).astype(np.int8)
    table = pd.DataFrame({"surface_pressure": p, "ceiling": c,
                          "ceiling_binding": pd.Categorical.from_codes(
                              codes, categories=["none", "engines", "launch_mass", "staging"])})
    analysis = for_run("ceiling")[0]
    info = {"pressures": [1.0, 10.0], "samples": 10**9}  # above the exact limit: sketch only
    cols = {"ceilings": {k: (table[k].array if k == "ceiling_binding" else table[k].to_numpy())
                         for k in table.columns}}
    state = analysis.merge(iter([analysis.reduce(cols, info)]), info)
    assert "values" not in state
    sk = analysis.spread_table(state, {"n_boot": 10, "conf_level": 0.95}, rng=0)
    ex = spread.ceiling_spread(table, n_boot=10, rng=0, lower_bound=0.0)
    alpha = 1e-4
    for q in ("q05", "q25", "q50", "q75", "q95"):
        assert np.all(np.abs(sk[q] - ex[q]) <= alpha * ex[q] * (1 + 1e-12))
    for col in ("n", "n_censored", "censored_share", "p_below_10", "p_below_11.5",
                "share_engines", "share_none", "n_censored_below"):
        assert np.array_equal(sk[col].to_numpy(), ex[col].to_numpy()), col
    np.testing.assert_allclose(sk["mean_uncensored"], ex["mean_uncensored"], rtol=1e-12)
    np.testing.assert_allclose(sk["std_uncensored"], ex["std_uncensored"], rtol=1e-9)


# --- SALib's numbers, bounded memory -----------------------------------------------------------


@pytest.mark.parametrize("d,second,groups", [(3, False, None), (6, True, None), (2, True, None),
                                             (4, False, ["a", "a", "b", "c"])])
def test_bounded_bootstrap_gives_salib_numbers(d, second, groups, monkeypatch):
    from SALib.analyze import sobol as salib
    from SALib.sample import sobol as salib_sample

    import sfuq.stats.sobol as sens

    problem = {"names": [f"x{i}" for i in range(d)], "num_vars": d, "bounds": [[0, 1]] * d}
    if groups:
        problem["groups"] = groups
    x = salib_sample.sample(problem, 64, calc_second_order=second, seed=3)
    y = x[:, 0] + 2 * x[:, 1] ** 2 + np.sin(6 * x[:, -1]) * x[:, 0]
    prob = {k: v for k, v in problem.items() if k != "bounds"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = salib.analyze(prob, y, calc_second_order=second, num_resamples=50, seed=11)
    ours = sens.salib_sobol_analyze(prob, y, calc_second_order=second, num_resamples=50,
                                    conf_level=0.95, seed=11)
    keys = ["S1", "S1_conf", "ST", "ST_conf"] + (["S2", "S2_conf"] if second else [])
    for k in keys:  # one batch: bit for bit
        assert np.array_equal(np.asarray(ref[k]), ours[k], equal_nan=True), k
    # the indices drawn 7 rows at a time (into 32-bit integers) are SALib's draw
    monkeypatch.setattr(sens, "INDEX_BLOCK", 7 * 50)
    blocks = sens.salib_sobol_analyze(prob, y, calc_second_order=second, num_resamples=50,
                                      conf_level=0.95, seed=11)
    for k in keys:
        assert np.array_equal(np.asarray(ref[k]), blocks[k], equal_nan=True), k
    monkeypatch.undo()
    monkeypatch.setattr(sens, "BATCH_ELEMENTS", 64 * 16)  # batches of 16 resamples
    batched = sens.salib_sobol_analyze(prob, y, calc_second_order=second, num_resamples=50,
                                       conf_level=0.95, seed=11)
    for k in keys:
        np.testing.assert_allclose(batched[k], np.asarray(ref[k]), rtol=1e-12, atol=1e-15)


# --- reductions of a real study against the stored points --------------------------------------


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "out"
    study = load_study(SMOKE).with_samples(32)
    run_study(study, out, quiet=True)
    return out


@pytest.fixture(scope="module")
def smoke_report(smoke, tmp_path_factory, checked_report):
    """The smoke study's report with its figures (n_boot 50), built once on a copy of the
    module's run (a report writes into the results directory), every figure drawn in this
    process and checked for text cut by its edges: (results directory, build_report's
    result, names of the figures drawn, figures cut)."""
    full = tmp_path_factory.mktemp("smoke_report") / "full"
    shutil.copytree(smoke, full)
    result, drawn, cut = checked_report(full, save=True, n_boot=50)
    return full, result, drawn, cut


@pytest.fixture(scope="module")
def smoke_tables(smoke, tmp_path_factory):
    """The smoke study's report without figures, by one process (n_jobs 1), built once:
    (build_report's result, its directory)."""
    out = tmp_path_factory.mktemp("smoke_tables") / "one"
    return build_report(smoke, out, figures=False, n_jobs=1), out


def _parts(out, analysis):
    return [unprefixed(analysis.name, a) for a in iter_reductions(out, analysis.run)]


def test_every_run_stores_its_reductions(smoke):
    m = json.loads((smoke / "manifest.json").read_text())
    for run, rec in m["runs"].items():
        assert rec["reductions"] == {a.name: a.version for a in for_run(run)}
        merged = rec.get("merged_reductions")
        if merged is not None:  # the map's, kept merged: one file holds every chunk's
            assert all(a.combines for a in for_run(run))
            assert merged["chunks"] == rec["n_chunks"] and merged["file"].endswith(
                ".reductions.npz")
            assert all("reductions" not in c["files"] for c in rec["chunks"].values())
            continue
        for c in rec["chunks"].values():
            assert c["files"]["reductions"]["file"].endswith(".reductions.npz")
    assert {a.run for a in ANALYSES} >= set(m["runs"])


def test_spread_reduction_is_the_exact_spread(smoke):
    a = for_run("ceiling")[0]
    info = json.loads((smoke / "manifest.json").read_text())["runs"]["ceiling"]
    parts = _parts(smoke, a)
    opts = {"n_boot": 50, "conf_level": 0.95}
    got = a.spread_table(a.merge(iter(parts), info), opts, rng=3)
    lower = info["ceiling_search"]["mass_range"][0]
    exact = spread.ceiling_spread(load_run(smoke, "ceiling", "ceilings"), n_boot=50, rng=3,
                                  lower_bound=lower)
    pd.testing.assert_frame_equal(got, exact)
    shuffled = a.spread_table(a.merge(iter(parts[::-1]), info), opts, rng=3)
    pd.testing.assert_frame_equal(shuffled, exact)


def test_map_reduction_against_the_points(smoke):
    a = for_run("map")[0]
    info = json.loads((smoke / "manifest.json").read_text())["runs"]["map"]
    parts = _parts(smoke, a)
    got = a.map_table(a.merge(iter(parts), info))
    rev = a.map_table(a.merge(iter(parts[::-1]), info))
    pd.testing.assert_frame_equal(got, rev)
    exact = maps.map_table(load_run(smoke, "map", "points"))
    exact_cols = [c for c in exact.columns if c != "median_launch_mass_t"]
    pd.testing.assert_frame_equal(got[exact_cols], exact[exact_cols], check_dtype=False)
    e, g = exact["median_launch_mass_t"].to_numpy(), got["median_launch_mass_t"].to_numpy()
    assert np.array_equal(np.isnan(e), np.isnan(g))
    ok = ~np.isnan(e)
    assert np.all(np.abs(g[ok] - e[ok]) <= 5e-3 * e[ok] * (1 + 1e-12))


def test_sobol_and_sensitivity_map_reductions_against_the_points(smoke):
    from sfuq.analyses.common import sobol_outputs

    a = for_run("sobol")[0]
    info = {}
    got = a.merge(iter(_parts(smoke, a)[::-1]), info)
    exact = sobol_outputs(load_run(smoke, "sobol", "points"),
                          load_run(smoke, "sobol", "ceilings"))
    pd.testing.assert_frame_equal(got, exact, check_names=False)
    s = for_run("sensitivity_map")[0]
    info = json.loads((smoke / "manifest.json").read_text())["runs"]["sensitivity_map"]
    st = s.merge(iter(_parts(smoke, s)[::-1]), info)
    y, m, p = sensitivity_map.map_outputs(load_run(smoke, "sensitivity_map", "points"),
                               column="engine_demand", log10=False)
    assert np.array_equal(st["values"].reshape(y.shape), y, equal_nan=True)


def test_report_from_points_equals_report_from_reductions(smoke, smoke_tables, tmp_path,
                                                          without_reductions):
    """Stored reductions of another version of an analysis are recomputed from the points,
    giving the tables the stored reductions give."""
    a, a_dir = smoke_tables
    other = without_reductions(smoke, tmp_path / "other")
    m = json.loads((other / "manifest.json").read_text())
    assert all(set(rec["reductions"].values()) == {0} for rec in m["runs"].values())
    b = build_report(other, tmp_path / "b", figures=False, n_jobs=2)
    assert not a["failures"] and not b["failures"]
    for f in sorted((a_dir / "tables").glob("*.csv")):
        if f.name == "settings.csv":
            continue
        pd.testing.assert_frame_equal(pd.read_csv(f), pd.read_csv(tmp_path / "b" / "tables" /
                                                                  f.name), obj=f.name)


def test_the_report_does_not_depend_on_its_workers(smoke, smoke_tables, tmp_path):
    """Sections run two at a time with workers and one after the other without: the same
    report, table for table and line for line (the build time aside)."""
    a, one = smoke_tables
    b = build_report(smoke, tmp_path / "two", figures=False, n_jobs=2)
    assert not a["failures"] and not b["failures"]

    def lines(r):
        return [line for line in r["markdown"].read_text().splitlines()
                if not line.startswith("Built ")]

    assert lines(a) == lines(b)
    headings = [line for line in lines(a) if line.startswith("## ")]
    # sections that wait for another's summary entries are there (boundaries after the map,
    # regional sensitivity and Shapley effects after Sobol')
    for h in ("## Envelope boundaries", "## Regional sensitivity", "## Shapley effects"):
        assert any(x.startswith(h) for x in headings), (h, headings)
    names = sorted(f.name for f in (one / "tables").glob("*.csv"))
    assert names == sorted(f.name for f in (tmp_path / "two" / "tables").glob("*.csv"))
    for name in names:
        assert (one / "tables" / name).read_bytes() == \
            (tmp_path / "two" / "tables" / name).read_bytes(), name


def test_no_report_figure_is_cut_by_its_edges(smoke_report):
    """The report's figures are laid out with fixed margins (no layout engine): every label,
    tick label, title, legend and colour bar of every figure of the smoke study's report lies
    inside it."""
    _, result, drawn, cut = smoke_report
    assert not result["failures"] and not cut, cut
    assert {"sobol_indices.png", "map_probability.png", "ceiling_distribution.png",
            "moment_independent.png", "shapley_effects.png", "sensitivity_map_ST.png",
            "regional_ecdf_10.png"} <= set(drawn), drawn


def test_sections_start_after_the_sections_they_read():
    """The report starts its sections costliest first, but never one before a section it
    reads (a thread waiting for a section that has not started could wait for ever)."""
    from types import SimpleNamespace

    from sfuq.analyses import ANALYSES
    from sfuq.report import execution_order

    order = [a.name for a in execution_order(ANALYSES)]
    assert sorted(order) == sorted(a.name for a in ANALYSES)
    for a in ANALYSES:
        for dep in a.after:
            assert order.index(dep) < order.index(a.name), (a.name, dep)
    late = SimpleNamespace(name="late", after=("frontier",), cost_rank=None)
    first = SimpleNamespace(name="sobol", after=("late",), cost_rank=0)
    with pytest.raises(RuntimeError, match="would start before"):
        execution_order([first, late])


def test_reductions_only_report_has_every_table_and_figure(smoke_report, tmp_path):
    text = open(SMOKE).read()
    for section in ("[ceiling]", "[sobol]", "[map]", "[sensitivity_map]", "[shapley]"):
        text = text.replace(section, f"{section}\nkeep_points = false")
    text = text.replace('priors = "../priors/default.toml"',
                        'priors = "' + str((load_study(SMOKE).priors_path)) + '"')
    path = tmp_path / "only.toml"
    path.write_text(text)
    study = load_study(path).with_samples(32)
    run_study(study, tmp_path / "only", quiet=True)
    # a frontier run is small and always keeps its ceilings
    assert not [f for f in (tmp_path / "only").glob("runs/*/chunk-*.parquet")
                if f.parent.name != "frontier"]
    ra = build_report(tmp_path / "only", figures=True, n_jobs=2, n_boot=50)
    # the same study with its points kept: the module's run and its report
    full, rb, _, _ = smoke_report
    assert not ra["failures"] and not rb["failures"]
    names = {p.name for p in (tmp_path / "only" / "figures").glob("*.png")}
    assert names == {p.name for p in (full / "figures").glob("*.png")}
    assert len(names) >= 10
    for f in (full / "tables").glob("*.csv"):
        other = tmp_path / "only" / "tables" / f.name
        assert other.is_file(), f.name
        if f.name != "settings.csv":
            pd.testing.assert_frame_equal(pd.read_csv(f), pd.read_csv(other), obj=f.name)
    md = ra["markdown"].read_text()
    assert "kept only their per-chunk reductions" in md.split("## Summary")[0]


# --- too big to draw ---------------------------------------------------------------------------


def test_a_study_too_big_to_draw_is_refused_before_anything_runs(tmp_path, capsys):
    text = open(SMOKE).read().replace("[map]\nsampler = \"sobol\"\nsamples = 32",
                                      "[map]\nsampler = \"sobol\"\nsamples = 1000000000000")
    assert "1000000000000" in text
    text = text.replace('priors = "../priors/default.toml"',
                        'priors = "' + str(load_study(SMOKE).priors_path) + '"')
    path = tmp_path / "huge.toml"
    path.write_text(text)
    out = tmp_path / "out"
    status = cli_main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert str(path) in err[0] and "map.samples" in err[0] and "TiB" in err[0]
    assert not out.exists()
    status = cli_main(["run", SMOKE, "--out", str(out), "--samples", "10000000000000"])
    assert status == 2 and not out.exists()


# --- error bars that match the sampler: randomized-QMC replicates -----------------------------


def test_replicate_intervals_cover_a_known_mean():
    """Student-t intervals from 8 independently scrambled Sobol' replicates cover the exact
    mean of a smooth function and an exact probability at their level (tolerance: four
    binomial standard errors of the coverage estimate)."""
    from sfuq.sampling import unit_sobol

    reps, r, m, conf = 400, 8, 64, 0.9
    hits = np.zeros(2)
    rng = np.random.default_rng(11)
    for child in rng.spawn(reps):
        parts = [unit_sobol(m, 2, rng=c) for c in child.spawn(r)]
        smooth = [np.mean(np.exp(u[:, 0]) * u[:, 1]) for u in parts]  # exact (e - 1) / 2
        prob = [np.mean(u[:, 0] + u[:, 1] < 0.7) for u in parts]      # exact 0.245
        for k, (est, exact) in enumerate(((smooth, (math.e - 1) / 2), (prob, 0.245))):
            _, lo, hi = intervals.replicate_interval(est, conf)
            hits[k] += lo <= exact <= hi
    coverage = hits / reps
    assert np.all(coverage >= conf - 4 * math.sqrt(conf * (1 - conf) / reps)), coverage


def test_replicated_samples_are_independent_draws_of_the_sampler():
    from sfuq.priors import load_priors
    from sfuq.sampling import sample, sample_replicated, spawn

    priors = load_priors("priors/default.toml")
    x = sample(priors, 64, "sobol", rng=3, replicates=8)
    assert x.shape == (64, priors.dimension)
    children = spawn(3, 8)
    for r in (0, 5):
        assert np.array_equal(x[8 * r:8 * (r + 1)], sample(priors, 8, "sobol", rng=children[r]))
    assert np.array_equal(sample(priors, 64, "sobol", rng=3, replicates=1),
                          sample(priors, 64, "sobol", rng=3))
    with pytest.raises(SfuqError, match="8 equal replicates"):
        sample_replicated(priors, 60, "sobol", 3, 8)


def test_qmc_runs_report_replicate_errors(tmp_path):
    text = open(SMOKE).read().replace('priors = "../priors/default.toml"',
                                      f'priors = "{load_study(SMOKE).priors_path}"')
    path = tmp_path / "rq.toml"
    path.write_text(text)
    study = load_study(path).with_samples(64)
    assert study.ceiling.n_replicates == 8 and study.map.n_replicates == 8
    out = tmp_path / "out"
    run_study(study, out, quiet=True)
    info = json.loads((out / "manifest.json").read_text())["runs"]["map"]
    assert info["replicates"] == 8 and not info["iid"]
    a = for_run("map")[0]
    t = a.map_table(a.merge(iter(_parts(out, a)), info))
    pts = load_run(out, "map", "points")
    pts["replicate"] = pts["sample"] // 8
    per = pts.groupby(["surface_pressure", "planet_mass", "replicate"])["spacefaring"].mean()
    se = per.groupby(level=[0, 1]).std(ddof=1) / math.sqrt(8)
    np.testing.assert_allclose(t["probability_se"].to_numpy(), se.to_numpy(), rtol=1e-12)
    s = for_run("ceiling")[0]
    cinfo = json.loads((out / "manifest.json").read_text())["runs"]["ceiling"]
    state = s.merge(iter(_parts(out, s)), cinfo)
    tab = s.spread_table(state, {"n_boot": 10, "conf_level": 0.95}, rng=0)
    assert "randomized QMC" in tab.attrs["interval"]
    c = load_run(out, "ceiling", "ceilings")
    c1 = c[c["surface_pressure"] == 1.0]
    p_r = (c1["ceiling"] < 10.0).groupby(c1["sample"] // 8).mean()
    row = tab[tab["surface_pressure"] == 1.0].iloc[0]
    assert row["p_below_10_se"] == pytest.approx(p_r.std(ddof=1) / math.sqrt(8), rel=1e-12)
    # the same errors from the sketch alone (the path of runs too large to keep exactly)
    sketch = dict(state)
    for key in ("values", "groups", "binding_codes", "replicate"):
        sketch.pop(key)
    st = s.spread_table(sketch, {"n_boot": 10, "conf_level": 0.95}, rng=0)
    assert st["p_below_10_se"].to_numpy() == pytest.approx(tab["p_below_10_se"].to_numpy())
    np.testing.assert_allclose(st["q50_se"], tab["q50_se"], rtol=0.05, atol=2e-3)
    md = build_report(out, figures=False, n_jobs=1)["markdown"].read_text()
    assert "independent replicates" in md


def test_replicates_must_divide_the_samples(tmp_path):
    text = open(SMOKE).read().replace('priors = "../priors/default.toml"',
                                      f'priors = "{load_study(SMOKE).priors_path}"')
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("[map]\n", "[map]\nreplicates = 5\n"))
    with pytest.raises(SfuqError, match=r"map\.replicates.*32 samples cannot be split into 5"):
        load_study(path)


def test_a_ceiling_run_too_large_to_keep_exactly_is_reported_from_its_sketch(tmp_path,
                                                                             monkeypatch):
    """Above the exact limit the spread, its intervals and its figures come from the
    histograms; the quantiles stay within the sketch's relative accuracy of the exact ones."""
    import sfuq.analyses.common as acommon
    import sfuq.analyses.spread as aspread

    monkeypatch.setattr(acommon, "EXACT_LIMIT", 10)
    text = open(SMOKE).read().replace('priors = "../priors/default.toml"',
                                      f'priors = "{load_study(SMOKE).priors_path}"')
    path = tmp_path / "sk.toml"
    path.write_text(text)
    out = tmp_path / "out"
    run_study(load_study(path).with_samples(64), out, quiet=True, n_jobs=1)
    rep = build_report(out, figures=True, n_jobs=1, n_boot=20)
    assert not rep["failures"]
    assert {"ceiling_distribution.png", "ceiling_ecdf.png"} <= {
        p.name for p in (out / "figures").glob("*.png")}
    got = pd.read_csv(out / "tables" / "ceiling_spread.csv")
    exact = spread.ceiling_spread(load_run(out, "ceiling", "ceilings"), n_boot=20, rng=0)
    for q in ("q05", "q50", "q95"):
        fin = np.isfinite(exact[q])
        assert np.all(np.abs(got[q][fin] - exact[q][fin]) <= aspread.ALPHA * exact[q][fin]
                      * (1 + 1e-12))
    assert "log-bucket histogram" in rep["markdown"].read_text()


def test_ceilings_at_the_lower_search_bound_are_counted_as_censored_below():
    t = pd.DataFrame({"surface_pressure": 1.0, "ceiling": [0.1, 0.1, 5.0, 7.0, np.inf]})
    s = spread.ceiling_spread(t, n_boot=10, rng=0, lower_bound=0.1)
    assert s["n_censored_below"].iloc[0] == 2 and s["censored_below_share"].iloc[0] == 0.4
    assert s["n_censored"].iloc[0] == 1


def _design_columns(rng, rows, points):
    """A design chunk's points and ceilings as the engine hands them to a reduction: every
    row solved at ``points`` (planet mass [Earth masses], pressure [bar]), engine counts
    missing (pandas' NA) where no vehicle exists, rows shuffled."""
    n = rows.size * len(points)
    order = rng.permutation(n)
    sample = np.repeat(rows, len(points))[order]
    mass = np.tile([m for m, _ in points], rows.size)[order]
    pressure = np.tile([p for _, p in points], rows.size)[order]
    launch = rng.lognormal(12.0, 2.0, n)
    launch[rng.random(n) < 0.1] = np.inf  # no vehicle
    launch[:3] = 0.0  # log10 gives -inf
    missing = ~np.isfinite(launch)
    engines = pd.arrays.IntegerArray(rng.integers(1, 50, n).astype(np.int32), missing)
    k = rows.size
    cei = {"sample": rows[::-1].copy(), "surface_pressure": np.ones(k),
           "ceiling": rng.uniform(1.0, 20.0, k), "floor": rng.uniform(0.0, 0.5, k)}
    return {"points": {"sample": sample, "planet_mass": mass, "surface_pressure": pressure,
                       "launch_mass": launch, "engines": engines,
                       "engine_demand": rng.uniform(0.0, 100.0, n)},
            "ceilings": cei}


def test_design_outputs_from_columns_equal_the_table_path():
    """reduce_outputs reads a chunk's columns without building tables: the same samples,
    values (NaN, +-inf, a missing engine count as +inf), names, skipped outputs and errors as
    sobol_outputs on the same rows as DataFrames."""
    from sfuq.analyses.common import reduce_outputs, sobol_outputs
    from sfuq.outputs import OutputSpec

    rng = np.random.default_rng(5)
    cols = _design_columns(rng, np.arange(40, 140), [(1.0, 1.0), (10.0, 1.0), (0.5, 10.0)])
    specs = [OutputSpec("ceiling_1bar", "ceilings", "ceiling", 1.0),
             OutputSpec("log10_m0", "points", "launch_mass", 1.0, 1.0, True),
             OutputSpec("engines_10", "points", "engines", 1.0, 10.0),
             OutputSpec("demand_half_10bar", "points", "engine_demand", 10.0, 0.5),
             OutputSpec("absent_point", "points", "launch_mass", 3.0, 4.0)]
    frames = {t: pd.DataFrame(c) for t, c in cols.items()}
    for skip, use in ((True, specs), (False, specs[:4])):
        got = reduce_outputs(cols, use, skip_missing=skip)
        want = sobol_outputs(frames["points"], frames["ceilings"], outputs=use,
                             skip_missing=skip)
        assert np.array_equal(got["sample"], want.index.to_numpy(np.int64))
        assert got["values"].shape == want.shape == (100, 4)
        assert np.array_equal(got["values"], want.to_numpy(float), equal_nan=True)
        assert pack(got) == pack({  # the same stored bytes
            "sample": want.index.to_numpy(np.int64), "values": want.to_numpy(float),
            "names": np.array(list(want.columns), dtype=str),
            "skipped_names": np.array(list(want.attrs["skipped"]), dtype=str),
            "skipped_why": np.array(list(want.attrs["skipped"].values()), dtype=str)})
        assert list(got["names"]) == list(want.columns)
        assert dict(zip(got["skipped_names"], got["skipped_why"], strict=True)) == \
            want.attrs["skipped"]
    v = got["values"]
    assert np.isinf(v[:, 2]).any() and np.isneginf(v[:, 1]).any()  # the cases are exercised
    with pytest.raises(SfuqError) as a:
        reduce_outputs(cols, specs, skip_missing=False)
    with pytest.raises(SfuqError) as b:
        sobol_outputs(frames["points"], frames["ceilings"], outputs=specs)
    assert str(a.value) == str(b.value) and "no rows" in str(a.value)
    twice = {t: {k: np.concatenate([np.asarray(v), np.asarray(v)[:2]]) for k, v in c.items()}
             for t, c in cols.items()}
    with pytest.raises(SfuqError) as a:
        reduce_outputs(twice, specs[:1], skip_missing=False)
    with pytest.raises(SfuqError) as b:
        sobol_outputs(None, pd.DataFrame(twice["ceilings"]), outputs=specs[:1])
    assert str(a.value) == str(b.value) and "more than once" in str(a.value)
    with pytest.raises(SfuqError, match="the ceilings table is needed"):
        reduce_outputs({"points": cols["points"]}, specs[:1], skip_missing=False)


def test_sensitivity_map_reduction_does_not_depend_on_the_row_order():
    """The engine's rows (samples increasing) and the same rows shuffled reduce alike; a
    (design row, cell) given twice is refused either way."""
    a = for_run("sensitivity_map")[0]
    info = {"planet_mass": [1.0, 10.0], "surface_pressure": [1.0], "output": "launch_mass"}
    rng = np.random.default_rng(9)
    cols = _design_columns(rng, np.arange(7, 30), [(1.0, 1.0), (10.0, 1.0)])["points"]
    order = np.lexsort((cols["planet_mass"], cols["sample"]))
    ordered = {k: np.asarray(v)[order] for k, v in cols.items()}
    got, want = a.reduce({"points": ordered}, info), a.reduce({"points": cols}, info)
    assert np.array_equal(got["sample"], np.arange(7, 30))
    for k in want:
        assert np.array_equal(got[k], want[k], equal_nan=True), k
    for c in (ordered, cols):
        twice = {k: np.concatenate([np.asarray(v), np.asarray(v)[-1:]]) for k, v in c.items()}
        with pytest.raises(SfuqError, match="appears twice"):
            a.reduce({"points": twice}, info)
