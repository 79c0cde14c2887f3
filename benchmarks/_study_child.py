"""Run one study in a fresh process and report its wall time and memory as one JSON line.

    python benchmarks/_study_child.py STUDY.toml OUT_DIR [--n-jobs N]

Used by ``benchmarks/run.py`` for the figures that must include process start-up (imports,
numba cache loading, loky worker start) and for peak resident memory (measured as
``_measure.py`` says: VmHWM of this process and of each loky worker, and the sampled peak of
the summed RSS of the process tree).
"""

from __future__ import annotations

import argparse
import json
import resource
import time

T_PROCESS = time.perf_counter()


def main() -> None:
    from _measure import Measured

    ap = argparse.ArgumentParser()
    ap.add_argument("study")
    ap.add_argument("out")
    ap.add_argument("--n-jobs", type=int, default=1)
    args = ap.parse_args()

    with Measured() as m:  # on leaving, the idle loky workers' peaks are read too
        t0 = time.perf_counter()
        from sfuq.runner import run_study
        from sfuq.study import load_study

        t_import = time.perf_counter() - t0
        study = load_study(args.study)
        t1 = time.perf_counter()
        manifest = run_study(study, args.out, n_jobs=args.n_jobs, quiet=True)
        t_run = time.perf_counter() - t1
    rows = sum(sum(r.get("table_rows", {}).values()) for r in manifest["runs"].values())
    print(json.dumps({
        "import_s": t_import,
        "run_s": t_run,
        "process_s": time.perf_counter() - T_PROCESS,
        "rows": rows,
        "chunks": sum(r["n_chunks"] for r in manifest["runs"].values()),
        **m.memory(),
        # VmHWM, not ru_maxrss: after subprocess's vfork + exec, ru_maxrss keeps the high-water
        # mark of the *parent's* address space, so it reports the benchmark runner's memory.
        "ru_maxrss_self_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        "max_process_bytes": m.peak.get("largest"),
    }))


if __name__ == "__main__":
    main()
