"""Hypothesis property tests of the kernel: sfuq.model.solve and sfuq.envelope.ceiling.

Every property runs a modest, derandomized number of examples so that CI is deterministic and
fast; ``pytest tests/test_properties.py -s --hypothesis-show-statistics`` prints the counts.

Domains: the "whole documented domain" strategy covers these edges
(structural_fraction near 0 and near 1, thrust_to_weight just above 1, specific impulses from
0.1 s to 1e5 s, planet masses 0.01-100 Earth masses, pressures 0-1000 bar, payloads 1 kg-100 t,
stage_reliability in (0, 1], max_stages 1..200). Comparisons with the scalar reference path use a
narrower box where ``m0 R_s^-n`` stays inside float64 (the reference multiplies plain floats, so
its m0 R_s^-n overflows where the kernel's log masses do not).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from sfuq.envelope import CEILING_TOL, MASS_SEARCH_RANGE, ceiling
from sfuq.model import NO_VEHICLE_MASKED, Params, solve
from sfuq.params import PARAMETERS
from sfuq.reference import solve_one

PROPS = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow])
FEW = settings(PROPS, max_examples=60)

FLOAT_FIELDS = ("launch_mass", "first_stage_mass", "engine_demand", "mission_reliability",
                "expected_mass", "delta_v", "escape_velocity", "surface_gravity", "gravity_loss",
                "drag_loss", "drag_fraction")
ALL_FIELDS = (*FLOAT_FIELDS, "stages", "engines", "drag_iterations", "binding_code",
              "spacefaring")


def logfloat(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Floats spread evenly in log10 between ``lo`` and ``hi``, plus both ends."""
    return st.one_of(st.just(lo), st.just(hi),
                     st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e))


ONE_PLUS = float(np.nextafter(1.0, 2.0))

# --- the whole documented domain and its edges ------------------------------------------------

DOMAIN = st.fixed_dictionaries({
    "structural_fraction": st.one_of(
        logfloat(1e-9, 1e-2),
        st.floats(0.01, 0.99),
        st.floats(1e-12, 1e-2).map(lambda d: 1.0 - d),
        st.just(float(np.nextafter(1.0, 0.0))),
    ),
    "isp_upper": logfloat(0.1, 1e5),
    "isp_lower": logfloat(0.1, 1e5),
    "drag_coefficient": st.one_of(st.just(0.0), logfloat(1e-3, 10.0)),
    "stage_reliability": st.one_of(st.just(1.0), st.floats(0.0, 1.0, exclude_min=True),
                                   logfloat(1e-6, 1e-2)),
    "thrust_to_weight": st.one_of(
        st.just(ONE_PLUS),
        st.floats(1e-15, 1e-3).map(lambda d: 1.0 + d),
        st.floats(1.001, 10.0),
    ),
    "pump_pressure_rise": logfloat(0.1, 1e3),
    "mass_radius_exponent": st.floats(0.0, 0.5, exclude_min=True, exclude_max=True),
    "payload_mass": logfloat(1.0, 1e5),
    "max_stages": st.integers(1, 200).map(float),
})
MASS = logfloat(0.01, 100.0)
PRESSURE = st.one_of(st.just(0.0), st.just(1000.0), logfloat(1e-3, 1e3))
STAGING = st.sampled_from(["reliability", "idealized"])

# --- a box of sensible vehicles (reference comparisons stay inside float64) --------------------

SENSIBLE = st.fixed_dictionaries({
    "structural_fraction": st.floats(0.01, 0.5),
    "isp_upper": st.floats(150.0, 1000.0),
    "isp_lower": st.floats(150.0, 1000.0),
    "drag_coefficient": st.floats(0.0, 2.0),
    "stage_reliability": st.floats(0.3, 1.0),
    "thrust_to_weight": st.floats(1.05, 5.0),
    "pump_pressure_rise": st.floats(10.0, 500.0),
    "mass_radius_exponent": st.floats(0.05, 0.45),
    "payload_mass": logfloat(1.0, 1e5),
    "max_stages": st.integers(1, 200).map(float),
})

# --- the default priors (priors/default.toml): eight uniforms ---------------------------------

DEFAULT_BOX = {
    "structural_fraction": (0.06, 0.14), "isp_upper": (420.0, 465.0),
    "isp_lower": (300.0, 360.0), "drag_coefficient": (0.15, 0.5),
    "stage_reliability": (0.90, 0.995), "thrust_to_weight": (1.2, 2.0),
    "pump_pressure_rise": (70.0, 200.0), "mass_radius_exponent": (0.26, 0.28),
}
DEFAULT_PRIOR = st.fixed_dictionaries({k: st.floats(lo, hi) for k, (lo, hi) in DEFAULT_BOX.items()})


def scalar(sol, name):
    return np.asarray(getattr(sol, name)).item()


def check_vehicle(sol, p: Params):
    """Invariants of one solved vehicle (any input inside the domain)."""
    for name in FLOAT_FIELDS:
        v = scalar(sol, name)
        assert not math.isnan(v), name
        assert v >= 0.0, (name, v)
    m0 = scalar(sol, "launch_mass")
    pay = float(p.payload_mass)
    assert m0 > pay or math.isinf(m0), (m0, pay)
    code = scalar(sol, "binding_code")
    n = scalar(sol, "stages")
    assert code in (0, 1, 2, 3)
    assert bool(np.asarray(sol.feasible).item()) == (code == 0)
    assert 0 <= n <= int(p.max_stages)
    if n == 0:  # no vehicle: an explicit flag, never a crash
        assert code == 3 and math.isinf(m0)
        assert scalar(sol, "mission_reliability") == 0.0 and scalar(sol, "engines") == -1
    if code == 3:
        assert n == 0
    if code == 0:
        assert math.isfinite(m0) and m0 <= float(p.max_launch_mass)
        assert scalar(sol, "engines") == math.ceil(scalar(sol, "engine_demand"))
        if sol.staging == "reliability":
            assert scalar(sol, "engines") <= float(p.max_engines)
        assert scalar(sol, "first_stage_mass") < m0
        log_expected = math.log(m0) - n * math.log(float(p.stage_reliability))
        expected = math.exp(log_expected) if log_expected < 709.0 else math.inf
        np.testing.assert_allclose(scalar(sol, "expected_mass"), expected, rtol=1e-12)
    if scalar(sol, "spacefaring"):
        assert code == 0
    np.testing.assert_allclose(
        scalar(sol, "delta_v"),
        scalar(sol, "escape_velocity") + scalar(sol, "gravity_loss") + scalar(sol, "drag_loss"),
        rtol=1e-12)


@PROPS
@given(kw=DOMAIN, mass=MASS, pressure=PRESSURE, staging=STAGING)
def test_whole_domain_never_raises_nan_or_negative(kw, mass, pressure, staging):
    p = Params(**kw)
    with np.errstate(all="raise"):  # numpy-side floating point errors would surface here too
        sol = solve(mass, pressure, p, staging=staging)
    check_vehicle(sol, p)


@FEW
@given(kw=DOMAIN, mass=MASS, pressure=PRESSURE, staging=STAGING)
def test_whole_domain_vectorized_invariants(kw, mass, pressure, staging):
    # the same invariants on a small grid around the drawn point (masses x pressures)
    p = Params(**kw)
    masses = np.clip(mass * np.array([0.5, 1.0, 2.0]), 0.01, 100.0)[:, None]
    pressures = np.array([0.0, pressure, min(1000.0, 10.0 * pressure)])[None, :]
    sol = solve(masses, pressures, p, staging=staging)
    for name in FLOAT_FIELDS:
        v = np.ma.getdata(getattr(sol, name))  # the kernel's arrays, under any mask
        assert not np.isnan(v).any() and (v >= 0).all(), name
    for name in NO_VEHICLE_MASKED:  # masked exactly where no vehicle exists
        assert np.array_equal(np.ma.getmaskarray(getattr(sol, name)), ~sol.buildable), name
    m0 = sol.launch_mass
    assert ((m0 > float(p.payload_mass)) | np.isinf(m0)).all()
    assert (sol.feasible == (sol.binding_code == 0)).all()
    assert (~sol.buildable <= (sol.binding_code == 3)).all()
    assert np.isfinite(m0[sol.feasible]).all()


# --- hostile parameter values --------------------------------------------------------------------


def bad_values(spec) -> list[float]:
    """Values just outside ``spec``'s domain, plus NaN and both infinities where excluded."""
    out = [math.nan]
    out.append(spec.low if spec.low_open else float(np.nextafter(spec.low, -math.inf)))
    if math.isfinite(spec.high):
        out.append(spec.high if spec.high_open else float(np.nextafter(spec.high, math.inf)))
        out.append(math.inf)
    else:
        out.append(math.inf)
    out.append(-math.inf)
    if spec.integer:
        out.append(2.5)
    return out


HOSTILE = st.sampled_from(tuple(PARAMETERS)).flatmap(
    lambda name: st.tuples(st.just(name), st.sampled_from(bad_values(PARAMETERS[name])),
                           st.integers(0, 4)))


@PROPS
@given(case=HOSTILE)
def test_out_of_domain_parameter_raises_value_error_naming_it(case):
    name, bad, where = case
    good = PARAMETERS[name].nominal
    values = np.full(5, good)
    values[where] = bad
    with pytest.raises(ValueError, match=rf"^{name} must lie in"):
        Params(**{name: values})
    with pytest.raises(ValueError, match=rf"^{name} must lie in"):
        Params(**{name: bad})


@PROPS
@given(which=st.sampled_from(["planet_mass", "surface_pressure"]),
       bad=st.sampled_from([math.nan, math.inf, -math.inf, -1.0, -1e-300]),
       where=st.integers(0, 3), use_ceiling=st.booleans())
def test_out_of_domain_mass_or_pressure_raises_value_error_naming_it(which, bad, where,
                                                                     use_ceiling):
    mass = np.array([1.0, 2.0, 5.0, 10.0])
    pressure = np.array([0.0, 0.1, 1.0, 10.0])
    if which == "planet_mass":
        if use_ceiling:  # the ceiling has no planet-mass input, only a search range
            with pytest.raises(ValueError, match="mass_range"):
                ceiling(1.0, mass_range=(bad, 10.0))
            return
        mass[where] = bad
    else:
        pressure[where] = bad
    with pytest.raises(ValueError, match=rf"^{which} must lie in"):
        if use_ceiling:
            ceiling(pressure)
        else:
            solve(mass, pressure)
    if which == "planet_mass":
        with pytest.raises(ValueError, match=r"^planet_mass must lie in"):
            solve(0.0, 1.0)


def test_non_numeric_values_raise_value_error_naming_the_parameter():
    with pytest.raises(ValueError, match="^isp_upper: expected a number"):
        Params(isp_upper="fast")
    with pytest.raises(ValueError, match="^surface_pressure: expected a number"):
        solve(1.0, "1 bar")
    with pytest.raises(ValueError, match="staging must be one of"):
        solve(1.0, 1.0, staging="optimal")


# --- physics properties ----------------------------------------------------------------------


@PROPS
@given(kw=DOMAIN, mass=logfloat(0.01, 50.0), ratio=st.floats(1.0001, 2.0), staging=STAGING)
def test_expected_mass_grows_with_planet_mass_without_atmosphere(kw, mass, ratio, staging):
    """At P = 0 (no drag) dv = v_esc + dv_grav grows with mass for beta < 1/2, and the optimum
    m0 R_s^-n* is the minimum over n of functions increasing in dv: strictly larger at the
    heavier planet, other inputs equal, whenever a vehicle exists at the heavier one."""
    p = Params(**kw)
    heavy = min(mass * ratio, 100.0)
    assume(heavy > mass * 1.0001)
    s1, s2 = solve(mass, 0.0, p, staging=staging), solve(heavy, 0.0, p, staging=staging)
    assert scalar(s2, "delta_v") > scalar(s1, "delta_v")
    if scalar(s2, "stages") > 0:  # a vehicle exists at the heavier planet, so also at the lighter
        assert scalar(s1, "stages") > 0
        e1, e2 = scalar(s1, "expected_mass"), scalar(s2, "expected_mass")
        if staging == "idealized":
            e1, e2 = scalar(s1, "launch_mass"), scalar(s2, "launch_mass")
        assert e2 > e1 or (math.isinf(e1) and math.isinf(e2))


@PROPS
@given(kw=DEFAULT_PRIOR, mass=st.floats(0.1, 100.0), ratio=st.floats(1.0001, 3.0),
       pressure=st.floats(0.0, 1.0))
def test_expected_mass_grows_with_planet_mass_on_the_default_priors(kw, mass, ratio, pressure):
    """With an atmosphere the drag loss scales as P / g (the scale height shrinks on heavier
    planets), so growth is not universal: at 10 bar it fails near 0.1 Earth masses and at
    100 bar for a quarter of pairs. Asserted here on the default-prior box, 0 <= P <= 1 bar,
    0.1-100 Earth masses, for vehicles that exist at both masses."""
    p = Params(**kw)
    heavy = min(mass * ratio, 100.0)
    assume(heavy > mass * 1.0001)
    s1, s2 = solve(mass, pressure, p), solve(heavy, pressure, p)
    assume(scalar(s1, "stages") > 0 and scalar(s2, "stages") > 0)
    assert scalar(s2, "expected_mass") > scalar(s1, "expected_mass")


@PROPS
@given(kw=DOMAIN, mass=MASS, factor=logfloat(1e-3, 1e3), staging=STAGING)
def test_launch_mass_is_proportional_to_payload_without_atmosphere(kw, mass, factor, staging):
    p = Params(**kw)
    pay2 = float(np.clip(float(p.payload_mass) * factor, 1.0, 1e5))
    s1 = solve(mass, 0.0, p, staging=staging)
    s2 = solve(mass, 0.0, p.replace(payload_mass=pay2), staging=staging)
    n1, n2 = scalar(s1, "stages"), scalar(s2, "stages")
    m1, m2 = scalar(s1, "launch_mass"), scalar(s2, "launch_mass")
    assert (n1 == 0) == (n2 == 0)
    if n1 == 0:
        assert math.isinf(m1) and math.isinf(m2)
        return
    assume(math.isfinite(m1) and math.isfinite(m2))  # log m0 beyond 709: overflow (see report)
    ratio = pay2 / float(p.payload_mass)
    np.testing.assert_allclose(m2 / m1, ratio, rtol=1e-12)
    if n1 == n2:
        np.testing.assert_allclose(
            scalar(s2, "first_stage_mass") / scalar(s1, "first_stage_mass"), ratio, rtol=1e-12)
    elif staging == "reliability":  # only a tie of m0 R_s^-n between two n may flip with the
        # payload (idealized: a tie of m0, already checked above)
        np.testing.assert_allclose(scalar(s2, "expected_mass") / scalar(s1, "expected_mass"),
                                   ratio, rtol=1e-12)
    assert scalar(s1, "drag_loss") == 0.0 == scalar(s2, "drag_loss")


DRAG_RTOL = 2e-6  # twice the drag fixed point's convergence tolerance (reference.DRAG_RTOL)


@PROPS
@given(kw=SENSIBLE, mass=logfloat(0.01, 100.0), p1=logfloat(1e-3, 1e3),
       factor=st.floats(1.001, 10.0), staging=STAGING)
def test_drag_loss_grows_with_pressure_at_the_same_stage_count(kw, mass, p1, factor, staging):
    """For a fixed stage count the self-consistent drag D solves D = q(P, C_d) m1(D)^(2/3) /
    m0(D) with q proportional to P C_d and the right side falling in D, so D grows with P and
    with C_d. Asserted when both solutions use the same n* (a step of n* can lower the drag),
    up to the fixed point's tolerance; the drag loss is 0 at P = 0 or C_d = 0."""
    p = Params(**kw)
    p2 = min(p1 * factor, 1000.0)
    s1, s2 = solve(mass, p1, p, staging=staging), solve(mass, p2, p, staging=staging)
    assume(scalar(s1, "stages") > 0 and scalar(s1, "stages") == scalar(s2, "stages"))
    d1, d2 = scalar(s1, "drag_loss"), scalar(s2, "drag_loss")
    assert d2 >= d1 * (1.0 - DRAG_RTOL)
    if float(p.drag_coefficient) == 0.0:
        assert d1 == 0.0 == d2
    # (d1 > 0 is not asserted: for a 1e200 kg vehicle the drag is below the resolution of dv)
    assert scalar(solve(mass, 0.0, p, staging=staging), "drag_loss") == 0.0


@PROPS
@given(kw=SENSIBLE, mass=logfloat(0.01, 100.0), pressure=logfloat(1e-3, 1e3),
       factor=st.floats(1.001, 10.0), staging=STAGING)
def test_drag_loss_grows_with_drag_coefficient_at_the_same_stage_count(kw, mass, pressure,
                                                                       factor, staging):
    p = Params(**{**kw, "drag_coefficient": max(kw["drag_coefficient"], 1e-3)})
    q = p.replace(drag_coefficient=float(p.drag_coefficient) * factor)
    s1, s2 = solve(mass, pressure, p, staging=staging), solve(mass, pressure, q, staging=staging)
    assume(scalar(s1, "stages") > 0 and scalar(s1, "stages") == scalar(s2, "stages"))
    d1, d2 = scalar(s1, "drag_loss"), scalar(s2, "drag_loss")
    assert d2 >= d1 * (1.0 - DRAG_RTOL)


# --- scalar, array and broadcast grid ------------------------------------------------------------


@FEW
@given(sets=st.lists(DOMAIN, min_size=1, max_size=4), masses=st.lists(MASS, min_size=1,
       max_size=3), pressures=st.lists(PRESSURE, min_size=1, max_size=3), staging=STAGING)
def test_scalar_call_equals_array_and_broadcast_grid(sets, masses, pressures, staging):
    """Element (i, j, k) of a (masses, pressures, parameter sets) grid, the k-th element of a
    1-D call and the scalar call agree bit for bit (no state leaks between elements)."""
    k = len(sets)
    arr = {name: np.array([s[name] for s in sets]) for name in sets[0]}
    grid = solve(np.array(masses)[:, None, None], np.array(pressures)[None, :, None],
                 Params(**{n: v[None, None, :] for n, v in arr.items()}), staging=staging)
    assert grid.shape == (len(masses), len(pressures), k)
    for i, m in enumerate(masses):
        for j, pr in enumerate(pressures):
            line = solve(m, pr, Params(**arr), staging=staging)
            assert line.shape == (k,)
            for q in range(k):
                one = solve(m, pr, Params(**sets[q]), staging=staging)
                for name in ALL_FIELDS:  # the kernel's values, and the masks over them
                    a = np.asarray(getattr(one, name)).item()
                    li, gr = getattr(line, name), getattr(grid, name)
                    assert np.array_equal(a, np.ma.getdata(li)[q], equal_nan=True), name
                    assert np.array_equal(a, np.ma.getdata(gr)[i, j, q], equal_nan=True), name
                    masked = np.ma.getmaskarray(getattr(one, name)).item()
                    assert masked == np.ma.getmaskarray(li)[q], name
                    assert masked == np.ma.getmaskarray(gr)[i, j, q], name


# --- the optimizer against the brute-force scalar reference -------------------------------------


# Two drag-dominated vehicles (a 0.01 Earth-mass planet under 1000 bar) where the drag iteration
# does not converge and the fallback sizes every stage count at its own self-consistent drag.
# Their self-consistent vehicles sit at the buildability edge of their upper stages (1 - eps E
# of 7e-16 for the single-stage one of the first case, 3e-7 for the second): log m0 changes by
# 1 / (c (1 - eps E)) per m/s of drag there, so a bisection stopped at 1e-13 of the drag had left
# the first case's one-stage vehicle 47 times too light (5.9e14 kg; 2.8e16 kg at its own drag, in
# 60-digit arithmetic), and the reference chose it (1 stage, 1.07e15 kg expected mass, where 5
# stages and 1.10e15 kg are right). Both paths now bisect the drag to adjacent floats.
_EDGE_FALLBACK = dict(
    kw={"structural_fraction": 0.04796140527156008, "isp_upper": 151.0, "isp_lower": 246.0,
        "drag_coefficient": 1.091920686217968, "stage_reliability": 0.546875,
        "thrust_to_weight": 5.0, "pump_pressure_rise": 10.0,
        "mass_radius_exponent": 0.15212880697233833, "payload_mass": 1.0, "max_stages": 5.0},
    mass=0.01, pressure=1000.0, staging="reliability")
_EDGE_FALLBACK_2 = dict(
    kw={"structural_fraction": 0.5, "isp_upper": 150.0, "isp_lower": 151.0,
        "drag_coefficient": 1.0, "stage_reliability": 1.0, "thrust_to_weight": 2.0,
        "pump_pressure_rise": 10.0, "mass_radius_exponent": 0.25, "payload_mass": 1.0,
        "max_stages": 3.0},
    mass=0.01, pressure=1000.0, staging="reliability")


@settings(PROPS, max_examples=150)
@given(kw=SENSIBLE, mass=logfloat(0.01, 100.0), pressure=PRESSURE, staging=STAGING)
@example(**_EDGE_FALLBACK)
@example(**_EDGE_FALLBACK_2)
def test_stage_count_is_the_global_minimum_of_the_reference_scan(kw, mass, pressure, staging):
    """sfuq.reference.solve_one sizes every n = 1..max_stages at each drag pass (the brute-force
    scan, drag coupling included); the kernel's certified search must pick the same n* and the
    same launch mass (rtol 1e-9)."""
    p = Params(**kw)
    sol = solve(mass, pressure, p, staging=staging)
    ref = solve_one(mass, pressure, p, staging=staging)
    assert scalar(sol, "stages") == ref["stages"]
    assert scalar(sol, "binding_code") == ("none", "engines", "launch_mass",
                                           "staging").index(ref["binding"])
    if ref["stages"] == 0:
        assert math.isinf(scalar(sol, "launch_mass"))
        return
    np.testing.assert_allclose(scalar(sol, "drag_loss"), ref["drag_loss"], rtol=1e-9, atol=1e-9)
    # rtol 1e-9, widened only next to the buildability edge eps E -> 1 of a stage, where
    # d log m0 / d dv >= 1 / (n c (1 - eps E)) turns a last-bit difference of dv into a large one
    # of m0 (seen: 1 - eps E = 3e-14, m0 = 5e14 kg, 4.6% apart; both are correct to float64);
    # the nearest stage to the edge sets it: the bottom one, or the upper ones when
    # Isp_u < Isp_l
    n, dv = ref["stages"], ref["delta_v"]
    edge = 0.0  # largest 1 / (c (1 - eps E)) over the stages [s/m]
    for isp in ((kw["isp_upper"],) if n <= 2 else (kw["isp_upper"], kw["isp_lower"])):
        c = isp * 9.80665
        u = dv / n / c
        # 1 - eps E as the paths compute it; eps E carries a rounding error of about
        # (1 + u) 2^-53, so no margin is resolved below that
        margin = max(1.0 - kw["structural_fraction"] * math.exp(u), (1.0 + u) * 2.0**-53)
        edge = max(edge, 1.0 / (c * margin))
    rtol = 1e-9 + 1e-13 * dv * edge
    assert bool(scalar(sol, "drag_converged")) == ref["drag_converged"]
    if not ref["drag_converged"]:
        # settled by the fallback: both paths bisect the self-consistent drag to adjacent floats
        # of it and may stop a few last bits apart; m0 amplifies that by d log m0 / d log dv
        rtol += 1e-12 * dv * edge
    np.testing.assert_allclose(scalar(sol, "launch_mass"), ref["launch_mass"], rtol=rtol)


# --- the ceiling against a brute-force fine grid --------------------------------------------------

GRID_STEP = 0.002  # [Earth masses]


@settings(PROPS, max_examples=30)
@given(kw=DEFAULT_PRIOR, pressure=st.one_of(st.sampled_from([0.0, 0.1, 1.0, 10.0]),
                                            st.floats(0.0, 10.0)),
       staging=STAGING)
def test_ceiling_agrees_with_a_fine_grid_scan(kw, pressure, staging):
    """The returned ceiling c is the first crossing: every planet mass of a 0.002 Earth-mass
    grid from the lower search bound up to c - tol is feasible, c - tol is feasible and c is
    not. A censored ceiling (inf) is feasible on the whole grid up to the upper bound."""
    p = Params(**kw)
    c = ceiling(pressure, p, staging=staging)
    cm = float(c.mass)
    lo, hi = MASS_SEARCH_RANGE
    tol = CEILING_TOL
    top = hi if math.isinf(cm) else cm - tol
    grid = np.arange(lo, top, GRID_STEP)
    sol = solve(grid, pressure, p, staging=staging)
    first_bad = np.flatnonzero(~sol.feasible)
    assert first_bad.size == 0, (cm, grid[first_bad[:3]])
    if math.isinf(cm):
        assert bool(solve(hi, pressure, p, staging=staging).feasible)
        assert int(c.binding_code) == 0
        return
    at = solve(cm, pressure, p, staging=staging)
    assert not bool(at.feasible)
    assert int(at.binding_code) == int(c.binding_code)
    if cm > lo:
        assert bool(solve(cm - tol, pressure, p, staging=staging).feasible)


@settings(PROPS, max_examples=30)
@given(sets=st.lists(DEFAULT_PRIOR, min_size=1, max_size=4),
       pressures=st.lists(st.floats(0.0, 10.0), min_size=1, max_size=3), staging=STAGING)
def test_ceiling_scalar_equals_array_and_broadcast_grid(sets, pressures, staging):
    """The ceiling search keeps state between evaluations (warm starts of the drag iteration):
    none may leak from one element of a grid to the next."""
    arr = {name: np.array([s[name] for s in sets]) for name in sets[0]}
    grid = ceiling(np.array(pressures)[:, None], Params(**{n: v[None, :] for n, v in arr.items()}),
                   staging=staging)
    for j, pr in enumerate(pressures):
        line = ceiling(pr, Params(**arr), staging=staging)
        for q, kw in enumerate(sets):
            one = ceiling(pr, Params(**kw), staging=staging)
            assert float(one.mass) == line.mass[q] == grid.mass[j, q]
            assert int(one.binding_code) == line.binding_code[q] == grid.binding_code[j, q]


# --- a vehicle beyond float64 -----------------------------------------------------------------


def test_vehicle_whose_launch_mass_overflows_is_flagged_like_the_reference():
    # Isp 1.5 s: m0 = m_pay exp(dv / (Isp g0)) ... is about e^800 kg, beyond float64
    p = Params(isp_upper=1.5, isp_lower=1.5, structural_fraction=1e-3, drag_coefficient=0.0,
               stage_reliability=1.0, max_stages=200)
    sol = solve(1.0, 0.0, p)
    ref = solve_one(1.0, 0.0, p)
    assert ref["stages"] == 0 and ref["binding"] == "staging"
    assert math.isinf(scalar(sol, "launch_mass"))
    assert scalar(sol, "stages") == ref["stages"]
    assert scalar(sol, "binding_code") == 3
