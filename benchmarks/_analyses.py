"""Benchmarks of the analyses at the engine's scale: ``sfuq report`` against ``sfuq run`` on the
same study, the report's peak memory on very large studies, the flagship's tables against the
exact (whole-table) computation, and the quantile sketch against library sketches.

Each figure is a ratio or a bound measured in the same run (never a timed test).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import ROOT, Figure, write_study

HERE = Path(__file__).resolve().parent
GIB = 2**30


BASELINE_ENV = "SFUQ_BENCH_BASELINE"
"""Environment variable naming the ``src`` directory of the sfuq to compare with (e.g. a
checkout of the previous commit): the side-by-side figures run it in the same fresh processes,
interleaved with this tree's; unset, they measure this tree only."""


def baseline_src() -> Path | None:
    """The baseline's ``src`` directory (:data:`BASELINE_ENV`), or None."""
    import os

    v = os.environ.get(BASELINE_ENV)
    return Path(v) if v else None


def _child(script: str, *args: str, src: Path | None = None) -> dict[str, Any]:
    """Run a child script in a fresh process; ``src``: import sfuq from there instead."""
    import os

    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, str(HERE / script), *args], capture_output=True,
                         text=True, check=False, cwd=HERE, env=env)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"{script} failed ({res.returncode}):\n{res.stderr[-3000:]}")
    rec = json.loads(res.stdout.strip().splitlines()[-1])
    rec["wall_s"] = wall
    return rec


def _tree_bound(rec: dict[str, Any]) -> float:
    """Upper bound of the process tree's peak [bytes]: every process at its own peak at once."""
    return rec["hwm_self_bytes"] + sum(rec.get("hwm_workers_bytes", []))


def _run_and_report(study: Path, out: Path, n_jobs: int, src: Path | None = None
                    ) -> tuple[dict, dict]:
    run = _child("_study_child.py", str(study), str(out), "--n-jobs", str(n_jobs), src=src)
    rep = _child("_report_child.py", str(out), "--n-jobs", str(n_jobs), src=src)
    if rep["failures"]:
        raise RuntimeError(f"report of {study} failed: {rep['failures']}")
    return run, rep


def bench_report_flagship(cfg: dict, jobs: int) -> tuple[list[Figure], dict]:
    """studies/default.toml: sfuq run, then sfuq report, each in a fresh process."""
    study = ROOT / "studies" / "default.toml"
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        out = Path(d) / "default"
        if cfg["quick"]:
            from sfuq.study import load_study  # noqa: F401  (quick: a smaller copy)

            text = study.read_text().replace("samples = 32768", "samples = 2048") \
                .replace("samples = 16384", "samples = 1024").replace("samples = 2048\n"
                                                                    "planet_mass", "samples = "
                                                                    "256\nplanet_mass")
            text = text.replace('priors = "../priors/default.toml"',
                                f'priors = "{ROOT / "priors" / "default.toml"}"')
            study = Path(d) / "default.toml"
            study.write_text(text)
        run, rep = _run_and_report(study, out, jobs)
        tables = _flagship_tables_against_exact(out) if not cfg["quick"] else {}
    ratio = rep["wall_s"] / run["wall_s"]
    figs = [
        Figure("flagship: sfuq report / sfuq run (fresh processes, same machine, same run)",
               ratio, "x", 1.0, better="lower", applies=not cfg["quick"],
               note=f"report {rep['wall_s']:.2f} s, run {run['wall_s']:.2f} s"),
        Figure("flagship: report peak RSS (all processes)", _tree_bound(rep) / GIB, "GiB",
               2.0, better="lower"),
    ]
    if tables:
        figs.append(Figure("flagship: largest relative error of a sketched median launch mass "
                           "(bound 0.005)", tables["median_launch_mass_rel_err"], "-", 0.005,
                           better="lower", note="against the exact per-cell median"))
        figs.append(Figure("flagship: tables other than the sketched medians that differ "
                           "from the exact computation", tables["differing"], "tables", 0.5,
                           better="lower", note=", ".join(tables["differing_names"]) or
                           "none"))
    return figs, {"run": run, "report": rep, "tables": tables}


def _flagship_tables_against_exact(out: Path) -> dict[str, Any]:
    """The report's tables against the same analyses on the whole stored tables (the report's
    method before reductions): exact equality except the sketched medians."""
    import pandas as pd

    from sfuq.analyses import maps, spread
    from sfuq.results import load_run

    t = out / "tables"
    differing = []
    exact_map = maps.map_table(load_run(out, "map", "points"))
    got = pd.read_csv(t / "map_cells.csv")
    e = exact_map["median_launch_mass_t"].to_numpy()
    g = got["median_launch_mass_t"].to_numpy()
    ok = np.isfinite(e)
    rel = float(np.max(np.abs(g[ok] - e[ok]) / e[ok])) if ok.any() else 0.0
    # the estimates; the error columns of a run with QMC replicates come from the replicates
    # (not the iid formulas of the whole-table functions)
    cols = [c for c in exact_map.columns if c not in ("median_launch_mass_t", "probability_se")]
    a = exact_map[cols].reset_index(drop=True)
    b = got[cols]
    if not np.allclose(a.to_numpy(float), b.to_numpy(float), rtol=1e-12, equal_nan=True):
        differing.append("map_cells (exact columns)")
    s = spread.ceiling_spread(load_run(out, "ceiling", "ceilings"), n_boot=1000,
                              rng=np.random.default_rng(20261214).spawn(1)[0])
    gs = pd.read_csv(t / "ceiling_spread.csv")
    num = [c for c in s.columns if c in gs.columns and not c.endswith(("_low", "_high", "_se"))]
    if not np.allclose(s[num].to_numpy(float), gs[num].to_numpy(float), rtol=1e-12,
                       equal_nan=True):
        differing.append("ceiling_spread")
    return {"median_launch_mass_rel_err": rel, "differing": len(differing),
            "differing_names": differing}


def bench_report_big_map(cfg: dict, jobs: int) -> tuple[list[Figure], dict]:
    """A 100 x 40 x 8192 map (32.8 M evaluations, points kept): report against run."""
    s = 256 if cfg["quick"] else 8192
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        # the map as first measured: points only (crossings = false), so that the run
        # and the report do the same work as when the target was set
        path = write_study(tmp, "bigmap", {"map": {
            "sampler": "sobol", "samples": s, "crossings": False,
            "planet_mass": {"start": 0.1, "stop": 20.0, "num": 100, "spacing": "log"},
            "surface_pressure": {"start": 0.1, "stop": 10.0, "num": 40, "spacing": "log"}}},
            n_jobs=jobs)
        run, rep = _run_and_report(path, tmp / "out", jobs)
    evals = s * 4000
    return [
        Figure(f"{evals:,}-evaluation map: sfuq report / sfuq run", rep["wall_s"] / run["wall_s"],
               "x", 1.0, better="lower", applies=not cfg["quick"],
               note=f"report {rep['wall_s']:.2f} s, run {run['wall_s']:.2f} s"),
        Figure(f"{evals:,}-evaluation map: report peak RSS (all processes)",
               _tree_bound(rep) / GIB, "GiB", 2.0, better="lower"),
    ], {"run": run, "report": rep, "evaluations": evals}


def bench_report_memory(cfg: dict, jobs: int) -> tuple[list[Figure], dict]:
    """Report peak RSS on a >= 10^8-evaluation map (reductions only), a Sobol' study at
    N = 2^18 with the eight default parameters, and a 12 x 5 sensitivity map at N = 2^13."""
    q = cfg["quick"]
    cases = {
        "map": ({"map": {"sampler": "mc", "samples": 200 if q else 10_000,
                         "keep_points": False, "crossings": False,
                         "planet_mass": {"start": 0.1, "stop": 20.0, "num": 200,
                                         "spacing": "log"},
                         "surface_pressure": {"start": 0.1, "stop": 10.0, "num": 50,
                                              "spacing": "log"}}},
                (200 if q else 10_000) * 200 * 50),
        "sobol": ({"sobol": {"samples": 2**10 if q else 2**18, "second_order": False,
                             "ceiling_pressures": [], "keep_points": False,
                             "points": [[1.0, 1.0], [4.0, 1.0], [10.0, 1.0], [0.5, 10.0]]}},
                  (2**10 if q else 2**18) * 10 * 4),
        "sensitivity_map": ({"sensitivity_map": {
            "samples": 2**8 if q else 2**13, "keep_points": False,
            "planet_mass": {"start": 0.1, "stop": 20.0, "num": 12, "spacing": "log"},
            "surface_pressure": {"start": 0.1, "stop": 10.0, "num": 5, "spacing": "log"}}},
            (2**8 if q else 2**13) * 10 * 60),
    }
    figs, detail = [], {}
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        for name, (runs, evals) in cases.items():
            path = write_study(tmp, f"mem_{name}", runs, n_jobs=jobs)
            out = tmp / f"out_{name}"
            run, rep = _run_and_report(path, out, jobs)
            disk = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
            shutil.rmtree(out)
            detail[name] = {"run": run, "report": rep, "evaluations": evals, "disk_bytes": disk}
            figs.append(Figure(f"report peak RSS, {name} of {evals:,} evaluations",
                               _tree_bound(rep) / GIB, "GiB", 2.0, better="lower",
                               applies=not q,
                               note=f"run {run['wall_s']:.1f} s, report {rep['wall_s']:.1f} "
                                    f"s, {disk / 2**20:.0f} MiB on disk"))
            if name == "map":
                figs.append(Figure(f"map of {evals:,} evaluations: sfuq report / sfuq run",
                                   rep["wall_s"] / run["wall_s"], "x", 1.0, better="lower",
                                   applies=not q))
    return figs, detail


def _reduction_bytes(out: Path) -> int:
    """Bytes of every reduction file of a results directory (per chunk or merged)."""
    return sum(f.stat().st_size for f in (out / "runs").rglob("*.reductions.npz"))


def bench_reductions(cfg: dict, jobs: int) -> tuple[list[Figure], dict]:
    """A 100 x 100-cell map of 8192 samples (8.2 x 10^7 evaluations, ``keep_points = false``,
    ``crossings = false``): the bytes of reductions it stores and its report against its run,
    with the baseline (:data:`BASELINE_ENV`) run the same way, interleaved (run, baseline run,
    report, baseline report)."""
    q = cfg["quick"]
    samples = 512 if q else 8192
    evals = samples * 10_000
    base = baseline_src()
    sides = {"this": None, **({"baseline": base} if base else {})}
    detail: dict[str, Any] = {"evaluations": evals, "baseline_src": str(base) if base else None}
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        path = write_study(tmp, "cells", {"map": {
            "sampler": "sobol", "samples": samples, "keep_points": False, "crossings": False,
            "planet_mass": {"start": 0.1, "stop": 20.0, "num": 100, "spacing": "log"},
            "surface_pressure": {"start": 0.1, "stop": 10.0, "num": 100, "spacing": "log"}}},
            n_jobs=jobs)
        for side, src in sides.items():
            out = tmp / side
            detail[side] = {"run": _child("_study_child.py", str(path), str(out), "--n-jobs",
                                          str(jobs), src=src)}
            detail[side]["reduction_bytes"] = _reduction_bytes(out)
        for side, src in sides.items():
            out = tmp / side
            rep = _child("_report_child.py", str(out), "--n-jobs", str(jobs), src=src)
            if rep["failures"]:
                raise RuntimeError(f"report of the {side} map failed: {rep['failures']}")
            detail[side]["report"] = rep
            shutil.rmtree(out)
    this = detail["this"]
    mib = this["reduction_bytes"] / 2**20
    ratio = this["report"]["wall_s"] / this["run"]["wall_s"]
    old = detail.get("baseline")
    figs = [
        Figure(f"{evals:,}-evaluation map of 10^4 cells: reductions stored", mib, "MiB", 64.0,
               better="lower", note=(f"baseline {old['reduction_bytes'] / 2**20:,.0f} MiB"
                                     if old else "no baseline (SFUQ_BENCH_BASELINE unset)")),
        Figure(f"{evals:,}-evaluation map of 10^4 cells: sfuq report / sfuq run", ratio, "x",
               1.0, better="lower", applies=not q,
               note=f"report {this['report']['wall_s']:.1f} s, run {this['run']['wall_s']:.1f} s"
                    + (f"; baseline report {old['report']['wall_s']:.1f} s, run "
                       f"{old['run']['wall_s']:.1f} s" if old else "")),
    ]
    if old:
        figs.append(Figure("map of 10^4 cells: reductions stored / baseline's",
                           this["reduction_bytes"] / max(old["reduction_bytes"], 1), "x",
                           better="lower"))
        figs.append(Figure("map of 10^4 cells: run + report wall / baseline's",
                           (this["run"]["wall_s"] + this["report"]["wall_s"])
                           / (old["run"]["wall_s"] + old["report"]["wall_s"]), "x",
                           better="lower"))
    return figs, detail


def bench_flagship_vs_baseline(cfg: dict, jobs: int) -> tuple[list[Figure], dict]:
    """studies/default.toml run and reported by this tree and by the baseline
    (:data:`BASELINE_ENV`), each in fresh processes, interleaved (this run, baseline run, this
    report, baseline report), ``repeats`` rounds; medians of the wall times. The baseline runs
    the study on loky where it names the threads backend, which the baseline does not have."""
    base = baseline_src()
    study = ROOT / "studies" / "default.toml"
    rounds = 1 if cfg["quick"] else 2
    sides = {"this": None, **({"baseline": base} if base else {})}
    walls: dict[str, dict[str, list[float]]] = {k: {"run": [], "report": []} for k in sides}
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        if cfg["quick"]:  # a smaller copy, as the report benchmark's
            text = study.read_text().replace("samples = 32768", "samples = 2048") \
                .replace("samples = 16384", "samples = 1024")
            text = text.replace('priors = "../priors/default.toml"',
                                f'priors = "{ROOT / "priors" / "default.toml"}"')
            study = tmp / "default.toml"
            study.write_text(text)
        # the baseline knows only the loky and dask backends: its copy of the study runs on
        # loky, the baseline's default (the study is otherwise the same file)
        text = study.read_text().replace('priors = "../priors/default.toml"',
                                         f'priors = "{ROOT / "priors" / "default.toml"}"')
        studies = {"this": study, "baseline": tmp / "default-baseline.toml"}
        studies["baseline"].write_text(text.replace('backend = "threads"', 'backend = "loky"'))
        for r in range(rounds):
            for side, src in sides.items():
                out = tmp / f"{side}{r}"
                walls[side]["run"].append(_child("_study_child.py", str(studies[side]),
                                                 str(out), "--n-jobs", str(jobs),
                                                 src=src)["wall_s"])
            for side, src in sides.items():
                out = tmp / f"{side}{r}"
                rep = _child("_report_child.py", str(out), "--n-jobs", str(jobs), src=src)
                if rep["failures"]:
                    raise RuntimeError(f"{side} report failed: {rep['failures']}")
                walls[side]["report"].append(rep["wall_s"])
                shutil.rmtree(out)
    med = {k: {w: float(np.median(v)) for w, v in x.items()} for k, x in walls.items()}
    this = med["this"]
    figs = [Figure("flagship: sfuq run + sfuq report (fresh processes)",
                   this["run"] + this["report"], "s",
                   note=f"run {this['run']:.1f} s, report {this['report']:.1f} s")]
    if "baseline" in med:
        old = med["baseline"]
        figs.append(Figure("flagship: run + report / baseline's (interleaved)",
                           (this["run"] + this["report"]) / (old["run"] + old["report"]), "x",
                           0.4, better="lower", applies=not cfg["quick"],
                           note=f"baseline run {old['run']:.1f} s, report "
                                f"{old['report']:.1f} s"))
    return figs, {"walls_s": walls, "medians_s": med, "baseline_src": str(base) if base
                  else None}


def bench_report_sections(cfg: dict) -> tuple[list[Figure], dict]:
    """Where the flagship report's analyses spend their CPU time: ``_sections_child.py`` (one
    process, no figures) on one run of studies/default.toml (smaller with --quick), this tree
    and the baseline (:data:`BASELINE_ENV`) in turn on the same results, ``repeats`` rounds
    (1 with --quick, else 3); medians of the CPU seconds. The baseline reads this tree's
    results (a tree of the same results format: the previous commit, not bc7c1be). Without a
    baseline, this tree's seconds only."""
    base = baseline_src()
    study = ROOT / "studies" / "default.toml"
    rounds = 1 if cfg["quick"] else 3
    sides = {"this": None, **({"baseline": base} if base else {})}
    recs: dict[str, list[dict]] = {k: [] for k in sides}
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        text = study.read_text().replace('priors = "../priors/default.toml"',
                                         f'priors = "{ROOT / "priors" / "default.toml"}"')
        if cfg["quick"]:
            text = text.replace("samples = 32768", "samples = 2048") \
                .replace("samples = 16384", "samples = 1024")
        study = tmp / "default.toml"
        study.write_text(text)
        out = tmp / "default"
        _child("_study_child.py", str(study), str(out), "--n-jobs", "2")
        for r in range(rounds):
            for side, src in sides.items():
                rec = _child("_sections_child.py", str(out), str(tmp / f"{side}{r}"), src=src)
                if rec["failures"]:
                    raise RuntimeError(f"{side} report failed: {rec['failures']}")
                recs[side].append(rec)

    def med(side: str) -> dict[str, float]:
        rs = recs[side]
        keys = {k for r in rs for k in r["sections_cpu_s"]}
        out = {k: float(np.median([r["sections_cpu_s"].get(k, 0.0) for r in rs])) for k in keys}
        out["import"] = float(np.median([r["import_cpu_s"] for r in rs]))
        out["build"] = float(np.median([r["build_cpu_s"] for r in rs]))
        for kind in ("rsa", "pawn", "delta"):
            out[f"salib {kind}"] = float(np.median([r["salib_tasks"].get(kind, {}).get(
                "cpu_s", 0.0) for r in rs]))
        return out

    this = med("this")
    top = sorted((k for k in this if k.endswith(".section")), key=lambda k: -this[k])[:4]
    figs = [Figure("report analyses: CPU of one process, imports + build (no figures)",
                   this["import"] + this["build"], "s",
                   note=", ".join(f"{k.removesuffix('.section')} {this[k]:.2f}" for k in top)
                   + f"; delta {this['salib delta']:.2f}, rsa {this['salib rsa']:.2f}, "
                   f"pawn {this['salib pawn']:.2f}")]
    if "baseline" in recs:
        old = med("baseline")
        figs.append(Figure("report analyses: CPU / baseline's (same results, interleaved)",
                           (this["import"] + this["build"]) / (old["import"] + old["build"]),
                           "x", better="lower",
                           note=f"baseline {old['import'] + old['build']:.2f} s"))
    return figs, {"medians_cpu_s": {k: med(k) for k in recs}, "runs": recs,
                  "baseline_src": str(base) if base else None}


def bench_sketch(cfg: dict) -> tuple[list[Figure], dict]:
    """sfuq.stats.sketch.LogHistogram against Apache DataSketches' KLL and the ddsketch package on
    10^6 log-normal values: update time, relative error of the 5/50/95% quantiles, and
    whether building the same sketch twice (from the same 16 parts) gives the same answer."""
    from sfuq.stats.sketch import LogHistogram

    n = 10**5 if cfg["quick"] else 10**6
    rng = np.random.default_rng(0)
    x = np.exp(rng.normal(10.0, 1.5, n))
    probs = [0.05, 0.5, 0.95]
    exact = np.quantile(x, probs)
    parts = np.array_split(x, 16)
    out: dict[str, Any] = {"n": n}

    def ours():
        h = LogHistogram.empty(1, 0.005)
        for p in parts:
            h = h.merge(LogHistogram.from_values(p, np.zeros(p.size, int), 1, 0.005))
        return h.quantile(probs)[0]

    t0 = time.perf_counter()
    q1 = ours()
    out["log_histogram"] = {"seconds": time.perf_counter() - t0,
                            "max_rel_err": float(np.max(np.abs(q1 / exact - 1))),
                            "repeatable": bool(np.array_equal(q1, ours()))}
    try:
        from datasketches import kll_doubles_sketch

        def kll():
            s = kll_doubles_sketch(200)
            for p in parts:
                a = kll_doubles_sketch(200)
                a.update(p)
                s.merge(a)
            return np.array([s.get_quantile(q) for q in probs])

        t0 = time.perf_counter()
        q2 = kll()
        out["datasketches_kll_k200"] = {"seconds": time.perf_counter() - t0,
                                        "max_rel_err": float(np.max(np.abs(q2 / exact - 1))),
                                        "repeatable": bool(np.array_equal(q2, kll()))}
    except ImportError:
        out["datasketches_kll_k200"] = "not installed"
    try:
        from ddsketch import DDSketch

        m = min(n, 10**5)
        t0 = time.perf_counter()
        dd = DDSketch(relative_accuracy=0.005)
        for v in x[:m]:
            dd.add(float(v))
        q3 = np.array([dd.get_quantile_value(q) for q in probs])
        out["ddsketch"] = {"seconds_per_1e6": (time.perf_counter() - t0) * 1e6 / m,
                           "max_rel_err": float(np.max(np.abs(
                               q3 / np.quantile(x[:m], probs) - 1)))}
    except ImportError:
        out["ddsketch"] = "not installed"
    ours_rec = out["log_histogram"]
    figs = [Figure("LogHistogram: largest relative quantile error (alpha = 0.005)",
                   ours_rec["max_rel_err"], "-", 0.005, better="lower"),
            Figure(f"LogHistogram: {n:,} values in 16 merged parts", ours_rec["seconds"], "s")]
    kll_rec = out["datasketches_kll_k200"]
    if isinstance(kll_rec, dict):
        figs.append(Figure("DataSketches KLL (k = 200): largest relative quantile error",
                           kll_rec["max_rel_err"], "-",
                           note=f"{kll_rec['seconds']:.3f} s; same parts twice give the same "
                                f"quantiles: {kll_rec['repeatable']}"))
    dd_rec = out["ddsketch"]
    if isinstance(dd_rec, dict):
        figs.append(Figure("ddsketch (pure Python, 0.5%): seconds per 10^6 values",
                           dd_rec["seconds_per_1e6"], "s",
                           note=f"largest relative error {dd_rec['max_rel_err']:.4f}"))
    return figs, out


def register(benchmarks: dict, jobs: int) -> None:
    """Add these benchmarks to ``benchmarks/run.py``'s table."""
    benchmarks["report"] = lambda cfg: bench_report_flagship(cfg, jobs)
    benchmarks["report_big_map"] = lambda cfg: bench_report_big_map(cfg, jobs)
    benchmarks["report_memory"] = lambda cfg: bench_report_memory(cfg, jobs)
    benchmarks["report_sections"] = bench_report_sections
    benchmarks["sketch"] = bench_sketch
    benchmarks["reductions"] = lambda cfg: bench_reductions(cfg, jobs)
    benchmarks["flagship"] = lambda cfg: bench_flagship_vs_baseline(cfg, jobs)


__all__ = ["register", "math"]
