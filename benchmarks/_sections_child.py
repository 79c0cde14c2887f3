"""CPU seconds of a report's analyses, per section and per SALib task kind, in one process.

    python benchmarks/_sections_child.py RESULTS_DIR OUT_DIR

Builds the report without figures and with one process (``build_report(..., figures=False,
n_jobs=1)``: every task runs in the section's thread), and prints as JSON the CPU seconds of
importing :mod:`sfuq.report`, of the whole build, of each analysis's ``merge`` and
``section`` (the calling thread's CPU time, so that the two section threads do not count each
other), and of SALib's tasks by kind (``rsa``, ``pawn``, ``delta``: their count and seconds,
inside the regional section's).
"""

from __future__ import annotations

import json
import sys
import time
from collections import defaultdict

C_START = time.process_time()


def main() -> None:
    import sfuq.report as report

    imported = time.process_time() - C_START
    from sfuq.analyses import analyses as registered
    from sfuq.analyses import regional

    sections: dict[str, float] = defaultdict(float)
    tasks: dict[str, list] = defaultdict(lambda: [0, 0.0])

    def timed(fn, key):
        def wrapper(*args, **kwargs):
            t = time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                sections[key] += time.thread_time() - t
        return wrapper

    for a in registered():
        a.section = timed(a.section, f"{a.name}.section")
        a.merge = timed(a.merge, f"{a.name}.merge")
    salib_task = regional._salib_task

    def task(t):
        c = time.thread_time()
        try:
            return salib_task(t)
        finally:
            tasks[t[0]][0] += 1
            tasks[t[0]][1] += time.thread_time() - c

    regional._salib_task = task
    c0, w0 = time.process_time(), time.perf_counter()
    paths = report.build_report(sys.argv[1], out=sys.argv[2], n_jobs=1, figures=False)
    print(json.dumps({
        "import_cpu_s": imported,
        "build_cpu_s": time.process_time() - c0,
        "build_wall_s": time.perf_counter() - w0,
        "sections_cpu_s": dict(sections),
        "salib_tasks": {k: {"n": n, "cpu_s": s} for k, (n, s) in tasks.items()},
        "failures": paths["failures"],
    }))


if __name__ == "__main__":
    main()
