"""Shared set-up of the tests: fixtures that several test modules would otherwise repeat."""

from __future__ import annotations

import importlib.util
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

# not a module of doctests: --doctest-modules would import it a second time as "conftest",
# which docs/conftest.py already is
# heavy_ceilings.py: a toy analysis plug-in that registers itself on import (test_analyses_registry)
collect_ignore = ["conftest.py", "heavy_ceilings.py"]

# The test files that take longest, longest first (the test process and the processes it starts,
# summed over the file's tests and fixtures; `pytest --cpu-per-file` prints these CPU seconds;
# wall times mislead on a loaded machine unless every file shares the same load): `make test`
# runs them first, so that with whole files per test process (`--dist loadfile
# --no-loadscope-reorder`) no long file starts last while the other process sits idle. Only
# the order changes: every test runs, and within a file in its own order. A file not listed
# (each under 3 CPU seconds) runs after these, in collection order. Measured with the
# numba models already compiled (see WARM_UP).
LONGEST_FIRST = (
    "tests/test_reductions.py",
    "tests/test_report.py",
    "tests/test_model_splits_large.py",
    "tests/test_locks.py",
    "tests/test_faults.py",
    "tests/test_model.py",
    "tests/test_figure_splits.py",
    "tests/test_model_splits.py",
    "tests/test_shapley_run.py",
    "tests/test_determinism.py",
    "tests/test_envelope.py",
    "tests/test_conformance.py",
    "tests/test_runner.py",
    "tests/test_modelform.py",
    "tests/test_docs.py",
    "tests/test_layers.py",
    "tests/test_compare_by_model.py",
    "tests/test_planets_run.py",
    "tests/test_properties.py",
    "tests/test_hostile_results.py",
    "tests/test_priors.py",
    "tests/test_compare.py",
    "tests/test_model_form_run.py",
    "tests/test_interpreted.py",
    "tests/test_boundaries.py",
    "tests/test_reproduce.py",
    "tests/test_summary.py",
    "tests/test_sobol_by_model.py",
    "tests/test_shapley.py",
    "tests/test_choice_splits.py",
    "tests/test_analyses_registry.py",
)


# The compiled models (numba, cached on disk next to their sources): on a clean clone, every
# process that calls one first compiles it: about a minute of CPU for the kernel, most of one
# for the optimal split and the integrated ascent. In a parallel run the test processes
# would each compile the same functions at the same time (and so would every worker process a
# test starts before the caches exist). So the main process of a parallel run compiles them
# once, before the test processes start, in processes side by side (one per group of
# entry points below), and every later process loads them. Groups whose caches are already
# there are skipped. Only the time changes: a test process still compiles whatever is missing.
WARM_UP = (
    # (the compiled functions the code compiles, as module.function of sfuq; the code)
    (("_kernel.solve_flat", "_kernel.ceiling_flat"),
     "from sfuq import envelope, model\n"
     "model.solve(1.0, 1.0)\n"
     "envelope.ceiling(1.0)\n"),
    (("_dvsplit.solve_flat", "_dvsplit.ceiling_flat", "_dvsplit.split_terms",
      "_ascent.solve_many", "_ascent.flight"),
     "from sfuq import ascent, dvsplit\n"
     "dvsplit.solve_optimal(1.0, 1.0)\n"
     "dvsplit.ceiling_optimal(1.0)\n"
     "dvsplit.optimal_split(9000.0, 2)\n"
     "ascent.solve_integrated(1.0, 1.0)\n"
     "ascent.fly(1.0, 1.0, 9000.0, 2)\n"),
    (("stats.delta._segments", "stats.delta._d_hat", "stats.sobol_sums.first_total_sums"),
     "import numpy as np\n"
     "from sfuq.stats import delta, sobol\n"
     "delta.fast_path_holds()\n"
     "sobol.salib_sobol_analyze({'num_vars': 2, 'names': ['a', 'b'], "
     "'bounds': [[0, 1], [0, 1]]}, np.random.default_rng(1).random(8 * 4), "
     "calc_second_order=False, num_resamples=10, conf_level=0.95, seed=1)\n"),
)


def _compiled(package: Path, functions) -> bool:
    """Whether numba's cache holds each of ``functions`` (``module.function``) of the package
    in ``package``, written after its source (an approximation of numba's own check, which
    compares the source's time stamp: a wrong guess only costs time). With
    ``NUMBA_CACHE_DIR`` set (the caches are elsewhere), never."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    for entry in functions:
        *path, module, name = entry.split(".")
        folder = package.joinpath(*path)
        try:
            source = (folder / f"{module}.py").stat().st_mtime
        except OSError:
            return False
        index = list((folder / "__pycache__").glob(f"{module}.{name}-*.nbi"))
        if not index or max(p.stat().st_mtime for p in index) < source:
            return False
    return True


def pytest_sessionstart(session):
    """In the main process of a parallel run (pytest-xdist, before it starts the test
    processes), compile the models that numba has not cached yet: see :data:`WARM_UP`."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    spec = importlib.util.find_spec("sfuq")  # finds the package without importing it
    if spec is None or not spec.submodule_search_locations:
        return
    package = Path(list(spec.submodule_search_locations)[0])
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
             for functions, code in WARM_UP if not _compiled(package, functions)]
    terminal = config.pluginmanager.get_plugin("terminalreporter")
    for proc in procs:
        _, err = proc.communicate()
        if proc.returncode and terminal is not None:  # the tests will show what fails
            lines = err.strip().splitlines()
            terminal.write_line("compiling the models before the tests failed: "
                                + (lines[-1] if lines else f"status {proc.returncode}"))


def pytest_addoption(parser):
    parser.addoption(
        "--cpu-per-file", action="store_true",
        help="print the CPU seconds of every test file (the test process and the processes it "
             "starts; what LONGEST_FIRST is ordered by), most first")


def _cpu_seconds() -> float:
    """CPU seconds of this process, of its children it has waited for, and of the children
    still running (the reusable worker pools)."""
    import psutil

    me = psutil.Process()
    t = me.cpu_times()
    total = t.user + t.system + t.children_user + t.children_system
    for child in me.children(recursive=True):
        try:
            c = child.cpu_times()
        except psutil.Error:
            continue
        total += c.user + c.system
    return total


class _CpuPerFile:
    """``--cpu-per-file``: the CPU time between the first tests of consecutive files, summed
    per file (fixtures and teardowns included) over the test processes."""

    def __init__(self, config):
        self.config = config
        self.file, self.start = None, 0.0
        self.seconds: dict[str, float] = {}

    def _switch(self, name):
        now = _cpu_seconds()
        if self.file is not None:
            self.seconds[self.file] = self.seconds.get(self.file, 0.0) + now - self.start
        self.file, self.start = name, now

    def pytest_runtest_logstart(self, nodeid, location):
        if hasattr(self.config, "workerinput") or not _xdist(self.config):
            name = nodeid.split("::")[0]
            if name != self.file:
                self._switch(name)

    def pytest_sessionfinish(self, session):
        if hasattr(self.config, "workerinput") or not _xdist(self.config):
            self._switch(None)
        if hasattr(self.config, "workerinput"):
            self.config.workeroutput["cpu_per_file"] = json.dumps(self.seconds)

    @pytest.hookimpl(optionalhook=True)
    def pytest_testnodedown(self, node, error):
        for name, v in json.loads(getattr(node, "workeroutput", {}).get(
                "cpu_per_file", "{}")).items():
            self.seconds[name] = self.seconds.get(name, 0.0) + v

    def pytest_terminal_summary(self, terminalreporter):
        if hasattr(self.config, "workerinput"):
            return
        terminalreporter.section("CPU seconds per test file")
        for name, v in sorted(self.seconds.items(), key=lambda kv: -kv[1]):
            terminalreporter.write_line(f"{v:8.1f}  {name}")
        terminalreporter.write_line(f"{sum(self.seconds.values()):8.1f}  in all")


def _xdist(config) -> bool:
    return bool(getattr(config.option, "numprocesses", None))


def pytest_configure(config):
    if config.getoption("--cpu-per-file", False):
        config.pluginmanager.register(_CpuPerFile(config), "cpu-per-file")


def pytest_collection_modifyitems(config, items):
    """Put the files of :data:`LONGEST_FIRST` first, in that order (a stable sort: the rest
    keeps its order)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}

    def key(item) -> int:
        try:
            name = Path(str(item.path)).resolve().relative_to(config.rootpath).as_posix()
        except ValueError:
            return len(rank)
        return rank.get(name, len(rank))

    items.sort(key=key)


class Cli:
    """``sfuq.cli.main`` run in this process: ``sfuq_cli(argv) -> (status, stdout, stderr)``,
    argparse's errors (SystemExit) counting as statuses."""

    def __init__(self, capsys):
        self.capsys = capsys

    def __call__(self, argv) -> tuple[int, str, str]:
        from sfuq import cli

        try:
            status = cli.main([str(a) for a in argv])
        except SystemExit as exc:
            status = exc.code
        cap = self.capsys.readouterr()
        return status, cap.out, cap.err

    @staticmethod
    def one_line(err: str) -> str:
        """The one line of an error message on stderr (no traceback, nothing else)."""
        lines = [ln for ln in err.strip().splitlines() if ln.strip()]
        assert "Traceback" not in err, err
        assert len(lines) == 1, err
        return lines[0]


@pytest.fixture
def sfuq_cli(capsys) -> Cli:
    """The command line, run in-process (see :class:`Cli`)."""
    return Cli(capsys)


def _without_reductions(out: Path, dest: Path) -> Path:
    """A copy of the results in ``out`` whose stored reductions are recorded as of another
    version of every analysis (version 0, which none has), so that a report reduces the stored
    points instead, as it does after an analysis changed what it stores."""
    shutil.copytree(out, dest)
    path = dest / "manifest.json"
    m = json.loads(path.read_text())
    for rec in m["runs"].values():
        rec["reductions"] = dict.fromkeys(rec.get("reductions") or {}, 0)
    path.write_text(json.dumps(m))
    return dest


@pytest.fixture(scope="session")
def without_reductions():
    """``without_reductions(out, dest) -> dest``: copy results whose stored reductions are of
    another version of the analyses."""
    return _without_reductions


def _texts_outside(fig) -> list[str]:
    """The sides of a drawn figure that its drawn artists (labels, tick labels, titles,
    legends, colour bars) reach past by more than a pixel: what a fixed layout would clip."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    fig.draw_without_rendering()  # the layout of a draw (text sizes, ticks), no pixels
    tight = fig.get_tightbbox(canvas.get_renderer())  # inches, drawn artists only
    w, h = fig.get_size_inches()
    px = 1.0 / fig.dpi
    out = [f"{side} by {v:.2f} in" for side, v in (("left", -tight.x0), ("bottom", -tight.y0),
                                                    ("right", tight.x1 - w),
                                                    ("top", tight.y1 - h)) if v > px]
    if out:  # name the artists that reach past the edges
        r = canvas.get_renderer()
        for a in fig.get_children():
            for c in [a, *getattr(a, "get_children", list)()]:
                try:
                    bb = c.get_tightbbox(r)
                except (AttributeError, TypeError):
                    continue
                if bb is not None and (bb.x0 < -1 or bb.y0 < -1 or bb.x1 > w * fig.dpi + 1
                                       or bb.y1 > h * fig.dpi + 1):
                    label = getattr(c, "get_text", getattr(c, "get_label", lambda: ""))()
                    out.append(f"{type(c).__name__} {label!r}")
    return out


@pytest.fixture
def texts_inside():
    """``texts_inside(fig)`` asserts that no text of the figure is cut by its edges."""

    def check(fig):
        outside = _texts_outside(fig)
        assert not outside, f"the figure cuts what is drawn past its edges: {outside}"
        return fig

    return check


def _checked_report(study_dir, out=None, *, save: bool = False, **options):
    """Build the report of ``study_dir`` (into ``out``, default the results directory) with
    every figure drawn in this process and checked by :func:`_texts_outside`; with ``save``
    the figures are written too and the report is complete (its HTML embeds them), otherwise
    they are only drawn and no HTML is written. Returns (the result of ``build_report``, the
    names of the figures drawn, the figures cut with what cuts them)."""
    import sfuq.report as report
    from sfuq import storage

    drawn, cut = [], []

    def draw(job):
        path, fn, args, kwargs, dpi = job
        drawn.append(Path(path).name)
        fig = fn(*args, **kwargs)
        outside = _texts_outside(fig)
        if outside:
            cut.append(f"{Path(path).name}: the figure cuts what is drawn past its edges: "
                       f"{outside}")
        if save:
            buf = io.BytesIO()
            fig.savefig(buf, dpi=dpi, format="png")
            storage.write_file(path, buf.getvalue(), fsync=False)  # as the report's _draw
        return path

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report, "_draw", draw)
        if not save:
            mp.setattr(report.Report, "html", lambda self, title: "")
        result = report.build_report(study_dir, out, n_jobs=1, **options)
    return result, drawn, cut


@pytest.fixture(scope="session")
def checked_report():
    """``checked_report(study_dir, out=None, *, save=False, **build_report_options) ->
    (result, drawn, cut)``: a report whose figures are drawn in this process, each checked
    for text cut by its edges (see :func:`_checked_report`); session-scoped, so that a
    module-scoped fixture can build one report that several tests read (the figures are
    the costliest part of a report)."""
    return _checked_report


@pytest.fixture
def report_figures_inside():
    """``report_figures_inside(study_dir, out, **build_report_options) -> names``: build the
    report with every figure drawn in this process and checked by ``texts_inside``; asserts
    that none is cut and returns the names of the figures drawn."""

    def build(study_dir, out, **options):
        _, drawn, cut = _checked_report(study_dir, out, **options)
        assert not cut, cut
        return drawn

    return build
