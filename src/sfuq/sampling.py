"""Samplers: points of the unit hypercube mapped through the priors' inverse CDFs.

Every sampler has the same shape, ``sampler(priors, n, rng=None, **options) -> ndarray`` of
shape ``(rows, priors.dimension)`` in the units of the parameters, and is chosen by name from
:data:`SAMPLERS`:

``mc``
    independent uniform points (plain Monte Carlo);
``lhs``
    Latin hypercube, :class:`scipy.stats.qmc.LatinHypercube` (one point per stratum and axis);
``sobol``
    scrambled Sobol' points, :class:`scipy.stats.qmc.Sobol`; ``n`` should be a power of two;
``saltelli``
    Saltelli's design for Sobol' indices, :func:`SALib.sample.sobol.sample`; ``n`` is the base
    size N and the design has N (D + 2) rows, or N (2 D + 2) with ``second_order=True`` (D is
    the number of groups when groups are given).

Dependent priors (a prior file with a ``[correlation]`` table, see :mod:`sfuq.priors`) are
sampled through their Gaussian copula, so that every marginal is still exactly its prior:

* ``mc`` and ``sobol`` map each point u of the unit hypercube to Phi(Phi^-1(u) L^T), L the
  Cholesky factor of the copula's correlation matrix, before the inverse CDFs. The points are
  then dependent with uniform marginals; for ``sobol`` the transformed points are still a
  randomized quasi-Monte Carlo design of the (smooth) composite map, but the one-dimensional
  balance of a correlated coordinate is lost;
* ``lhs`` keeps every marginal's strata: the Latin hypercube is drawn as for independent priors
  and each column is then reordered by Iman and Conover's method
  (:func:`sfuq.priors.copula.iman_conover`) toward the copula's correlation, which moves values
  between rows but changes none.

The extra draws (score permutations for ``lhs``) come after the independent ones from the same
generator, so one seed fixes the sample. Independent priors take exactly the path above, and
give the same samples as before there was a copula. A Saltelli design assumes independent
inputs and is refused for correlated priors.

``rng`` follows Scientific Python SPEC 7: None, an int, a :class:`numpy.random.SeedSequence` or
a :class:`numpy.random.Generator`, normalized once with :func:`numpy.random.default_rng`.
The unit-hypercube generators (``unit_*``) are public so that their properties can be tested
independently of any prior.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import qmc

from .errors import DomainError, SfuqError
from .priors import PriorSet
from .priors.copula import GaussianCopula, iman_conover

__all__ = [
    "FactorPriors",
    "QMC_SAMPLERS",
    "SAMPLERS",
    "SaltelliDesign",
    "SobolSizeWarning",
    "UNIT_SAMPLERS",
    "choice_codes",
    "group_names",
    "with_factors",
    "default_replicates",
    "is_power_of_two",
    "saltelli_rows",
    "saltelli_step",
    "sample",
    "sample_lhs",
    "sample_mc",
    "sample_replicated",
    "sample_saltelli",
    "sample_sobol",
    "spawn",
    "unit_lhs",
    "unit_mc",
    "unit_saltelli",
    "unit_sobol",
]


class SobolSizeWarning(UserWarning):
    """A Sobol' sample size that is not a power of two (the balance properties are lost)."""


def is_power_of_two(n: int) -> bool:
    """Whether ``n`` is 1, 2, 4, 8, ..."""
    return n >= 1 and (n & (n - 1)) == 0


def spawn(rng=None, n: int = 1) -> list[np.random.Generator]:
    """Independent child generators of ``rng`` (SPEC 7).

    Parameters
    ----------
    rng : None, int, SeedSequence or Generator
        Parent; normalized once with :func:`numpy.random.default_rng`.
    n : int
        Number of children.

    Returns
    -------
    list of numpy.random.Generator
        Children from :meth:`numpy.random.SeedSequence.spawn` of the parent's bit generator
        seed sequence.
    """
    rng = np.random.default_rng(rng)
    return [np.random.default_rng(s) for s in rng.bit_generator.seed_seq.spawn(n)]


def _check_size(n: int, what: str = "n") -> int:
    """A sample size as an int; :class:`~sfuq.errors.DomainError` unless an integer >= 1."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise DomainError(f"{what} must be a positive integer (>= 1), got {n!r}")
    return int(n)


def _warn_sobol_size(n: int, what: str) -> None:
    if not is_power_of_two(n):
        warnings.warn(
            f"{what} = {n} is not a power of two; Sobol' points lose their balance properties "
            f"(use {1 << (n - 1).bit_length()} or {1 << ((n).bit_length() - 1)})",
            SobolSizeWarning,
            stacklevel=3,
        )


def _int_seed(rng: np.random.Generator) -> int:
    """A seed for libraries that take an int, drawn deterministically from ``rng``."""
    return int(rng.integers(0, 2**63 - 1, dtype=np.int64))


# ---------------------------------------------------------------------------------------------
# Unit hypercube


def unit_mc(n: int, d: int, rng=None) -> np.ndarray:
    """Independent uniform points in [0, 1)^d, shape (n, d)."""
    n = _check_size(n)
    rng = np.random.default_rng(rng)
    return rng.random((n, d))


def unit_lhs(n: int, d: int, rng=None) -> np.ndarray:
    """Latin hypercube points in [0, 1)^d, shape (n, d): one point in each of the n strata
    [k/n, (k+1)/n) of every axis."""
    n = _check_size(n)
    rng = np.random.default_rng(rng)
    if d == 0:
        return np.empty((n, 0))
    return qmc.LatinHypercube(d=d, rng=rng).random(n)


def unit_sobol(n: int, d: int, rng=None) -> np.ndarray:
    """Scrambled Sobol' points in [0, 1)^d, shape (n, d); warns unless n is a power of two."""
    n = _check_size(n)
    rng = np.random.default_rng(rng)
    if d == 0:
        return np.empty((n, 0))
    _warn_sobol_size(n, "Sobol' sample size")
    engine = qmc.Sobol(d=d, scramble=True, rng=rng)
    if is_power_of_two(n):
        return engine.random_base2(int(n).bit_length() - 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # ours was issued above
        return engine.random(n)


def saltelli_step(d: int, second_order: bool) -> int:
    """Rows of a Saltelli design per base sample: D + 2, or 2 D + 2 with second-order indices
    (D factors: parameters, or groups)."""
    return 2 * d + 2 if second_order else d + 2


def saltelli_rows(n: int, d: int, second_order: bool = False) -> int:
    """Rows of a Saltelli design: N (D + 2), or N (2 D + 2) with second-order indices."""
    return n * saltelli_step(d, second_order)


def _salib_groups(names: Sequence[str], groups):
    """SALib's per-variable group labels (``groups``: a mapping of group name to members, or
    already one label per name); parameters in no group form their own group."""
    if not groups:
        return None
    if not isinstance(groups, Mapping):
        labels = [str(g) for g in groups]
        if len(labels) != len(names):
            raise SfuqError(f"{len(labels)} group labels for {len(names)} parameters")
        return labels
    label = {}
    for g, members in groups.items():
        for m in members:
            if m not in names:
                raise SfuqError(f"group {g!r}: {m!r} is not a sampled parameter")
            if m in label:
                raise SfuqError(f"{m!r} is in two groups, {label[m]!r} and {g!r}")
            label[m] = g
    return [label.get(m, m) for m in names]


def group_names(names: Sequence[str], groups=None) -> list[str]:
    """The factors of a Saltelli design in SALib's order: the parameters, or the groups in order
    of first appearance. ``groups``: a mapping of group name to members, or one label per
    parameter (SALib's ``problem["groups"]``)."""
    labels = _salib_groups(names, groups)
    if labels is None:
        return list(names)
    return list(dict.fromkeys(labels))


@dataclass(frozen=True)
class SaltelliDesign:
    """The record of a Saltelli design: what the analysis needs, never inferred from a length.

    Attributes
    ----------
    names : tuple of str
        The sampled parameters, in column order.
    n_base : int
        Base size N.
    second_order : bool
        Whether the design has the rows for second-order indices.
    groups : dict of str to tuple of str
        Groups of parameters treated as one factor (empty: one factor per parameter).
    """

    names: tuple[str, ...]
    n_base: int
    second_order: bool = False
    groups: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def factors(self) -> list[str]:
        """The factors the indices refer to (groups or parameters), in SALib's order."""
        return group_names(self.names, self.groups or None)

    @property
    def step(self) -> int:
        """Rows per base sample."""
        return saltelli_step(len(self.factors), self.second_order)

    @property
    def rows(self) -> int:
        """Rows of the design, N x step."""
        return self.n_base * self.step

    def salib_problem(self) -> dict[str, Any]:
        """The problem handed to SALib's sampler: the unit hypercube, one variable per sampled
        parameter (the priors' inverse CDFs map it to parameter values afterwards), with the
        design's groups as one label per parameter."""
        d = len(self.names)
        problem: dict[str, Any] = {"num_vars": d, "names": list(self.names),
                                   "bounds": [[0.0, 1.0]] * d}
        labels = _salib_groups(self.names, self.groups or None)
        if labels is not None:
            problem["groups"] = labels
        return problem

    def check(self, n_values: int, what: str = "outputs") -> None:
        """Raise :class:`SfuqError` unless ``n_values`` is the design's number of rows."""
        if n_values != self.rows:
            raise SfuqError(
                f"{what}: {n_values} values for a Saltelli design of N = {self.n_base} base "
                f"samples x {self.step} rows ({len(self.factors)} factors, second_order="
                f"{self.second_order}) = {self.rows} rows")

    def record(self) -> dict[str, Any]:
        """JSON-ready record (stored in the manifest's run record under ``design``)."""
        return {"n_base": self.n_base, "second_order": self.second_order,
                "names": list(self.names), "groups": {k: list(v) for k, v in self.groups.items()},
                "factors": self.factors, "step": self.step, "rows": self.rows,
                "salib_problem": self.salib_problem()}

    @classmethod
    def from_record(cls, rec: Mapping[str, Any]) -> SaltelliDesign:
        """Inverse of :meth:`record`; checks the derived fields it stores."""
        try:
            d = cls(tuple(rec["names"]), int(rec["n_base"]), bool(rec["second_order"]),
                    {k: tuple(v) for k, v in (rec.get("groups") or {}).items()})
        except (KeyError, TypeError, ValueError) as exc:
            raise SfuqError(f"Saltelli design record incomplete: {exc}") from None
        for key in ("factors", "step", "rows"):
            if key in rec and rec[key] != getattr(d, key):
                raise SfuqError(f"Saltelli design record: {key} = {rec[key]!r} but the names, "
                                f"groups and N give {getattr(d, key)!r}")
        return d


def unit_saltelli(
    n: int,
    d: int,
    rng=None,
    second_order: bool = False,
    names: Sequence[str] | None = None,
    groups: Mapping[str, Sequence[str]] | None = None,
) -> np.ndarray:
    """Saltelli's design on [0, 1]^d, the rows of :func:`SALib.sample.sobol.sample`.

    Parameters
    ----------
    n : int
        Base size N; a power of two keeps the Sobol' balance (warns otherwise).
    d : int
        Number of variables.
    rng : None, int, SeedSequence or Generator
        Randomness for the scrambling; SALib gets an int seed drawn from it (0 is a valid
        seed and is passed on as such).
    second_order : bool
        Add the rows for second-order indices.
    names : sequence of str, optional
        Variable names (needed with ``groups``).
    groups : mapping of str to list of str, optional
        Group name to member variables; the design then has one factor per group.

    Returns
    -------
    numpy.ndarray, shape (saltelli_rows(n, factors, second_order), d)
    """
    n = _check_size(n)
    if d < 1:
        raise DomainError(f"d: a Saltelli design needs at least one sampled parameter (d >= 1), "
                          f"got d = {d!r}")
    rng = np.random.default_rng(rng)
    names = list(names) if names is not None else [f"x{j}" for j in range(d)]
    problem = SaltelliDesign(tuple(names), n, bool(second_order),
                             {k: tuple(v) for k, v in (groups or {}).items()}).salib_problem()
    _warn_sobol_size(n, "Saltelli base size N")
    seed = _int_seed(rng)
    with warnings.catch_warnings():
        # SALib and scipy repeat the power-of-two warning (ours was issued above) and scipy
        # deprecates SALib's `seed=` keyword; neither is actionable here.
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        base = qmc.Sobol(d=2 * d, scramble=True, seed=seed).random(n)
    return _saltelli_rows(base, problem, bool(second_order))


def _saltelli_rows(base: np.ndarray, problem: Mapping[str, Any], second_order: bool
                   ) -> np.ndarray:
    """The rows of Saltelli's design built from the base sequence (N, 2 d) [-] as
    :func:`SALib.sample.sobol.sample` lays them out, with array operations instead of its loop
    over every element (seconds for N = 2^14), the same numbers: per base row, A (the first
    d columns); for each factor k, A with factor k's columns taken from B (the last d columns);
    with ``second_order``, B with factor k's columns from A; then B. The factors are the
    ``groups`` labels in order of first appearance, or the variables themselves. Scaled by
    SALib's own :func:`SALib.util.scale_samples` but on the unit hypercube, which it leaves
    unchanged (x 1.0 + 0.0 on values in [0, 1)): then SALib is not imported."""
    d = base.shape[1] // 2
    labels = problem.get("groups")
    if not labels or list(labels) == list(problem["names"]) or len(set(labels)) == 1:
        members = np.eye(d, dtype=bool)  # one factor per variable (as SALib's _check_groups)
    else:
        factors = list(dict.fromkeys(labels))
        members = np.array([[g == f for g in labels] for f in factors], dtype=bool)
    a, b = base[:, :d], base[:, d:]
    blocks = [a]
    blocks += [np.where(m, b, a) for m in members]
    if second_order:
        blocks += [np.where(m, a, b) for m in members]
    blocks.append(b)
    rows = np.stack(blocks, axis=1).reshape(-1, d)
    if "dists" not in problem and all(list(b) == [0.0, 1.0] for b in problem["bounds"]):
        return np.asarray(rows, dtype=float)
    from SALib.util import scale_samples

    return np.asarray(scale_samples(rows, dict(problem)), dtype=float)


UNIT_SAMPLERS: dict[str, Callable[..., np.ndarray]] = {
    "mc": unit_mc,
    "lhs": unit_lhs,
    "sobol": unit_sobol,
    "saltelli": unit_saltelli,
}
"""Unit-hypercube generators by name: ``f(n, d, rng=None, **options) -> (rows, d)``."""


# ---------------------------------------------------------------------------------------------
# Parameter samples


def _through_copula(priors: PriorSet, unit: np.ndarray) -> np.ndarray:
    """Independent unit points made dependent by the priors' Gaussian copula (identity map for
    independent priors)."""
    if not priors.correlated:
        return unit
    return priors.copula().unit_to_unit(unit)


def choice_codes(u, weights) -> np.ndarray:
    """Map uniform points to the codes of a discrete factor: code j where
    c_(j-1) <= u < c_j, c the cumulative sums of the weights normalized to end at 1, so that a
    uniform u gives code j with probability w_j [-].

    Parameters
    ----------
    u : array_like
        Points of the unit interval [-].
    weights : sequence of float
        Positive weights of the codes 0, 1, ... [-].

    Returns
    -------
    numpy.ndarray of float
        The codes (0.0, 1.0, ...), the shape of ``u`` (float, as a column of a sample matrix).
    """
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.size < 1 or not np.all(np.isfinite(w) & (w > 0)):
        raise DomainError(f"weights must be positive numbers, got {list(weights)!r}")
    edges = np.cumsum(w) / w.sum()
    edges[-1] = 1.0
    codes = np.searchsorted(edges[:-1], np.asarray(u, dtype=float), side="right")
    return codes.astype(float)


class FactorPriors:
    """Priors with discrete factors after the sampled parameters: a sampler draws one more
    uniform column per factor, mapped to its codes by :func:`choice_codes`, so that the
    factor is sampled like a parameter by every sampler (a dimension of a Sobol' or Latin
    design, a factor of a Saltelli design).

    It behaves as a :class:`sfuq.priors.PriorSet` for the samplers of this module
    (``dimension``, ``sampled``, ``ppf``, ``correlated``, ``copula``, ``correlation_matrix``,
    ``path``); the factors are independent of every parameter.

    Parameters
    ----------
    priors : PriorSet
    factors : sequence of (str, sequence of float)
        Column name and weights of each factor.
    """

    def __init__(self, priors: PriorSet, factors: Sequence[tuple[str, Sequence[float]]]):
        self.priors = priors
        self.factors = tuple((str(c), tuple(float(x) for x in w)) for c, w in factors)
        self.path = priors.path

    @property
    def sampled(self) -> tuple[str, ...]:
        """The sampled parameters, then the factors' columns."""
        return tuple(self.priors.sampled) + tuple(c for c, _ in self.factors)

    @property
    def dimension(self) -> int:
        """Columns of a sample matrix."""
        return self.priors.dimension + len(self.factors)

    @property
    def correlated(self) -> bool:
        """Whether the parameters are dependent (the factors never are)."""
        return self.priors.correlated

    @property
    def correlation_matrix(self) -> np.ndarray:
        """The parameters' copula matrix with the identity for the factors."""
        d, k = self.priors.dimension, len(self.factors)
        r = np.eye(d + k)
        r[:d, :d] = self.priors.correlation_matrix
        r.setflags(write=False)
        return r

    def copula(self) -> GaussianCopula:
        """The parameters' Gaussian copula extended by independent factors, with each
        parameter's inverse CDF and each factor's :func:`choice_codes` as marginals."""
        ppfs = [self.priors[n].ppf for n in self.priors.sampled]
        ppfs += [_codes_of(w) for _, w in self.factors]
        return GaussianCopula(self.correlation_matrix, ppfs=ppfs, names=self.sampled)


    def ppf(self, unit: np.ndarray) -> np.ndarray:
        """Parameter values and factor codes from points of the unit hypercube, shape
        (n, dimension)."""
        unit = np.asarray(unit, dtype=float)
        d = self.priors.dimension
        if unit.ndim != 2 or unit.shape[1] != self.dimension:
            raise DomainError(f"unit: expected an array of shape (n, {self.dimension}) (columns "
                              f"{', '.join(self.sampled)}), got {unit.shape}")
        out = np.empty_like(unit)
        out[:, :d] = self.priors.ppf(unit[:, :d])
        for j, (_, w) in enumerate(self.factors):
            out[:, d + j] = choice_codes(unit[:, d + j], w)
        return out


def _codes_of(weights):
    """The inverse CDF of a discrete factor: u -> its code (:func:`choice_codes`)."""
    def ppf(u):
        return choice_codes(u, weights)

    return ppf


def with_factors(priors: PriorSet, factors: Sequence[tuple[str, Sequence[float]]]):
    """``priors`` with discrete factors (:class:`FactorPriors`), or ``priors`` itself when
    there is none (so that a study without one samples exactly as before)."""
    return FactorPriors(priors, factors) if factors else priors


def sample_mc(priors: PriorSet, n: int, rng=None) -> np.ndarray:
    """Plain Monte Carlo sample of the priors, shape (n, priors.dimension) [parameter units];
    through the Gaussian copula for correlated priors."""
    return priors.ppf(_through_copula(priors, unit_mc(n, priors.dimension, rng)))


def sample_lhs(priors: PriorSet, n: int, rng=None) -> np.ndarray:
    """Latin hypercube sample of the priors, shape (n, priors.dimension) [parameter units];
    for correlated priors each column is reordered by Iman and Conover's method, so every
    marginal keeps one value per stratum."""
    rng = np.random.default_rng(rng)
    unit = unit_lhs(n, priors.dimension, rng)
    if priors.correlated:
        unit = iman_conover(unit, priors.correlation_matrix, rng)
    return priors.ppf(unit)


def sample_sobol(priors: PriorSet, n: int, rng=None) -> np.ndarray:
    """Scrambled Sobol' sample of the priors, shape (n, priors.dimension) [parameter units];
    through the Gaussian copula for correlated priors."""
    return priors.ppf(_through_copula(priors, unit_sobol(n, priors.dimension, rng)))


def sample_saltelli(
    priors: PriorSet,
    n: int,
    rng=None,
    second_order: bool = False,
    groups: Mapping[str, Sequence[str]] | None = None,
) -> np.ndarray:
    """Saltelli design over the priors, shape (N (D + 2) or N (2 D + 2), priors.dimension).

    Row order is SALib's, so :func:`SALib.analyze.sobol.analyze` with the problem of
    :meth:`SaltelliDesign.salib_problem` reads the outputs directly.
    """
    unit = unit_saltelli(
        n, priors.dimension, rng, second_order=second_order, names=priors.sampled, groups=groups
    )
    return priors.ppf(unit)


SAMPLERS: dict[str, Callable[..., np.ndarray]] = {
    "mc": sample_mc,
    "lhs": sample_lhs,
    "sobol": sample_sobol,
    "saltelli": sample_saltelli,
}
"""Samplers by name: ``f(priors, n, rng=None, **options) -> (rows, priors.dimension)``."""


def sample(priors: PriorSet, n: int, method: str = "mc", rng=None, **options) -> np.ndarray:
    """Draw a sample of the priors with the sampler named ``method``.

    Parameters
    ----------
    priors : PriorSet
        Priors; one column per ``priors.sampled``.
    n : int
        Sample size (base size N for ``saltelli``).
    method : str
        A key of :data:`SAMPLERS`.
    rng : None, int, SeedSequence or Generator
        Randomness (SPEC 7).
    **options
        Passed to the sampler (``second_order``, ``groups`` for ``saltelli``);
        ``replicates = R > 1`` draws R independent samples of n / R rows each
        (:func:`sample_replicated`).

    Returns
    -------
    numpy.ndarray, shape (rows, priors.dimension)
        Parameter values [units of the parameters].

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) for an unknown ``method``, an ``n`` that is not an integer >= 1, or a
        Saltelli design of correlated priors or of no sampled parameter.
    """
    try:
        fn = SAMPLERS[method]
    except (KeyError, TypeError):
        raise DomainError(
            f"method: unknown sampler {method!r}; valid samplers are: {', '.join(SAMPLERS)}"
        ) from None
    if priors.dimension == 0 and method != "saltelli":
        return np.empty((_check_size(n), 0))
    replicates = int(options.pop("replicates", 1))
    if replicates > 1:
        return sample_replicated(priors, n, method, rng, replicates)
    if method == "saltelli" and priors.correlated:
        raise DomainError(
            "method 'saltelli': a Saltelli design assumes independent inputs, but the priors "
            f"{f'of {priors.path} ' if priors.path else ''}have correlations ([correlation]); "
            "use Shapley effects (sfuq.stats.shapley) for sensitivity under dependence"
        )
    return fn(priors, n, rng=rng, **options)


QMC_SAMPLERS = ("sobol", "lhs")
"""Samplers whose points are not independent draws: their error bars come from independent
replicates (randomized QMC), not from iid formulas."""


def default_replicates(method: str, n: int) -> int:
    """Replicates a run uses when its study does not say: 8 for a QMC sampler (``sobol``,
    ``lhs``) when ``n`` is a multiple of 8 and at least 64, else 1 (then the report says that
    its error bars use the iid formulas, which do not describe a QMC sample)."""
    if method in QMC_SAMPLERS and n >= 64 and n % 8 == 0:
        return 8
    return 1


def sample_replicated(priors: PriorSet, n: int, method: str, rng, replicates: int) -> np.ndarray:
    """R independent samples of n / R rows each, stacked: rows [r m, (r + 1) m) are replicate r
    (m = n / R), drawn with the r-th child of ``rng``.

    For a QMC sampler these are independent randomizations (scramblings of Sobol' points,
    Latin hypercubes), so the spread of an estimate across the replicates gives its standard
    error (randomized quasi-Monte Carlo; Owen 1997, "Scrambled net variance for integrals of
    smooth functions", Ann. Stat. 25, 1541; L'Ecuyer and Lemieux 2002).

    Raises
    ------
    SfuqError
        If ``n`` is not a multiple of ``replicates``.
    """
    n = _check_size(n)
    if replicates < 1 or n % replicates:
        raise SfuqError(f"{n} samples cannot be split into {replicates} equal replicates")
    m = n // replicates
    parts = [sample(priors, m, method, rng=child) for child in spawn(rng, replicates)]
    return np.concatenate(parts, axis=0) if parts else np.empty((0, priors.dimension))
