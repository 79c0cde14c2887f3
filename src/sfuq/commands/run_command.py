"""``sfuq run STUDY``: evaluate a study file's runs and store them under ``reports/<name>/``."""

from __future__ import annotations

import sys
import time

from ..conventions import option_type
from ..errors import SfuqError
from . import jobs_option


def register(subparsers) -> None:
    """Add the ``run`` subcommand."""
    p = subparsers.add_parser(
        "run",
        help="run a study (Monte Carlo ceilings, Sobol' designs, maps) and store the results",
        description=(
            "Evaluate the runs of a study file ([ceiling], [sobol], [map], [sensitivity_map], "
            "[planets], [frontier], [shapley]) "
            "in chunks and write them as Parquet to reports/<name>/runs/<run>/ with a "
            "manifest.json. Results are "
            "bit-identical for any --n-jobs and backend (threads, loky, dask). The directory "
            "is locked while the run writes (a second run into it is refused), and a directory "
            "that already holds a study is refused unless --resume or --overwrite is given. "
            "Example of a scenario without a prior file of its own: sfuq run "
            "studies/default.toml --set isp_lower.low=340 --out reports/isp340"
        ),
    )
    p.add_argument("study", help="study file (studies/*.toml)")
    p.add_argument("--n-jobs", type=jobs_option, default=None, metavar="K",
                   help="parallel workers (joblib loky; -1 = all cores); default from the study")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="run on a Dask cluster at this scheduler address (tcp://host:port)")
    p.add_argument("--resume", action="store_true",
                   help="finish an interrupted run, keeping finished chunks (same study, "
                   "options and model code only)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the study stored in the results directory (its files are "
                   "removed once the new manifest is written)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="results directory (default: reports/<study name>)")
    p.add_argument("--samples", type=option_type("samples"), default=None, metavar="N",
                   help="override every run's sample size (base N for sobol; n_var and the "
                   "number of random orderings for shapley) for a quick look")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="NAME[.KEY]=VALUE",
                   help="change the priors for this run, recorded in the manifest and the "
                        "report (repeatable): isp_lower.low=340 changes one key of a prior, "
                        "drag_coefficient=0.3 fixes a parameter at a value (units of the "
                        "prior file); use --out for a results directory of its own")
    p.add_argument("--quiet", action="store_true", help="no progress bars or messages")
    p.set_defaults(func=main)


def main(args) -> int:
    """Run the study named in ``args``; returns the exit status."""
    from ..integrity import resume_command
    from ..plausibility import print_warnings, study_warnings
    from ..priors import parse_overrides  # (deferred: see the package docstring)
    from ..runner import run_study
    from ..study import load_study

    study = load_study(args.study, parse_overrides(args.overrides))
    if args.samples is not None:
        study = study.with_samples(args.samples)
    print_warnings(study_warnings(study))  # values outside their plausible ranges, even --quiet

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr)

    t0 = time.perf_counter()
    out = args.out or f"reports/{study.name}"
    # every option that decides what is computed, where and how: pasted, it finishes this run
    hint = resume_command(args.study, out, overrides=args.overrides, samples=args.samples,
                          scheduler=args.scheduler, n_jobs=args.n_jobs)
    try:
        manifest = run_study(study, args.out, n_jobs=args.n_jobs, scheduler=args.scheduler,
                             resume=args.resume, overwrite=args.overwrite, quiet=args.quiet,
                             log=log)
    except OSError as exc:  # e.g. a full disk or a lost scheduler, after the run had started
        raise SfuqError(
            f"{out}: {exc}; the chunks finished so far are kept: fix the problem and finish "
            f"with `{hint}`"
        ) from exc
    except KeyboardInterrupt:  # Ctrl-C: the manifest says interrupted; say how to go on
        print(f"sfuq run: interrupted; the chunks finished so far are kept in {out}: finish "
              f"with `{hint}`", file=sys.stderr)
        return 130
    seconds = time.perf_counter() - t0
    be = manifest["backend"]
    if not args.quiet:
        for name, rec in manifest["runs"].items():
            rows = ", ".join(f"{t} {n}" for t, n in rec.get("table_rows", {}).items())
            label = {"sobol": "design rows", "sensitivity_map": "design rows",
                     "shapley": "design rows", "frontier": "grid rows",
                     "planets": "rows"}.get(name, "samples")
            print(f"{name}: {rec['rows']} {label}, {rec['n_chunks']} chunk(s); "
                  f"table rows: {rows}")
        print(f"study {study.name}: {manifest['status']} in {seconds:.2f} s "
              f"(backend {be['name']}, n_jobs {be['n_jobs']}); results in {out}")
    return 0
