"""``sfuq priors show|check FILE``: inspect and validate a prior file.

For a file with correlations, ``show`` also prints each pair's requested rank correlation, the
copula's Pearson correlation and the rank correlation realized by a sample, and draws a seaborn
pair plot of that sample (:data:`PAIR_SAMPLES` Monte Carlo draws, seed :data:`PAIR_SEED`).
"""

from __future__ import annotations

from pathlib import Path

PAIR_SAMPLES = 2000
"""Draws of the sample behind the pair plot and the realized rank correlations."""
PAIR_SEED = 0
"""Seed of that sample (the plot is the same on every call)."""


def register(subparsers) -> None:
    """Add the ``priors`` subcommand with ``show`` and ``check``."""
    p = subparsers.add_parser(
        "priors", help="show or check a prior file",
        description="Validate a prior file (priors/*.toml) or show its distributions. A file "
        "may extend another and change only what differs (extends = \"default.toml\", then "
        "e.g. [isp_lower] low = 340.0); both commands read the resolved priors.",
    )
    sub = p.add_subparsers(dest="action", metavar="ACTION", parser_class=type(p))
    sub.required = True
    show = sub.add_parser(
        "show", help="print each prior's mean, 5/50/95 %% points and plot the marginals "
        "(and, with correlations, a pair plot of a sample)",
    )
    show.add_argument("file", help="prior file")
    show.add_argument("--out", default=None, metavar="PNG",
                      help="figure of the marginals (default: reports/priors/<stem>.png); the "
                           "pair plot goes next to it as <stem>-pairs.png")
    show.add_argument("--no-plot", action="store_true", help="print the table only")
    show.set_defaults(func=show_main)
    check = sub.add_parser("check", help="validate a prior file (exit status 2 on error)")
    check.add_argument("file", help="prior file")
    check.set_defaults(func=check_main)


def check_main(args) -> int:
    """Validate ``args.file``."""
    from ..priors import load_priors

    priors = load_priors(args.file)
    print(f"{args.file}: ok ({priors.dimension} sampled, {len(priors.fixed)} fixed, "
          f"{len(priors)} parameter(s))")
    return 0


def format_table(priors) -> str:
    """The prior table as aligned text."""
    rows = priors.table()
    head = ("parameter", "distribution", "unit", "mean", "5%", "50%", "95%")
    body = [(r["parameter"], r["distribution"], r["unit"], f"{r['mean']:.6g}",
             f"{r['p05']:.6g}", f"{r['p50']:.6g}", f"{r['p95']:.6g}") for r in rows]
    widths = [max(len(str(x[i])) for x in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in [head, *body]]
    return "\n".join(lines)


def plot_marginals(priors, path: str | Path) -> Path:
    """Write a PNG with one panel per prior (density, 5/50/95 % points dashed) [path]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    items = list(priors)
    ncol = min(4, len(items))
    nrow = -(-len(items) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.4 * nrow), squeeze=False)
    for ax, p in zip(axes.flat, items, strict=False):
        q = p.quantile(np.array([0.05, 0.5, 0.95]))
        if p.fixed:
            ax.axvline(p.args["value"], color="C0", lw=2)
            ax.set_yticks([])
        else:
            lo, hi = p.quantile(np.array([0.001, 0.999]))
            x = np.linspace(lo, hi, 400)
            ax.plot(x, p.frozen.pdf(x), color="C0")
            ax.fill_between(x, p.frozen.pdf(x), color="C0", alpha=0.2)
            for v in q:
                ax.axvline(v, color="k", ls="--", lw=0.8)
        ax.set_title(f"{p.name}\n{p.describe()}", fontsize=8)
        ax.set_xlabel(f"{p.name.replace('_', ' ')} [{p.unit}]", fontsize=8)
        if not p.fixed:
            per = "1" if p.unit == "-" else f"1/{p.unit}"
            ax.set_ylabel(f"density [{per}]", fontsize=8)
        ax.xaxis.set_major_locator(plt.MaxNLocator(5))
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(items):]:
        ax.set_visible(False)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def correlation_sample(priors):
    """The Monte Carlo sample behind the pair plot: (PAIR_SAMPLES, dimension) [parameter
    units]."""
    from ..sampling import sample

    return sample(priors, PAIR_SAMPLES, "mc", rng=PAIR_SEED)


def format_correlations(priors, values) -> str:
    """The correlation pairs as aligned text: requested, copula Pearson, realized in ``values``."""
    import numpy as np
    from scipy import stats

    spec = priors.correlation
    names = priors.sampled
    realized = np.atleast_2d(stats.spearmanr(values).statistic) if len(names) > 1 else None
    method = "Spearman" if spec.method == "spearman" else "Kendall"
    head = ("pair", f"requested {method}", "copula Pearson", f"realized (n = {len(values)})")
    body = []
    for row in spec.table():
        a, b = row["parameter_1"], row["parameter_2"]
        if spec.method == "spearman":
            got = realized[names.index(a), names.index(b)]
        else:
            got = stats.kendalltau(values[:, names.index(a)], values[:, names.index(b)]).statistic
        body.append((f"{a} ~ {b}", f"{row['requested']:.3f}", f"{row['pearson']:.3f}",
                     f"{got:.3f}"))
    widths = [max(len(str(x[i])) for x in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in [head, *body]]
    return f"correlations ({spec.conversion}):\n" + "\n".join(lines)


def plot_pairs(priors, values, path: str | Path) -> Path:
    """Write a seaborn pair plot of the correlated parameters of a sample [path].

    Parameters
    ----------
    priors : PriorSet
        Priors with a ``[correlation]`` table.
    values : numpy.ndarray, shape (n, priors.dimension)
        A sample of the priors [parameter units].
    path : path-like
        PNG to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    import seaborn as sns

    paired = {n for a, b, r in priors.correlation.pairs if r != 0.0 for n in (a, b)}
    names = [n for n in priors.sampled if n in paired]
    labels = {n: f"{n.replace('_', ' ')} [{priors[n].unit}]" for n in names}
    frame = pd.DataFrame({labels[n]: values[:, priors.sampled.index(n)] for n in names})
    grid = sns.pairplot(frame, corner=True, diag_kind="hist", height=1.9,
                        plot_kws={"s": 5, "alpha": 0.35, "edgecolor": "none"},
                        diag_kws={"bins": 30})
    for a, b, r in priors.correlation.pairs:
        i, j = sorted((names.index(a), names.index(b)))
        ax = grid.axes[j, i]
        if ax is not None:
            ax.text(0.03, 0.97, f"{priors.correlation.method} {r:+.2f}", transform=ax.transAxes,
                    va="top", fontsize=7, bbox={"fc": "white", "ec": "0.6", "alpha": 0.85})
    grid.figure.suptitle(f"{len(values)} draws through the Gaussian copula (seed {PAIR_SEED})",
                         fontsize=9, y=1.01)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    grid.figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(grid.figure)
    return path


def show_main(args) -> int:
    """Print the prior table of ``args.file`` and write the marginals figure."""
    from ..priors import load_priors

    priors = load_priors(args.file)
    print(f"{args.file}: {priors.description}" if priors.description else f"{args.file}:")
    if len(priors.chain) > 1:
        print("extends: " + " -> ".join(str(p) for p in priors.chain[1:]))
    print(format_table(priors))
    values = correlation_sample(priors) if priors.correlated else None
    if values is not None:
        print(format_correlations(priors, values))
    if not args.no_plot:
        out = Path(args.out or Path("reports") / "priors" / f"{Path(args.file).stem}.png")
        print(f"marginals: {plot_marginals(priors, out)}")
        if values is not None:
            pairs = out.with_name(f"{out.stem}-pairs.png")
            print(f"pair plot: {plot_pairs(priors, values, pairs)}")
    return 0
