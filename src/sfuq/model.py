"""The coupled model: ``solve`` runs the physics of Secs. 2.3-2.7 for arrays of vehicles.

>>> from sfuq.model import Params, solve
>>> sol = solve(10.0, 1.0, Params())
>>> int(sol.stages), int(sol.engines)
(11, 55)

Inside, everything is SI; ``planet_mass`` is in Earth masses, ``surface_pressure`` in bar and
the optional measured ``planet_radius`` in Earth radii at this edge. The drag fixed point, the
stage choice and the constraints run in the compiled kernel (:mod:`sfuq._kernel`), which
follows the readable reference path (:mod:`sfuq.reference`) and is tested against it. For a
handful of vehicles, ``solve(..., interpreted=True)`` runs that kernel's own source in the
interpreter instead (:func:`kernel_module`), without importing numba: the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from ._jit import OverBudget
from ._jit import budget as interpreter_budget
from ._jit import interpreted as run_interpreted
from .conventions import BINDING_NAMES, NO_VEHICLE_MASKED, STAGING_RULES, resolve_jobs
from .errors import DomainError
from .params import Params, ParamSpec, validate_array

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Params", "Solution", "solve", "solve_with", "STAGING_RULES", "BINDING_NAMES",
           "NO_VEHICLE_MASKED", "check_staging", "prepare_inputs", "run_parallel",
           "validate_radius"]

_MASS_SPEC = ParamSpec("planet_mass", 1.0, "Earth masses", 0.0, np.inf, True, True, False,
                       "planet mass")
_PRESSURE_SPEC = ParamSpec("surface_pressure", 1.0, "bar", 0.0, np.inf, False, True, False,
                           "surface pressure")
_RADIUS_SPEC = ParamSpec("planet_radius", 1.0, "Earth radii", 0.0, np.inf, True, True, False,
                         "measured planet radius")

@dataclass(frozen=True)
class Solution:
    """Optimized vehicles, one per element of the broadcast shape.

    Attributes
    ----------
    planet_mass : ndarray
        [Earth masses] (broadcast; a read-only view of a copy of the input).
    surface_pressure : ndarray
        [bar] (broadcast; a read-only view of a copy of the input).
    planet_radius : ndarray or None
        The measured radius given to :func:`solve` [Earth radii] (broadcast; a read-only view of
        a copy of the input; NaN where R = R_E mu^beta was used), or None when none was given.
    launch_mass : ndarray
        Gross lift-off mass m0 [kg]; inf where no vehicle exists.
    first_stage_mass : ndarray
        Wet mass of the bottom stage m1 [kg]; inf where no vehicle exists.
    engine_demand : ndarray
        Continuous engine demand P_tot / P_eng [-]; inf where no vehicle exists.
    mission_reliability : numpy.ma.MaskedArray
        R_s^n* [-] (Eq. rmission); masked where no vehicle exists.
    expected_mass : ndarray
        Expected mass per successful mission m0 R_s^-n* [kg] (Eq. mexp); inf where no vehicle
        exists.
    delta_v : numpy.ma.MaskedArray
        Total budget v_esc + dv_grav + dv_drag [m s^-1] (Eq. dvbudget); masked where no vehicle
        exists.
    escape_velocity, gravity_loss : ndarray
        Terms of the budget [m s^-1] (Eq. dvbudget); defined for every planet.
    drag_loss : numpy.ma.MaskedArray
        Drag term of the budget [m s^-1] (Eqs. drag, adrag); masked where no vehicle exists.
    surface_gravity : ndarray
        [m s^-2].
    drag_fraction : numpy.ma.MaskedArray
        drag_loss / delta_v [-]; masked where no vehicle exists.
    stages : numpy.ma.MaskedArray of int
        n*; masked where no vehicle exists.
    engines : numpy.ma.MaskedArray of int
        ceil(engine_demand); masked where no vehicle exists.
    drag_iterations : ndarray of int
        Passes of the drag fixed point.
    drag_converged : ndarray of bool
        The paper's drag iteration converged; False where it cycled or overshot and the vehicle
        was settled by sizing every stage count at its own self-consistent drag (about 2 in
        10^4 vehicles under the default priors).
    binding_code : ndarray of int8
        Constraint that fails: 0 none, 1 engines, 2 launch_mass, 3 staging.
    spacefaring : ndarray of bool
        Feasible vehicle, robust convection (Ra >= 1e6) and an active dynamo (Rm >= 50).
    staging : str
        The stage-count rule used.
    params : Params or None
        The parameters the vehicles were solved with (their arrays broadcast to :attr:`shape`).

    Notes
    -----
    "No vehicle" (binding "staging": no stage count up to ``max_stages`` can be built) is never
    a number that averages: the outputs of :data:`NO_VEHICLE_MASKED` are masked arrays there, so
    ``sol.stages.mean()`` is the mean over the vehicles that exist, and
    :meth:`to_frame` shows them as missing. The masked arrays' ``.data`` is what the compiled
    kernel wrote (0 stages, -1 engines, the budget without drag), unchanged.
    """

    planet_mass: np.ndarray
    surface_pressure: np.ndarray
    launch_mass: np.ndarray
    first_stage_mass: np.ndarray
    engine_demand: np.ndarray
    mission_reliability: np.ndarray
    expected_mass: np.ndarray
    delta_v: np.ndarray
    escape_velocity: np.ndarray
    surface_gravity: np.ndarray
    gravity_loss: np.ndarray
    drag_loss: np.ndarray
    drag_fraction: np.ndarray
    stages: np.ndarray
    engines: np.ndarray
    drag_iterations: np.ndarray
    drag_converged: np.ndarray
    binding_code: np.ndarray
    spacefaring: np.ndarray
    staging: str = "reliability"
    planet_radius: np.ndarray | None = None
    params: Params | None = None

    @property
    def feasible(self) -> np.ndarray:
        """A vehicle exists and passes every constraint [bool]."""
        return self.binding_code == 0

    @property
    def buildable(self) -> np.ndarray:
        """A vehicle exists: some stage count up to ``max_stages`` can be built [bool]."""
        return np.asarray(np.ma.getdata(self.stages)) > 0

    @property
    def binding(self) -> np.ndarray:
        """Name of the failing constraint: "none", "engines", "launch_mass" or "staging"."""
        return np.asarray(np.asarray(BINDING_NAMES, dtype=object)[self.binding_code])

    @property
    def shape(self) -> tuple[int, ...]:
        return self.launch_mass.shape

    def to_frame(self, all_parameters: bool = False) -> pd.DataFrame:
        """A tidy DataFrame: one row per vehicle, in C order of :attr:`shape`.

        Parameters
        ----------
        all_parameters : bool
            Give every parameter a column; by default only those given as arrays (the ones
            that can differ between rows), so that rows of a broadcast can be told apart.

        Returns
        -------
        pandas.DataFrame
            ``planet_mass`` [Earth masses] and ``surface_pressure`` [bar]; the parameters [units
            of :data:`sfuq.params.PARAMETERS`]; the outputs, named and in the units of the
            attributes (masses [kg], speeds [m s^-1], gravity [m s^-2]); ``feasible`` and
            ``binding`` (categorical, :data:`BINDING_NAMES`). Where no vehicle exists,
            ``stages`` and ``engines`` are missing (pandas ``Int64`` NA) and the other outputs
            of :data:`NO_VEHICLE_MASKED` NaN, so that means and counts skip them.
        """
        import pandas as pd  # (deferred: one vehicle of ``sfuq solve`` needs no DataFrame)

        shape = self.shape
        cols: dict[str, object] = {"planet_mass": np.ravel(self.planet_mass),
                                   "surface_pressure": np.ravel(self.surface_pressure)}
        if self.planet_radius is not None:
            cols["planet_radius"] = np.ravel(self.planet_radius)
        if self.params is not None:
            cols.update(self.params.columns(shape, all_parameters))
        for f in fields(self):
            if f.name in ("staging", "params", "planet_mass", "surface_pressure",
                          "planet_radius"):
                continue
            value = getattr(self, f.name)
            if f.name in NO_VEHICLE_MASKED:
                mask = np.ravel(np.ma.getmaskarray(value))
                data = np.ravel(np.ma.getdata(value))
                if np.issubdtype(data.dtype, np.integer):
                    cols[f.name] = pd.arrays.IntegerArray(data.astype(np.int64), mask.copy())
                else:
                    cols[f.name] = np.where(mask, np.nan, data)
            else:
                cols[f.name] = np.ravel(value)
        cols["feasible"] = np.ravel(self.feasible)
        cols["binding"] = pd.Categorical(np.ravel(self.binding), categories=list(BINDING_NAMES))
        return pd.DataFrame(cols)


def check_staging(staging: str) -> bool:
    """Whether a stage-count rule is ``reliability`` (else ``idealized``), refusing any other.

    Parameters
    ----------
    staging : str
        A rule of :data:`STAGING_RULES`.

    Returns
    -------
    bool
        True for ``reliability``, False for ``idealized``.

    Raises
    ------
    DomainError
        If ``staging`` is not in :data:`STAGING_RULES`.
    """
    if staging not in STAGING_RULES:
        raise DomainError(f"staging must be one of {STAGING_RULES}, got {staging!r}")
    return staging == "reliability"


def validate_radius(planet_radius) -> np.ndarray:
    """Return a measured planet radius as a float array, NaN meaning R = R_E mu^beta.

    Parameters
    ----------
    planet_radius : array_like or None
        [Earth radii]: > 0 and finite, or NaN (None is a scalar NaN).

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) naming the allowed range and how many elements were bad.
    """
    if planet_radius is None:
        return np.array(np.nan)
    try:
        arr = np.asarray(planet_radius, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DomainError(f"planet_radius: expected a number or an array of numbers, got "
                          f"{planet_radius!r}") from exc
    bad = ~(_RADIUS_SPEC.contains(arr) | np.isnan(arr))
    if bad.any():
        raise DomainError(
            f"planet_radius must lie in {_RADIUS_SPEC.domain} [{_RADIUS_SPEC.unit}] or be NaN "
            f"(R = R_E mu^beta); {int(np.count_nonzero(bad))} of {arr.size} element(s) "
            f"outside, e.g. {float(arr[bad].flat[0])!r}")
    return arr


def prepare_inputs(planet_mass, surface_pressure, params: Params, planet_radius=None,
                   interpreted: bool = False):
    """Validate and lay out the kernel inputs without copies.

    ``planet_radius`` [Earth radii] is optional: None or NaN elements mean R = R_E mu^beta
    (see :func:`solve`). ``interpreted``: the layout of the interpreted kernel
    (:func:`kernel_module`, the same), without loading numba.

    Returns
    -------
    inputs : tuple of 1-D float arrays
        In :data:`sfuq._kernel.INPUT_NAMES` order: read-only views of the memory of each input
        (a column of a sample matrix stays where it is, no contiguous copy).
    shape : tuple of int
        The broadcast shape.
    kshape, strides : ndarray of int64
        Shape (at least 1-D) and per-input element strides for the kernel: element ``idx`` of
        the broadcast grid of input ``i`` is ``inputs[i][sum(idx * strides[i])]``.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params must be a sfuq.model.Params, got {type(params).__name__}")
    arrays = [validate_array("planet_mass", planet_mass, _MASS_SPEC),
              validate_array("surface_pressure", surface_pressure, _PRESSURE_SPEC)]
    for name in kernel_module(interpreted).PARAM_INPUTS:
        arrays.append(np.asarray(getattr(params, name), dtype=float))
    arrays.append(validate_radius(planet_radius))
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    kshape = np.array(shape if shape else (1,), dtype=np.int64)
    strides = np.zeros((len(arrays), kshape.size), dtype=np.int64)
    flat = []
    for i, a in enumerate(arrays):
        flat_i, strides_i = _flat_view(a, shape)
        flat.append(flat_i)
        strides[i] = strides_i
    return tuple(flat), shape, kshape, strides


def _flat_view(a: np.ndarray, shape: tuple[int, ...]):
    """A read-only 1-D float64 view spanning the memory of ``a``, and its element strides in
    the broadcast ``shape`` (0 along broadcast axes).

    Every input gets the same (read-only) type, so the compiled kernels have one signature
    whatever the caller passes. Only an array that cannot be addressed by non-negative element
    strides (reversed or misaligned views, other dtypes) is copied first.
    """
    a = np.asarray(a, dtype=np.float64)
    item = a.itemsize
    axes = list(zip(a.shape, a.strides, strict=True))
    if a.size == 0 or not a.flags.aligned or any(n > 1 and (s < 0 or s % item) for n, s in axes):
        a = np.ascontiguousarray(a)
        axes = list(zip(a.shape, a.strides, strict=True))
    span = 0 if a.size == 0 else 1 + sum((n - 1) * (s // item) for n, s in axes if n > 1)
    flat = np.lib.stride_tricks.as_strided(a, shape=(span,), strides=(item,), writeable=False)
    if not shape:
        return flat, [0]
    return flat, [s // item for s in np.broadcast_to(a, shape).strides]


def run_parallel(work, size: int, workers: int | None) -> None:
    """Run ``work(start, stop)`` over [0, size) in ``workers`` contiguous slices on threads.

    ``workers`` follows :data:`sfuq.conventions.JOBS_RULE` (k >= 1, or -1 for every core; None
    is 1). The compiled kernels release the GIL, so threads use several cores without copying
    inputs; every element is computed independently, so the result does not depend on
    ``workers``.
    """
    workers = resolve_jobs(workers, "workers")
    workers = min(workers, max(1, size // 1024))
    if workers == 1:
        work(0, size)
        return
    # (deferred: concurrent.futures imports logging, which one vehicle of sfuq solve does not
    # need)
    from concurrent.futures import ThreadPoolExecutor

    bounds = np.linspace(0, size, workers + 1).astype(np.int64)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for f in [pool.submit(work, int(bounds[k]), int(bounds[k + 1])) for k in range(workers)]:
            f.result()


INTERPRETED_STEPS = 100_000
"""Most calls of the interpreted kernel's functions in one :func:`solve` (about 0.5 s at 4-5 us
a call, half of what importing numba and loading the compiled kernel take): a nominal vehicle
makes about 70, a vehicle settled by the drag fallback about 40 000; beyond this the vehicles
are solved compiled (:func:`sfuq._jit.budget`)."""


def kernel_module(interpreted: bool = False):
    """The compiled kernel :mod:`sfuq._kernel` (numba), or with ``interpreted`` the same source
    run in the interpreter (:func:`sfuq._jit.interpreted`: no numba imported; the same
    functions, constants and output layout, about 10^4 times slower per vehicle, so for a few
    vehicles only)."""
    if interpreted:
        return run_interpreted("sfuq._kernel")
    from . import _kernel  # (deferred: one vehicle of ``sfuq solve`` runs it interpreted)

    return _kernel


def solve(planet_mass, surface_pressure, params: Params | None = None,
          staging: str = "reliability", workers: int | None = None,
          planet_radius=None, interpreted: bool = False) -> Solution:
    """Optimize the launch vehicle for every planet, pressure and parameter set.

    Parameters
    ----------
    planet_mass : array_like
        Planet mass [Earth masses], > 0.
    surface_pressure : array_like
        Surface pressure [bar], >= 0.
    params : Params, optional
        Model parameters (scalars or arrays); the paper's nominal values by default.
    staging : {"reliability", "idealized"}
        Stage-count rule, see :data:`STAGING_RULES`.
    workers : int, optional
        Threads to spread the vehicles over (default 1; -1: one per core); results do not
        depend on it.
    planet_radius : array_like, optional
        A measured planet radius [Earth radii], > 0, broadcast like ``planet_mass``; None (the
        default) or NaN elements mean the model's R = R_E mu^beta (Eq. radius). See Notes.
    interpreted : bool
        Run the kernel's own source in the interpreter instead of compiled
        (:func:`kernel_module`): the same numbers, without the second or so that importing
        numba and loading the compiled code take, at about 10 ms per vehicle; for a handful of
        vehicles (``sfuq solve``). Where the interpreter cannot follow the compiled code (an
        operation that overflows or divides by zero, on which Python raises) or would take
        longer than loading it (:data:`INTERPRETED_STEPS`), the vehicles are solved compiled.

    Returns
    -------
    Solution
        Arrays of the broadcast shape of ``planet_mass``, ``surface_pressure``,
        ``planet_radius`` and every field of ``params``.

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) for an input outside its domain (including NaN or inf), naming it, the
        allowed range and how many elements were bad; for an unknown ``staging`` or a bad
        ``workers``.

    Notes
    -----
    Per vehicle: the drag loss is seeded at 118 m/s per bar; n* minimizes m0(n) R_s^-n over
    n = 1 .. max_stages (Eqs. mwet, mexp, nstar); the drag loss is recomputed from that
    vehicle's m0 and m1 (Eqs. drag, expatmo, adrag) and the two steps repeat until it changes by
    less than 1e-6 (relative). Engines follow Eqs. (mdot) and (neng); the constraints
    N_eng <= N_max and m0 <= m0_max are applied afterwards. A vehicle that cannot be built gets
    ``binding_code = 3`` ("staging"), never an exception or a NaN; the outputs that have no
    value then are masked (:data:`NO_VEHICLE_MASKED`).

    A measured radius R replaces Eq. (radius) in the vehicle: g = G M / R^2, v_esc =
    sqrt(2 G M / R), and through g the gravity loss, the scale height, the ascent speed (drag)
    and the engine count. The mass-radius exponent beta (``params.mass_radius_exponent``) then
    no longer sets any of these, but it still sets the geophysical screen of ``spacefaring``:
    Ra = Ra_E mu^a with a = 1.54 + 0.75 (1 - 2 beta) - 0.175 and Rm = Rm_E mu^((0.5 + 2 beta)/3
    + beta) (Eqs. rascale-rm). Those are interior scalings, derived with the mantle depth,
    the core radius and the heat flux q ~ M / R^2 all following R ~ mu^beta; a measured outer
    radius (which an atmosphere or a volatile layer can inflate) says nothing about the core
    and mantle, so the screen keeps the scaling law and its uncertain exponent.

    References
    ----------
    Som, S. M., "Multistage Rocket Optimization, Geophysics, and the Spacefaring Envelope of
    Habitable Super-Earths", Proc. IAU Symp. 404 (2024).
    """
    if interpreted:
        kernel = kernel_module(True)
        try:
            with (np.errstate(divide="raise", over="raise", invalid="raise"),
                  interpreter_budget(INTERPRETED_STEPS)):
                return solve_with(kernel.solve_flat, planet_mass, surface_pressure, params,
                                  staging, 1, planet_radius, interpreted=True)
        except DomainError:
            raise
        except (ArithmeticError, ValueError, OverBudget):
            # numba's inf, NaN or wrapped integer where Python raises, or more work than
            # loading the compiled kernel: compiled, below
            pass
    return solve_with(kernel_module().solve_flat, planet_mass, surface_pressure, params, staging,
                      workers, planet_radius)


def solve_with(solve_flat, planet_mass, surface_pressure, params: Params | None,
               staging: str, workers: int | None, planet_radius, spacefaring=None,
               interpreted: bool = False) -> Solution:
    """:func:`solve` with another compiled vehicle model: ``solve_flat`` takes the arguments
    and fills the output layout of :func:`sfuq._kernel.solve_flat` (the optimal delta-v
    split, :func:`sfuq.dvsplit.solve_optimal`, is the other). ``spacefaring``: None when the
    compiled model decides the geophysical screen itself (row 2 of its flag outputs), else a
    function of (binding codes, planet masses [Earth masses], mass-radius exponents [-]), all
    of the broadcast shape, giving ``spacefaring``. ``interpreted``: ``solve_flat`` is the
    interpreted kernel's (:func:`kernel_module`), and numba is not loaded for the layout.
    Units and the result as in :func:`solve`.
    """
    params = Params() if params is None else params
    reliability = check_staging(staging)
    inputs, shape, kshape, strides = prepare_inputs(planet_mass, surface_pressure, params,
                                                    planet_radius, interpreted)
    size = int(np.prod(kshape))
    layout = kernel_module(interpreted)
    fout, iout, bout = layout.empty_outputs(size)
    run_parallel(lambda a, b: solve_flat(inputs, kshape, strides, reliability, a, b,
                                         fout[:, a:b], iout[:, a:b], bout[:, a:b]),
                 size, workers)
    out = {name: fout[i].reshape(shape) for i, name in enumerate(layout.FLOAT_OUTPUTS)}
    for i, name in enumerate(layout.INT_OUTPUTS):
        out[name] = iout[i].reshape(shape)
    # no vehicle (0 stages): mask the outputs that have no value there, over the kernel's arrays
    none = out["stages"] == 0
    for name in NO_VEHICLE_MASKED:
        out[name] = np.ma.MaskedArray(out[name], mask=none, copy=False)
    out["binding_code"] = bout[0].reshape(shape)
    out["drag_converged"] = bout[1].view(bool).reshape(shape)
    if spacefaring is None:  # binding "none" and geophysics_plausible, decided in the kernel
        out["spacefaring"] = bout[2].view(bool).reshape(shape)
    else:
        out["spacefaring"] = spacefaring(
            out["binding_code"], np.broadcast_to(np.asarray(planet_mass, dtype=float), shape),
            np.broadcast_to(np.asarray(params.mass_radius_exponent, dtype=float), shape))
    # the inputs as read-only broadcast views of private copies: not materialized on the grid
    # (a scalar pressure costs nothing), and not tied to the caller's arrays
    return Solution(
        planet_mass=np.broadcast_to(np.array(planet_mass, dtype=float), shape),
        surface_pressure=np.broadcast_to(np.array(surface_pressure, dtype=float), shape),
        planet_radius=(None if planet_radius is None
                       else np.broadcast_to(np.array(planet_radius, dtype=float), shape)),
        staging=staging,
        params=params,
        **out,
    )
