"""Variance-based (Sobol') sensitivity of the study's outputs to the uncertain parameters.

The samples are already drawn (the study's "sobol" run is a SALib Saltelli design, rows in sample
order), so only the analysis is done here: a thin wrapper around
:func:`SALib.analyze.sobol.analyze` that

* refuses non-finite outputs before SALib sees them (SALib would quietly treat NaN as 0), unless
  an explicit, reported rule says what to do with them (:func:`check_finite`);
* turns SPEC 7 randomness (``rng``) into the integer seed SALib wants; SALib tests ``if seed:``, so
  a seed of 0 would be silently ignored - the seed passed is drawn from ``rng`` and is never 0;
* returns tidy DataFrames, and follows the estimates as the number of base samples grows
  (Sobol' points nest: the first 2^k base samples are themselves a balanced design).

The problem is a SALib-style dict: ``names``, ``num_vars`` and, optionally, ``groups``; bounds are
not needed for the analysis. With groups, indices are per group.

Outputs of the Sobol' study (:data:`SOBOL_OUTPUTS`) are built from the "sobol" run's points and
ceilings tables by :func:`sobol_outputs` (one row per sample per evaluation point, pivoted by
sample). Planet masses are in Earth masses and pressures in bar, as in the stored tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .errors import SfuqError
from .figstyle import per_output_panels, two_panels
from .outputs import as_float

__all__ = [
    "OutputSpec",
    "SOBOL_OUTPUTS",
    "SobolResult",
    "SobolConvergence",
    "check_finite",
    "sobol_indices",
    "sobol_convergence",
    "sobol_outputs",
    "sobol_study",
    "plot_sobol_bars",
    "plot_s2_heatmap",
    "plot_convergence",
]


# --------------------------------------------------------------------------------------------
# Non-finite outputs


def _parse_rule(rule: str) -> tuple[str, float | None]:
    if rule == "error":
        return "error", None
    if isinstance(rule, str) and rule.startswith("clip:"):
        try:
            value = float(rule[5:])
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise SfuqError(f"nonfinite rule {rule!r}: the clip value must be a finite number")
        return "clip", value
    raise SfuqError(f"nonfinite rule {rule!r}: expected 'error' or 'clip:<value>'")


def check_finite(Y, *, output_name: str = "output", nonfinite: str = "error", labels=None):
    """Check model outputs for NaN and infinities before a Sobol' analysis.

    Parameters
    ----------
    Y : array_like
        Model outputs in design order [unit of the output].
    output_name : str
        Name used in messages and in the returned record.
    nonfinite : {"error", "clip:<value>"}
        ``"error"``: any NaN or infinity raises :class:`~sfuq.errors.SfuqError`. ``"clip:<value>"``:
        ``+inf`` is replaced by ``value`` (e.g. the upper bound of the ceiling search, for a
        ceiling censored at that bound); NaN and ``-inf`` still raise.
    labels : array_like, optional
        Sample labels (e.g. the ``sample`` column) used in messages; default the positions.

    Returns
    -------
    Y : numpy.ndarray
        The outputs as a float array, with the rule applied.
    record : dict
        ``output``, ``rule``, ``n``, ``n_nonfinite`` and ``n_replaced``, for the report.

    Raises
    ------
    SfuqError
        Naming the output, the number of bad values and the first bad sample labels.
    """
    kind, value = _parse_rule(nonfinite)
    y = np.asarray(Y, dtype=float).ravel().copy()
    labels = np.arange(y.size) if labels is None else np.asarray(labels).ravel()
    bad = ~np.isfinite(y)
    record = {"output": output_name, "rule": nonfinite, "n": int(y.size),
              "n_nonfinite": int(bad.sum()), "n_replaced": 0}
    if not bad.any():
        return y, record
    fatal = bad if kind == "error" else (np.isnan(y) | np.isneginf(y))
    if fatal.any():
        first = labels[fatal][:10].tolist()
        n_nan = int(np.isnan(y).sum())
        n_pinf = int(np.isposinf(y).sum())
        n_ninf = int(np.isneginf(y).sum())
        hint = (" (for a censored ceiling, pass nonfinite='clip:<search bound>')"
                if n_pinf and kind == "error" else "")
        raise SfuqError(
            f"{output_name}: {int(fatal.sum())} of {y.size} value(s) not usable for Sobol "
            f"analysis (NaN {n_nan}, +inf {n_pinf}, -inf {n_ninf}; rule {nonfinite!r}); "
            f"first bad samples {first}{hint}"
        )
    pinf = np.isposinf(y)
    y[pinf] = value
    record["n_replaced"] = int(pinf.sum())
    return y, record


# --------------------------------------------------------------------------------------------
# Indices


def _factors(problem: dict) -> list[str]:
    """The factors of a problem (its groups if given, else its parameters), as
    :func:`sfuq.sampling.group_names` orders them."""
    from .sampling import group_names

    _check_problem(problem)
    return group_names(list(problem["names"]), problem.get("groups") or None)


def _step(problem: dict, second_order: bool) -> int:
    from .sampling import saltelli_step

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
    Saltelli 2002); the bootstrap draws SALib's resampling indices from the same seed, but the
    resampled arrays are built a batch of resamples at a time (at most
    :data:`BATCH_ELEMENTS` values per array) and the pieces that do not depend on the parameter
    (the resampled A and B and their variance) are built once per batch instead of once per
    parameter. With N x num_resamples <= :data:`BATCH_ELEMENTS` there is one batch and every
    number is SALib's to the last bit; with more, the half-widths agree to a few units in the
    last place (numpy rounds a reduction over a narrower array differently). SALib's own
    analysis holds N x num_resamples values several times per parameter (1.7 GiB at N = 2^18
    with eight parameters); this holds the index array and a few batches.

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
    from scipy.stats import norm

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
    s1_all = np.empty((R, D))
    st_all = np.empty((R, D))
    s2_all = np.empty((R, D, D)) if calc_second_order else None
    # one batch when it fits (then bit-identical to SALib); else whole multiples of 16
    # resamples, for which numpy's vectorized column reductions round as for the full width
    batch = BATCH_ELEMENTS // max(N, 1)
    batch = R if batch >= R else max(16, batch - batch % 16)
    lo_hi = [np.inf, -np.inf]
    # one contiguous column per parameter: the resampling gathers read N values, not N rows
    ab_cols = np.ascontiguousarray(AB.T)
    ba_cols = np.ascontiguousarray(BA.T) if calc_second_order else None
    for start in range(0, R, batch):
        rb = r[:, start:start + batch]
        Ar, Br = A[rb], B[rb]
        yr = np.r_[Ar, Br]
        lo_hi = [min(lo_hi[0], float(yr.min())), max(lo_hi[1], float(yr.max()))]
        y_var = np.var(yr, axis=0)
        del yr
        ok = y_var > eps

        def ratio(num, y_var=y_var, ok=ok):
            return np.divide(num, y_var, out=np.zeros_like(y_var, dtype=np.float64), where=ok)

        s1_b = []
        for j in range(D):
            ABj = ab_cols[j][rb]
            s1_b.append(ratio(np.mean(Br * (ABj - Ar), axis=0)))
            s1_all[start:start + rb.shape[1], j] = s1_b[-1]
            st_all[start:start + rb.shape[1], j] = ratio(0.5 * np.mean((Ar - ABj) ** 2, axis=0))
        if calc_second_order:
            for j in range(D):
                BAj = ba_cols[j][rb]
                for k in range(j + 1, D):
                    ABk = ab_cols[k][rb]
                    vjk = ratio(np.mean(BAj * ABk - Ar * Br, axis=0))
                    s2_all[start:start + rb.shape[1], j, k] = vjk - s1_b[j] - s1_b[k]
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
        What :func:`check_finite` did (rule, counts).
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
        Rule for NaN and infinities, see :func:`check_finite`; recorded in the result.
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


# --------------------------------------------------------------------------------------------
# The study's outputs


@dataclass(frozen=True)
class OutputSpec:
    """One scalar output of the Sobol' study, read at one evaluation point.

    Attributes
    ----------
    name : str
        Column name of the output.
    table : {"points", "ceilings"}
        Stored table it comes from.
    column : str
        Column of that table.
    surface_pressure : float
        Evaluation pressure [bar].
    planet_mass : float or None
        Evaluation planet mass [Earth masses]; None for the ceilings table.
    log10 : bool
        Whether the output is log10 of the column.
    label : str
        Human-readable description with unit.
    nonfinite : str
        Rule for +inf and NaN: ``error``, ``clip`` (+inf becomes ``clip``), or "" for the
        default (``clip`` at the ceiling search bound for a ceiling, ``error`` otherwise); see
        :func:`sfuq.outputs.sobol_rule`.
    clip : float or None
        Value replacing +inf under rule ``clip`` [unit of the column, before the log10].
    """

    name: str
    table: str
    column: str
    surface_pressure: float
    planet_mass: float | None = None
    log10: bool = False
    label: str = ""
    nonfinite: str = ""
    clip: float | None = None


SOBOL_OUTPUTS: tuple[OutputSpec, ...] = (
    OutputSpec("ceiling_1bar", "ceilings", "ceiling", 1.0, None, False,
               "ceiling at 1 bar [Earth masses]"),
    OutputSpec("log10_launch_mass_1ME_1bar", "points", "launch_mass", 1.0, 1.0, True,
               "log10 launch mass at 1 Earth mass, 1 bar [log10 kg]"),
    OutputSpec("log10_launch_mass_4ME_1bar", "points", "launch_mass", 1.0, 4.0, True,
               "log10 launch mass at 4 Earth masses, 1 bar [log10 kg]"),
    OutputSpec("log10_launch_mass_10ME_1bar", "points", "launch_mass", 1.0, 10.0, True,
               "log10 launch mass at 10 Earth masses, 1 bar [log10 kg]"),
    OutputSpec("engine_demand_10ME_1bar", "points", "engine_demand", 1.0, 10.0, False,
               "engine demand at 10 Earth masses, 1 bar [F-1 equivalents]"),
    OutputSpec("drag_fraction_0.5ME_10bar", "points", "drag_fraction", 10.0, 0.5, False,
               "drag share of delta-v at 0.5 Earth masses, 10 bar [-]"),
)
"""The Sobol' outputs of the shipped studies (the ceiling at 1 bar, launch mass at 1, 4 and 10
Earth masses, engine demand at 10 Earth masses and the drag share at 0.5 Earth masses and 10
bar); also the outputs of results stored before a study listed its own (``[[sobol.outputs]]``,
see :mod:`sfuq.outputs`)."""


def _select(df: pd.DataFrame, spec: OutputSpec, table_name: str) -> pd.Series:
    need = ["sample", spec.column, "surface_pressure"]
    if spec.planet_mass is not None:
        need.append("planet_mass")
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise SfuqError(f"{table_name} table: column(s) {missing} missing for {spec.name}")
    mask = np.isclose(df["surface_pressure"].to_numpy(dtype=float), spec.surface_pressure,
                      rtol=1e-9, atol=0.0)
    where = f"surface_pressure = {spec.surface_pressure:g} bar"
    if spec.planet_mass is not None:
        mask &= np.isclose(df["planet_mass"].to_numpy(dtype=float), spec.planet_mass,
                           rtol=1e-9, atol=0.0)
        where += f", planet_mass = {spec.planet_mass:g} Earth masses"
    sel = df.loc[mask, ["sample", spec.column]]
    if sel.empty:
        have = sorted(df["surface_pressure"].unique().tolist())
        extra = ""
        if spec.planet_mass is not None:
            extra = f", planet masses {sorted(df['planet_mass'].unique().tolist())}"
        raise SfuqError(
            f"{spec.name}: no rows of the {table_name} table at {where} "
            f"(pressures {have}{extra})"
        )
    if sel["sample"].duplicated().any():
        dup = sel.loc[sel["sample"].duplicated(), "sample"].head(5).tolist()
        raise SfuqError(f"{spec.name}: samples {dup} appear more than once at {where}")
    s = sel.set_index("sample")[spec.column].sort_index()
    # no vehicle: NaN, and an infinite engine count like the demand
    s = pd.Series(as_float(spec.column, s), index=s.index)
    if spec.log10:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.log10(s)
    return s.rename(spec.name)


def sobol_outputs(
    points=None, ceilings=None, *, outputs=SOBOL_OUTPUTS, skip_missing: bool = False
) -> pd.DataFrame:
    """The Sobol' study's outputs, one row per design sample.

    Parameters
    ----------
    points : pandas.DataFrame, optional
        The "sobol" run's points table (``sample``, ``planet_mass`` [Earth masses],
        ``surface_pressure`` [bar], ``launch_mass`` [kg], ``engine_demand`` [-],
        ``drag_fraction`` [-], ...).
    ceilings : pandas.DataFrame, optional
        The "sobol" run's ceilings table (``sample``, ``surface_pressure``, ``ceiling``).
    outputs : sequence of OutputSpec
        What to extract; default :data:`SOBOL_OUTPUTS`.
    skip_missing : bool
        Leave out an output whose table or evaluation point is missing instead of raising; the
        reasons are in ``DataFrame.attrs["skipped"]`` (output name -> message).

    Returns
    -------
    pandas.DataFrame
        Index ``sample`` (sorted), one column per output [unit in :attr:`OutputSpec.label`].
        Non-finite values are kept (log10 of a zero or infinite launch mass is -inf or inf);
        :func:`sobol_indices` decides what to do with them.

    Raises
    ------
    SfuqError
        A needed table or evaluation point is missing, a sample repeats, or the outputs do not
        share the same samples.
    """
    tables = {"points": points, "ceilings": ceilings}
    cols = []
    skipped: dict[str, str] = {}
    for spec in outputs:
        try:
            df = tables.get(spec.table)
            if df is None:
                raise SfuqError(f"{spec.name}: the {spec.table} table is needed")
            cols.append(_select(df, spec, spec.table))
        except SfuqError as exc:
            if not skip_missing:
                raise
            skipped[spec.name] = str(exc)
    if not cols:
        out = pd.DataFrame(index=pd.Index([], name="sample"))
    else:
        if not all(c.index.equals(cols[0].index) for c in cols):
            raise SfuqError("Sobol outputs: the tables do not cover the same samples")
        out = pd.concat(cols, axis=1).sort_index()
    out.index.name = "sample"
    out.attrs["skipped"] = skipped
    return out


def sobol_study(
    problem: dict,
    outputs: pd.DataFrame,
    *,
    n_base: int,
    second_order: bool,
    nonfinite: dict[str, str] | None = None,
    num_resamples: int = 100,
    conf_level: float = 0.95,
    target: float = 0.05,
    min_base: int = 8,
    rng=None,
    parallel=None,
) -> dict[str, tuple[SobolResult, SobolConvergence] | SfuqError]:
    """Sobol' indices and convergence for every output column.

    Parameters
    ----------
    problem : dict
        SALib-style problem (names, num_vars, optional groups).
    outputs : pandas.DataFrame
        From :func:`sobol_outputs`: index ``sample`` in design order, one column per output.
    n_base, second_order
        The design's record, as in :func:`sobol_indices`.
    nonfinite : dict, optional
        Rule per output name (see :func:`check_finite`); outputs not listed use "error".
    num_resamples, conf_level, target, min_base
        As in :func:`sobol_convergence`.
    rng : None, int, SeedSequence or Generator
        One child generator per output, in column order (SPEC 7).
    parallel : callable, optional
        ``parallel(fn, tasks) -> list`` mapping ``fn`` over the tasks in order (e.g. on
        worker processes); default a plain loop. The indices and the convergence of each
        output are independent tasks with their own generators, so the results do not depend
        on it.

    Returns
    -------
    dict
        Output name -> (SobolResult, SobolConvergence), or the SfuqError that stopped it (e.g.
        non-finite values under rule "error"), so that one bad output does not hide the others.
    """
    nonfinite = nonfinite or {}
    samples = outputs.index.to_numpy()
    if not np.array_equal(samples, np.arange(samples.size)):
        raise SfuqError(
            "Sobol outputs: samples must be 0..N-1 in design order "
            f"(got {samples.size} samples from {samples.min()} to {samples.max()})"
        )
    children = np.random.default_rng(rng).spawn(len(outputs.columns))
    tasks = []
    for name, child in zip(outputs.columns, children, strict=True):
        a, b = child.spawn(2)
        common = dict(problem=problem, Y=outputs[name].to_numpy(), n_base=n_base,
                      second_order=second_order,
                      num_resamples=num_resamples, conf_level=conf_level, output_name=name,
                      nonfinite=nonfinite.get(name, "error"), labels=samples)
        tasks.append((dict(common, rng=a), dict(common, rng=b, target=target,
                                                min_base=min_base)))
    done = (parallel or _serial)(_sobol_task, tasks)
    return dict(zip(outputs.columns, done, strict=True))


def _serial(fn, tasks):
    return [fn(t) for t in tasks]


def _sobol_task(task):
    """One output of :func:`sobol_study`: its indices, then its convergence, which reuses them
    at the full N (picklable for worker processes). Returns (SobolResult, SobolConvergence) or
    the SfuqError that stopped it."""
    indices_kw, convergence_kw = task
    try:
        res = sobol_indices(**indices_kw)
        return res, sobol_convergence(**convergence_kw, full=res)
    except SfuqError as exc:
        return exc


# --------------------------------------------------------------------------------------------
# Figures


def plot_sobol_bars(indices: pd.DataFrame, *, ncols: int = 2,
                    titles: dict[str, str] | None = None) -> Figure:
    """Bar chart of S1 and ST with confidence half-widths, one panel per output.

    Parameters
    ----------
    indices : pandas.DataFrame
        Concatenated :attr:`SobolResult.indices` tables (columns ``output``, ``parameter``,
        ``S1``, ``S1_conf``, ``ST``, ``ST_conf``).
    ncols : int
        Panels per row.
    titles : dict, optional
        Panel title per output name (e.g. the output's description with unit); default the
        output name.

    Returns
    -------
    matplotlib.figure.Figure
        A constant output (NaN indices) gets an empty panel marked "indices undefined".
    """
    titles = titles or {}
    fig, panels, x = per_output_panels(indices, ncols)
    for ax, out, t in panels:
        ax.bar(x - 0.2, t["S1"], 0.4, yerr=t["S1_conf"], capsize=2, color="#4c72b0",
               label="first order $S_1$")
        ax.bar(x + 0.2, t["ST"], 0.4, yerr=t["ST_conf"], capsize=2, color="#dd8452",
               label="total order $S_T$")
        ax.set_ylabel("Sobol' index [-]")
        lo = (t["S1"] - t["S1_conf"]).to_numpy(dtype=float)
        hi = (t["ST"] + t["ST_conf"]).to_numpy(dtype=float)
        if np.isfinite(lo).any() and np.isfinite(hi).any():
            ax.set_ylim(min(-0.05, float(np.nanmin(lo)) - 0.02),
                        max(1.05, float(np.nanmax(hi)) + 0.02))
        else:
            ax.set_ylim(-0.05, 1.05)
            ax.text(0.5, 0.5, "indices undefined\n(constant output)", transform=ax.transAxes,
                    ha="center", va="center", color="0.4")
        ax.set_title(titles.get(out, out), fontsize="medium")
    panels[0][0].legend(fontsize="small", loc="upper left")
    fig.suptitle("Sobol' indices with confidence half-widths")
    return fig


def plot_s2_heatmap(result: SobolResult) -> Figure:
    """Heatmap of the second-order indices of one output.

    Parameters
    ----------
    result : SobolResult
        With second-order indices.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import seaborn as sns

    m = result.s2_matrix()
    labels = [n.replace("_", " ") for n in m.index]
    n = len(labels)
    fig = Figure(figsize=(1.0 + 0.75 * n + 2, 0.75 * n + 1.5), layout="constrained")
    ax = fig.subplots()
    vmax = max(0.05, float(np.nanmax(np.abs(m.to_numpy()))) if np.isfinite(m.to_numpy()).any()
               else 0.05)
    sns.heatmap(m, ax=ax, annot=True, fmt=".2f", cmap="vlag", vmin=-vmax, vmax=vmax,
                xticklabels=labels, yticklabels=labels, annot_kws={"fontsize": "small"},
                cbar_kws={"label": "second-order index $S_{ij}$ [-]"})
    ax.set_title(f"Second-order Sobol' indices: {result.output}")
    return fig


def plot_convergence(conv: SobolConvergence, *, title: str | None = None) -> Figure:
    """S1 and ST with confidence bands against the number of base samples, one output.

    Parameters
    ----------
    conv : SobolConvergence
    title : str, optional
        Description of the output for the title (default its name).

    Returns
    -------
    matplotlib.figure.Figure
        Left: indices with bands (the axis shows [-0.2, 1.2]; the noisy estimates of the
        smallest N may leave it); right: the largest half-width against N with the target.
    """
    import seaborn as sns

    t = conv.table
    names = list(dict.fromkeys(t["parameter"]))
    colours = dict(zip(names, sns.color_palette("tab10", len(names)), strict=False))
    fig, ax1, ax2 = two_panels()
    for name in names:
        g = t[t["parameter"] == name]
        c = colours[name]
        ax1.plot(g["n_base"], g["ST"], "-o", ms=3, color=c, label=name.replace("_", " "))
        ax1.fill_between(g["n_base"], g["ST"] - g["ST_conf"], g["ST"] + g["ST_conf"],
                         color=c, alpha=0.15, lw=0)
        ax1.plot(g["n_base"], g["S1"], "--", color=c, lw=1)
    ax1.set_xscale("log", base=2)
    ax1.set_xlabel("base samples N [-]")
    ax1.set_ylabel("Sobol' index [-] (solid $S_T$, dashed $S_1$)")
    ax1.set_ylim(-0.2, 1.2)
    ax1.set_title("indices with confidence bands", fontsize="medium")
    ax1.legend(fontsize="x-small", ncols=2)
    worst = t.groupby("n_base")[["S1_conf", "ST_conf"]].max()
    ax2.plot(worst.index, worst["S1_conf"], "-o", ms=3, label="largest $S_1$ half-width")
    ax2.plot(worst.index, worst["ST_conf"], "-s", ms=3, label="largest $S_T$ half-width")
    ax2.axhline(conv.target, color="k", ls="--", lw=1, label=f"target {conv.target:g}")
    ax2.set_xscale("log", base=2)
    finite = worst.to_numpy(dtype=float)
    if (np.isfinite(finite) & (finite > 0)).any():
        ax2.set_yscale("log")
    else:
        ax2.text(0.5, 0.5, "indices undefined\n(constant output)", transform=ax2.transAxes,
                 ha="center", va="center", color="0.4")
    ax2.set_xlabel("base samples N [-]")
    ax2.set_ylabel(f"confidence half-width at {100 * _conf(t):.0f}% [-]")
    verdict = "met" if conv.met else "not met"
    ax2.set_title(f"largest half-width: target {verdict}", fontsize="medium")
    ax2.legend(fontsize="small")
    ns = t["n_base"].to_numpy(dtype=float)
    lim = (ns.min(), ns.max()) if ns.min() < ns.max() else (ns.min() / 2, ns.max() * 2)
    for ax in (ax1, ax2):  # explicit: an all-NaN (constant) output gives no data limits
        ax.set_xlim(*lim)
    fig.suptitle(f"Convergence of the Sobol' indices: {title or conv.output}")
    return fig


def _conf(t: pd.DataFrame) -> float:
    return float(t.attrs.get("conf_level", 0.95))
