"""Build one study's report in a fresh process and report its wall time and memory as JSON.

    python benchmarks/_report_child.py RESULTS_DIR [--n-jobs N] [--no-figures]

The report's counterpart of ``_study_child.py`` (the same memory measures, ``_measure.py``), so
that ``benchmarks/run.py`` can set ``sfuq report`` against ``sfuq run`` on the same study.
"""

from __future__ import annotations

import argparse
import json
import time

T_PROCESS = time.perf_counter()


def main() -> None:
    from _measure import Measured

    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--n-jobs", type=int, default=None)
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args()
    with Measured() as m:
        t0 = time.perf_counter()
        from sfuq.report import build_report

        t_import = time.perf_counter() - t0
        t1 = time.perf_counter()
        paths = build_report(args.results, n_jobs=args.n_jobs, figures=not args.no_figures)
        t_report = time.perf_counter() - t1
    print(json.dumps({
        "import_s": t_import,
        "report_s": t_report,
        "process_s": time.perf_counter() - T_PROCESS,
        "failures": paths["failures"],
        **m.memory(),
    }))


if __name__ == "__main__":
    main()
