"""Technology frontiers (run ``frontier``, table ``ceilings``): reduction, merge, section.

The frontier run is small by design (a grid of a few hundred points, times at most a few dozen
draws of the other parameters), so the reduction keeps every ceiling with its sample index,
pressure and binding constraint, and the merge places them in sample order: every number of the
section is exact.

Per frontier (:mod:`sfuq.runs.frontier` gives the layout of the rows) and pressure the section gives

* ``tables/frontier.csv``: one row per frontier, grid point and pressure: the frontier's name,
  the value of every parameter that some frontier sets (a parameter off a frontier's grid holds
  the value it was held at; empty where it was drawn from the priors), ``surface_pressure``
  [bar], ``ceiling`` [Earth masses] - with ``others = "priors"`` the median over the draws, with
  ``ceiling_q05`` and ``ceiling_q95`` (type-7 quantiles, censored ceilings kept on top) - the
  ``ceiling_binding`` constraint (the most frequent one over the draws, with its share) and ``n``;
* ``tables/frontier_tradeoff.csv``: the contours as a table - per level and x grid value, what
  y must be on that grid line;
* ``tables/frontier_requirements.csv``: per level, what each grid parameter must be, the other
  held at its nominal value: the value where the (median) ceiling crosses the level along that
  line, linearly interpolated between grid points (in log for a log axis), "at least" or "at
  most" as the ceiling rises above the level on the larger or the smaller side;
* a figure per frontier: the ceiling over (x, y) with its contours labelled at the frontier's
  levels, the paper's nominal point, and the box of the priors' 5% and 95% points.

With an uncertain model choice (the run's record ``model``), ``frontier_by_model.csv``,
``frontier_requirements_by_model.csv`` and ``frontier_tradeoff_by_model.csv`` hold the same
tables under each value of each choice (:func:`frontier_by_model`: the draws of that choice of
an ``others = "priors"`` frontier, the form of that choice of a nominal one, which solves every
grid point under each form, :func:`sfuq.runs.frontier.nominal_forms`; its pooled table is the
first form), with a figure per frontier and choice.

A censored ceiling (feasible up to the search bound) is +inf in the table; figures and crossings
use the bound instead, which lies above every level below it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..figstyle import log_axis, margins
from ..params import PARAMETERS
from ..stats.intervals import censored_quantile, check_values
from .base import (
    Analysis,
    ReportContext,
    binding_codes,
    chunk_is_empty,
    grid_index,
    nonempty_parts,
)
from .common import (
    ceiling_search,
    compare_by_model,
    fmt,
    nearest_1_bar,
    run_pressures,
    side_by_side,
    sig,
    with_choice,
)
from .registry import register
from .spread import MODEL_CODE_COLUMNS, model_columns

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["Frontier", "frontier_by_model", "frontier_tables", "requirement", "plot_frontier",
           "summary_lines"]

_PROBS = (0.05, 0.5, 0.95)


class Frontier(Analysis):
    """The ceiling over each frontier's grid, its contours and what the targets require."""

    name = "frontier"
    run = "frontier"
    order = 70
    summary_order = 70
    seed_index = 6
    cost_rank = 8
    tables = ("ceilings",)
    version = 1
    columns = {"ceilings": ("sample", "surface_pressure", "ceiling", "ceiling_binding",
                            *MODEL_CODE_COLUMNS)}

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def compare(self, ctx) -> bool:
        """See :func:`compare_frontier`."""
        return compare_frontier(ctx)

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}

        c = columns["ceilings"]
        pressures = run_pressures(c, info)
        out = {
            "pressures": pressures,
            "sample": np.asarray(c["sample"], dtype=np.int64),
            "pressure": grid_index(c["surface_pressure"], pressures,
                                   "frontier ceilings surface_pressure").astype(np.int32),
            "ceiling": check_values(c["ceiling"], "frontier ceiling"),
            "binding": binding_codes(c["ceiling_binding"]),
        }
        for col in model_columns(info):  # each row's model choice, for the split by choice
            if col in c:
                out[f"model.{col}"] = np.asarray(c[col]).astype(np.int8)
        return out

    def merge(self, parts, info):
        parts = nonempty_parts(parts)
        keys = ("sample", "pressure", "ceiling", "binding")
        got: dict[str, list] = {k: [] for k in keys}
        codes: dict[str, list] = {}
        pressures = None
        n_parts = 0
        for p in parts:
            if pressures is None:
                pressures = np.asarray(p["pressures"], dtype=float)
            elif not np.array_equal(pressures, p["pressures"]):
                raise SfuqError("frontier reductions of different pressure grids cannot merge")
            for k in keys:
                got[k].append(np.asarray(p[k]))
            for k in p:
                if k.startswith("model."):
                    codes.setdefault(k, []).append(np.asarray(p[k]))
            n_parts += 1
        if pressures is None:
            raise SfuqError("frontier run: no chunk to merge")
        a = {k: np.concatenate(v) for k, v in got.items()}
        order = np.lexsort((a["pressure"], a["sample"]))
        rows = int(info.get("rows", a["sample"].max() + 1 if a["sample"].size else 0))
        k = pressures.size
        s, g = a["sample"][order], a["pressure"][order]
        if (s.size != rows * k or not np.array_equal(s, np.repeat(np.arange(rows), k))
                or not np.array_equal(g, np.tile(np.arange(k), rows))):
            raise SfuqError(f"frontier run: expected one ceiling per row and pressure ({rows} "
                            f"rows x {k} pressures), got {s.size} ceilings")
        state = {"pressures": pressures,
                 "ceiling": a["ceiling"][order].reshape(rows, k),
                 "binding": a["binding"][order].reshape(rows, k)}
        for key, v in codes.items():  # one code per row of the sample matrix
            if len(v) == n_parts:
                state[key] = np.concatenate(v)[order].reshape(rows, k)[:, 0]
        return state

    def section(self, rep, state, ctx: ReportContext) -> None:
        specs = ctx.info.get("frontiers")
        if not specs:
            raise SfuqError("frontier run: the manifest records no frontier layout")
        (_, hi), _, _ = ceiling_search(ctx.manifest)
        rep.heading("Technology frontiers (run `frontier`)")
        rep.para(
            "Each frontier finds the ceiling [Earth masses] on a grid of two parameters, the "
            "others held at the paper's nominal values or, with `others = priors`, drawn from "
            "the study's priors (the same draws at every grid point; the table gives the "
            "median and the 5% and 95% quantiles over them). Contours are labelled at the "
            "frontier's levels; the star is the paper's nominal point and the dashed box spans "
            "the 5% to 95% points of the priors of the two parameters (a line or nothing where "
            "the priors do not sample one). A censored ceiling (feasible up to the search "
            f"bound, {fmt(hi)} Earth masses) is inf in the table and drawn at the bound. "
            "Requirements: along the line through the nominal point, the value of one "
            "parameter (the other held at its nominal value) where the ceiling crosses the "
            "level, linearly interpolated between grid points."
        )
        table, reqs, tradeoff = frontier_tables(state, ctx.info)
        rep.table("frontier", table, "Ceiling per frontier, grid point and surface pressure "
                  "(parameters in their units, pressure [bar], ceiling [Earth masses]; a "
                  "parameter off a frontier's grid holds its value there, empty where drawn "
                  "from the priors).", shown=None if len(table) <= 60 else False)
        rep.table("frontier_requirements", reqs, "What each frontier parameter must be for "
                  "the ceiling to exceed each level [Earth masses], the other parameter held "
                  "at its nominal value (value in the parameter's unit).")
        rep.table("frontier_tradeoff", tradeoff, "The contours as a table: per frontier, "
                  "level [Earth masses] and x grid value, what y must be (at least / at most) "
                  "for the ceiling to exceed the level on that grid line.", shown=False)
        for spec in specs:
            sub = table[table["frontier"] == spec["name"]]
            others = ("the other parameters nominal" if spec["others"] == "nominal" else
                      f"median over {spec['samples_per_point']} draws of the other parameters "
                      "from the priors")
            rep.figure(f"frontier_{spec['name']}", plot_frontier, (sub, spec, float(hi)),
                       f"Ceiling over {spec['x']['parameter']} and {spec['y']['parameter']} "
                       f"({others}), contours at {', '.join(fmt(v) for v in spec['levels'])} "
                       "Earth masses; star: the paper's nominal point; dashed: the priors' "
                       "5%-95% box.")
        ctx.summary["frontier"] = {"requirements": reqs, "specs": specs}
        _by_model_section(rep, state, ctx, specs, float(hi))


def _by_model_section(rep, state, ctx: ReportContext, specs, hi: float) -> None:
    """The frontier tables per model choice (:func:`frontier_by_model`) and a figure per
    frontier and choice, when the run has an uncertain choice."""
    got = frontier_by_model(state, ctx.info)
    if got is None:
        return
    table, reqs, tradeoff = got
    nominal = any(s["others"] == "nominal" for s in specs)
    rep.para(
        "The model's form is uncertain in this study. "
        + ("A nominal frontier solves every grid point under each model form (every choice at "
           "its first value, then each other value of each choice); the tables above give its "
           "first form. " if nominal else "")
        + ("A frontier with `others = priors` draws the choices with the other parameters; "
           "the tables above mix them by their weights. "
           if any(s["others"] == "priors" for s in specs) else "")
        + "The tables `frontier_by_model`, `frontier_requirements_by_model` and "
          "`frontier_tradeoff_by_model` give each frontier under each choice (with `others = "
          "priors`: the median over the draws of that choice, `n` of them), and a figure per "
          "frontier and choice draws it.")
    rep.table("frontier_by_model", table, "Ceiling per model choice, frontier, grid point and "
              "surface pressure [bar] (parameters in their units, ceiling [Earth masses]).",
              shown=False)
    rep.table("frontier_requirements_by_model", reqs, "What each frontier parameter must be "
              "for the ceiling to exceed each level [Earth masses] under each model choice, "
              "the other parameter held at its nominal value.")
    rep.table("frontier_tradeoff_by_model", tradeoff, "The contours per model choice as a "
              "table: per frontier, level [Earth masses] and x grid value, what y must be.",
              shown=False)
    for spec in specs:
        sub = table[table["frontier"] == spec["name"]]
        for (key, value), g in sub.groupby(["choice", "model_value"], sort=False):
            rep.figure(f"frontier_{spec['name']}_{key}_{value}", plot_frontier,
                       (g.drop(columns=["choice", "model_code", "model_value"]),
                        {**spec, "name": f"{spec['name']}, {key} = {value}"}, hi),
                       f"Ceiling over {spec['x']['parameter']} and {spec['y']['parameter']} "
                       f"under {key} = {value} (contours, star and box as above).")
    ctx.summary["frontier_by_model"] = reqs


# ------------------------------------------------------------------------------------------
# Tables


def _unit(name: str) -> str:
    return PARAMETERS[name].unit


def _mode(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Most frequent code per row (the smallest on ties) and its share, ``codes`` of shape
    (m, k)."""
    from ..model import BINDING_NAMES

    nb = len(BINDING_NAMES)
    counts = np.stack([(codes == b).sum(axis=1) for b in range(nb)], axis=1)
    best = counts.argmax(axis=1)
    return best.astype(np.int8), counts[np.arange(codes.shape[0]), best] / codes.shape[1]


def _slots(spec: dict[str, Any], state: dict[str, Any], k: int,
           choice: tuple[str, int] | None) -> np.ndarray | None:
    """The rows of each grid point a frontier table reads, as indices in [0, k) (k rows per
    point): every draw of an ``others = priors`` frontier, the first form of a nominal one;
    with ``choice`` (code column, code) the draws or the form of that choice (a nominal
    form's other choices at their first value). None when no row has that choice."""
    if choice is None:
        return np.arange(k) if spec["others"] == "priors" else np.arange(1)
    col, code = choice
    if f"model.{col}" not in state:
        return None
    lo = int(spec["offset"])
    first = {k_: np.asarray(v)[lo:lo + k] for k_, v in state.items()
             if k_.startswith("model.")}  # the codes of the first grid point's rows
    keep = first[f"model.{col}"] == code
    if spec["others"] == "nominal":
        for k_, v in first.items():
            if k_ != f"model.{col}":
                keep &= v == 0
    sel = np.flatnonzero(keep)
    return sel if sel.size else None


def frontier_by_model(state: dict[str, Any], info: dict[str, Any]
                      ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame] | None:
    """:func:`frontier_tables` under each value of each uncertain model choice, one block per
    (choice, value) with ``choice``, ``model_code`` and ``model_value`` first: the draws of
    that choice of an ``others = priors`` frontier, the form of that choice of a nominal one;
    None when the run has no uncertain choice (or kept no codes)."""
    out: list[list[pd.DataFrame]] = [[], [], []]
    for key, rec in ((info or {}).get("model") or {}).items():
        if not isinstance(rec, dict) or f"model.{rec.get('column')}" not in state:
            continue
        for code, value in enumerate(rec["choices"]):
            got = frontier_tables(state, info, choice=(rec["column"], code))
            for i, t in enumerate(got):
                if len(t):
                    out[i].append(with_choice(t, key, code, value))
    if not out[0]:
        return None
    return tuple(pd.concat(o, ignore_index=True) if o else pd.DataFrame() for o in out)


def frontier_tables(state: dict[str, Any], info: dict[str, Any],
                    choice: tuple[str, int] | None = None
                    ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The frontier table and the requirements table (see the module docstring).

    Parameters
    ----------
    state : dict
        From :meth:`Frontier.merge`: ``pressures`` [bar], ``ceiling`` [Earth masses] and
        ``binding`` codes, one row per row of the sample matrix.
    info : dict
        The run's record (``frontiers``: the layout of :func:`sfuq.runs.frontier.layout`,
        ``names``: the columns of the sample matrix, ``ceiling_search``: the search range).
    choice : (str, int), optional
        A model choice's code column and code: the tables of its rows alone (:func:`_slots`;
        a frontier without them is left out).

    Returns
    -------
    (pandas.DataFrame, pandas.DataFrame, pandas.DataFrame)
        The frontier table, the requirements table and the trade-off table (per level and x
        grid value, what y must be on that grid line).
    """
    from ..model import BINDING_NAMES

    hi = ceiling_search({"runs": {"frontier": info}})[0][1]  # the bound the run recorded
    pressures = np.asarray(state["pressures"], dtype=float)
    names = [n for n in PARAMETERS if n in set(info.get("names") or ())]
    frames, reqs, curves = [], [], []
    any_priors = any(s["others"] == "priors" for s in info["frontiers"])
    for spec in info["frontiers"]:
        xn, yn = spec["x"]["parameter"], spec["y"]["parameter"]
        xv, yv = np.asarray(spec["x"]["values"]), np.asarray(spec["y"]["values"])
        lo, n_rows = int(spec["offset"]), int(spec["rows"])
        k = n_rows // (xv.size * yv.size)  # rows per grid point: draws, or model forms
        sel = _slots(spec, state, k, choice)
        if sel is None:
            continue
        pidx = grid_index(spec["pressures"], pressures, f"frontier {spec['name']} pressures")
        c = state["ceiling"][lo:lo + n_rows].reshape(xv.size * yv.size, k,
                                                     pressures.size)[:, sel]
        b = state["binding"][lo:lo + n_rows].reshape(xv.size * yv.size, k,
                                                     pressures.size)[:, sel]
        k = sel.size
        xx, yy = np.meshgrid(xv, yv, indexing="ij")
        held = _held(spec, names)
        for p, j in zip(spec["pressures"], pidx, strict=True):
            cj = c[:, :, j]
            q = np.array([censored_quantile(row, _PROBS) for row in cj])
            code, share = _mode(b[:, :, j])
            cols: dict[str, Any] = {"frontier": spec["name"]}
            for n in names:
                cols[n] = xx.ravel() if n == xn else yy.ravel() if n == yn else held[n]
            cols["surface_pressure"] = float(p)
            cols["ceiling"] = q[:, 1]
            if any_priors:
                priors = spec["others"] == "priors"
                cols["ceiling_q05"] = q[:, 0] if priors else np.nan
                cols["ceiling_q95"] = q[:, 2] if priors else np.nan
            cols["ceiling_binding"] = pd.Categorical.from_codes(code,
                                                                categories=list(BINDING_NAMES))
            cols["binding_share"] = share
            cols["n"] = k
            cols["others"] = spec["others"]
            frames.append(pd.DataFrame(cols))
            grid = q[:, 1].reshape(xv.size, yv.size)
            reqs += _requirements(spec, float(p), grid, hi)
            curves += _tradeoff(spec, float(p), grid, hi)
    table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    return table, pd.DataFrame(reqs), pd.DataFrame(curves)


def _held(spec: dict[str, Any], names: list[str]) -> dict[str, float]:
    """The value each parameter off the frontier's grid is held at (NaN: drawn)."""
    held = spec.get("held") or {}
    out = {}
    for n in names:
        v = held.get(n, PARAMETERS[n].nominal if spec["others"] == "nominal" else None)
        out[n] = np.nan if v is None else float(v)
    return out


def _line(values: np.ndarray, log: bool, grid: np.ndarray, at: float) -> np.ndarray | None:
    """``grid[:, j]`` interpolated to ``at`` along the second axis, whose values are ``values``
    (linearly, in log for a log axis); None when ``at`` lies outside them."""
    t = np.log(values) if log else values
    ta = math.log(at) if log else at
    if not t[0] <= ta <= t[-1]:
        return None
    return np.array([np.interp(ta, t, row) for row in grid])


def requirement(values, ceilings, level: float, nominal: float, log: bool = False
                ) -> tuple[str, float, int]:
    """What a parameter must be for the ceiling to exceed ``level`` along a line.

    Parameters
    ----------
    values : array_like
        The parameter's grid values, increasing [unit of the parameter].
    ceilings : array_like
        The ceiling at each value [Earth masses]; finite (a censored ceiling at the search
        bound).
    level : float
        Target planet mass [Earth masses].
    nominal : float
        The paper's value of the parameter: of several crossings the nearest one is given.
    log : bool
        Interpolate in log of the parameter (a log-spaced axis).

    Returns
    -------
    requirement : str
        ``at least`` / ``at most`` (the ceiling exceeds the level above / below the value),
        ``any value on the grid`` (it exceeds it everywhere) or ``not reached on the grid``.
    value : float
        The crossing [unit of the parameter]; NaN without one.
    crossings : int
        How many times the ceiling crosses the level along the line.
    """
    v = np.asarray(values, dtype=float)
    c = np.asarray(ceilings, dtype=float)
    reach = c > level
    if reach.all():
        return "any value on the grid", math.nan, 0
    if not reach.any():
        return "not reached on the grid", math.nan, 0
    ks = np.flatnonzero(reach[:-1] != reach[1:])
    t = np.log(v) if log else v
    frac = (level - c[ks]) / (c[ks + 1] - c[ks])
    tc = t[ks] + frac * (t[ks + 1] - t[ks])
    cross = np.exp(tc) if log else tc
    i = int(np.argmin(np.abs(cross - nominal)))
    return ("at least" if reach[ks[i] + 1] else "at most"), float(cross[i]), int(ks.size)


def _requirements(spec: dict[str, Any], pressure: float, grid: np.ndarray, hi: float
                  ) -> list[dict]:
    """Rows of the requirements table for one frontier and pressure; ``grid`` (nx, ny) of
    ceilings [Earth masses], inf above the search bound ``hi`` [Earth masses]."""
    g = np.where(np.isposinf(grid), hi, grid)
    rows = []
    axes = {"x": spec["x"], "y": spec["y"]}
    nom = spec["nominal"]
    for level in spec["levels"]:
        for move, hold in (("x", "y"), ("y", "x")):
            a, h = axes[move], axes[hold]
            vm, vh = np.asarray(a["values"]), np.asarray(h["values"])
            along = g if move == "x" else g.T  # rows: the moving parameter's values
            line = _line(vh, h["spacing"] == "log", along, nom[hold])
            row = {"frontier": spec["name"], "surface_pressure": pressure, "level": level,
                   "parameter": a["parameter"], "unit": _unit(a["parameter"]),
                   "held": h["parameter"], "held_at": nom[hold]}
            if line is None:
                row.update(requirement=f"nominal {h['parameter']} outside the grid",
                           value=math.nan, crossings=0)
            elif level >= hi:
                row.update(requirement="level at or above the search bound", value=math.nan,
                           crossings=0)
            else:
                req, val, n = requirement(vm, line, level, nom[move], a["spacing"] == "log")
                row.update(requirement=req, value=val, crossings=n)
            rows.append(row)
    return rows


def _tradeoff(spec: dict[str, Any], pressure: float, grid: np.ndarray, hi: float
              ) -> list[dict]:
    """Per level and x grid value, what y must be for the (median) ceiling to exceed the level
    on that grid line (the level's contour, read along y; crossings linearly interpolated
    between grid points, the one nearest the nominal y when there are several)."""
    g = np.where(np.isposinf(grid), hi, grid)
    xs, ys = spec["x"], spec["y"]
    rows = []
    for level in spec["levels"]:
        if level >= hi:
            continue
        for i, xval in enumerate(xs["values"]):
            req, val, n = requirement(ys["values"], g[i], level, spec["nominal"]["y"],
                                      ys["spacing"] == "log")
            rows.append({"frontier": spec["name"], "surface_pressure": pressure,
                         "level": level, "x_parameter": xs["parameter"], "x": xval,
                         "y_parameter": ys["parameter"], "y_requirement": req, "y": val,
                         "crossings": n})
    return rows


# ------------------------------------------------------------------------------------------
# Figure


def plot_frontier(table: pd.DataFrame, spec: dict[str, Any], bound: float) -> Figure:
    """Contours of the ceiling over a frontier's grid, one panel per surface pressure.

    Parameters
    ----------
    table : pandas.DataFrame
        The frontier's rows of the frontier table (:func:`frontier_tables`).
    spec : dict
        The frontier's layout (axes, levels, nominal point, prior box).
    bound : float
        Upper bound of the ceiling search [Earth masses]: censored ceilings are drawn there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    xn, yn = spec["x"]["parameter"], spec["y"]["parameter"]
    xv, yv = np.asarray(spec["x"]["values"]), np.asarray(spec["y"]["values"])
    pressures = sorted(table["surface_pressure"].unique())
    fig = Figure(figsize=(6.2 * len(pressures) + 0.8, 5.0))
    margins(fig, left=1.0, right=0.35, bottom=0.6, top=0.4, wspace=0.35)
    axes = np.atleast_1d(fig.subplots(1, len(pressures), squeeze=False)[0])
    levels = sorted(float(v) for v in spec["levels"])
    for ax, p in zip(axes, pressures, strict=True):
        sub = table[table["surface_pressure"] == p]
        z = (sub.set_index([xn, yn])["ceiling"].reindex(
            pd.MultiIndex.from_product([xv, yv])).to_numpy(dtype=float)
            .reshape(xv.size, yv.size))
        z = np.where(np.isposinf(z), bound, z)
        mesh = ax.pcolormesh(xv, yv, z.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="ceiling [Earth masses]"
                     + (" (median)" if spec["others"] == "priors" else ""))
        inside = [v for v in levels if np.nanmin(z) < v < np.nanmax(z)]
        if inside:
            cs = ax.contour(xv, yv, z.T, levels=inside, colors="w", linewidths=1.5)
            ax.clabel(cs, fmt=lambda v: f"{v:g} M$_\\oplus$", fontsize="small")
        box = spec.get("prior_box") or {}
        bx, by = box.get("x"), box.get("y")
        if bx and by and (bx["sampled"] or by["sampled"]):
            ax.add_patch(Rectangle((bx["q05"], by["q05"]), bx["q95"] - bx["q05"],
                                   by["q95"] - by["q05"], fill=False, ec="orange", lw=1.8,
                                   ls="--", label="priors 5%-95%"))
        nom = spec["nominal"]
        ax.plot([nom["x"]], [nom["y"]], marker="*", ms=15, color="red", mec="k",
                ls="none", label="paper's nominal point")
        for axis, spacing in ((ax.xaxis, spec["x"]["spacing"]), (ax.yaxis, spec["y"]["spacing"])):
            if spacing == "log":
                log_axis(ax, "x" if axis is ax.xaxis else "y")
        ax.set_xlim(xv[0], xv[-1])
        ax.set_ylim(yv[0], yv[-1])
        ax.set_xlabel(f"{xn} [{_unit(xn)}]")
        ax.set_ylabel(f"{yn} [{_unit(yn)}]")
        ax.set_title(f"{spec['name']}: {p:g} bar")
        ax.legend(fontsize="small", loc="best")
    return fig


# ------------------------------------------------------------------------------------------
# Summary


def summary_lines(summary: dict) -> list[str]:
    """Per frontier, what it takes to reach 15 Earth masses (or its highest level) at the
    pressure nearest 1 bar."""
    f = summary.get("frontier")
    if not f:
        return []
    reqs = f["requirements"]
    lines = []
    for spec in f["specs"]:
        r = reqs[reqs["frontier"] == spec["name"]]
        if not len(r):
            continue
        p = r["surface_pressure"].to_numpy()
        pr = p[nearest_1_bar(p)]
        levels = sorted(set(r["level"]))
        level = 15.0 if 15.0 in levels else levels[-1]
        r = r[(r["surface_pressure"] == pr) & (r["level"] == level)]
        parts = []
        axes = {spec["x"]["parameter"]: spec["x"], spec["y"]["parameter"]: spec["y"]}
        for row in r.to_dict("records"):
            unit = "" if row["unit"] == "-" else f" {row['unit']}"
            held_unit = "" if _unit(row["held"]) == "-" else f" {_unit(row['held'])}"
            at = f"{row['held']} at its nominal {fmt(row['held_at'])}{held_unit}"
            values = axes[row["parameter"]]["values"]
            span = f"{fmt(values[0])}-{fmt(values[-1])}{unit}"
            if row["requirement"] in ("at least", "at most"):
                parts.append(f"{row['parameter']} {row['requirement']} "
                             f"{sig(row['value'])}{unit} ({at})")
            elif row["requirement"] == "not reached on the grid":
                parts.append(f"no {row['parameter']} in {span} reaches it ({at})")
            elif row["requirement"] == "any value on the grid":
                parts.append(f"every {row['parameter']} in {span} reaches it ({at})")
            else:
                parts.append(f"{row['parameter']}: {row['requirement']}")
        others = ("other parameters nominal" if spec["others"] == "nominal" else
                  "median over the priors of the other parameters")
        lines.append(f"Frontier `{spec['name']}` ({others}), {fmt(pr)} bar: a ceiling above "
                     f"{fmt(level)} Earth masses needs " + "; ".join(parts) + "; both "
                     "moved together: table `frontier_tradeoff`.")
    return lines


# ------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def _grid_table(state, info) -> pd.DataFrame:
    """The table ``frontier`` of a study's report with each row's grid point as ``x``, ``x
    value``, ``y`` and ``y value`` (parameter names and values in their units)."""
    return _grid_rows(frontier_tables(state, info)[0], info)


def _grid_rows(table: pd.DataFrame, info, front: tuple[str, ...] = ()) -> pd.DataFrame:
    """:func:`_grid_table` of a frontier table (``front``: its columns kept in front, e.g. the
    model choice's)."""
    parts = []
    for spec in info["frontiers"]:
        sub = table[table["frontier"] == spec["name"]]
        xn, yn = spec["x"]["parameter"], spec["y"]["parameter"]
        parts.append(pd.DataFrame({**{c: sub[c] for c in front},
                                   "frontier": sub["frontier"], "x": xn, "x value": sub[xn],
                                   "y": yn, "y value": sub[yn],
                                   "surface_pressure": sub["surface_pressure"],
                                   "ceiling": sub["ceiling"]}))
    return pd.concat(parts, ignore_index=True)


def compare_frontier(ctx) -> bool:
    """The comparison of the technology frontiers (:meth:`Frontier.compare`): the ceiling at
    every frontier grid point and pressure the studies share (the table ``frontier`` of each
    study's own report) and its difference to the baseline."""
    rep = ctx.rep
    rep.heading("Technology frontiers")
    have = ctx.comparable("frontier", "frontier", "the technology frontiers", "frontiers")
    if have is None:
        return False
    tables = {s.label: _grid_table(s.states["frontier"], s.info("frontier")) for s in have}
    keys = ["frontier", "x", "x value", "y", "y value", "surface_pressure"]
    t = side_by_side(ctx, tables, keys, ["ceiling"], ["ceiling"], "frontier grid point(s)")
    if t.empty:
        rep.para("The studies share no frontier grid point.")
        return False
    base = have[0].label
    rep.para(
        "The ceiling [Earth masses] at every frontier grid point (parameters in their units) "
        "and surface pressure [bar] the studies share, as in each study's own report (table "
        "`frontier`: the median over the draws with `others = priors`), and its difference "
        f"to {base} (inf = censored at the search bound; NaN difference where both are).")
    rep.table("frontier_comparison", t, "Frontier ceilings side by side.",
              shown=None if len(t) <= 60 else False)
    for s in have[1:]:
        d = t[f"{s.label} - {base} ceiling"]
        fin = d[np.isfinite(d)]
        if fin.size:
            ctx.summary.append(
                f"Frontier ceilings of {s.label} differ from {base} by {fmt(fin.min())} to "
                f"{fmt(fin.max())} Earth masses over {fin.size} shared grid point(s).")
    split = {}
    for s in have:
        got = frontier_by_model(s.states["frontier"], s.info("frontier"))
        split[s.label] = None if got is None else _grid_rows(
            got[0], s.info("frontier"), ("choice", "model_code", "model_value"))
    compare_by_model(
        ctx, split, name="frontier_by_model_comparison", what="the frontier ceilings",
        keys=keys, values=["ceiling"], differences=["ceiling"],
        intro="The ceiling [Earth masses] at every frontier grid point (parameters in their "
              "units) and surface pressure [bar] under the choice, as in `frontier_by_model` "
              "(with `others = priors` the median over the draws of that choice; a nominal "
              "frontier solved under that choice's form). The pooled comparison gives no "
              "interval for these differences, nor does this one.", max_shown=60)
    return True


register(Frontier())
