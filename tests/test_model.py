"""The coupled model: shapes, domain errors, the fast kernel against the scalar reference path,
the global optimality of the stage choice, the drag fixed point and infeasible vehicles."""

import math

import numpy as np
import pandas as pd
import pytest

from sfuq import _kernel, atmosphere, geophysics, planet
from sfuq.model import NO_VEHICLE_MASKED, Params, solve
from sfuq.params import PARAMETERS
from sfuq.reference import DRAG_RTOL, solve_one
from sfuq.staging import optimize_stages

WIDE = dict(
    structural_fraction=(0.03, 0.3), isp_upper=(250.0, 480.0), isp_lower=(250.0, 480.0),
    drag_coefficient=(0.0, 1.0), stage_reliability=(0.8, 1.0), thrust_to_weight=(1.05, 3.0),
    pump_pressure_rise=(50.0, 250.0), mass_radius_exponent=(0.2, 0.35),
)


def random_inputs(n, seed, log_payload=(0.0, 5.0), log_mass=(-1.5, 2.0), log_pressure=(-3, 2.5)):
    """Random parameter sets over a wide box (beyond the default priors) [units of Params]."""
    rng = np.random.default_rng(seed)
    kw = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in WIDE.items()}
    kw["payload_mass"] = 10 ** rng.uniform(*log_payload, n)
    mass = 10 ** rng.uniform(*log_mass, n)
    pressure = 10 ** rng.uniform(*log_pressure, n)
    return Params(**kw), mass, pressure, kw


def element(params, kw, i):
    """Scalar parameter mapping of element i, for the reference path."""
    return {name: (kw[name][i] if name in kw else getattr(params, name))
            for name in Params.names()}


# --- shapes and broadcasting ------------------------------------------------------------------

def test_scalar_call_gives_zero_dimensional_arrays():
    sol = solve(1.0, 1.0)
    assert sol.shape == ()
    assert sol.launch_mass.shape == () and sol.stages.shape == ()
    assert str(sol.binding) == "none"


def test_broadcast_grid_shape_and_elements_match_scalar_calls():
    eps = np.array([0.08, 0.10, 0.12])[:, None, None]
    masses = np.array([0.5, 2.0, 10.0, 14.0])[None, :, None]
    pressures = np.array([0.1, 10.0])
    p = Params(structural_fraction=eps, thrust_to_weight=1.6)
    sol = solve(masses, pressures, p)
    assert sol.shape == (3, 4, 2)
    for i, j, k in [(0, 0, 0), (1, 2, 1), (2, 3, 0), (2, 1, 1)]:
        one = solve(float(masses[0, j, 0]), float(pressures[k]),
                    Params(structural_fraction=float(eps[i, 0, 0]), thrust_to_weight=1.6))
        for name in ("launch_mass", "drag_loss", "engine_demand", "stages", "binding_code"):
            assert getattr(sol, name)[i, j, k] == getattr(one, name), name


def test_array_call_equals_scalar_calls():
    p, m, pr, kw = random_inputs(50, seed=3, log_mass=(-0.5, 1.3), log_pressure=(-1, 1))
    sol = solve(m, pr, p)
    for i in range(0, 50, 7):
        one = solve(m[i], pr[i], Params(**{k: v[i] for k, v in kw.items()}))
        assert one.launch_mass == sol.launch_mass[i]
        assert one.stages == sol.stages[i]


def test_strided_reversed_and_read_only_inputs_give_the_contiguous_results():
    """Columns of a sample matrix, reversed views, a transposed grid and read-only arrays are
    laid out for the kernel without copies (or copied when they must be) and change nothing."""
    rng = np.random.default_rng(11)
    x = np.column_stack([rng.uniform(0.06, 0.12, 40), rng.uniform(250.0, 300.0, 40),
                         rng.uniform(0.5, 12.0, 40)])
    masses = x[:, 2]
    eps = x[::-1, 0]                      # negative stride: copied
    locked = x[:, 1].copy()
    locked.setflags(write=False)          # read-only: passed as it is
    pressure = np.array([[0.3, 1.0, 4.0]]).T  # (3, 1) against (40,)
    sol = solve(masses, pressure, Params(structural_fraction=eps, isp_lower=locked))
    ref = solve(masses.copy(), pressure.copy(),
                Params(structural_fraction=eps.copy(), isp_lower=locked.copy()))
    assert sol.shape == (3, 40)
    for name in ("launch_mass", "drag_loss", "stages", "engines", "binding_code", "spacefaring"):
        assert np.array_equal(getattr(sol, name), getattr(ref, name)), name
    grid = solve(masses[:, None], pressure.T, Params(structural_fraction=eps[:, None]))
    grid_t = solve(masses[:, None].T, pressure, Params(structural_fraction=eps[None, :]))
    assert np.array_equal(grid.launch_mass.T, grid_t.launch_mass)


def test_a_vehicle_does_not_depend_on_its_neighbours():
    """The kernel reuses one work array across the vehicles of a call (bounds, stored sizings,
    the parameter terms): a vehicle's result must not depend on which vehicles came before it.
    Wide random inputs, solved in one call, in a shuffled order, and one at a time."""
    p, m, pr, kw = random_inputs(20000, seed=8, log_pressure=(-2, 2))
    sol = solve(m, pr, p)
    perm = np.random.default_rng(1).permutation(len(m))
    shuffled = solve(m[perm], pr[perm], Params(**{k: v[perm] for k, v in kw.items()}))
    for name in ("launch_mass", "drag_loss", "stages", "engines", "drag_iterations"):
        np.testing.assert_array_equal(getattr(sol, name)[perm], getattr(shuffled, name), name)
    for i in range(0, len(m), 97):
        one = solve(m[i], pr[i], Params(**{k: v[i] for k, v in kw.items()}))
        assert one.launch_mass == sol.launch_mass[i] and one.stages == sol.stages[i], i


def test_solution_inputs_are_read_only_copies_on_the_grid():
    masses = np.array([1.0, 2.0, 4.0])
    pressures = np.array([[0.5], [2.0]])
    sol = solve(masses, pressures)
    assert sol.planet_mass.shape == sol.surface_pressure.shape == (2, 3)
    assert np.array_equal(sol.planet_mass, np.broadcast_to(masses, (2, 3)))
    assert np.array_equal(sol.surface_pressure, np.broadcast_to(pressures, (2, 3)))
    assert not np.shares_memory(sol.planet_mass, masses)
    assert not sol.planet_mass.flags.writeable and not sol.surface_pressure.flags.writeable
    masses[0] = 9.0  # the caller's array is theirs
    assert sol.planet_mass[0, 0] == 1.0
    assert list(sol.to_frame()["surface_pressure"]) == [0.5] * 3 + [2.0] * 3


def test_kernel_inputs_are_read_only_views_without_copies():
    """The kernel reads a column of a sample matrix given as planet mass, and the private
    copies a Params holds, where they are: no contiguous copy of either."""
    from sfuq.model import prepare_inputs

    x = np.random.default_rng(2).uniform(0.06, 0.12, (100, 4))
    p = Params(structural_fraction=x[:, 3])
    masses = 10.0 * x[:, 1:3]
    inputs, shape, kshape, strides = prepare_inputs(masses[:, 0], 1.0, p)
    eps = inputs[2]
    assert np.shares_memory(eps, p.structural_fraction) and not np.shares_memory(eps, x)
    assert np.shares_memory(inputs[0], masses) and not inputs[0].flags.writeable
    assert shape == (100,) and strides[0, 0] == 2 and strides[2, 0] == 1
    assert strides[1, 0] == 0
    assert np.array_equal(eps[strides[2, 0] * np.arange(100)], x[:, 3])
    assert np.array_equal(inputs[0][strides[0, 0] * np.arange(100)], masses[:, 0])
    assert all(not a.flags.writeable for a in inputs)


def test_to_frame_is_tidy():
    sol = solve(np.array([1.0, 10.0, 30.0]), 1.0)
    df = sol.to_frame()
    assert isinstance(df, pd.DataFrame) and len(df) == 3
    assert {"planet_mass", "launch_mass", "stages", "engines", "feasible", "binding",
            "spacefaring", "drag_fraction"} <= set(df.columns)
    assert list(df["binding"]) == ["none", "none", "engines"]


# --- domain errors ----------------------------------------------------------------------------

@pytest.mark.parametrize("name, bad", [
    ("thrust_to_weight", 1.0), ("thrust_to_weight", 0.5), ("structural_fraction", 0.0),
    ("structural_fraction", 1.0), ("stage_reliability", 1.2), ("isp_upper", -3.0),
    ("pump_efficiency", 0.0), ("max_stages", 2.5), ("payload_mass", np.nan),
    ("isp_lower", np.inf),
])
def test_params_outside_domain_raise_naming_the_parameter(name, bad):
    with pytest.raises(ValueError) as err:
        Params(**{name: np.array([PARAMETERS[name].nominal, bad, bad])})
    msg = str(err.value)
    assert name in msg and PARAMETERS[name].domain in msg and "2 of 3" in msg


@pytest.mark.parametrize("mass, pressure, name", [
    (-1.0, 1.0, "planet_mass"), (0.0, 1.0, "planet_mass"), (np.nan, 1.0, "planet_mass"),
    (1.0, -0.1, "surface_pressure"), (1.0, np.inf, "surface_pressure"),
])
def test_mass_and_pressure_outside_domain_raise(mass, pressure, name):
    with pytest.raises(ValueError, match=name):
        solve(mass, pressure)


def test_unknown_staging_rule_raises():
    with pytest.raises(ValueError, match="staging"):
        solve(1.0, 1.0, staging="cheapest")


# --- the fast kernel against the readable reference path ---------------------------------------

@pytest.mark.parametrize("staging, n, seed", [("reliability", 150, 11), ("idealized", 40, 12)])
def test_kernel_matches_reference_path(staging, n, seed):
    p, m, pr, kw = random_inputs(n, seed)
    sol = solve(m, pr, p, staging=staging)
    ties = 0
    for i in range(n):
        ref = solve_one(m[i], pr[i], element(p, kw, i), staging)
        if ref["stages"] != sol.stages[i]:
            # without the reliability penalty m0(n) flattens out at large n: two stage counts
            # tie to the last bits (log-domain sums vs products), and each can start its own
            # self-consistent drag path; the two vehicles must still agree closely
            ties += 1
            assert staging == "idealized" and ref["stages"] > 100, i
            assert abs(ref["stages"] - sol.stages[i]) <= 2, i
            assert math.isclose(ref["launch_mass"], sol.launch_mass[i], rel_tol=1e-3), i
            continue
        assert ref["binding"] == sol.binding[i], i
        if ref["engine_demand"] < 1e12:  # beyond that, ceil() sees the last bits of m0
            assert ref["engines"] == sol.engines[i], i
        for name in ("launch_mass", "first_stage_mass", "engine_demand", "drag_loss",
                     "delta_v", "expected_mass", "mission_reliability"):
            assert math.isclose(ref[name], getattr(sol, name)[i],
                                rel_tol=1e-9, abs_tol=1e-12), (i, name)
    assert ties <= n // 10


def test_stage_choice_is_the_global_minimum_at_the_converged_budget():
    """n* from the certified search equals a brute-force argmin over n = 1..200 of m0 R_s^-n at
    the same delta-v (the budget the vehicle was sized for)."""
    rng = np.random.default_rng(5)
    n = 20000
    kw = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in WIDE.items()}
    p = Params(**kw)
    sol = solve(10 ** rng.uniform(-1, 1.5, n), 10 ** rng.uniform(-2, 1.5, n), p)
    # vehicles settled by the fallback (iteration cap) are sized at their own drag instead
    ok = (sol.stages > 0) & sol.drag_converged
    assert ok.mean() > 0.9
    n_bf, m0_bf = optimize_stages(sol.delta_v[ok], kw["structural_fraction"][ok],
                                  kw["isp_upper"][ok], kw["isp_lower"][ok], 1000.0,
                                  kw["stage_reliability"][ok], 200)
    np.testing.assert_array_equal(sol.stages[ok], n_bf)
    np.testing.assert_allclose(sol.launch_mass[ok], m0_bf, rtol=1e-9)


def test_idealized_choice_minimizes_launch_mass_alone():
    dv_sol = solve(np.array([1.0, 5.0, 10.0]), 0.0, staging="idealized")
    n_bf, m0_bf = optimize_stages(dv_sol.delta_v, staging="idealized")
    np.testing.assert_array_equal(dv_sol.stages, n_bf)
    np.testing.assert_allclose(dv_sol.launch_mass, m0_bf, rtol=1e-10)


# --- the drag fixed point ---------------------------------------------------------------------

def test_drag_loss_is_self_consistent_with_the_vehicle():
    p, m, pr, kw = random_inputs(3000, seed=21, log_pressure=(-2, 2))
    sol = solve(m, pr, p)
    ok = sol.stages > 0
    again = atmosphere.drag_loss(sol.launch_mass[ok], sol.first_stage_mass[ok], pr[ok],
                                 sol.surface_gravity[ok], kw["drag_coefficient"][ok],
                                 kw["thrust_to_weight"][ok], kw["structural_fraction"][ok])
    np.testing.assert_allclose(again, sol.drag_loss[ok], rtol=5 * DRAG_RTOL, atol=1e-12)


def test_closed_form_drag_integral_agrees_with_the_paper_sum():
    rel = abs(atmosphere.DRAG_INTEGRAL_PAPER / atmosphere.DRAG_INTEGRAL_EXACT - 1.0)
    assert rel < 1e-3  # docs/model.md: well under 0.1% of dv_drag
    assert rel > 1e-5  # they are different quadratures
    # and the sum really is the paper's: dh = 0.01 H up to 10 H
    x = np.linspace(0.0, 10.0, 100001)
    assert abs(np.trapezoid(np.exp(-x) * np.sqrt(x), x) / atmosphere.DRAG_INTEGRAL_EXACT - 1) < 1e-5


def test_closed_form_drag_integral_is_the_lower_incomplete_gamma_function():
    """DRAG_INTEGRAL_EXACT (written with math.erf, so that the model imports no scipy) is
    gamma(3/2) P(3/2, 10) as scipy computes it, to the last bits of a double."""
    from scipy.special import gamma, gammainc

    k = atmosphere.DRAG_INTEGRAL_EXACT
    ref = float(gamma(1.5) * gammainc(1.5, atmosphere.DRAG_INTEGRAL_TOP))
    assert abs(k - ref) <= 2 * math.ulp(ref)
    assert atmosphere.drag_integral("exact") == k


def test_no_pressure_means_no_drag_and_launch_mass_linear_in_payload():
    payloads = np.array([1.0, 1000.0, 45000.0, 1.0e5])
    sol = solve(6.0, 0.0, Params(payload_mass=payloads))
    assert np.all(sol.drag_loss == 0.0) and np.all(sol.stages == sol.stages[0])
    np.testing.assert_allclose(sol.launch_mass / payloads, sol.launch_mass[0] / payloads[0],
                               rtol=1e-12)


def test_non_converging_drag_iteration_is_settled_self_consistently():
    """At drag losses of km/s the paper's iteration oscillates; the fallback sizes each stage
    count at its own self-consistent drag, identically in the kernel and the reference."""
    p = Params(drag_coefficient=1.0, thrust_to_weight=1.05, structural_fraction=0.08)
    mass, pressure = 0.05, 300.0
    sol = solve(mass, pressure, p)
    ref = solve_one(mass, pressure, p)
    assert not sol.drag_converged
    assert ref["stages"] == sol.stages and ref["binding"] == sol.binding
    assert math.isclose(ref["launch_mass"], float(sol.launch_mass), rel_tol=1e-9)
    again = atmosphere.drag_loss(sol.launch_mass, sol.first_stage_mass, pressure,
                                 sol.surface_gravity, 1.0, 1.05, 0.08)
    assert math.isclose(float(again), float(sol.drag_loss), rel_tol=1e-9)


def test_fallback_keeps_a_drag_below_the_resolution_of_delta_v():
    """A 1e72 kg vehicle (eps = 0.5, Isp = 150 s, 77 stages) has a drag loss of 1e-19 m/s, far
    below one ulp of its 40 km/s budget. At 200 bar the 23.6 km/s seed overshoots what can be
    built and the fallback settles the vehicle: its drag is still the vehicle's own (it was
    once reported as 0, below the 1e-19 m/s found at 100 bar by the iteration)."""
    p = Params(structural_fraction=0.5, isp_upper=150.0, isp_lower=150.0, drag_coefficient=1.0,
               stage_reliability=1.0, thrust_to_weight=2.0, max_stages=77)
    low, high = solve(100.0, 100.0, p), solve(100.0, 200.0, p)
    assert low.drag_converged and not high.drag_converged
    assert float(low.drag_loss) > 0.0
    assert float(high.drag_loss) >= float(low.drag_loss)
    assert float(high.delta_v) == float(high.escape_velocity + high.gravity_loss)
    again = atmosphere.drag_loss(high.launch_mass, high.first_stage_mass, 200.0,
                                 high.surface_gravity, 1.0, 2.0, 0.5)
    assert math.isclose(float(again), float(high.drag_loss), rel_tol=1e-12)
    ref = solve_one(100.0, 200.0, p)
    assert math.isclose(ref["drag_loss"], float(high.drag_loss), rel_tol=1e-12)


# --- infeasible vehicles and constraints ------------------------------------------------------

def test_unbuildable_vehicle_is_flagged_not_raised():
    # eps = 0.4 caps a stage at Isp g0 ln(2.5): 2.7 km/s at 300 s, so three stages reach 8 km/s,
    # enough for 0.2 Earth masses but not for 1 or 60
    sol = solve(np.array([0.2, 1.0, 60.0]), 1.0,
                Params(structural_fraction=0.4, max_stages=3, isp_upper=300.0, isp_lower=300.0))
    assert list(sol.binding) == ["none", "staging", "staging"]
    assert list(sol.buildable) == [True, False, False]
    bad = sol.binding_code == 3
    assert np.all(np.isinf(sol.launch_mass[bad])) and not np.any(sol.feasible[bad])
    assert np.all(np.isinf(sol.expected_mass[bad])) and np.all(np.isinf(sol.engine_demand[bad]))
    # no vehicle is no number: the outputs without a value are masked, so that a mean over the
    # three vehicles is the one vehicle's value (0 stages, -1 engines and 0 m/s drag used to
    # enter it); the kernel's own arrays underneath are finite
    for name in NO_VEHICLE_MASKED:
        v = getattr(sol, name)
        assert list(np.ma.getmaskarray(v)) == [False, True, True], name
        assert v.mean() == v[0] and v.count() == 1, name
        assert np.all(np.isfinite(np.ma.getdata(v))), name
    with pytest.raises(np.ma.MaskError):
        int(sol.stages[1:2])
    # and the frame shows them as missing
    df = sol.to_frame()
    assert str(df["stages"].dtype) == "Int64" and str(df["engines"].dtype) == "Int64"
    assert df["stages"].isna().tolist() == [False, True, True]
    assert df["engines"].isna().tolist() == [False, True, True]
    for name in NO_VEHICLE_MASKED:
        assert df[name].isna().sum() == 2 and df[name].mean() == df[name].iloc[0], name
    assert df["drag_iterations"].notna().all() and np.isinf(df["launch_mass"].iloc[1])


def test_to_frame_carries_the_broadcast_parameters_mass_and_pressure():
    """Rows of a broadcast over a parameter are told apart by their parameter columns; every
    row is the vehicle of its own scalar call."""
    eps = np.array([0.08, 0.10, 0.12])[:, None, None]
    masses = np.array([1.0, 10.0])[None, :, None]
    pressures = np.array([0.5, 2.0])
    sol = solve(masses, pressures, Params(structural_fraction=eps, isp_lower=340.0))
    df = sol.to_frame()
    assert len(df) == 12
    assert {"structural_fraction", "planet_mass", "surface_pressure"} <= set(df.columns)
    assert "isp_lower" not in df.columns and "isp_upper" not in df.columns  # scalars: constant
    assert not df.duplicated(["structural_fraction", "planet_mass", "surface_pressure"]).any()
    grid = np.broadcast_arrays(eps, masses, pressures)
    assert np.array_equal(df["structural_fraction"], grid[0].ravel())
    assert np.array_equal(df["planet_mass"], grid[1].ravel())
    assert np.array_equal(df["surface_pressure"], grid[2].ravel())
    for _, row in df.iloc[[0, 5, 11]].iterrows():
        one = solve(row["planet_mass"], row["surface_pressure"],
                    Params(structural_fraction=row["structural_fraction"], isp_lower=340.0))
        assert row["launch_mass"] == float(one.launch_mass)
        assert row["stages"] == int(one.stages) and row["engines"] == int(one.engines)
    every = sol.to_frame(all_parameters=True)
    assert set(Params.names()) <= set(every.columns)
    assert (every["isp_lower"] == 340.0).all() and (every["max_stages"] == 200).all()


def test_constraints_and_binding():
    sol = solve(np.array([5.0, 13.0, 30.0]), 1.0)
    assert list(sol.binding) == ["none", "engines", "engines"]
    heavy = solve(30.0, 1.0, Params(max_engines=1e9))
    assert str(heavy.binding) == "launch_mass"
    ideal = solve(np.array([13.0, 30.0]), 1.0, staging="idealized")
    assert "engines" not in set(ideal.binding)
    assert str(ideal.binding[1]) == "launch_mass"


def test_spacefaring_combines_vehicle_and_geophysics():
    masses = np.array([0.001, 0.5, 5.0, 14.0])
    sol = solve(masses, 1.0)
    plausible = geophysics.geophysics_plausible(masses)
    np.testing.assert_array_equal(sol.spacefaring, sol.feasible & plausible)
    assert list(sol.spacefaring) == [False, True, True, False]
    # the kernel's screen (decided per vehicle) against the numpy one, across the geophysical
    # boundary (about 0.083 Earth masses) and for several mass-radius exponents
    rng = np.random.default_rng(3)
    mass = np.concatenate([np.linspace(0.05, 0.15, 2001), rng.uniform(0.01, 2.0, 2000)])
    beta = rng.uniform(0.22, 0.32, mass.size)
    sol = solve(mass, 0.01, Params(mass_radius_exponent=beta))
    plausible = geophysics.geophysics_plausible(mass, beta)
    assert 0.1 < plausible.mean() < 0.9 and sol.feasible.mean() > 0.9
    np.testing.assert_array_equal(sol.spacefaring, sol.feasible & plausible)
    assert sol.spacefaring.dtype == bool and sol.drag_converged.dtype == bool


# --- a measured planet radius ------------------------------------------------------------------

def test_measured_radius_sets_gravity_and_escape_speed_by_hand():
    """Kepler-20 b (9.70 M_E, 1.868 R_E): g = G M / R^2 and v_esc = sqrt(2 G M / R) from the
    measured radius, and the gravity loss 1500 m/s sqrt(g / g0) sqrt(0.5 / (TWR - 1))."""
    G, M_E, R_E, g0 = 6.67430e-11, 5.972e24, 6.371e6, 9.80665
    mass, radius = 9.70, 1.868
    g = G * mass * M_E / (radius * R_E) ** 2
    v_esc = math.sqrt(2.0 * G * mass * M_E / (radius * R_E))
    sol = solve(mass, 1.0, planet_radius=radius)
    assert math.isclose(float(sol.surface_gravity), g, rel_tol=1e-14)
    assert math.isclose(float(sol.escape_velocity), v_esc, rel_tol=1e-14)
    assert math.isclose(float(sol.gravity_loss), 1500.0 * math.sqrt(g / g0), rel_tol=1e-14)
    # a larger radius than the model's 9.7^0.27 = 1.85 R_E: weaker gravity, a lighter vehicle
    model = solve(mass, 1.0)
    assert float(sol.surface_gravity) < float(model.surface_gravity)
    assert float(sol.launch_mass) < float(model.launch_mass)
    # sfuq.planet gives the same numbers, and the model's radius for NaN
    assert math.isclose(float(planet.surface_gravity(mass, 0.27, radius)), g, rel_tol=1e-14)
    assert math.isclose(float(planet.escape_velocity(mass, 0.27, radius)), v_esc, rel_tol=1e-14)
    assert planet.radius(mass, 0.27, np.nan) == planet.radius(mass, 0.27)


def test_with_a_measured_radius_beta_sets_only_the_geophysical_screen():
    """The mass-radius exponent no longer moves the vehicle, but still decides Ra and Rm."""
    mass = np.array([0.05, 0.07, 0.09, 0.12, 1.0, 5.0])[:, None]
    beta = np.array([0.22, 0.27, 0.32])
    sol = solve(mass, 1.0, Params(mass_radius_exponent=beta), planet_radius=1.0)
    for name in ("surface_gravity", "escape_velocity", "launch_mass", "drag_loss", "stages",
                 "engines", "binding_code"):
        out = getattr(sol, name)
        assert np.array_equal(out, np.broadcast_to(out[:, :1], out.shape)), name
    plausible = geophysics.geophysics_plausible(mass, beta)
    np.testing.assert_array_equal(sol.spacefaring, sol.feasible & plausible)
    assert plausible.any() and not plausible.all()  # the screen really varies with beta here


def test_no_radius_and_nan_radii_are_bit_identical_to_the_model_radius():
    p, m, pr, kw = random_inputs(3000, seed=31, log_pressure=(-2, 2))
    sol = solve(m, pr, p)
    for radius in (None, np.nan, np.full(m.size, np.nan)):
        again = solve(m, pr, p, planet_radius=radius)
        for name in (*_kernel.FLOAT_OUTPUTS, *_kernel.INT_OUTPUTS, "binding_code",
                     "drag_converged", "spacefaring"):
            np.testing.assert_array_equal(getattr(again, name), getattr(sol, name), name)
    assert sol.planet_radius is None and "planet_radius" not in sol.to_frame()
    # the model's own radius, given as a measurement, gives the same vehicles to rounding
    beta = kw["mass_radius_exponent"]
    same = solve(m, pr, p, planet_radius=m**beta)
    np.testing.assert_allclose(same.surface_gravity, sol.surface_gravity, rtol=1e-14)
    np.testing.assert_allclose(same.launch_mass[sol.feasible], sol.launch_mass[sol.feasible],
                               rtol=1e-9)
    assert np.mean(same.stages == sol.stages) > 0.999


def test_measured_radius_kernel_matches_reference_path():
    p, m, pr, kw = random_inputs(120, seed=41, log_mass=(-1.0, 1.3), log_pressure=(-1.5, 1.5))
    radius = 10 ** np.random.default_rng(4).uniform(-0.3, 0.45, m.size)
    radius[::7] = np.nan  # mixed: the model's radius for these
    sol = solve(m, pr, p, planet_radius=radius)
    assert np.array_equal(sol.planet_radius, radius, equal_nan=True)
    assert not sol.planet_radius.flags.writeable
    for i in range(m.size):
        ref = solve_one(m[i], pr[i], element(p, kw, i), planet_radius=radius[i])
        assert ref["stages"] == sol.stages[i], i
        assert ref["binding"] == sol.binding[i], i
        for name in ("surface_gravity", "escape_velocity", "launch_mass", "drag_loss",
                     "engine_demand"):
            assert math.isclose(ref[name], getattr(sol, name)[i], rel_tol=1e-9,
                                abs_tol=1e-12), (i, name)


def test_radius_broadcasts_like_planet_mass():
    masses = np.array([1.0, 4.0, 9.7])
    radii = np.array([1.0, 1.5, 1.868])
    grid = solve(masses, np.array([[0.1], [10.0]]), planet_radius=radii)
    assert grid.shape == (2, 3) and grid.planet_radius.shape == (2, 3)
    for j in range(3):
        one = solve(masses[j], 10.0, planet_radius=radii[j])
        assert grid.launch_mass[1, j] == one.launch_mass
    assert list(grid.to_frame()["planet_radius"]) == list(radii) * 2


@pytest.mark.parametrize("bad", [0.0, -1.0, np.inf, "big"])
def test_planet_radius_outside_domain_raises(bad):
    with pytest.raises(ValueError, match="planet_radius"):
        solve(1.0, 1.0, planet_radius=np.array([1.0, bad], dtype=object) if bad == "big"
              else np.array([1.0, bad]))


def test_geophysics_plausible_is_the_ra_and_rm_screen():
    """The log-form screen equals Ra >= 1e6 and Rm >= 50 taken from the power laws, including
    masses packed around the boundary (about 0.083 Earth masses at beta = 0.27)."""
    rng = np.random.default_rng(7)
    mass = np.concatenate([np.geomspace(1e-3, 1e3, 20001), rng.uniform(0.07, 0.1, 20000)])
    beta = rng.uniform(0.2, 0.34, mass.size)
    direct = ((geophysics.rayleigh_number(mass, beta) >= geophysics.RA_ROBUST)
              & (geophysics.magnetic_reynolds_number(mass, beta) >= geophysics.RM_ONSET))
    np.testing.assert_array_equal(geophysics.geophysics_plausible(mass, beta), direct)
    assert 0.0 < direct.mean() < 1.0


def test_geophysics_labels_and_exponents():
    assert math.isclose(float(geophysics.rayleigh_exponent(0.27)), 1.71, abs_tol=1e-12)
    assert math.isclose((0.5 + 2 * 0.27) / 3, 0.3467, abs_tol=1e-4)
    assert list(geophysics.convection_label([1e2, 1e3, 5e5, 1e6])) == [
        "none", "weak", "weak", "robust"]
    assert list(geophysics.dynamo_label([49.9, 50.0, 99.0, 100.0])) == [
        "none", "weak", "weak", "robust"]


def test_stage_lower_bound_is_below_and_close_to_the_exact_objective():
    """_phi_lower (no exp, no log) never exceeds the exact phi(n) of _stage_terms, and is within
    3e-5 per stage where u = dv_i/c < 0.6 and q = eps e^u < 0.25 (the region of the optimum for
    flown structural fractions, where the scan relies on it)."""
    from sfuq import _kernel

    rng = np.random.default_rng(11)
    m = 20000
    dv = rng.uniform(3e3, 4e4, m)
    n = rng.integers(1, 60, m)
    eps = rng.uniform(0.02, 0.3, m)
    cu = rng.uniform(380.0, 470.0, m) * 9.80665
    cl = rng.uniform(250.0, 370.0, m) * 9.80665
    log_pay = np.log(rng.uniform(10.0, 1e5, m))
    c_rel = -np.log(rng.uniform(0.85, 1.0, m))
    below = close = 0
    for i in range(m):
        log1m = math.log1p(-eps[i])
        ok, lm0, *_ = _kernel._stage_terms(dv[i], int(n[i]), eps[i], cu[i], cl[i], log_pay[i],
                                            log1m)
        lb = _kernel._phi_lower(dv[i], int(n[i]), 1.0 / n[i], eps[i], 1.0 / cu[i], 1.0 / cl[i],
                                log_pay[i], log1m, c_rel[i])
        if not ok:
            continue
        phi = lm0 + c_rel[i] * n[i]
        assert lb <= phi + 1e-12 * abs(phi), (i, lb, phi)
        below += 1
        u = dv[i] / n[i] / min(cu[i], cl[i])
        if u < 0.6 and eps[i] * math.exp(u) < 0.25:
            assert phi - lb < 3e-5 * n[i], (i, phi - lb)
            close += 1
    assert below > 5000 and close > 2000


def test_block_of_lower_bounds_equals_the_bounds_one_at_a_time():
    """The vectorized first-pass bounds (_phi_lower_block, no branch in the loop) are the scalar
    _phi_lower, unbuildable stages (inf) included, and mark their rows as bounds only."""
    from sfuq import _kernel

    rng = np.random.default_rng(5)
    for _ in range(300):
        dv = rng.uniform(3e3, 6e4)
        eps = rng.uniform(0.02, 0.5)
        icu, icl = 1.0 / (rng.uniform(150.0, 470.0, 2) * 9.80665)
        log_pay, c_rel = math.log(rng.uniform(1.0, 1e5)), -math.log(rng.uniform(0.85, 1.0))
        m0 = int(rng.integers(1, 30))
        m1 = m0 + int(rng.integers(0, 2 * _kernel.LB_BLOCK))
        w = _kernel.make_work(m1 + 1)
        w[_kernel.PHI] = w[_kernel.SLOPE] = -7.0
        _kernel._phi_lower_block(dv, m0, m1, eps, icu, icl, log_pay, math.log1p(-eps), c_rel,
                                 w[_kernel.PHI], w[_kernel.SLOPE], w[_kernel.DREF],
                                 w[_kernel.INV])
        one = [_kernel._phi_lower(dv, n, 1.0 / n, eps, icu, icl, log_pay, math.log1p(-eps),
                                  c_rel) for n in range(m0, m1)]
        np.testing.assert_allclose(w[_kernel.PHI, m0:m1], one, rtol=1e-15)
        assert np.all(w[_kernel.SLOPE, m0:m1] == _kernel.LB_ONLY)
        assert np.all(w[_kernel.DREF, m0:m1] == dv)
        assert np.all(w[_kernel.PHI, m1:] == -7.0) and np.all(w[_kernel.PHI, :m0] == -7.0)


def test_repeated_and_changing_parameters_give_the_scalar_results():
    """The kernel keeps the terms of the last parameter values seen (logs of payload, R_s and
    eps, the tank cross-section) and reuses them while they repeat: runs of equal and changing
    values, in any order, give each vehicle's own scalar result."""
    pay = np.array([1000.0, 1000.0, 5.0, 5.0, 1000.0, 20.0, 20.0, 20.0])
    eps = np.array([0.08, 0.08, 0.08, 0.12, 0.12, 0.08, 0.08, 0.10])
    rs = np.array([0.99, 0.95, 0.95, 0.95, 0.99, 0.99, 0.99, 0.99])
    rho = np.array([1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 800.0, 800.0])
    mass = np.array([2.0, 2.0, 2.0, 7.0, 7.0, 0.5, 0.5, 12.0])
    p = Params(payload_mass=pay, structural_fraction=eps, stage_reliability=rs,
               propellant_density=rho)
    sol = solve(mass, 1.0, p)
    for i in range(len(mass)):
        one = solve(mass[i], 1.0, Params(payload_mass=pay[i], structural_fraction=eps[i],
                                         stage_reliability=rs[i], propellant_density=rho[i]))
        for name in ("launch_mass", "drag_loss", "stages", "engines", "mission_reliability"):
            assert getattr(sol, name)[i] == getattr(one, name), (name, i)


def test_taylor_step_matches_a_fresh_sizing_and_refuses_long_steps():
    """_taylor_step moves a stored stage count to another delta-v by a sixth-order series in
    each stage: within TAYLOR_ERROR plus a few ulps of _stage_terms (phi, u and E of the bottom
    stage, the slope), also when an entry is moved twice (seed -> second pass -> last pass);
    it refuses per-stage steps above TAYLOR_STEP, and accepts every shorter step of a stage
    far from its limit."""
    from sfuq import _kernel

    rng = np.random.default_rng(2)
    moved = twice = refused = 0
    for _ in range(3000):
        n = int(rng.integers(1, 40))
        dv = rng.uniform(5e3, 3e4)
        eps = rng.uniform(0.03, 0.2)
        cu, cl = rng.uniform(400, 460) * 9.80665, rng.uniform(280, 360) * 9.80665
        c_rel, log_pay, log1m = -math.log(rng.uniform(0.9, 0.999)), math.log(1e3), math.log1p(-eps)
        ok, lm0, slope, gl, glp, ub, eb, gmax = _kernel._stage_terms(dv, n, eps, cu, cl, log_pay,
                                                                      log1m)
        if not ok:
            continue
        w = _kernel.make_work(60)
        _kernel._record(w, n, dv, ok, lm0, slope, c_rel, glp, ub, eb)
        c_step = n * (min(cu, cl) if n > 2 else cu)  # dv per unit of per-stage step
        step = _kernel.TAYLOR_STEP * c_step * rng.uniform(-1.5, 1.5)
        res = _kernel._taylor_step(w, n, dv + step, cu, cl, 1.0 / cu, 1.0 / cl, c_rel)
        exact = _kernel._stage_terms(dv + step, n, eps, cu, cl, log_pay, log1m)
        b = abs(step) / c_step
        if abs(b / _kernel.TAYLOR_STEP - 1.0) < 1e-9:
            continue  # on the threshold: either answer is right
        if b > _kernel.TAYLOR_STEP:
            assert not res[0]
            refused += 1
            continue
        q_max = eps * math.exp((dv + abs(step)) / n / (min(cu, cl) if n > 2 else cu))
        if not res[0]:
            assert not (q_max < 0.3 and b < 5e-3), (n, b, q_max)
            refused += 1
            continue
        assert exact[0]
        phi = exact[1] + c_rel * n
        tol = _kernel.TAYLOR_ERROR + 1e-14 * abs(phi)
        assert abs(res[1] - phi) < tol, (res[1] - phi, b, q_max)
        assert abs(res[3] - exact[5]) < 1e-13 * exact[5]
        assert abs(res[4] - exact[6]) < 1e-13 * exact[6]
        assert abs(w[_kernel.SLOPE, n] - exact[2]) < 1e-13 * exact[2]
        moved += 1
        # and once more, by a short step (the last drag pass)
        back = step * 1e-3
        res2 = _kernel._taylor_step(w, n, dv + step + back, cu, cl, 1.0 / cu, 1.0 / cl, c_rel)
        exact2 = _kernel._stage_terms(dv + step + back, n, eps, cu, cl, log_pay, log1m)
        if res2[0]:
            assert abs(res2[1] - (exact2[1] + c_rel * n)) < 2 * tol
            twice += 1
    assert moved > 1000 and refused > 500 and twice > 1000
