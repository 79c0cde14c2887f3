"""The columns a solution of the model is stored as: names, units and layout.

The engine (:mod:`sfuq.runner`) and the run kinds that solve the vehicle themselves
(:mod:`sfuq.runs.planets`) lay a :class:`sfuq.model.Solution` out as table columns with
:func:`point_columns`, so every stored table has the same columns, dtypes and missing values.

``points``
    :data:`POINT_OUTPUTS` per (sample, planet mass, pressure): the fields of
    :class:`sfuq.model.Solution` (``binding`` as its code); where no vehicle exists the outputs
    of :data:`sfuq.conventions.NO_VEHICLE_MASKED` are missing (Parquet nulls).
``ceilings``
    :data:`CEILING_OUTPUTS` per (sample, pressure), from :func:`sfuq.envelope.floor` and
    :func:`sfuq.envelope.ceiling`.

:data:`UNITS` gives the unit of every numeric column (recorded in the manifest).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from .conventions import NO_VEHICLE_MASKED

__all__ = ["CEILING_OUTPUTS", "POINT_OUTPUTS", "UNITS", "point_columns"]

POINT_OUTPUTS = (
    "launch_mass", "stages", "engines", "engine_demand", "mission_reliability", "expected_mass",
    "delta_v", "escape_velocity", "surface_gravity", "gravity_loss", "drag_loss",
    "drag_fraction", "first_stage_mass", "feasible", "binding", "spacefaring",
)
"""Outputs stored per (sample, planet mass, pressure), from :class:`sfuq.model.Solution`."""

CEILING_OUTPUTS = ("floor", "ceiling", "ceiling_binding")
"""Outputs stored per (sample, pressure), from :func:`sfuq.envelope.floor` and
:func:`sfuq.envelope.ceiling`."""

UNITS = {
    "planet_mass": "Earth masses", "planet_radius": "Earth radii",
    "measured_radius": "Earth radii", "surface_pressure": "bar", "launch_mass": "kg",
    "expected_mass": "kg", "first_stage_mass": "kg", "delta_v": "m s^-1",
    "escape_velocity": "m s^-1", "surface_gravity": "m s^-2", "gravity_loss": "m s^-1",
    "drag_loss": "m s^-1", "drag_fraction": "-", "engine_demand": "-", "stages": "-",
    "engines": "-", "mission_reliability": "-", "ceiling": "Earth masses",
    "floor": "Earth masses",
}
"""Unit of every numeric column of the stored tables."""


def point_columns(sol, flat: Callable[[Any], np.ndarray],
                  int_dtype: type = np.int32) -> dict[str, Any]:
    """The :data:`POINT_OUTPUTS` columns of a :class:`sfuq.model.Solution`, as stored.

    Parameters
    ----------
    sol : sfuq.model.Solution
    flat : callable
        Lays an output of ``sol`` out as the table's 1-D column (e.g. a broadcast and ravel).
    int_dtype : numpy dtype
        Of the counts ``stages`` and ``engines``.

    Returns
    -------
    dict
        Column name to array, in the units of :data:`UNITS`. Where no vehicle exists the
        outputs of :data:`sfuq.conventions.NO_VEHICLE_MASKED` are missing, as in
        :meth:`sfuq.model.Solution.to_frame`: NaN in the float columns, pandas' NA in the
        counts (a nullable :class:`pandas.arrays.IntegerArray`); both are stored as Parquet
        nulls. The reductions of :mod:`sfuq.analyses` receive exactly these columns, and
        :func:`sfuq.results.iter_chunk_tables` gives them back in the same form.
    """
    cols: dict[str, Any] = {}
    for name in POINT_OUTPUTS:
        if name == "binding":
            cols[name] = flat(sol.binding_code).astype(np.int8)
        elif name in ("feasible", "spacefaring"):
            cols[name] = flat(getattr(sol, name)).astype(bool)
        else:
            value = getattr(sol, name)
            data = flat(np.ma.getdata(value))
            count = np.issubdtype(data.dtype, np.integer)
            data = data.astype(int_dtype if count else np.float64)
            if name in NO_VEHICLE_MASKED:
                missing = flat(np.ma.getmaskarray(value))
                data = (pd.arrays.IntegerArray(data, missing.copy()) if count
                        else np.where(missing, np.nan, data))
            cols[name] = data
    return cols
