"""Shared set-up of the tests: fixtures that several test modules would otherwise repeat."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

# not a module of doctests: --doctest-modules would import it a second time as "conftest",
# which docs/conftest.py already is
collect_ignore = ["conftest.py"]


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
    """A copy of the results in ``out`` as sfuq stored them before it kept per-chunk
    reductions: no reduction files, and none recorded in the manifest, so that a report reduces
    the stored points."""
    shutil.copytree(out, dest)
    path = dest / "manifest.json"
    m = json.loads(path.read_text())
    for rec in m["runs"].values():
        rec.pop("reductions", None)
        for c in rec["chunks"].values():
            c["files"].pop("reductions", None)
    path.write_text(json.dumps(m))
    for f in dest.glob("runs/*/chunk-*.npz"):
        f.unlink()
    return dest


@pytest.fixture(scope="session")
def without_reductions():
    """``without_reductions(out, dest) -> dest``: copy results, leaving the reductions out."""
    return _without_reductions
