"""Shared set-up of the tests: fixtures that several test modules would otherwise repeat."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import pytest

# not a module of doctests: --doctest-modules would import it a second time as "conftest",
# which docs/conftest.py already is
# heavy_ceilings.py: a toy analysis plug-in that registers itself on import (test_analyses_registry)
collect_ignore = ["conftest.py", "heavy_ceilings.py"]

# The test files that take longest, longest first, as measured in CPU seconds per file (the
# test process and the processes it starts, summed over the file's tests and fixtures;
# wall times mislead on a loaded machine): `make test` runs them first, so that with whole
# files per test process (`--dist loadfile --no-loadscope-reorder`) no long file starts last
# while the other process sits idle. Only the order changes: every test runs, and within a
# file in its own order. A file not listed (each under 4 CPU seconds) runs after these, in
# collection order.
LONGEST_FIRST = (
    "tests/test_reductions.py",
    "tests/test_report.py",
    "tests/test_locks.py",
    "tests/test_planets_run.py",
    "tests/test_faults.py",
    "tests/test_envelope.py",
    "tests/test_shapley_run.py",
    "tests/test_determinism.py",
    "tests/test_boundaries.py",
    "tests/test_model.py",
    "tests/test_conformance.py",
    "tests/test_compare.py",
    "tests/test_runner.py",
    "tests/test_ascent.py",
    "tests/test_docs.py",
    "tests/test_properties.py",
    "tests/test_hostile_results.py",
    "tests/test_analyses_registry.py",
    "tests/test_merged_reductions.py",
    "tests/test_cli_solve_ascent.py",
    "tests/test_regional.py",
    "tests/test_layers.py",
    "tests/test_priors.py",
    "tests/test_cli_solve_radius.py",
    "tests/test_flagship.py",
    "tests/test_shapley.py",
    "tests/test_reproduce.py",
)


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
