"""Variance-based (Sobol') sensitivity indices of a sampled model: a wrapper around SALib.

The samples are already drawn (a SALib Saltelli design, rows in design order), so only the
analysis is done here: a thin wrapper around :func:`SALib.analyze.sobol.analyze` that

* refuses non-finite outputs before SALib sees them (SALib would quietly treat NaN as 0), unless
  an explicit, reported rule says what to do with them (:func:`sfuq.stats.nonfinite.
  check_finite`);
* turns SPEC 7 randomness (``rng``) into the integer seed SALib wants; SALib tests ``if seed:``, so
  a seed of 0 would be silently ignored - the seed passed is drawn from ``rng`` and is never 0;
* runs SALib's estimators in bounded memory (:func:`salib_sobol_analyze`) with the same numbers;
* returns tidy DataFrames (:class:`SobolResult`), and follows the estimates as the number of
  base samples grows (:func:`sobol_convergence`; Sobol' points nest: the first 2^k base samples
  are themselves a balanced design).

The problem is a SALib-style dict: ``names``, ``num_vars`` and, optionally, ``groups``; bounds are
not needed for the analysis. With groups, indices are per group.

Depends on numpy, pandas, SALib, :mod:`sfuq.sampling` (the design's step and group order) and
:mod:`sfuq.stats.nonfinite`; nothing here reads a study or a stored table. Indices are
dimensionless; the outputs are in whatever unit the caller passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.stats import norm

from ..errors import SfuqError
from ..sampling import group_names, saltelli_step
from .nonfinite import check_finite

__all__ = [
    "BATCH_ELEMENTS",
    "INDEX_BLOCK",
    "SobolConvergence",
    "SobolResult",
    "conditional_design",
    "salib_sobol_analyze",
    "sobol_convergence",
    "sobol_indices",
]


def _factors(problem: dict) -> list[str]:
    """The factors of a problem (its groups if given, else its parameters), as
    :func:`sfuq.sampling.group_names` orders them."""
    _check_problem(problem)
    return group_names(list(problem["names"]), problem.get("groups") or None)


def _step(problem: dict, second_order: bool) -> int:
    return saltelli_step(len(_factors(problem)), second_order)


def _check_length(y: np.ndarray, problem: dict, n_base, second_order, output_name: str) -> int:
    """The design's step, after checking that ``y`` has exactly n_base x step values."""
    if isinstance(n_base, bool) or not isinstance(n_base, (int, np.integer)) or n_base < 1:
        raise SfuqError(f"{output_name}: n_base (the design's base size N) must be a positive "
                        f"integer, got {n_base!r}")
    if not isinstance(second_order, (bool, np.bool_)):
        raise SfuqError(f"{output_name}: second_order must be true or false (the design's "
                        f"own record), got {second_order!r}")
    step = _step(problem, bool(second_order))
    if y.size != n_base * step:
        raise SfuqError(
            f"{output_name}: {y.size} outputs, but a Saltelli design of N = {n_base} base "
            f"samples with {len(_factors(problem))} factors and second_order={second_order} "
            f"has {n_base * step} rows"
        )
    return step


def _check_problem(problem: dict) -> None:
    try:
        names = list(problem["names"])
        num_vars = int(problem.get("num_vars", len(names)))
    except (KeyError, TypeError) as exc:
        raise SfuqError(f"Sobol problem must have 'names' (got {problem!r})") from exc
    if num_vars != len(names):
        raise SfuqError(f"Sobol problem: num_vars = {num_vars} but {len(names)} names")
    groups = problem.get("groups")
    if groups and len(groups) != len(names):
        raise SfuqError(f"Sobol problem: {len(groups)} groups for {len(names)} names")


def _salib_problem(problem: dict) -> dict:
    _check_problem(problem)
    out = {"names": list(problem["names"]), "num_vars": len(problem["names"])}
    if problem.get("groups"):
        out["groups"] = list(problem["groups"])
    return out


BATCH_ELEMENTS = 1 << 22
"""Largest number of resampled values (base samples x resamples) held at once per array by
:func:`salib_sobol_analyze` (32 MiB of float64)."""


def salib_sobol_analyze(problem: dict, Y, *, calc_second_order: bool, num_resamples: int,
                        conf_level: float, seed: int) -> dict[str, np.ndarray]:
    """SALib's Sobol' analysis, with the bootstrap computed in bounded memory.

    Gives the same numbers, bit for bit, as
    ``SALib.analyze.sobol.analyze(problem, Y, calc_second_order, num_resamples, conf_level,
    seed=seed)`` (checked by the tests): the point estimates are SALib's own estimator
    functions (``first_order``, ``total_order``, ``second_order``: Saltelli et al. 2010 and
    Saltelli 2002); the bootstrap draws SALib's resampling indices from the same seed. The
    first- and total-order bootstrap sums are added in one compiled pass over the indices
    (:func:`sfuq.stats.sobol_sums.first_total_sums`, numpy's sums to the last bit, without
    the resampled copies); the second-order ones are built a batch of resamples at a time (at
    most :data:`BATCH_ELEMENTS` values per array), the pieces that do not depend on the
    parameter once per batch. With N x num_resamples <= :data:`BATCH_ELEMENTS` there is one
    batch and every number is SALib's to the last bit; with more, the second-order
    half-widths agree to a few units in the last place (numpy rounds a reduction over a
    narrower array differently). SALib's own analysis holds N x num_resamples values several
    times per parameter (1.7 GiB at N = 2^18 with eight parameters); this holds the index
    array and, for the second order, a few batches.

    Parameters
    ----------
    problem : dict
        SALib problem (names, num_vars, optional groups).
    Y : numpy.ndarray
        Outputs of the Saltelli design in design order.
    calc_second_order, num_resamples, conf_level, seed
        As for SALib's ``analyze``; ``seed`` must be a positive integer.

    Returns
    -------
    dict
        ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` (length D) and, with second order, ``S2`` and
        ``S2_conf`` (D x D, NaN below the diagonal), as SALib returns them.
    """
    from SALib.analyze.sobol import (
        first_order,
        second_order,
        separate_output_values,
        total_order,
    )
    from SALib.util import extract_group_names

    if not seed or seed < 1:
        raise SfuqError(f"seed must be a positive integer, got {seed!r}")
    _, D = extract_group_names(problem)
    y = np.asarray(Y, dtype=float)
    step = 2 * D + 2 if calc_second_order else D + 2
    if y.size % step:
        raise SfuqError(f"{y.size} outputs do not form a Saltelli design of step {step}")
    N = y.size // step
    y = (y - y.mean()) / y.std()
    A, B, AB, BA = separate_output_values(y, D, N, calc_second_order)
    r = _resample_indices(seed, N, int(num_resamples))
    Z = norm.ppf(0.5 + conf_level / 2)
    eps = np.finfo(float).eps
    R = int(num_resamples)
    # S1 and ST: the bootstrap sums in one compiled pass (numpy's sums, bit for bit), divided
    # as numpy's mean and var divide them
    from .sobol_sums import first_total_sums

    var, s1_sum, st_sum, lo, hi = first_total_sums(
        np.ascontiguousarray(A, dtype=np.float64), np.ascontiguousarray(B, dtype=np.float64),
        np.ascontiguousarray(AB, dtype=np.float64), np.ascontiguousarray(r))
    ok = var > eps

    def ratio(num, y_var=var, ok=ok):
        return np.divide(num, y_var, out=np.zeros_like(num, dtype=np.float64), where=ok)

    s1_all = np.ascontiguousarray(ratio(s1_sum / N).T)  # (R, D), as SALib holds them
    st_all = np.ascontiguousarray(ratio(0.5 * (st_sum / N)).T)
    lo_hi = [float(lo), float(hi)]
    s2_all = np.empty((R, D, D)) if calc_second_order else None
    # S2: a batch of resamples at a time; one batch when it fits (then bit-identical to
    # SALib); else whole multiples of 16 resamples, for which numpy's vectorized column
    # reductions round as for the full width
    batch = BATCH_ELEMENTS // max(N, 1)
    batch = R if batch >= R else max(16, batch - batch % 16)
    # one contiguous column per parameter: the resampling gathers read N values, not N rows
    ab_cols = np.ascontiguousarray(AB.T) if calc_second_order else None
    ba_cols = np.ascontiguousarray(BA.T) if calc_second_order else None
    for start in range(0, R if calc_second_order else 0, batch):
        rb = r[:, start:start + batch]
        Ar, Br = A[rb], B[rb]
        y_var = np.var(np.r_[Ar, Br], axis=0)
        ok_b = y_var > eps
        s1_b = s1_all[start:start + rb.shape[1]]
        for j in range(D):
            BAj = ba_cols[j][rb]
            for k in range(j + 1, D):
                ABk = ab_cols[k][rb]
                vjk = np.divide(np.mean(BAj * ABk - Ar * Br, axis=0), y_var,
                                out=np.zeros_like(y_var, dtype=np.float64), where=ok_b)
                s2_all[start:start + rb.shape[1], j, k] = vjk - s1_b[:, j] - s1_b[:, k]
    constant_resamples = (lo_hi[1] - lo_hi[0]) <= eps  # SALib's estimators then return 0
    if constant_resamples:
        s1_all[:] = 0.0
        st_all[:] = 0.0
        if s2_all is not None:
            s2_all[:] = 0.0
    var_diff = lo_hi[1] - lo_hi[0]
    out = {"S1": np.empty(D), "S1_conf": np.empty(D), "ST": np.empty(D), "ST_conf": np.empty(D)}
    for j in range(D):
        out["S1"][j] = first_order(A, AB[:, j], B)
        out["ST"][j] = total_order(A, AB[:, j], B)
        out["S1_conf"][j] = Z * s1_all[:, j].std(ddof=1) if var_diff != 0.0 else 0.0
        out["ST_conf"][j] = Z * st_all[:, j].std(ddof=1) if var_diff != 0.0 else 0.0
    if calc_second_order:
        out["S2"] = np.full((D, D), np.nan)
        out["S2_conf"] = np.full((D, D), np.nan)
        for j in range(D):
            for k in range(j + 1, D):
                out["S2"][j, k] = second_order(A, AB[:, j], AB[:, k], BA[:, j], B)
                out["S2_conf"][j, k] = Z * s2_all[:, j, k].std(ddof=1)
    return out


INDEX_BLOCK = 1 << 20
"""Bootstrap indices drawn per block by :func:`_resample_indices` (values)."""


def _resample_indices(seed: int, n: int, resamples: int) -> np.ndarray:
    """SALib's bootstrap indices, ``default_rng(seed).integers(n, size=(n, resamples))``, the
    same values drawn a block of rows at a time into 32-bit integers (half the memory: 100 MiB
    instead of 200 at n = 2^18 and 100 resamples) when ``n`` allows it."""
    gen = np.random.default_rng(seed)
    if n >= 2**31:
        return gen.integers(n, size=(n, resamples))
    r = np.empty((n, resamples), dtype=np.int32)
    rows = max(1, INDEX_BLOCK // max(resamples, 1))
    for i in range(0, n, rows):
        r[i:i + rows] = gen.integers(n, size=(min(rows, n - i), resamples))
    return r


def _salib_seed(gen: np.random.Generator) -> int:
    # Never 0: SALib tests `if seed:` and would fall back to the global numpy state.
    return int(gen.integers(1, 2**31 - 1))


@dataclass(frozen=True)
class SobolResult:
    """Sobol' indices of one output.

    Attributes
    ----------
    output : str
        Name of the output.
    indices : pandas.DataFrame
        One row per parameter (or group): ``output``, ``parameter``, ``S1``, ``S1_conf``, ``ST``,
        ``ST_conf`` (confidence half-widths at ``conf_level``), ``n_base``.
    second_order : pandas.DataFrame or None
        With second order: one row per pair, ``output``, ``parameter_1``, ``parameter_2``,
        ``S2``, ``S2_conf``.
    n_base : int
        Number of base samples N (design rows / step).
    conf_level : float
        Confidence level of the half-widths.
    nonfinite : dict
        What :func:`sfuq.stats.nonfinite.check_finite` did (rule, counts).
    constant : bool
        True if the output did not vary: its indices are undefined and reported as NaN.
    """

    output: str
    indices: pd.DataFrame
    second_order: pd.DataFrame | None
    n_base: int
    conf_level: float
    nonfinite: dict = field(default_factory=dict)
    constant: bool = False

    def s2_matrix(self, which: str = "S2") -> pd.DataFrame:
        """Second-order indices (or ``S2_conf``) as a symmetric square table, NaN diagonal."""
        if self.second_order is None:
            raise SfuqError(f"{self.output}: second-order indices were not computed")
        names = list(self.indices["parameter"])
        m = pd.DataFrame(np.nan, index=names, columns=names)
        for r in self.second_order.itertuples(index=False):
            v = getattr(r, which)
            m.loc[r.parameter_1, r.parameter_2] = v
            m.loc[r.parameter_2, r.parameter_1] = v
        return m


def sobol_indices(
    problem: dict,
    Y,
    *,
    n_base: int,
    second_order: bool,
    num_resamples: int = 100,
    conf_level: float = 0.95,
    rng=None,
    output_name: str = "output",
    nonfinite: str = "error",
    labels=None,
) -> SobolResult:
    """First-order, total-order and (optionally) second-order Sobol' indices of one output.

    Parameters
    ----------
    problem : dict
        SALib-style problem: ``names``, ``num_vars``, optional ``groups``.
    Y : array_like, shape (N * step,)
        Outputs of the Saltelli design in design (sample) order [unit of the output];
        step = D + 2, or 2 D + 2 with second order, D = number of parameters or groups.
    n_base : int
        The design's base size N, from its record (:class:`sfuq.sampling.SaltelliDesign`, the
        manifest's ``design``): the layout is never inferred from the length of ``Y``, and a
        length other than N x step is an error.
    second_order : bool
        Whether the design includes the second-order (BA) rows and S2 is wanted (the design's
        record, like ``n_base``; no default, since SALib's and sfuq's differed).
    num_resamples : int
        Bootstrap resamples for the confidence half-widths.
    conf_level : float
        Confidence level of the half-widths, in (0, 1).
    rng : None, int, SeedSequence or Generator
        Source of the bootstrap seed (SPEC 7).
    output_name : str
        Name of the output, used in the table and in error messages.
    nonfinite : {"error", "clip:<value>"}
        Rule for NaN and infinities, see :func:`sfuq.stats.nonfinite.check_finite`; recorded
        in the result.
    labels : array_like, optional
        Sample labels for error messages (default: positions in ``Y``).

    Returns
    -------
    SobolResult

    Raises
    ------
    SfuqError
        Non-finite outputs (under rule "error"), a design length that does not fit the problem,
        or an invalid problem.

    Notes
    -----
    Estimators are SALib's: Saltelli et al. (2010) for S1 and ST, Saltelli (2002) for S2. A
    constant output has undefined indices; they are returned as NaN with ``constant=True``
    instead of SALib's division by zero.
    """
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    y, record = check_finite(Y, output_name=output_name, nonfinite=nonfinite, labels=labels)
    names = _factors(problem)
    _check_length(y, problem, n_base, second_order, output_name)
    n_base = int(n_base)
    gen = np.random.default_rng(rng)
    constant = bool(np.ptp(y) == 0.0)
    if constant:
        s = {k: np.full(len(names), np.nan) for k in ("S1", "S1_conf", "ST", "ST_conf")}
        if second_order:
            s["S2"] = s["S2_conf"] = np.full((len(names), len(names)), np.nan)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = salib_sobol_analyze(
                _salib_problem(problem), y, calc_second_order=second_order,
                num_resamples=int(num_resamples), conf_level=conf_level,
                seed=_salib_seed(gen),
            )
    indices = pd.DataFrame(
        {
            "output": output_name,
            "parameter": names,
            "S1": np.asarray(s["S1"], dtype=float),
            "S1_conf": np.asarray(s["S1_conf"], dtype=float),
            "ST": np.asarray(s["ST"], dtype=float),
            "ST_conf": np.asarray(s["ST_conf"], dtype=float),
            "n_base": n_base,
        }
    )
    s2 = None
    if second_order:
        rows = []
        for j in range(len(names)):
            for k in range(j + 1, len(names)):
                rows.append(
                    {"output": output_name, "parameter_1": names[j], "parameter_2": names[k],
                     "S2": float(s["S2"][j, k]), "S2_conf": float(s["S2_conf"][j, k])}
                )
        s2 = pd.DataFrame(rows, columns=["output", "parameter_1", "parameter_2", "S2", "S2_conf"])
    return SobolResult(output_name, indices, s2, n_base, float(conf_level), record, constant)


# --------------------------------------------------------------------------------------------
# The design conditional on a discrete factor's value


def conditional_design(codes, code: int, *, problem: dict, n_base: int, second_order: bool,
                       factor: str, others: bool = False) -> tuple[np.ndarray, dict, int]:
    """The rows of a Saltelli design that form a Saltelli design of the model conditional on a
    discrete factor taking one value, and that design's problem and base size.

    In base sample j the rows are A_j, AB_j^(i) (A with factor i taken from B) for each factor,
    with second order BA_j^(i), and B_j (SALib's layout). When the discrete factor's code in
    A_j and in B_j both equal ``code``, every row of the block has that code (AB_j^(i) takes
    A's for every other factor i, B's for the discrete factor itself), and A_j and B_j are
    independent draws of the other factors: the blocks of those j, restricted to A_j, the
    AB_j^(i) of the other factors and B_j, are a first-order Saltelli design of N' = their
    number of base samples for the model conditional on the code (A_j and B_j being
    independent of each other, so are the selected pairs).

    Parameters
    ----------
    codes : array_like, shape (n_base * step,)
        The discrete factor's code in every design row, in design order.
    code : int
        The value conditioned on.
    problem : dict
        The design's SALib-style problem (``names``, ``num_vars``, optional ``groups``).
    n_base, second_order
        The design's record.
    factor : str
        The factor (parameter or group) that carries the code.
    others : bool
        The factor holds other uncertain columns too (e.g. a model-form group of several
        choices): it stays a factor of the conditional design, standing for those. False:
        it is dropped (conditioned on, it no longer varies).

    Returns
    -------
    (rows, problem, n_base)
        Indices of the selected rows in the order of the conditional design (SALib's layout
        without second order), its problem and its base size N' (0 when no block qualifies).
    """
    factors = _factors(problem)
    if factor not in factors:
        raise SfuqError(f"conditional design: {factor!r} is not a factor of the design "
                        f"({factors})")
    step = _step(problem, bool(second_order))
    c = np.asarray(codes)
    if c.size != int(n_base) * step:
        raise SfuqError(f"conditional design: {c.size} codes for {int(n_base) * step} rows")
    c = c.reshape(int(n_base), step)
    base = np.flatnonzero((c[:, 0] == code) & (c[:, -1] == code))
    keep = [i for i, f in enumerate(factors) if others or f != factor]
    cols = np.array([0] + [1 + i for i in keep] + [step - 1], dtype=np.int64)
    rows = (base[:, None] * step + cols[None, :]).ravel()
    if not np.all(c.ravel()[rows] == code):
        raise SfuqError("conditional design: a selected row has another code (the codes do "
                        "not follow the design's layout)")
    names = list(problem["names"])
    labels = _salib_problem(problem).get("groups")
    if others:
        sub = _salib_problem(problem)
    else:
        members = [k for k, n in enumerate(names)
                   if (labels[k] if labels else n) != factor]
        sub = {"names": [names[k] for k in members], "num_vars": len(members)}
        if labels:
            kept = [labels[k] for k in members]
            if kept != sub["names"]:  # some group of several parameters remains
                sub["groups"] = kept
    return rows, sub, int(base.size)


# --------------------------------------------------------------------------------------------
# Convergence


@dataclass(frozen=True)
class SobolConvergence:
    """Sobol' indices recomputed on nested prefixes of the design.

    Attributes
    ----------
    output : str
        Name of the output.
    table : pandas.DataFrame
        One row per (n_base, parameter): ``output``, ``n_base``, ``n_rows``, ``parameter``,
        ``S1``, ``S1_conf``, ``ST``, ``ST_conf``.
    target : float
        Target confidence half-width [-].
    met : bool
        Whether every S1 and ST half-width at the largest N is at most ``target``.
    worst_half_width : float
        Largest S1 or ST half-width at the largest N [-].
    """

    output: str
    table: pd.DataFrame
    target: float
    met: bool
    worst_half_width: float

    def summary(self) -> dict:
        """One-line record for a convergence table."""
        n = int(self.table["n_base"].max())
        return {"output": self.output, "n_base": n, "worst_half_width": self.worst_half_width,
                "target": self.target, "met": self.met}


def _base_sizes(n_base: int, min_base: int) -> list[int]:
    sizes = []
    k = max(1, int(math.ceil(math.log2(max(min_base, 2)))))
    while 2**k < n_base:
        sizes.append(2**k)
        k += 1
    sizes.append(n_base)
    return sizes


def sobol_convergence(
    problem: dict,
    Y,
    *,
    n_base: int,
    second_order: bool,
    target: float = 0.05,
    min_base: int = 8,
    num_resamples: int = 100,
    conf_level: float = 0.95,
    rng=None,
    output_name: str = "output",
    nonfinite: str = "error",
    labels=None,
    full: SobolResult | None = None,
) -> SobolConvergence:
    """Follow the Sobol' indices and their confidence half-widths as N grows.

    Parameters
    ----------
    problem, Y, n_base, second_order, num_resamples, conf_level, output_name, nonfinite, labels
        As in :func:`sobol_indices`; ``Y`` is the whole design in sample order.
    target : float
        Half-width [-] that S1 and ST should reach at the full N.
    min_base : int
        Smallest number of base samples analysed (rounded up to a power of two).
    rng : None, int, SeedSequence or Generator
        Bootstrap randomness (SPEC 7); one child generator per N.
    full : SobolResult, optional
        The indices of the whole design (:func:`sobol_indices` of the same ``Y``, problem and
        options): its table is the convergence's last row instead of a second analysis of the
        full N (which would cost as much as all the smaller N together and give the same
        estimates with other bootstrap draws).

    Returns
    -------
    SobolConvergence

    Notes
    -----
    Sobol' points nest, so the first 2^k base samples, design rows [0 : 2^k step), form a
    balanced design of their own. N runs over 2^k for k from log2(min_base) while 2^k is below
    the full N, then the full N. The non-finite rule is applied once, to the whole design.
    """
    y, record = check_finite(Y, output_name=output_name, nonfinite=nonfinite, labels=labels)
    step = _check_length(y, problem, n_base, second_order, output_name)
    n_base = int(n_base)
    sizes = _base_sizes(n_base, min_base)
    children = np.random.default_rng(rng).spawn(len(sizes))
    if full is not None and (full.n_base != n_base or full.output != output_name):
        raise SfuqError(f"Sobol convergence of {output_name!r}: the full-design result given "
                        f"is of {full.output!r} at N = {full.n_base}, not N = {n_base}")
    parts = []
    for n, child in zip(sizes, children, strict=True):
        if full is not None and n == n_base:
            r = full
        else:
            r = sobol_indices(
                problem, y[: n * step], n_base=n, second_order=second_order,
                num_resamples=num_resamples, conf_level=conf_level, rng=child,
                output_name=output_name,
            )
        t = r.indices.drop(columns="n_base")
        t.insert(1, "n_base", n)
        t.insert(2, "n_rows", n * step)
        parts.append(t)
    table = pd.concat(parts, ignore_index=True)
    last = table[table["n_base"] == n_base]
    hw = last[["S1_conf", "ST_conf"]].to_numpy(dtype=float)
    # a constant output has no finite half-width: undefined, never "met"
    worst = float(np.nanmax(hw)) if np.isfinite(hw).any() else math.nan
    met = bool(np.isfinite(worst) and worst <= target)
    table.attrs["nonfinite"] = record
    table.attrs["conf_level"] = float(conf_level)
    return SobolConvergence(output_name, table, float(target), met, worst)


