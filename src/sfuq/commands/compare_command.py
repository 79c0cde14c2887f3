"""``sfuq compare DIR_A DIR_B [...]``: a report setting stored studies side by side."""

from __future__ import annotations

from ..errors import SfuqError
from ._stored import add_analysis_options, analysis_options, wrote


def register(subparsers) -> None:
    """Add the ``compare`` subcommand."""
    p = subparsers.add_parser(
        "compare", help="compare stored studies (e.g. two scenarios) in one report",
        description=(
            "Compare the stored results of two or more studies (written by `sfuq run`), the "
            "first being the baseline, without running the model: the ceiling quantiles side "
            "by side with the difference and its interval, P(ceiling < 10) and P(ceiling < "
            "11.5) with the change, the Sobol' rankings, the Shapley effects, the envelope "
            "boundaries of the maps and of the ceiling runs (exact quantiles with each study's "
            "own intervals, as in its report), the ceiling's distribution functions overlaid, "
            "the tables split by model choice (per choice value every study splits by, where "
            "the model form is uncertain), "
            "and the prior differences that explain them. Studies are compared on what they "
            "share; the report lists what was left out (and the analyses that define no "
            "comparison). Reads the merged per-chunk reductions, so studies that kept no points "
            "compare too. Writes report.md, report.html, tables/*.csv and figures/*.png; exits "
            "1 when something asked for could not be compared. Example: sfuq run "
            "studies/default.toml --set isp_lower.low=340 --out reports/isp340; sfuq compare "
            "reports/default reports/isp340"
        ),
    )
    p.add_argument("study_dirs", metavar="DIR", nargs="+",
                   help="results directories (two or more; the first is the baseline)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default: reports/compare/<A>-vs-<B>)")
    p.add_argument("--labels", default=None, metavar="A,B,...",
                   help="names of the studies in the report (default: their study names)")
    add_analysis_options(p, from_study=False, partial="accept studies that did not complete "
                         "(their complete runs are compared)")
    p.set_defaults(func=main)


def main(args) -> int:
    """Compare ``args.study_dirs``."""
    from ..compare import compare_studies  # (deferred: see the package docstring)

    if len(args.study_dirs) < 2:
        raise SfuqError("give at least two results directories to compare")
    labels = [x.strip() for x in args.labels.split(",")] if args.labels else None
    paths = compare_studies(args.study_dirs, args.out, labels=labels,
                            **analysis_options(args))
    return wrote("compare", paths, "not compared")
