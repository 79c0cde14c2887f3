"""The paper's printed numbers as data, and sfuq's value for each (paper Tables 2-4, Secs. 2-4).

Every function returns a tidy :class:`pandas.DataFrame`, one row per printed number:

========== ==================================================================================
column     meaning
========== ==================================================================================
table      which function made the row ("table4", "table3", ...)
key        a short slug, unique within the table (used as test id)
quantity   what the number is, with its unit in brackets
printed    the number as the paper (or docs/model.md) prints it, e.g. "~2.2e4", "0.45-0.51"
paper      the printed number as a float (the midpoint for a printed range)
sfuq       sfuq's value at full precision, in the unit of ``quantity``
rel_diff   (sfuq - paper) / paper; NaN where the paper prints 0
rule       how ``match`` is decided: "decimals", "sigfigs", "abs", "upper", "range", "equal"
digits     decimals (rule "decimals", "upper", "range") or significant figures ("sigfigs")
tolerance  absolute tolerance of rule "abs", in the unit of ``quantity``
match      sfuq rounded to the printed digits equals the printed number (or lies within the
           tolerance, below the bound, inside the range)
source     table, section or equation of the paper (or docs/model.md) where the number is printed
note       how the number is computed and anything a reader should know
========== ==================================================================================

Units: planet mass [Earth masses], surface pressure [bar], launch mass [t], speeds [km s^-1],
percentages [%], as printed by the paper; the model is called in SI. :func:`all_tables` returns
every table in a dict, :func:`summary` counts the matches.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from .constants import EARTH_MASS, EARTH_RADIUS, G0, TONNE, G
from .engines import engine_demand
from .envelope import ceiling
from .errors import DomainError
from .geophysics import magnetic_reynolds_number, rayleigh_exponent, rayleigh_number
from .missions import (
    F1_PUBLISHED_POWER,
    VEHICLES,
    c3_lunar_hohmann,
    c3_mars_hohmann,
    departure_delta_v,
    f1_turbopump_power,
    mission_delta_v,
    parking_delta_v,
)
from .model import Params, solve
from .planet import escape_velocity, surface_gravity
from .staging import optimize_stages, single_stage_ratio

__all__ = [
    "COLUMNS", "TABLE4_MASSES", "TABLE4", "TABLES", "check_match",
    "table4", "table3", "table2", "geophysics_markers", "text_claims", "model_to_actual",
    "all_tables", "summary", "saturn_v_crossing", "grid_ceiling", "validation_vehicles",
]

COLUMNS = ("table", "key", "quantity", "printed", "paper", "sfuq", "rel_diff", "rule", "digits",
           "tolerance", "match", "source", "note")
"""Columns of every table returned by this module, in order."""

# ---------------------------------------------------------------------------------------------
# Printed numbers
# ---------------------------------------------------------------------------------------------

TABLE4_MASSES = (0.5, 1.0, 2.0, 4.0, 6.0, 10.0, 11.5)
"""Planet masses of Table 4 ("results") [Earth masses]."""

# Table 4 ("Reliability-optimal vehicle to deliver a 1000 kg payload to escape"), one row per
# mass: v_esc [km/s], stages, engines, R_mission (all at 1 bar), launch mass [t] at 1 and 10 bar,
# f_drag [% of total delta-v] at 1 and 10 bar.
TABLE4 = {
    0.5: (8.7, 2, 1, 0.94, 17, 22, 0.9, 8.1),
    1.0: (11.2, 2, 1, 0.94, 44, 53, 0.4, 3.9),
    2.0: (14.4, 4, 1, 0.89, 170, 183, 0.1, 1.4),
    4.0: (18.6, 6, 3, 0.83, 809, 834, 0.0, 0.5),
    6.0: (21.5, 8, 9, 0.78, 2363, 2403, 0.0, 0.2),
    10.0: (25.9, 11, 55, 0.72, 11487, 11571, 0.0, 0.1),
    11.5: (27.3, 11, 98, 0.72, 19140, 19256, 0.0, 0.1),
}
F_DRAG_TOLERANCE = 0.3
"""Tolerance of Table 4's f_drag columns [percentage points]: the paper stops its drag iteration
at 5% and prints 0.9 (0.5 M_E, 1 bar) where the converged model gives 0.95."""

SATURN_V_GLOM = 2936.0
"""Saturn V gross lift-off mass, mean of Apollo 8-17 [t] (Table 2, Sec. 4.1, Fig. 1)."""
CHEOPS_LIMIT = 4.0e5
"""Hippke's "Cheops pyramid" launch-mass limit [t] (Table 1, Fig. 1)."""
KEPLER20B_MASS = 10.0
"""Kepler-20 b mass as used by the paper [Earth masses] (Figs. 1-3, Table 3)."""
KEPLER20B_RADIUS = 1.7
"""Hippke's Kepler-20 b radius [Earth radii] (Table 3 caption)."""
MARS_MASS = 0.11
"""Mars mass as used by the paper [Earth masses] (Fig. 3 caption)."""
FALCON_HEAVY_FIRST_STAGE_ENGINES = 27
"""Merlin 1D engines lit at Falcon Heavy lift-off: core plus two side boosters (Fig. 4C)."""
SATURN_V_FIRST_STAGE_ENGINES = 5
"""F-1 engines of the Saturn V S-IC stage (Sec. 2.6, Fig. 4C)."""

ESCAPE_VEHICLES = ("Saturn V", "Falcon Heavy (exp.)", "SLS Block 1", "Atlas V 551")
"""The escape-class vehicles of Fig. 4B and Sec. 3's model/actual comparison."""


# ---------------------------------------------------------------------------------------------
# Matching rules
# ---------------------------------------------------------------------------------------------

def _round_sig(x: float, sig: int) -> float:
    """``x`` rounded to ``sig`` significant figures."""
    if x == 0.0 or not math.isfinite(x):
        return x
    return round(x, sig - 1 - int(math.floor(math.log10(abs(x)))))


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


MATCH_RULES = {"decimals": ("digits",), "sigfigs": ("digits",), "abs": ("tolerance",),
               "upper": ("digits",), "range": ("digits", "low", "high"), "equal": ()}
"""Rules of :func:`check_match`, each with the arguments it needs."""


def check_match(sfuq: float, paper: float, rule: str, digits: int | None = None,
                tolerance: float | None = None, low: float | None = None,
                high: float | None = None) -> bool:
    """Whether sfuq's value reproduces a printed number.

    Parameters
    ----------
    sfuq : float
        sfuq's value [unit of the quantity].
    paper : float
        The printed number [same unit].
    rule : {"decimals", "sigfigs", "abs", "upper", "range", "equal"}
        "decimals": round(sfuq, digits) == paper; "sigfigs": sfuq to ``digits`` significant
        figures == paper; "abs": |sfuq - paper| <= tolerance; "upper" (a printed bound such as
        "<~ 0.2"): round(sfuq, digits) <= paper; "range": low <= round(sfuq, digits) <= high;
        "equal": sfuq == paper (counts, flags).
    digits : int, optional
        Decimals or significant figures, see ``rule``.
    tolerance : float, optional
        [unit of the quantity].
    low, high : float, optional
        Printed range.

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) for a rule not in :data:`MATCH_RULES`, or without the arguments it
        needs.
    """
    if rule not in MATCH_RULES:
        raise DomainError(f"rule must be one of {', '.join(MATCH_RULES)}, got {rule!r}")
    given = {"digits": digits, "tolerance": tolerance, "low": low, "high": high}
    missing = [k for k in MATCH_RULES[rule] if given[k] is None]
    if missing:
        raise DomainError(f"rule {rule!r} needs {' and '.join(missing)}")
    sfuq, paper = float(sfuq), float(paper)
    if not math.isfinite(sfuq):
        return False
    if rule == "decimals":
        return _same(round(sfuq, digits), paper)
    if rule == "sigfigs":
        return _same(_round_sig(sfuq, digits), paper)
    if rule == "abs":
        return abs(sfuq - paper) <= tolerance * (1.0 + 1e-12)
    if rule == "upper":
        rounded = round(sfuq, digits)
        return rounded <= paper or _same(rounded, paper)
    if rule == "range":
        rounded = round(sfuq, digits)
        return (low <= rounded or _same(rounded, low)) and (rounded <= high or _same(rounded, high))
    return _same(sfuq, paper)  # "equal"


def _row(table: str, key: str, quantity: str, printed: str, paper: float, sfuq: float,
         rule: str, source: str, note: str = "", digits: int | None = None,
         tolerance: float | None = None, low: float | None = None,
         high: float | None = None) -> dict:
    sfuq = float(sfuq)
    paper = float(paper)
    rel = (sfuq - paper) / paper if paper != 0.0 else math.nan
    return dict(table=table, key=key, quantity=quantity, printed=printed, paper=paper, sfuq=sfuq,
                rel_diff=rel, rule=rule, digits=digits,
                tolerance=math.nan if tolerance is None else float(tolerance),
                match=check_match(sfuq, paper, rule, digits, tolerance, low, high),
                source=source, note=note)


def _frame(rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    df["digits"] = df["digits"].astype("Int64")
    df["match"] = df["match"].astype(bool)
    return df


def _tag(x: float) -> str:
    """A test-id friendly number: 0.5 -> "0.5", 10.0 -> "10"."""
    return f"{x:g}"


# ---------------------------------------------------------------------------------------------
# Model evaluations shared by several tables (cached: the model is deterministic)
# ---------------------------------------------------------------------------------------------

@lru_cache(maxsize=None)
def _table4_solutions():
    """solve() at the Table 4 masses and 0.1, 1, 10 bar: {pressure [bar]: Solution}."""
    masses = np.array(TABLE4_MASSES)
    return {p: solve(masses, p) for p in (0.1, 1.0, 10.0)}


def grid_ceiling(surface_pressure: float = 1.0, staging: str = "reliability",
                 step: float = 0.1, high: float = 40.0) -> float:
    """Last feasible planet mass of a grid step, 2 step, ... before the first infeasible one.

    Parameters
    ----------
    surface_pressure : float
        [bar].
    staging : {"reliability", "idealized"}
    step : float
        Grid spacing [Earth masses] (the paper's 0.1).
    high : float
        Upper end of the grid [Earth masses].

    Returns
    -------
    float
        [Earth masses]; ``high`` if every grid point is feasible.
    """
    grid = np.round(np.arange(1, int(round(high / step)) + 1) * step, 10)
    feasible = solve(grid, surface_pressure, staging=staging).feasible
    if feasible.all():
        return float(grid[-1])
    first = int(np.argmin(feasible))
    return float(grid[first - 1]) if first > 0 else math.nan


def saturn_v_crossing(surface_pressure: float = 1.0, glom: float = SATURN_V_GLOM * TONNE,
                      params: Params | None = None) -> float:
    """Smallest planet mass at which the optimized launch mass exceeds ``glom`` [Earth masses].

    Parameters
    ----------
    surface_pressure : float
        [bar].
    glom : float
        Launch-mass threshold [kg]; the Saturn V's 2936 t by default.
    params : Params, optional

    Notes
    -----
    m0(M) is a sawtooth (it drops ~3% whenever n* steps up), so the first grid cell (0.01 Earth
    masses, 0.5-20) where m0 exceeds the threshold brackets the crossing, which is then located by
    Brent's method.
    """
    params = Params() if params is None else params
    grid = np.linspace(0.5, 20.0, 1951)
    m0 = solve(grid, surface_pressure, params).launch_mass
    above = np.nonzero(m0 > glom)[0]
    if above.size == 0 or above[0] == 0:
        return math.nan
    i = int(above[0])

    def excess(m):
        return float(solve(m, surface_pressure, params).launch_mass) - glom

    return float(brentq(excess, grid[i - 1], grid[i], xtol=1e-6))


@lru_cache(maxsize=None)
def validation_vehicles() -> pd.DataFrame:
    """The six Table 2 vehicles with sfuq's mission delta-v, mass ratio and model launch mass.

    Returns
    -------
    DataFrame
        name, mission, glom_t [t], payload_t [t], delta_v_kms (seed drag) [km s^-1],
        delta_v_converged_kms [km s^-1], ratio_actual (GLOM / payload) [-], ratio_idealized,
        ratio_reliability (optimize_stages m0 per kg of payload) [-], stages_reliability,
        m0_model_t (idealized ratio x payload) [t], model_to_actual [-], engine_demand and
        engines_model (F-1 equivalents lifting m0_model at 1 M_E) [-].
    """
    rows = []
    g_earth = float(surface_gravity(1.0))
    for v in VEHICLES:
        dv = mission_delta_v(v, drag="seed")
        n_i, r_i = optimize_stages(dv, payload_mass=1.0, staging="idealized")
        n_r, r_r = optimize_stages(dv, payload_mass=1.0, staging="reliability")
        m0 = float(r_i) * v.payload_mass
        demand = float(engine_demand(m0, g_earth))  # Eqs. (mdot), (neng)
        rows.append(dict(
            name=v.name, mission=v.mission, glom_t=v.launch_mass / TONNE,
            payload_t=v.payload_mass / TONNE, delta_v_kms=dv / 1e3,
            delta_v_converged_kms=mission_delta_v(v, drag="converged") / 1e3,
            ratio_actual=v.mass_ratio, ratio_idealized=float(r_i),
            ratio_reliability=float(r_r), stages_idealized=int(n_i),
            stages_reliability=int(n_r), m0_model_t=m0 / TONNE,
            model_to_actual=m0 / v.launch_mass, engine_demand=demand,
            engines_model=int(math.ceil(demand)),
        ))
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------

def table4() -> pd.DataFrame:
    """Table 4 ("results"): the reliability-optimal 1000 kg escape vehicle at seven masses.

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`; 56 rows (7 masses x v_esc, stages, engines, R_mission at 1 bar,
        launch mass at 1 and 10 bar, f_drag at 1 and 10 bar).
    """
    sols = _table4_solutions()
    s1, s10 = sols[1.0], sols[10.0]
    src = "Table 4"
    rows = []
    for i, m in enumerate(TABLE4_MASSES):
        v, n, eng, rel, lm1, lm10, fd1, fd10 = TABLE4[m]
        at = f"{_tag(m)} M_E"
        rows += [
            _row("table4", f"v_esc-{_tag(m)}ME", f"v_esc [km/s] at {at}", f"{v}", v,
                 s1.escape_velocity[i] / 1e3, "decimals", src, digits=1),
            _row("table4", f"stages-{_tag(m)}ME-1bar", f"stages at {at}, 1 bar", f"{n}", n,
                 s1.stages[i], "equal", src),
            _row("table4", f"engines-{_tag(m)}ME-1bar", f"engines at {at}, 1 bar", f"{eng}", eng,
                 s1.engines[i], "equal", src,
                 note=(f"{int(s10.engines[i])} at 10 bar" if s10.engines[i] != s1.engines[i]
                       else "")),
            _row("table4", f"R_mission-{_tag(m)}ME-1bar", f"R_mission at {at}, 1 bar",
                 f"{rel:.2f}", rel, s1.mission_reliability[i], "decimals", src, digits=2),
            _row("table4", f"launch_mass-{_tag(m)}ME-1bar", f"launch mass [t] at {at}, 1 bar",
                 f"{lm1}", lm1, s1.launch_mass[i] / TONNE, "decimals", src, digits=0),
            _row("table4", f"launch_mass-{_tag(m)}ME-10bar", f"launch mass [t] at {at}, 10 bar",
                 f"{lm10}", lm10, s10.launch_mass[i] / TONNE, "decimals", src, digits=0),
        ]
        for p, printed, sol in ((1, fd1, s1), (10, fd10, s10)):
            value = 100.0 * sol.drag_fraction[i]
            note = f"tolerance +-{F_DRAG_TOLERANCE} pp for the paper's 5% drag convergence"
            if not _same(round(value, 1), printed):
                note += f"; sfuq rounds to {round(value, 1):.1f}"
            rows.append(_row("table4", f"f_drag-{_tag(m)}ME-{p}bar",
                             f"f_drag [% of total dv] at {at}, {p} bar", f"{printed}", printed,
                             value, "abs", src, note=note, digits=1,
                             tolerance=F_DRAG_TOLERANCE))
    return _frame(rows)


def table3() -> pd.DataFrame:
    """Table 3: Hippke (2018) benchmarks against sfuq's idealized and full model.

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`. "idealized" is ``staging="idealized"`` (no reliability
        penalty, Cheops limit only), "full" the default reliability-weighted model; vehicles at
        1 bar.
    """
    src = "Table 3"
    rows = []
    ratio_1 = float(single_stage_ratio(escape_velocity(1.0), 350.0))
    rows.append(_row("table3", "single_stage_ratio-1ME", "1-stage m0/mf at 1 M_E [-]", "26", 26,
                     ratio_1, "decimals", src, digits=0,
                     note="exp(v_esc / (350 s g0)), no structure, v_esc of Eq. (radius)"))
    v_hippke = math.sqrt(2.0 * G * KEPLER20B_MASS * EARTH_MASS
                         / (KEPLER20B_RADIUS * EARTH_RADIUS))
    rows.append(_row("table3", "single_stage_ratio-10ME-hippke",
                     "1-stage m0/mf at 10 M_E, Hippke radius 1.7 R_E [-]", "2709", 2709,
                     float(single_stage_ratio(v_hippke, 350.0)), "decimals", src, digits=0,
                     note="Hippke prints 2700; v_esc = sqrt(2 G 10 M_E / 1.7 R_E)"))
    rows.append(_row("table3", "v_esc-10ME-hippke", "v_esc at 10 M_E, 1.7 R_E [km/s] (Hippke)",
                     "27.1", 27.1, v_hippke / 1e3, "decimals", src + " (Hippke column)",
                     digits=1))
    rows.append(_row("table3", "v_esc-10ME", "v_esc at 10 M_E [km/s]", "25.9", 25.9,
                     float(escape_velocity(10.0)) / 1e3, "decimals", src, digits=1,
                     note="R = R_E mu^0.27; both model columns"))
    veh = validation_vehicles().set_index("name")
    for name, label, printed in (("Saturn V", "saturn_v", 41), ("Falcon Heavy (exp.)",
                                                                "falcon_heavy", 49)):
        for col, rule_name in (("idealized", "ratio_idealized"), ("full", "ratio_reliability")):
            rows.append(_row(
                "table3", f"{label}_ratio-{col}", f"{name} m0/m_pay ({col}) [-]", f"{printed}",
                printed, veh.loc[name, rule_name], "decimals", src, digits=0,
                note=("optimize_stages(mission_delta_v(vehicle, drag='seed'), payload 1 kg); "
                      f"dv = {veh.loc[name, 'delta_v_kms']:.2f} km/s; with converged drag "
                      f"{veh.loc[name, 'delta_v_converged_kms']:.2f} km/s")))
    sols = {st: solve(np.array([1.0, 10.0]), 1.0, staging=st)
            for st in ("idealized", "reliability")}
    for col, st in (("idealized", "idealized"), ("full", "reliability")):
        rows.append(_row("table3", f"m0_1t-1ME-{col}", f"m0 [t], 1 t to escape at 1 M_E ({col})",
                         "44", 44, sols[st].launch_mass[0] / TONNE, "decimals", src, digits=0,
                         note="1 bar"))
    rows.append(_row("table3", "m0_1t-10ME-idealized",
                     "m0 [t], 1 t to escape at 10 M_E (idealized)", "10,000", 10_000,
                     sols["idealized"].launch_mass[1] / TONNE, "sigfigs", src, digits=2,
                     note=f"1 bar; {int(sols['idealized'].stages[1])} stages "
                          "(the n_max = 200 bound)"))
    rows.append(_row("table3", "m0_1t-10ME-full", "m0 [t], 1 t to escape at 10 M_E (full)",
                     "11,000", 11_000, sols["reliability"].launch_mass[1] / TONNE, "sigfigs",
                     src, digits=2, note="1 bar; equals Table 4's 11487 t"))
    heavy = Params(payload_mass=45_000.0)
    big = {st: solve(10.0, 1.0, heavy, staging=st) for st in ("idealized", "reliability")}
    for col, st, printed in (("idealized", "idealized", 453_000), ("full", "reliability",
                                                                   517_000)):
        sol = big[st]
        rows.append(_row("table3", f"m0_45t-10ME-{col}", f"m0 [t], 45 t to escape at 10 M_E "
                         f"({col})", f"{printed:,}*", printed, float(sol.launch_mass) / TONNE,
                         "sigfigs", src, digits=3,
                         note="1 bar; docs/model.md: 453,400 and 516,600"))
        rows.append(_row("table3", f"feasible_45t-10ME-{col}",
                         f"45 t at 10 M_E feasible ({col}) [0/1]", "* (infeasible)", 0,
                         float(sol.feasible), "equal", src,
                         note=f"binding constraint: {np.ravel(sol.binding)[0]}"))
    for col, st, grid_printed, precise in (("idealized", "idealized", 25.7, 25.80),
                                           ("full", "reliability", 11.5, 11.58)):
        rows.append(_row("table3", f"max_mass_grid-{col}",
                         f"max M_E for 1 t to escape ({col}), 0.1 grid [Earth masses]",
                         f"~{grid_printed}", grid_printed, grid_ceiling(1.0, st), "decimals", src,
                         digits=1, note="last feasible point of a 0.1-M_E grid at 1 bar"))
        c = ceiling(1.0, staging=st)
        rows.append(_row("table3", f"max_mass_ceiling-{col}",
                         f"ceiling for 1 t to escape ({col}) [Earth masses]", f"{precise:.2f}",
                         precise, float(c.mass), "decimals", "docs/model.md (Table 3 row)",
                         digits=2,
                         note=f"sfuq.envelope.ceiling(1 bar), binding {np.ravel(c.binding)[0]}"))
    return _frame(rows)


def table2() -> pd.DataFrame:
    """Table 2 and Sec. 3 / Appendix A: validation mission delta-v and vehicle data at 1 M_E.

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`.
    """
    rows = [
        _row("table2", "dv_park-converged", "parking-orbit dv, converged drag [km/s]", "9.34",
             9.34, parking_delta_v("converged") / 1e3, "decimals", "docs/model.md (Validation)",
             digits=2, note="drag of the converged 1 M_E, 1 bar escape vehicle"),
        _row("table2", "dv_park-seed", "parking-orbit dv, seed drag [km/s]", "~9.4", 9.4,
             parking_delta_v("seed") / 1e3, "decimals", "Sec. 3, Eq. (dvpark)", digits=1,
             note="118 m/s drag seed at 1 bar"),
        _row("table2", "c3-lunar", "C3 of the lunar Hohmann transfer [m^2/s^2]", "-2.04e6",
             -2.04e6, c3_lunar_hohmann(), "sigfigs", "Appendix A, Eq. (c3moon)", digits=3),
        _row("table2", "c3-mars", "C3 of the Mars Hohmann transfer [m^2/s^2]", "8.68e6",
             8.68e6, c3_mars_hohmann(), "sigfigs", "Appendix A, Eq. (c3mars)", digits=3),
        _row("table2", "dv_dep-c3_0", "departure dv, C3 = 0 [km/s]", "3.23", 3.23,
             departure_delta_v(0.0) / 1e3, "decimals", "docs/model.md (Validation)", digits=2),
        _row("table2", "dv_dep-lunar", "departure dv, lunar Hohmann [km/s]", "3.13", 3.13,
             departure_delta_v(c3_lunar_hohmann()) / 1e3, "decimals", "Appendix A", digits=2),
        _row("table2", "dv_dep-mars", "departure dv, Mars Hohmann [km/s]", "3.61", 3.61,
             departure_delta_v(c3_mars_hohmann()) / 1e3, "decimals", "Appendix A", digits=2),
    ]
    veh = validation_vehicles()
    for v, r in zip(VEHICLES, veh.itertuples(), strict=True):
        slug = r.name.split(" (")[0].replace(" ", "_").lower()
        note = "seed drag (118 m/s at 1 bar)"
        if v.name == "Saturn V":
            note += f"; with converged drag {r.delta_v_converged_kms:.1f} km/s"
        rows.append(_row("table2", f"dv_mission-{slug}", f"mission dv, {v.name} [km/s]",
                         f"{v.delta_v_table / 1e3:.1f}", v.delta_v_table / 1e3, r.delta_v_kms,
                         "decimals", "Table 2", digits=1, note=note))
    for v, r in zip(VEHICLES, veh.itertuples(), strict=True):
        slug = r.name.split(" (")[0].replace(" ", "_").lower()
        rows.append(_row("table2", f"mass_ratio-{slug}", f"mass ratio GLOM/payload, {v.name} [-]",
                         f"{v.mass_ratio_table:.1f}", v.mass_ratio_table, r.ratio_actual,
                         "decimals", "Table 2", digits=1,
                         note="from the tabulated GLOM and payload"))
    power = f1_turbopump_power()
    rows.append(_row("table2", "f1_power", "F-1 turbopump power, model [MW]", "37.1", 37.1,
                     power / 1e6, "decimals", "docs/model.md (Engines), Eq. (turbo)", digits=1,
                     note="2600 kg/s x 100 bar / (0.7 x 1000 kg/m^3)"))
    rows.append(_row("table2", "f1_power_deficit",
                     "model F-1 power below the published 45 MW [%]", "within ~18", 18,
                     100.0 * (F1_PUBLISHED_POWER - power) / F1_PUBLISHED_POWER, "upper",
                     "Sec. 2.6", digits=0,
                     note="(45 - P) / 45; a bound ('to within ~18%')"))
    sv = veh.set_index("name").loc["Saturn V"]
    rows.append(_row("table2", "saturn_v_engines", "Saturn V first-stage engines, model [-]",
                     "4 (vs 5 flown)", 4, sv.engines_model, "equal", "Sec. 2.6",
                     note=(f"m0 = idealized ratio x 49.8 t = {sv.m0_model_t:.0f} t; demand "
                           f"TWR m0 g / (350 s g0) / 2600 kg/s = {sv.engine_demand:.2f}")))
    return _frame(rows)


def geophysics_markers() -> pd.DataFrame:
    """Fig. 3 / Sec. 2.2: Rayleigh and magnetic Reynolds numbers at Mars and 10 M_E.

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`; beta = 0.27.
    """
    ra_mars, rm_mars = float(rayleigh_number(MARS_MASS)), float(magnetic_reynolds_number(MARS_MASS))
    ra_10 = float(rayleigh_number(KEPLER20B_MASS))
    rm_10 = float(magnetic_reynolds_number(KEPLER20B_MASS))
    rows = [
        _row("geophysics", "ra_exponent", "Rayleigh exponent a in Ra = Ra_E mu^a [-]", "1.71",
             1.71, float(rayleigh_exponent(0.27)), "decimals", "Eq. (rascale)", digits=2),
        _row("geophysics", "ra-mars", "Ra at Mars (0.11 M_E) [-]", "1.6e6", 1.6e6, ra_mars,
             "sigfigs", "Fig. 3 caption", digits=2),
        _row("geophysics", "rm-mars", "Rm at Mars (0.11 M_E) [-]", "220", 220, rm_mars,
             "sigfigs", "Fig. 3 caption", digits=2),
        _row("geophysics", "mars-robust", "Mars: robust convection and robust dynamo [0/1]",
             "robust, robust", 1, float(ra_mars >= 1e6 and rm_mars >= 100), "equal",
             "Fig. 3 caption"),
        _row("geophysics", "ra-10ME", "Ra at 10 M_E [-]", "3.6e9", 3.6e9, ra_10, "sigfigs",
             "docs/model.md (Geophysics)", digits=2,
             note="the Fig. 3 caption prints 3.7e9 for Kepler-20 b (row ra-kepler20b)"),
        _row("geophysics", "ra-kepler20b", "Ra at Kepler-20 b (10 M_E) [-]", "3.7e9", 3.7e9,
             ra_10, "sigfigs", "Fig. 3 caption", digits=2,
             note=("7e7 x 10^1.71 = 3.59e9; 3.7e9 would need an exponent of 1.72; Ra does "
                   "not depend on radius here, so Hippke's 1.7 R_E does not explain it")),
        _row("geophysics", "rm-10ME", "Rm at 10 M_E [-]", "3.6e3", 3.6e3, rm_10, "sigfigs",
             "Fig. 3 caption, docs/model.md", digits=2),
    ]
    return _frame(rows)


def text_claims() -> pd.DataFrame:
    """Numbers printed in the text of Secs. 2.3 and 4 (Results).

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`.
    """
    sols = _table4_solutions()
    i05 = TABLE4_MASSES.index(0.5)
    lm01, lm10 = sols[0.1].launch_mass[i05] / TONNE, sols[10.0].launch_mass[i05] / TONNE
    rows = [
        _row("text", "launch_mass-0.5ME-0.1bar", "launch mass at 0.5 M_E, 0.1 bar [t]", "~16", 16,
             lm01, "decimals", "Sec. 4.1", digits=0),
        _row("text", "launch_mass-0.5ME-10bar", "launch mass at 0.5 M_E, 10 bar [t]", "~22", 22,
             lm10, "decimals", "Sec. 4.1", digits=0),
        _row("text", "pressure_swing-0.5ME", "launch-mass increase 0.1 -> 10 bar at 0.5 M_E [%]",
             "~35", 35, 100.0 * (lm10 - lm01) / lm01, "decimals", "Sec. 4.1", digits=0,
             note="relative to the 0.1-bar mass"),
    ]
    for m, printed in ((4.0, 3), (6.0, 2)):
        lo, hi = (float(solve(m, p).launch_mass) for p in (0.1, 10.0))
        mid = float(solve(m, 1.0).launch_mass)
        swing = 100.0 * (hi - lo) / lo
        note = "relative to the 0.1-bar mass, as for the 35% at 0.5 M_E"
        if round(swing) != printed:
            note += (f"; relative to the 1-bar mass {100.0 * (hi - lo) / mid:.2f}%; the paper "
                     "does not say which reference mass it uses")
        rows.append(_row("text", f"pressure_swing-{_tag(m)}ME",
                         f"launch-mass increase 0.1 -> 10 bar at {_tag(m)} M_E [%]",
                         f"~{printed}", printed, swing, "decimals", "Sec. 4.1", digits=0,
                         note=note))
    rows += [
        _row("text", "drag-0.5ME-0.1bar", "f_drag at 0.5 M_E, 0.1 bar [%]", "<~0.2", 0.2,
             100.0 * sols[0.1].drag_fraction[i05], "upper", "Sec. 4.1", digits=1,
             note="a bound"),
        _row("text", "drag-0.5ME-10bar", "f_drag at 0.5 M_E, 10 bar [%]", "~8", 8,
             100.0 * sols[10.0].drag_fraction[i05], "decimals", "Sec. 4.1", digits=0,
             note="Table 4 prints 8.1"),
        _row("text", "saturn_v_crossing-1bar",
             "planet mass where m0 crosses the Saturn V GLOM (2936 t), 1 bar [Earth masses]",
             "~6", 6, saturn_v_crossing(1.0), "decimals", "Sec. 4.1", digits=0,
             note="first crossing of solve(M, 1 bar).launch_mass = 2936 t (Brent)"),
        _row("text", "launch_mass-12ME-1bar", "launch mass at 12 M_E, 1 bar [t]", "~2.2e4",
             2.2e4, float(solve(12.0, 1.0).launch_mass) / TONNE, "sigfigs", "Sec. 4.1",
             digits=2),
    ]
    grid = np.round(np.arange(0.5, 5.0 + 1e-9, 0.001), 6)
    one = solve(grid[:, None], np.array([0.1, 1.0, 10.0]))
    all_one = np.ma.filled(one.engines == 1, False).all(axis=1)  # no vehicle: not one engine
    last_one = float(grid[np.argmin(all_one) - 1])
    rows.append(_row("text", "one_engine_limit",
                     "largest mass with one engine at 0.1, 1 and 10 bar [Earth masses]", "<~3",
                     3, last_one, "decimals", "Sec. 4.2", digits=0,
                     note="'For M <~ 3 a single engine suffices'; 0.001 grid"))
    i115 = TABLE4_MASSES.index(11.5)
    rows += [
        _row("text", "R_mission-0.5ME", "R_mission at 0.5 M_E [-]", "0.94", 0.94,
             sols[1.0].mission_reliability[i05], "decimals", "Sec. 4.2", digits=2),
        _row("text", "R_mission-11.5ME", "R_mission at 11.5 M_E [-]", "0.72", 0.72,
             sols[1.0].mission_reliability[i115], "decimals", "Sec. 4.2", digits=2),
    ]
    c = ceiling(1.0, Params(max_engines=np.array([50.0, 100.0, 200.0]))).mass
    for key, label, shift in (("50", "100 -> 50", c[1] - c[0]), ("200", "100 -> 200",
                                                                  c[2] - c[1])):
        rows.append(_row("text", f"engine_limit_shift-{key}",
                         f"ceiling shift, engine limit {label} [Earth masses]", "~2-3", 2.5,
                         shift, "range", "Sec. 4.2", digits=0, low=2.0, high=3.0,
                         note=(f"ceilings {c[0]:.2f} / {c[1]:.2f} / {c[2]:.2f} M_E at 50 / 100 / "
                               f"200 engines; the full span 50 -> 200 is {c[2] - c[0]:.2f}")))
    cp = ceiling(np.array([0.1, 10.0])).mass
    for p, m, printed in ((0.1, cp[0], 11.58), (10.0, cp[1], 11.56)):
        rows.append(_row("text", f"ceiling-{_tag(p)}bar", f"ceiling at {_tag(p)} bar "
                         "[Earth masses]", f"{printed:.2f}", printed, m, "decimals",
                         "docs/model.md; Sec. 4.2 / Discussion ('~11.5 over 0.1-10 bar')",
                         digits=2))
    rows.append(_row("text", "single_stage_dv_max", "single-stage dv_max, 450 s, eps 0.1 [km/s]",
                     "~10.2", 10.2, 450.0 * G0 * math.log(1.0 / 0.10) / 1e3, "decimals",
                     "Sec. 2.3", digits=1, note="Isp g0 ln(1/eps)"))
    return _frame(rows)


def model_to_actual() -> pd.DataFrame:
    """Sec. 3: model / actual gross lift-off mass of the four escape-class vehicles.

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`; sfuq's m0_model / GLOM with m0_model = idealized mass ratio at
        the seed-drag mission delta-v x payload (the reliability rule picks the same 2 stages).
    """
    veh = validation_vehicles().set_index("name")
    note = ("m0_model = optimize_stages(dv, idealized) x payload; the paper does not state how "
            "it derived its ratios; this reading reproduces only the Atlas V")
    rows = [_row("model_to_actual", "saturn_v", "model/actual GLOM, Saturn V [-]", "~0.73", 0.73,
                 veh.loc["Saturn V", "model_to_actual"], "decimals", "Sec. 3", digits=2,
                 note=note)]
    for name in ESCAPE_VEHICLES[1:]:
        slug = name.split(" (")[0].replace(" ", "_").lower()
        rows.append(_row("model_to_actual", slug, f"model/actual GLOM, {name} [-]",
                         "~0.45-0.51", 0.48, veh.loc[name, "model_to_actual"], "range",
                         "Sec. 3", digits=2, low=0.45, high=0.51,
                         note=note + "; paper prints a range for FH, SLS and Atlas V together"))
    return _frame(rows)


TABLES = {
    "table4": table4,
    "table3": table3,
    "table2": table2,
    "geophysics": geophysics_markers,
    "text": text_claims,
    "model_to_actual": model_to_actual,
}
"""Every comparison, by name, in the order the report lists them."""


def all_tables() -> dict[str, pd.DataFrame]:
    """Every comparison table, keyed as in :data:`TABLES`."""
    return {name: make() for name, make in TABLES.items()}


def summary(tables: dict[str, pd.DataFrame] | None = None) -> pd.DataFrame:
    """Matches per table: columns table, n_match, n_total.

    Parameters
    ----------
    tables : dict of DataFrame, optional
        As returned by :func:`all_tables` (computed if not given).
    """
    tables = all_tables() if tables is None else tables
    return pd.DataFrame([dict(table=name, n_match=int(df["match"].sum()), n_total=len(df))
                         for name, df in tables.items()])
