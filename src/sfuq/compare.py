"""Comparison of stored studies: what changes when an assumption changes.

:func:`compare_studies` reads two or more results directories (written by ``sfuq run``), each
verified against its manifest under its shared lock like a report, and merges each analysis's
stored per-chunk reductions exactly as ``sfuq report`` does (:func:`sfuq.report.merged_state`),
so studies that kept only their reductions compare as well as those that kept their points.
The first study is the baseline; every other one is set beside it: the settings and the prior
differences that explain the rest (:mod:`sfuq.scenario`), then each registered analysis's
comparison (its ``compare`` hook, :class:`sfuq.analyses.base.CompareContext`), in report
order. The built-in hooks compare

* the ceiling quantiles per shared pressure, each with the difference to the baseline and an
  interval for it (:func:`quantile_difference`, or :func:`mover_difference` on each study's own
  replicate interval for QMC replicates), P(ceiling < 10) and P(ceiling < 11.5) with Newcombe's
  interval for a difference of proportions (:func:`proportion_difference`), and the ceiling's
  distribution functions overlaid (:func:`sfuq.analyses.spread.compare_spread`);
* the Sobol' rankings (total-order indices) of every output the studies share
  (:func:`sfuq.analyses.sobol.compare_sobol`);
* the envelope boundaries of the maps at every shared pressure: the exact quantiles of the
  samples' crossing masses with each study's own limits, the table ``map_boundaries`` of its
  report (:func:`sfuq.analyses.maps.compare_map`; the grid interpolation for maps that stored
  no crossing masses), and P(spacefaring) of every shared cell with its limits (the table
  ``map_cells``), each difference with the MOVER interval built from the two studies' limits;
* the envelope boundaries of the ceiling runs, likewise (the table ``envelope_boundaries`` of
  each report; :func:`sfuq.analyses.boundaries.compare_boundaries`), each difference with the
  MOVER interval built from the two studies' limits;
* the Shapley effects of every output the studies share
  (:func:`sfuq.analyses.shapley.compare_shapley`);
* the regional sensitivity's Kolmogorov-Smirnov distances per shared pressure, target and
  parameter (the table ``regional_ks`` of each report), its requirements (P(ceiling > target)
  and the parameters' medians among the samples that reach it, ``regional_requirements``) and
  the moment-independent indices, delta with its limits and PAWN per parameter with the null
  baseline (``moment_independent``, computed with each study's own samples, options and seed:
  the numbers of its report; :func:`sfuq.analyses.regional.compare_regional`);
* the dominant parameter and its S_T per shared cell of the sensitivity maps (the table
  ``sensitivity_dominant``; :func:`sfuq.analyses.sensitivity_map.compare_sensitivity_map`);
* the frontier ceilings per shared grid point and pressure (the table ``frontier``;
  :func:`sfuq.analyses.frontier.compare_frontier`);
* P(spacefaring) of every shared planet with its limits (the table ``planets``), each
  difference with the MOVER interval built from the two studies' limits
  (:func:`sfuq.analyses.planets.compare_planets`).

Where the studies' model form is uncertain (an uncertain ``[model]`` choice), each of these
hooks also sets the matching ``*_by_model`` tables side by side, per choice value every study
splits by (:func:`sfuq.analyses.common.compare_by_model`): each study's numbers as its own
report computes them (its samples, seed and non-finite rules; the comparison's options), the
differences to the baseline and, where the pooled comparison has intervals, the MOVER interval
from the two studies' limits. A split only one study has, or choice values not every study
splits by, are said so and listed as left out.

What the studies do not share (runs, pressures, outputs), and the analyses that define no
comparison, are listed as left out.

Intervals treat the studies as independent samples. Studies run with one seed and sampler draw
the same points of the unit hypercube (common random numbers), which correlates their results
positively; the intervals then over-state the uncertainty of a difference (they stay valid,
and conservative). Planet masses are in Earth masses and pressures in bar.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import __version__, storage
from .analyses import analyses as registered
from .analyses.base import CompareContext
from .analyses.spread import plot_ecdf_overlay
from .conventions import ANALYSIS_DEFAULTS
from .errors import SfuqError
from .integrity import verified_studies
from .report import Report, make_parallel, merged_state, report_options, run_info, study_seed
from .runs import run_kind, run_names
from .scenario import prior_differences, priors_of
from .stats.differences import PROBS, mover_difference, proportion_difference, quantile_difference
from .storage import REPORT_HTML, REPORT_MD, StoredFileError

__all__ = ["compare_studies", "quantile_difference", "proportion_difference",
           "mover_difference", "plot_ecdf_overlay", "StudyView", "PROBS"]

# --------------------------------------------------------------------------------------------
# Reading the studies


class StudyView:
    """One results directory as a comparison hook sees it: its manifest, label and merged
    analysis states (see :class:`sfuq.analyses.base.CompareContext`)."""

    def __init__(self, directory: Path, manifest: dict):
        self.dir = directory
        self.manifest = manifest
        self.name = ((manifest.get("study") or {}).get("name") or directory.name)
        self.label = self.name
        self.states: dict[str, Any] = {}
        self.errors: dict[str, str] = {}
        # the options of the study's own report where they differ from the comparison's
        # (option -> (the report's, the comparison's)); set by :func:`compare_studies`
        self.option_differences: dict[str, tuple[Any, Any]] = {}

    def info(self, run: str) -> dict:
        """The run's record (:func:`sfuq.report.run_info`)."""
        return run_info(self.manifest, run)

    def report_rng(self, analysis) -> np.random.Generator:
        """The generator the study's own report gives ``analysis`` (child ``seed_index`` of
        the study's seed), so that a comparison repeats a random estimate of the report with
        the report's numbers."""
        return np.random.default_rng(study_seed(self.manifest)).spawn(
            analysis.seed_index + 1)[analysis.seed_index]


def _labels(studies: list[StudyView], given: list[str] | None) -> None:
    if given:
        if len(given) != len(studies):
            raise SfuqError(f"--labels: {len(given)} labels for {len(studies)} studies")
        if len(set(given)) != len(given):
            raise SfuqError(f"--labels: labels must differ, got {given}")
        for s, lab in zip(studies, given, strict=True):
            s.label = lab
        return
    names = [s.name for s in studies]
    if len(set(names)) == len(names):
        return
    dirs = [s.dir.name for s in studies]
    labels = dirs if len(set(dirs)) == len(dirs) else [f"{n} ({i + 1})"
                                                       for i, n in enumerate(names)]
    for s, lab in zip(studies, labels, strict=True):
        s.label = lab


def _comparing() -> list:
    """The registered analyses that define a comparison, in report order."""
    return [a for a in registered() if a.compares]


def _compared_runs() -> list[str]:
    """The runs whose analyses compare, in seed order."""
    read = {a.run for a in _comparing()}
    return [r for r in run_names() if r in read]


def _not_comparing(studies: list[StudyView], compared: list[str]) -> list[str]:
    """One line per analysis that defines no comparison, of a compared run some study holds
    (the runs not compared at all are listed by :func:`_runs_left_out`)."""
    held = {r for s in studies for r in (s.manifest.get("runs") or {})}
    return [f"the {a.name} analysis of the `{a.run}` runs (it defines no comparison; see each "
            "study's report)" for a in registered()
            if not a.compares and a.run in held and a.run in compared]


def _runs_left_out(studies: list[StudyView], compared: list[str]) -> list[str]:
    """One line per kind of run some study holds and the comparison does not read (every
    registered kind, in seed order, then runs of kinds this sfuq does not know)."""
    held = [r for s in studies for r in (s.manifest.get("runs") or {})]
    known = run_names()
    lines = []
    for run in [*known, *sorted(set(held) - set(known))]:
        having = [s.label for s in studies if run in (s.manifest.get("runs") or {})]
        if run in compared or not having:
            continue
        what = run_kind(run).plural if run in known else f"the `{run}` runs"
        lines.append(f"{what} (not compared; see each study's report): " + ", ".join(having))
    return lines


def _read_states(study: StudyView) -> None:
    runs = study.manifest.get("runs") or {}
    for a in _comparing():
        if (runs.get(a.run) or {}).get("status") != "complete":
            continue
        try:
            # checked against the manifest already, under the lock (verified_studies)
            study.states[a.name], _ = merged_state(study.dir, study.manifest, a, verified=True)
        except StoredFileError:  # a stored file that cannot be loaded: refuse the study
            raise
        except (SfuqError, OSError, KeyError) as exc:
            study.errors[a.name] = str(exc)


# --------------------------------------------------------------------------------------------
# Sections


def _settings_rows(studies: list[StudyView]) -> pd.DataFrame:
    def cfg(s):
        return s.manifest.get("config") or {}

    rows = [("results directory", [str(s.dir) for s in studies]),
            ("study file", [(s.manifest.get("study") or {}).get("path", "-") for s in studies]),
            ("prior file", [(s.manifest.get("priors") or {}).get("path", "-") for s in studies]),
            ("prior overrides (--set)", [", ".join(cfg(s).get("prior_overrides", [])) or "-"
                                         for s in studies]),
            ("seed", [str(s.manifest.get("seed", "-")) for s in studies]),
            ("staging rule", [str(s.manifest.get("staging", "-")) for s in studies])]
    runs = sorted({r for s in studies for r in (cfg(s).get("runs") or {})})
    for run in runs:
        vals = []
        for s in studies:
            rc = (cfg(s).get("runs") or {}).get(run)
            vals.append("-" if rc is None else f"{rc.get('sampler', '-')}, "
                        f"{rc.get('samples', '-')} samples")
        rows.append((f"run {run}", vals))
    return pd.DataFrame([{"setting": k, **{s.label: v for s, v in zip(studies, vals,
                                                                        strict=True)}}
                         for k, vals in rows])


# --------------------------------------------------------------------------------------------
# Entry point


def compare_studies(study_dirs, out=None, *, labels: list[str] | None = None, rng=None,
                    n_boot: int | None = None, num_resamples: int | None = None,
                    conf_level: float | None = None, figures: bool = True, dpi: int = 110,
                    n_jobs: int | None = None, partial: bool = False) -> dict[str, Any]:
    """Write a report comparing stored studies (the first is the baseline).

    Parameters
    ----------
    study_dirs : sequence of path-like
        Two or more results directories (``reports/<study>``).
    out : path-like, optional
        Output directory; default ``reports/compare/<first>-vs-<second>[...]``. It must not
        be one of the studies' directories.
    labels : list of str, optional
        Names of the studies in the report (default their study names, made unique).
    rng : None, int, SeedSequence or Generator
        Bootstrap randomness (SPEC 7); default 0, so the comparison is reproducible.
    n_boot, num_resamples, conf_level : optional
        Bootstrap resamples of the quantile differences and of the Sobol' half-widths, and the
        coverage of every interval; default those of :func:`sfuq.report.build_report` (1000,
        100 and 0.95; a comparison does not read the studies' ``[analyses]`` tables: where a
        study's own report takes other options from it, the comparison says so and lists the
        study under "Left out", as its per-choice numbers then differ from its report's).
    figures, dpi, n_jobs
        As for :func:`sfuq.report.build_report`.
    partial : bool
        Accept studies that did not complete (their complete runs are compared).

    Returns
    -------
    dict
        ``markdown``, ``html`` (paths), ``tables``, ``figures`` (directories), ``left_out``
        (what the studies do not share) and ``failures`` (comparisons that could not be made;
        all of them when the studies share nothing).

    Raises
    ------
    SfuqError
        Fewer than two directories, an output directory that is one of them, or a study that
        cannot be read (damaged, being written, incomplete without ``partial``).
    """
    dirs = [Path(d) for d in study_dirs]
    if len(dirs) < 2:
        raise SfuqError("compare needs at least two results directories")
    if len({d.resolve() for d in dirs}) != len(dirs):
        raise SfuqError("compare: a results directory is given twice")
    opts = {k: cast(ANALYSIS_DEFAULTS[k] if v is None else v) for k, v, cast in (
        ("n_boot", n_boot, int), ("num_resamples", num_resamples, int),
        ("conf_level", conf_level, float))}
    if not 0.0 < opts["conf_level"] < 1.0:
        raise SfuqError(f"--conf-level must lie in (0, 1), got {conf_level!r}")
    gen = np.random.default_rng(0 if rng is None else rng)
    parallel = make_parallel(n_jobs)
    parallel.warm()  # before the locks are taken: the workers must not hold them
    try:
        with verified_studies(dirs, partial=partial) as banners:
            studies, out = _read_studies(dirs, labels, out)
            _option_differences(studies, opts)
            out.mkdir(parents=True, exist_ok=True)
            for target in (REPORT_MD, REPORT_HTML, storage.TABLES_DIR, storage.FIGURES_DIR):
                storage.refuse_link(out / target)  # before writing any
            rep = Report(out, dpi=dpi, figures=figures)  # clears stale files: before the body
            body = Report(out, dpi=dpi, figures=figures, clear=False)
            ctx = CompareContext(rep=body, studies=studies, opts=opts, rng=gen, parallel=parallel,
                                 left_out=[], summary=[])
            failures = _run_hooks(ctx, gen)
            title = _write_head(rep, studies, banners, ctx, failures)
            rep.extend(body)
            rep.render(parallel)
        md_path = storage.write_file(out / REPORT_MD, rep.markdown(), fsync=False)
        html_path = storage.write_file(out / REPORT_HTML, rep.html(title), fsync=False)
        return {"markdown": md_path, "html": html_path, "tables": out / "tables",
                "figures": out / "figures", "left_out": ctx.left_out, "failures": failures}
    finally:
        parallel.close()


def _read_studies(dirs: list[Path], labels, out) -> tuple[list[StudyView], Path]:
    """The studies with their labels and merged states, and the output directory."""
    studies = [StudyView(d, storage.read_manifest(d)) for d in dirs]
    _labels(studies, labels)
    if out is None:  # one folder named after the studies, whatever their labels
        out = Path("reports") / "compare" / "-vs-".join(
            storage.sanitized_name(s.label) for s in studies)
    out = Path(out)
    if out.resolve() in {d.resolve() for d in dirs}:
        raise SfuqError(f"{out}: the comparison would overwrite a study's report; give "
                        "another --out")
    for s in studies:
        _read_states(s)
    return studies, out


def _option_differences(studies: list[StudyView], opts: dict) -> None:
    """Set each study's :attr:`StudyView.option_differences`: the options (``n_boot``,
    ``num_resamples``, ``conf_level``) its own report takes (its ``[analyses]`` table, else the
    defaults) that differ from the comparison's ``opts``."""
    for s in studies:
        try:
            own = report_options(dict(s.manifest.get("analyses") or {}), n_boot=None,
                                  num_resamples=None, conf_level=None,
                                  convergence_target=None)
        except (TypeError, ValueError):  # an [analyses] table its own report refuses too
            continue
        s.option_differences = {k: (own[k], v) for k, v in opts.items() if own[k] != v}


def _options_text(study: StudyView) -> str:
    """``"n_boot = 500 there, 1000 here"``-style text of a study's option differences."""
    return ", ".join(f"{k} = {a:g} there, {b:g} here"
                     for k, (a, b) in study.option_differences.items())


def _options_left_out(studies: list[StudyView]) -> list[str]:
    """The "Left out" lines of the studies whose report takes other options."""
    return [f"{s.label}: the numbers repeated from its report (the `*_by_model` tables among "
            "them) are not bit-identical to its report's, whose `[analyses]` options differ ("
            f"{_options_text(s)}; give them with --n-boot, --num-resamples, --conf-level)"
            for s in studies if s.option_differences]


def _run_hooks(ctx: CompareContext, gen: np.random.Generator) -> list[str]:
    """Call the compare hook of every analysis that defines one and whose run some study
    holds, each with its own generator (child ``seed_index`` of ``gen``); return the
    failures."""
    hooks = _comparing()
    children = gen.spawn(max((a.seed_index for a in hooks), default=-1) + 1)
    held = {r for s in ctx.studies for r in (s.manifest.get("runs") or {})}
    compared = False
    for a in hooks:
        if a.run in held:
            ctx.rng = children[a.seed_index]
            compared |= bool(a.compare(ctx))
    runs = _compared_runs()
    ctx.left_out += _runs_left_out(ctx.studies, runs)
    ctx.left_out += _not_comparing(ctx.studies, runs)
    ctx.left_out += _options_left_out(ctx.studies)
    ctx.left_out += [f"the tables per model choice (a split in {only} only): {', '.join(whats)}"
                     for (only, _, _), whats in ctx.unsplit.items()]
    failures = [f"{s.label}: {name} not read: {err}" for s in ctx.studies
                for name, err in s.errors.items()]
    if not compared:
        failures.append("the studies share no run that can be compared ("
                        + ", ".join(runs[:-1]) + f" or {runs[-1]})")
    return failures


def _write_head(rep, studies: list[StudyView], banners, ctx: CompareContext,
                failures: list[str]) -> str:
    """The title, summary, what was left out and what differs; returns the title."""
    title = "sfuq comparison: " + " vs ".join(s.label for s in studies)
    for b in banners:
        if b:
            rep.para(b)
    rep.heading(title, 1)
    generated = datetime.now(UTC).isoformat(timespec="seconds")
    rep.para(f"Built {generated} by sfuq {__version__} from the stored results of "
             + ", ".join(f"{s.label} (`{s.dir}`)" for s in studies)
             + f" (no model run); baseline: {studies[0].label}.")
    differing = [s for s in studies if s.option_differences]
    if differing:
        rep.para("The options of this comparison differ from those some studies' own reports "
                 "take from their `[analyses]` tables ("
                 + "; ".join(f"{s.label}: {_options_text(s)}" for s in differing)
                 + "): the intervals and the per-choice numbers below are this comparison's, "
                 "not bit-identical to those reports' tables.")
    rep.heading("Summary")
    rep.bullets(ctx.summary or ["Nothing could be compared; see what was left out."])
    if ctx.left_out or failures:
        rep.heading("Left out", 3)
        rep.bullets([*ctx.left_out, *failures])
    rep.heading("What differs")
    pri = [priors_of(s.manifest)[0] for s in studies]
    diff = prior_differences(pri, [s.label for s in studies])
    rep.para("The priors that differ between the studies (distributions as written, in the "
             "parameter's unit; `nominal` = not sampled), which explain the differences "
             "below, and the settings of each study."
             + (" The studies have the same priors." if diff.empty else ""))
    if not diff.empty:
        rep.table("prior_differences", diff, "Prior differences.")
    rep.table("settings", _settings_rows(studies), "Settings of each study.")
    for (only, rest, blocks), whats in ctx.unsplit.items():
        rep.para(f"Only {only} splits its tables by model choice (its uncertain choices: "
                 f"{blocks}); {rest} has none (every choice of its model fixed, or no split "
                 "stored), so these splits are not compared: " + ", ".join(whats)
                 + f" (each pooled table mixes the choices of {only} by their weights).")
    return title
