"""Run the examples of the documentation pages (sybil), so that what they show is what sfuq does.

* Blocks fenced as ``python`` run in order, sharing one namespace per page, from the
  repository's root.
* Blocks fenced as ``console`` are terminal sessions: each ``$ `` line is a command (a line
  ending in ``\\`` continues on the next), and the lines after it are its expected output,
  compared as doctest does with ``ELLIPSIS`` (``...`` stands for any text, e.g. a timing) and
  ``NORMALIZE_WHITESPACE`` (a long line may be wrapped). ``sfuq ...`` runs :func:`sfuq.cli.main`
  in this process, its standard output and error both captured; any other command runs in
  bash. A command that exits with a status other than 0 must show ``[exit status N]`` as the
  last line of its output. The commands of a page run in its sandbox: a temporary directory
  holding copies of ``priors/``, ``studies/`` and ``planets/``, so that they write nothing into
  the repository.
* A ``toml`` block right after the comment ``<!-- file: PATH -->`` is written to PATH in the
  sandbox, for the console blocks after it to use.

Shell and TOML blocks without these markers are not run here (``tests/test_docs.py`` parses
every ``sfuq`` command line of the pages).
"""

import contextlib
import doctest
import io
import os
import re
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

from sybil import Region, Sybil
from sybil.parsers.markdown import CodeBlockParser, PythonCodeBlockParser, SkipParser

ROOT = Path(__file__).resolve().parent.parent
collect_ignore = ["scripts"]

SANDBOX_DIRS = ("priors", "studies", "planets")
"""The repository's input directories copied into a page's sandbox."""

_CHECKER = doctest.OutputChecker()
_FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _enter_root(namespace):
    namespace["_cwd"] = os.getcwd()
    os.chdir(ROOT)


def _leave_root(namespace):
    os.chdir(namespace["_cwd"])
    sandbox = namespace.pop("_sandbox", None)
    if sandbox is not None:
        shutil.rmtree(sandbox, ignore_errors=True)


def _sandbox(namespace) -> Path:
    """The page's sandbox, made at its first use."""
    if "_sandbox" not in namespace:
        sandbox = Path(tempfile.mkdtemp(prefix="sfuq-docs-"))
        for name in SANDBOX_DIRS:
            shutil.copytree(ROOT / name, sandbox / name)
        namespace["_sandbox"] = sandbox
    return namespace["_sandbox"]


def _session(text: str) -> list[tuple[str, str]]:
    """(command, expected output) pairs of a console block."""
    pairs: list[list[str]] = []
    continued = False
    for line in text.splitlines():
        if continued:
            pairs[-1][0] = pairs[-1][0][:-1] + line.strip()
        elif line.startswith("$ "):
            pairs.append([line[2:].strip(), ""])
        elif not pairs:
            raise ValueError(f"a console block must start with a `$ ` command: {line!r}")
        else:
            pairs[-1][1] += line + "\n"
        continued = pairs[-1][0].endswith("\\") if pairs else False
    return [(c, out) for c, out in pairs]


def _run(command: str, cwd: Path) -> str:
    """What ``command`` prints (standard output and error), run in ``cwd``."""
    if command.startswith("sfuq "):
        from sfuq.cli import main

        if re.search(r"[|;&<>`$]", command):
            raise ValueError(f"an sfuq command of a page runs in-process, without a shell: "
                             f"{command!r}")
        out = io.StringIO()
        here = os.getcwd()
        os.chdir(cwd)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
                try:
                    status = main(shlex.split(command)[1:])
                except SystemExit as exc:  # argparse: --help, or bad arguments
                    status = exc.code
        finally:
            os.chdir(here)
        text = out.getvalue()
    else:
        proc = subprocess.run(["bash", "-c", command], cwd=cwd, capture_output=True,
                              text=True, timeout=120, check=False)
        text, status = proc.stdout + proc.stderr, proc.returncode
    if status:
        text += ("" if not text or text.endswith("\n") else "\n") + f"[exit status {status}]\n"
    return text


def _evaluate_console(example):
    sandbox = _sandbox(example.namespace)
    for command, want in _session(example.parsed):
        got = _run(command, sandbox)
        if not _CHECKER.check_output(want, got, _FLAGS):
            return f"$ {command}\n--- expected:\n{want}--- got:\n{got}"
    return None


_FILE_BLOCK = re.compile(r"^<!-- file: (?P<path>[\w./-]+) -->\n+```toml\n(?P<body>.*?)^```$",
                         re.MULTILINE | re.DOTALL)


def _write_file(example):
    rel, body = example.parsed
    if rel.startswith("/") or ".." in Path(rel).parts:
        return f"a file block writes inside the sandbox only, not to {rel}"
    path = _sandbox(example.namespace) / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(body)
    return None


def _file_blocks(document):
    for m in _FILE_BLOCK.finditer(document.text):
        yield Region(m.start(), m.end(), (m["path"], m["body"]), _write_file)


pytest_collect_file = Sybil(
    parsers=[PythonCodeBlockParser(), CodeBlockParser("console", _evaluate_console),
             _file_blocks, SkipParser()],
    patterns=["*.md"],
    setup=_enter_root,
    teardown=_leave_root,
).pytest()
