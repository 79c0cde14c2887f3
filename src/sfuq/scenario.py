"""The priors a stored study ran with, as its report and a comparison show them.

A study's manifest records its prior file, every file of its ``extends`` chain with its
SHA-256, the ``--set`` overrides and the resolved priors themselves (see
:func:`sfuq.runner.run_study` and :mod:`sfuq.priors`), so a report describes the priors the
samples were drawn from using the manifest alone: the prior files it names lie outside the
results directory and are never opened (a read-only command reads only the directories it was
given), whether or not they still exist or have changed since.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .params import PARAMETERS
from .priors import parse_priors

__all__ = ["priors_of", "priors_blocks", "prior_differences", "paper_quantile", "paper_columns"]


def priors_of(manifest: dict[str, Any]):
    """The priors a stored study ran with: the resolved priors recorded in its manifest.

    The prior files the manifest names are never opened: they lie outside the results
    directory, and a report or a comparison reads nothing but what it was given. The note
    gives the recorded file and its SHA-256 when the study ran.

    Returns
    -------
    priors : sfuq.priors.PriorSet or None
        None when the manifest records no resolved priors, or ones that cannot be read.
    note : str
        Provenance, for the report (Markdown).
    """
    rec = manifest.get("priors") or {}
    path = rec.get("path")
    if not rec.get("resolved"):
        return None, "The manifest records no resolved priors."
    try:
        priors = parse_priors(rec["resolved"], path or "<manifest>",
                              origins=rec.get("origins") or {},
                              chain=[c["path"] for c in rec.get("chain") or []],
                              overrides=rec.get("overrides") or [])
    except Exception as exc:  # noqa: BLE001 - the manifest may come from anyone
        return None, f"The priors recorded in the manifest could not be read ({exc})."
    note = "The samples were drawn from the resolved priors recorded in the manifest"
    if path:
        sha = rec.get("sha256")
        note += (f", from the prior file `{path}`"
                 + (f" (SHA-256 `{sha}` when the study ran)" if sha else "")
                 + "; the file itself is not read")
    return priors, note + "."


def _chain_table(rec: dict[str, Any]) -> pd.DataFrame:
    rows = []
    for i, c in enumerate(rec.get("chain") or []):
        rows.append({"file": c["path"], "role": "prior file of the study" if i == 0 else
                     f"extended by {Path(rec['chain'][i - 1]['path']).name}",
                     "sha256": c["sha256"]})
    return pd.DataFrame(rows, columns=["file", "role", "sha256"])


def paper_quantile(prior, value: float) -> float:
    """The quantile of ``prior`` at which ``value`` lies, i.e. its CDF there [-]; NaN for a
    fixed prior. A family without a CDF is inverted through its inverse CDF by bisection."""
    if prior.fixed:
        return math.nan
    frozen = prior.frozen
    if frozen is not None and hasattr(frozen, "cdf"):
        return float(frozen.cdf(value))
    lo, hi = 0.0, 1.0
    for _ in range(60):  # the CDF to 1e-18 by bisection of the inverse CDF
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(prior.ppf(np.array([mid]))[0]) < value else (lo, mid)
    return 0.5 * (lo + hi)


def paper_columns(table: pd.DataFrame, priors) -> pd.DataFrame:
    """The priors table with each parameter's paper value (``paper``, its nominal value in
    :data:`sfuq.params.PARAMETERS`) and its quantile under the prior (``paper_quantile``),
    before the ``source`` column."""
    names = list(table["parameter"])
    at = list(table.columns).index("source") if "source" in table else len(table.columns)
    table = table.copy()
    table.insert(at, "paper", [PARAMETERS[n].nominal for n in names])
    table.insert(at + 1, "paper_quantile",
                 [paper_quantile(priors.priors[n], PARAMETERS[n].nominal) for n in names])
    return table


def priors_blocks(rep, manifest: dict[str, Any]) -> None:
    """The report's "Priors" subsection: provenance, the chain of files, the overrides and the
    resolved priors (quantiles in the parameters' units)."""
    rec = manifest.get("priors") or {}
    priors, note = priors_of(manifest)
    chain = rec.get("chain") or []
    overrides = rec.get("overrides") or []
    desc = rec.get("description") or (priors.description if priors is not None else "")
    rep.para(note + (f" Description: {desc}" if desc else ""))
    if len(chain) > 1:
        rep.table("prior_chain", _chain_table(rec), "The prior file and the files it extends "
                  "(`extends`), each with its SHA-256 when the study ran.")
    if overrides:
        rep.para("Changed on the command line (`sfuq run --set`): "
                 + ", ".join(f"`{o}`" for o in overrides) + ".")
    if priors is not None:
        table = paper_columns(pd.DataFrame(priors.table()), priors)
        if len(chain) > 1 or overrides:
            table["set in"] = [Path(priors.origins.get(n, "")).name
                               if not str(priors.origins.get(n, "")).startswith("--set")
                               else priors.origins[n] for n in table["parameter"]]
        rep.table("priors", table, "Priors of the sampled and fixed parameters (quantiles in "
                  "the parameter's unit), with the paper's value and the quantile of the prior "
                  "at which it lies (`paper_quantile`: 0.5 for a prior centred on the paper's "
                  "value; empty for a fixed one).")
        return
    # a file the manifest names but that is not a prior file is never copied into the
    # report: the manifest may come from anyone
    fixed = rec.get("fixed")
    if fixed:
        rep.table("fixed_parameters", pd.DataFrame(sorted(fixed.items()),
                                                   columns=["parameter", "value"]),
                  "Parameters fixed by the priors (values in the units of sfuq.params).")


def prior_differences(priors: list, labels: list[str]) -> pd.DataFrame:
    """The parameters whose priors differ between studies.

    Parameters
    ----------
    priors : list of sfuq.priors.PriorSet or None
        One per study (None: unknown).
    labels : list of str
        Study labels, the columns of the table.

    Returns
    -------
    pandas.DataFrame
        One row per differing parameter (and ``correlation`` when the rank correlations
        differ): ``parameter``, ``unit`` and one column per study with the distribution as
        written (``nominal`` when the priors do not name the parameter, ``?`` when unknown).
    """
    rows = []
    for name, spec in PARAMETERS.items():
        cells = []
        for p in priors:
            if p is None:
                cells.append("?")
            elif name in p.priors:
                cells.append(p.priors[name].describe())
            else:
                cells.append(f"nominal ({spec.nominal:g})")
        if len(set(cells)) > 1:
            rows.append({"parameter": name, "unit": spec.unit, **dict(zip(labels, cells,
                                                                          strict=True))})
    corr = []
    for p in priors:
        if p is None:
            corr.append("?")
        elif p.correlation is None or not p.correlated:
            corr.append("independent")
        else:
            corr.append("; ".join(f"{a} ~ {b} {r:g}" for a, b, r in p.correlation.pairs)
                        + f" ({p.correlation.method})")
    if len(set(corr)) > 1:
        rows.append({"parameter": "correlation", "unit": "-", **dict(zip(labels, corr,
                                                                         strict=True))})
    return pd.DataFrame(rows, columns=["parameter", "unit", *labels])
