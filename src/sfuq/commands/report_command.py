"""``sfuq report DIR [--out DIR]``: tables, figures and a report from a study's stored results."""

from __future__ import annotations

from ._stored import add_analysis_options, analysis_options, wrote


def register(subparsers) -> None:
    """Add the ``report`` subcommand."""
    p = subparsers.add_parser(
        "report", help="build report.md / report.html from stored results",
        description=(
            "Analyse the stored results of a study (reports/<study>, written by `sfuq run`) "
            "without running the model: the spread of the ceiling, Sobol' indices with "
            "convergence, probability-of-spacefaring maps and the sensitivity map (dominant "
            "parameter per grid cell). Writes report.md, a "
            "self-contained report.html, tables/*.csv and figures/*.png. Every stored file is "
            "first checked against the manifest; a damaged study, one that a run is writing, "
            "or one that did not complete (without --partial) is refused. Exits 1 (after "
            "writing the report) when a section could not be computed."
        ),
    )
    p.add_argument("study_dir", metavar="DIR", help="results directory (holds manifest.json)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default: DIR itself)")
    add_analysis_options(p, from_study=True, partial="report the complete runs of a study that "
                         "did not complete (failed, interrupted or killed); the report says so "
                         "on its first line")
    p.add_argument("--strict", action="store_true",
                   help="fail (exit 1) on a model edge case that is otherwise listed with a "
                   "warning: a map's vehicle that disagrees with its sample's envelope in no "
                   "explained way (table map_edge_cases)")
    p.set_defaults(func=main)


def main(args) -> int:
    """Build the report of ``args.study_dir``."""
    from ..report import build_report

    paths = build_report(args.study_dir, args.out, strict=args.strict,
                         **analysis_options(args))
    return wrote("report", paths, "section not computed")
