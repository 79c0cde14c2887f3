"""The study report: every table and figure of the analyses, built from stored results only.

:func:`build_report` reads ``reports/<study>/manifest.json`` and the stored runs (through
:func:`sfuq.results.load_run`, or an injected loader), runs every analysis of
:mod:`sfuq.analyses` that reads one of them, and writes

* ``report.md`` (figures linked from ``figures/``) and a self-contained ``report.html`` (figures
  embedded as base64 PNG);
* ``tables/*.csv`` (every table, full precision; launch masses in tonnes) and
  ``figures/*.png``.

Nothing here runs the model. Stored results are read from verified data only: a study whose
files do not match its manifest, one that a run is writing, and one that did not complete
(unless a partial report is asked for) are refused before anything is built. A run that is
missing or unreadable otherwise gives a note in the report instead of an error; only a
directory with no usable run at all is an error.

Analysis options come from the function arguments, else from the study's ``[analyses]`` table
(recorded in the manifest), else from the defaults: ``n_boot`` (1000), ``num_resamples`` (100),
``conf_level`` (0.95), ``convergence_target`` (0.05), ``ceiling_clip`` (the upper bound of the
ceiling search recorded in the manifest's ``ceiling_search``, else
:data:`sfuq.envelope.MASS_SEARCH_RANGE`; used as the value of a censored ceiling in the Sobol'
analysis) and ``sobol_nonfinite`` (a table of output name -> rule, see
:func:`sfuq.stats.nonfinite.check_finite`). The sensitivity map clips its output at the ``cap``
recorded for the ``sensitivity_map`` run (see
:class:`sfuq.runs.sensitivity_map.SensitivityMapRun`). Random numbers: one SeedSequence from
``rng`` (default: the study's seed), with one child per analysis, so a report is reproducible.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import __version__, storage
from .analyses import analyses as registered
from .analyses import summary_builders
from .analyses.base import ReportContext, unprefixed
from .analyses.common import fmt
from .analyses.regional import warm_delta
from .analyses.sobol import convergence_blocks, rules_lines
from .conventions import ANALYSIS_DEFAULTS as _DEFAULTS
from .conventions import resolve_jobs
from .errors import SfuqError
from .figstyle import save_png
from .integrity import results_directory, verified_studies
from .results import iter_chunk_tables, iter_reductions, load_run, numpy_columns
from .scenario import priors_blocks
from .storage import FIGURES_DIR, REPORT_HTML, REPORT_MD, TABLES_DIR, StoredFileError

__all__ = ["build_report", "Report", "execution_order", "make_parallel", "merged_state", "run_info"]


# --------------------------------------------------------------------------------------------
# Document model: a list of blocks rendered to Markdown and to HTML


class Report:
    """A report under construction: headings, paragraphs, tables, figures and code blocks.

    Parameters
    ----------
    out : pathlib.Path
        Output directory; tables go to ``out/tables``, figures to ``out/figures``.
    dpi : int
        Resolution of the PNG figures.
    figures : bool
        Whether to render figures (False: tables only, much faster).
    """

    def __init__(self, out: Path, dpi: int = 110, figures: bool = True, workers=None, *,
                 clear: bool = True):
        self.out = out
        self.workers = workers
        self.dpi = dpi
        self.with_figures = figures
        self.blocks: list[tuple] = []
        self.jobs: list[tuple] = []
        self.tables: dict[str, Path] = {}
        self.figures: dict[str, Path] = {}
        for sub, pattern in ((TABLES_DIR, "*.csv"), (FIGURES_DIR, "*.png")):
            storage.make_directory(out / sub)  # not through a symbolic link
            # a rebuilt report must not carry tables or figures of an earlier build
            for stale in (out / sub).glob(pattern) if clear else ():
                stale.unlink()

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("heading", level, text))

    def para(self, text: str) -> None:
        self.blocks.append(("para", text))

    def bullets(self, items: list[str]) -> None:
        if items:
            self.blocks.append(("bullets", list(items)))

    def findings(self, items: list[tuple[str, tuple[str, ...]]]) -> None:
        """A numbered list of findings, each ``(sentence, refs)`` with the names of the
        figures and tables that show it (linked in both renderings; a name that is neither a
        figure nor a table of the report when it is rendered is left out)."""
        if items:
            self.blocks.append(("findings", [(t, tuple(r)) for t, r in items]))

    def _refs(self, refs: tuple[str, ...]) -> list[tuple[str, str]]:
        """(kind, name) of the refs that exist: a figure first, else a table."""
        out = []
        for name in dict.fromkeys(refs):
            if name in self.figures:
                out.append(("figure", name))
            elif name in self.tables:
                out.append(("table", name))
        return out

    def code(self, text: str, lang: str = "") -> None:
        self.blocks.append(("code", text, lang))

    def table(self, name: str, df: pd.DataFrame, caption: str, *,
              shown: pd.DataFrame | bool | None = None) -> None:
        """Save ``df`` to ``tables/<name>.csv``; show ``shown`` (default ``df``; False: only
        a link to the CSV)."""
        path = self.out / TABLES_DIR / f"{name}.csv"
        storage.write_file(path, df.to_csv(index=False), fsync=False)
        self.tables[name] = path
        if shown is False:
            self.blocks.append(("tablelink", name, len(df), caption))
            return
        view = df if shown is None or shown is True else shown
        self.blocks.append(("table", name, view, caption))

    def figure(self, name: str, fn: Callable[..., Any], args: tuple, caption: str,
               **kwargs: Any) -> None:
        """Ask for ``figures/<name>.png``, drawn by ``fn(*args, **kwargs)`` (a function
        returning a matplotlib Figure) on the report's workers when it has them (``workers``),
        while the report goes on; :meth:`render` waits for every figure."""
        if not self.with_figures:
            return
        path = self.out / FIGURES_DIR / f"{name}.png"
        job = (str(path), fn, tuple(args), dict(kwargs), self.dpi)
        self.jobs.append(self.workers.submit(_draw, job) if self.workers is not None else job)
        self.figures[name] = path
        self.blocks.append(("figure", name, path, caption))

    def extend(self, other: Report) -> None:
        """Append ``other``'s blocks, figures being drawn and files after this report's."""
        self.blocks += other.blocks
        self.jobs += other.jobs
        self.tables.update(other.tables)
        self.figures.update(other.figures)

    def render(self, parallel: Callable[[Callable, list], list] | None = None) -> None:
        """Draw every figure not yet drawn and wait for those being drawn."""
        jobs, self.jobs = self.jobs, []
        pending = [j for j in jobs if isinstance(j, tuple)]
        if pending:
            (parallel or (lambda fn, ts: [fn(t) for t in ts]))(_draw, pending)
        for j in jobs:
            if not isinstance(j, tuple):
                j.result()

    # rendering ---------------------------------------------------------------------------

    def markdown(self) -> str:
        lines: list[str] = []
        for b in self.blocks:
            kind = b[0]
            if kind == "heading":
                lines += ["#" * b[1] + " " + b[2], ""]
            elif kind == "para":
                lines += [b[1], ""]
            elif kind == "bullets":
                lines += [f"- {item}" for item in b[1]] + [""]
            elif kind == "findings":
                for i, (text, refs) in enumerate(b[1], 1):
                    links = [f"[{k.capitalize()} {n}]"
                             f"({'figures' if k == 'figure' else 'tables'}/{n}."
                             f"{'png' if k == 'figure' else 'csv'})" for k, n in self._refs(refs)]
                    lines.append(f"{i}. {text}" + (f" ({'; '.join(links)})" if links else ""))
                lines.append("")
            elif kind == "code":
                lines += [f"```{b[2]}", b[1].rstrip("\n"), "```", ""]
            elif kind == "table":
                lines += [f"*Table ({b[1]}).* {b[3]} [CSV](tables/{b[1]}.csv)", ""]
                lines += _md_table(b[2]) + [""]
            elif kind == "tablelink":
                lines += [f"*Table ({b[1]}).* {b[3]} {b[2]} rows: "
                          f"[tables/{b[1]}.csv](tables/{b[1]}.csv)", ""]
            elif kind == "figure":
                lines += [f"![{b[3]}](figures/{b[1]}.png)", "", f"*Figure ({b[1]}).* {b[3]}", ""]
        return "\n".join(lines)

    def html(self, title: str) -> str:
        e = html.escape
        body: list[str] = []
        for b in self.blocks:
            kind = b[0]
            if kind == "heading":  # `code` spans as <code>, never literal backticks
                body.append(f"<h{b[1]}>{_inline_html(b[2])}</h{b[1]}>")
            elif kind == "para":
                body.append(f"<p>{_inline_html(b[1])}</p>")
            elif kind == "bullets":
                body.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b[1])
                            + "</ul>")
            elif kind == "findings":
                items = []
                for text, refs in b[1]:
                    links = [f"<a href='#{k}-{e(n)}'>{k.capitalize()} {e(n)}</a>"
                             for k, n in self._refs(refs)]
                    items.append(f"<li>{_inline_html(text)}"
                                 + (f" ({'; '.join(links)})" if links else "") + "</li>")
                body.append("<ol class='findings'>" + "".join(items) + "</ol>")
            elif kind == "code":
                body.append(f"<pre><code>{e(b[1])}</code></pre>")
            elif kind == "table":
                body.append(
                    f"<figure class='table' id='table-{e(b[1])}'><figcaption><b>Table "
                    f"({e(b[1])}).</b> {_inline_html(b[3])} <a href='tables/{e(b[1])}.csv'>CSV"
                    f"</a></figcaption><div class='scroll'>{_html_table(b[2])}</div></figure>"
                )
            elif kind == "tablelink":
                body.append(f"<p><b>Table ({e(b[1])}).</b> {_inline_html(b[3])} {b[2]} rows: "
                            f"<a href='tables/{e(b[1])}.csv'>tables/{e(b[1])}.csv</a></p>")
            elif kind == "figure":
                data = base64.b64encode(Path(b[2]).read_bytes()).decode("ascii")
                body.append(
                    f"<figure id='figure-{e(b[1])}'><img alt='{e(b[3])}' "
                    f"src='data:image/png;base64,{data}'/>"
                    f"<figcaption><b>Figure ({e(b[1])}).</b> {_inline_html(b[3])}"
                    "</figcaption></figure>"
                )
        style = (
            "body{font-family:system-ui,sans-serif;max-width:72rem;margin:2rem auto;"
            "padding:0 1rem;line-height:1.45;color:#222}"
            "table{border-collapse:collapse;font-size:0.85rem;margin:0.5rem 0}"
            "td,th{border:1px solid #ccc;padding:0.2rem 0.45rem;text-align:left;"
            "vertical-align:top}"
            "td.num,th.num{text-align:right;white-space:nowrap;"
            "font-variant-numeric:tabular-nums}"
            "td.text{min-width:10ch}th{background:#f2f2f2}"
            "img{max-width:100%}figure{margin:1.2rem 0}"
            "div.scroll{overflow-x:auto;max-width:100%}"
            "pre{background:#f6f6f6;padding:0.6rem;"
            "overflow-x:auto;font-size:0.8rem}figcaption{font-size:0.9rem;color:#444}"
            "ol.findings li{margin:0.35rem 0}"
            "h1 code,h2 code,h3 code{font-size:0.9em}"
        )
        return (
            "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{e(title)}</title><style>{style}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n"
        )


def _inline_html(text: str) -> str:
    """Escape text and turn Markdown `code` spans into <code>."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _draw(job: tuple) -> str:
    """Draw and save one figure (runs in a worker process), as a new file
    (:func:`sfuq.storage.write_file`)."""
    path, fn, args, kwargs, dpi = job
    fig = fn(*args, **kwargs)
    buf = io.BytesIO()
    save_png(fig, buf, dpi)
    storage.write_file(path, buf.getvalue(), fsync=False)
    return path


_fmt = fmt

_NUMBER = re.compile(r"^[-+]?(\d[\d,]*\.?\d*|\.\d+)(e[-+]?\d+)?( ± [-+]?[\d.]+(e[-+]?\d+)?)?"
                     r"( - [-+]?[\d.]+(e[-+]?\d+)?)?%?$|^-?inf$|^-$|^$")


def _numeric_column(cells: list[str]) -> bool:
    """Whether a column of formatted cells holds numbers (plain, ``a ± b``, ``a - b``
    intervals, ``inf``, ``-`` for none), to be right-aligned."""
    return any(c not in ("", "-") for c in cells) and all(_NUMBER.match(c) for c in cells)


def _html_table(df: pd.DataFrame) -> str:
    """A table as HTML: text columns left-aligned, numeric ones right-aligned (class
    ``num``), every cell escaped."""
    e = html.escape
    cols = [str(c) for c in df.columns]
    cells = [[_fmt(v) for v in row] for row in df.itertuples(index=False)]
    kinds = ["num" if _numeric_column([r[j] for r in cells]) else "text"
             for j in range(len(cols))]
    head = "".join(f"<th class='{k}'>{e(c)}</th>" for c, k in zip(cols, kinds, strict=True))
    rows = "".join("<tr>" + "".join(f"<td class='{k}'>{e(v)}</td>"
                                    for v, k in zip(r, kinds, strict=True)) + "</tr>"
                   for r in cells)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"


def _md_table(df: pd.DataFrame) -> list[str]:
    if df.empty:
        return ["(empty)"]
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(_fmt(v).replace("|", "\\|") for v in row) + " |")
    return lines


# --------------------------------------------------------------------------------------------
# Inputs


def _default_loader() -> Callable[[Path, str, str], pd.DataFrame]:
    return load_run


def _read_manifest(study_dir: Path) -> tuple[dict[str, Any], str | None]:
    """The validated manifest (:func:`sfuq.storage.read_manifest`) and None, or ``{}`` and why
    there is none (results read through an injected loader need none)."""
    path = storage.manifest_path(study_dir)
    if not path.is_file():
        return {}, f"no {storage.MANIFEST_NAME} in {study_dir}"
    try:
        return storage.read_manifest(study_dir), None
    except (OSError, SfuqError) as exc:
        return {}, f"unreadable manifest ({exc})"


def _option(name: str, given, analyses: dict[str, Any]):
    if given is not None:
        return given
    return analyses.get(name, _DEFAULTS.get(name))


def _settings_table(manifest: dict[str, Any], study_dir: Path) -> pd.DataFrame:
    cfg = manifest.get("config", {})
    rows = [
        ("study", (manifest.get("study") or {}).get("name", cfg.get("name", study_dir.name))),
        ("study file", (manifest.get("study") or {}).get("path", "-")),
        ("status", manifest.get("status", "-")),
        ("seed", manifest.get("seed", cfg.get("seed", "-"))),
        ("staging rule", manifest.get("staging", cfg.get("staging", "-"))),
        ("sampled parameters", ", ".join((manifest.get("priors") or {}).get("sampled", [])
                                         or cfg.get("sampled", [])) or "-"),
        *([("prior overrides (--set)", ", ".join(cfg["prior_overrides"]))]
          if cfg.get("prior_overrides") else []),
        ("sfuq version (run)", manifest.get("sfuq_version", "-")),
        ("git commit (run)", manifest.get("git_commit") or "-"),
        ("created", manifest.get("created", "-")),
        ("updated", manifest.get("updated", "-")),
    ]
    for run, rc in (cfg.get("runs") or {}).items():
        desc = ", ".join(f"{k} = {_short(v)}" if k != "outputs" else  # [[sobol.outputs]]
                         f"outputs = [{', '.join(o.get('name', '?') for o in v)}]"
                         for k, v in rc.items())
        rows.append((f"run {run}", desc))
    return pd.DataFrame(rows, columns=["setting", "value"]).astype(str)


def _short(v: Any, n: int = 8) -> str:
    if isinstance(v, list) and len(v) > n:
        return f"[{_fmt(v[0])} ... {_fmt(v[-1])}] ({len(v)} values)"
    if isinstance(v, list):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    if isinstance(v, dict):  # e.g. a frontier's configuration
        return "{" + ", ".join(f"{k}: {_short(x)}" for k, x in v.items()) + "}"
    return _fmt(v) if isinstance(v, float) else str(v)


def _manifest_digest(manifest: dict[str, Any]) -> str:
    """The manifest as JSON with each run's per-chunk list replaced by a count."""
    m = json.loads(json.dumps(manifest))
    for rec in (m.get("runs") or {}).values():
        if isinstance(rec.get("chunks"), dict):
            rec["chunks"] = f"{len(rec['chunks'])} chunk records (see manifest.json)"
    return json.dumps(m, indent=1)


# --------------------------------------------------------------------------------------------
# Entry point



class Workers:
    """The report's worker processes: ``map`` for independent analyses, ``submit`` for
    figures, which are drawn while the next sections compute.

    ``n_jobs`` None or -1: all cores; 1: everything in this process. Results never depend on
    it: every task carries its own random generator.

    On Linux, from a process with no other thread, the workers are forked once this process
    has imported the analysis and plotting modules (:meth:`warm`), before it takes any lock,
    so that they start with those modules loaded (importing them again would cost each worker
    about a second of CPU); otherwise they are joblib's reusable loky workers.
    """

    def __init__(self, n_jobs: int | None):
        self.n = resolve_jobs(-1 if n_jobs is None else n_jobs, "n_jobs")
        self._executor = None
        self._owned = False

    def _pool(self):
        if self._executor is None:
            import sys
            import threading

            # fork only a process that has no other thread (the command line does not; a
            # notebook's kernel, or a program with a Dask client, does): a thread holding a
            # lock at the fork would leave it held for ever in the child
            if sys.platform.startswith("linux") and threading.active_count() == 1:
                import multiprocessing
                from concurrent.futures import ProcessPoolExecutor

                _warm_worker()  # the children inherit these modules
                # with "fork" every worker starts at the first task, before the pool's own
                # thread does
                self._executor = ProcessPoolExecutor(
                    self.n, mp_context=multiprocessing.get_context("fork"))
                self._owned = True
            else:
                self._executor = _loky_executor(self.n)
        return self._executor

    def warm(self) -> None:
        """Start the worker processes now (forked with the analysis and plotting modules
        loaded, or importing them), so that this start-up overlaps the caller's own work (the
        integrity check, the first merges) instead of delaying the first analysis. Call it
        before starting threads or taking locks."""
        if self.n > 1:
            pool = self._pool()
            for _ in range(self.n):
                pool.submit(_warm_worker)

    def close(self) -> None:
        """Stop the worker processes this object started (joblib's reusable ones stay)."""
        if self._executor is not None and self._owned:
            self._executor.shutdown(wait=True)
        self._executor = None

    def __call__(self, fn: Callable, tasks: list) -> list:
        """``[fn(t) for t in tasks]``, on the workers when there are several tasks."""
        if self.n <= 1 or len(tasks) < 2:
            return [fn(t) for t in tasks]
        return list(self._pool().map(fn, tasks))

    def submit(self, fn: Callable, task):
        """Start ``fn(task)``; returns an object whose ``result()`` waits for it."""
        if self.n <= 1:
            return _Done(fn(task))
        return self._pool().submit(fn, task)


def _loky_executor(n: int):
    """joblib's reusable loky executor with ``n`` workers, obtained the way the engine's loky
    backend obtains it (:func:`sfuq.runner._execute`: ``joblib.Parallel(n, backend="loky",
    max_nbytes=None)``), so that a run and a report in one process share one pool of workers:
    joblib replaces its pool whenever it is asked for one with other settings. Not a bare
    loky executor, which joblib could not reuse. max_nbytes=None: arrays travel pickled, no
    memory-mapped temporary files (which loky's resource tracker would report as leaked at
    exit)."""
    import multiprocessing
    import threading

    executor = None
    # joblib.Parallel runs in the calling process, with a warning, from a thread other than
    # the main one or from a daemonic process: there, a pool of the report's own
    if (threading.current_thread() is threading.main_thread()
            and not multiprocessing.current_process().daemon):
        from joblib import Parallel

        try:  # (joblib's private attributes: another version may name them otherwise)
            with Parallel(n_jobs=n, backend="loky", max_nbytes=None) as parallel:
                executor = getattr(getattr(parallel, "_backend", None), "_workers", None)
        except Exception:
            executor = None
    if executor is None:
        from joblib.executor import get_memmapping_executor

        executor = get_memmapping_executor(n, max_nbytes=None)
    return executor


def _warm_worker() -> None:
    """Import what the report's tasks need (the task of :meth:`Workers.warm`)."""
    import matplotlib.figure  # noqa: F401
    import scipy.stats  # noqa: F401
    import seaborn  # noqa: F401
    from SALib.analyze import delta, pawn, rsa  # noqa: F401

    warm_delta()  # its compiled code and its check against SALib



class _Done:
    def __init__(self, value):
        self.value = value

    def result(self):
        return self.value


def make_parallel(n_jobs: int | None) -> Workers:
    """The report's :class:`Workers`: call it as ``parallel(fn, tasks) -> list``."""
    return Workers(n_jobs)


SHARED_REDUCTIONS_BYTES = 64 << 20
"""Largest run (its stored reduction files, bytes) whose files the report reads once for all
the analyses that read them (:class:`SharedReductions`); a larger one is read by each analysis
in turn, one file at a time."""


class SharedReductions:
    """The reduction files of the runs that several analyses read: each file is checked and
    decoded once, its arrays handed to every analysis that reads the run (each gets only its
    own), and let go once the last of them has them.

    Parameters
    ----------
    study_dir : pathlib.Path
        The results directory.
    manifest : dict
        Its manifest.
    analyses : iterable of sfuq.analyses.base.Analysis
        The analyses the report merges.
    verified : bool
        The files were checked against the manifest already.
    """

    def __init__(self, study_dir: Path, manifest: dict, analyses, verified: bool):
        import threading

        self.study_dir, self.verified = study_dir, verified
        runs = manifest.get("runs") or {}
        users: dict[str, int] = {}
        for a in analyses:
            rec = runs.get(a.run) or {}
            if (rec.get("status", "complete") == "complete"
                    and (rec.get("reductions") or {}).get(a.name) == a.version):
                users[a.run] = users.get(a.run, 0) + 1
        self._users = {r: n for r, n in users.items()
                       if n > 1 and _reduction_bytes(runs.get(r) or {}) <= SHARED_REDUCTIONS_BYTES}
        self._files: dict[str, list] = {}
        self._locks = {r: threading.Lock() for r in self._users}

    def parts(self, run: str, name: str):
        """The arrays of analysis ``name`` in each reduction file of ``run`` (keys without the
        prefix), or None where the run is not shared (the caller reads it itself)."""
        if run not in self._locks:
            return None
        with self._locks[run]:
            if run not in self._files:
                self._files[run] = list(iter_reductions(self.study_dir, run,
                                                        verify=not self.verified))
            files = self._files[run]
            self._users[run] -= 1
            if not self._users[run]:
                del self._files[run]
        return [unprefixed(name, arrays) for arrays in files]


def _reduction_bytes(rec: dict) -> float:
    """The bytes of a run's stored reduction files (from its manifest record; inf where a
    record gives none)."""
    files = [c.get("files", {}).get(storage.REDUCTIONS)
             for c in (rec.get("chunks") or {}).values()]
    if rec.get(storage.MERGED) is not None:
        files.append(rec[storage.MERGED])
    total = 0.0
    for f in files:
        size = (f or {}).get("bytes")
        if not isinstance(size, int):
            return math.inf
        total += size
    return total


def merged_state(study_dir: Path, manifest: dict, analysis, loader=None, injected: bool = False,
                 verified: bool = False, shared: SharedReductions | None = None):
    """The merged reductions of one analysis of a stored study (as the report and
    ``sfuq compare`` read them): from the stored reduction files when they are of this
    analysis's version, else computed from the stored points chunk by chunk.

    Parameters
    ----------
    study_dir : pathlib.Path
        The results directory.
    manifest : dict
        Its manifest.
    analysis : sfuq.analyses.base.Analysis
        The analysis.
    loader : callable, optional
        ``loader(study_dir, run, table) -> DataFrame``, used when ``injected`` (whole tables
        instead of the stored chunks; see :func:`build_report`'s ``load_run``).
    injected : bool
        Read the tables through ``loader``.
    verified : bool
        The files were checked against the manifest already (not checked again).
    shared : SharedReductions, optional
        The reduction files read once for the analyses of a run (None: read here).

    Returns
    -------
    (state, source)
        The merged state and where it came from: ``"reductions"`` or ``"points"``.

    Raises
    ------
    sfuq.errors.SfuqError
        If the reductions are missing or of another version and no points were kept.
    """
    rec = (manifest.get("runs") or {}).get(analysis.run)
    info = run_info(manifest, analysis.run)
    stored = (rec or {}).get("reductions") or {}
    if not injected and stored.get(analysis.name) == analysis.version:
        parts = None if shared is None else shared.parts(analysis.run, analysis.name)
        if parts is None:
            parts = (unprefixed(analysis.name, arrays)
                     for arrays in iter_reductions(study_dir, analysis.run, verify=not verified,
                                                   analysis=analysis.name))
        return analysis.merge(iter(parts), info), "reductions"
    have = (rec or {}).get("tables") if rec is not None else list(analysis.tables)
    need = [t for t in analysis.tables if have is None or t in have]
    if not need:
        why = ("of another version" if analysis.name in stored else "missing")
        raise SfuqError(
            f"run {analysis.run!r}: the stored {analysis.name} reductions are {why} and the run "
            "kept no points to recompute them; run the study again with this sfuq version")
    if injected:  # whole tables through the caller's loader: one part

        cols = {t: numpy_columns(loader(study_dir, analysis.run, t)) for t in need}
        return analysis.merge(iter([analysis.reduce(cols, info)]), info), "points"

    parts = (analysis.reduce(cols, info) for cols in
             iter_chunk_tables(study_dir, analysis.run, need, analysis.columns,
                               verify=not verified))
    return analysis.merge(parts, info), "points"


def execution_order(analyses) -> list:
    """``analyses`` in the order the report starts their sections: by their ``cost_rank``
    (the ones that keep the workers busiest first: the Sobol' bootstraps, SALib's delta, the
    sensitivity-map cells), the unranked ones last in report order, each after the sections it
    reads (its ``after``).

    Raises
    ------
    RuntimeError
        If an analysis would start before one it reads (a section waiting for one that has not
        started could wait for ever).
    """
    listed = list(analyses)
    order = sorted(listed, key=lambda a: (a.cost_rank is None, a.cost_rank or 0,
                                          listed.index(a)))
    started: set[str] = set()
    names = {a.name for a in order}
    for a in order:
        late = [d for d in a.after if d in names and d not in started]
        if late:
            raise RuntimeError(f"analysis {a.name!r} would start before {late}, which it reads")
        started.add(a.name)
    return order


_LISTED = ("diagnostics", "rules")
"""Summary entries that several analyses append to (concatenated in report order)."""


@dataclass
class _SectionResult:
    """What one analysis gives the report: its section, notes, failures and summary
    entries."""

    body: Report
    notes: list = field(default_factory=list)
    failures: list = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    computed: bool = False
    source: str | None = None


def run_info(manifest: dict, run: str) -> dict:
    """The run's record in the manifest (without its chunk list), as an analysis's ``reduce``,
    ``merge`` and ``section`` receive it."""
    rec = dict((manifest.get("runs") or {}).get(run) or {})
    rec.pop("chunks", None)
    return rec


def build_report(
    study_dir,
    out=None,
    *,
    load_run: Callable[[Path, str, str], pd.DataFrame] | None = None,
    rng=None,
    n_boot: int | None = None,
    num_resamples: int | None = None,
    conf_level: float | None = None,
    convergence_target: float | None = None,
    dpi: int = 110,
    figures: bool = True,
    n_jobs: int | None = None,
    partial: bool = False,
    strict: bool = False,
) -> dict[str, Any]:
    """Build ``report.md`` and ``report.html`` from a study's stored results.

    With the stored results (no ``load_run``) the study is read from verified data only: under
    the directory's shared lock (refused while a run writes), every file the manifest records
    is checked against it before anything is built (:func:`sfuq.integrity.verified_for_report`).

    Every registered analysis (:data:`sfuq.analyses.ANALYSES`) whose run is stored merges that
    run's per-chunk reductions (or, where they are of another version of the analysis, reduces
    the stored points chunk by chunk) and writes its section; the model is never run.

    Parameters
    ----------
    study_dir : path-like
        Results directory ``reports/<study>`` (``manifest.json``, ``runs/<run>/...``).
    out : path-like, optional
        Output directory; default ``study_dir``.
    load_run : callable, optional
        ``load_run(study_dir, run, table) -> DataFrame``: read whole tables through this
        instead of the stored chunks and reductions (for tests and other storage).
    rng : None, int, SeedSequence or Generator
        Randomness of the bootstraps (SPEC 7); default the study's seed from the manifest (0 if
        none), so that rebuilding a report gives the same numbers.
    n_boot, num_resamples, conf_level, convergence_target : optional
        Analysis options; default from the study's ``[analyses]`` table, else 1000, 100, 0.95
        and 0.05.
    dpi : int
        Resolution of the PNG figures.
    figures : bool
        Render the figures (default); False writes the tables and text only.
    n_jobs : int, optional
        Worker processes for the independent analyses and the figures: k >= 1, or -1 for all
        cores (:data:`sfuq.conventions.JOBS_RULE`; default all cores; the numbers do not
        depend on it).
    partial : bool
        Accept a study whose status is ``running``, ``failed`` or ``interrupted``: its complete
        runs are analysed, and the report's first line says that it is partial and which runs
        are missing. Default: such a study is refused.
    strict : bool
        Fail a section on a model edge case it would otherwise list with a warning (the map's
        unexplained envelope disagreements, :meth:`sfuq.analyses.maps.Map.section`).

    Returns
    -------
    dict
        Paths ``markdown``, ``html``, ``tables`` and ``figures`` (directories), and
        ``failures``: the sections that could not be computed (empty when all were).

    Raises
    ------
    SfuqError
        If ``study_dir`` does not exist or holds no readable run; with the stored results also
        if a run is writing to it, if a file does not match the manifest (the first one is
        named) or if the study is incomplete and ``partial`` is False.
    """
    study_dir = results_directory(study_dir)
    parallel = make_parallel(n_jobs)
    parallel.warm()  # the workers start while the results are checked
    opts = dict(load_run=load_run, rng=rng, n_boot=n_boot, num_resamples=num_resamples,
                conf_level=conf_level, convergence_target=convergence_target, dpi=dpi,
                figures=figures, parallel=parallel, strict=strict)
    verify = load_run is None
    try:
        with verified_studies([study_dir], partial=partial, verify=verify) as (banner,):
            return _build_report(study_dir, out, banner, verified=verify, **opts)
    finally:
        parallel.close()


def _output_directory(study_dir: Path, out) -> Path:
    """The report's directory (default the study's), created, refusing links in it."""
    out = study_dir if out is None else Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for target in (REPORT_MD, REPORT_HTML, TABLES_DIR, FIGURES_DIR):  # before writing any
        storage.refuse_link(out / target)
    return out


def study_seed(manifest: dict) -> int:
    """The report's default seed: the study's (0 when it has none)."""
    seed = manifest.get("seed", (manifest.get("config") or {}).get("seed", 0))
    return seed if isinstance(seed, int) and seed >= 0 else 0


def _unread_notes(unread: list[str]) -> list[str]:
    """The notes on runs no analysis reads (a run kind without one): no section."""
    return [f"run `{r}` has no analysis in this sfuq: its tables are stored (see "
            "`sfuq verify`) but not analysed" for r in unread]


def report_options(analyses: dict, **given) -> dict[str, Any]:
    """The analysis options of a report: those given, else the study's ``[analyses]``, else
    :data:`sfuq.conventions.ANALYSIS_DEFAULTS`."""
    casts = {"n_boot": int, "num_resamples": int, "conf_level": float,
             "convergence_target": float}
    return {k: cast(_option(k, given[k], analyses)) for k, cast in casts.items()}


def _collect(present, results, notes, failures, summary, body, sources) -> int:
    """Append the sections' results in report order, each section led by its summary
    sentences (:func:`section_lines`); return how many were computed."""
    computed = 0
    for analysis, res in zip(present, results, strict=True):
        notes += res.notes
        failures += res.failures
        for k, v in res.summary.items():
            if k in _LISTED:
                summary.setdefault(k, []).extend(v)
            else:
                summary[k] = v
        computed += res.computed
        if res.source is not None:
            sources[analysis.run] = res.source
    for analysis, res in zip(present, results, strict=True):  # once every entry is in
        _lead(res.body, section_lines(analysis, summary, res.summary))
        body.extend(res.body)
    return computed


def section_lines(analysis, summary: dict, own: dict) -> list[str]:
    """The sentences a section opens with: the analysis's summary sentences
    (:meth:`~sfuq.analyses.base.Analysis.summary_lines`, from the whole report's ``summary``)
    and the non-finite rules its own entries (``own``) record."""
    lines = list(analysis.summary_lines(summary))
    rules = [*rules_lines(own), *own.get("rules", [])]
    if rules:
        lines.append("Non-finite rules applied: " + "; ".join(rules) + ".")
    return lines


def _lead(rep: Report, lines: list[str]) -> None:
    """Put ``lines`` as one paragraph right after the section's heading (its first block)."""
    if not lines:
        return
    text = " ".join(x if x.rstrip().endswith((".", "!", "?")) else x.rstrip() + "."
                    for x in lines)
    at = next((i + 1 for i, b in enumerate(rep.blocks) if b[0] == "heading"), 0)
    rep.blocks.insert(at, ("para", text))


def _diagnostics(body: Report, summary: dict) -> None:
    """The convergence diagnostics the sections gathered."""
    body.heading("Convergence diagnostics")
    diag = list(summary.get("diagnostics", []))
    body.bullets(diag)
    convergence_blocks(body, summary)
    if not diag and "convergence" not in summary:
        body.para("No analysis produced diagnostics.")


MAX_FINDINGS = 5
"""Most findings at the head of the summary (the analyses' :meth:`findings`, in summary
order)."""


def main_findings(summary: dict) -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """The findings that lead the summary: every analysis's
    :meth:`~sfuq.analyses.base.Analysis.findings`, in summary order, at most
    :data:`MAX_FINDINGS`."""
    order = registered()
    ranked = sorted(order, key=lambda a: (a.summary_order, order.index(a)))
    out = [f for a in ranked for f in a.findings(summary)]
    return out[:MAX_FINDINGS]


def _warnings_block(rep: Report, manifest: dict | None) -> None:
    """The plausibility warnings the manifest records (``warnings``), first after the title."""
    warnings = [w for w in (manifest or {}).get("warnings") or [] if isinstance(w, str)]
    if warnings:
        rep.heading("Warnings")
        rep.para("Values outside their plausible ranges (recorded in the manifest when the "
                 "study ran; each lies inside its physical domain and was used as given, but "
                 "is most often a unit slip):")
        rep.bullets(warnings)


def _summary_block(rep: Report, summary: dict) -> None:
    """The summary: the main findings (:func:`main_findings`), each with its numbers and the
    figure or table that shows it; every summary sentence opens its own section
    (:func:`section_lines`). A study whose analyses give no finding lists every sentence."""
    rep.heading("Summary")
    found = main_findings(summary)
    if not found:
        lines = [line for build in summary_builders() for line in build(summary)]
        rules = [*rules_lines(summary), *summary.get("rules", [])]
        if rules:
            lines.append("Non-finite rules applied: " + "; ".join(rules) + ".")
        rep.bullets(lines or ["No analysis could be computed; see the notes below."])
        return
    rep.para("Main findings:")
    rep.findings([(text, refs) for text, refs, _ in found])
    rep.para("Each section below opens with its results in full.")


def _front_matter(rep: Report, body: Report, *, banner, name, study_dir, recorded, summary,
                  notes, manifest) -> None:
    """The title, summary, notes and settings, the sections (``body``) and the manifest."""
    generated = datetime.now(UTC).isoformat(timespec="seconds")
    if banner:
        rep.para(banner)
    rep.heading(f"sfuq report: {name}", 1)
    only = sorted(r for r, rec in (recorded or {}).items() if not rec.get("tables"))
    rep.para(f"Built {generated} by sfuq {__version__} from the stored results in "
             f"`{study_dir}` (no model run)."
             + (f" Runs {', '.join(f'`{r}`' for r in only)} kept only their per-chunk "
                "reductions (no points): their tables and figures come from the merged "
                "reductions." if only else ""))
    _warnings_block(rep, manifest)
    _summary_block(rep, summary)
    if notes:
        rep.heading("Notes", 3)
        rep.bullets(notes)
    rep.heading("Study settings")
    if manifest:
        rep.table("settings", _settings_table(manifest, study_dir), "Study settings from the "
                  "manifest.")
    else:
        rep.para("No manifest: settings unknown.")
    rep.heading("Priors", 3)

    priors_blocks(rep, manifest)
    rep.extend(body)
    rep.heading("Manifest")
    if manifest:
        rep.para("The run's manifest (per-chunk records summarized; the full file is "
                 "`manifest.json` in the results directory).")
        rep.code(_manifest_digest(manifest), "json")
    else:
        rep.para("No manifest was found.")


def _build_report(study_dir: Path, out, banner: str | None, *, verified: bool, load_run, rng,
                  n_boot, num_resamples, conf_level, convergence_target, dpi, figures,
                  parallel: Workers, strict: bool = False) -> dict[str, Any]:
    """The body of :func:`build_report`; ``banner``: the first line (a partial report)."""
    out = _output_directory(study_dir, out)
    injected = load_run is not None
    manifest, manifest_note = _read_manifest(study_dir)
    analyses = dict(manifest.get("analyses") or {})
    opts = report_options(analyses, n_boot=n_boot, num_resamples=num_resamples,
                           conf_level=conf_level, convergence_target=convergence_target)
    opts["strict"] = bool(strict)  # fail on a model edge case instead of warning
    rng = study_seed(manifest) if rng is None else rng
    # one child per analysis at a fixed index, so that adding one changes no other's numbers
    every = registered()
    children = np.random.default_rng(rng).spawn(max(a.seed_index for a in every) + 1)

    notes: list[str] = [manifest_note] if manifest_note else []
    failures: list[str] = []
    recorded = manifest.get("runs") if manifest else None
    present = [a for a in every if recorded is None or a.run in recorded]
    name = ((manifest.get("study") or {}).get("name")
            or (manifest.get("config") or {}).get("name") or study_dir.name)
    rep = Report(out, dpi=dpi, figures=figures, workers=parallel)
    summary: dict[str, Any] = {"conf_level": opts["conf_level"]}
    # the sections, placed after the summary they feed (both reports clear stale files when
    # created, before any figure is drawn)
    body = Report(out, dpi=dpi, figures=figures, workers=parallel)
    sources: dict[str, str] = {}
    runs_present = {a.run for a in present}
    # a run no analysis reads (a run kind without one): listed in the notes, no section
    unread = [r for r in (recorded or {}) if r not in runs_present]
    notes += _unread_notes(unread)

    shared = None if injected else SharedReductions(study_dir, manifest, present, verified)

    def one(analysis) -> _SectionResult:
        """Merge one analysis's reductions and write its section, into its own body, notes
        and summary entries (assembled in report order afterwards)."""
        res = _SectionResult(Report(out, dpi=dpi, figures=figures, workers=parallel,
                                    clear=False))
        status = ((recorded or {}).get(analysis.run) or {}).get("status", "complete")
        if status != "complete":  # a partial report (the caller accepted an incomplete study)
            res.notes.append(f"run `{analysis.run}` is {status}: not analysed")
            return res
        seed = {"conf_level": summary["conf_level"]}

        def sections(other: str) -> dict:
            # the entries of a section this one reads (Analysis.after), once it is written
            if other not in analysis.after:
                raise RuntimeError(f"analysis {analysis.name!r} reads the section of "
                                   f"{other!r}, which is not among its `after`")
            fut = futures.get(other)
            if fut is None:
                return {}
            return {k: v for k, v in fut.result().summary.items() if k not in _LISTED}

        try:
            state, res.source = merged_state(study_dir, manifest, analysis, load_run,
                                              injected, verified, shared)
        except StoredFileError:  # a stored file that cannot be loaded: refuse the study
            raise
        except (SfuqError, OSError, KeyError) as exc:
            if recorded is None:  # no manifest: the run may simply not exist
                res.notes.append(f"run `{analysis.run}` not read: {exc}")
                return res
            res.notes.append(f"run `{analysis.run}` ({analysis.name}) not read: {exc}")
            res.failures.append(f"{analysis.name}: {exc}")
            return res
        res.summary = dict(seed)
        ctx = ReportContext(
            manifest=manifest, info=run_info(manifest, analysis.run), opts=opts,
            analyses=analyses, rng=children[analysis.seed_index],
            summary=res.summary, notes=res.notes, failures=res.failures, parallel=parallel,
            from_reductions_only=bool(recorded) and not (recorded.get(analysis.run) or {}
                                                         ).get("tables"),
            extras={"runs_present": frozenset(runs_present)},
            sections=sections,
        )
        try:
            analysis.section(res.body, state, ctx)
            res.computed = True
        except StoredFileError:
            raise
        except SfuqError as exc:
            res.notes.append(f"{analysis.name} not computed: {exc}")
            res.failures.append(f"{analysis.name}: {exc}")
        res.summary = {k: v for k, v in res.summary.items()
                       if k not in seed or v is not seed[k]}
        return res

    # Two sections at a time when the figures and tasks go to worker processes: while one
    # waits for its tasks, the other merges and computes, so the workers stay busy. They start
    # in execution_order (the costliest first, every section after those it reads); a section
    # that reads another's summary entries (Analysis.after) waits for it where it reads them,
    # and the one waited for has always started. The report is assembled in report order, so
    # it does not depend on which section finished first.
    from concurrent.futures import ThreadPoolExecutor

    futures: dict[str, Any] = {}
    with ThreadPoolExecutor(2 if parallel.n > 1 else 1,
                            thread_name_prefix="sfuq-section") as pool:
        for analysis in execution_order(present):
            futures[analysis.name] = pool.submit(one, analysis)
        results = [futures[a.name].result() for a in present]
    computed = _collect(present, results, notes, failures, summary, body, sources)
    if not computed and not sources and not unread:
        raise SfuqError(
            f"{study_dir}: no stored results could be read"
            + (f" ({'; '.join(notes)})" if notes else "")
        )

    _diagnostics(body, summary)
    _front_matter(rep, body, banner=banner, name=name, study_dir=study_dir, recorded=recorded,
                  summary=summary, notes=notes, manifest=manifest)
    rep.render(parallel)
    md_path = storage.write_file(out / REPORT_MD, rep.markdown(), fsync=False)
    html_path = storage.write_file(out / REPORT_HTML, rep.html(f"sfuq report: {name}"),
                                   fsync=False)
    return {"markdown": md_path, "html": html_path, "tables": out / TABLES_DIR,
            "figures": out / FIGURES_DIR, "failures": failures}
