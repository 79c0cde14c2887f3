"""The compiled kernel's own source run in the interpreter (:mod:`sfuq._jit`): the same bits as
the compiled kernel on every output, and ``sfuq solve``'s output unchanged in every format."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sfuq import _jit
from sfuq.commands.solve_command import _finite, describe, format_text
from sfuq.model import INTERPRETED_STEPS, Params, kernel_module, solve, solve_with
from sfuq.paper import TABLE4, TABLE4_MASSES
from sfuq.params import PARAMETERS

SRC = Path(__file__).resolve().parents[1] / "src"
OUTPUTS = (*kernel_module().FLOAT_OUTPUTS, *kernel_module().INT_OUTPUTS, "binding_code",
           "drag_converged", "spacefaring")


def interpreted_only(planet_mass, surface_pressure, params=None, staging="reliability",
                     planet_radius=None):
    """The interpreted kernel alone, with no way back to the compiled one: numpy's float
    errors raise, as they would make :func:`solve` fall back."""
    kernel = kernel_module(True)
    with np.errstate(divide="raise", over="raise", invalid="raise"):
        return solve_with(kernel.solve_flat, planet_mass, surface_pressure,
                          Params() if params is None else params, staging, 1, planet_radius,
                          interpreted=True)


def assert_same_bits(a, b):
    for name in OUTPUTS:
        x = np.atleast_1d(np.ma.getdata(getattr(a, name)))
        y = np.atleast_1d(np.ma.getdata(getattr(b, name)))
        assert x.dtype == y.dtype, name
        assert np.array_equal(x.view(np.uint8), y.view(np.uint8)), (
            name, np.flatnonzero(np.ravel(x != y))[:5])
        assert np.array_equal(np.ma.getmaskarray(getattr(a, name)),
                              np.ma.getmaskarray(getattr(b, name))), name


def random_params(rng, n, spread):
    """Every parameter drawn uniformly within +-spread of its nominal value, clipped to
    its domain (integers floored)."""
    values = {}
    for name, spec in PARAMETERS.items():
        v = spec.nominal * rng.uniform(1.0 - spread, 1.0 + spread, n)
        lo = spec.low if not spec.low_open else np.nextafter(spec.low, np.inf)
        hi = spec.high if not spec.high_open else np.nextafter(spec.high, -np.inf)
        v = np.clip(v, lo, hi)
        if spec.integer:
            v = np.clip(np.floor(v), np.ceil(spec.low), None)
        values[name] = v
    values["thrust_to_weight"] = np.maximum(values["thrust_to_weight"], 1.05)
    return Params(**values)


def test_the_twin_is_the_kernels_source_without_numba():
    code = ("import sys; from sfuq.model import kernel_module, solve; "
            "k = kernel_module(True); s = solve(10.0, 1.0, interpreted=True); "
            "print(k.__name__, type(k.solve_flat).__name__, int(s.stages), int(s.engines), "
            "'numba' in sys.modules, 'sfuq._kernel' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(SRC)}, check=True).stdout
    assert out.split() == ["sfuq._kernel__interpreted", "function", "11", "55", "False",
                           "False"]
    assert kernel_module(True) is kernel_module(True)
    assert kernel_module(True) is not kernel_module()
    assert kernel_module(True).__file__ == kernel_module().__file__


@pytest.mark.parametrize("staging", ["reliability", "idealized"])
def test_paper_vehicles_same_bits(staging):
    """Table 4's masses at 0.1, 1 and 10 bar, and at 1 bar the paper's 0.1 M_E grid to 40 M_E
    (its ceilings), interpreted and compiled."""
    grid = np.round(np.arange(1, 401) * 0.1, 10)
    for p in (0.1, 1.0, 10.0):
        masses = np.concatenate([TABLE4_MASSES, grid]) if p == 1.0 else np.array(TABLE4_MASSES)
        a = interpreted_only(masses, p, staging=staging)
        assert_same_bits(a, solve(masses, p, staging=staging))
        if staging == "reliability" and p == 1.0:
            for i, m in enumerate(TABLE4_MASSES):
                _, n, engines, *_ = TABLE4[m]
                assert (int(a.stages[i]), int(a.engines[i])) == (n, engines)


@pytest.mark.parametrize("seed", [0, 1])
def test_random_vehicles_same_bits(seed):
    """Every parameter spread by +-40% around nominal, masses 0.05-100 M_E, pressures
    0.001-1000 bar (vehicles settled by the drag fallback among them), both stagings, with
    and without a measured radius."""
    rng = np.random.default_rng(seed)
    n = 200
    params = random_params(rng, n, 0.4)
    mass = np.exp(rng.uniform(np.log(0.05), np.log(100.0), n))
    pressure = np.exp(rng.uniform(np.log(1e-3), np.log(1e3), n))
    radius = np.where(rng.random(n) < 0.3, mass ** 0.27 * rng.uniform(0.8, 1.2, n), np.nan)
    fallback = 0
    for staging in ("reliability", "idealized"):
        compiled = solve(mass, pressure, params, staging=staging, planet_radius=radius)
        assert_same_bits(interpreted_only(mass, pressure, params, staging, radius), compiled)
        fallback += int(np.count_nonzero(~compiled.drag_converged))
    assert fallback > 0  # the fallback's bisection was compared too


def test_interpreted_ceiling_same_bits():
    """The ceiling search of the interpreted source against the compiled one."""
    rng = np.random.default_rng(3)
    compiled, twin = kernel_module(), kernel_module(True)
    from sfuq.model import prepare_inputs

    params = random_params(rng, 4, 0.2)
    pressure = np.array([0.1, 1.0, 10.0, 100.0])
    found = []
    for kernel, interpreted in ((compiled, False), (twin, True)):
        inputs, _, kshape, strides = prepare_inputs(1.0, pressure, params,
                                                    interpreted=interpreted)
        mass, code = np.empty(4), np.empty(4, dtype=np.int64)
        with np.errstate(divide="raise", over="raise", invalid="raise"):
            kernel.ceiling_flat(inputs, kshape, strides, True, 0.1, 100.0, 1e-6, 0, 4, mass,
                                code)
        found.append((mass, code))
    (m_c, c_c), (m_i, c_i) = found
    assert np.array_equal(m_i, m_c) and np.array_equal(c_i, c_c)
    assert np.isfinite(m_c).any()


def test_solve_falls_back_to_compiled_where_python_raises():
    """At 1e20 Earth masses math.exp overflows in the interpreter (inf in the compiled code):
    solve(interpreted=True) gives the compiled vehicle, with no error."""
    with pytest.raises(ArithmeticError):
        interpreted_only(1e20, 1.0)
    assert_same_bits(solve(1e20, 1.0, interpreted=True), solve(1e20, 1.0))


def test_budget_stops_the_interpreter_and_solve_runs_compiled():
    """A vehicle settled by the drag fallback with 10^4 stage counts takes far more than
    INTERPRETED_STEPS calls: solve(interpreted=True) gives up on the interpreter and returns
    the compiled result."""
    params = Params(max_stages=1e4)
    with pytest.raises(_jit.OverBudget), _jit.budget(INTERPRETED_STEPS):
        interpreted_only(0.01, 1000.0, params, "idealized")
    assert_same_bits(solve(0.01, 1000.0, params, staging="idealized", interpreted=True),
                     solve(0.01, 1000.0, params, staging="idealized"))
    with _jit.budget(INTERPRETED_STEPS):  # a nominal vehicle is far within it
        interpreted_only(1.0, 1.0)
        assert 0 < _jit._STEPS.left < INTERPRETED_STEPS


def test_budget_counts_calls_and_restores_the_outer_one():
    twin = kernel_module(True)
    with _jit.budget(5):
        for _ in range(5):
            twin._bottom_share(0.5, np.exp(0.5), 0.1)
        with pytest.raises(_jit.OverBudget):
            twin._bottom_share(0.5, np.exp(0.5), 0.1)
        with _jit.budget(None):
            twin._bottom_share(0.5, np.exp(0.5), 0.1)
        assert _jit._STEPS.left == 0
    assert getattr(_jit._STEPS, "left", None) is None


def test_carray_stand_in_is_a_view_of_the_memory():
    w = np.zeros((3, 4))
    view = _jit.PYTHON.carray(w.ctypes.data, w.shape)
    view[1, 2] = 7.0
    assert w[1, 2] == 7.0 and view.shape == (3, 4)


CASES = [
    (1.0, 1.0, {}, "reliability"), (10.0, 1.0, {}, "reliability"),
    (11.6, 1.0, {}, "reliability"), (0.5, 10.0, {}, "idealized"),
    (10.0, 1.0, {"max_launch_mass": 1e7, "max_engines": 1000}, "reliability"),
    (1.0, 1.0, {"structural_fraction": 0.35}, "reliability"),  # no vehicle
    (1.0, 1.0, {"max_stages": 1}, "reliability"),
    (0.1, 300.0, {}, "reliability"),  # the drag fallback
    (1.0, 0.0, {}, "idealized"), (30.0, 5.0, {"isp_lower": 300}, "reliability"),
]


@pytest.mark.parametrize("mass, pressure, overrides, staging", CASES)
def test_solve_prints_the_same_interpreted(mass, pressure, overrides, staging):
    """``sfuq solve``'s text (all stages) and JSON, interpreted and compiled."""
    params = Params(**overrides)
    a = describe(mass, pressure, params, staging=staging, interpreted=True)
    b = describe(mass, pressure, params, staging=staging, interpreted=False)
    assert format_text(a, all_stages=True) == format_text(b, all_stages=True)
    assert (json.dumps(_finite(a), indent=2, allow_nan=False)
            == json.dumps(_finite(b), indent=2, allow_nan=False))


def test_sfuq_solve_loads_no_numba():
    """One vehicle of the budget model: the command runs without importing numba, scipy or
    pandas (a structural check of ``sys.modules``, not a timing); the optimal split does
    load the compiled code."""
    code = ("import sys; from sfuq.cli import main; main(['solve', '--mass', '1', "
            "'--pressure', '1'{extra}]); "
            "print(sorted(m for m in ('numba', 'scipy', 'pandas') if m in sys.modules))")
    for extra, numba in (("", False), (", '--json'", False), (", '--dv-split', 'optimal'", True)):
        out = subprocess.run([sys.executable, "-c", code.format(extra=extra)],
                             capture_output=True, text=True,
                             env={**os.environ, "PYTHONPATH": str(SRC)}, check=True).stdout
        loaded = ast.literal_eval(out.strip().splitlines()[-1])
        assert ("numba" in loaded if numba else loaded == []), (extra, loaded)
