"""The spacefaring ceiling: the first planet mass at which the optimized vehicle is infeasible.

docs/model.md "Constraints, feasibility, ceiling": the engine count is a sawtooth in planet mass
(m0 drops about 3% whenever n* steps up), so the ceiling is the *first* crossing, searched from
the lower mass bound upward. Nominal values: 11.58 Earth masses at 1 bar (the paper's "about
11.5" is the last feasible point of a 0.1 grid), 25.80 with idealized staging.

Search (in :func:`sfuq._kernel._ceiling_one`), one tooth of the sawtooth at a time: at a feasible
mass with optimal stage count n, the vehicle with n stages held fixed stays feasible up to its own
crossing, which is bracketed by steps of factor 1.5 and located by regula falsi to ``tol``;
wherever the optimized vehicle has at least n stages it is at least as light, so it is feasible
there too. The optimized vehicle is solved at the last step before the crossing and at both ends
of the final bracket. More stages there: n* has stepped up and the next tooth starts there (and
if it stepped up inside the final bracket, the bracket is searched for a tooth narrower than
``tol``). Fewer stages: n* fell below n on the way (it does on small planets at high pressure,
where drag dominates: 18 stages at 0.1 Earth masses and 10 bar, 12 at 9.5, 13 at 10.4 for one
draw of the default priors), where the n-stage vehicle can be lighter than the optimized one and
proves nothing, so the tooth is searched again with the smaller count. Infeasible at the far end
with n stages: that is the ceiling. Once a tooth was searched again with fewer
stages, the stage count tracked is n* at one mass, and n* can dip below it in between (from 12
stages at 0.1 Earth masses down to 4 and back up, tooth by tooth, at 10 bar with drag
coefficients near 0.9): the ceiling found is then checked against the crossings of vehicles with
one stage fewer, and fewer again while those are the optimum where they cross
(:func:`sfuq._kernel._fewer_stage_crossings`). This needs a few dozen vehicle evaluations instead
of thousands on a fine grid. It assumes that the fixed-n vehicle's margin falls with mass and that
n* does not dip below n between two masses where it is at least n, both checked against
brute-force grids in the tests. Where the drag coupling has several self-consistent vehicles
(stage counts of 2 and 6 for the same planet) and the iteration from the seed lands on one or
the other from one planet mass to the next, far outside the default priors (structural
fractions near 0.4, stage reliabilities near 0.5, drag coefficients near 2, tens of bar),
feasibility flickers between them and no search short of a fine scan finds the first flicker.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from . import _kernel
from .conventions import BINDING_NAMES
from .errors import DomainError
from .geophysics import geophysical_floor
from .model import Params, check_staging, prepare_inputs, run_parallel

__all__ = ["Ceiling", "ceiling", "ceiling_with", "floor", "MASS_SEARCH_RANGE", "CEILING_TOL"]

MASS_SEARCH_RANGE = (0.1, 100.0)
"""Default planet-mass search range of the ceiling [Earth masses]."""
CEILING_TOL = 1.0e-3
"""Default width of the final bracket [Earth masses]."""


@dataclass(frozen=True)
class Ceiling:
    """Ceilings for every parameter set and pressure.

    Attributes
    ----------
    mass : ndarray
        First infeasible planet mass [Earth masses], located within ``tol`` (the reported mass is
        the infeasible end of a bracket whose other end is feasible). Censored values: ``inf``
        where the vehicle is feasible up to the upper search bound (:attr:`censored`, the
        ceiling lies above it), and the lower search bound itself where the vehicle is already
        infeasible there (:attr:`censored_below`, the ceiling lies at or below it).
    binding_code : ndarray of int8
        Constraint failing at the ceiling (1 engines, 2 launch_mass, 3 staging; 0 when
        censored above).
    search_range : tuple of float
        [Earth masses].
    tol : float
        [Earth masses].
    staging : str
    surface_pressure : ndarray
        [bar] (broadcast to the shape of :attr:`mass`; a read-only view of a copy of the input).
    params : Params or None
        The parameters searched with (their arrays broadcast to the shape of :attr:`mass`).
    """

    mass: np.ndarray
    binding_code: np.ndarray
    search_range: tuple[float, float]
    tol: float
    staging: str
    surface_pressure: np.ndarray | None = None
    params: Params | None = None

    @property
    def binding(self) -> np.ndarray:
        """Name of the constraint failing at the ceiling ("none" when censored above)."""
        return np.asarray(np.asarray(BINDING_NAMES, dtype=object)[self.binding_code])

    @property
    def censored(self) -> np.ndarray:
        """Feasible up to the upper search bound [bool]: the ceiling lies above it."""
        return np.isinf(self.mass)

    @property
    def censored_below(self) -> np.ndarray:
        """Infeasible already at the lower search bound [bool]: the ceiling lies at or below it,
        and :attr:`mass` holds the bound, not a located crossing."""
        return self.mass == self.search_range[0]

    def to_frame(self, all_parameters: bool = False) -> pd.DataFrame:
        """A tidy DataFrame: one row per parameter set and pressure, in C order of the shape.

        Parameters
        ----------
        all_parameters : bool
            Give every parameter a column; by default only those given as arrays.

        Returns
        -------
        pandas.DataFrame
            ``surface_pressure`` [bar]; the parameters [units of
            :data:`sfuq.params.PARAMETERS`]; ``ceiling`` [Earth masses] (``inf`` when censored
            above, the lower search bound when censored below); ``censored_above`` and
            ``censored_below`` [bool]; ``binding`` (categorical). The search range, ``tol`` and
            the staging rule are in ``DataFrame.attrs``.
        """
        shape = np.shape(self.mass)
        cols: dict[str, object] = {}
        if self.surface_pressure is not None:
            cols["surface_pressure"] = np.broadcast_to(self.surface_pressure, shape).ravel()
        if self.params is not None:
            cols.update(self.params.columns(shape, all_parameters))
        cols["ceiling"] = np.ravel(self.mass)
        cols["censored_above"] = np.ravel(self.censored)
        cols["censored_below"] = np.ravel(self.censored_below)
        cols["binding"] = pd.Categorical(np.ravel(self.binding), categories=list(BINDING_NAMES))
        df = pd.DataFrame(cols)
        df.attrs.update(search_range=tuple(self.search_range), tol=self.tol,
                        staging=self.staging, unit="Earth masses")
        return df


def ceiling(surface_pressure, params: Params | None = None, staging: str = "reliability",
            mass_range: tuple[float, float] = MASS_SEARCH_RANGE, tol: float = CEILING_TOL,
            workers: int | None = None) -> Ceiling:
    """First planet mass at which the optimized vehicle is infeasible.

    Parameters
    ----------
    surface_pressure : array_like
        [bar]; broadcasts against the fields of ``params``.
    params : Params, optional
        Nominal by default.
    staging : {"reliability", "idealized"}
    mass_range : (float, float)
        Search range [Earth masses].
    tol : float
        Bracket width [Earth masses].
    workers : int, optional
        Threads to spread the searches over (default 1; -1: one per core); results do not
        depend on it.

    Returns
    -------
    Ceiling

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) for a pressure or parameter outside its domain, a bad ``mass_range``,
        ``tol``, ``staging`` or ``workers``.
    """
    return ceiling_with(_kernel.ceiling_flat, surface_pressure, params, staging, mass_range,
                        tol, workers)


def ceiling_with(ceiling_flat, surface_pressure, params: Params | None, staging: str,
                 mass_range: tuple[float, float], tol: float, workers: int | None) -> Ceiling:
    """:func:`ceiling` with another compiled vehicle model: ``ceiling_flat`` takes the
    arguments of :func:`sfuq._kernel.ceiling_flat` (the optimal delta-v split's,
    :func:`sfuq.dvsplit.ceiling_optimal`, is the other). Units and the result as in
    :func:`ceiling`."""
    params = Params() if params is None else params
    reliability = check_staging(staging)
    lo, hi = float(mass_range[0]), float(mass_range[1])
    if not (0.0 < lo < hi < np.inf):
        raise DomainError(f"mass_range must satisfy 0 < low < high < inf [Earth masses], got "
                          f"{mass_range!r}")
    if not (0.0 < tol < hi - lo):
        raise DomainError(f"tol must lie in (0, {hi - lo:g}) Earth masses, got {tol!r}")
    inputs, shape, kshape, strides = prepare_inputs(lo, surface_pressure, params)
    size = int(np.prod(kshape))
    mass = np.empty(size)
    code = np.empty(size, dtype=np.int64)
    run_parallel(lambda a, b: ceiling_flat(inputs, kshape, strides, reliability, lo, hi,
                                           float(tol), a, b, mass[a:b], code[a:b]),
                 size, workers)
    return Ceiling(mass=mass.reshape(shape), binding_code=code.astype(np.int8).reshape(shape),
                   search_range=(lo, hi), tol=float(tol), staging=staging,
                   surface_pressure=np.broadcast_to(np.array(surface_pressure, dtype=float),
                                                    shape),
                   params=params)


def floor(params: Params | None = None) -> np.ndarray:
    """Smallest planet mass that passes the geophysical screen (robust convection, Ra >= 1e6,
    and an active dynamo, Rm >= 50) [Earth masses].

    With the ceiling this bounds a sample's envelope: the planet is spacefaring for
    floor <= mass < ceiling as long as the vehicle is feasible everywhere below its first
    crossing and nowhere above it. The floor depends only on the mass-radius exponent and has a
    closed form (:func:`sfuq.geophysics.geophysical_floor`); 0.0834 Earth masses at the nominal
    beta = 0.27, where convection binds.

    Parameters
    ----------
    params : Params, optional
        Nominal by default; only ``mass_radius_exponent`` [-] enters.

    Returns
    -------
    numpy.ndarray
        The floor [Earth masses], the shape of ``params.mass_radius_exponent``.
    """
    params = Params() if params is None else params
    if not isinstance(params, Params):
        raise TypeError(f"params must be a sfuq.model.Params, got {type(params).__name__}")
    return geophysical_floor(params.mass_radius_exponent)
