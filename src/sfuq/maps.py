"""Probability-of-spacefaring maps over planet mass and surface pressure.

Pure functions on the "map" run's points table (one row per sample and grid cell, see
:func:`sfuq.results.load_run`) and the figures drawn from them:

* :func:`map_table` - per cell: the probability that a planet is spacefaring with its binomial
  standard error, the probability that the vehicle is feasible, and the median launch mass
  [t] and engine count over the *feasible* samples of the cell;
* :func:`envelope_boundaries` - per pressure, the planet mass where the probability falls
  through given levels (0.95, 0.5, 0.05), interpolated in log mass;
* :func:`sensitivity_map` and :func:`dominant_parameter` - total-order Sobol' indices of an
  output (log10 engine demand) in every cell of a coarser grid, and the parameter that dominates.

Planet masses are in Earth masses, pressures in bar and launch masses in tonnes in the tables
(kg in the stored points table), as everywhere at the edges of sfuq.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm
from matplotlib.figure import Figure

from .constants import TONNE
from .errors import SfuqError
from .figstyle import margins

__all__ = [
    "DEFAULT_LEVELS",
    "map_table",
    "to_grid",
    "envelope_boundaries",
    "map_outputs",
    "sensitivity_map",
    "dominant_parameter",
    "plot_probability_map",
    "plot_median_map",
    "plot_sensitivity_maps",
    "plot_dominant_map",
]

DEFAULT_LEVELS: tuple[float, ...] = (0.95, 0.5, 0.05)
"""Probability levels of the envelope boundaries and contours."""

_MASS = "planet_mass"
_PRESSURE = "surface_pressure"


def _require(df: pd.DataFrame, cols, what: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise SfuqError(f"{what}: column(s) {missing} missing (has {list(df.columns)})")


def map_table(points: pd.DataFrame, *, column: str = "spacefaring") -> pd.DataFrame:
    """Per-cell statistics of the map run.

    Parameters
    ----------
    points : pandas.DataFrame
        The "map" run's points table: ``planet_mass`` [Earth masses], ``surface_pressure``
        [bar], ``spacefaring`` (bool) and, if present, ``feasible`` (bool), ``launch_mass`` [kg]
        and ``engines`` [-].
    column : str
        Boolean column whose probability is mapped.

    Returns
    -------
    pandas.DataFrame
        One row per (planet_mass, surface_pressure), sorted by pressure then mass: ``n``,
        ``probability`` = k / n [-], ``probability_se`` = sqrt(p (1 - p) / n) [-], and when the
        columns exist ``feasible_probability`` [-], ``n_feasible``, ``median_launch_mass_t``
        [t] and ``median_engines`` [-]. The medians are over the feasible samples of the cell
        only (NaN if none is feasible), so they describe the vehicles that can be built.
    """
    _require(points, [_MASS, _PRESSURE, column], "map points table")
    df = points.copy()
    df["_hit"] = df[column].astype(bool)
    keys = [_PRESSURE, _MASS]
    g = df.groupby(keys, sort=True)
    out = g["_hit"].agg(n="size", k="sum").reset_index()
    p = out["k"] / out["n"]
    out["probability"] = p
    out["probability_se"] = np.sqrt(p * (1.0 - p) / out["n"])
    out = out.drop(columns="k")
    if "feasible" in df.columns:
        df["_feasible"] = df["feasible"].astype(bool)
        feas = df[df["_feasible"]]
        f = df.groupby(keys, sort=True)["_feasible"].agg(["mean", "sum"]).reset_index()
        out["feasible_probability"] = f["mean"].to_numpy()
        out["n_feasible"] = f["sum"].astype(int).to_numpy()
        for src, dst, scale in (("launch_mass", "median_launch_mass_t", 1.0 / TONNE),
                                ("engines", "median_engines", 1.0)):
            if src in df.columns:
                # (float: a nullable count's median would be a nullable float)
                med = feas.groupby(keys, sort=True)[src].median().astype(float) * scale
                out = out.merge(med.rename(dst).reset_index(), on=keys, how="left")
    return out[[_MASS, _PRESSURE] + [c for c in out.columns if c not in (_MASS, _PRESSURE)]]


def to_grid(table: pd.DataFrame, value: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A per-cell column as a 2-D array.

    Parameters
    ----------
    table : pandas.DataFrame
        Per-cell table with ``planet_mass`` and ``surface_pressure``.
    value : str
        Column to lay out.

    Returns
    -------
    planet_mass : numpy.ndarray, shape (m,)
        Sorted grid masses [Earth masses].
    surface_pressure : numpy.ndarray, shape (p,)
        Sorted grid pressures [bar].
    values : numpy.ndarray, shape (p, m)
        ``values[i, j]`` at pressure i and mass j; NaN for a missing cell.
    """
    _require(table, [_MASS, _PRESSURE, value], "map table")
    wide = table.pivot_table(index=_PRESSURE, columns=_MASS, values=value, aggfunc="first",
                             dropna=False).sort_index().sort_index(axis=1)
    return (wide.columns.to_numpy(dtype=float), wide.index.to_numpy(dtype=float),
            wide.to_numpy(dtype=float))


def _first_fall(logm: np.ndarray, p: np.ndarray, level: float) -> float:
    """log mass of the first downward crossing of ``level``; +inf if never below after reaching
    it, NaN if never reached."""
    above = p >= level
    if not above.any():
        return np.nan
    for i in range(p.size - 1):
        if above[i] and not above[i + 1]:
            t = (p[i] - level) / (p[i] - p[i + 1])
            return logm[i] + t * (logm[i + 1] - logm[i])
    return np.inf


def envelope_boundaries(
    table: pd.DataFrame, levels=DEFAULT_LEVELS, *, value: str = "probability"
) -> pd.DataFrame:
    """Planet mass where the probability of being spacefaring falls through each level.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table`.
    levels : sequence of float
        Probability levels in (0, 1).
    value : str
        Probability column.

    Returns
    -------
    pandas.DataFrame
        One row per pressure: ``surface_pressure`` [bar] and ``mass_at_<level>`` [Earth masses]
        for each level.

    Notes
    -----
    Masses are scanned upward; the boundary is the first interval where the probability goes
    from >= level to < level, interpolated linearly in probability against log mass. ``inf``:
    the probability is still >= level at the largest grid mass (boundary above the grid).
    NaN: the probability never reaches the level at this pressure. A probability that climbs
    at low mass (geophysics) and then falls is handled, since only downward crossings count.
    Missing cells (NaN probability) are skipped.
    """
    _require(table, [_MASS, _PRESSURE, value], "map table")
    rows = []
    for pressure, g in table.groupby(_PRESSURE, sort=True):
        g = g.sort_values(_MASS)
        g = g[np.isfinite(g[value].to_numpy(dtype=float))]
        logm = np.log(g[_MASS].to_numpy(dtype=float))
        p = g[value].to_numpy(dtype=float)
        row = {_PRESSURE: float(pressure)}
        for level in levels:
            row[f"mass_at_{level:g}"] = float(np.exp(_first_fall(logm, p, float(level))))
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# Sensitivity map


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
    _require(points, ["sample", _MASS, _PRESSURE, column], "points table")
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
        As in :func:`sfuq.sensitivity.sobol_indices`; the non-finite rule applies per cell.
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
    from .sampling import group_names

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


def _cell_task(kw):
    """Sobol' indices of one cell (picklable for worker processes)."""
    from .sensitivity import sobol_indices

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
    _require(smap, [_MASS, _PRESSURE, "parameter", index], "sensitivity map")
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


# --------------------------------------------------------------------------------------------
# Figures


def _edges(x: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around sorted centres (geometric midpoints on a log axis)."""
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        return np.array([x[0] / 1.5, x[0] * 1.5]) if log else np.array([x[0] - 0.5, x[0] + 0.5])
    t = np.log(x) if log else x
    mid = 0.5 * (t[1:] + t[:-1])
    e = np.r_[t[0] - (mid[0] - t[0]), mid, t[-1] + (t[-1] - mid[-1])]
    return np.exp(e) if log else e


def _log_ok(x: np.ndarray) -> bool:
    return bool(np.all(x > 0))


def _axes_labels(ax, mlog: bool, plog: bool) -> None:
    if mlog:
        ax.set_xscale("log")
    if plog:
        ax.set_yscale("log")
    ax.set_xlabel("planet mass [Earth masses]")
    ax.set_ylabel("surface pressure [bar]")


def plot_probability_map(
    table: pd.DataFrame,
    *,
    value: str = "probability",
    levels=DEFAULT_LEVELS,
    title: str = "Probability of being spacefaring",
    boundaries: pd.DataFrame | None = None,
) -> Figure:
    """Map of a probability on log mass and log pressure axes with labelled contours.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table`.
    value : str
        Probability column.
    levels : sequence of float
        Contour levels [-].
    title : str
        Figure title.
    boundaries : pandas.DataFrame, optional
        Boundaries per pressure from :func:`sfuq.boundaries.exact_boundaries`
        (``surface_pressure`` [bar], ``mass_at_<p>`` and ``lower_mass_at_<p>`` [Earth masses]):
        the contours are then these lines, drawn through the boundary at each pressure, instead
        of contours interpolated between grid cells.

    Returns
    -------
    matplotlib.figure.Figure
    """
    m, p, z = to_grid(table, value)
    mlog, plog = _log_ok(m), _log_ok(p)
    fig = Figure(figsize=(7.5, 5))
    margins(fig, left=0.8, right=0.3, bottom=0.6, top=0.4)  # the colour bar takes its share
    ax = fig.subplots()
    mesh = ax.pcolormesh(_edges(m, mlog), _edges(p, plog), z, cmap="viridis", vmin=0, vmax=1,
                         shading="flat")
    names = {"probability": "P(spacefaring)", "feasible_probability": "P(feasible vehicle)"}
    fig.colorbar(mesh, ax=ax, label=f"{names.get(value, value.replace('_', ' '))} [-]")
    lv = sorted(float(v) for v in levels)
    styles = [("--", "-", ":")[k % 3] for k in range(len(lv))]
    # dark lines on the bright (high-probability) end of viridis, white elsewhere
    colours = ["k" if v > 0.7 else "w" for v in lv]
    if boundaries is not None and len(boundaries):
        b = boundaries.sort_values(_PRESSURE)
        bp = b[_PRESSURE].to_numpy(dtype=float)
        xlim = _edges(m, mlog)[[0, -1]]
        for v, ls, col in zip(lv, styles, colours, strict=True):
            for side in ("mass_at", "lower_mass_at"):
                name = f"{side}_{v:g}"
                if name not in b:
                    continue
                x = b[name].to_numpy(dtype=float)
                ok = np.isfinite(x)
                if not ok.any():
                    continue
                ax.plot(x[ok], bp[ok], color=col, ls=ls, lw=1.6, marker="." if ok.sum() < 3
                        else None, label=f"P = {v:g}" if side == "mass_at" else None)
        ax.set_xlim(*xlim)
        leg = ax.legend(fontsize="small", loc="lower left", facecolor="0.55", framealpha=0.8,
                        labelcolor="w", title="boundary (sample quantiles)",
                        title_fontsize="small")
        leg.get_title().set_color("w")
    elif m.size > 1 and p.size > 1 and np.isfinite(z).any():
        cs = ax.contour(m, p, z, levels=lv, colors=colours, linewidths=1.6, linestyles=styles)
        ax.clabel(cs, fmt=lambda v: f"{v:g}", fontsize="small")
    _axes_labels(ax, mlog, plog)
    ax.set_title(title)
    return fig


def plot_median_map(
    table: pd.DataFrame, value: str, *, label: str, log_colour: bool = True, title: str = ""
) -> Figure:
    """Map of a per-cell median (over feasible samples), e.g. launch mass or engine count.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table`.
    value : str
        Column, e.g. ``median_launch_mass_t`` or ``median_engines``.
    label : str
        Colour-bar label with unit, e.g. "median launch mass [t]".
    log_colour : bool
        Logarithmic colour scale.
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Cells with no feasible sample are left blank (grey).
    """
    m, p, z = to_grid(table, value)
    mlog, plog = _log_ok(m), _log_ok(p)
    fig = Figure(figsize=(7.5, 5))
    margins(fig, left=0.8, right=0.3, bottom=0.6, top=0.4)  # the colour bar takes its share
    ax = fig.subplots()
    ax.set_facecolor("0.85")
    finite = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(finite.min(), finite.max()) if log_colour and finite.size else None
    mesh = ax.pcolormesh(_edges(m, mlog), _edges(p, plog), np.ma.masked_invalid(z),
                         cmap="magma", norm=norm, shading="flat")
    fig.colorbar(mesh, ax=ax, label=label)
    _axes_labels(ax, mlog, plog)
    ax.set_title(title or f"{label} (feasible samples; grey: none feasible)")
    return fig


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
        mlog, plog = _log_ok(m), _log_ok(p)
        mesh = ax.pcolormesh(_edges(m, mlog), _edges(p, plog), z, cmap="viridis", vmin=0,
                             vmax=1, shading="flat")
        _axes_labels(ax, mlog, plog)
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
    import seaborn as sns

    names = sorted(dom["dominant"].unique())
    code = {n: k for k, n in enumerate(names)}
    t = dom.assign(_code=dom["dominant"].map(code).astype(float))
    m, p, z = to_grid(t, "_code")
    _, _, val = to_grid(t, "dominant_index")
    mlog, plog = _log_ok(m), _log_ok(p)
    colours = sns.color_palette("tab10", len(names))
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
    fig = Figure(figsize=(8, 5))
    margins(fig, left=0.8, right=2.3, bottom=0.6, top=0.4)  # the legend beside the axes
    ax = fig.subplots()
    ax.pcolormesh(_edges(m, mlog), _edges(p, plog), z, cmap=cmap, norm=norm, shading="flat")
    if m.size * p.size <= 400:
        for j, pj in enumerate(p):
            for i, mi in enumerate(m):
                if np.isfinite(val[j, i]):
                    ax.text(mi, pj, f"{val[j, i]:.2f}", ha="center", va="center",
                            fontsize="x-small", color="w")
    handles = [ax.fill_between([], [], color=c, label=n.replace("_", " "))
               for n, c in zip(names, colours, strict=True)]
    ax.legend(handles=handles, title="dominant parameter", loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize="small")
    _axes_labels(ax, mlog, plog)
    ax.set_title(f"Parameter with the largest {index} for {output_label} (value in cell)")
    return fig
