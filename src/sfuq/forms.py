"""Model forms: solve each row of a sample with the vehicle model its structural choices name.

A study's ``[model]`` table (:class:`sfuq.study.ModelForm`) fixes or samples three choices:
the ascent (``budget``: :func:`sfuq.model.solve` and :func:`sfuq.envelope.ceiling`;
``integrated``: :func:`sfuq.ascent.solve_integrated` and the integrated ceiling), the staging
rule (``reliability`` or ``idealized``) and the split of delta-v across the stages (``equal``,
or ``optimal``: :mod:`sfuq.dvsplit`). A run's record carries them as the *model record*
(:meth:`sfuq.study.ModelForm.record`): per choice its ``choices`` and ``weights`` and, when it
is uncertain, its ``column`` and that column's ``index`` in the sample matrix, whose values are
the integer codes of the choices (the index in ``choices``).

:func:`solve_rows` and :func:`ceiling_rows` group the rows of a chunk by their form, call the
form's own model on each group, and scatter the results back into arrays of the chunk's
shape, so that a row gets bit for bit what a direct call of its model gives.
:func:`code_columns` gives the rows' codes as the ``model_<choice>`` columns of the tables.

Planet mass in Earth masses, pressure in bar, SI otherwise, as in :func:`sfuq.model.solve`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .ascent import ceiling_integrated, solve_integrated
from .conventions import INTEGRATED_CEILING_STEP, MODEL_CHOICES, NO_VEHICLE_MASKED
from .envelope import CEILING_TOL, MASS_SEARCH_RANGE, Ceiling, ceiling
from .geophysics import geophysics_plausible
from .model import Params, solve

__all__ = ["INTEGRATED_STEP", "FormSolution", "ceiling_rows", "code_columns", "codes",
           "forms_of", "integrated_ceilings", "solve_each", "solve_rows"]

INTEGRATED_STEP = INTEGRATED_CEILING_STEP
"""Scan step of the integrated ceiling search [Earth masses] (that of
:func:`sfuq.ascent.ceiling_integrated`; a run's record gives its own, ``ascent.ceiling_step``)."""

_SCAN_BLOCK = 64
"""Masses of the integrated ceiling's scan solved at once (the scan stops at the first block
holding an infeasible mass; the result does not depend on it)."""


def codes(x: np.ndarray, record: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Each row's code of every choice [-]: its column of ``x`` for an uncertain choice, 0 for
    a fixed one.

    Parameters
    ----------
    x : numpy.ndarray, shape (n, columns)
        The chunk's sample matrix.
    record : mapping
        The model record.
    """
    n = np.shape(x)[0]
    out = {}
    for key in MODEL_CHOICES:
        rec = record.get(key) or {"choices": [MODEL_CHOICES[key][0]]}
        if "index" in rec:
            out[key] = np.asarray(x[:, int(rec["index"])]).astype(np.int64)
        else:
            out[key] = np.zeros(n, dtype=np.int64)
    return out


def forms_of(x: np.ndarray, record: Mapping[str, Any], staging: str
             ) -> list[tuple[dict[str, str], np.ndarray]]:
    """The distinct forms among the rows, each with the indices of its rows (ascending), in
    order of the forms' codes.

    Returns
    -------
    list of (dict, numpy.ndarray)
        ``({"ascent": ..., "staging": ..., "dv_split": ...}, rows)``; a fixed choice absent
        from the record takes its default (``staging``: the argument).
    """
    c = codes(x, record)
    keys = tuple(MODEL_CHOICES)
    stacked = np.stack([c[k] for k in keys], axis=1) if len(x) else np.empty((0, len(keys)))
    out = []
    for combo in (np.unique(stacked, axis=0) if len(x) else []):
        rows = np.flatnonzero(np.all(stacked == combo, axis=1))
        form = {}
        for k, code in zip(keys, combo, strict=True):
            rec = record.get(k)
            if rec is None:
                form[k] = staging if k == "staging" else MODEL_CHOICES[k][0]
            else:
                form[k] = rec["choices"][int(code)]
        out.append((form, rows))
    return out


def code_columns(x: np.ndarray, record: Mapping[str, Any], repeat: int = 1
                 ) -> dict[str, np.ndarray]:
    """The ``model_<choice>`` columns of the uncertain choices (int8 codes), each row's code
    repeated ``repeat`` times (the points or pressures of a row)."""
    out = {}
    for key in MODEL_CHOICES:
        rec = record.get(key) or {}
        if "column" in rec:
            out[rec["column"]] = np.repeat(
                np.asarray(x[:, int(rec["index"])]).astype(np.int8), repeat)
    return out


def _rows(params: Params, rows: np.ndarray, n: int) -> Params:
    """The parameters of some rows: each field whose first axis holds the n rows, indexed."""
    kwargs = {}
    for name in Params.names():
        v = getattr(params, name)
        if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == n:
            kwargs[name] = v[rows]
        else:
            kwargs[name] = v
    return Params(**kwargs)


def _dvsplit():
    """The optimal split's solver (:mod:`sfuq.dvsplit`), loaded only when a form needs it."""
    from . import dvsplit

    return dvsplit


@dataclass
class FormSolution:
    """The outputs of :data:`sfuq.columns.POINT_OUTPUTS` of vehicles solved under several
    forms, as :func:`sfuq.columns.point_columns` reads them (the fields of
    :class:`sfuq.model.Solution`; the outputs of :data:`sfuq.conventions.NO_VEHICLE_MASKED`
    masked where no vehicle exists)."""

    fields: dict[str, np.ndarray]

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["fields"][name]
        except KeyError:
            raise AttributeError(name) from None


_POINT_FIELDS = ("launch_mass", "stages", "engines", "engine_demand", "mission_reliability",
                 "expected_mass", "delta_v", "escape_velocity", "surface_gravity",
                 "gravity_loss", "drag_loss", "drag_fraction", "first_stage_mass", "feasible",
                 "binding_code", "spacefaring")


def _budget_fields(sol) -> dict[str, np.ndarray]:
    return {k: getattr(sol, k) for k in _POINT_FIELDS}


def _integrated_fields(masses, pressures, params: Params, staging: str,
                       dv_split: str = "equal", planet_radius=None) -> dict[str, Any]:
    """The point outputs of the integrated ascent: its vehicle, with the surface gravity of
    the budget model's planet, reliability R_s^n, expected mass m0 R_s^-n and the
    geophysical screen of :func:`sfuq.model.solve`."""
    s = solve_integrated(masses, pressures, params, staging=staging, dv_split=dv_split,
                         planet_radius=planet_radius)
    shape = np.shape(s.delta_v)
    none = np.asarray(s.stages) <= 0
    rs = np.broadcast_to(np.asarray(params.stage_reliability, dtype=float), shape)
    n = np.where(none, 0, s.stages)
    reliability = rs ** n
    inf = np.inf

    def masked(a):
        return np.ma.MaskedArray(np.asarray(a), mask=none.copy())

    out = {
        "launch_mass": np.where(none, inf, s.launch_mass),
        "first_stage_mass": np.where(none, inf, s.first_stage_mass),
        "engine_demand": np.where(none, inf, s.engine_demand),
        "expected_mass": np.where(none, inf, s.launch_mass / reliability),
        "mission_reliability": masked(reliability),
        "delta_v": masked(s.delta_v), "drag_loss": masked(s.drag_loss),
        "drag_fraction": masked(np.where(none, 0.0, s.drag_loss / np.where(
            none, 1.0, s.delta_v))),
        "stages": masked(n.astype(np.int64)), "engines": masked(
            np.where(none, -1, s.engines).astype(np.int64)),
        "escape_velocity": np.broadcast_to(s.escape_velocity, shape),
        "gravity_loss": np.broadcast_to(s.gravity_loss, shape),
        "binding_code": np.asarray(s.binding_code, dtype=np.int8),
    }
    out["feasible"] = out["binding_code"] == 0
    beta = np.asarray(params.mass_radius_exponent, dtype=float)
    out["spacefaring"] = out["feasible"] & np.broadcast_to(
        geophysics_plausible(np.asarray(masses, dtype=float), beta), shape)
    g = solve(masses, pressures, params, staging=staging,
              planet_radius=planet_radius).surface_gravity
    out["surface_gravity"] = np.broadcast_to(g, shape)
    return out


def _form_fields(form: dict[str, str], masses, pressures, params: Params,
                 planet_radius=None) -> dict[str, Any]:
    if form["ascent"] == "integrated":
        return _integrated_fields(masses, pressures, params, form["staging"],
                                  form["dv_split"], planet_radius)
    if form["dv_split"] == "optimal":
        return _budget_fields(_dvsplit().solve_optimal(masses, pressures, params,
                                                       staging=form["staging"],
                                                       planet_radius=planet_radius))
    return _budget_fields(solve(masses, pressures, params, staging=form["staging"],
                                planet_radius=planet_radius))


def solve_rows(planet_mass, surface_pressure, params: Params, x: np.ndarray,
               record: Mapping[str, Any], staging: str) -> FormSolution:
    """Solve the vehicles of n rows, each under its own form.

    Parameters
    ----------
    planet_mass, surface_pressure : array_like, shape (1, m)
        The points solved on every row [Earth masses], [bar].
    params : Params
        Fields of shape (n, 1) (the rows) or scalars.
    x : numpy.ndarray, shape (n, columns)
        The rows' sample matrix (the code columns the record names).
    record : mapping
        The model record.
    staging : str
        The stage-count rule of the rows whose staging is fixed and not in the record.

    Returns
    -------
    FormSolution
        Arrays of shape (n, m).
    """
    n = np.shape(x)[0]
    m = np.shape(planet_mass)[-1]
    out: dict[str, Any] = {}
    masks: dict[str, np.ndarray] = {}
    for form, rows in forms_of(x, record, staging):
        part = _form_fields(form, planet_mass, surface_pressure, _rows(params, rows, n))
        for name, value in part.items():
            data = np.broadcast_to(np.ma.getdata(value), (rows.size, m))
            if name not in out:
                dtype = np.int64 if name in ("stages", "engines") else data.dtype
                out[name] = np.zeros((n, m), dtype=dtype)
                if name in NO_VEHICLE_MASKED:
                    masks[name] = np.zeros((n, m), dtype=bool)
            out[name][rows] = data
            if name in masks:
                masks[name][rows] = np.broadcast_to(np.ma.getmaskarray(value), (rows.size, m))
    for name, mask in masks.items():
        out[name] = np.ma.MaskedArray(out[name], mask=mask)
    return FormSolution(out)


def solve_each(planet_mass, surface_pressure, planet_radius, params: Params, x: np.ndarray,
               record: Mapping[str, Any], staging: str) -> FormSolution:
    """Solve one vehicle per row, each under its own form and on its own planet (the rows of
    a ``[planets]`` run).

    Parameters
    ----------
    planet_mass, surface_pressure, planet_radius : numpy.ndarray, shape (n,)
        Each row's planet mass [Earth masses], surface pressure [bar] and measured radius
        [Earth radii; NaN: R = R_E mu^beta].
    params : Params
        Fields of shape (n,) (the rows) or scalars.
    x, record, staging
        As for :func:`solve_rows`.

    Returns
    -------
    FormSolution
        Arrays of shape (n,).
    """
    n = np.shape(x)[0]
    mass, pressure, radius = (np.asarray(a, dtype=float) for a in
                              (planet_mass, surface_pressure, planet_radius))
    out: dict[str, Any] = {}
    masks: dict[str, np.ndarray] = {}
    for form, rows in forms_of(x, record, staging):
        part = _form_fields(form, mass[rows], pressure[rows], _rows(params, rows, n),
                            planet_radius=radius[rows])
        for name, value in part.items():
            data = np.broadcast_to(np.ma.getdata(value), (rows.size,))
            if name not in out:
                dtype = np.int64 if name in ("stages", "engines") else data.dtype
                out[name] = np.zeros(n, dtype=dtype)
                if name in NO_VEHICLE_MASKED:
                    masks[name] = np.zeros(n, dtype=bool)
            out[name][rows] = data
            if name in masks:
                masks[name][rows] = np.broadcast_to(np.ma.getmaskarray(value), (rows.size,))
    for name, mask in masks.items():
        out[name] = np.ma.MaskedArray(out[name], mask=mask)
    return FormSolution(out)


def integrated_ceilings(surface_pressure: float, params: Params, staging: str,
                        mass_range=(0.1, 100.0), tol: float = 1e-3,
                        step: float = INTEGRATED_STEP, dv_split: str = "equal"
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The integrated ceiling of every row at one pressure: the search of
    :func:`sfuq.ascent.ceiling_integrated` (a scan of the mass range by ``step``, then
    bisection of the first infeasible step to ``tol``) for all rows at once, stopping the scan
    at the first block of masses with an infeasible one; every row's result equals that of
    :func:`~sfuq.ascent.ceiling_integrated` with its parameters, bit for bit.

    Parameters
    ----------
    surface_pressure : float
        [bar].
    params : Params
        Fields of shape (n,) or (n, 1), or scalars (then n = 1).
    staging : str
    mass_range : (float, float)
        [Earth masses].
    tol, step : float
        [Earth masses].
    dv_split : str
        How the vehicle shares its delta-v across the stages: ``"equal"`` (Eq. mwet) or
        ``"optimal"`` (:mod:`sfuq.dvsplit`).

    Returns
    -------
    mass : numpy.ndarray, shape (n,)
        The ceiling [Earth masses]: inf when feasible over the range, the lower bound when
        infeasible there.
    binding_code : numpy.ndarray of int8, shape (n,)
        The constraint failing at the ceiling (0 when feasible over the range).
    """
    flat = Params(**{k: (np.ravel(v) if isinstance(v, np.ndarray) else v)
                     for k, v in ((k, getattr(params, k)) for k in Params.names())})
    shape = params.shape
    n = int(np.prod(shape)) if shape else 1
    if not shape:
        flat = Params(**{k: np.full(1, getattr(params, k)) for k in Params.names()})
    lo, hi = float(mass_range[0]), float(mass_range[1])
    masses = np.append(np.arange(lo, hi, step), hi)
    first = np.full(n, -1, dtype=np.int64)
    todo = np.arange(n)
    for start in range(0, masses.size, _SCAN_BLOCK):
        if todo.size == 0:
            break
        block = masses[None, start:start + _SCAN_BLOCK]
        ok = solve_integrated(block, surface_pressure, _column(flat, todo, n),
                              staging=staging, dv_split=dv_split).feasible
        hit = ~ok.all(axis=1)
        first[todo[hit]] = start + np.argmax(~ok[hit], axis=1)
        todo = todo[~hit]
    mass = np.full(n, math.inf)
    mass[first == 0] = lo
    inner = np.flatnonzero(first > 0)
    a, b = masses[first[inner] - 1].astype(float), masses[first[inner]].astype(float)
    active = np.flatnonzero(b - a > tol)
    while active.size:
        mid = 0.5 * (a[active] + b[active])
        ok = solve_integrated(mid[:, None], surface_pressure,
                              _column(flat, inner[active], n), staging=staging,
                              dv_split=dv_split).feasible[:, 0]
        a[active[ok]] = mid[ok]
        b[active[~ok]] = mid[~ok]
        active = active[b[active] - a[active] > tol]
    mass[inner] = b
    code = np.zeros(n, dtype=np.int8)
    found = np.flatnonzero(np.isfinite(mass))
    if found.size:
        code[found] = solve_integrated(mass[found, None], surface_pressure,
                                       _column(flat, found, n), staging=staging,
                                       dv_split=dv_split).binding_code[:, 0]
    return mass, code


def _column(flat: Params, rows: np.ndarray, n: int) -> Params:
    """The rows' parameters as (rows, 1) columns (scalars kept)."""
    kwargs = {}
    for name in Params.names():
        v = getattr(flat, name)
        kwargs[name] = v[rows, None] if isinstance(v, np.ndarray) and v.shape == (n,) else v
    return Params(**kwargs)


def ceiling_rows(surface_pressures, params: Params, x: np.ndarray, record: Mapping[str, Any],
                 staging: str, mass_range=None, tol=None, step: float | None = None
                 ) -> Ceiling:
    """The ceiling of n rows at k pressures, each row under its own form.

    Parameters
    ----------
    surface_pressures : array_like, shape (k,)
        [bar].
    params : Params
        Fields of shape (n, 1) or scalars.
    x, record, staging
        As in :func:`solve_rows`.
    mass_range, tol : optional
        The search range and bracket width [Earth masses] (None: the envelope's defaults).
    step : float, optional
        Scan step of the integrated ceiling [Earth masses] (None: the record's
        ``ascent.ceiling_step``, else :data:`INTEGRATED_STEP`).

    Returns
    -------
    sfuq.envelope.Ceiling
        ``mass`` [Earth masses] and ``binding_code`` of shape (n, k); ``staging`` is the
        argument (each row's own rule is its form's).
    """
    mass_range = MASS_SEARCH_RANGE if mass_range is None else tuple(mass_range)
    tol = CEILING_TOL if tol is None else float(tol)
    if step is None:
        step = float((record.get("ascent") or {}).get("ceiling_step", INTEGRATED_STEP))
    pr = np.asarray(surface_pressures, dtype=float).reshape(-1)
    n = np.shape(x)[0]
    mass = np.empty((n, pr.size))
    code = np.empty((n, pr.size), dtype=np.int8)
    for form, rows in forms_of(x, record, staging):
        p = _rows(params, rows, n)
        if form["ascent"] == "integrated":
            for j, pj in enumerate(pr):
                mass[rows, j], code[rows, j] = integrated_ceilings(
                    float(pj), p, form["staging"], mass_range, tol, step, form["dv_split"])
            continue
        fn = _dvsplit().ceiling_optimal if form["dv_split"] == "optimal" else ceiling
        c = fn(pr[None, :], p, staging=form["staging"], mass_range=mass_range, tol=tol)
        mass[rows] = np.broadcast_to(c.mass, (rows.size, pr.size))
        code[rows] = np.broadcast_to(c.binding_code, (rows.size, pr.size))
    return Ceiling(mass=mass, binding_code=code, search_range=mass_range, tol=tol,
                   staging=staging)


def reference_ceiling(surface_pressure: float, params: Params, form: Mapping[str, str],
                      mass_range=(0.1, 100.0), tol: float = 1e-3) -> float:
    """One vehicle's ceiling under a form by the form's own function (a scalar call, the
    reference :func:`ceiling_rows` is tested against) [Earth masses]."""
    if form["ascent"] == "integrated":
        return ceiling_integrated(surface_pressure, params, form["staging"],
                                  mass_range=mass_range, step=INTEGRATED_STEP, tol=tol,
                                  dv_split=form["dv_split"])
    fn = _dvsplit().ceiling_optimal if form["dv_split"] == "optimal" else ceiling
    return float(fn(surface_pressure, params, staging=form["staging"], mass_range=mass_range,
                    tol=tol).mass)
