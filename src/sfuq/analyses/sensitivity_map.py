"""The sensitivity map (run ``sensitivity_map``): reduction, merge, section.

One Saltelli design solved in every cell of a coarse (planet mass x pressure) grid; per cell the
Sobol' indices of one output. The reduction of a chunk is that output for the chunk's design
rows in every cell (one float64 per row and cell, the raw value before the cap and the log), so
the report never reads the points table. The cells are independent SALib analyses spread over
the report's workers.

The in-memory functions are here too: :func:`map_outputs` lays a stored points table out as
(design row) x (mass) x (pressure), :func:`sensitivity_map` computes the indices per cell
(:func:`sfuq.stats.sobol.sobol_indices` on each), :func:`dominant_parameter` names the
parameter that dominates each cell, and the figures draw them. Planet masses are in Earth masses
and pressures in bar.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..figstyle import margins
from ..outputs import QUANTITIES, as_float
from ..sampling import group_names
from ..stats.sobol import conditional_design, sobol_indices
from .base import Analysis, ReportContext, chunk_is_empty, nonempty_parts
from .common import compare_by_model, fmt, out_of_range, side_by_side, sig, with_choice
from .maps import (
    cell_edges,
    cells,
    grid_axes_labels,
    grids,
    log_spaced,
    require_columns,
    to_grid,
)
from .registry import register
from .sobol import MIN_CONDITIONAL_BASE, analysis_problem, design_of
from .spread import model_columns

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_MASS = "planet_mass"
_PRESSURE = "surface_pressure"


def _labels():
    return {k: (q.description, q.unit) for k, q in QUANTITIES.items() if q.table == "points"}


OUTPUT_LABELS = _labels()
"""Description and unit of each output the sensitivity map may analyse."""


def _settings(info: dict, manifest: dict | None = None) -> tuple[str, bool, float | None]:
    cfg = (((manifest or {}).get("config") or {}).get("runs") or {}).get("sensitivity_map") or {}
    column = info.get("output", cfg.get("output", "engine_demand"))
    log10 = bool(info.get("log10", cfg.get("log10", True)))
    cap = info.get("cap", cfg.get("cap", 1.0e6))
    return column, log10, None if cap is None else float(cap)


class SensitivityMap(Analysis):
    """Per-cell total-order indices and the dominant parameter."""

    name = "sensitivity_map"
    run = "sensitivity_map"
    order = 40
    summary_order = 50
    seed_index = 2
    cost_rank = 2
    tables = ("points",)
    version = 1

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def compare(self, ctx) -> bool:
        """See :func:`compare_sensitivity_map`."""
        return compare_sensitivity_map(ctx)

    @property
    def columns(self):
        return None  # the output column is a run setting; all columns are read

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}
        columns = columns["points"]
        column, _, _ = _settings(info)
        if column not in columns:
            raise SfuqError(f"sensitivity_map run: no column {column!r} in the points table")
        masses, pressures = grids(columns, info)
        c = cells(columns, masses, pressures)
        sample = np.asarray(columns["sample"], dtype=np.int64)
        if sample.size and (sample[1:] >= sample[:-1]).all():  # the engine's order: no sort
            first = np.empty(sample.size, dtype=bool)
            first[0] = True
            np.not_equal(sample[1:], sample[:-1], out=first[1:])
            rows = sample[first]
            r = np.cumsum(first) - 1
            at = np.flatnonzero(first)
        else:
            rows, at = np.unique(sample, return_index=True)
            r = np.searchsorted(rows, sample)
        n_cells = masses.size * pressures.size
        y = np.full((rows.size, n_cells), np.nan)
        seen = np.zeros((rows.size, n_cells), dtype=bool)
        seen[r, c] = True
        if np.count_nonzero(seen) != r.size:
            raise SfuqError("sensitivity_map run: a (design row, cell) appears twice")
        y[r, c] = np.asarray(columns[column], dtype=float)
        if not seen.all():
            raise SfuqError(f"sensitivity_map run: {int((~seen).sum())} (design row, cell) "
                            "pair(s) missing from the points table")
        out = {"planet_mass": masses, "surface_pressure": pressures, "sample": rows,
               "values": y}
        for col in model_columns(info):  # each design row's model choice
            if col in columns:
                out[f"model.{col}"] = np.asarray(columns[col])[at].astype(np.int8)
        return out

    def merge(self, parts, info):
        parts = nonempty_parts(parts)
        samples, values, grid = [], [], None
        codes: dict[str, list] = {}
        for p in parts:
            for k in p:
                if k.startswith("model."):
                    codes.setdefault(k, []).append(np.asarray(p[k]))
            g = (np.asarray(p["planet_mass"]), np.asarray(p["surface_pressure"]))
            if grid is None:
                grid = g
            elif not (np.array_equal(grid[0], g[0]) and np.array_equal(grid[1], g[1])):
                raise SfuqError("sensitivity-map reductions of different grids cannot merge")
            samples.append(np.asarray(p["sample"]))
            values.append(np.asarray(p["values"], dtype=float))
        if grid is None:
            raise SfuqError("sensitivity_map run: no chunk to merge")
        s = np.concatenate(samples)
        order = np.argsort(s, kind="stable")
        if not np.array_equal(s[order], np.arange(s.size)):
            raise SfuqError("sensitivity_map run: the design rows are not 0..N-1")
        y = np.concatenate(values)[order]
        state = {"planet_mass": grid[0], "surface_pressure": grid[1], "values": y}
        for k, v in codes.items():  # kept where every chunk kept them
            if len(v) == len(samples):
                state[k] = np.concatenate(v)[order]
        return state

    def section(self, rep, state, ctx: ReportContext) -> None:

        opts = ctx.opts
        rep.heading("Sensitivity map (run `sensitivity_map`)")
        column, log10, cap = _settings(ctx.info, ctx.manifest)
        what, unit = OUTPUT_LABELS.get(column, (column.replace("_", " "), "-"))
        label = f"log10 {what}" if log10 else what
        by_rng = sensitivity_by_model_rng(ctx.rng, state)  # before the pooled map's draws
        smap, raw, m, p, design = _indices(state, ctx.info, ctx.manifest, opts, ctx.rng,
                                           ctx.parallel)
        n_inf = int(np.isposinf(raw).sum())
        n_cap = 0 if cap is None else int((np.isfinite(raw) & (raw > cap)).sum())
        finite = raw[np.isfinite(raw)]
        largest = float(finite.max()) if finite.size else float("nan")
        rows = raw.shape[0]
        dom = dominant_parameter(smap)
        # inf (no vehicle) and finite values above the cap
        share = ((raw > cap) if cap is not None else np.zeros(raw.shape, bool)).mean(axis=0)
        mm, pp = np.meshgrid(m, p, indexing="ij")
        clipped = pd.DataFrame({"planet_mass": mm.ravel(), "surface_pressure": pp.ravel(),
                                "clipped_share": share.ravel()})
        dom = dom.merge(clipped, on=["planet_mass", "surface_pressure"], how="left")
        flagged = smap.groupby(["planet_mass", "surface_pressure"], sort=False)[
            "out_of_range"].any().rename("out_of_range").reset_index()
        dom = dom.merge(flagged, on=["planet_mass", "surface_pressure"], how="left")
        n_flag_cells = int(dom["out_of_range"].sum())
        n_flag = int(smap["out_of_range"].sum())
        worst = dom.loc[dom["clipped_share"].idxmax()] if len(dom) else None
        status = smap.drop_duplicates(["planet_mass", "surface_pressure"])["status"]
        n_cells = int(status.size)
        n_const = int((status == "constant").sum())
        n_bad = int((~status.isin(["analysed", "constant"])).sum())
        if cap is not None:
            cap_txt = f"{cap:g}".replace("e+0", "e").replace("e+", "e")
            rule = (f"{what} clipped at min(value, {cap_txt} {unit})"
                    + (" before the log10" if log10 else ""))
        else:
            cap_txt = "none"
            rule = f"{what} not capped: a cell with an infinite value is not analysed"
        rep.para(
            f"Total-order Sobol' indices S_T of {label} [{'log10 ' if log10 else ''}{unit}] in "
            f"each of the {n_cells} cells of a coarse grid ({m.size} planet masses from "
            f"{fmt(m[0])} to {fmt(m[-1])} Earth masses x {p.size} pressures from {fmt(p[0])} "
            f"to {fmt(p[-1])} bar), from one Saltelli design of {rows} rows (base N = "
            f"{design.n_base}) solved in every cell; confidence half-widths at "
            f"{100 * opts['conf_level']:g}% from {opts['num_resamples']} bootstrap resamples. "
            + (f"Non-finite rule: where no vehicle exists the {what} is inf; the "
               f"{rule.replace(' clipped', ' is clipped', 1)}, so such a sample counts as the "
               f"cap instead of reaching SALib. Applied to {n_inf} infinite and "
               f"{n_cap} finite values above the cap, of {raw.size} "
               f"({100 * (n_inf + n_cap) / max(1, raw.size):.2g}%). " if cap is not None else
               f"Non-finite rule: the {rule} ({n_inf} infinite values of {raw.size}). ")
            + (f"The cap lies below {n_cap} finite values (the largest is {fmt(largest)} "
               f"{unit}): those indices describe the capped output, not the {what}; a cap "
               "above the largest finite value replaces only the missing vehicles. "
               if n_cap else "")
            + (f"The most clipped cell is {fmt(worst['planet_mass'])} Earth masses, "
               f"{fmt(worst['surface_pressure'])} bar ({100 * worst['clipped_share']:.3g}% of "
               "its samples; per-cell shares in the CSV `clipped_share`), where the indices "
               "describe the capped output. " if worst is not None
               and worst["clipped_share"] > 0 else "")
            + "A cell whose output is the same in every sample has undefined indices (blank, "
            f"'none' dominant): {n_const} cell(s). An index outside [-CI, 1 + CI] (CI its "
            "confidence half-width) cannot be reconciled with its definition and is flagged "
            f"(`out_of_range` in the CSVs, '!' in the table): {n_flag} index(es) in "
            f"{n_flag_cells} cell(s)."
            + (f" {n_bad} cell(s) could not be analysed (reason in the CSV `status`)." if n_bad
               else "")
        )
        wide = dom.assign(cell=[
            (f"{d.replace('_', ' ')} ({v:.2f})" if np.isfinite(v) else "undefined")
            + (" !" if bad else "")
            for d, v, bad in zip(dom["dominant"], dom["dominant_index"], dom["out_of_range"],
                                 strict=True)])
        grid = wide.pivot(index="surface_pressure", columns="planet_mass", values="cell")
        grid = grid.sort_index(ascending=False)
        shown = grid.reset_index().rename(columns={"surface_pressure": "pressure [bar]"})
        shown.columns = [c if isinstance(c, str) else f"{fmt(c)} M_E" for c in shown.columns]
        rep.table("sensitivity_map", smap, f"S1 and ST of {label} per cell and parameter.",
                  shown=False)
        rep.table("sensitivity_dominant", dom, "Dominant parameter per cell (largest ST; the "
                  "runner-up index shows near ties; the CSV adds the share of clipped "
                  "samples).", shown=shown if m.size <= 14 else False)
        rep.figure("sensitivity_map_ST", plot_sensitivity_maps, (smap,),
                   f"Total-order index S_T of {label} per grid cell, one panel per parameter.",
                   output_label=label)
        rep.figure("sensitivity_dominant", plot_dominant_map, (dom,),
                   f"Parameter with the largest S_T of {label} in each cell (value printed).",
                   output_label=label)
        by_model = sensitivity_by_model(state, ctx.info, ctx.manifest, opts, by_rng,
                                        ctx.parallel)
        left = [] if by_model is None else by_model.attrs.get("left_out") or []
        if by_model is not None and (len(by_model) or left):
            rep.para("The model's form is uncertain in this study, and each uncertain choice is "
                     "a factor of the design above. Conditional on each of its values, the "
                     "blocks of the design whose A and B rows both drew it form a Saltelli "
                     "design of the model under that choice: `sensitivity_map_by_model` gives "
                     "each cell's dominant parameter under each choice from those blocks alone "
                     "(`n_base` of them; the choice itself is then not a factor)."
                     + (" Left out (no indices): " + "; ".join(left) + "." if left else ""))
        if by_model is not None and len(by_model):
            rep.table("sensitivity_map_by_model", by_model, "Dominant parameter per cell "
                      f"(largest ST of {label}) under each value of each uncertain model "
                      "choice, with the runner-up index and the conditional design's base "
                      "size.", shown=False)
            first = by_model["choice"].iloc[0]
            rep.figure("sensitivity_map_by_model", plot_dominant_by_model, (by_model,),
                       f"Parameter with the largest S_T of {label} in each cell under each "
                       f"value of the model choice `{first}` (value printed; the CSV has "
                       "every choice).", output_label=label)
            ctx.summary["sensitivity_map_by_model"] = by_model
        counts = dom["dominant"].value_counts()
        ctx.summary["sensitivity_map"] = {"dominant": dom, "counts": counts, "label": label,
                                          "rule": rule, "n_clipped": n_inf + n_cap,
                                          "n": raw.size, "n_cells": n_cells,
                                          "n_cap_finite": n_cap, "cap": cap_txt, "unit": unit,
                                          "what": what, "largest": largest,
                                          "n_flagged": n_flag, "n_flagged_cells": n_flag_cells}
        ctx.summary.setdefault("rules", []).append(
            f"sensitivity map: {rule} ({n_inf + n_cap} of {raw.size} values)")


def sensitivity_by_model_rng(rng, state) -> np.random.Generator:
    """The generator the map per choice (:func:`sensitivity_by_model`) of a report's
    sensitivity-map section receives: a copy of the section's generator ``rng`` past the draws
    of the pooled map (:func:`_indices` of ``state`` spawns one child per cell). ``rng`` itself
    is left as it is."""
    gen = copy.deepcopy(np.random.default_rng(rng))
    gen.spawn(len(state["planet_mass"]) * len(state["surface_pressure"]))
    return gen


def _indices(state, info, manifest, opts, rng, parallel):
    """The table of :func:`sensitivity_map` of a merged state as the study's report computes
    it (the output capped and in log10 as the run says, ``out_of_range`` flagged), with the
    raw outputs (design rows x masses x pressures), the sorted masses [Earth masses] and
    pressures [bar] and the Saltelli design."""
    column, log10, cap = _settings(info, manifest)
    design, _ = design_of(manifest, "sensitivity_map")
    what, _ = OUTPUT_LABELS.get(column, (column.replace("_", " "), "-"))
    label = f"log10 {what}" if log10 else what
    m = np.asarray(state["planet_mass"], dtype=float)
    p = np.asarray(state["surface_pressure"], dtype=float)
    om, op = np.argsort(m), np.argsort(p)
    raw = state["values"].reshape(-1, m.size, p.size)[:, om][:, :, op]
    raw = as_float(column, raw)  # no vehicle: an infinite engine count like the demand
    m, p = m[om], p[op]
    y = _analysed(raw, cap, log10)
    design.check(y.shape[0], "sensitivity_map run: stored outputs per cell")
    smap = sensitivity_map(
        analysis_problem(design), y, m, p, n_base=design.n_base,
        num_resamples=opts["num_resamples"], conf_level=opts["conf_level"], rng=rng,
        output_name=label.replace(" ", "_"), on_error="nan", parallel=parallel,
    )
    smap["out_of_range"] = (out_of_range(smap["S1"], smap["S1_conf"])
                            | out_of_range(smap["ST"], smap["ST_conf"]))
    return smap, raw, m, p, design


def summary_lines(summary: dict) -> list[str]:
    """The summary sentence on which assumption decides where."""

    sm = summary.get("sensitivity_map")
    if sm is None:
        return []
    counts = sm["counts"]
    dom = sm["dominant"]
    parts = []
    all_p = dom["surface_pressure"].nunique()
    for name, k in counts.items():
        cells_ = dom[dom["dominant"] == name]
        m0, m1 = cells_["planet_mass"].min(), cells_["planet_mass"].max()
        where = (f"{sig(m0)} Earth masses" if m0 == m1 else
                 f"{sig(m0)}-{sig(m1)} Earth masses")
        if cells_["surface_pressure"].nunique() < all_p:
            p0, p1 = cells_["surface_pressure"].min(), cells_["surface_pressure"].max()
            where += f", {fmt(p0)} bar" if p0 == p1 else f", {fmt(p0)}-{fmt(p1)} bar"
        parts.append(f"{name} in {k} of {sm['n_cells']} cells ({where})"
                     if name != "none" else f"undefined in {k} cells")
    lines = [f"Which assumption decides where (largest S_T of {sm['label']}): "
             + "; ".join(parts) + "."]
    if sm.get("n_flagged"):
        bad = dom[dom["out_of_range"]]
        where = ", ".join(f"{fmt(a)} Earth masses at {fmt(b)} bar" for a, b in
                          zip(bad["planet_mass"].head(4), bad["surface_pressure"].head(4),
                              strict=True))
        more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
        lines.append(
            f"Sensitivity map: {sm['n_flagged']} index(es) in {sm['n_flagged_cells']} of "
            f"{sm['n_cells']} cells lie outside [-CI, 1 + CI] ({where}{more}; flagged "
            "`out_of_range`): those estimates are not trustworthy (more samples, or a cap "
            "that does not dominate the output).")
    if sm.get("n_cap_finite"):
        lines.append(
            f"Sensitivity map: the cap of {sm['cap']} {sm['unit']} clips "
            f"{sm['n_cap_finite']} finite values of the {sm['what']} (of {sm['n']}; the "
            f"largest is {fmt(sm['largest'])} {sm['unit']}), so where they occur the indices "
            "describe the cap, not the output; set [sensitivity_map.output] cap above the "
            "largest finite value.")
    return lines


def map_outputs(
    points: pd.DataFrame, *, column: str = "engine_demand", log10: bool = True,
    cap: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lay out a Saltelli run on a grid as (design row) x (mass) x (pressure) outputs.

    Parameters
    ----------
    points : pandas.DataFrame
        Points table of a Saltelli design evaluated on a grid: ``sample`` (design row),
        ``planet_mass`` [Earth masses], ``surface_pressure`` [bar] and ``column``.
    column : str
        Output column (default the continuous engine demand [-]).
    log10 : bool
        Take log10 of the column.
    cap : float, optional
        Clip the column at ``min(value, cap)`` before the log [unit of the column]: the
        explicit rule for ``+inf`` (e.g. the engine demand where no vehicle exists). NaN stays
        NaN.

    Returns
    -------
    Y : numpy.ndarray, shape (rows, m, p)
    planet_mass : numpy.ndarray, shape (m,) [Earth masses]
    surface_pressure : numpy.ndarray, shape (p,) [bar]

    Raises
    ------
    SfuqError
        If some (sample, cell) is missing or repeated.
    """
    require_columns(points, ["sample", _MASS, _PRESSURE, column], "points table")
    masses = np.sort(points[_MASS].unique())
    pressures = np.sort(points[_PRESSURE].unique())
    samples = np.sort(points["sample"].unique())
    if len(points) != samples.size * masses.size * pressures.size or points.duplicated(
        ["sample", _MASS, _PRESSURE]
    ).any():
        raise SfuqError(
            f"points table: {len(points)} rows do not form a full grid of {samples.size} "
            f"samples x {masses.size} masses x {pressures.size} pressures"
        )
    df = points.sort_values(["sample", _MASS, _PRESSURE])
    y = df[column].to_numpy(dtype=float).reshape(samples.size, masses.size, pressures.size)
    if cap is not None:
        y = np.where(y > cap, float(cap), y)
    if log10:
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.log10(y)
    return y, masses.astype(float), pressures.astype(float)


def sensitivity_map(
    problem: dict,
    Y,
    planet_mass,
    surface_pressure,
    *,
    n_base: int,
    second_order: bool = False,
    num_resamples: int = 100,
    conf_level: float = 0.95,
    rng=None,
    output_name: str = "log10_engine_demand",
    nonfinite: str = "error",
    on_error: str = "raise",
    parallel=None,
) -> pd.DataFrame:
    """Sobol' indices of an output in every cell of a (planet mass x pressure) grid.

    Parameters
    ----------
    problem : dict
        SALib-style problem (names, num_vars, optional groups).
    Y : array_like, shape (rows, m, p)
        Outputs of one Saltelli design evaluated in every cell (rows in design order), e.g.
        log10 engine demand [log10 F-1 equivalents] from :func:`map_outputs`.
    planet_mass : array_like, shape (m,)
        Grid masses [Earth masses].
    surface_pressure : array_like, shape (p,)
        Grid pressures [bar].
    n_base : int
        The design's base size N (its record; the rows of ``Y`` must be N x step).
    second_order : bool
        Whether the design has second-order rows (their S2 is not mapped).
    num_resamples, conf_level, nonfinite
        As in :func:`sfuq.stats.sobol.sobol_indices`; the non-finite rule applies per cell.
    rng : None, int, SeedSequence or Generator
        One child generator per cell (SPEC 7).
    output_name : str
        Name used in messages (suffixed with the cell).
    on_error : {"raise", "nan"}
        What a cell that cannot be analysed (e.g. non-finite outputs under ``nonfinite``) does:
        raise, or get NaN indices with the reason in ``status``.
    parallel : callable, optional
        ``parallel(fn, tasks) -> list`` in task order (e.g. on worker processes); cells are
        independent tasks with their own generators, so the result does not depend on it.

    Returns
    -------
    pandas.DataFrame
        One row per cell and parameter: ``planet_mass``, ``surface_pressure``, ``parameter``,
        ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` and ``status`` ("analysed", "constant" or the
        reason the cell was not analysed). A constant cell has NaN indices (undefined).
    """

    y = np.asarray(Y, dtype=float)
    m = np.asarray(planet_mass, dtype=float).ravel()
    p = np.asarray(surface_pressure, dtype=float).ravel()
    if y.ndim == 2:
        y = y.reshape(y.shape[0], m.size, p.size)
    if y.shape[1:] != (m.size, p.size):
        raise SfuqError(
            f"{output_name}: outputs of shape {y.shape} do not match the grid "
            f"({m.size} masses x {p.size} pressures)"
        )
    if on_error not in ("raise", "nan"):
        raise SfuqError(f"on_error must be 'raise' or 'nan', got {on_error!r}")

    factors = group_names(list(problem["names"]), problem.get("groups") or None)
    children = np.random.default_rng(rng).spawn(m.size * p.size)
    tasks = [dict(problem=problem, Y=y[:, i, j], n_base=n_base, second_order=second_order,
                  num_resamples=num_resamples, conf_level=conf_level,
                  rng=children[i * p.size + j], nonfinite=nonfinite,
                  output_name=f"{output_name} at {mass:g} Earth masses, {pressure:g} bar")
             for i, mass in enumerate(m) for j, pressure in enumerate(p)]
    done = parallel(_cell_task, tasks) if parallel is not None else [_cell_task(t)
                                                                      for t in tasks]
    parts = []
    for (i, mass), (j, pressure) in ((a, b) for a in enumerate(m) for b in enumerate(p)):
        r = done[i * p.size + j]
        if isinstance(r, SfuqError):
            if on_error == "raise":
                raise r
            t = pd.DataFrame({"parameter": factors, "S1": np.nan, "S1_conf": np.nan,
                              "ST": np.nan, "ST_conf": np.nan, "status": str(r)})
        else:
            t = r.indices[["parameter", "S1", "S1_conf", "ST", "ST_conf"]].copy()
            t["status"] = "constant" if r.constant else "analysed"
        t.insert(0, _PRESSURE, pressure)
        t.insert(0, _MASS, mass)
        parts.append(t)
    return pd.concat(parts, ignore_index=True)


def _analysed(raw: np.ndarray, cap: float | None, log10: bool) -> np.ndarray:
    """The output the indices are of: ``raw`` capped at ``cap`` and, with ``log10``, its
    log10."""
    y = raw if cap is None else np.where(raw > cap, cap, raw)
    if log10:
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.log10(y)
    return y


def sensitivity_by_model(state, info, manifest, opts, rng, parallel=None
                         ) -> pd.DataFrame | None:
    """The dominant parameter of each cell conditional on each value of each uncertain model
    choice: :func:`sensitivity_map` of the design's blocks whose A and B rows both drew that
    value (:func:`sfuq.stats.sobol.conditional_design`, the choice's column no longer a
    factor), then :func:`dominant_parameter`.

    Returns
    -------
    pandas.DataFrame or None
        ``choice``, ``model_code``, ``model_value``, the columns of
        :func:`dominant_parameter` (planet mass [Earth masses], pressure [bar], dominant,
        its index and the runner-up's [-]), ``out_of_range`` (an index of the cell outside
        [-CI, 1 + CI]) and ``n_base``; None when the state holds no codes.
        ``attrs["left_out"]`` names the choices' values with fewer than
        :data:`MIN_CONDITIONAL_BASE` base samples, with their base size N'. ``rng`` gives one
        child per (choice, value), spawned in that order for all of them (then one per cell
        inside :func:`sensitivity_map`), so a value's seeds do not depend on which others
        are left out; a cell whose indices fail has NaN indices.
    """
    keys = [(k, c) for k, c in ((info or {}).get("model") or {}).items()
            if isinstance(c, dict) and f"model.{c.get('column')}" in state]
    if not keys:
        return None
    column, log10, cap = _settings(info, manifest)
    design, _ = design_of(manifest, "sensitivity_map")
    what, _ = OUTPUT_LABELS.get(column, (column.replace("_", " "), "-"))
    label = f"log10 {what}" if log10 else what
    m = np.asarray(state["planet_mass"], dtype=float)
    p = np.asarray(state["surface_pressure"], dtype=float)
    om, op = np.argsort(m), np.argsort(p)
    raw = as_float(column, state["values"].reshape(-1, m.size, p.size)[:, om][:, :, op])
    y = _analysed(raw, cap, log10)
    m, p = m[om], p[op]
    problem = analysis_problem(design)
    n_parts = sum(len(c["choices"]) for _, c in keys)
    gens = iter(np.random.default_rng(rng).spawn(n_parts))
    todo, left_out = [], []
    for key, c in keys:
        for code, value in enumerate(c["choices"]):
            rows, sub, n = conditional_design(
                state[f"model.{c['column']}"], code, problem=problem, n_base=design.n_base,
                second_order=design.second_order, factor=c["column"])
            child = next(gens)
            if n >= MIN_CONDITIONAL_BASE:
                todo.append((key, code, value, rows, sub, n, child))
            else:
                left_out.append(f"{key} = {value} (N' = {n} base samples, fewer than "
                                f"{MIN_CONDITIONAL_BASE})")
    out = []
    for key, code, value, rows, sub, n, child in todo:
        smap = sensitivity_map(
            sub, y[rows], m, p, n_base=n, num_resamples=opts["num_resamples"],
            conf_level=opts["conf_level"], rng=child,
            output_name=f"{label.replace(' ', '_')} ({key} = {value})", on_error="nan",
            parallel=parallel)
        smap["out_of_range"] = (out_of_range(smap["S1"], smap["S1_conf"])
                                | out_of_range(smap["ST"], smap["ST_conf"]))
        dom = dominant_parameter(smap)
        flagged = smap.groupby([_MASS, _PRESSURE], sort=False)["out_of_range"].any(
            ).rename("out_of_range").reset_index()
        dom = dom.merge(flagged, on=[_MASS, _PRESSURE], how="left")
        dom["n_base"] = n
        out.append(with_choice(dom, key, code, value))
    by = pd.concat(out, ignore_index=True) if out else pd.DataFrame()
    by.attrs["left_out"] = left_out
    return by


def _cell_task(kw):
    """Sobol' indices of one cell (picklable for worker processes)."""

    try:
        return sobol_indices(**kw)
    except SfuqError as exc:
        return exc


def dominant_parameter(smap: pd.DataFrame, *, index: str = "ST") -> pd.DataFrame:
    """The parameter with the largest index in each cell.

    Parameters
    ----------
    smap : pandas.DataFrame
        From :func:`sensitivity_map`.
    index : {"ST", "S1"}
        Which index decides.

    Returns
    -------
    pandas.DataFrame
        One row per cell: ``planet_mass``, ``surface_pressure``, ``dominant`` (parameter name,
        "none" for a constant cell), ``dominant_index`` [-] and ``runner_up_index`` [-] (so a
        near tie is visible).
    """
    require_columns(smap, [_MASS, _PRESSURE, "parameter", index], "sensitivity map")
    rows = []
    for (mass, pressure), g in smap.groupby([_MASS, _PRESSURE], sort=True):
        v = g[index].to_numpy(dtype=float)
        if not np.isfinite(v).any():
            rows.append({_MASS: mass, _PRESSURE: pressure, "dominant": "none",
                         "dominant_index": np.nan, "runner_up_index": np.nan})
            continue
        order = np.argsort(np.where(np.isfinite(v), -v, np.inf), kind="stable")
        rows.append({
            _MASS: mass, _PRESSURE: pressure,
            "dominant": g["parameter"].iloc[order[0]],
            "dominant_index": v[order[0]],
            "runner_up_index": v[order[1]] if v.size > 1 else np.nan,
        })
    return pd.DataFrame(rows)


def plot_sensitivity_maps(smap: pd.DataFrame, *, index: str = "ST", ncols: int = 4,
                          output_label: str = "log10 engine demand") -> Figure:
    """One small map per parameter of its Sobol' index over the grid.

    Parameters
    ----------
    smap : pandas.DataFrame
        From :func:`sensitivity_map`.
    index : {"ST", "S1"}
        Index to show.
    ncols : int
        Panels per row.
    output_label : str
        Name of the analysed output for the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    names = list(dict.fromkeys(smap["parameter"]))
    ncols = max(1, min(ncols, len(names)))
    nrows = -(-len(names) // ncols)
    # a fixed layout (the panels are alike): constrained layout would double the drawing time
    width = 3.3 * ncols + 1.0
    fig = Figure(figsize=(width, 2.8 * nrows + 0.6))
    margins(fig, left=0.8, right=1.1, bottom=0.6, top=0.55, wspace=0.12, hspace=0.3)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True))
    mesh = None
    for ax, name in zip(axes.ravel(), names, strict=False):
        m, p, z = to_grid(smap[smap["parameter"] == name], index)
        mlog, plog = log_spaced(m), log_spaced(p)
        mesh = ax.pcolormesh(cell_edges(m, mlog), cell_edges(p, plog), z, cmap="viridis", vmin=0,
                             vmax=1, shading="flat")
        grid_axes_labels(ax, mlog, plog)
        ax.set_title(name.replace("_", " "), fontsize="medium")
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    for ax in axes[:, 1:].ravel():
        ax.set_ylabel("")
    for ax in axes[:-1, :].ravel():
        ax.set_xlabel("")
    if mesh is not None:
        cax = fig.add_axes((1.0 - 0.95 / width, 0.15, 0.15 / width, 0.7))
        fig.colorbar(mesh, cax=cax, label=f"Sobol' index {index} [-]")
    fig.suptitle(f"{index} of {output_label} per grid cell")
    return fig


def plot_dominant_map(dom: pd.DataFrame, *, index: str = "ST",
                      output_label: str = "log10 engine demand") -> Figure:
    """Categorical map of the dominant parameter in each cell.

    Parameters
    ----------
    dom : pandas.DataFrame
        From :func:`dominant_parameter`.
    index : str
        Name of the index that decided (for the title).
    output_label : str
        Name of the analysed output.

    Returns
    -------
    matplotlib.figure.Figure
        Each cell is annotated with the dominant index value.
    """
    from matplotlib.figure import Figure

    names, cmap, norm, colours = _dominant_colours(dom["dominant"])
    fig = Figure(figsize=(8, 5))
    margins(fig, left=0.8, right=2.3, bottom=0.6, top=0.4)  # the legend beside the axes
    ax = fig.subplots()
    _dominant_panel(ax, dom, names, cmap, norm)
    _dominant_legend(ax, names, colours)
    ax.set_title(f"Parameter with the largest {index} for {output_label} (value in cell)")
    return fig


def plot_dominant_by_model(by_model: pd.DataFrame, *, index: str = "ST",
                           output_label: str = "log10 engine demand") -> Figure:
    """The map of :func:`plot_dominant_map` under each value of the first uncertain model
    choice of ``by_model``, one panel per value, the colours shared by the panels.

    Parameters
    ----------
    by_model : pandas.DataFrame
        From :func:`sensitivity_by_model` (planet mass [Earth masses], pressure [bar]).
    index : str
        Name of the index that decided (for the title).
    output_label : str
        Name of the analysed output.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per value (titled with the choice, the value and the conditional design's
        base size); each cell annotated with the dominant index value.
    """
    from matplotlib.figure import Figure

    choice = by_model["choice"].iloc[0]
    t = by_model[by_model["choice"] == choice]
    names, cmap, norm, colours = _dominant_colours(t["dominant"])
    panels = list(t.groupby("model_code", sort=True))
    n = len(panels)
    width = 5.2 * n + 2.3
    fig = Figure(figsize=(width, 4.6))
    margins(fig, left=1.0, right=2.3, bottom=0.6, top=0.7, wspace=0.12)
    axes = np.atleast_1d(fig.subplots(1, n, squeeze=False, sharex=True, sharey=True)).ravel()
    for ax, (_, g) in zip(axes, panels, strict=True):
        _dominant_panel(ax, g, names, cmap, norm)
        ax.set_title(f"{choice} = {g['model_value'].iloc[0]} (N = {int(g['n_base'].iloc[0])})",
                     fontsize="medium")
    for ax in axes[1:]:
        ax.set_ylabel("")
    _dominant_legend(axes[-1], names, colours)
    fig.suptitle(f"Parameter with the largest {index} for {output_label} under each "
                 f"{choice.replace('_', ' ')} (value in cell)")
    return fig


def _dominant_colours(dominant: pd.Series):
    """The sorted parameter names of ``dominant``, a categorical colour map and norm over
    them, and their colours."""
    import seaborn as sns
    from matplotlib.colors import BoundaryNorm, ListedColormap

    names = sorted(dominant.unique())
    colours = sns.color_palette("tab10", len(names))
    norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
    return names, ListedColormap(colours), norm, colours


def _dominant_panel(ax, dom: pd.DataFrame, names, cmap, norm) -> None:
    """Draw the cells of ``dom`` (from :func:`dominant_parameter`) coloured by their dominant
    parameter on ``ax``, each annotated with the dominant index value."""
    code = {n: k for k, n in enumerate(names)}
    t = dom.assign(_code=dom["dominant"].map(code).astype(float))
    m, p, z = to_grid(t, "_code")
    _, _, val = to_grid(t, "dominant_index")
    mlog, plog = log_spaced(m), log_spaced(p)
    ax.pcolormesh(cell_edges(m, mlog), cell_edges(p, plog), z, cmap=cmap, norm=norm, shading="flat")
    if m.size * p.size <= 400:
        for j, pj in enumerate(p):
            for i, mi in enumerate(m):
                if np.isfinite(val[j, i]):
                    ax.text(mi, pj, f"{val[j, i]:.2f}", ha="center", va="center",
                            fontsize="x-small", color="w")
    grid_axes_labels(ax, mlog, plog)


def _dominant_legend(ax, names, colours) -> None:
    """The legend of the dominant parameters, beside ``ax``."""
    handles = [ax.fill_between([], [], color=c, label=n.replace("_", " "))
               for n, c in zip(names, colours, strict=True)]
    ax.legend(handles=handles, title="dominant parameter", loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize="small")


# ------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def compare_sensitivity_map(ctx) -> bool:
    """The comparison of the sensitivity maps (:meth:`SensitivityMap.compare`): per grid cell
    the studies share, the dominant parameter and its S_T in each study (the table
    ``sensitivity_dominant`` of its own report) and the difference of that S_T to the
    baseline; the CSV ``sensitivity_map_st_comparison`` has every parameter's S_T."""
    rep, opts = ctx.rep, ctx.opts
    rep.heading("Sensitivity maps")
    have = ctx.comparable("sensitivity_map", "sensitivity_map", "the sensitivity maps",
                          "sensitivity maps")
    if have is None:
        return False
    gens = iter(ctx.rng.spawn(len(have)))
    smaps = {s.label: _indices(s.states["sensitivity_map"], s.info("sensitivity_map"),
                               s.manifest, opts, next(gens), ctx.parallel)[0] for s in have}
    labels = {s.label: _settings(s.info("sensitivity_map"), s.manifest)[:2] for s in have}
    cell = [_MASS, _PRESSURE]
    t = side_by_side(ctx, {k: dominant_parameter(v) for k, v in smaps.items()}, cell,
                     ["dominant", "dominant_index", "runner_up_index"], ["dominant_index"],
                     "sensitivity-map cell(s)")
    if t.empty:
        rep.para("The studies share no sensitivity-map cell.")
        return False
    st = side_by_side(ctx, smaps, [*cell, "parameter"], ["ST", "ST_conf"], ["ST"],
                      "sensitivity-map (cell, parameter) row(s)")
    base = have[0].label
    outs = sorted({f"{'log10 ' if lg else ''}{OUTPUT_LABELS.get(c, (c,))[0]}"
                   for c, lg in labels.values()})
    rep.para(
        f"The parameter with the largest total-order index S_T [-] of {' / '.join(outs)} in "
        "every grid cell (planet mass [Earth masses], surface pressure [bar]) the studies "
        "share, with that S_T and the runner-up's, as in each study's own report (table "
        f"`sensitivity_dominant`), and the difference of the dominant S_T to {base} (of "
        "another parameter where the dominant one changes). The "
        "indices are recomputed from each study's merged reductions with the cap and log10 "
        "of its own run."
        + ("" if len(outs) == 1 else " The studies map different outputs."))
    shown = t[cell].rename(columns={_MASS: "planet mass [M_E]", _PRESSURE: "pressure [bar]"})
    for s in have:
        k = s.label
        shown[k] = [f"{d.replace('_', ' ')} ({v:.2f})" if np.isfinite(v) else "undefined"
                    for d, v in zip(t[f"{k} dominant"], t[f"{k} dominant_index"], strict=True)]
    rep.table("sensitivity_dominant_comparison", t, "Dominant parameter per cell side by side.",
              shown=shown if len(t) <= 60 else False)
    rep.table("sensitivity_map_st_comparison", st, "S_T per cell and parameter side by side.",
              shown=False)
    for s in have[1:]:
        same = int((t[f"{s.label} dominant"] == t[f"{base} dominant"]).sum())
        ctx.summary.append(f"Sensitivity map: the dominant parameter of {s.label} is that of "
                           f"{base} in {same} of {len(t)} shared cell(s).")
    compare_by_model(
        ctx, {s.label: study_sensitivity_by_model(s, opts, ctx.parallel) for s in have},
        name="sensitivity_map_by_model_comparison",
        what="the dominant parameters of the sensitivity maps", keys=cell,
        values=["n_base", "dominant", "dominant_index", "runner_up_index"],
        differences=["dominant_index"], also=["dominant"],
        intro="Per grid cell (planet mass [Earth masses], surface pressure [bar]): the "
              "parameter with the largest S_T [-] under the choice (from the design's blocks "
              "whose A and B rows drew it, `n_base` of them), that S_T and the runner-up's. "
              "The pooled comparison gives no interval for a difference of indices, nor does "
              "this one.")
    return True


def study_sensitivity_by_model(study, opts: dict, parallel=None) -> pd.DataFrame | None:
    """The table ``sensitivity_map_by_model`` of a study's own report
    (:func:`sensitivity_by_model` with the generator its report gives it,
    :func:`sensitivity_by_model_rng`); None without a split. ``opts``: ``num_resamples``
    and ``conf_level``."""
    state = study.states["sensitivity_map"]
    gen = sensitivity_by_model_rng(study.report_rng(SensitivityMap), state)
    by = sensitivity_by_model(state, study.info("sensitivity_map"), study.manifest, opts, gen,
                              parallel)
    return by if by is not None and len(by) else None


register(SensitivityMap())
