"""Shapley effects: a ranking of the parameters that stays valid when the priors are dependent.

Sobol' indices need independent inputs. Owen's Shapley effects (Owen 2014, SIAM/ASA J. Uncertain.
Quantif. 2, 245) do not: with a cost c(J) of every subset J of the d parameters, the effect of
parameter i is its Shapley value,

    Sh_i = (1 / d!) sum over orderings pi of [c(P_i(pi) + {i}) - c(P_i(pi))] / Var(Y),

where P_i(pi) is the set of parameters before i in the ordering pi. With the cost
c(J) = E[Var(Y | X_-J)] (the variance left when everything outside J is known; Song, Nelson and
Staum 2016, SIAM/ASA J. Uncertain. Quantif. 4, 1060, show that it gives the same effects as
Owen's Var(E[Y | X_J])), the effects are non-negative, sum to one, and under independent inputs
lie between the first-order and total Sobol' indices, S1_i <= Sh_i <= ST_i. Under dependence a
parameter that does not enter Y at all can get a positive effect through its correlation with
one that does (Owen and Prieur 2017, SIAM/ASA J. Uncertain. Quantif. 5, 986).

The estimator is Song, Nelson and Staum's (2016):

* Var(Y) from ``n_var`` independent draws of all parameters;
* c(J) by a nested Monte Carlo: ``n_outer`` draws of the parameters outside J, and for each
  ``n_inner`` draws of the parameters in J from their conditional distribution given those; the
  sample variance (ddof = 1) of the inner outputs, averaged over the outer draws, is unbiased
  for c(J);
* ``random`` variant: ``n_perm`` random orderings; for each, positions j = 1 .. d - 1 give
  J = {pi(1) .. pi(j)}, the increment c(J_j) - c(J_{j-1}) goes to pi(j), and the last position
  uses the Var(Y) estimate as c(all). Song et al. suggest ``n_outer = 1``, ``n_inner = 3`` and
  as many orderings as the budget allows;
* ``exact`` variant: every one of the d! orderings, computed through the 2^d - 2 non-empty proper
  subsets J, each costed once (``n_outer`` outer draws, Song et al. suggest ``n_inner = 3``).

Conditional draws use the Gaussian copula's closed form (:meth:`sfuq.priors.copula.GaussianCopula.
conditional`): in normal-score space z_J | z_-J is Gaussian with mean R_J,-J R_-J,-J^-1 z_-J and
the Schur complement as covariance; each score is then mapped to its parameter by the marginal's
inverse CDF.

Because the last increment of every ordering uses the same Var(Y) estimate that normalizes the
effects, the estimated effects sum to one exactly (the efficiency of the Shapley value holds term
by term, not only in expectation), and so does every bootstrap replicate. Their confidence
intervals come from a bootstrap over the independent units of the design: the orderings (random
variant) or the outer draws of each subset (exact variant), together with the Var(Y) draws.
Estimates of small effects can come out slightly negative.

The design (:func:`shapley_design`) and the analysis (:func:`shapley_effects`) are separate, so
that the model can be evaluated on the rows in chunks anywhere; :func:`shapley` does both for a
Python function.

Depends on numpy, pandas, :mod:`sfuq.priors.copula` and :mod:`sfuq.priors` (the conditional draws),
:func:`sfuq.sampling.spawn` and :mod:`sfuq.stats.nonfinite`; nothing here reads a study or a
stored table. The design's rows are in the units of the parameters, the effects dimensionless.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import DomainError, SfuqError
from ..priors import PriorSet
from ..priors.copula import GaussianCopula
from ..sampling import spawn
from .nonfinite import check_finite

__all__ = [
    "EXACT_MAX_DIMENSION",
    "ShapleyResult",
    "inner_variances",
    "random_orderings",
    "shapley",
    "shapley_convergence",
    "shapley_design",
    "shapley_effects",
    "shapley_rows",
]

EXACT_MAX_DIMENSION = 12
"""Largest number of parameters for the exact variant (its design has 2^d - 2 subset blocks)."""

COST = "E[Var(Y | X_-J)]"
"""The cost function of the design (Song, Nelson and Staum 2016)."""


def _check_int(value: Any, what: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise DomainError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _variant(n_perm: Any) -> str:
    if isinstance(n_perm, str):
        if n_perm != "exact":
            raise DomainError(f"n_perm must be 'exact' or an integer >= 1, got {n_perm!r}")
        return "exact"
    _check_int(n_perm, "n_perm", 1)
    return "random"


def _n_blocks(d: int, n_perm: Any) -> int:
    if _variant(n_perm) == "exact":
        return 2**d - 2 if d >= 1 else 0
    return int(n_perm) * (d - 1)


def shapley_rows(d: int, n_perm: int | str, n_outer: int = 1, n_inner: int = 3,
                 n_var: int = 10_000) -> int:
    """Rows (model evaluations) of a Shapley design.

    n_var + n_perm (d - 1) n_outer n_inner for random orderings, n_var + (2^d - 2) n_outer
    n_inner for ``n_perm = "exact"``.
    """
    return int(n_var) + _n_blocks(int(d), n_perm) * int(n_outer) * int(n_inner)


def random_orderings(d: int, n_perm: int, rng=None) -> np.ndarray:
    """Random orderings of d parameters, the ones :func:`shapley_design` draws.

    Parameters
    ----------
    d : int
        Number of parameters, >= 1.
    n_perm : int
        Number of orderings, >= 1.
    rng : None, int, SeedSequence or Generator
        Randomness (SPEC 7).

    Returns
    -------
    numpy.ndarray, shape (n_perm, d), int64
        One ordering of the parameter indices 0 .. d - 1 per row, each uniform over the d!
        orderings and independent of the others.
    """
    d = _check_int(d, "d", 1)
    m = _check_int(n_perm, "n_perm", 1)
    rng = np.random.default_rng(rng)
    return rng.permuted(np.tile(np.arange(d, dtype=np.int64), (m, 1)), axis=1)


def _given_orderings(orderings, d: int, n_perm: Any) -> np.ndarray:
    """``orderings`` checked against a random variant of ``n_perm`` orderings of d parameters
    (the caller has checked that the variant is random)."""
    perms = np.asarray(orderings)
    if (perms.ndim != 2 or perms.shape != (int(n_perm), d)
            or not np.issubdtype(perms.dtype, np.integer)
            or not np.array_equal(np.sort(perms, axis=1), np.tile(np.arange(d), (len(perms), 1)))):
        raise DomainError(f"orderings must be an integer array of shape ({n_perm}, {d}) whose "
                          f"rows are orderings of 0 .. {d - 1}, got "
                          f"{'shape ' + str(perms.shape) if perms.ndim == 2 else perms!r}")
    return perms.astype(np.int64)


def _popcount(mask: int) -> int:
    return bin(mask).count("1")


def _as_copula(dist: PriorSet | GaussianCopula) -> GaussianCopula:
    if isinstance(dist, PriorSet):
        if dist.dimension == 0:
            raise DomainError(f"dist: Shapley effects need at least one sampled parameter; the "
                              f"priors{f' of {dist.path}' if dist.path else ''} sample none")
        return dist.copula()
    if isinstance(dist, GaussianCopula):
        return dist
    raise TypeError(f"expected a PriorSet or a GaussianCopula, got {type(dist).__name__}")


def _fill_blocks(cop: GaussianCopula, masks: np.ndarray, outer: np.ndarray, inner: np.ndarray,
                 blocks_z: np.ndarray) -> None:
    """Fill the blocks of a design in normal scores, in place.

    Parameters
    ----------
    cop : GaussianCopula
    masks : numpy.ndarray of int, shape (n_blocks,)
        The subset J of each block (bit j set: parameter j resampled in the inner loop).
    outer : numpy.ndarray, shape (n_blocks, n_outer, d)
        Independent standard normal draws of the outer loop.
    inner : numpy.ndarray, shape (n_blocks, n_outer, n_inner, d)
        Independent standard normal draws of the inner loop (the first |J| columns are used).
    blocks_z : numpy.ndarray, shape (n_blocks, n_outer, n_inner, d)
        Out: every row of a block shares its outer draw, correlated by the copula, outside J;
        inside J it is drawn from the conditional normal given that outer draw.
    """
    n_outer, n_inner, d = blocks_z.shape[1:]
    index = np.arange(d)
    for mask in np.unique(masks):
        sel = np.flatnonzero(masks == mask)
        free = index[(int(mask) >> index) & 1 == 1]
        given = index[(int(mask) >> index) & 1 == 0]
        a, chol = cop.conditional(free, given)
        z_out = cop.correlate(outer[sel])                     # (nb, n_outer, d)
        mean = z_out[..., given] @ a.T                        # (nb, n_outer, |J|)
        z_free = mean[:, :, None, :] + inner[sel][..., : free.size] @ chol.T
        block = np.broadcast_to(z_out[:, :, None, :], (sel.size, n_outer, n_inner, d)).copy()
        block[..., free] = z_free
        blocks_z[sel] = block


def shapley_design(
    dist: PriorSet | GaussianCopula,
    n_perm: int | str,
    n_outer: int = 1,
    n_inner: int = 3,
    *,
    n_var: int = 10_000,
    rng=None,
    orderings=None,
    groups: dict[str, Sequence[str]] | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """The rows on which to evaluate the model for Shapley effects.

    Parameters
    ----------
    dist : PriorSet or GaussianCopula
        The joint distribution of the parameters: a prior set (its sampled parameters, coupled
        by its copula) or a copula with marginal inverse CDFs.
    n_perm : int or "exact"
        Number of random orderings, or ``"exact"`` for all d! orderings (through the 2^d - 2
        subsets; d <= :data:`EXACT_MAX_DIMENSION`).
    n_outer : int
        Outer draws (of the parameters outside J) per cost estimate, >= 1.
    n_inner : int
        Inner draws (of J given the rest) per outer draw, >= 2.
    n_var : int
        Independent draws for Var(Y), >= 2.
    rng : None, int, SeedSequence or Generator
        Randomness (SPEC 7); one seed fixes the design bit for bit.
    orderings : array_like of int, shape (n_perm, d), optional
        Random variant only: the orderings to use (e.g. from :func:`random_orderings` with a
        generator of their own, so that they can be drawn again without the design) instead of
        drawing them from ``rng`` first.
    groups : dict of str to sequence of str, optional
        Players made of several parameters: name -> the parameters (columns) it holds, each in
        at most one group. A group is resampled as a whole in the inner loop, so its effect is
        the Shapley effect of the group (the share of Var(Y) its members carry together, not
        the sum of their separate effects). Every other parameter is a player of its own; a
        group takes the place of its first member in the order of the players.

    Returns
    -------
    X : numpy.ndarray, shape (rows, d)
        Parameter values [units of the parameters], one column per parameter (``sampled`` order
        for a prior set), rows in the order below.
    layout : dict
        JSON-ready record of the design, what :func:`shapley_effects` needs: ``variant``
        (``random`` or ``exact``), ``names`` (the players), ``dimension`` (their number d,
        which replaces the parameters' in what follows), ``n_perm`` (d! for exact),
        ``n_outer``, ``n_inner``, ``n_var``, ``n_blocks``, ``rows``, ``subsets`` (one bit mask
        per block: bit j set when parameter j is in J, i.e. resampled in the inner loop),
        ``permutations`` (random variant: the orderings, one list of parameter indices each;
        exact: None), ``cost`` and ``correlation`` (the copula's matrix); with ``groups``
        also ``columns`` (the parameters, one per column of X) and ``players`` (the column
        indices of each player).

    Notes
    -----
    Row order: first the ``n_var`` independent draws; then ``n_blocks`` blocks of
    ``n_outer * n_inner`` rows, outer draw major (row ``n_var + (b * n_outer + o) * n_inner + k``
    is inner draw k of outer draw o of block b). Random variant: block ``b = p * (d - 1) + j``
    costs J = the first j + 1 entries of ordering p; exact variant: the blocks are the subsets
    in increasing bit-mask order 1 .. 2^d - 2.
    """
    cop = _as_copula(dist)
    n_cols = cop.dimension
    if n_cols < 1:
        raise DomainError("dist: Shapley effects need at least one parameter; the copula has "
                          "none")
    players, player_names = _players(list(cop.names), groups)
    d = len(players)
    variant = _variant(n_perm)
    if orderings is not None and variant != "random":
        raise DomainError("orderings are given only with a number of random orderings "
                          f"(n_perm an integer >= 1), not with n_perm = {n_perm!r}")
    n_outer = _check_int(n_outer, "n_outer", 1)
    n_inner = _check_int(n_inner, "n_inner", 2)
    n_var = _check_int(n_var, "n_var", 2)
    if variant == "exact" and d > EXACT_MAX_DIMENSION:
        raise DomainError(
            f"the exact variant costs all 2^d - 2 = {2**d - 2} subsets of d = {d} parameters "
            f"(at most d = {EXACT_MAX_DIMENSION}); give a number of random orderings instead"
        )
    rng = np.random.default_rng(rng)
    perms, masks, n_perm_record = _subsets(d, variant, n_perm, orderings, rng)
    n_blocks = masks.size
    rows = n_var + n_blocks * n_outer * n_inner
    col_masks = masks if groups is None else _column_masks(masks, players)
    z = np.empty((rows, n_cols))
    z[:n_var] = cop.correlate(rng.standard_normal((n_var, n_cols)))
    outer = rng.standard_normal((n_blocks, n_outer, n_cols))
    inner = rng.standard_normal((n_blocks, n_outer, n_inner, n_cols))
    _fill_blocks(cop, col_masks, outer, inner,
                 z[n_var:].reshape(n_blocks, n_outer, n_inner, n_cols))
    x = cop.values(z)
    layout = {
        "method": "shapley",
        "variant": variant,
        "names": player_names,
        "dimension": d,
        "n_perm": n_perm_record,
        "n_outer": n_outer,
        "n_inner": n_inner,
        "n_var": n_var,
        "n_blocks": int(n_blocks),
        "rows": int(rows),
        "subsets": [int(v) for v in masks],
        "permutations": None if perms is None else perms.tolist(),
        "cost": COST,
        "correlation": cop.corr.tolist(),
    }
    if groups is not None:
        layout["columns"] = list(cop.names)
        layout["players"] = [list(p) for p in players]
    return x, layout


def _subsets(d: int, variant: str, n_perm, orderings, rng: np.random.Generator):
    """The orderings (random variant; None for exact), the subset of every block as a bit
    mask over the d players, and the number of orderings averaged (d! for exact)."""
    if variant == "exact":
        return None, np.arange(1, (1 << d) - 1, dtype=np.int64), math.factorial(d)
    perms = (random_orderings(d, int(n_perm), rng) if orderings is None
             else _given_orderings(orderings, d, n_perm))
    bits = (1 << perms[:, : d - 1]).astype(np.int64)
    return perms, np.cumsum(bits, axis=1).ravel(), int(n_perm)


def _players(columns: list[str], groups: dict[str, Sequence[str]] | None
             ) -> tuple[list[tuple[int, ...]], list[str]]:
    """The players of a design: the column indices and the name of each (see
    :func:`shapley_design`'s ``groups``)."""
    if groups is None:
        return [(j,) for j in range(len(columns))], list(columns)
    owner: dict[str, str] = {}
    for name, members in groups.items():
        if isinstance(members, str) or not members:
            raise DomainError(f"groups: {name!r} must hold a non-empty list of parameters, "
                              f"got {members!r}")
        for m in members:
            if m not in columns:
                raise DomainError(f"groups: {name!r} holds {m!r}, which is none of the "
                                  f"parameters ({', '.join(columns)})")
            if m in owner:
                raise DomainError(f"groups: {m!r} is in both {owner[m]!r} and {name!r}")
            owner[m] = name
        if name in columns and name not in members:
            raise DomainError(f"groups: the name {name!r} is already a parameter's")
    players: list[tuple[int, ...]] = []
    names: list[str] = []
    for j, c in enumerate(columns):
        if c not in owner:
            players.append((j,))
            names.append(c)
        elif owner[c] not in names:
            names.append(owner[c])
            players.append(tuple(columns.index(m) for m in groups[owner[c]]))
    return players, names


def _column_masks(masks: np.ndarray, players: list[tuple[int, ...]]) -> np.ndarray:
    """Bit masks over the players turned into bit masks over the columns."""
    bits = np.array([sum(1 << j for j in p) for p in players], dtype=np.int64)
    out = np.zeros_like(masks)
    for i, b in enumerate(bits):
        out |= np.where((masks >> i) & 1 == 1, b, 0)
    return out


# ---------------------------------------------------------------------------------------------
# Analysis


def _check_layout(layout: dict) -> None:
    need = ("variant", "names", "dimension", "n_outer", "n_inner", "n_var", "n_blocks", "rows",
            "subsets", "permutations")
    missing = [k for k in need if k not in layout]
    if missing or layout.get("method", "shapley") != "shapley":
        raise SfuqError(f"not a Shapley design layout (missing {', '.join(missing) or 'method'})")


def inner_variances(Y, layout: dict) -> tuple[np.ndarray, np.ndarray]:
    """Split the outputs of a Shapley design into what the analysis needs.

    Parameters
    ----------
    Y : array_like, shape (rows,)
        Outputs in design row order [unit of the output].
    layout : dict
        From :func:`shapley_design`.

    Returns
    -------
    y_var : numpy.ndarray, shape (n_var,)
        The outputs of the independent draws [unit of the output].
    v : numpy.ndarray, shape (n_blocks, n_outer)
        Sample variance (ddof = 1) of the ``n_inner`` outputs of every outer draw [unit^2].
    """
    _check_layout(layout)
    y = np.asarray(Y, dtype=float).ravel()
    if y.size != layout["rows"]:
        raise SfuqError(f"{y.size} outputs for a Shapley design of {layout['rows']} rows")
    n_var = layout["n_var"]
    shape = (layout["n_blocks"], layout["n_outer"], layout["n_inner"])
    return y[:n_var], y[n_var:].reshape(shape).var(axis=2, ddof=1)


def _exact_weights(d: int) -> np.ndarray:
    """W, shape (d, 2^d): Sh_i = sum_S W[i, S] c(S) (Shapley weights of all subsets S)."""
    w = np.array([math.factorial(k) * math.factorial(d - 1 - k) for k in range(d)],
                 dtype=float) / math.factorial(d)
    out = np.zeros((d, 1 << d))
    for mask in range(1 << d):
        s = _popcount(mask)
        for i in range(d):
            if (mask >> i) & 1:
                out[i, mask] += w[s - 1]
            else:
                out[i, mask] -= w[s]
    return out


class _Estimator:
    """The effects as a function of resampled units (for the estimate and the bootstrap)."""

    def __init__(self, layout: dict, v: np.ndarray):
        self.d = d = layout["dimension"]
        self.variant = layout["variant"]
        if self.variant == "random":
            perms = np.asarray(layout["permutations"], dtype=int).reshape(-1, d)
            m = perms.shape[0]
            c = v.mean(axis=1).reshape(m, d - 1)
            c_ext = np.concatenate([np.zeros((m, 1)), c, np.zeros((m, 1))], axis=1)
            delta = np.diff(c_ext, axis=1)       # the last one without Var(Y): -c(J_{d-1})
            rows = np.arange(m)[:, None]
            self.delta = np.zeros((m, d))
            self.delta[rows, perms] = delta
            self.last = np.zeros((m, d))
            self.last[np.arange(m), perms[:, -1]] = 1.0
            self.units = m
        else:
            w = _exact_weights(d)
            full = (1 << d) - 1
            self.w_mid = w[:, 1:full]            # subsets 1 .. 2^d - 2, design order
            self.w_full = w[:, full]             # 1 / d: the weight of c(all) = Var(Y)
            self.v = v
            self.units = v.shape[1]

    def effects(self, variance: float, units: np.ndarray | None = None) -> np.ndarray:
        """Effects [-] from the given units (orderings, or outer draws per subset)."""
        if self.variant == "random":
            delta = self.delta if units is None else self.delta[units]
            last = self.last if units is None else self.last[units]
            return delta.mean(axis=0) / variance + last.mean(axis=0)
        v = self.v if units is None else np.take_along_axis(self.v, units, axis=1)
        return self.w_mid @ v.mean(axis=1) / variance + self.w_full

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        if self.variant == "random":
            return rng.integers(0, self.units, self.units)
        return rng.integers(0, self.units, self.v.shape)


@dataclass(frozen=True)
class ShapleyResult:
    """Shapley effects of one output.

    Attributes
    ----------
    output : str
        Name of the output.
    table : pandas.DataFrame
        One row per parameter: ``output``, ``parameter``, ``Sh`` (effect [-]), ``Sh_low``,
        ``Sh_high`` (bootstrap percentile interval at ``conf_level``), ``Sh_se`` (bootstrap
        standard error).
    total : float
        Sum of the effects [-] (1 by construction of the estimator, see the module notes).
    total_interval : tuple of float
        Bootstrap percentile interval of the sum [-].
    variance : float
        Estimated Var(Y) [unit of the output squared].
    variant : str
        ``random`` or ``exact``.
    n_perm : int
        Orderings averaged (d! for exact).
    rows : int
        Model evaluations of the design.
    conf_level : float
        Confidence level of the intervals.
    n_boot : int
        Bootstrap replicates.
    nonfinite : dict
        What was done with non-finite outputs (rule and counts).
    constant : bool
        True if the output did not vary: the effects are undefined and reported as NaN.
    """

    output: str
    table: pd.DataFrame
    total: float
    total_interval: tuple[float, float]
    variance: float
    variant: str
    n_perm: int
    rows: int
    conf_level: float
    n_boot: int
    nonfinite: dict = field(default_factory=dict)
    constant: bool = False


def _summarize(est: _Estimator, y_var: np.ndarray, names: Sequence[str], conf_level: float,
               n_boot: int, gen: np.random.Generator, output_name: str):
    variance = float(np.var(y_var, ddof=1))
    d = len(names)
    if not variance > 0.0:
        nan = np.full(d, np.nan)
        return variance, nan, nan, nan, nan, (math.nan, math.nan), True
    sh = est.effects(variance)
    boot = np.empty((n_boot, d))
    n_var = y_var.size
    for b in range(n_boot):
        var_b = float(np.var(y_var[gen.integers(0, n_var, n_var)], ddof=1))
        boot[b] = est.effects(var_b, est.draw(gen)) if var_b > 0 else np.nan
    alpha = (1.0 - conf_level) / 2.0
    ok = np.all(np.isfinite(boot), axis=1)
    if not ok.any():
        raise SfuqError(f"{output_name}: every bootstrap replicate of Var(Y) is 0; the output "
                        f"hardly varies over the {n_var} variance draws")
    boot = boot[ok]
    low, high = np.quantile(boot, [alpha, 1.0 - alpha], axis=0)
    se = boot.std(axis=0, ddof=1) if boot.shape[0] > 1 else np.full(d, np.nan)
    sums = boot.sum(axis=1)
    total_interval = tuple(float(q) for q in np.quantile(sums, [alpha, 1.0 - alpha]))
    return variance, sh, low, high, se, total_interval, False


def _check_conf(conf_level: float, n_boot: int) -> int:
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, (int, np.integer)) or n_boot < 2:
        raise SfuqError(f"n_boot must be an integer >= 2, got {n_boot!r}")
    return int(n_boot)


def shapley_effects(
    Y,
    layout: dict,
    *,
    conf_level: float = 0.95,
    n_boot: int = 1000,
    rng=None,
    output_name: str = "output",
    nonfinite: str = "error",
) -> ShapleyResult:
    """Shapley effects of one output of a Shapley design, with bootstrap intervals.

    Parameters
    ----------
    Y : array_like, shape (rows,)
        Model outputs in design row order [unit of the output].
    layout : dict
        The layout record of :func:`shapley_design`.
    conf_level : float
        Confidence level of the percentile intervals, in (0, 1).
    n_boot : int
        Bootstrap replicates (orderings, or outer draws within each subset, resampled together
        with the Var(Y) draws).
    rng : None, int, SeedSequence or Generator
        Randomness of the bootstrap (SPEC 7).
    output_name : str
        Name of the output, for the table and messages.
    nonfinite : {"error", "clip:<value>"}
        ``error``: any NaN or infinity raises. ``clip:<value>``: +inf becomes ``value`` (a
        censored ceiling); NaN and -inf still raise.

    Returns
    -------
    ShapleyResult

    Raises
    ------
    SfuqError
        Non-finite outputs, a length that does not fit the layout, bad options.
    """
    n_boot = _check_conf(conf_level, n_boot)
    y, record = check_finite(Y, output_name=output_name, nonfinite=nonfinite,
                             purpose="Shapley effects")
    y_var, v = inner_variances(y, layout)
    gen = np.random.default_rng(rng)
    names = list(layout["names"])
    est = _Estimator(layout, v)
    variance, sh, low, high, se, total_interval, constant = _summarize(
        est, y_var, names, conf_level, n_boot, gen, output_name)
    table = pd.DataFrame({"output": output_name, "parameter": names, "Sh": sh, "Sh_low": low,
                          "Sh_high": high, "Sh_se": se})
    return ShapleyResult(
        output=output_name, table=table, total=float(np.sum(sh)),
        total_interval=total_interval, variance=variance, variant=layout["variant"],
        n_perm=int(layout["n_perm"]), rows=int(layout["rows"]), conf_level=float(conf_level),
        n_boot=n_boot, nonfinite=record, constant=constant,
    )


def _prefix(layout: dict, v: np.ndarray, k: int) -> tuple[dict, np.ndarray]:
    """The layout and inner variances of the first k units (orderings or outer draws)."""
    sub = dict(layout)
    if layout["variant"] == "random":
        d = layout["dimension"]
        sub["permutations"] = layout["permutations"][:k]
        sub["n_perm"] = k
        sub["n_blocks"] = k * (d - 1)
        v = v[: k * (d - 1)]
    else:
        sub["n_outer"] = k
        v = v[:, :k]
    sub["rows"] = layout["n_var"] + v.size * layout["n_inner"]
    return sub, v


def shapley_convergence(
    Y,
    layout: dict,
    *,
    steps: Sequence[int] | None = None,
    conf_level: float = 0.95,
    n_boot: int = 200,
    rng=None,
    output_name: str = "output",
    nonfinite: str = "error",
) -> pd.DataFrame:
    """Shapley effects on growing prefixes of the design: how they settle.

    Random variant: the first k orderings; exact variant: the first k outer draws of every
    subset. The Var(Y) draws are always all used.

    Parameters
    ----------
    Y : array_like, shape (rows,)
        Model outputs in design row order [unit of the output].
    layout : dict
        From :func:`shapley_design`.
    steps : sequence of int, optional
        Values of k; default powers of two from 2 up to, and always including, the full design.
    conf_level, n_boot, rng, output_name, nonfinite
        As for :func:`shapley_effects`.

    Returns
    -------
    pandas.DataFrame
        One row per (k, parameter): ``output``, ``units`` (k), ``unit`` (``permutations`` or
        ``outer``), ``rows`` (model evaluations used), ``parameter``, ``Sh``, ``Sh_low``,
        ``Sh_high``, ``Sh_se``.
    """
    n_boot = _check_conf(conf_level, n_boot)
    y, _ = check_finite(Y, output_name=output_name, nonfinite=nonfinite,
                        purpose="Shapley effects")
    y_var, v = inner_variances(y, layout)
    total = len(layout["permutations"]) if layout["variant"] == "random" else layout["n_outer"]
    if steps is None:
        steps = [2**k for k in range(1, max(1, total.bit_length())) if 2**k < total] + [total]
    steps = sorted({int(k) for k in steps})
    if not steps or steps[0] < 1 or steps[-1] > total:
        raise SfuqError(f"steps must lie in 1 .. {total}, got {list(steps)}")
    gen = np.random.default_rng(rng)
    names = list(layout["names"])
    unit = "permutations" if layout["variant"] == "random" else "outer"
    frames = []
    for k in steps:
        sub, vk = _prefix(layout, v, k)
        est = _Estimator(sub, vk)
        _, sh, low, high, se, _, _ = _summarize(est, y_var, names, conf_level, n_boot, gen,
                                                output_name)
        frames.append(pd.DataFrame({"output": output_name, "units": k, "unit": unit,
                                    "rows": sub["rows"], "parameter": names, "Sh": sh,
                                    "Sh_low": low, "Sh_high": high, "Sh_se": se}))
    return pd.concat(frames, ignore_index=True)


def shapley(
    model: Callable[[np.ndarray], np.ndarray],
    dist: PriorSet | GaussianCopula,
    n_perm: int | str,
    n_outer: int = 1,
    n_inner: int = 3,
    *,
    n_var: int = 10_000,
    conf_level: float = 0.95,
    n_boot: int = 1000,
    rng=None,
    output_name: str = "output",
    groups: dict[str, Sequence[str]] | None = None,
) -> ShapleyResult:
    """Shapley effects of a Python model: :func:`shapley_design`, evaluate, :func:`shapley_effects`.

    Parameters
    ----------
    model : callable
        ``model(X) -> Y``, X of shape (rows, d) [units of the parameters], Y of shape (rows,)
        [unit of the output].
    dist, n_perm, n_outer, n_inner, n_var, groups
        As for :func:`shapley_design`.
    conf_level, n_boot, output_name
        As for :func:`shapley_effects`.
    rng : None, int, SeedSequence or Generator
        Randomness (SPEC 7): two children spawned from it drive the design and the bootstrap.
    """
    design_rng, boot_rng = spawn(rng, 2)
    x, layout = shapley_design(dist, n_perm, n_outer, n_inner, n_var=n_var, rng=design_rng,
                               groups=groups)
    y = np.asarray(model(x), dtype=float).ravel()
    return shapley_effects(y, layout, conf_level=conf_level, n_boot=n_boot, rng=boot_rng,
                           output_name=output_name)
