"""What the commands that analyse stored results share (``sfuq report``, ``sfuq compare``): the
options of the analyses, and how a command says what it wrote.

Neither runs the model: both read results directories written by ``sfuq run``, verified
against their manifests (:func:`sfuq.integrity.verified_studies`).
"""

from __future__ import annotations

import sys

from ..conventions import ANALYSIS_DEFAULTS as DEFAULTS  # the report's defaults
from ..conventions import option_type
from . import jobs_option


def add_analysis_options(p, *, from_study: bool, partial: str) -> None:
    """Add ``--seed``, ``--n-boot``, ``--num-resamples``, ``--conf-level``, ``--no-figures``,
    ``--n-jobs`` and ``--partial`` (whose help is ``partial``) to the parser ``p``.

    The numeric options default to None, which leaves the choice to the analysis: with
    ``from_study`` (one study's report) the study's seed and its ``[analyses]`` table, else
    (a comparison of several) seed 0 and :data:`DEFAULTS`. Each is checked, before anything is
    read, by the rule of :data:`sfuq.conventions.RULES` that checks the study file's key.
    """
    def default(key: str) -> str:
        return (f"default: the study's [analyses] {key}, else {DEFAULTS[key]}" if from_study
                else f"default {DEFAULTS[key]}")

    p.add_argument("--seed", type=option_type("seed"), default=None,
                   help="seed of the bootstraps (default: "
                   + ("the study's seed)" if from_study else "0)"))
    p.add_argument("--n-boot", type=option_type("n_boot"), default=None,
                   help=f"bootstrap resamples of the ceiling quantiles ({default('n_boot')})")
    p.add_argument("--num-resamples", type=option_type("num_resamples"), default=None,
                   help="bootstrap resamples of the Sobol' confidence half-widths "
                   f"({default('num_resamples')})")
    p.add_argument("--conf-level", type=option_type("conf_level"), default=None,
                   help=f"coverage of every interval ({default('conf_level')})")
    p.add_argument("--no-figures", action="store_true",
                   help="tables and text only (much faster)")
    p.add_argument("--n-jobs", type=jobs_option, default=None, metavar="K",
                   help="worker processes for the analyses and figures (default: all cores; "
                   "the numbers do not depend on it)")
    p.add_argument("--partial", action="store_true", help=partial)


def analysis_options(args) -> dict:
    """The keyword arguments of :func:`sfuq.report.build_report` and
    :func:`sfuq.compare.compare_studies` given by the options of :func:`add_analysis_options`."""
    return dict(rng=args.seed, n_boot=args.n_boot, num_resamples=args.num_resamples,
                conf_level=args.conf_level, figures=not args.no_figures, n_jobs=args.n_jobs,
                partial=args.partial)


def wrote(command: str, paths: dict, failed: str) -> int:
    """Print what ``command`` wrote, then on stderr what it left out and what failed (each
    line prefixed ``sfuq COMMAND: failed:``); the exit status: 1 if anything failed, else 0."""
    print(f"wrote {paths['markdown']} and {paths['html']}")
    for item in paths.get("left_out", []):
        print(f"sfuq {command}: left out: {item}", file=sys.stderr)
    for f in paths["failures"]:
        print(f"sfuq {command}: {failed}: {f}", file=sys.stderr)
    return 1 if paths["failures"] else 0
