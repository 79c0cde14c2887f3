"""Model parameters: the nominal values of the paper and their physical domains.

Everything inside is SI except where a name says otherwise: ``pump_pressure_rise`` and
``reference_pump_pressure_rise`` are given in bar (as in the paper's table of assumptions) and
converted to Pa where they are used; ``max_launch_mass`` is in kg.

:class:`Params` is a frozen dataclass; every field may be a Python scalar or a numpy array and
broadcasts with numpy rules against planet mass and surface pressure in :func:`sfuq.model.solve`.
What it stores is what it validated: a Python float (int for a count) for a scalar, a read-only
private copy for an array, so that nothing the caller does afterwards changes a validated
instance; equality compares values and shapes, and instances are hashable.
:data:`PARAMETERS` describes each field (nominal, unit, domain, meaning) so that prior files and
error messages can be checked against one table; the physics functions of sfuq take their
defaults from it (through :data:`NOMINAL`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import DomainError

__all__ = ["Params", "ParamSpec", "PARAMETERS", "SURFACE_PRESSURE", "INPUTS", "DEFAULT_UNCERTAIN",
           "NOMINAL", "validate_array", "plausibility_warning"]


@dataclass(frozen=True)
class ParamSpec:
    """Description of one parameter.

    Attributes
    ----------
    name : str
        Field name in :class:`Params`.
    nominal : float
        The paper's value.
    unit : str
        Unit of the value as stored in :class:`Params`.
    low, high : float
        Bounds of the physical domain.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    integer : bool
        Whether the parameter is a count.
    description : str
        What it is and where it enters.
    plausible : (float, float) or None
        The range [low, high] of values a study plausibly means [unit]: a value outside it is
        allowed (the domain is the hard limit) but gets a warning
        (:func:`plausibility_warning`); None: every value of the domain is plausible.
    below, above : str
        The likely cause of a value below or above the plausible range, e.g. "pressure in Pa?
        the unit is bar" (empty: none known).
    """

    name: str
    nominal: float
    unit: str
    low: float
    high: float
    low_open: bool
    high_open: bool
    integer: bool
    description: str
    plausible: tuple[float, float] | None = None
    below: str = ""
    above: str = ""

    @property
    def domain(self) -> str:
        """The domain written as an interval, e.g. ``(1, inf)``."""
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        return f"{lo}{_fmt(self.low)}, {_fmt(self.high)}{hi}"

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Boolean mask of the elements of ``x`` inside the domain (NaN is outside)."""
        x = np.asarray(x, dtype=float)
        ok = (x > self.low) if self.low_open else (x >= self.low)
        ok &= (x < self.high) if self.high_open else (x <= self.high)
        if self.integer:
            ok &= np.floor(x) == x
        return ok

    @property
    def plausible_range(self) -> str:
        """The plausible range written as ``low-high unit``, e.g. ``1-1000 bar``."""
        if self.plausible is None:
            return self.domain
        unit = "" if self.unit == "-" else f" {self.unit}"
        return f"{_fmt(self.plausible[0])}-{_fmt(self.plausible[1])}{unit}"

    def outside_plausible(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Boolean masks of the elements of ``x`` below and above the plausible range (NaN is
        neither)."""
        x = np.asarray(x, dtype=float)
        if self.plausible is None:
            return np.zeros(x.shape, bool), np.zeros(x.shape, bool)
        return x < self.plausible[0], x > self.plausible[1]


def _fmt(v: float) -> str:
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:g}"


_INF = math.inf
_PA = "pressure in Pa? the unit is bar; 1 bar = 1e5 Pa"
_KMS = "an exhaust speed in km/s? the unit is s (Isp = v_e / 9.80665 m s^-2)"
_MS = "an exhaust speed in m/s? the unit is s (Isp = v_e / 9.80665 m s^-2)"
_TONNES = "in tonnes? the unit is kg"
# name, nominal, unit, low, high, low_open, high_open, integer, description,
# then the plausible range and the likely cause of a value below it and above it
_TABLE = [
    ("structural_fraction", 0.10, "-", 0.0, 1.0, True, True, False,
     "structural mass / stage wet mass, every stage (Eq. mwet)",
     (0.01, 0.5), "", "a stage heavier than any flown (a percentage? the unit is a fraction)"),
    ("isp_upper", 450.0, "s", 0.0, _INF, True, True, False,
     "specific impulse of the top two stages, LH2/LOX",
     (100.0, 1000.0), _KMS, _MS),
    ("isp_lower", 350.0, "s", 0.0, _INF, True, True, False,
     "specific impulse of stages 3..n, RP-1/LOX, and of the liftoff engines (Eq. mdot)",
     (100.0, 1000.0), _KMS, _MS),
    ("drag_coefficient", 0.2, "-", 0.0, _INF, False, True, False,
     "drag coefficient C_d (Eq. drag)",
     (0.0, 2.0), "", "a drag area or force? C_d is a plain number"),
    ("stage_reliability", 0.97, "-", 0.0, 1.0, True, False, False,
     "probability that one stage works, R_s (Eq. rmission)",
     (0.5, 1.0), "a failure probability? R_s is the probability that a stage works", ""),
    ("thrust_to_weight", 1.5, "-", 1.0, _INF, True, True, False,
     "liftoff thrust-to-weight ratio TWR; net ascent acceleration (TWR - 1) g",
     (1.01, 10.0), "", "a thrust? the unit is a ratio of thrust to weight"),
    ("pump_pressure_rise", 100.0, "bar", 0.0, _INF, True, True, False,
     "turbopump pressure rise the vehicle needs, Delta P (Eq. turbo)",
     (1.0, 1000.0), "", _PA),
    ("mass_radius_exponent", 0.27, "-", 0.0, 0.5, True, True, False,
     "beta in R = R_E mu^beta (Eq. radius); g grows with mass only for beta < 1/2",
     (0.15, 0.4), "", ""),
    ("payload_mass", 1000.0, "kg", 0.0, _INF, True, True, False,
     "payload on the escape trajectory",
     (1.0, 1.0e6), _TONNES, "in grams? the unit is kg"),
    ("surface_temperature", 288.0, "K", 0.0, _INF, True, True, False,
     "surface temperature of the isothermal atmosphere (Eq. expatmo)",
     (30.0, 3000.0), "in degrees Celsius? the unit is K", ""),
    ("propellant_density", 1000.0, "kg m^-3", 0.0, _INF, True, True, False,
     "mixture density of the propellant: tank size and pump power (Eq. turbo)",
     (50.0, 3000.0), "in g cm^-3 or kg/L? the unit is kg m^-3", ""),
    ("tank_aspect_ratio", 3.0, "-", 0.0, _INF, True, True, False,
     "first-stage tank height / diameter",
     (0.2, 50.0), "", ""),
    ("gravity_loss_earth", 1500.0, "m s^-1", 0.0, _INF, False, True, False,
     "gravity loss on Earth at TWR = 1.5 (Eq. dvbudget)",
     (0.0, 10000.0), "", ""),
    ("engine_mass_flow", 2600.0, "kg s^-1", 0.0, _INF, True, True, False,
     "mass flow of the F-1 reference engine",
     (1.0, 1.0e5), "in tonnes per second? the unit is kg s^-1", ""),
    ("reference_pump_pressure_rise", 100.0, "bar", 0.0, _INF, True, True, False,
     "pump pressure rise of the F-1 reference turbopump, Delta P_0",
     (1.0, 1000.0), "", _PA),
    ("pump_efficiency", 0.7, "-", 0.0, 1.0, True, False, False,
     "turbopump efficiency eta (Eq. turbo)",
     (0.1, 1.0), "", ""),
    ("max_engines", 100.0, "-", 0.0, _INF, False, True, False,
     "clustering limit on first-stage engines, N_max",
     (1.0, 1.0e5), "", ""),
    ("max_launch_mass", 4.0e8, "kg", 0.0, _INF, True, True, False,
     "'Cheops' launch-mass limit (4e5 t)",
     (1.0e5, 1.0e12), _TONNES, ""),
    ("max_stages", 200.0, "-", 1.0, 100000.0, False, False, True,
     "largest stage count considered in the optimization",
     None, "", ""),
]

PARAMETERS: dict[str, ParamSpec] = {row[0]: ParamSpec(*row) for row in _TABLE}
"""Every parameter of the model, keyed by its :class:`Params` field name."""

SURFACE_PRESSURE: ParamSpec = ParamSpec(
    "surface_pressure", 1.0, "bar", 0.0, _INF, False, True, False,
    "surface pressure of the planet's atmosphere (Eq. expatmo); an input of the model beside "
    "the planet mass, not a field of Params",
    (0.0, 1000.0), "", _PA)
"""The surface pressure [bar]: its domain and plausible range (0 for an airless body; Venus
has 92 bar)."""

INPUTS: dict[str, ParamSpec] = {**PARAMETERS, "surface_pressure": SURFACE_PRESSURE}
"""Every quantity with a plausible range: the parameters and the surface pressure."""

DEFAULT_UNCERTAIN: tuple[str, ...] = (
    "structural_fraction",
    "isp_upper",
    "isp_lower",
    "drag_coefficient",
    "stage_reliability",
    "thrust_to_weight",
    "pump_pressure_rise",
    "mass_radius_exponent",
)
"""The eight parameters that the toolkit treats as uncertain by default (docs/model.md)."""


def validate_array(name: str, value: Any, spec: ParamSpec | None = None) -> np.ndarray:
    """Return ``value`` as a float array, or raise DomainError if any element is outside the
    domain.

    Parameters
    ----------
    name : str
        Name used in the error message.
    value : array_like
        Values to check [unit of the parameter].
    spec : ParamSpec, optional
        Domain to check against; defaults to ``PARAMETERS[name]``.

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) naming the parameter, its allowed range and how many elements were bad.
    """
    spec = spec if spec is not None else PARAMETERS[name]
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DomainError(
            f"{name}: expected a number or an array of numbers, got {value!r}") from exc
    bad = ~spec.contains(arr)
    if bad.any():
        nbad = int(np.count_nonzero(bad))
        first = float(arr[bad].flat[0])
        kind = " (integer)" if spec.integer else ""
        raise DomainError(
            f"{name} must lie in {spec.domain}{kind} [{spec.unit}]; "
            f"{nbad} of {arr.size} element(s) outside, e.g. {first!r}"
        )
    return arr


def plausibility_warning(name: str, value: Any, *, where: str | None = None,
                         spec: ParamSpec | None = None) -> str | None:
    """The one-line warning for values outside the plausible range, or None.

    The domain stays the hard limit (:func:`validate_array`): a value inside the domain but
    outside :attr:`ParamSpec.plausible` is allowed, and this sentence says so, naming the
    parameter, the value, the plausible range and the likely cause.

    Parameters
    ----------
    name : str
        A key of :data:`INPUTS` (a parameter or ``surface_pressure``).
    value : array_like
        The value(s) [unit of the parameter].
    where : str, optional
        Where the value comes from, e.g. ``"--set"``; written in parentheses after the value.
    spec : ParamSpec, optional
        Defaults to ``INPUTS[name]``.

    Returns
    -------
    str or None
        E.g. ``"pump_pressure_rise = 1e+07 bar (--set) is outside the plausible range 1-1000
        bar (pressure in Pa? the unit is bar; 1 bar = 1e5 Pa); used as given, the domain
        (0, inf) being the hard limit"``.
    """
    spec = spec if spec is not None else INPUTS[name]
    arr = np.asarray(value, dtype=float).ravel()
    low, high = spec.outside_plausible(arr)
    inside = spec.contains(arr)  # a value outside the domain is an error elsewhere, not this
    low, high = low & inside, high & inside
    if not (low.any() or high.any()):
        return None
    unit = "" if spec.unit == "-" else f" {spec.unit}"
    nbad = int(low.sum() + high.sum())

    def listed(bad):
        return (", ".join(f"{v:g}" for v in bad) if bad.size <= 3 else f"{bad[0]:g}, ...") + unit

    if low.any() and high.any():  # both sides: each listed with its own likely cause
        shown = f"{listed(arr[low])} below and {listed(arr[high])} above"
        causes = [f"{side}: {c}" for side, c in (("below", spec.below), ("above", spec.above))
                  if c]
        cause = "; ".join(causes)
    else:
        cause = spec.above if high.any() else spec.below
        shown = listed(arr[high if high.any() else low])
    notes = [where] if where else []
    if arr.size > 1:
        notes.append(f"{nbad} of {arr.size} values")
    return (f"{name} = {shown}" + (f" ({'; '.join(notes)})" if notes else "")
            + f" is outside the plausible range {spec.plausible_range}"
            + (f" ({cause})" if cause else "")
            + f"; used as given, the domain {spec.domain} being the hard limit")


def _nominal_field(name: str):
    return dataclasses.field(default=PARAMETERS[name].nominal)


@dataclass(frozen=True, eq=False)
class Params:
    """Parameters of the coupled model (docs/model.md, "Parameters").

    Every field is a scalar or an array; arrays broadcast against each other and against the
    planet mass and surface pressure given to :func:`sfuq.model.solve`. Defaults are the paper's
    nominal values. Values are checked against :data:`PARAMETERS` on construction; a value
    outside the physical domain (including NaN) raises :class:`sfuq.errors.DomainError` (a
    ValueError) naming the field.

    What is stored is what was checked: a scalar as a Python float (an int for ``max_stages``),
    an array as a read-only float64 copy (int64 for ``max_stages``), never the caller's object.
    Two instances are equal when every field has the same shape and values; instances are
    hashable (usable as dict keys) and pickle through the constructor, so a copy is checked
    again.

    Parameters
    ----------
    structural_fraction : array_like
        Structural mass fraction of each stage, eps [-]; domain (0, 1).
    isp_upper : array_like
        Specific impulse of the top two stages [s].
    isp_lower : array_like
        Specific impulse of stages 3..n and of the liftoff engines [s].
    drag_coefficient : array_like
        Drag coefficient C_d [-].
    stage_reliability : array_like
        Per-stage success probability R_s [-]; domain (0, 1].
    thrust_to_weight : array_like
        Liftoff thrust-to-weight ratio [-]; must be > 1.
    pump_pressure_rise : array_like
        Turbopump pressure rise required by the vehicle [bar].
    mass_radius_exponent : array_like
        beta of Eq. (radius) [-]; domain (0, 0.5).
    payload_mass : array_like
        Payload [kg].
    surface_temperature : array_like
        Surface temperature [K].
    propellant_density : array_like
        Propellant mixture density [kg m^-3].
    tank_aspect_ratio : array_like
        First-stage tank height / diameter [-].
    gravity_loss_earth : array_like
        Earth gravity loss at TWR = 1.5 [m s^-1].
    engine_mass_flow : array_like
        F-1 reference mass flow [kg s^-1].
    reference_pump_pressure_rise : array_like
        F-1 reference pump pressure rise [bar].
    pump_efficiency : array_like
        Turbopump efficiency [-]; domain (0, 1].
    max_engines : array_like
        Clustering limit N_max [-].
    max_launch_mass : array_like
        Launch-mass limit [kg].
    max_stages : array_like
        Largest stage count considered [-], integer >= 1.
    """

    structural_fraction: Any = _nominal_field("structural_fraction")
    isp_upper: Any = _nominal_field("isp_upper")
    isp_lower: Any = _nominal_field("isp_lower")
    drag_coefficient: Any = _nominal_field("drag_coefficient")
    stage_reliability: Any = _nominal_field("stage_reliability")
    thrust_to_weight: Any = _nominal_field("thrust_to_weight")
    pump_pressure_rise: Any = _nominal_field("pump_pressure_rise")
    mass_radius_exponent: Any = _nominal_field("mass_radius_exponent")
    payload_mass: Any = _nominal_field("payload_mass")
    surface_temperature: Any = _nominal_field("surface_temperature")
    propellant_density: Any = _nominal_field("propellant_density")
    tank_aspect_ratio: Any = _nominal_field("tank_aspect_ratio")
    gravity_loss_earth: Any = _nominal_field("gravity_loss_earth")
    engine_mass_flow: Any = _nominal_field("engine_mass_flow")
    reference_pump_pressure_rise: Any = _nominal_field("reference_pump_pressure_rise")
    pump_efficiency: Any = _nominal_field("pump_efficiency")
    max_engines: Any = _nominal_field("max_engines")
    max_launch_mass: Any = _nominal_field("max_launch_mass")
    max_stages: Any = _nominal_field("max_stages")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            arr = validate_array(f.name, value)
            if PARAMETERS[f.name].integer:
                arr = arr.astype(np.int64)  # validated integral and within int64
            if arr.ndim == 0:
                stored = arr.item()  # a Python float (int for a count): immutable
            else:
                if arr is value or np.may_share_memory(arr, value):
                    arr = arr.copy()  # never the caller's memory
                arr.setflags(write=False)
                stored = arr
            object.__setattr__(self, f.name, stored)

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in self.names())

    def __hash__(self) -> int:
        # consistent with __eq__: -0.0 == 0.0, so arrays are hashed after adding 0.0
        key = []
        for n in self.names():
            v = getattr(self, n)
            key.append(v if not isinstance(v, np.ndarray)
                       else (v.shape, (v + v.dtype.type(0)).tobytes()))
        return hash(tuple(key))

    def __reduce__(self):
        # through the constructor: a pickled or copied instance is validated and read-only again
        return (self.__class__, tuple(getattr(self, n) for n in self.names()))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Field names in table order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def columns(self, shape, all_parameters: bool = False) -> dict[str, np.ndarray]:
        """Table columns of the parameters, each broadcast to ``shape`` and flattened [the
        parameter's unit]: the parameters given as arrays, or every one with
        ``all_parameters``."""
        out = {}
        for name in self.names():
            value = getattr(self, name)
            if all_parameters or isinstance(value, np.ndarray):
                out[name] = np.broadcast_to(value, shape).ravel()
        return out

    def replace(self, **changes: Any) -> Params:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Broadcast shape of all fields."""
        return np.broadcast_shapes(*(np.shape(getattr(self, n)) for n in self.names()))


NOMINAL: Params = Params()
"""The paper's nominal values as one immutable :class:`Params` (Python floats; an int for
``max_stages``), read from :data:`PARAMETERS`. The physics functions of sfuq take their defaults
from it, e.g. ``radius(mu, mass_radius_exponent=NOMINAL.mass_radius_exponent)``."""
