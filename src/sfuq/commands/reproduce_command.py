"""``sfuq reproduce``: the paper's printed numbers next to sfuq's, and its four figures.

Writes into ``--out`` (default ``reports/paper``): ``<table>.csv`` (tidy, full precision) and
``<table>.md`` (paper, sfuq and relative difference side by side) for every table of
:mod:`sfuq.paper`, ``fig1_launch_mass.png`` .. ``fig4_validation.png``, and an index
``README.md`` that counts the matches and lists every mismatch.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from .. import __version__

if TYPE_CHECKING:
    import pandas as pd

TITLES = {
    "table4": "Table 4: reliability-optimal 1000 kg escape vehicle",
    "table3": "Table 3: Hippke (2018) benchmarks",
    "table2": "Table 2, Sec. 3, Appendix A: validation missions at 1 M_E",
    "geophysics": "Fig. 3 / Sec. 2.2: geophysics markers",
    "text": "Secs. 2.3 and 4: numbers in the text",
    "model_to_actual": "Sec. 3: model / actual launch mass",
}
"""Heading of each table in the Markdown files."""


def register(subparsers):
    """Add the ``reproduce`` subcommand."""
    p = subparsers.add_parser(
        "reproduce",
        help="compare sfuq with every number the paper prints; draw its four figures",
        description=("Compute sfuq's value for every number printed in the paper's Tables 2-4, "
                     "Sec. 3 and Sec. 4, write them side by side as CSV and Markdown with an "
                     "index README.md, and draw Figs. 1-4 as PNG."),
    )
    p.add_argument("--out", default="reports/paper", metavar="DIR",
                   help="output directory (default: %(default)s)")
    p.add_argument("--no-figures", action="store_true", help="write the tables only")
    p.set_defaults(func=run)
    return p


def _fmt(x) -> str:
    """A number for a Markdown cell: up to 6 significant figures, no exponent for moderate x."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return ""
    if isinstance(x, bool):
        return "yes" if x else "**no**"
    x = float(x)
    if x != 0.0 and (abs(x) >= 1e7 or abs(x) < 1e-3):
        return f"{x:.5e}"
    return f"{x:.6g}" if abs(x) < 1e6 else f"{x:,.0f}"


def _md_escape(text: str) -> str:
    return str(text).replace("|", "\\|").replace("~", "\\~").replace("*", "\\*")


def markdown_table(df: pd.DataFrame, title: str) -> str:
    """One comparison table as Markdown: quantity, printed, sfuq, relative difference, check.

    Parameters
    ----------
    df : DataFrame
        A table of :mod:`sfuq.paper`.
    title : str
    """
    lines = [f"# {title}", "",
             f"{int(df['match'].sum())} of {len(df)} printed numbers reproduced.", "",
             "| quantity | paper | sfuq | rel. diff | check | match | source | note |",
             "|---|---:|---:|---:|---|:---:|---|---|"]
    for r in df.itertuples():
        rel = "" if math.isnan(r.rel_diff) else f"{100.0 * r.rel_diff:+.2f}%"
        if r.rule in ("decimals", "upper", "range"):
            check = f"{r.digits} dp" if r.rule == "decimals" else f"{r.rule}, {r.digits} dp"
        elif r.rule == "sigfigs":
            check = f"{r.digits} sig. fig."
        elif r.rule == "abs":
            check = f"+-{r.tolerance:g}"
        else:
            check = "equal"
        lines.append("| " + " | ".join([
            _md_escape(r.quantity), _md_escape(r.printed), _fmt(r.sfuq), rel, check,
            _fmt(bool(r.match)), _md_escape(r.source), _md_escape(r.note)]) + " |")
    return "\n".join(lines) + "\n"


def index_readme(tables: dict[str, pd.DataFrame], figures: list[Path]) -> str:
    """The index README.md: matches per table, every mismatch, the files."""
    import pandas as pd

    total = sum(len(df) for df in tables.values())
    matched = sum(int(df["match"].sum()) for df in tables.values())
    lines = ["# sfuq reproduces Som, IAU Symp. 404", "",
             f"sfuq {__version__}: **{matched} of {total}** printed numbers reproduced to the "
             "digits printed (or within the stated tolerance).", "",
             "| table | matched | total | files |", "|---|---:|---:|---|"]
    for name, df in tables.items():
        lines.append(f"| {TITLES.get(name, name)} | {int(df['match'].sum())} | {len(df)} | "
                     f"[{name}.md]({name}.md), [{name}.csv]({name}.csv) |")
    lines += ["", "## Mismatches", ""]
    bad = pd.concat([df[~df["match"]] for df in tables.values()])
    if bad.empty:
        lines.append("None.")
    else:
        lines += ["| table | quantity | paper | sfuq | rel. diff | note |",
                  "|---|---|---:|---:|---:|---|"]
        for r in bad.itertuples():
            rel = "" if math.isnan(r.rel_diff) else f"{100.0 * r.rel_diff:+.2f}%"
            lines.append(f"| {r.table} | {_md_escape(r.quantity)} | {_md_escape(r.printed)} | "
                         f"{_fmt(r.sfuq)} | {rel} | {_md_escape(r.note)} |")
    lines += ["", "## How to read the tables", "",
              "`paper` is the number as printed; `sfuq` is the model at full precision; "
              "`match` rounds sfuq to the printed digits (decimals or significant figures) and "
              "compares, or uses the stated tolerance, bound or range. Table 2 and Table 3's "
              "vehicle mass ratios use the paper's 118 m/s drag seed (`drag=\"seed\"`, see "
              "`sfuq.missions`); everything else is the converged model.", ""]
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{p.stem}]({p.name})" for p in figures]
        lines.append("")
    return "\n".join(lines)


def reproduce(out_dir, figures: bool = True) -> dict:
    """Write every comparison table, the figures and the index into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Created if needed.
    figures : bool
        Also draw Figs. 1-4.

    Returns
    -------
    dict
        ``tables`` (name -> DataFrame), ``files`` (list of Path written), ``matched``,
        ``total``.
    """
    from .. import paper as paper_mod  # (deferred: see the package docstring)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables = paper_mod.all_tables()
    files = []
    for name, df in tables.items():
        csv = out / f"{name}.csv"
        df.to_csv(csv, index=False)
        md = out / f"{name}.md"
        md.write_text(markdown_table(df, TITLES.get(name, name)), encoding="utf-8")
        files += [csv, md]
    pngs = []
    if figures:
        from ..figures_paper import draw_all

        pngs = draw_all(out)
        files += pngs
    readme = out / "README.md"
    readme.write_text(index_readme(tables, pngs), encoding="utf-8")
    files.append(readme)
    total = sum(len(df) for df in tables.values())
    matched = sum(int(df["match"].sum()) for df in tables.values())
    return dict(tables=tables, files=files, matched=matched, total=total)


def run(args) -> int:
    """Run ``sfuq reproduce``; exit status 0 (mismatches are reported, not errors)."""
    result = reproduce(args.out, figures=not args.no_figures)
    print(f"sfuq reproduce: {result['matched']} of {result['total']} printed numbers reproduced")
    for name, df in result["tables"].items():
        print(f"  {name:16s} {int(df['match'].sum()):3d} / {len(df):3d}")
        for r in df[~df["match"]].itertuples():
            print(f"      mismatch: {r.quantity}: paper {r.printed}, sfuq {r.sfuq:.4g}")
    print(f"wrote {len(result['files'])} files to {args.out}")
    return 0
