"""Prior distributions of the model parameters, read from ``priors/*.toml`` files.

A prior file holds one table per parameter, keyed by the :class:`sfuq.params.Params` field name::

    [structural_fraction]
    dist = "uniform"
    low = 0.06
    high = 0.14
    unit = "-"
    source = "Hill & Petersen (1992), Table 12.1.I: flown stages"
    note = "optional free text"

``dist`` is one of :data:`DISTRIBUTIONS` and takes exactly the arguments listed there; ``unit``
must be the unit of the parameter in :data:`sfuq.params.PARAMETERS` (so ``pump_pressure_rise`` is
in bar, everything else SI) and ``source`` cites where the range comes from. Parameters that the
file does not name keep their nominal values. Loading checks everything and raises
:class:`sfuq.errors.InputFileError` naming the file, the parameter and the problem, including a
distribution whose support leaves the physical domain of the parameter.

Every distribution is a frozen :mod:`scipy.stats` distribution, so that samplers map points of
the unit hypercube to parameter values through its inverse CDF (``ppf``).

Priors are independent unless the file has an optional ``[correlation]`` table::

    [correlation]
    method = "spearman"    # rank correlations (or "kendall"), realized through a Gaussian copula
    pairs = [["isp_lower", "pump_pressure_rise", 0.5],
             ["structural_fraction", "stage_reliability", 0.3]]
    source = "optional citation"
    note = "optional free text"

Each pair names two sampled parameters and their rank correlation in (-1, 1); pairs not listed
are uncorrelated. The dependence is a Gaussian copula (:mod:`sfuq.copula`): every marginal stays
exactly the prior above, and the copula's Pearson correlation of the normal scores is
r = 2 sin(pi rho / 6) for Spearman's rho, r = sin(pi tau / 2) for Kendall's tau (exact for
continuous marginals; rounding an integer parameter adds ties and lowers its rank correlation a
little). The resulting matrix must be positive definite; otherwise the error says which pairs to
relax. ``pairs = []`` states independence explicitly. The table is read as a whole and checked
against the final set of priors, so that a file built on another can replace it as a unit.

Scenarios: a prior file may build on another::

    extends = "default.toml"           # relative to this file
    description = "isp_lower known to 340-360 s"

    [isp_lower]                        # no dist: change single keys of the extended table
    low = 340.0
    note = "a scenario: kerosene engines at least as good as the RD-180"

    [drag_coefficient]                 # with dist: replace the whole table
    dist = "fixed"
    value = 0.3
    unit = "-"
    source = "a scenario"

A table with ``dist`` replaces the extended file's table of that parameter; a table without
it changes only the keys it gives (the parameter must be in the extended file). A
``[correlation]`` table replaces the extended one as a whole. Without a ``description`` the
file is described as extending the other (so that a report never shows the extended file's
description for another scenario). Files may extend files that extend others; a cycle is
refused. The same changes can be given without a file, as overrides
(``sfuq run --set isp_lower.low=340``; :func:`parse_overrides`): ``NAME.KEY=VALUE`` changes one
key of a parameter's table, ``NAME=VALUE`` fixes the parameter at that value. The resolved
priors remember the chain of files (:attr:`PriorSet.chain`), the overrides and which file set
each parameter (:attr:`PriorSet.origins`); :meth:`PriorSet.resolved` is the whole resolved file
as data, which :func:`parse_priors` turns back into the same priors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .copula import (
    MIN_EIGENVALUE,
    GaussianCopula,
    kendall_to_pearson,
    pearson_to_kendall,
    pearson_to_spearman,
    spearman_to_pearson,
)
from .errors import DomainError, InputFileError, SfuqError
from .inputfiles import read_toml, resolve_input
from .params import PARAMETERS, Params, ParamSpec

__all__ = [
    "CORRELATION_METHODS",
    "CorrelationSpec",
    "DISTRIBUTIONS",
    "DistributionSpec",
    "Prior",
    "PriorSet",
    "apply_overrides",
    "check_args",
    "freeze",
    "load_priors",
    "support",
    "parse_overrides",
    "parse_priors",
    "resolve_prior_file",
]

# Unit-hypercube coordinates are kept strictly inside (0, 1) so that the inverse CDF of an
# unbounded distribution stays finite and a half-open domain bound is never hit exactly.
_U_LOW = 2.0**-53
_U_HIGH = 1.0 - 2.0**-53

_META_KEYS = ("dist", "unit", "source", "note")
_TOP_LEVEL_KEYS = ("description", "correlation", "extends")

MAX_EXTENDS = 64
"""Most prior files one ``extends`` chain may hold (the file itself included); a longer chain
is refused, naming the file where the walk stopped."""
_CORRELATION_KEYS = ("method", "pairs", "source", "note")


@dataclass(frozen=True)
class DistributionSpec:
    """One distribution family that a prior file may name.

    Attributes
    ----------
    name : str
        Value of ``dist`` in the file.
    args : tuple of str
        Required arguments, in the order of the documentation.
    description : str
        What the arguments mean.
    """

    name: str
    args: tuple[str, ...]
    description: str


DISTRIBUTIONS: dict[str, DistributionSpec] = {
    d.name: d
    for d in (
        DistributionSpec("uniform", ("low", "high"), "uniform on [low, high]"),
        DistributionSpec(
            "loguniform", ("low", "high"), "log-uniform on [low, high], 0 < low < high"
        ),
        DistributionSpec(
            "normal", ("mean", "std"), "normal (unbounded; only for unbounded parameters)"
        ),
        DistributionSpec(
            "truncnorm",
            ("mean", "std", "low", "high"),
            "normal(mean, std) truncated to [low, high]",
        ),
        DistributionSpec(
            "lognormal",
            ("median", "sigma"),
            "exp(N(log(median), sigma^2)); support (0, inf)",
        ),
        DistributionSpec(
            "triangular", ("low", "mode", "high"), "triangular on [low, high] peaking at mode"
        ),
        DistributionSpec(
            "beta", ("a", "b", "low", "high"), "beta(a, b) scaled to [low, high]"
        ),
        DistributionSpec("fixed", ("value",), "a constant"),
    )
}
"""Distribution families of prior files, keyed by the ``dist`` value."""


@dataclass(frozen=True)
class Prior:
    """The prior of one parameter.

    Attributes
    ----------
    name : str
        Parameter (a :class:`~sfuq.params.Params` field).
    dist : str
        Distribution family, a key of :data:`DISTRIBUTIONS`.
    args : dict
        Arguments of the family [unit of the parameter, except shape arguments].
    unit : str
        Unit of the parameter.
    source : str
        Citation for the range.
    note : str
        Optional free text.
    """

    name: str
    dist: str
    args: dict[str, float]
    unit: str
    source: str
    note: str = ""
    _frozen: Any = field(default=None, repr=False, compare=False)

    @property
    def fixed(self) -> bool:
        """Whether the prior is a constant (not sampled)."""
        return self.dist == "fixed"

    @property
    def spec(self) -> ParamSpec:
        """The parameter's entry of :data:`sfuq.params.PARAMETERS`."""
        return PARAMETERS[self.name]

    @property
    def frozen(self):
        """The frozen :mod:`scipy.stats` distribution (``None`` for ``fixed``)."""
        return self._frozen

    @property
    def support(self) -> tuple[float, float, bool, bool]:
        """``(low, high, low_closed, high_closed)``: the interval the values can take."""
        return support(self.dist, self.args)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF.

        Parameters
        ----------
        u : array_like
            Probabilities [-], clipped into the open interval (0, 1).

        Returns
        -------
        numpy.ndarray
            Parameter values [unit of the parameter]; integer parameters are rounded to the
            nearest integer.
        """
        u = np.clip(np.asarray(u, dtype=float), _U_LOW, _U_HIGH)
        if self.fixed:
            x = np.full(u.shape, float(self.args["value"]))
        else:
            x = np.asarray(self._frozen.ppf(u), dtype=float)
            if "low" in self.args and "high" in self.args:
                # scipy's inverse CDFs can round one unit in the last place past a bound
                x = np.clip(x, float(self.args["low"]), float(self.args["high"]))
        if self.spec.integer:
            x = np.rint(x)
        return x

    def mean(self) -> float:
        """Mean of the distribution [unit of the parameter]."""
        if self.fixed:
            return float(self.args["value"])
        return float(self._frozen.mean())

    def quantile(self, q) -> np.ndarray:
        """Quantiles at probabilities ``q`` [-] (same as :meth:`ppf`, without clipping of q)."""
        return self.ppf(q)

    def describe(self) -> str:
        """The distribution written as in the file, e.g. ``uniform(low=0.06, high=0.14)``."""
        args = ", ".join(f"{k}={v:g}" for k, v in self.args.items())
        return f"{self.dist}({args})"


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


@dataclass(frozen=True)
class PriorSet:
    """The priors of a file: a prior for some parameters, the nominal value for the rest.

    Attributes
    ----------
    priors : dict of str to Prior
        Priors in the order of :data:`sfuq.params.PARAMETERS` (not file order), so that the
        columns of a sample matrix do not depend on how the file is arranged.
    path : pathlib.Path or None
        File the priors were read from.
    description : str
        Optional ``description`` of the file.
    correlation : CorrelationSpec or None
        The file's ``[correlation]`` table (None: independent priors).
    chain : tuple of pathlib.Path
        The file and the files it extends, in that order (``extends``); empty when the priors
        were not read from a file.
    overrides : tuple of str
        Changes made after the files were read (``--set``), as given.
    origins : dict of str to str
        For each parameter, the file (or ``--set ...``) that last set or changed its table.
    """

    priors: dict[str, Prior]
    path: Path | None = None
    description: str = ""
    correlation: CorrelationSpec | None = None
    chain: tuple[Path, ...] = ()
    overrides: tuple[str, ...] = ()
    origins: dict[str, str] = field(default_factory=dict)

    def resolved(self) -> dict[str, Any]:
        """The resolved priors as the data of one prior file (JSON-ready): ``description``,
        one table per parameter (``dist``, its arguments, ``unit``, ``source``, ``note``) and
        ``correlation``; ``parse_priors(resolved())`` gives the same priors."""
        out: dict[str, Any] = {"description": self.description}
        for name, p in self.priors.items():
            out[name] = {"dist": p.dist, **{k: float(v) for k, v in p.args.items()},
                         "unit": p.unit, "source": p.source, **({"note": p.note} if p.note
                                                                 else {})}
        if self.correlation is not None:
            c = self.correlation
            out["correlation"] = {"method": c.method,
                                  "pairs": [[a, b, float(r)] for a, b, r in c.pairs],
                                  **({"source": c.source} if c.source else {}),
                                  **({"note": c.note} if c.note else {})}
        return out

    @property
    def sampled(self) -> tuple[str, ...]:
        """Names of the parameters that are drawn (columns of a sample matrix)."""
        return tuple(n for n, p in self.priors.items() if not p.fixed)

    @property
    def fixed(self) -> dict[str, float]:
        """Parameters set to a constant by the file, with their values."""
        return {n: float(p.args["value"]) for n, p in self.priors.items() if p.fixed}

    @property
    def dimension(self) -> int:
        """Number of sampled parameters."""
        return len(self.sampled)

    @property
    def correlation_matrix(self) -> np.ndarray:
        """The Gaussian copula's Pearson correlation matrix of the normal scores, shape
        (dimension, dimension) in :attr:`sampled` order [-]; the identity for independent
        priors. Read-only."""
        names = self.sampled
        r = self.correlation.matrix(names) if self.correlation else np.eye(len(names))
        r.setflags(write=False)
        return r

    @property
    def correlated(self) -> bool:
        """Whether any two sampled parameters are dependent (a pair with non-zero
        correlation)."""
        return bool(self.correlation) and any(r != 0.0 for _, _, r in self.correlation.pairs)

    def copula(self) -> GaussianCopula:
        """The joint distribution of the sampled parameters: a
        :class:`~sfuq.copula.GaussianCopula` with :attr:`correlation_matrix` and each prior's
        :meth:`Prior.ppf` as marginal [units of the parameters]."""
        names = self.sampled
        return GaussianCopula(self.correlation_matrix,
                              ppfs=[self.priors[n].ppf for n in names], names=names)

    def __len__(self) -> int:
        return len(self.priors)

    def __iter__(self):
        return iter(self.priors.values())

    def __getitem__(self, name: str) -> Prior:
        return self.priors[name]

    def ppf(self, unit: np.ndarray) -> np.ndarray:
        """Map points of the unit hypercube to parameter values.

        Parameters
        ----------
        unit : array_like, shape (n, dimension)
            Points in [0, 1]^dimension, one column per entry of :attr:`sampled`.

        Returns
        -------
        numpy.ndarray, shape (n, dimension)
            Parameter values [units of the parameters].

        Raises
        ------
        sfuq.errors.DomainError
            (a ValueError) if ``unit`` is not of shape (n, dimension).
        """
        unit = np.asarray(unit, dtype=float)
        if unit.ndim != 2 or unit.shape[1] != self.dimension:
            raise DomainError(
                f"unit: expected an array of shape (n, {self.dimension}) (columns "
                f"{', '.join(self.sampled) or 'none'}), got {unit.shape}"
            )
        out = np.empty_like(unit)
        for j, name in enumerate(self.sampled):
            out[:, j] = self.priors[name].ppf(unit[:, j])
        return out

    def params(self, values: np.ndarray | None = None, shape: tuple[int, ...] = (-1,)) -> Params:
        """Build a :class:`~sfuq.params.Params` from a sample matrix.

        Parameters
        ----------
        values : array_like, shape (n, dimension), optional
            Sampled values, one column per entry of :attr:`sampled`. Without it only the fixed
            values are set.
        shape : tuple of int
            Shape each column is reshaped to, e.g. ``(-1, 1)`` to broadcast samples against a
            grid along the second axis.

        Returns
        -------
        Params
            Sampled fields are arrays, fixed fields scalars, the rest nominal.
        """
        kwargs: dict[str, Any] = dict(self.fixed)
        if values is not None:
            values = np.asarray(values, dtype=float)
            for j, name in enumerate(self.sampled):
                kwargs[name] = values[:, j].reshape(shape)
        return Params(**kwargs)

    def unit_cube_problem(self) -> dict[str, Any]:
        """A SALib problem on the unit hypercube, one variable per sampled parameter (bounds
        [0, 1], not the parameters' ranges: the priors' inverse CDFs map a unit design to
        parameter values); see :class:`sfuq.sampling.SaltelliDesign` for a design's own."""
        d = self.dimension
        return {"num_vars": d, "names": list(self.sampled), "bounds": [[0.0, 1.0]] * d}

    def table(self) -> list[dict[str, Any]]:
        """One row per prior: name, distribution, unit, mean, 5 %, 50 % and 95 % points."""
        rows = []
        for p in self:
            q05, q50, q95 = p.quantile(np.array([0.05, 0.5, 0.95]))
            rows.append(
                {
                    "parameter": p.name,
                    "distribution": p.describe(),
                    "unit": p.unit,
                    "mean": p.mean(),
                    "p05": float(q05),
                    "p50": float(q50),
                    "p95": float(q95),
                    "source": p.source,
                }
            )
        return rows


# ---------------------------------------------------------------------------------------------
# Building and checking one prior


def support(dist: str, a: Mapping[str, float]) -> tuple[float, float, bool, bool]:
    """The support of distribution ``dist`` with arguments ``a``: (low, high, whether low is
    attained, whether high is), in the parameter's unit."""
    inf = math.inf
    if dist == "fixed":
        return a["value"], a["value"], True, True
    if dist == "normal":
        return -inf, inf, False, False
    if dist == "lognormal":
        return 0.0, inf, False, False
    lo, hi = a["low"], a["high"]
    return lo, hi, math.isfinite(lo), math.isfinite(hi)


def freeze(dist: str, a: Mapping[str, float]):
    """The frozen :mod:`scipy.stats` distribution of ``dist`` with arguments ``a`` (None for
    ``fixed``); the arguments must have passed :func:`check_args`."""
    if dist == "uniform":
        return stats.uniform(loc=a["low"], scale=a["high"] - a["low"])
    if dist == "loguniform":
        return stats.loguniform(a["low"], a["high"])
    if dist == "normal":
        return stats.norm(loc=a["mean"], scale=a["std"])
    if dist == "truncnorm":
        m, s = a["mean"], a["std"]
        return stats.truncnorm((a["low"] - m) / s, (a["high"] - m) / s, loc=m, scale=s)
    if dist == "lognormal":
        return stats.lognorm(s=a["sigma"], scale=a["median"])
    if dist == "triangular":
        width = a["high"] - a["low"]
        return stats.triang((a["mode"] - a["low"]) / width, loc=a["low"], scale=width)
    if dist == "beta":
        return stats.beta(a["a"], a["b"], loc=a["low"], scale=a["high"] - a["low"])
    return None  # fixed


def check_args(dist: str, a: Mapping[str, float]) -> str | None:
    """The problem with the arguments of a distribution, or None."""
    for k, v in a.items():
        infinite_ok = dist == "truncnorm" and k in ("low", "high")
        if math.isnan(v) or (math.isinf(v) and not infinite_ok):
            return f"argument {k} must be a finite number, got {v!r}"
    if dist in ("uniform", "loguniform", "truncnorm", "triangular", "beta"):
        lo, hi = a["low"], a["high"]
        if not lo < hi:
            what = "empty" if lo == hi else "reversed"
            return f"{what} bounds: low = {lo:g} must be smaller than high = {hi:g}"
        if dist != "truncnorm" and not (math.isfinite(lo) and math.isfinite(hi)):
            return f"bounds must be finite for {dist}, got [{lo:g}, {hi:g}]"
    if dist == "loguniform" and not a["low"] > 0:
        return f"loguniform needs low > 0, got low = {a['low']:g}"
    if dist in ("normal", "truncnorm") and not a["std"] > 0:
        return f"non-positive scale: std = {a['std']:g} must be > 0"
    if dist == "lognormal":
        if not a["sigma"] > 0:
            return f"non-positive scale: sigma = {a['sigma']:g} must be > 0"
        if not a["median"] > 0:
            return f"non-positive scale: median = {a['median']:g} must be > 0"
    if dist == "triangular" and not a["low"] <= a["mode"] <= a["high"]:
        return f"mode = {a['mode']:g} must lie in [low, high] = [{a['low']:g}, {a['high']:g}]"
    if dist == "beta":
        for k in ("a", "b"):
            if not a[k] > 0:
                return f"non-positive shape: {k} = {a[k]:g} must be > 0"
    return None


def _endpoint_ok(x: float, closed: bool, bound: float, bound_open: bool, side: str) -> bool:
    if side == "low":
        return x > bound or (x == bound and not (closed and bound_open))
    return x < bound or (x == bound and not (closed and bound_open))


def _check_domain(name: str, dist: str, a: Mapping[str, float]) -> str | None:
    spec = PARAMETERS[name]
    lo, hi, lo_closed, hi_closed = support(dist, a)
    if dist == "fixed":
        if not bool(spec.contains(lo)):
            kind = " (an integer)" if spec.integer else ""
            return f"value {lo:g} is outside the domain {spec.domain}{kind} [{spec.unit}]"
        return None
    if spec.integer:  # values are rounded to integers
        lo_r, hi_r = float(np.rint(lo)), float(np.rint(hi))
        ok = spec.contains(lo_r) and spec.contains(hi_r)
        if not ok:
            return (
                f"support [{lo:g}, {hi:g}] rounds outside the domain {spec.domain} "
                f"(an integer) [{spec.unit}]"
            )
        return None
    ok = _endpoint_ok(lo, lo_closed, spec.low, spec.low_open, "low") and _endpoint_ok(
        hi, hi_closed, spec.high, spec.high_open, "high"
    )
    if ok:
        return None
    interval = f"{'[' if lo_closed else '('}{lo:g}, {hi:g}{']' if hi_closed else ')'}"
    msg = f"support {interval} of {dist} leaves the physical domain {spec.domain} [{spec.unit}]"
    if dist in ("normal", "lognormal"):
        msg += (
            f"; {dist} is unbounded there, use truncnorm with low and high inside "
            f"{spec.domain}"
        )
    return msg


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def _parse_prior(path: Path | str, name: str, table: Any) -> Prior:
    if name not in PARAMETERS:
        valid = ", ".join(PARAMETERS)
        raise InputFileError(path, name, f"unknown parameter; valid names are: {valid}")
    if not isinstance(table, Mapping):
        raise InputFileError(
            path, name, f"expected a table (e.g. [{name}] with dist = ...), got {table!r}"
        )
    if "dist" not in table:
        raise InputFileError(
            path, name, f"missing 'dist'; one of: {', '.join(DISTRIBUTIONS)}"
        )
    dist = table["dist"]
    if not isinstance(dist, str) or dist not in DISTRIBUTIONS:
        raise InputFileError(
            path, f"{name}.dist",
            f"unknown distribution {dist!r}; valid distributions are: {', '.join(DISTRIBUTIONS)}",
        )
    spec = DISTRIBUTIONS[dist]
    expected = set(spec.args)
    given = {k for k in table if k not in _META_KEYS}
    missing = [k for k in spec.args if k not in given]
    extra = sorted(given - expected)
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing argument(s) {', '.join(missing)}")
        if extra:
            parts.append(f"unexpected argument(s) {', '.join(extra)}")
        raise InputFileError(
            path, name,
            f"{'; '.join(parts)} for {dist}; {dist} takes exactly: {', '.join(spec.args)} "
            f"(plus unit, source, note)",
        )
    args: dict[str, float] = {}
    for k in spec.args:
        v = _number(table[k])
        if v is None:
            raise InputFileError(path, f"{name}.{k}", f"expected a number, got {table[k]!r}")
        args[k] = v
    pspec = PARAMETERS[name]
    for k in ("unit", "source"):
        if k not in table:
            raise InputFileError(path, name, f"missing '{k}'" + (
                f" (the unit of {name} is {pspec.unit!r})" if k == "unit" else
                " (cite where the range comes from)"))
        if not isinstance(table[k], str) or not table[k].strip():
            raise InputFileError(path, f"{name}.{k}", f"expected a non-empty string, "
                                 f"got {table[k]!r}")
    if table["unit"] != pspec.unit:
        raise InputFileError(
            path, f"{name}.unit",
            f"unit {table['unit']!r} does not match the unit of {name}, {pspec.unit!r}; "
            f"give the values in {pspec.unit!r}",
        )
    note = table.get("note", "")
    if not isinstance(note, str):
        raise InputFileError(path, f"{name}.note", f"expected a string, got {note!r}")
    problem = check_args(dist, args) or _check_domain(name, dist, args)
    if problem:
        raise InputFileError(path, name, problem)
    return Prior(name, dist, args, table["unit"], table["source"], note, freeze(dist, args))


# ---------------------------------------------------------------------------------------------
# The [correlation] table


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


def _parse_correlation(path: Path | str, table: Any, priors: Mapping[str, Prior]
                       ) -> CorrelationSpec:
    """Check a ``[correlation]`` table against the final priors of a file and build its spec.

    The table is checked as a whole against ``priors`` (all the file's parameter tables), so
    that it can be replaced as one unit when one prior file is built on another.
    """
    key = "correlation"
    if not isinstance(table, Mapping):
        raise InputFileError(path, key, f"expected a table [correlation] with method = ... and "
                             f"pairs = [...], got {table!r}")
    unknown = [k for k in table if k not in _CORRELATION_KEYS]
    if unknown:
        raise InputFileError(path, f"{key}.{unknown[0]}", f"unknown key; valid keys of "
                             f"[correlation] are: {', '.join(_CORRELATION_KEYS)}")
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
        value = _number(rank)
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


def parse_priors(data: Mapping[str, Any], path: Path | str = "<priors>", *,
                 origins: Mapping[str, str] | None = None, chain=(), overrides=()) -> PriorSet:
    """Build and check a :class:`PriorSet` from the parsed contents of a prior file.

    Parameters
    ----------
    data : mapping
        Parsed TOML: one table per parameter, plus an optional ``description`` string and an
        optional ``[correlation]`` table (resolved: no ``extends``, see
        :func:`resolve_prior_file`).
    path : path-like or str
        Name of the file, used in error messages.
    origins : mapping, optional
        Per parameter (and ``correlation``), the file or override that set its table, named in
        its error messages instead of ``path``.
    chain, overrides
        Recorded in the result (:attr:`PriorSet.chain`, :attr:`PriorSet.overrides`).

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file, the parameter (or key) and the problem.
    """
    origins = dict(origins or {})
    if "extends" in data:
        raise InputFileError(path, "extends", "not resolved: read the file with load_priors")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise InputFileError(origins.get("description", path), "description",
                             f"expected a string, got {description!r}")
    parsed = {}
    for name, table in data.items():
        if name in _TOP_LEVEL_KEYS:
            continue
        parsed[name] = _parse_prior(origins.get(name, path), name, table)
    if not parsed:
        raise InputFileError(path, None, "no parameters: add at least one [parameter] table")
    ordered = {n: parsed[n] for n in PARAMETERS if n in parsed}
    correlation = (_parse_correlation(origins.get("correlation", path), data["correlation"],
                                      ordered) if "correlation" in data else None)
    return PriorSet(ordered, Path(path) if not isinstance(path, Path) else path, description,
                    correlation, tuple(Path(p) for p in chain), tuple(overrides),
                    {n: str(origins.get(n, path)) for n in ordered})


# ---------------------------------------------------------------------------------------------
# Scenarios: files that extend others, and overrides


def resolve_prior_file(path: str | Path) -> tuple[dict[str, Any], tuple[Path, ...],
                                                  dict[str, str]]:
    """The data of a prior file with the files it ``extends`` merged in.

    Parameters
    ----------
    path : path-like
        A prior file.

    Returns
    -------
    data : dict
        One resolved file: no ``extends``, a table per parameter, ``description`` and
        ``correlation`` as they end up.
    chain : tuple of pathlib.Path
        The file, then the file it extends, and so on (each as resolved on disk).
    origins : dict
        Per parameter (and ``correlation``), the file that last set or changed its table.

    Raises
    ------
    sfuq.errors.InputFileError
        A file missing, unreadable or not TOML (see :func:`sfuq.inputfiles.resolve_input`),
        ``extends`` not a file name, a cycle (the chain is named), a chain longer than
        :data:`MAX_EXTENDS` files, or a table that changes keys of a parameter the extended
        file does not have.
    """
    return _resolve(Path(path))


def _resolve(path: Path):
    """Walk the ``extends`` chain from ``path`` to the file that extends none (iteratively, at
    most :data:`MAX_EXTENDS` files), then merge from that file back to ``path``."""
    here = resolve_input(path, "prior file")
    files: list[tuple[Path, Path, dict]] = []  # (path as named, resolved, data), child first
    while True:
        if here in (f[1] for f in files):
            cycle = " -> ".join(f[1].name for f in (*files, (path, here)))
            raise InputFileError(files[-1][0], "extends", "the files extend each other in a "
                                 f"cycle: {cycle}")
        if len(files) == MAX_EXTENDS:
            raise InputFileError(files[-1][0], "extends", f"the chain of prior files extending "
                                 f"each other is longer than {MAX_EXTENDS} files, the most "
                                 f"sfuq follows (it starts at {files[0][0]})")
        data = read_toml(path, "prior file")
        files.append((path, here, data))
        ext = data.get("extends")
        if ext is None:
            break
        if not isinstance(ext, str) or not ext.strip():
            raise InputFileError(path, "extends", f"expected the name of a prior file (relative "
                                 f"to this one), got {ext!r}")
        parent_path = path.parent / ext
        here = resolve_input(parent_path, "prior file", named_by=(path, "extends", ext))
        path = parent_path

    root_path, root_here, root = files[-1]
    merged = dict(root)
    origins = {k: str(root_path) for k in root if k not in ("description", "extends")}
    chain: tuple[Path, ...] = (root_here,)
    for path, here, data in reversed(files[:-1]):
        parent, ext = merged, data["extends"]
        merged = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in parent.items()}
        for key, value in data.items():
            if key == "extends":
                continue
            if key in ("description", "correlation") or not isinstance(value, Mapping) or (
                    "dist" in value):
                merged[key] = value  # a whole table (or a malformed one, refused by the parser)
            elif key not in parent:
                raise InputFileError(path, key, f"changes keys of {key}, which the extended "
                                     f"file {ext} does not have: give a whole table with "
                                     "dist = ...")
            else:
                merged[key] = {**parent[key], **value}
            if key != "description":
                origins[key] = str(path)
        if "description" not in data:
            base = parent.get("description", "")
            merged["description"] = (f"{path.stem}: extends {ext}"
                                     + (f" ({base})" if isinstance(base, str) and base else ""))
        chain = (here, *chain)
    return merged, chain, origins


def parse_overrides(items) -> dict[str, Any]:
    """``["isp_lower.low=340", "drag_coefficient=0.3", ...]`` as ``{"isp_lower.low": 340.0,
    ...}``, checking the names (values of ``dist``, ``unit``, ``source`` and ``note`` stay
    strings, the others are numbers).

    Raises
    ------
    sfuq.errors.SfuqError
        A malformed item, an unknown parameter (the valid ones listed) or a value that is not a
        number.
    """
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = str(item).partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise SfuqError(f"--set expects NAME=VALUE or NAME.KEY=VALUE, got {item!r}")
        param, _, key = name.partition(".")
        if param not in PARAMETERS:
            raise SfuqError(f"--set {name}: unknown parameter {param!r}; valid names: "
                            + ", ".join(PARAMETERS))
        if key in _META_KEYS:
            out[name] = value
            continue
        try:
            out[name] = float(value)
        except ValueError:
            raise SfuqError(f"--set {name}: expected a number, got {value!r}") from None
    return out


def apply_overrides(data: Mapping[str, Any], origins: Mapping[str, str],
                    overrides: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """Resolved prior data with overrides applied (see :func:`parse_overrides`).

    ``NAME.KEY = value`` changes one key of the parameter's table (the parameter must have
    one); ``NAME = value`` fixes the parameter at ``value`` [unit of the parameter].

    Returns
    -------
    data, origins
        The changed data, and the origins with ``--set NAME...`` for every changed parameter.

    Raises
    ------
    sfuq.errors.SfuqError
        A key change for a parameter that the priors do not have.
    """
    data = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    origins = dict(origins)
    for name, value in overrides.items():
        param, _, key = name.partition(".")
        label = f"--set {name}={value:g}" if isinstance(value, float) else f"--set {name}={value}"
        if key:
            if param not in data or not isinstance(data[param], Mapping):
                raise SfuqError(f"{label}: the priors have no table for {param} (it keeps its "
                                f"nominal value); use --set {param}=VALUE to fix it at a value")
            data[param][key] = value
        else:
            if isinstance(value, str):
                raise SfuqError(f"{label}: expected a number")
            data[param] = {"dist": "fixed", "value": value, "unit": PARAMETERS[param].unit,
                           "source": label[len("--set "):] + " (set on the command line)"}
        origins[param] = label
    return data, origins


def load_priors(path: str | Path, overrides: Mapping[str, Any] | None = None) -> PriorSet:
    """Read and check a prior file (and the files it extends).

    Parameters
    ----------
    path : path-like
        A ``priors/*.toml`` file.
    overrides : mapping, optional
        Changes after reading (see :func:`parse_overrides`), e.g. ``{"isp_lower.low": 340.0}``.

    Returns
    -------
    PriorSet

    Raises
    ------
    sfuq.errors.InputFileError
        If a file is missing, is not valid TOML, or any prior is wrong; the message names the
        file (or the override), the parameter and what is wrong.
    """
    path = Path(path)
    data, chain, origins = resolve_prior_file(path)
    labels: tuple[str, ...] = ()
    if overrides:
        data, origins = apply_overrides(data, origins, overrides)
        labels = tuple(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in overrides.items())
    return parse_priors(data, path, origins=origins, chain=chain, overrides=labels)


