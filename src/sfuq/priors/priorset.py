"""The priors of one file: :class:`Prior` (one parameter's distribution) and :class:`PriorSet`
(all of them, with their dependence), read from the resolved data of a prior file
(:func:`parse_priors`; files, ``extends`` and ``--set`` are :mod:`sfuq.priors.files`).

A prior's family is a registered :class:`sfuq.priors.families.Family`: this module asks the
family for the checks, the support, the frozen distribution and the inverse CDF, and never names
one. Values are in the parameter's unit (SI, except ``pump_pressure_rise`` in bar).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DomainError, InputFileError
from ..params import PARAMETERS, Params, ParamSpec
from .copula import GaussianCopula
from .correlation import CorrelationSpec, parse_correlation
from .families import DISTRIBUTIONS, U_HIGH, U_LOW, Family, as_number, family

__all__ = ["META_KEYS", "TOP_LEVEL_KEYS", "Prior", "PriorSet", "parse_prior", "parse_priors"]

META_KEYS = ("dist", "unit", "source", "note")
"""The keys of a parameter's table besides the arguments of its family."""
TOP_LEVEL_KEYS = ("description", "correlation", "extends")
"""The top-level keys of a prior file other than the parameters' tables."""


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
        Arguments of the family [unit of the parameter, except those of
        :attr:`Family.units <sfuq.priors.families.Family.units>`].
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
    _family: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        # the family is looked up once, so that a prior keeps working if its family is later
        # unregistered; the frozen distribution is built when the caller did not pass it
        if self._family is None:
            object.__setattr__(self, "_family", family(self.dist))
        if self._frozen is None:
            object.__setattr__(self, "_frozen", self._family.frozen(self.args))

    @property
    def family(self) -> Family:
        """The distribution family (:class:`sfuq.priors.families.Family`)."""
        return self._family

    @property
    def fixed(self) -> bool:
        """Whether the prior is a constant (not sampled)."""
        return not self._family.sampled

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
        return self._family.support(self.args)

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
        u = np.clip(np.asarray(u, dtype=float), U_LOW, U_HIGH)
        x = self._family.ppf(self.args, u, self._frozen)
        if self.spec.integer:
            x = np.rint(x)
        return x

    def mean(self) -> float:
        """Mean of the distribution [unit of the parameter]."""
        return self._family.mean(self.args, self._frozen)

    def quantile(self, q) -> np.ndarray:
        """Quantiles at probabilities ``q`` [-] (same as :meth:`ppf`, without clipping of q)."""
        return self.ppf(q)

    def describe(self) -> str:
        """The distribution written as in the file, e.g. ``uniform(low=0.06, high=0.14)``."""
        args = ", ".join(f"{k}={v:g}" for k, v in self.args.items())
        return f"{self.dist}({args})"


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
        return {n: p.mean() for n, p in self.priors.items() if p.fixed}  # a constant's mean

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
        :class:`~sfuq.priors.copula.GaussianCopula` with :attr:`correlation_matrix` and each prior's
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


def parse_prior(path: Path | str, name: str, table: Any) -> Prior:
    """Build and check the prior of parameter ``name`` from its table in a prior file.

    The table's ``dist`` names a registered family (:data:`DISTRIBUTIONS`), which checks its
    arguments and its support against the parameter's physical domain.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming ``path``, the parameter (or ``name.key``) and the problem: an unknown parameter
        or family (the valid ones listed), missing or unexpected arguments, a unit other than
        the parameter's, bad arguments, or a support outside the domain.
    """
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
    given = {k for k in table if k not in META_KEYS}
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
        v = as_number(table[k])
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
    problem = spec.check(args) or spec.domain_problem(pspec, args)
    if problem:
        raise InputFileError(path, name, problem)
    return Prior(name, dist, args, table["unit"], table["source"], note, spec.frozen(args), spec)


# ---------------------------------------------------------------------------------------------
# The priors of a file


def parse_priors(data: Mapping[str, Any], path: Path | str = "<priors>", *,
                 origins: Mapping[str, str] | None = None, chain=(), overrides=()) -> PriorSet:
    """Build and check a :class:`PriorSet` from the parsed contents of a prior file.

    Parameters
    ----------
    data : mapping
        Parsed TOML: one table per parameter, plus an optional ``description`` string and an
        optional ``[correlation]`` table (resolved: no ``extends``, see
        :func:`sfuq.priors.files.resolve_prior_file`).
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
        if name in TOP_LEVEL_KEYS:
            continue
        parsed[name] = parse_prior(origins.get(name, path), name, table)
    if not parsed:
        raise InputFileError(path, None, "no parameters: add at least one [parameter] table")
    ordered = {n: parsed[n] for n in PARAMETERS if n in parsed}
    correlation = (parse_correlation(origins.get("correlation", path), data["correlation"],
                                     ordered) if "correlation" in data else None)
    return PriorSet(ordered, Path(path) if not isinstance(path, Path) else path, description,
                    correlation, tuple(Path(p) for p in chain), tuple(overrides),
                    {n: str(origins.get(n, path)) for n in ordered})

