"""The ``[correlation]`` table of a prior file: rank correlations of pairs of parameters.

::

    [correlation]
    method = "spearman"    # rank correlations (or "kendall"), realized through a Gaussian copula
    pairs = [["isp_lower", "pump_pressure_rise", 0.5]]
    source = "optional citation"
    note = "optional free text"

The table is read as a whole (:func:`parse_correlation`) and checked against the final set of
priors of a file, so that a file built on another can replace it as a unit. The conversions of
rank correlations to the copula's Pearson correlation are those of :mod:`sfuq.priors.copula`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputFileError
from ..params import PARAMETERS
from .copula import (
    MIN_EIGENVALUE,
    kendall_to_pearson,
    pearson_to_kendall,
    pearson_to_spearman,
    spearman_to_pearson,
)
from .families import as_number

__all__ = ["CORRELATION_KEYS", "CORRELATION_METHODS", "CorrelationSpec", "parse_correlation"]

CORRELATION_KEYS = ("method", "pairs", "source", "note")
"""The keys a ``[correlation]`` table may hold."""

CORRELATION_METHODS: dict[str, tuple[Any, Any, str]] = {
    "spearman": (spearman_to_pearson, pearson_to_spearman, "r = 2 sin(pi rho / 6)"),
    "kendall": (kendall_to_pearson, pearson_to_kendall, "r = sin(pi tau / 2)"),
}
"""Rank correlations a ``[correlation]`` table may state: method -> (to the copula's Pearson
correlation, back from it, the conversion written out)."""


@dataclass(frozen=True)
class CorrelationSpec:
    """The ``[correlation]`` table of a prior file: rank correlations of pairs of parameters.

    Attributes
    ----------
    method : str
        ``spearman`` or ``kendall`` (a key of :data:`CORRELATION_METHODS`).
    pairs : tuple of (str, str, float)
        (parameter, parameter, requested rank correlation [-]) in file order, each pair once.
    source : str
        Optional citation for the correlations.
    note : str
        Optional free text.
    """

    method: str
    pairs: tuple[tuple[str, str, float], ...]
    source: str = ""
    note: str = ""

    @property
    def conversion(self) -> str:
        """The rank-to-Pearson conversion used, written out."""
        return CORRELATION_METHODS[self.method][2]

    def pearson(self, rank: float) -> float:
        """The copula's Pearson correlation of the normal scores for a rank correlation [-]."""
        return float(CORRELATION_METHODS[self.method][0](rank))

    def matrix(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """The copula's Pearson correlation matrix over ``names`` [-] (identity off the pairs).

        Parameters
        ----------
        names : sequence of str
            Parameters, in the order of the rows and columns; every paired parameter must be
            among them.
        """
        index = {n: i for i, n in enumerate(names)}
        r = np.eye(len(names))
        for a, b, rank in self.pairs:
            i, j = index[a], index[b]
            r[i, j] = r[j, i] = self.pearson(rank)
        return r

    def table(self) -> list[dict[str, Any]]:
        """One row per pair: ``parameter_1``, ``parameter_2``, ``method``, ``requested`` (the
        rank correlation of the file) and ``pearson`` (the copula's correlation) [-]."""
        return [{"parameter_1": a, "parameter_2": b, "method": self.method,
                 "requested": float(rank), "pearson": self.pearson(rank)}
                for a, b, rank in self.pairs]

    def config(self) -> dict[str, Any]:
        """JSON-ready description (method, pairs as lists, conversion, source, note)."""
        return {"method": self.method, "pairs": [[a, b, float(r)] for a, b, r in self.pairs],
                "conversion": self.conversion, "source": self.source, "note": self.note}




def _pair_label(a: str, b: str, rank: float) -> str:
    return f"{a} ~ {b} ({rank:g})"


def _relaxation_hint(spec: CorrelationSpec, names: tuple[str, ...]) -> str:
    """Which pairs to relax so that the copula's matrix becomes positive definite.

    Two diagnostics: the pairs whose removal alone makes the matrix valid (tried one by one),
    and each pair's share 2 r_ab v_a v_b of the smallest eigenvalue lambda = v^T R v (v its unit
    eigenvector): a negative share pulls lambda below zero, and shrinking that pair toward 0
    raises lambda at the rate -2 v_a v_b sign(r_ab) (first order). Pairs are listed by share,
    most negative first.
    """
    r = spec.matrix(names)
    _, vecs = np.linalg.eigh(r)
    v = vecs[:, 0]
    index = {n: i for i, n in enumerate(names)}
    shares = []
    for k, (a, b, _) in enumerate(spec.pairs):
        i, j = index[a], index[b]
        shares.append((2.0 * r[i, j] * v[i] * v[j], k))
    shares.sort()
    culprits = [k for share, k in shares if share < 0.0]
    alone = []
    for _, k in shares:
        rest = CorrelationSpec(spec.method, spec.pairs[:k] + spec.pairs[k + 1:])
        if np.linalg.eigvalsh(rest.matrix(names))[0] > MIN_EIGENVALUE:
            alone.append(k)
    label = [_pair_label(*spec.pairs[k]) for k in range(len(spec.pairs))]
    if alone:
        return ("relax one of: " + ", ".join(label[k] for k in alone)
                + " (removing any one of them alone makes the matrix valid)")
    listed = ", ".join(label[k] for k in culprits[:6])
    return (f"relax several of, most effective first: {listed} (no single pair's removal is "
            f"enough)")


def parse_correlation(path: Path | str, table: Any, priors: Mapping[str, Any]
                      ) -> CorrelationSpec:
    """Check a ``[correlation]`` table against the final priors of a file and build its spec.

    The table is checked as a whole against ``priors`` (all the file's parameter tables), so
    that it can be replaced as one unit when one prior file is built on another.

    Parameters
    ----------
    path : path-like or str
        The file (or override) named in error messages.
    table : Any
        The table as read.
    priors : mapping of str to sfuq.priors.Prior
        Every prior of the file, in :data:`sfuq.params.PARAMETERS` order.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file, the key (``correlation.pairs[k]``, ...) and the problem; for a matrix
        that is not positive definite, which pairs to relax.
    """
    key = "correlation"
    if not isinstance(table, Mapping):
        raise InputFileError(path, key, f"expected a table [correlation] with method = ... and "
                             f"pairs = [...], got {table!r}")
    unknown = [k for k in table if k not in CORRELATION_KEYS]
    if unknown:
        raise InputFileError(path, f"{key}.{unknown[0]}", f"unknown key; valid keys of "
                             f"[correlation] are: {', '.join(CORRELATION_KEYS)}")
    methods = ", ".join(CORRELATION_METHODS)
    if "method" not in table:
        raise InputFileError(path, key, f"missing 'method'; one of: {methods} (rank "
                             f"correlations, realized through a Gaussian copula)")
    method = table["method"]
    if not isinstance(method, str) or method not in CORRELATION_METHODS:
        raise InputFileError(path, f"{key}.method",
                             f"unknown method {method!r}; valid methods are: {methods}")
    texts = {}
    for k in ("source", "note"):
        v = table.get(k, "")
        if not isinstance(v, str):
            raise InputFileError(path, f"{key}.{k}", f"expected a string, got {v!r}")
        texts[k] = v
    if "pairs" not in table:
        raise InputFileError(path, key, "missing 'pairs', e.g. pairs = [[\"isp_lower\", "
                             "\"pump_pressure_rise\", 0.5]] (an empty list: independent)")
    raw = table["pairs"]
    if not isinstance(raw, list):
        raise InputFileError(path, f"{key}.pairs", f"expected a list of [parameter, parameter, "
                             f"correlation] triples, got {raw!r}")
    sampled = [n for n, p in priors.items() if not p.fixed]
    seen: dict[frozenset, int] = {}
    pairs = []
    for k, item in enumerate(raw):
        where = f"{key}.pairs[{k}]"
        if not (isinstance(item, list) and len(item) == 3):
            raise InputFileError(path, where, f"expected [parameter, parameter, correlation], "
                                 f"got {item!r}")
        a, b, rank = item
        for name in (a, b):
            if not isinstance(name, str):
                raise InputFileError(path, where, f"expected a parameter name, got {name!r}")
            if name not in PARAMETERS:
                raise InputFileError(path, where, f"unknown parameter {name!r}; valid names "
                                     f"are: {', '.join(PARAMETERS)}")
            if name not in priors or priors[name].fixed:
                state = "fixed by this file" if name in priors else (
                    "not in this file (it keeps its nominal value)")
                raise InputFileError(path, where, f"{name!r} is {state}; only sampled "
                                     f"parameters can be correlated: "
                                     f"{', '.join(sampled) or '(none)'}")
        if a == b:
            raise InputFileError(path, where, f"{a!r} is paired with itself; a pair names "
                                 f"two different parameters")
        value = as_number(rank)
        if value is None or not math.isfinite(value):
            raise InputFileError(path, where, f"correlation must be a finite number, "
                                 f"got {rank!r}")
        if not -1.0 < value < 1.0:
            raise InputFileError(path, where, f"correlation {value:g} of {a} and {b} must lie "
                                 f"strictly between -1 and 1")
        pair = frozenset((a, b))
        if pair in seen:
            raise InputFileError(path, where, f"pair {a} ~ {b} given twice, also in "
                                 f"{key}.pairs[{seen[pair]}]; give each pair once")
        seen[pair] = k
        pairs.append((a, b, value))
    spec = CorrelationSpec(method, tuple(pairs), texts["source"], texts["note"])
    names = tuple(n for n in PARAMETERS if n in sampled)
    if pairs:
        smallest = float(np.linalg.eigvalsh(spec.matrix(names))[0])
        if smallest <= MIN_EIGENVALUE:
            raise InputFileError(
                path, f"{key}.pairs",
                f"the pairs are inconsistent: the copula's Pearson correlation matrix "
                f"({spec.conversion}) is not positive definite (smallest eigenvalue "
                f"{smallest:.3g}, must be > {MIN_EIGENVALUE:g}); "
                + _relaxation_hint(spec, names),
            )
    return spec


