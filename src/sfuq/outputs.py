"""Outputs a study analyses, given as data: which quantity, where, and how it is transformed.

A Sobol' run analyses a list of scalar outputs, each one quantity of the model read at one
evaluation point of every design row; a sensitivity map analyses one quantity in every cell of
its grid. Both are written in the study file as tables::

    [[sobol.outputs]]
    quantity = "launch_mass"        # a key of QUANTITIES: a field of sfuq.model.Solution
    planet_mass = 6.0               #   stored in the points table, "ceiling" or "floor"
    surface_pressure = 1.0          # [bar]
    transform = "log10"             # or "none" (default)
    nonfinite = "error"             # or "clip" (clip = value replacing +inf, unit of quantity)

    [sensitivity_map.output]        # the planet mass and pressure are the grid's
    quantity = "launch_mass"
    transform = "log10"
    cap = 1.0e12                    # [kg] min(value, cap) before the transform

:data:`QUANTITIES` lists what may be analysed, with its description, unit and the sensitivity
map's default cap. :func:`parse_output` reads one table (errors name the file and key) and
:func:`spec_from_config` rebuilds a :class:`OutputSpec` from the JSON record
the engine stores in the manifest, which is what the reductions and the report read.

Non-finite rule of a Sobol' output: ``error`` (an output with NaN or inf is not analysed, and
the report says why) or ``clip``: +inf (no vehicle exists, or a ceiling above the search bound)
is replaced by ``clip`` [unit of the quantity] before the transform. A ceiling is clipped by
default, at ``[analyses] ceiling_clip`` or else the upper bound of the ceiling search. A missing
engine count (no vehicle) is read as +inf, like the engine demand (:func:`as_float`); the other
outputs that have no value where no vehicle exists (:data:`sfuq.model.NO_VEHICLE_MASKED`) are
NaN there, which the ``error`` rule refuses and a clip does not replace.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from .conventions import KeySpec
from .reader import TableReader
from .stats.nonfinite import clip_rule

__all__ = ["OutputSpec", "SOBOL_OUTPUTS", "QUANTITIES", "Quantity", "TRANSFORMS",
           "NONFINITE_RULES", "OUTPUT_KEYS",
           "OUTPUT_KEY_SPECS", "SENSITIVITY_OUTPUT_KEYS", "SENSITIVITY_OUTPUT_KEY_SPECS",
           "as_float", "output_name", "output_label", "parse_output",
           "parse_sensitivity_output", "sobol_outputs_of", "sobol_rule", "spec_config",
           "spec_from_config", "transformed_clip"]


@dataclass(frozen=True)
class Quantity:
    """One quantity an output may read.

    Attributes
    ----------
    name : str
        Column of the stored table (``points``: a field of :class:`sfuq.model.Solution`;
        ``ceilings``: ``ceiling``).
    table : str
        ``points`` or ``ceilings``.
    description : str
        For labels, e.g. "launch mass".
    unit : str
        Unit of the stored column, e.g. "kg".
    kind : str
        ``continuous``, ``integer`` or ``boolean`` (booleans enter as 0 and 1).
    cap : float or None
        Default cap of the sensitivity map [unit]: above every finite value the quantity
        takes under the default priors (priors/default.toml) up to 20 Earth masses, so that
        there only +inf (no vehicle exists) is replaced; wider priors can exceed it (the
        report flags a cap that clips finite values). None: the quantity stays finite even
        where no vehicle exists, so no cap is needed (an infinite value leaves its cell
        unanalysed).
    """

    name: str
    table: str
    description: str
    unit: str
    kind: str = "continuous"
    cap: float | None = None


MASS_CAP = 1.0e12
"""Default sensitivity-map cap of the vehicle masses [kg]: 2500 times the launch-mass limit
(4e8 kg, the paper's "Cheops" constraint), above every finite vehicle mass up to 20 Earth
masses under the default priors (launch mass at most about 7e9 kg, reliability-weighted mass
3e10 kg in the flagship study's 2.5 million vehicles)."""

QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    Quantity("ceiling", "ceilings", "ceiling", "Earth masses"),
    Quantity("floor", "ceilings", "geophysical floor", "Earth masses"),
    Quantity("launch_mass", "points", "launch mass", "kg", cap=MASS_CAP),
    Quantity("expected_mass", "points", "reliability-weighted launch mass", "kg", cap=MASS_CAP),
    Quantity("first_stage_mass", "points", "first-stage mass", "kg", cap=MASS_CAP),
    Quantity("engine_demand", "points", "engine demand", "F-1 equivalents", cap=1.0e6),
    Quantity("engines", "points", "first-stage engine count", "-", "integer", cap=1.0e6),
    Quantity("stages", "points", "stage count", "-", "integer"),
    Quantity("mission_reliability", "points", "mission reliability", "-"),
    Quantity("delta_v", "points", "delta-v budget", "m s^-1"),
    Quantity("escape_velocity", "points", "escape velocity", "m s^-1"),
    Quantity("surface_gravity", "points", "surface gravity", "m s^-2"),
    Quantity("gravity_loss", "points", "gravity loss", "m s^-1"),
    Quantity("drag_loss", "points", "drag loss", "m s^-1"),
    Quantity("drag_fraction", "points", "drag share of delta-v", "-"),
    Quantity("feasible", "points", "feasible vehicle (1 = yes)", "-", "boolean"),
    Quantity("spacefaring", "points", "spacefaring (1 = yes)", "-", "boolean"),
)}
"""Quantities an output may read, keyed by name (the stored column)."""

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
        :func:`sobol_rule`.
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
bar), which a ``[sobol]`` table without ``[[sobol.outputs]]`` gets (see
:func:`sobol_outputs_of`)."""


TRANSFORMS = ("none", "log10")
"""What is analysed: the value itself, or its base-10 logarithm."""
NONFINITE_RULES = ("error", "clip")
"""What a Sobol' output does with +inf (see the module's docstring)."""

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_BOOLEAN = ", ".join(q.name for q in QUANTITIES.values() if q.kind == "boolean")
_NO_LOG = f"; not log10 of {_BOOLEAN} (0 or 1)"


def _num(v: float) -> str:
    return f"{v:g}"


def output_name(quantity: str, planet_mass: float | None, surface_pressure: float,
                transform: str) -> str:
    """Default name of an output, e.g. ``log10_launch_mass_6ME_1bar`` or ``ceiling_1bar``."""
    prefix = "log10_" if transform == "log10" else ""
    where = (f"{_num(planet_mass)}ME_" if planet_mass is not None else "") + \
        f"{_num(surface_pressure)}bar"
    return f"{prefix}{quantity}_{where}"


OUTPUT_KEY_SPECS: dict[str, KeySpec] = {
    "quantity": KeySpec("string", "required", ", ".join(QUANTITIES),
                        "what is analysed: a column of the points table, or the ceiling or "
                        "the floor (the table of quantities gives each one's unit)"),
    "planet_mass": KeySpec("number", "required; absent for the ceiling and the floor", "> 0",
                           "planet mass of the vehicle read", "Earth masses"),
    "surface_pressure": KeySpec("number", "required", ">= 0",
                                "surface pressure of the vehicle, ceiling or floor read", "bar"),
    "transform": KeySpec("string", '"none"', ", ".join(TRANSFORMS) + _NO_LOG,
                         "applied to the value (after the clip) before the indices"),
    "nonfinite": KeySpec("string", '"clip" for the ceiling, else "error"',
                         ", ".join(NONFINITE_RULES),
                         "what +inf becomes: error (the output is not analysed, and the report "
                         "says why) or clip (it is replaced by clip)"),
    "clip": KeySpec("number", "for the ceiling: [analyses] ceiling_clip, else the upper bound of "
                    "the ceiling search; required for another quantity with nonfinite = "
                    '"clip"', 'only with nonfinite = "clip"; > 0 with log10',
                    "the value that replaces +inf (no vehicle, or a ceiling above the search "
                    "bound)", "unit of the quantity"),
    "name": KeySpec("string", "<log10_>quantity_<mass>ME_<pressure>bar, e.g. "
                    + output_name("launch_mass", 6.0, 1.0, "log10"),
                    "letters, digits, _ . -; one per output",
                    "the output's name in the report's tables and files"),
}
"""Every key of a ``[[sobol.outputs]]`` table, as :func:`parse_output` reads it
(:class:`sfuq.conventions.KeySpec`; the file-format reference is generated from it)."""
OUTPUT_KEYS = tuple(OUTPUT_KEY_SPECS)
"""Keys of a ``[[sobol.outputs]]`` table."""

SENSITIVITY_OUTPUT_KEY_SPECS: dict[str, KeySpec] = {
    "quantity": KeySpec("string", "required",
                        ", ".join(k for k, q in QUANTITIES.items() if q.table == "points"),
                        "the column of the points table analysed in every cell of the grid "
                        "(its planet mass and pressure are the grid's)"),
    "transform": KeySpec("string", '"log10"', ", ".join(TRANSFORMS) + _NO_LOG,
                         "applied to the capped value before the indices"),
    "cap": KeySpec("number", "the quantity's default cap (the table of quantities); none for a "
                   "quantity without one", "> 0",
                   "the value is clipped at min(value, cap) first; +inf (no vehicle) becomes "
                   "the cap", "unit of the quantity"),
}
"""Every key of a ``[sensitivity_map.output]`` table, as :func:`parse_sensitivity_output` reads
it."""
SENSITIVITY_OUTPUT_KEYS = tuple(SENSITIVITY_OUTPUT_KEY_SPECS)
"""Keys of a ``[sensitivity_map.output]`` table."""


def output_label(quantity: str, planet_mass: float | None, surface_pressure: float | None,
                 transform: str) -> str:
    """Description with unit, e.g. "log10 launch mass at 6 Earth masses, 1 bar [log10 kg]"."""
    q = QUANTITIES[quantity]
    what = f"log10 {q.description}" if transform == "log10" else q.description
    unit = (f"log10 {q.unit}" if q.unit != "-" else "-") if transform == "log10" else q.unit
    where = []
    if planet_mass is not None:
        where.append(f"{_num(planet_mass)} Earth mass" + ("" if planet_mass == 1 else "es"))
    if surface_pressure is not None:
        where.append(f"{_num(surface_pressure)} bar")
    return f"{what}{' at ' + ', '.join(where) if where else ''} [{unit}]"


def as_float(quantity: str, values):
    """A stored column of ``quantity`` as the float values an analysis reads [its unit].

    Missing values (pandas' NA or NaN, where no vehicle exists) are NaN, except the engine
    count: a missing count is +inf, an infinite count like the engine demand's.

    Returns
    -------
    numpy.ndarray of float
    """
    import numpy as np

    y = np.asarray(values, dtype=float)
    if quantity == "engines":
        y = np.where(np.isnan(y), np.inf, y)
    return y


def transformed_clip(value: float, transform: str) -> float:
    """The clip value [unit of the quantity] in the units of the transformed output."""
    return math.log10(value) if transform == "log10" else float(value)


def default_nonfinite(quantity: str) -> str:
    """The non-finite rule an output gets when its table names none: ``clip`` (at the
    ceiling search's bound) for the ceiling, which is censored there, ``error`` otherwise."""
    return "clip" if quantity == "ceiling" else "error"


def _quantity(r, key: str, allowed: tuple[str, ...]) -> Quantity:
    return QUANTITIES[r.string(key, choices=allowed)]


def parse_output(r) -> dict[str, Any]:
    """One ``[[sobol.outputs]]`` table, as the JSON record stored in the manifest.

    Parameters
    ----------
    r : sfuq.reader.TableReader
        A reader of the table (its prefix names the table in errors, e.g.
        ``sobol.outputs[2]``), made with :data:`OUTPUT_KEYS`.

    Returns
    -------
    dict
        ``name``, ``quantity``, ``table``, ``planet_mass`` [Earth masses] (None for the
        ceiling), ``surface_pressure`` [bar], ``transform``, ``nonfinite``, ``clip`` [unit of
        the quantity] (None: the default) and ``label``.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file and the key: an unknown quantity or transform, a planet mass given for
        the ceiling or missing for another quantity, a log10 of a quantity that is 0 or 1, a
        clip value without ``nonfinite = "clip"``, or a bad name.
    """
    q = _quantity(r, "quantity", tuple(QUANTITIES))
    if q.table == "ceilings":
        if r.has("planet_mass"):
            r.fail("planet_mass", f"the {q.description} is itself a planet mass: give only "
                   "surface_pressure [bar]")
        mass = None
    else:
        mass = r.number("planet_mass", r.get("planet_mass"))
        if not mass > 0:
            r.fail("planet_mass", f"non-positive planet mass {mass:g}: masses must be > 0 "
                   "[Earth masses]")
    pressure = r.number("surface_pressure", r.get("surface_pressure"))
    if pressure < 0:
        r.fail("surface_pressure", f"negative surface pressure {pressure:g}: pressures must be "
               ">= 0 [bar]")
    transform = r.string("transform", "none", choices=TRANSFORMS)
    if transform == "log10" and q.kind == "boolean":
        r.fail("transform", f"log10 of {q.name}, which is 0 or 1, is not finite: use "
               "transform = \"none\"")
    default_rule = default_nonfinite(q.name)
    rule = r.string("nonfinite", default_rule, choices=NONFINITE_RULES)
    clip = None
    if r.has("clip"):
        if rule != "clip":
            r.fail("clip", "a clip value needs nonfinite = \"clip\"")
        clip = r.number("clip", r.get("clip"))
        if transform == "log10" and not clip > 0:
            r.fail("clip", f"must be > 0 for a log10 output [{q.unit}], got {clip:g}")
    elif rule == "clip" and q.name != "ceiling":
        r.fail("nonfinite", f"nonfinite = \"clip\" needs clip = <value> [{q.unit}], the value "
               "that replaces +inf")
    name = r.string("name", output_name(q.name, mass, pressure, transform))
    if not _NAME.match(name):
        r.fail("name", f"{name!r}: use letters, digits, _ . - (it names files of the report)")
    return {"name": name, "quantity": q.name, "table": q.table, "planet_mass": mass,
            "surface_pressure": pressure, "transform": transform, "nonfinite": rule,
            "clip": clip, "label": output_label(q.name, mass, pressure, transform)}


def parse_sensitivity_output(r) -> tuple[str, bool, float | None]:
    """A ``[sensitivity_map.output]`` table: (quantity, log10, cap [unit of the quantity]).

    The cap defaults to the quantity's :attr:`Quantity.cap`; a quantity without one takes no
    cap unless one is given.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file and the key.
    """
    allowed = tuple(k for k, q in QUANTITIES.items() if q.table == "points")
    q = _quantity(r, "quantity", allowed)
    transform = r.string("transform", "log10", choices=TRANSFORMS)
    if transform == "log10" and q.kind == "boolean":
        r.fail("transform", f"log10 of {q.name}, which is 0 or 1, is not finite: use "
               "transform = \"none\"")
    cap = q.cap
    if r.has("cap"):
        cap = r.number("cap", r.get("cap"))
        if not cap > 0:
            r.fail("cap", f"must be > 0 [{q.unit}], got {cap:g}")
    return q.name, transform == "log10", cap


def sobol_rule(spec, ceiling_clip: float) -> str:
    """The rule :func:`sfuq.stats.nonfinite.check_finite` applies to a Sobol' output: ``error``,
    or ``clip:<value>`` in the units of the transformed output (a ceiling without its own clip
    value is clipped at ``ceiling_clip`` [Earth masses])."""
    rule = spec.nonfinite or default_nonfinite(spec.column)
    if rule == "error":
        return "error"
    value = spec.clip if spec.clip is not None else ceiling_clip
    return clip_rule(transformed_clip(value, "log10" if spec.log10 else "none"))


def spec_config(spec) -> dict[str, Any]:
    """The JSON record of a :class:`OutputSpec` (as :func:`parse_output`)."""
    q = QUANTITIES.get(spec.column)
    rule = spec.nonfinite or default_nonfinite(spec.column)
    return {"name": spec.name, "quantity": spec.column, "table": spec.table,
            "planet_mass": spec.planet_mass, "surface_pressure": spec.surface_pressure,
            "transform": "log10" if spec.log10 else "none", "nonfinite": rule,
            "clip": spec.clip, "label": spec.label or (output_label(
                spec.column, spec.planet_mass, spec.surface_pressure,
                "log10" if spec.log10 else "none") if q else spec.name)}


def spec_from_config(rec: dict[str, Any]):
    """A :class:`OutputSpec` from its JSON record."""
    mass = rec.get("planet_mass")
    clip = rec.get("clip")
    return OutputSpec(
        name=str(rec["name"]), table=str(rec["table"]), column=str(rec["quantity"]),
        surface_pressure=float(rec["surface_pressure"]),
        planet_mass=None if mass is None else float(mass),
        log10=rec.get("transform") == "log10", label=str(rec.get("label") or rec["name"]),
        nonfinite=str(rec.get("nonfinite") or ""), clip=None if clip is None else float(clip))


def _same(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=0.0)


def _pair(p) -> str:
    return f"[{_num(p[0])}, {_num(p[1])}]"


def sobol_outputs_of(r, raw, points: list[tuple[float, float]] | None,
                     pressures: list[float] | None):
    """The outputs of a ``[sobol]`` table and the evaluation points they need.

    Parameters
    ----------
    r : sfuq.reader.TableReader
        The reader of ``[sobol]``.
    raw : list of tables or None
        ``sobol.outputs``; None: the default outputs
        (:data:`SOBOL_OUTPUTS`) whose evaluation point the run has.
    points : list of (float, float) or None
        ``sobol.points`` (planet mass [Earth masses], pressure [bar]); None: not given, then
        the points the outputs read.
    pressures : list of float or None
        ``sobol.ceiling_pressures`` [bar]; None: not given, then the pressures of the ceiling
        outputs (with the default outputs: 1 bar).

    Returns
    -------
    outputs : tuple of OutputSpec
    points : tuple of (float, float)
    pressures : tuple of float

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file and the key: an output table that is wrong, two outputs of one name,
        an output whose point is not evaluated, or a point or ceiling pressure no output uses
        (it would be evaluated and stored, then never analysed).
    """

    if raw is None:
        pressures = [1.0] if pressures is None else pressures
        points = [] if points is None else points
        specs = [s for s in SOBOL_OUTPUTS if (
            any(_same(s.surface_pressure, p) for p in pressures) if s.table == "ceilings" else
            any(_same(s.planet_mass, m) and _same(s.surface_pressure, p) for m, p in points))]
        where = ("the default outputs (no [[sobol.outputs]]), which read the ceiling at 1 bar "
                 "and the points [1, 1], [4, 1], [10, 1], [0.5, 10]")
    else:
        if not isinstance(raw, list) or not raw:
            r.fail("outputs", "expected a non-empty list of tables ([[sobol.outputs]] with "
                   "quantity, planet_mass, surface_pressure, transform)")
        specs = []
        names: dict[str, int] = {}
        for i, table in enumerate(raw):
            rec = parse_output(TableReader(r.path, table, r.key(f"outputs[{i}]"), OUTPUT_KEYS))
            if rec["name"] in names:
                r.fail(f"outputs[{i}]", f"output {rec['name']!r} is also sobol.outputs"
                       f"[{names[rec['name']]}]: give each output once (or a distinct name)")
            names[rec["name"]] = i
            specs.append((i, spec_from_config(rec)))
        need_points = list(dict.fromkeys((s.planet_mass, s.surface_pressure) for _, s in specs
                                         if s.table == "points"))
        need_pressures = list(dict.fromkeys(s.surface_pressure for _, s in specs
                                            if s.table == "ceilings"))
        if points is None:
            points = need_points
        if pressures is None:
            pressures = need_pressures
        for i, s in specs:
            if s.table == "points" and not any(_same(s.planet_mass, m) and
                                               _same(s.surface_pressure, p) for m, p in points):
                r.fail(f"outputs[{i}]", f"{s.name} reads the point "
                       f"{_pair((s.planet_mass, s.surface_pressure))}, which sobol.points does "
                       "not evaluate: add it there, or leave points out (the outputs' points "
                       "are evaluated by default)")
            if s.table == "ceilings" and not any(_same(s.surface_pressure, p)
                                                 for p in pressures):
                r.fail(f"outputs[{i}]", f"{s.name} reads the ceiling at "
                       f"{_num(s.surface_pressure)} bar, which sobol.ceiling_pressures does not "
                       "evaluate: add it there, or leave ceiling_pressures out")
        specs = [s for _, s in specs]
        where = "the outputs of [[sobol.outputs]]"
    for m, p in points:
        if not any(s.table == "points" and _same(s.planet_mass, m) and
                   _same(s.surface_pressure, p) for s in specs):
            r.fail("points", f"the point {_pair((m, p))} is used by no output of {where}; "
                   "list an output for it ([[sobol.outputs]] with quantity, planet_mass, "
                   "surface_pressure) or remove the point")
    for p in pressures:
        if not any(s.table == "ceilings" and _same(s.surface_pressure, p) for s in specs):
            r.fail("ceiling_pressures", f"the ceiling at {_num(p)} bar is used by no output of "
                   f"{where}; list an output for it ([[sobol.outputs]] with quantity = "
                   "\"ceiling\" and surface_pressure) or remove the pressure")
    if not specs:
        r.fail("points", "nothing to evaluate: list the outputs to analyse as "
               "[[sobol.outputs]] tables (quantity, planet_mass, surface_pressure, transform)")
    return tuple(specs), tuple(points), tuple(pressures)
