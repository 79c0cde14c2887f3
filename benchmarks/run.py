"""sfuq benchmark suite: speed and memory at study scale, each against its target.

    python benchmarks/run.py                 # full suite (`make bench`), about 5-8 minutes
    python benchmarks/run.py --quick         # smoke mode, under a minute (small sizes)
    python benchmarks/run.py --only kernel --only ceiling

Every benchmark warms up (imports, numba cache, loky workers) and then repeats; medians are
reported. Ratios are taken against a baseline measured in the same run (the scalar reference
path, the paper's grid search, one core vs two), so that they hold on a noisy machine. Results go
to ``benchmarks/results.json`` (merged per benchmark when ``--only`` is used) and a table
``figure | value | unit | target | met?`` is printed. See ``benchmarks/README.md`` for what each
figure means.

Benchmarks: machine (calibration), kernel, ceiling, sobol, map, salib, overhead, memory, jobs,
startup, profile; and those of ``_analyses.py`` and ``_commands.py`` (the command line's
start-up against a baseline version: ``SFUQ_BENCH_BASELINE``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (  # noqa: E402
    PRIORS,
    ROOT,
    SEED,
    Figure,
    grid_ceiling,
    machine,
    measure,
    measure_interleaved,
    parallel_capacity,
    print_table,
    scalar_params,
    write_study,
)

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results.json"

# Sizes. Targets are stated for the full sizes; in --quick mode size-dependent targets are n/a.
FULL = dict(
    quick=False, repeats=3, study_repeats=2, kernel_repeats=7,
    kernel_n=10**6, ref_n=300,
    ceil_n=2**15, grid_sets=3,
    sobol_base=2**14, sobol_second_order=True,
    map_samples=4096, map_masses=40, map_pressures=20,
    salib_bases=(2**14, 2**16),
    memory_samples=10_000, memory_masses=50, memory_pressures=20,
    jobs_ceilings=2**17,
    overhead_scale=4,  # overhead and profile runs use 1/4 of the map samples and Sobol' N
)
QUICK = dict(
    quick=True, repeats=2, study_repeats=1, kernel_repeats=2,
    kernel_n=10**5, ref_n=20,
    ceil_n=2**12, grid_sets=1,
    sobol_base=2**10, sobol_second_order=False,
    map_samples=256, map_masses=40, map_pressures=20,
    salib_bases=(2**12,),
    memory_samples=200, memory_masses=50, memory_pressures=20,
    jobs_ceilings=2**13,
    overhead_scale=1,
)

CORES = os.cpu_count() or 1
STUDY_JOBS = 2 if CORES >= 2 else 1  # the end-to-end figures use two workers (targets: 2 cores)
CEILING_CLIP = "clip:100"  # censored ceilings (feasible up to the search bound) -> the bound


def _priors():
    from sfuq.priors import load_priors

    return load_priors(PRIORS)


def _draw(n: int, seed: int = SEED):
    """n parameter sets from the default priors (plain MC) and n planet masses U(0.5, 20)."""
    from sfuq.sampling import sample

    pr = _priors()
    rng = np.random.default_rng(seed)
    x = sample(pr, n, "mc", rng=rng)
    mass = rng.uniform(0.5, 20.0, n)
    return pr, x, mass


# ---------------------------------------------------------------------------------------------
# 1. Kernel


def bench_kernel(cfg: dict) -> tuple[list[Figure], dict]:
    """solve(): evaluations per second on one core, and the ratio to the scalar reference."""
    from sfuq import _kernel
    from sfuq.model import prepare_inputs, solve
    from sfuq.reference import solve_one

    n = cfg["kernel_n"]
    pr, x, mass = _draw(n)
    params = pr.params(x)
    solve(mass[:1000], 1.0, pr.params(x[:1000]))  # compile / load the cache

    inputs, shape, kshape, strides = prepare_inputs(mass, 1.0, params)
    size = int(np.prod(kshape))

    def kernel_only(outputs=None):
        """Seconds of the compiled loop alone, into fresh arrays or the ones given."""
        out = _kernel.empty_outputs(size) if outputs is None else outputs
        t0 = time.perf_counter()
        _kernel.solve_flat(inputs, kshape, strides, True, 0, size, *out)
        return time.perf_counter() - t0

    keep: dict[str, Any] = {}

    def one():
        keep["sol"] = solve(mass, 1.0, params)

    fns = {"one": one}
    if CORES >= 2 and _accepts(solve, "workers"):  # the library's own threading, if present
        fns["two"] = lambda: solve(mass, 1.0, params, workers=2)
    # 7 repeats of half a second each: slow spells of this shared VM (seen: 0.48 s and 0.76 s
    # for the same call a second apart) that hit up to three of them do not move the median
    reps = cfg["kernel_repeats"]
    timings = measure_interleaved(fns, reps, warmup=1)
    t_solve, sol = timings["one"], keep["sol"]
    threaded = timings.get("two")
    capacity = parallel_capacity(repeats=2) if threaded is not None else None
    t_flat = [kernel_only() for _ in range(reps)]
    flat_median = float(np.median(t_flat))
    # the same loop writing into outputs that are already paged in: what remains once the
    # first-touch page faults of 115 bytes of fresh output per vehicle are taken out
    reused = tuple(np.zeros_like(a) for a in _kernel.empty_outputs(size))
    warm_median = float(np.median([kernel_only(reused) for _ in range(reps)]))
    rate = n / t_solve.median

    # Scalar reference path on a subsample (same draws), per vehicle, in three batches.
    m = cfg["ref_n"]
    rows = [scalar_params(pr.sampled, x[i]) for i in range(m)]
    batches = np.array_split(np.arange(m), 3)
    per_vehicle = []
    ref_mass = np.empty(m)
    for b in batches:
        t0 = time.perf_counter()
        for i in b:
            ref_mass[i] = solve_one(float(mass[i]), 1.0, rows[i])["launch_mass"]
        per_vehicle.append((time.perf_counter() - t0) / len(b))
    ref_t = float(np.median(per_vehicle))
    kern_t = t_solve.median / n
    ratio = ref_t / kern_t
    lm = sol.launch_mass[:m]
    both = np.isfinite(lm) & np.isfinite(ref_mass)
    agree = float(np.max(np.abs(lm[both] / ref_mass[both] - 1.0))) if both.any() else math.nan
    same_inf = bool(np.array_equal(np.isfinite(lm), np.isfinite(ref_mass)))

    figs = [
        Figure("kernel: solve evaluations/s, 1 core", rate, "1/s", 2.0e6,
               note="engine target; 10^6 random vehicles at 1 bar"),
        Figure("kernel: solve evaluations/s vs the kernel target", rate, "1/s", 1.0e6),
        Figure("kernel: speed-up over scalar reference", ratio, "x", 1000.0),
        Figure("kernel: compiled loop, outputs already paged in, 1 core", n / warm_median, "1/s",
               note="solve_flat alone into reused arrays (no first-touch page faults)"),
    ]
    if threaded is not None:
        figs.append(Figure("kernel: solve evaluations/s, 2 threads (workers=2)",
                           n / threaded.median, "1/s",
                           note=f"{t_solve.median / threaded.median:.2f}x one thread; machine "
                                f"2-thread capacity {capacity['speed_up']:.2f}x"))
    detail = {
        "evaluations": n, "pressure_bar": 1.0, "mass_range": [0.5, 20.0],
        "solve": t_solve.record(), "solve_rate_per_s": rate,
        "solve_2_threads": threaded.record() if threaded is not None else None,
        "parallel_capacity": capacity,
        "solve_flat_only_median_s": flat_median, "solve_flat_rate_per_s": n / flat_median,
        "solve_flat_reused_outputs_median_s": warm_median,
        "solve_flat_reused_outputs_rate_per_s": n / warm_median,
        "wrapper_share": 1.0 - flat_median / t_solve.median,
        "reference_vehicles": m, "reference_per_vehicle_s": ref_t,
        "reference_batches_per_vehicle_s": per_vehicle, "kernel_per_vehicle_s": kern_t,
        "reference_max_rel_diff_launch_mass": agree, "reference_same_feasibility": same_inf,
        "feasible_share": float(np.mean(sol.feasible)),
        "mean_drag_iterations": float(np.mean(sol.drag_iterations)),
    }
    return figs, detail


# ---------------------------------------------------------------------------------------------
# 2. Ceiling


def bench_ceiling(cfg: dict) -> tuple[list[Figure], dict]:
    """ceiling(): ceilings per second on 1 and 2 cores (threads), and vs the paper's grid."""
    from sfuq.envelope import ceiling

    n = cfg["ceil_n"]
    pr, x, _ = _draw(n, SEED + 1)
    params = pr.params(x)
    half = n // 2
    halves = (pr.params(x[:half]), pr.params(x[half:]))
    ceiling(1.0, pr.params(x[:64]))
    pool = ThreadPoolExecutor(2)

    def two():
        return list(pool.map(lambda p: ceiling(1.0, p), halves))

    res = {}

    def one():
        res["c"] = ceiling(1.0, params)

    fns = {"one": one, "two": two}
    if _accepts(ceiling, "workers"):  # the library's own threading, if present
        fns["workers2"] = lambda: ceiling(1.0, params, workers=2)
    cap0 = parallel_capacity(repeats=2)
    t = measure_interleaved(fns, cfg["repeats"], warmup=1)
    cap1 = parallel_capacity(repeats=2)
    pool.shutdown()
    r1 = n / t["one"].median
    r2 = n / t["two"].median
    c = res["c"]

    # The paper's search on a handful of parameter sets.
    k = cfg["grid_sets"]
    grid_t, grid_c, grid_steps = [], [], []
    for i in range(k):
        p = scalar_params(pr.sampled, x[i])
        t0 = time.perf_counter()
        g, steps = grid_ceiling(p, 1.0)
        grid_t.append(time.perf_counter() - t0)
        grid_c.append(g)
        grid_steps.append(steps)
    grid_per = float(np.median(grid_t))
    kern_per = t["one"].median / n
    fast = c.mass[:k]
    # the grid's first infeasible point g brackets the first crossing: g - 0.1 < ceiling <= g
    consistent = [bool(gc - 0.1 - c.tol <= fc <= gc + c.tol) if math.isfinite(gc)
                  else bool(np.isinf(fc)) for gc, fc in zip(grid_c, fast, strict=True)]

    figs = [
        Figure("ceiling: ceilings/s, 2 cores (threads)", r2, "1/s", 5.0e4,
               note="engine target"),
        Figure("ceiling: ceilings/s, 2 cores vs the kernel target", r2, "1/s", 2.0e4),
        Figure("ceiling: ceilings/s, 1 core", r1, "1/s"),
        Figure("ceiling: speed-up 1 -> 2 threads", r2 / r1, "x", 1.7,
               applies=CORES >= 2, note=f"machine 2-thread capacity {cap0['speed_up']:.2f}x "
                                        f"before, {cap1['speed_up']:.2f}x after"),
        Figure("ceiling: speed-up over 0.1-grid scalar search", grid_per / kern_per, "x"),
    ]
    if "workers2" in t:
        figs.insert(3, Figure("ceiling: ceilings/s, ceiling(workers=2)", n / t["workers2"].median,
                              "1/s", 5.0e4))
    detail = {
        "parameter_sets": n, "pressure_bar": 1.0, "tol": c.tol,
        "search_range": list(c.search_range),
        "one_core": t["one"].record(), "two_threads": t["two"].record(),
        "workers2": t["workers2"].record() if "workers2" in t else None,
        "parallel_capacity_before_after": [cap0, cap1],
        "rate_1_per_s": r1, "rate_2_per_s": r2,
        "censored_share": float(np.mean(c.censored)),
        "median_ceiling": float(np.median(c.mass[np.isfinite(c.mass)])),
        "grid_sets": k, "grid_seconds": grid_t, "grid_per_ceiling_s": grid_per,
        "grid_first_infeasible": grid_c, "grid_vehicles_solved": grid_steps,
        "kernel_ceilings_same_sets": [float(v) for v in fast],
        "grid_brackets_kernel": consistent,
        "kernel_per_ceiling_s": kern_per,
    }
    return figs, detail


# ---------------------------------------------------------------------------------------------
# Engine helpers


def _run_sobol(study, out: Path, n_jobs: int, second_order: bool) -> dict[str, float]:
    """The Sobol' study of the ceiling end to end; returns seconds per stage."""
    from sfuq.results import load_ceilings
    from sfuq.runner import run_study
    from sfuq.stats.sobol import sobol_indices

    st: dict[str, float] = {}
    t0 = time.perf_counter()
    manifest = run_study(study, out, n_jobs=n_jobs, overwrite=True, quiet=True)
    t1 = time.perf_counter()
    df = load_ceilings(out, "sobol", columns=["sample", "ceiling"])
    y = df["ceiling"].to_numpy()
    t2 = time.perf_counter()
    res = sobol_indices(study.priors.unit_cube_problem(), y, n_base=study.sobol.samples,
                        second_order=second_order,
                        num_resamples=100, rng=SEED, output_name="ceiling_1bar",
                        nonfinite=CEILING_CLIP, labels=df["sample"].to_numpy())
    t3 = time.perf_counter()
    res.indices.to_parquet(out / "sobol_indices.parquet")
    if res.second_order is not None:
        res.second_order.to_parquet(out / "sobol_s2.parquet")
    t4 = time.perf_counter()
    run = manifest["runs"]["sobol"]
    st.update(engine_s=t1 - t0, load_s=t2 - t1, salib_s=t3 - t2, store_s=t4 - t3,
              total_s=t4 - t0, sampling_s=run["timings"]["sampling_seconds"],
              evaluation_s=run["timings"]["evaluation_seconds"],
              chunk_compute_s=sum(c["seconds"] for c in run["chunks"].values()),
              rows=float(len(y)), chunks=float(run["n_chunks"]))
    st["indices"] = res.indices[["parameter", "S1", "ST"]].round(4).to_dict("list")
    return st


def _sobol_study(tmp: Path, base: int, second_order: bool, n_jobs: int, name: str):
    from sfuq.study import load_study

    path = write_study(tmp, name, {"sobol": {
        "samples": base, "second_order": second_order, "ceiling_pressures": [1.0],
        "points": []}}, n_jobs=n_jobs)
    return load_study(path)


def _map_study(tmp: Path, samples: int, masses: int, pressures: int, n_jobs: int, name: str,
               sampler: str = "sobol"):
    from sfuq.study import load_study

    path = write_study(tmp, name, {"map": {
        "sampler": sampler, "samples": samples,
        "planet_mass": {"start": 0.1, "stop": 20.0, "num": masses, "spacing": "log"},
        "surface_pressure": {"start": 0.1, "stop": 10.0, "num": pressures, "spacing": "log"},
    }}, n_jobs=n_jobs)
    return load_study(path)


def _run_map(study, out: Path, n_jobs: int) -> dict[str, float]:
    """The probability map end to end: engine run, load the points, per-cell probabilities."""
    from sfuq.analyses.maps import map_table
    from sfuq.results import load_points
    from sfuq.runner import run_study

    t0 = time.perf_counter()
    manifest = run_study(study, out, n_jobs=n_jobs, overwrite=True, quiet=True)
    t1 = time.perf_counter()
    pts = load_points(out, "map", columns=["planet_mass", "surface_pressure", "spacefaring",
                                           "feasible", "launch_mass", "engines"])
    t2 = time.perf_counter()
    table = map_table(pts)
    t3 = time.perf_counter()
    run = manifest["runs"]["map"]
    return {"engine_s": t1 - t0, "load_s": t2 - t1, "map_table_s": t3 - t2, "total_s": t3 - t0,
            "sampling_s": run["timings"]["sampling_seconds"],
            "evaluation_s": run["timings"]["evaluation_seconds"],
            "chunk_compute_s": sum(c["seconds"] for c in run["chunks"].values()),
            "rows": float(len(pts)), "chunks": float(run["n_chunks"]),
            "cells": float(len(table)),
            "mean_probability": float(table["probability"].mean())}


def _median_stages(runs: list[dict]) -> dict[str, Any]:
    keys = [k for k, v in runs[0].items() if isinstance(v, float)]
    out = {k: float(np.median([r[k] for r in runs])) for k in keys}
    out["repeats"] = len(runs)
    out["totals_s"] = [round(r["total_s"], 4) for r in runs]
    return out


# ---------------------------------------------------------------------------------------------
# 3. Sobol' study


def bench_sobol(cfg: dict) -> tuple[list[Figure], dict]:
    """The Sobol' study of the 1-bar ceiling through the engine, SALib and storage."""
    base = cfg["sobol_base"]
    full = not cfg["quick"] and base == 2**14
    detail: dict[str, Any] = {"n_jobs": STUDY_JOBS, "base": base}
    figs = []
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        warm = _sobol_study(tmp, 2**6, False, STUDY_JOBS, "warm")
        _run_sobol(warm, tmp / "warm", STUDY_JOBS, False)
        variants = [("first_total", False)]
        if cfg["sobol_second_order"]:
            variants.append(("second_order_design", True))
        for label, second in variants:
            study = _sobol_study(tmp, base, second, STUDY_JOBS, f"sobol_{label}")
            reps = 1 if second else cfg["study_repeats"]
            runs = [_run_sobol(study, tmp / f"out_{label}", STUDY_JOBS, second)
                    for _ in range(reps)]
            med = _median_stages(runs)
            med["indices"] = runs[-1]["indices"]
            detail[label] = med
            rows = int(med["rows"])
            what = ("S1+ST" if not second else "S1+ST+S2") + f", {rows:,} ceilings"
            figs.append(Figure(f"sobol study end to end ({what})", med["total_s"], "s", 30.0,
                               better="lower", applies=full,
                               note=f"N = {base}, {STUDY_JOBS} jobs"))
            figs.append(Figure(f"sobol study: ceilings/s in the engine ({rows:,})",
                               rows / med["engine_s"], "1/s"))
    return figs, detail


# ---------------------------------------------------------------------------------------------
# 4. Probability map


def bench_map(cfg: dict) -> tuple[list[Figure], dict]:
    """40 masses x 20 pressures x 4096 samples through the engine's [map] run."""
    s, nm, npr = cfg["map_samples"], cfg["map_masses"], cfg["map_pressures"]
    full = not cfg["quick"] and s == 4096
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        _run_map(_map_study(tmp, 16, 4, 3, STUDY_JOBS, "warm"), tmp / "warm", STUDY_JOBS)
        study = _map_study(tmp, s, nm, npr, STUDY_JOBS, "map")
        runs = [_run_map(study, tmp / "out", STUDY_JOBS) for _ in range(cfg["study_repeats"])]
    med = _median_stages(runs)
    med.update(n_jobs=STUDY_JOBS, samples=s, masses=nm, pressures=npr)
    evals = int(med["rows"])
    figs = [
        Figure(f"map end to end ({evals:,} evaluations)", med["total_s"], "s", 10.0,
               better="lower", applies=full, note=f"{STUDY_JOBS} jobs"),
        Figure("map: evaluations/s through the engine", evals / med["engine_s"], "1/s"),
    ]
    return figs, med


# ---------------------------------------------------------------------------------------------
# 5. SALib alone, engine overhead


def bench_salib(cfg: dict) -> tuple[list[Figure], dict]:
    """SALib's Sobol' analysis alone (8 parameters, S1 + ST, 100 bootstrap resamples)."""
    from sfuq.sampling import unit_saltelli
    from sfuq.stats.sobol import sobol_indices

    problem = {"names": [f"x{i}" for i in range(8)], "num_vars": 8}
    figs, detail = [], {}
    for base in cfg["salib_bases"]:
        u = unit_saltelli(base, 8, rng=SEED)
        a = np.array([7.0, 5.0, 3.0, 2.0, 1.0, 0.5, 0.2, 0.1])
        y = np.sin(2 * np.pi * u) @ a + 0.3 * u[:, 0] * u[:, 1]  # smooth, unequal effects
        reps = cfg["repeats"] if base <= 2**14 else max(1, cfg["repeats"] - 1)
        t, _ = measure(lambda y=y, base=base: sobol_indices(
            problem, y, n_base=base, second_order=False, num_resamples=100, rng=SEED),
                       reps, warmup=1 if base <= 2**14 else 0)
        detail[str(base)] = {**t.record(), "rows": int(y.size)}
        k = int(round(math.log2(base)))
        figs.append(Figure(f"SALib S1+ST, N = 2^{k} ({y.size:,} rows)", t.median, "s"))
    return figs, detail


def _kernel_time_of(study) -> float:
    """Seconds of solve()/ceiling() alone on exactly the inputs the engine's chunks get."""
    from sfuq.envelope import ceiling
    from sfuq.model import Params, solve
    from sfuq.runner import iter_chunk_tasks

    total = 0.0
    for task in iter_chunk_tasks(study):
        x = np.asarray(task.values, dtype=float)
        params = Params(**task.fixed,
                        **{p: x[:, j].reshape(-1, 1) for j, p in enumerate(task.names)})
        t0 = time.perf_counter()
        if task.points is not None and len(task.points):
            pts = np.asarray(task.points, dtype=float)
            solve(pts[None, :, 0], pts[None, :, 1], params, staging=task.staging)
        if task.pressures is not None and len(task.pressures):
            ceiling(np.asarray(task.pressures, dtype=float)[None, :], params,
                    staging=task.staging)
        total += time.perf_counter() - t0
    return total


class _KernelClock:
    """Wrap sfuq.model.solve and sfuq.envelope.ceiling to sum their time during a 1-job run.

    The engine imports them at call time inside evaluate_chunk, so the wrappers are seen; this
    gives the kernel time of the very run whose wall time is measured (robust to load drift).
    """

    def __init__(self):
        self.seconds = 0.0
        self.cpu_seconds = 0.0  # CPU time of the same calls (1 job: one thread)

    def __enter__(self):
        import sfuq.envelope
        import sfuq.model

        self._saved = (sfuq.model.solve, sfuq.envelope.ceiling)

        def timed(fn):
            def inner(*a, **k):
                t0, c0 = time.perf_counter(), time.process_time()
                try:
                    return fn(*a, **k)
                finally:
                    self.seconds += time.perf_counter() - t0
                    self.cpu_seconds += time.process_time() - c0
            return inner

        sfuq.model.solve = timed(self._saved[0])
        sfuq.envelope.ceiling = timed(self._saved[1])
        return self

    def __exit__(self, *exc):
        import sfuq.envelope
        import sfuq.model

        sfuq.model.solve, sfuq.envelope.ceiling = self._saved


def bench_overhead(cfg: dict) -> tuple[list[Figure], dict]:
    """Engine overhead = study wall time - kernel time, one job (everything in this process).

    Kernel time is taken two ways: inside the run (solve/ceiling wrapped) and by calling
    solve/ceiling directly on exactly the chunks' inputs; the two alternate, medians reported.
    """
    from sfuq.runner import run_study

    k = cfg["overhead_scale"]
    reps = max(1, cfg["study_repeats"])
    detail: dict[str, Any] = {"scale": f"1/{k} of the map and sobol benchmark sizes",
                              "repeats": reps}
    figs = []
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        run_study(_map_study(tmp, 16, 4, 3, 1, "warm"), tmp / "warm", n_jobs=1, quiet=True)
        cases = {
            "map": _map_study(tmp, cfg["map_samples"] // k, cfg["map_masses"],
                              cfg["map_pressures"], 1, "map"),
            "sobol_ceilings": _sobol_study(tmp, cfg["sobol_base"] // k, False, 1, "sobol"),
        }
        for label, study in cases.items():
            recs = []
            for _ in range(reps):
                with _KernelClock() as clock:
                    t0, c0 = time.perf_counter(), time.process_time()
                    manifest = run_study(study, tmp / label, n_jobs=1, overwrite=True,
                                         quiet=True)
                    wall = time.perf_counter() - t0
                    cpu = time.process_time() - c0
                direct = _kernel_time_of(study)
                run = next(iter(manifest["runs"].values()))
                recs.append({
                    "wall_s": wall, "kernel_in_run_s": clock.seconds, "kernel_direct_s": direct,
                    "cpu_s": cpu, "kernel_cpu_s": clock.cpu_seconds,
                    "chunk_s": sum(c["seconds"] for c in run["chunks"].values()),
                    "evaluation_s": run["timings"]["evaluation_seconds"],
                    "sampling_s": run["timings"]["sampling_seconds"],
                })
            med = {key: float(np.median([r[key] for r in recs])) for key in recs[0]}
            rows = sum(run["table_rows"].values())
            wall, kern = med["wall_s"], med["kernel_in_run_s"]
            detail[label] = {
                "rows": rows, "chunks": run["n_chunks"], **med,
                "overhead_s": wall - kern, "overhead_share": (wall - kern) / wall,
                "overhead_vs_direct_kernel_s": wall - med["kernel_direct_s"],
                "breakdown_s": {
                    "sampling": med["sampling_s"],
                    "chunk: columns + Parquet encode": med["chunk_s"] - kern,
                    "files: write + fsync + SHA-256 + manifest": (med["evaluation_s"]
                                                                  - med["chunk_s"]),
                    "setup: hashes, samples.parquet, first manifest": (
                        wall - med["sampling_s"] - med["evaluation_s"]),
                },
                "runs": recs,
            }
            figs.append(Figure(f"engine overhead, {label} ({rows:,} rows, 1 job)", wall - kern,
                               "s", note=f"{100 * (wall - kern) / wall:.0f}% of {wall:.1f} s; "
                                         f"direct kernel {med['kernel_direct_s']:.1f} s"))
            figs.append(Figure(f"engine overhead share, {label}", 100 * (wall - kern) / wall,
                               "%", 15.0, better="lower"))
            # the same share in CPU time (the process's and the kernel calls'): on a loaded
            # machine the wall time also holds the time the process waited for a core
            cpu, kcpu = med["cpu_s"], med["kernel_cpu_s"]
            detail[label]["overhead_cpu_share"] = (cpu - kcpu) / cpu
            figs.append(Figure(f"engine overhead share of CPU time, {label}",
                               100 * (cpu - kcpu) / cpu, "%", note=f"{cpu:.2f} s of CPU, "
                               f"kernel {kcpu:.2f} s"))
    return figs, detail


# ---------------------------------------------------------------------------------------------
# 6. Memory, jobs, start-up


def _child(study_path: Path, out: Path, n_jobs: int) -> dict[str, Any]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, str(HERE / "_study_child.py"), str(study_path),
                          str(out), "--n-jobs", str(n_jobs)], capture_output=True, text=True,
                         env=env, check=False)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"study child failed ({res.returncode}):\n{res.stderr[-2000:]}")
    rec = json.loads(res.stdout.strip().splitlines()[-1])
    rec["wall_s"] = wall
    return rec


def bench_memory(cfg: dict) -> tuple[list[Figure], dict]:
    """Peak RSS of a 10^7-evaluation [map] study in a fresh process.

    The big study runs with all workers (peak of the summed RSS of the process tree, sampled,
    and the largest single process); a 10x smaller one runs with one job, where ru_maxrss of
    the child is exact. Equal peaks at both sizes show that chunking bounds the memory.
    """
    s, nm, npr = cfg["memory_samples"], cfg["memory_masses"], cfg["memory_pressures"]
    evals = s * nm * npr
    full = evals >= 10**7
    gib = 2**30
    detail: dict[str, Any] = {"evaluations": evals}
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        for label, samples, jobs in (("small_1_job", max(1, s // 10), 1),
                                     ("full", s, STUDY_JOBS)):
            path = write_study(tmp, label, {"map": {
                "sampler": "mc", "samples": samples,
                "planet_mass": {"start": 0.1, "stop": 20.0, "num": nm, "spacing": "log"},
                "surface_pressure": {"start": 0.1, "stop": 10.0, "num": npr,
                                     "spacing": "log"},
            }}, n_jobs=jobs)
            rec = _child(path, tmp / f"out_{label}", jobs)
            rec.update(n_jobs=jobs, evaluations=samples * nm * npr)
            detail[label] = rec
    big, small = detail["full"], detail["small_1_job"]
    # upper bound of the tree's peak: every process at its own peak at once
    bound = big["hwm_self_bytes"] + sum(big["hwm_workers_bytes"])
    figs = [
        Figure(f"peak RSS, {evals:,}-evaluation study, {STUDY_JOBS} jobs, all processes",
               bound / gib, "GiB", 2.0, better="lower", applies=full,
               note=f"sum of VmHWM of {big['tree_processes']} processes (sampled tree peak "
                    f"{(big['tree_peak_bytes'] or 0) / gib:.2f} GiB; parent "
                    f"{big['hwm_self_bytes'] / gib:.2f} GiB)"),
        Figure(f"peak RSS, {small['evaluations']:,}-evaluation study, 1 job (VmHWM)",
               small["hwm_self_bytes"] / gib, "GiB", 2.0, better="lower"),
        Figure(f"{evals:,}-evaluation study, fresh process, {STUDY_JOBS} jobs", big["wall_s"],
               "s", note=f"{evals / big['run_s']:,.0f} evaluations/s in run_study"),
    ]
    return figs, detail


def bench_jobs(cfg: dict) -> tuple[list[Figure], dict]:
    """Engine speed-up from 1 to 2 jobs on kernel-bound work: a [ceiling] run (warm workers)."""
    from sfuq.runner import run_study

    n = cfg["jobs_ceilings"]
    detail: dict[str, Any] = {"ceilings": n}
    if CORES < 2:
        return [Figure("engine speed-up 1 -> 2 jobs (ceiling run)", math.nan, "x", 1.7,
                       applies=False, note="one core")], detail
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        from sfuq.study import load_study

        def study(k, jobs):
            return load_study(write_study(tmp, f"c{k}_{jobs}", {"ceiling": {
                "sampler": "sobol", "samples": k, "pressures": [1.0]}}, n_jobs=jobs))

        for jobs in (1, 2):  # warm: imports, numba cache, loky workers started
            run_study(study(256, jobs), tmp / f"warm{jobs}", n_jobs=jobs, quiet=True)
        s1, s2 = study(n, 1), study(n, 2)
        cap0 = parallel_capacity(repeats=2)
        t = measure_interleaved({
            "1": lambda: run_study(s1, tmp / "o1", n_jobs=1, overwrite=True, quiet=True),
            "2": lambda: run_study(s2, tmp / "o2", n_jobs=2, overwrite=True, quiet=True),
        }, repeats=cfg["repeats"] - 1 or 1, warmup=1)  # first full-size run each: untimed
    cap1 = parallel_capacity(repeats=2)
    sp = t["1"].median / t["2"].median
    detail.update({"one_job": t["1"].record(), "two_jobs": t["2"].record(), "speed_up": sp,
                   "parallel_capacity_before_after": [cap0, cap1]})
    return [Figure(f"engine speed-up 1 -> 2 jobs ({n:,} ceilings)", sp, "x", 1.7,
                   note=f"machine 2-thread capacity {cap0['speed_up']:.2f}x before, "
                        f"{cap1['speed_up']:.2f}x after"),
            Figure("engine ceilings/s, 2 jobs", n / t["2"].median, "1/s")], detail


def bench_startup(cfg: dict) -> tuple[list[Figure], dict]:
    """Fresh-process cost: interpreter + imports + loading the numba cache + first solves."""
    code = ("import time; t=time.perf_counter(); import sfuq.runner, sfuq.model, sfuq.envelope;"
            "t1=time.perf_counter(); sfuq.model.solve(1.0, 1.0); sfuq.envelope.ceiling(1.0);"
            "t2=time.perf_counter(); print(t1-t, t2-t1)")
    walls, imports, firsts = [], [], []
    for _ in range(cfg["repeats"]):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True).stdout.split()
        walls.append(time.perf_counter() - t0)
        imports.append(float(out[0]))
        firsts.append(float(out[1]))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    bare = time.perf_counter() - t0
    detail = {"process_s": walls, "import_s": imports, "first_calls_s": firsts,
              "bare_python_s": bare}
    return [Figure("start-up: fresh process to first solve", float(np.median(walls)), "s",
                   note=f"imports {np.median(imports):.2f} s, first calls "
                        f"{np.median(firsts):.2f} s")], detail


# ---------------------------------------------------------------------------------------------
# Profiles


def bench_profile(cfg: dict) -> tuple[list[Figure], dict]:
    """pyinstrument over the Sobol' study and the map run (one job, so all in this process)."""
    from _profile import profile

    keep = os.environ.get("SFUQ_BENCH_PROFILE_DIR")
    detail: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-") as d:
        tmp = Path(d)
        outdir = Path(keep) if keep else tmp
        outdir.mkdir(parents=True, exist_ok=True)
        _run_map(_map_study(tmp, 16, 4, 3, 1, "warm"), tmp / "warm", 1)
        k = cfg["overhead_scale"]
        detail["scale"] = f"1/{k} of the map and sobol benchmark sizes"
        sobol = _sobol_study(tmp, cfg["sobol_base"] // k, False, 1, "psobol")
        mp = _map_study(tmp, cfg["map_samples"] // k, cfg["map_masses"], cfg["map_pressures"],
                        1, "pmap")
        detail["sobol"] = profile(lambda: _run_sobol(sobol, tmp / "ps", 1, False),
                                  outdir / "profile_sobol.txt")
        detail["map"] = profile(lambda: _run_map(mp, tmp / "pm", 1), outdir / "profile_map.txt")
        if not keep:
            for v in detail.values():
                if isinstance(v, dict):
                    v["text"] = None
    figs = []
    for k, v in detail.items():
        if not isinstance(v, dict):
            continue
        top = next(iter(v["categories_pct"].items()), ("-", 0))
        figs.append(Figure(f"profile {k}: share of the largest category", top[1], "%",
                           note=top[0]))
    return figs, detail


def bench_machine(cfg: dict) -> tuple[list[Figure], dict]:
    """Calibration: the 2-thread speed-up of trivial GIL-free numba work on this machine now."""
    cap = parallel_capacity(repeats=cfg["repeats"])
    return [Figure("machine: 2-thread capacity (trivial numba loop)", cap["speed_up"], "x",
                   note=f"load average {cap['loadavg_1min']:.1f} on {CORES} cores")], cap


BENCHMARKS = {
    "machine": bench_machine,
    "kernel": bench_kernel,
    "ceiling": bench_ceiling,
    "sobol": bench_sobol,
    "map": bench_map,
    "salib": bench_salib,
    "overhead": bench_overhead,
    "memory": bench_memory,
    "jobs": bench_jobs,
    "startup": bench_startup,
    "profile": bench_profile,
}
# ---------------------------------------------------------------------------------------------
# Integrated ascent (sfuq.ascent): its own block


def bench_ascent(cfg: dict) -> tuple[list[Figure], dict]:
    """solve_integrated(): vehicles flown to escape per second on one core, default priors.

    The same draws as the kernel benchmark (masses U(0.5, 20), 1 bar), fewer of them: each
    vehicle is a fixed point of several RK4 flights.
    """
    from sfuq.ascent import solve_integrated

    n = 512 if cfg["quick"] else 8192
    pr, x, mass = _draw(n)
    params = pr.params(x)
    solve_integrated(mass[:16], 1.0, pr.params(x[:16]))  # compile / load the cache
    keep: dict[str, Any] = {}

    def one():
        keep["sol"] = solve_integrated(mass, 1.0, params)

    cpu = time.process_time()
    timing, _ = measure(one, cfg["repeats"], warmup=0)
    cpu = (time.process_time() - cpu) / cfg["repeats"]
    sol = keep["sol"]
    rate = n / timing.median
    built = sol.stages > 0
    # the same vehicles sized with the optimal delta-v split (sfuq.dvsplit)
    solve_integrated(mass[:16], 1.0, pr.params(x[:16]), dv_split="optimal")
    cpu_opt = time.process_time()
    solve_integrated(mass, 1.0, params, dv_split="optimal")
    cpu_opt = time.process_time() - cpu_opt
    figs = [Figure("ascent: integrated vehicles/s, 1 core", rate, "1/s", 1.0e4,
                   applies=not cfg["quick"],
                   note=f"{n} vehicles of the default priors, masses U(0.5, 20), 1 bar"),
            Figure("ascent: integrated vehicles per CPU second", n / cpu, "1/s",
                   note="the same calls by process time: what a shared machine leaves out"),
            Figure("ascent: integrated vehicles per CPU second, optimal split", n / cpu_opt,
                   "1/s", note="the same vehicles with dv_split='optimal', one call")]
    detail = {
        "vehicles": n, "solve_integrated": timing.record(), "rate_per_s": rate,
        "rate_per_cpu_s": n / cpu, "optimal_split_rate_per_cpu_s": n / cpu_opt,
        "built_share": float(np.mean(built)), "converged_share": float(np.mean(sol.converged)),
        "mean_fixed_point_evaluations": float(np.mean(sol.iterations)),
        "mean_stages": float(np.mean(sol.stages[built])) if built.any() else None,
    }
    return figs, detail


BENCHMARKS["ascent"] = bench_ascent

import _analyses  # noqa: E402  (the analyses' benchmarks, in their own module)

_analyses.register(BENCHMARKS, STUDY_JOBS)
import _commands  # noqa: E402  (the command line's start-up, in its own module)

_commands.register(BENCHMARKS)
QUICK_SKIP = ("profile", "flagship")


def _kernel_stamp() -> float | None:
    """mtime of the compiled core's source: if it changes during a benchmark, numba recompiles
    (in every fresh process and worker) and the timings include compilation."""
    try:
        return (ROOT / "src" / "sfuq" / "_kernel.py").stat().st_mtime
    except OSError:
        return None


def _accepts(fn, name: str) -> bool:
    import inspect

    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else str(f)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, under a minute")
    ap.add_argument("--only", action="append", choices=list(BENCHMARKS), metavar="NAME",
                    help=f"run only this benchmark (repeatable): {', '.join(BENCHMARKS)}")
    ap.add_argument("--out", type=Path, default=RESULTS, help="results file (JSON)")
    ap.add_argument("--show", choices=("text", "markdown"),
                    help="print the table of an existing results file and exit (runs nothing)")
    args = ap.parse_args(argv)
    if args.show:
        old = json.loads(args.out.read_text())
        print_table([f for n in BENCHMARKS if n in old.get("benchmarks", {})
                     for f in old["benchmarks"][n]["figures"]], markdown=args.show == "markdown")
        return 0
    cfg = QUICK if args.quick else FULL
    names = args.only or [n for n in BENCHMARKS if not (args.quick and n in QUICK_SKIP)]

    results: dict[str, Any] = {}
    if args.only and args.out.is_file():
        try:
            results = json.loads(args.out.read_text())
        except json.JSONDecodeError:
            results = {}
    results.setdefault("benchmarks", {})
    results["machine"] = machine()
    results["updated"] = datetime.now(UTC).isoformat(timespec="seconds")
    print(f"sfuq benchmarks ({'quick' if args.quick else 'full'}): {', '.join(names)}")
    print(f"machine: {results['machine']['cpu']}, {CORES} cores, "
          f"commit {results['machine']['git_commit']}"
          f"{' + modified src' if results['machine']['src_modified'] else ''}\n")
    t_all = time.perf_counter()
    failed = []
    for name in names:
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        load0 = os.getloadavg()
        stamp0 = _kernel_stamp()
        print(f"[{name}] ...", end=" ", flush=True)
        try:
            figs, detail = BENCHMARKS[name](cfg)
            rec = {"figures": [f.record() for f in figs], "detail": detail, "error": None}
        except Exception as exc:  # one broken benchmark must not hide the others
            failed.append(name)
            rec = {"figures": [], "detail": {}, "error": f"{type(exc).__name__}: {exc}",
                   "traceback": traceback.format_exc()}
            print(f"FAILED: {exc}", end=" ")
        wall = time.perf_counter() - t0
        rec["kernel_source_changed"] = _kernel_stamp() != stamp0
        if rec["kernel_source_changed"]:
            print("(src/sfuq/_kernel.py changed meanwhile: includes recompilation)", end=" ")
        rec.update(seconds=round(wall, 2),
                   cpu_seconds_this_process=round(time.process_time() - cpu0, 2),
                   loadavg_1min_before_after=[round(load0[0], 2),
                                              round(os.getloadavg()[0], 2)],
                   mode="quick" if args.quick else "full",
                   finished=datetime.now(UTC).isoformat(timespec="seconds"))
        results["benchmarks"][name] = rec
        print(f"{rec['seconds']:.1f} s (load {rec['loadavg_1min_before_after'][0]:.1f} -> "
              f"{rec['loadavg_1min_before_after'][1]:.1f})", flush=True)
        args.out.write_text(json.dumps(_jsonable(results), indent=1) + "\n")
    results["suite_seconds"] = round(time.perf_counter() - t_all, 2)
    args.out.write_text(json.dumps(_jsonable(results), indent=1) + "\n")

    figures = [f for n in BENCHMARKS if n in results["benchmarks"]
               for f in results["benchmarks"][n]["figures"]]
    print()
    print_table(figures)
    missed = [f["name"] for f in figures if f["met"] is False]
    print(f"\n{len(figures)} figures, {sum(f['met'] is True for f in figures)} targets met, "
          f"{len(missed)} missed; suite {results['suite_seconds']:.0f} s; "
          f"written to {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")
    if failed:
        print(f"benchmarks that failed: {', '.join(failed)} (see the traceback in the results)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
