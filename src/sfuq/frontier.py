"""Technology frontiers: the sample matrix of a study's ``frontier`` run.

A frontier (:class:`sfuq.runs.frontier.Frontier`) asks what two parameters - say
``isp_lower`` [s] and ``structural_fraction`` [-] - would have to be for the ceiling to reach a
target planet mass: the ceiling is found on every point of an (x, y) grid at the frontier's
pressures, and the report draws its contours (:mod:`sfuq.analyses.frontier`).

The parameters off the grid are held at

* ``others = "nominal"``: the paper's values (the defaults of :class:`sfuq.params.Params`), one
  row per grid point;
* ``others = "priors"``: ``samples_per_point`` draws of the study's priors (with the sampler the
  frontier names), drawn once and used at every grid point, so that neighbouring points differ
  by x and y only and the contours of the median stay smooth. The grid parameters' own priors
  are not used; parameters the prior file fixes keep its values.

All frontiers of a study form one sample matrix: frontier after frontier, grid point after grid
point (x outer, y inner), draw after draw, so that row ``offset + (i * ny + j) * k + r`` is x
value ``i``, y value ``j`` and draw ``r`` of the frontier at ``offset`` with ``k`` draws per
point. Its columns are every parameter that some row sets away from its nominal value (the grid
parameters, and for a ``priors`` frontier the sampled and fixed parameters of the priors), in the
order of :data:`sfuq.params.PARAMETERS`; every other parameter is nominal. The draws of frontier
``f`` come from child ``f`` of the run's generator, so adding a frontier at the end of a study
leaves the draws of the others unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .params import PARAMETERS
from .priors import PriorSet
from .runs.frontier import Frontier, FrontierRun
from .sampling import sample

__all__ = ["design", "frontier_columns", "layout"]


def frontier_columns(run: FrontierRun, priors: PriorSet) -> tuple[str, ...]:
    """The parameters that are columns of the frontier run's sample matrix, in
    :data:`sfuq.params.PARAMETERS` order."""
    wanted = set()
    for f in run.frontiers:
        wanted |= {f.x.parameter, f.y.parameter}
        if f.others == "priors":
            wanted |= set(priors.sampled) | set(priors.fixed)
    return tuple(n for n in PARAMETERS if n in wanted)


def _prior_box(priors: PriorSet, name: str) -> dict[str, Any]:
    """The 5% and 95% points of a parameter's prior [unit of the parameter], and whether the
    priors sample it (else both are its fixed or nominal value)."""
    if name in priors.sampled:
        lo, hi = priors[name].quantile(np.array([0.05, 0.95]))
        return {"q05": float(lo), "q95": float(hi), "sampled": True}
    v = float(priors.fixed.get(name, PARAMETERS[name].nominal))
    return {"q05": v, "q95": v, "sampled": False}


def layout(run: FrontierRun, priors: PriorSet) -> list[dict[str, Any]]:
    """Where each frontier sits in the sample matrix, JSON-ready (stored in the run's record).

    Returns
    -------
    list of dict
        Per frontier: its configuration (``name``, ``x``, ``y``, ``pressures``, ``others``,
        ``levels``, ...), ``offset`` and ``rows`` in the matrix, ``samples_per_point``,
        ``nominal`` (the paper's value of x and y [their units]), ``prior_box`` (per axis,
        the 5% and 95% points of the prior and whether the priors sample it) and ``held``
        (every other column of the matrix: the value it is held at, None where drawn).
    """
    names = frontier_columns(run, priors)
    out, offset = [], 0
    for f in run.frontiers:
        rec = f.config()
        held = {}
        for n in names:
            if n in (f.x.parameter, f.y.parameter):
                continue
            if f.others == "priors" and n in priors.sampled:
                held[n] = None
            elif f.others == "priors" and n in priors.fixed:
                held[n] = float(priors.fixed[n])
            else:
                held[n] = float(PARAMETERS[n].nominal)
        rec.update(offset=offset, rows=f.rows, samples_per_point=f.samples_per_point, held=held,
                   nominal={"x": PARAMETERS[f.x.parameter].nominal,
                            "y": PARAMETERS[f.y.parameter].nominal},
                   prior_box={"x": _prior_box(priors, f.x.parameter),
                              "y": _prior_box(priors, f.y.parameter)})
        out.append(rec)
        offset += f.rows
    return out


def _draws(f: Frontier, priors: PriorSet, rng: np.random.Generator) -> np.ndarray:
    """The frontier's draws of the priors, shape (samples_per_point, priors.dimension)."""
    return sample(priors, f.samples_per_point, f.sampler, rng=rng)


def design(run: FrontierRun, priors: PriorSet, rng=None) -> tuple[np.ndarray, tuple[str, ...]]:
    """The frontier run's sample matrix (see the module docstring for its layout).

    Parameters
    ----------
    run : FrontierRun
    priors : PriorSet
        The study's priors (used by ``others = "priors"`` frontiers).
    rng : None, int, SeedSequence or Generator
        The run's randomness (SPEC 7); frontier ``f`` draws from its child ``f``.

    Returns
    -------
    values : numpy.ndarray, shape (run.samples, len(names))
        Parameter values [units of the parameters].
    names : tuple of str
        The columns (:func:`frontier_columns`).
    """
    names = frontier_columns(run, priors)
    col = {n: j for j, n in enumerate(names)}
    children = np.random.default_rng(rng).spawn(len(run.frontiers))
    values = np.empty((run.samples, len(names)))
    offset = 0
    for f, child in zip(run.frontiers, children, strict=True):
        block = values[offset:offset + f.rows]
        block[:] = [PARAMETERS[n].nominal for n in names]
        k = f.samples_per_point
        if f.others == "priors":
            for n, v in priors.fixed.items():
                block[:, col[n]] = v
            draws = _draws(f, priors, child)
            for j, n in enumerate(priors.sampled):
                block[:, col[n]] = np.tile(draws[:, j], f.points)
        xx, yy = np.meshgrid(np.asarray(f.x.values), np.asarray(f.y.values), indexing="ij")
        block[:, col[f.x.parameter]] = np.repeat(xx.ravel(), k)
        block[:, col[f.y.parameter]] = np.repeat(yy.ravel(), k)
        offset += f.rows
    return values, names
