"""The ceiling search against a brute-force scan of planet mass, and its edge cases."""

import numpy as np
import pytest

from sfuq.envelope import CEILING_TOL, MASS_SEARCH_RANGE, ceiling
from sfuq.errors import DomainError
from sfuq.model import Params, solve

DEFAULT_BOX = dict(
    structural_fraction=(0.06, 0.14), isp_upper=(420.0, 465.0), isp_lower=(300.0, 360.0),
    drag_coefficient=(0.15, 0.5), stage_reliability=(0.90, 0.995), thrust_to_weight=(1.2, 2.0),
    pump_pressure_rise=(70.0, 200.0), mass_radius_exponent=(0.26, 0.28),
)
STEP = 0.005  # brute-force grid step [Earth masses]


def sample_box(n, seed):
    rng = np.random.default_rng(seed)
    return {k: rng.uniform(lo, hi, n) for k, (lo, hi) in DEFAULT_BOX.items()}


@pytest.mark.parametrize("staging, pressure, seed", [
    ("reliability", 1.0, 1), ("reliability", 10.0, 2), ("reliability", 0.1, 3),
    ("idealized", 1.0, 4),
])
def test_ceiling_is_the_first_crossing_of_a_fine_scan(staging, pressure, seed):
    n = 12
    kw = sample_box(n, seed)
    c = ceiling(pressure, Params(**kw), staging=staging)
    assert c.mass.shape == (n,)
    top = float(np.nanmax(c.mass[np.isfinite(c.mass)])) + 1.0
    grid = np.arange(MASS_SEARCH_RANGE[0], top, STEP)
    scan = solve(grid[None, :], pressure,
                 Params(**{k: v[:, None] for k, v in kw.items()}), staging=staging)
    for j in range(n):
        cj = float(c.mass[j])
        assert np.isfinite(cj), j
        at = solve(cj, pressure, Params(**{k: v[j] for k, v in kw.items()}), staging=staging)
        below = solve(cj - CEILING_TOL, pressure, Params(**{k: v[j] for k, v in kw.items()}),
                      staging=staging)
        assert not at.feasible and bool(below.feasible), j
        assert at.binding_code == c.binding_code[j]
        # every scanned mass below the bracket is feasible: no earlier tooth was skipped
        assert scan.feasible[j, grid < cj - CEILING_TOL].all(), j
        first = grid[np.argmax(~scan.feasible[j])]
        assert first >= cj - CEILING_TOL, j


# Draws of the default priors (samples 1932, 3238 and 7708 of the benchmarks' 8192-sample map,
# seed 20261214) whose optimal stage count is larger at the lower search bound than near the
# ceiling: drag dominates small planets at 10 bar (18 stages at 0.1 Earth masses for the first,
# 12 at 9.5, 13 at the ceiling). The vehicle with the lower bound's stage count held fixed,
# lighter than the optimized one once n* has fallen, stayed feasible past the first infeasible
# mass (10.65 Earth masses were reported for the first, whose vehicle is infeasible from 10.443).
FALLING_STAGES = {
    1932: {"structural_fraction": 0.10096326284110546, "isp_upper": 420.1087818481028,
           "isp_lower": 356.28194047138095, "drag_coefficient": 0.45265457900241013,
           "stage_reliability": 0.976955601531081, "thrust_to_weight": 1.9658159874379635,
           "pump_pressure_rise": 146.09750983305275,
           "mass_radius_exponent": 0.2628683053515852},
    3238: {"structural_fraction": 0.1268317323178053, "isp_upper": 427.4131593480706,
           "isp_lower": 356.7116095125675, "drag_coefficient": 0.4648475003428757,
           "stage_reliability": 0.9841153197456152, "thrust_to_weight": 1.7847870089113713,
           "pump_pressure_rise": 170.52998510189354,
           "mass_radius_exponent": 0.2733321034908295},
    7708: {"structural_fraction": 0.12057457253336908, "isp_upper": 421.94426152389497,
           "isp_lower": 357.8877154737711, "drag_coefficient": 0.463380038831383,
           "stage_reliability": 0.986572400140576, "thrust_to_weight": 1.805873452872038,
           "pump_pressure_rise": 89.54680633731186,
           "mass_radius_exponent": 0.2658637429215014},
}


@pytest.mark.parametrize("sample, pressure", [
    (1932, 10.0), (3238, 8.886238162743403), (3238, 10.0), (7708, 7.896522868499725),
    (7708, 8.886238162743403), (7708, 10.0),
])
def test_ceiling_is_the_first_crossing_where_the_stage_count_fell_on_the_way(sample, pressure):
    p = Params(**FALLING_STAGES[sample])
    c = ceiling(pressure, p)
    cm = float(c.mass)
    assert np.isfinite(cm)
    # the case in point: more stages at the lower bound than at the ceiling
    n_lo, n_c = solve(np.array([MASS_SEARCH_RANGE[0], cm]), pressure, p).stages
    assert n_lo > n_c
    grid = np.arange(MASS_SEARCH_RANGE[0], cm - CEILING_TOL, CEILING_TOL / 2)
    scan = solve(grid, pressure, p)
    assert scan.feasible.all(), grid[~scan.feasible][:3]
    assert not solve(cm, pressure, p).feasible
    assert bool(solve(cm - CEILING_TOL, pressure, p).feasible)


# Draws of a wide box around the default priors (high drag coefficients) at 10 bar where n*
# falls from 12 (or 10) stages at 0.1 Earth masses to 4, climbs back tooth by tooth, and the
# search, having seen n* = 11 (9) at its last step, searched the tooth again with that count
# from the lower bound: it missed the crossing of the 10-stage (8-stage) optimum just before n*
# steps up (12.9527 and 5.6919 Earth masses) and reported the 11-stage (9-stage) one, 13.1545
# and 5.8148; and three more of another draw (5.7347, 8.5890, 8.6176 missed).
FEWER_STAGES_DIP = [
    {"structural_fraction": 0.10297462643069052, "isp_upper": 411.9989888300697,
     "isp_lower": 371.1738865907065, "drag_coefficient": 0.8598732565942433,
     "stage_reliability": 0.9346417104759859, "thrust_to_weight": 2.0306288922287523,
     "pump_pressure_rise": 58.000285319503504, "mass_radius_exponent": 0.2524679898819506},
    {"structural_fraction": 0.14724916661599724, "isp_upper": 445.34056584802215,
     "isp_lower": 313.8400217859508, "drag_coefficient": 0.9403937034397846,
     "stage_reliability": 0.9210593567403178, "thrust_to_weight": 2.3097807028311284,
     "pump_pressure_rise": 193.84743671190668, "mass_radius_exponent": 0.27115132472943676},
    {"structural_fraction": 0.15257538060632814, "isp_upper": 424.62718256202646,
     "isp_lower": 340.6197923176227, "drag_coefficient": 0.7394796948469861,
     "stage_reliability": 0.9301326687839135, "thrust_to_weight": 2.395448248274685,
     "pump_pressure_rise": 235.3968052793216, "mass_radius_exponent": 0.23331917665901275},
    {"structural_fraction": 0.11490023345391465, "isp_upper": 458.00069462087794,
     "isp_lower": 328.6184939966982, "drag_coefficient": 0.9285712353707963,
     "stage_reliability": 0.9457872423519127, "thrust_to_weight": 2.1559316328016616,
     "pump_pressure_rise": 177.46714336003572, "mass_radius_exponent": 0.29716684643182784},
    {"structural_fraction": 0.17401019697913875, "isp_upper": 438.80196243420767,
     "isp_lower": 369.9774647836824, "drag_coefficient": 0.9230760455645753,
     "stage_reliability": 0.9635281756843208, "thrust_to_weight": 1.8392008989993682,
     "pump_pressure_rise": 202.90909548941747, "mass_radius_exponent": 0.2767927976220388},
]


@pytest.mark.parametrize("kw", FEWER_STAGES_DIP)
def test_ceiling_is_the_first_crossing_where_the_stage_count_dipped_below_the_tracked_one(kw):
    p = Params(**kw)
    cm = float(ceiling(10.0, p).mass)
    assert np.isfinite(cm)
    grid = np.arange(MASS_SEARCH_RANGE[0], cm - CEILING_TOL, CEILING_TOL / 2)
    scan = solve(grid, 10.0, p)
    assert scan.feasible.all(), grid[~scan.feasible][:3]
    at, below = solve(np.array([cm, cm - CEILING_TOL]), 10.0, p).feasible
    assert not at and below
    # the case in point: n* dips below the count at the ceiling and climbs back to it
    n_c = int(solve(cm, 10.0, p).stages)
    stages = np.asarray(scan.stages)
    assert stages[0] > n_c and stages.min() < n_c - 1
    # and the stage count steps up just above the ceiling, where the vehicle is feasible again
    up = solve(np.arange(cm, cm + 0.1, CEILING_TOL / 2), 10.0, p)
    assert (np.asarray(up.stages) > n_c).any() and up.feasible.any()


# Sample 7064 of the same map: at 0.1 bar the 5-stage optimum needs more than 100 engines from
# 8.07363 Earth masses, and n* steps up to 6 stages (feasible again) at 8.07397, inside one
# bracket width of the search, which had continued to the next tooth (8.250).
NARROW_TOOTH = {"structural_fraction": 0.06495130263268947, "isp_upper": 422.00513212010264,
                "isp_lower": 301.4880447462201, "drag_coefficient": 0.3275286542717367,
                "stage_reliability": 0.9143394529819489, "thrust_to_weight": 1.982290229201317,
                "pump_pressure_rise": 161.04751736856997,
                "mass_radius_exponent": 0.2767212166450918}


def test_ceiling_finds_a_tooth_narrower_than_the_tolerance():
    p = Params(**NARROW_TOOTH)
    inside, above = 8.0738, 8.0742
    at = solve(np.array([inside, above]), 0.1, p)
    assert list(at.feasible) == [False, True] and list(at.stages) == [5, 6]
    cm = float(ceiling(0.1, p).mass)
    assert cm <= inside
    assert not solve(cm, 0.1, p).feasible
    assert bool(solve(cm - CEILING_TOL, 0.1, p).feasible)
    grid = np.arange(MASS_SEARCH_RANGE[0], cm - CEILING_TOL, CEILING_TOL / 2)
    assert solve(grid, 0.1, p).feasible.all()


# Draws far outside the default priors (uniform over a wide box, 100 bar) where the stage count
# falls below the tracked one and the vehicle with the smaller count is already infeasible
# where the tooth began: the search bisects the mass where n* first falls (the kernel's
# _fewer_stages) instead of tracking the smaller count from there.
FEWER_STAGES_BISECTED = [
    {"structural_fraction": 0.11680154793116494, "isp_upper": 456.82801570329053,
     "isp_lower": 362.98725238698796, "drag_coefficient": 1.8023149184560525,
     "stage_reliability": 0.6318813270695414, "thrust_to_weight": 2.488227936877018,
     "pump_pressure_rise": 220.26030112267648, "mass_radius_exponent": 0.37323352410369587},
    {"structural_fraction": 0.21946801188134032, "isp_upper": 315.6201440613833,
     "isp_lower": 247.0641838800435, "drag_coefficient": 0.48991089994613435,
     "stage_reliability": 0.9801298491611825, "thrust_to_weight": 4.404538584124764,
     "pump_pressure_rise": 158.41401903832244, "mass_radius_exponent": 0.36517493066564366},
    {"structural_fraction": 0.25263314347075333, "isp_upper": 844.0728024295934,
     "isp_lower": 318.81449658274994, "drag_coefficient": 1.5929883297020238,
     "stage_reliability": 0.9664595645583638, "thrust_to_weight": 3.088747509839515,
     "pump_pressure_rise": 385.47936232312185, "mass_radius_exponent": 0.1890903749263924},
]


@pytest.mark.parametrize("kw", FEWER_STAGES_BISECTED)
def test_ceiling_bisects_where_the_stage_count_falls(kw):
    """The branch is taken (followed in the search's Python function, whose compiled helpers
    are the kernel's) and the ceiling is still the first infeasible mass of a fine scan."""
    import math

    from sfuq import _kernel as K

    p = Params(**kw)
    v = np.array([1.0, 100.0] + [float(getattr(p, n)) for n in K.PARAM_INPUTS] + [math.nan])
    w = K.make_work(int(v[K.MAX_STAGES_INPUT]))
    bisected = []
    helper = K._fewer_stages

    def spy(v, reliability, mu, n, n_seen, at, tol, w):
        if K._margin(v, mu, reliability, n_seen, w.copy())[0] < 0.0:
            bisected.append(mu)
        return helper(v, reliability, mu, n, n_seen, at, tol, w)

    search = K._ceiling_one.py_func
    saved = search.__globals__["_fewer_stages"]
    search.__globals__["_fewer_stages"] = spy
    try:
        lo, hi = MASS_SEARCH_RANGE
        py_mass, _ = search(v, True, lo, hi, CEILING_TOL, w)
    finally:
        search.__globals__["_fewer_stages"] = saved
    assert bisected
    cm = float(ceiling(100.0, p).mass)
    assert cm == pytest.approx(py_mass, abs=1e-12)
    assert not solve(cm, 100.0, p).feasible
    grid = np.arange(MASS_SEARCH_RANGE[0], cm - CEILING_TOL, CEILING_TOL / 5)
    scan = solve(grid, 100.0, p)
    assert scan.feasible.all(), grid[~scan.feasible][:3]


def test_nominal_ceilings_are_bracketed_to_the_tolerance():
    c = ceiling(np.array([0.1, 1.0, 10.0]))
    # docs/model.md: 11.58, 11.58 and 11.56 Earth masses
    np.testing.assert_array_equal(np.round(c.mass, 2), [11.58, 11.58, 11.56])
    assert list(c.binding) == ["engines"] * 3
    fine = ceiling(1.0, tol=1e-6).mass
    assert -1e-9 <= float(c.mass[1]) - float(fine) <= CEILING_TOL


def test_ceiling_broadcasts_parameters_against_pressures():
    c = ceiling(np.array([0.1, 1.0, 10.0]),
                Params(max_engines=np.array([50.0, 100.0, 200.0, 400.0])[:, None]))
    assert c.mass.shape == (4, 3)
    assert np.all(np.diff(c.mass, axis=0) > 0)  # a looser limit raises the ceiling


def test_censored_and_lower_bound_markers():
    free = ceiling(1.0, Params(max_engines=1e300, max_launch_mass=1e300))
    assert np.isinf(free.mass) and bool(free.censored) and str(free.binding) == "none"
    assert not free.censored_below
    none = ceiling(1.0, Params(max_engines=0.0))
    assert float(none.mass) == MASS_SEARCH_RANGE[0] and str(none.binding) == "engines"
    assert bool(none.censored_below) and not none.censored


def test_lower_side_flag_marks_exactly_the_vehicles_infeasible_at_the_lower_bound():
    """The lower search bound is returned, flagged, where the vehicle is already infeasible
    there; a ceiling located above the bound is never flagged, even one just above it."""
    lo = 2.0
    limits = np.array([0.0, 1.0, 2.0, 5.0, 55.0, 100.0])  # N_max: from none to the nominal
    c = ceiling(np.array([0.1, 1.0]), Params(max_engines=limits[:, None]), mass_range=(lo, 50.0))
    at_lo = solve(lo, np.array([0.1, 1.0]), Params(max_engines=limits[:, None]))
    np.testing.assert_array_equal(c.censored_below, ~at_lo.feasible)
    assert c.censored_below.any() and (~c.censored_below).any()
    assert np.all(c.mass[c.censored_below] == lo)
    assert np.all(c.mass[~c.censored_below] > lo)


def test_ceiling_to_frame_carries_pressure_parameters_and_both_censoring_flags():
    limits = np.array([0.0, 100.0, 1e300])
    p = Params(max_engines=limits[:, None], max_launch_mass=1e300)
    pressures = np.array([0.1, 1.0, 10.0])
    c = ceiling(pressures, p)
    assert c.surface_pressure.shape == c.mass.shape == (3, 3)
    assert not c.surface_pressure.flags.writeable and c.params == p
    df = c.to_frame()
    assert len(df) == 9
    assert {"surface_pressure", "max_engines", "ceiling", "censored_above", "censored_below",
            "binding"} <= set(df.columns)
    assert not df.duplicated(["surface_pressure", "max_engines"]).any()
    np.testing.assert_array_equal(df["surface_pressure"], np.tile(pressures, 3))
    np.testing.assert_array_equal(df["max_engines"], np.repeat(limits, 3))
    np.testing.assert_array_equal(df["ceiling"], c.mass.ravel())
    assert df["censored_below"].tolist() == [True] * 3 + [False] * 6
    assert df["censored_above"].tolist() == [False] * 6 + [True] * 3
    assert df.attrs["search_range"] == MASS_SEARCH_RANGE and df.attrs["tol"] == CEILING_TOL
    for _, row in df.iloc[[3, 5]].iterrows():
        one = ceiling(row["surface_pressure"], Params(max_engines=row["max_engines"],
                                                      max_launch_mass=1e300))
        assert row["ceiling"] == float(one.mass)


def test_ceiling_rejects_bad_search_settings():
    with pytest.raises(ValueError, match="mass_range"):
        ceiling(1.0, mass_range=(5.0, 1.0))
    with pytest.raises(ValueError, match="tol"):
        ceiling(1.0, tol=0.0)
    with pytest.raises(ValueError, match="surface_pressure"):
        ceiling(-1.0)


def test_threads_do_not_change_results():
    # 2100 samples: two slices of more than the 1024 samples a thread takes at least
    # (sfuq.model.run_parallel), so that two threads share the work
    kw = sample_box(2100, 9)
    p = Params(**kw)
    one = ceiling(1.0, p, workers=1)
    for workers in (2, -1):  # -1: one thread per core, the convention of n_jobs
        other = ceiling(1.0, p, workers=workers)
        np.testing.assert_array_equal(one.mass, other.mass)
        np.testing.assert_array_equal(one.binding_code, other.binding_code)
    masses = np.linspace(0.5, 20.0, 2100)
    s1 = solve(masses, 1.0, p, workers=1)
    for workers in (2, -1):
        s2 = solve(masses, 1.0, p, workers=workers)
        for name in ("launch_mass", "drag_loss", "stages", "engines", "binding_code"):
            np.testing.assert_array_equal(getattr(s1, name), getattr(s2, name))


@pytest.mark.parametrize("workers", [0, -2, 1.5, True])
def test_bad_worker_counts_are_rejected_as_for_n_jobs(workers):
    with pytest.raises(DomainError, match="workers must be a positive integer or -1"):
        solve(1.0, 1.0, workers=workers)
    with pytest.raises(DomainError, match="workers must be a positive integer or -1"):
        ceiling(1.0, workers=workers)
