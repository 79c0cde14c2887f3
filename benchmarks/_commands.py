"""Start-up of the command line: ``sfuq --help``, ``sfuq run --help``, an argument error and
``sfuq solve`` of one vehicle, each a fresh process timed from outside, against the same command
of a baseline version of sfuq in the same run (the two alternate, A B A B ..., so that a noisy
spell hits both alike).

The baseline is the source tree named by ``SFUQ_BENCH_BASELINE``: a directory holding the
package (``.../src``, as on ``PYTHONPATH``) or a git revision of this repository (extracted with
``git archive`` into a temporary directory; its compile cache is filled at the warm-up, which is
not timed). Without it the figures are this version's alone.

Targets: 0.3 s for the help and the argument error, 0.6 s for one vehicle with a warm compile
cache (a warm-up run of each command comes first).

A cache load of the compiled kernel cannot be faster than numba itself: a fresh interpreter
importing numba and initializing its CPU target (``FLOOR``: the implementation registries, which
import ``scipy.linalg``, and the entry points of numba extensions). One vehicle of the budget
model therefore runs the kernel's own source interpreted (:mod:`sfuq._jit`), without numba, in
milliseconds. The floor is still timed in the same rounds as ``sfuq solve`` (this version's,
alternating): the figure ``sfuq solve / numba floor`` is below 1 when the command no longer
waits for numba, and a baseline that loads the compiled kernel sits above it (its modules, the
cache load of ``solve_flat`` and the vehicle on top of the floor). The figure ``sfuq solve /
numpy floor``, against a fresh interpreter importing numpy alone (``NUMPY_FLOOR``), says how
much is left to sfuq now: its modules, the kernel's source and the vehicle.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import ROOT, Figure

ENTRY = "import sys; from sfuq.cli import main; sys.exit(main())"
"""What the ``sfuq`` script runs."""

COMMANDS: tuple[tuple[str, tuple[str, ...], int, float], ...] = (
    ("sfuq --help", ("--help",), 0, 0.3),
    ("sfuq run --help", ("run", "--help"), 0, 0.3),
    ("sfuq run (argument error: no study)", ("run",), 2, 0.3),
    ("sfuq solve --mass 1 --pressure 1", ("solve", "--mass", "1", "--pressure", "1"), 0, 0.6),
)
"""(figure name, arguments, expected exit status, target [s])."""

FLOOR = ("import numba; from numba.core.registry import cpu_target; "
         "cpu_target.target_context.refresh()")
"""numba's own start-up before a compiled function can be loaded from the cache."""
NUMPY_FLOOR = "import numpy, numpy.ma"
"""What one interpreted vehicle cannot start without: numpy (and its masked arrays, in which
a solution's missing values are kept)."""


def _baseline(tmp: Path) -> Path | None:
    """The baseline's source directory (see the module docstring), or None."""
    spec = os.environ.get("SFUQ_BENCH_BASELINE")
    if not spec:
        return None
    path = Path(spec)
    if (path / "sfuq" / "cli.py").is_file():
        return path
    if (path / "src" / "sfuq" / "cli.py").is_file():
        return path / "src"
    archive = tmp / "baseline.tar"
    with archive.open("wb") as fh:
        subprocess.run(["git", "-C", str(ROOT), "archive", spec, "src"], stdout=fh, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(tmp / "baseline", filter="data")
    return tmp / "baseline" / "src"


def _once(src: Path, argv: tuple[str, ...], status: int, cwd: Path, code: str = ENTRY) -> float:
    env = {**os.environ, "PYTHONPATH": str(src)}
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                         env=env, cwd=cwd, check=False)
    wall = time.perf_counter() - t0
    if res.returncode != status:
        raise RuntimeError(f"sfuq {' '.join(argv)} with {src}: exit {res.returncode}, "
                           f"expected {status}:\n{res.stderr[-2000:]}")
    return wall


def bench_commands(cfg: dict) -> tuple[list[Figure], dict]:
    """Each command of :data:`COMMANDS` in fresh processes, this version and the baseline in
    turn; medians."""
    repeats = max(3, 2 * cfg["repeats"] - 1)
    figs, detail = [], {}
    with tempfile.TemporaryDirectory(prefix="sfuq-bench-commands-") as d:
        tmp = Path(d)
        base = _baseline(tmp)
        trees = {"this": ROOT / "src", **({"baseline": base} if base is not None else {})}
        detail["baseline"] = os.environ.get("SFUQ_BENCH_BASELINE")
        for name, argv, status, target in COMMANDS:
            floor = argv[0] == "solve"
            times: dict[str, list[float]] = {k: [] for k in trees}
            if floor:
                times["numba floor"] = []
                times["numpy floor"] = []
            for src in trees.values():  # warm-up: bytecode and the compile cache
                _once(src, argv, status, tmp)
            for _ in range(repeats):
                for k, src in trees.items():
                    times[k].append(_once(src, argv, status, tmp))
                if floor:
                    times["numba floor"].append(_once(ROOT / "src", (), 0, tmp, FLOOR))
                    times["numpy floor"].append(_once(ROOT / "src", (), 0, tmp, NUMPY_FLOOR))
            med = {k: float(np.median(v)) for k, v in times.items()}
            detail[name] = {"seconds": times, "median_s": med}
            note = (f"baseline {med['baseline']:.2f} s ({med['this'] / med['baseline']:.2f}x)"
                    if "baseline" in med else "no baseline (SFUQ_BENCH_BASELINE unset)")
            figs.append(Figure(f"start-up: {name}", med["this"], "s", target, better="lower",
                               note=note))
            if floor:
                ratio = float(np.median(np.divide(times["this"], times["numba floor"])))
                figs.append(Figure(f"start-up: {name} / numba floor", ratio, "x",
                                   note=f"numba floor {med['numba floor']:.2f} s (import numba "
                                        "and its CPU target, in the same rounds)"))
                ratio = float(np.median(np.divide(times["this"], times["numpy floor"])))
                figs.append(Figure(f"start-up: {name} / numpy floor", ratio, "x",
                                   note=f"numpy floor {med['numpy floor']:.2f} s (import numpy "
                                        "and numpy.ma, in the same rounds)"))
        if base is not None and base.is_relative_to(tmp):
            shutil.rmtree(base, ignore_errors=True)
    return figs, detail


def register(benchmarks: dict[str, Any]) -> None:
    """Add the ``commands`` benchmark to the suite's table."""
    benchmarks["commands"] = bench_commands
