"""The probability that one planet is spacefaring under a set of priors, without a study.

:func:`planet_probability` draws the priors as a ``[map]`` run of a study would (the same
generator, :meth:`sfuq.runs.base.RunKind.generator` of the map's run kind: child ``seed_index``
of ``SeedSequence(seed)``; the same sampler and sample size), solves the vehicle at one planet
mass and surface pressure for every sample, and summarizes: P(spacefaring) and P(feasible
vehicle) with their intervals (from the spread of the sample's independent replicates, or
Wilson's for independent draws), the share of each binding constraint, and the 5/50/95% points
of the launch mass and of the engine count over the feasible samples. A one-cell ``[map]``
study with the same seed, sampler, sample size and replicates gives the same probability,
interval and vehicles (the tests check it). This is ``sfuq solve --priors``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .constants import TONNE
from .conventions import BINDING_NAMES, MAX_SAMPLE_BYTES, human_bytes
from .errors import SfuqError
from .model import Params, solve
from .runs import run_kind
from .sampling import SAMPLERS, default_replicates, sample
from .stats.intervals import probability_interval

__all__ = ["QUANTILES", "planet_probability", "probability_interval", "format_probability"]

QUANTILES = (0.05, 0.5, 0.95)
"""Quantile levels reported for the launch mass and the engine count."""


def map_generator(seed: int) -> np.random.Generator:
    """The generator a ``[map]`` run of a study with this seed draws its sample from."""
    return run_kind("map").generator(seed)


def planet_probability(priors, planet_mass: float, surface_pressure: float, *,
                       samples: int = 4096, sampler: str = "sobol", seed: int = 0,
                       staging: str = "reliability", conf_level: float = 0.95,
                       replicates: int | None = None) -> dict[str, Any]:
    """P(spacefaring) of one planet under priors, with its uncertainty.

    Parameters
    ----------
    priors : sfuq.priors.PriorSet
        The priors (e.g. ``load_priors("priors/default.toml")``).
    planet_mass : float
        [Earth masses].
    surface_pressure : float
        [bar].
    samples : int
        Number of prior samples (a power of two for ``sobol``).
    sampler : {"mc", "lhs", "sobol"}
        How the priors are sampled, as in a ``[map]`` run.
    seed : int
        Seed; the sample is the one a ``[map]`` run of a study with this seed draws.
    staging : {"reliability", "idealized"}
        Stage-count rule.
    conf_level : float
        Coverage of the intervals, in (0, 1).
    replicates : int, optional
        Independent replicates of the sample, as ``[map] replicates``; default that of a
        ``[map]`` run (:func:`sfuq.sampling.default_replicates`: 8 for ``sobol`` and ``lhs``
        when samples is a multiple of 8 and at least 64).

    Returns
    -------
    dict
        Plain Python values: the inputs; ``n``; ``spacefaring`` and ``feasible``, each with
        ``p``, ``se``, ``low``, ``high`` [-], ``method`` (see :func:`probability_interval`)
        and ``count``; ``binding``:
        share of samples per binding constraint [-]; ``n_feasible``; ``launch_mass_t`` and
        ``engines``: the 5/50/95% points over the feasible samples ([t] and [-]; None when no
        sample is feasible).

    Raises
    ------
    SfuqError
        A bad mass, pressure, sample size, sampler or confidence level.
    """
    if not (np.isfinite(planet_mass) and planet_mass > 0):
        raise SfuqError(f"--mass must be a positive planet mass [Earth masses], got "
                        f"{planet_mass:g}")
    if not (np.isfinite(surface_pressure) and surface_pressure >= 0):
        raise SfuqError(f"--pressure must be >= 0 [bar], got {surface_pressure:g}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SfuqError(f"--samples must be a positive integer, got {samples!r}")
    columns = max(1, priors.dimension)
    if samples * columns * 8 > MAX_SAMPLE_BYTES:  # before the sample exists
        raise SfuqError(f"--samples {samples} gives a sample matrix of {samples} x {columns} "
                        f"values, which needs {human_bytes(samples * columns * 8)}; the limit "
                        f"is {human_bytes(MAX_SAMPLE_BYTES)}: lower --samples")
    if sampler not in SAMPLERS or sampler == "saltelli":
        raise SfuqError(f"--sampler must be one of mc, lhs, sobol, got {sampler!r}")
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"--conf-level must lie in (0, 1), got {conf_level!r}")
    reps = default_replicates(sampler, samples) if replicates is None else int(replicates)
    if reps < 1 or samples % reps:
        raise SfuqError(f"--replicates: {samples} samples cannot be split into {reps} equal "
                        "replicates")
    x = sample(priors, samples, sampler, rng=map_generator(seed), replicates=reps)
    # as the engine evaluates a map chunk: samples down the first axis, the cell along the second
    params = Params(**priors.fixed, **{p: x[:, j].reshape(-1, 1)
                                       for j, p in enumerate(priors.sampled)})
    sol = solve(np.array([[float(planet_mass)]]), np.array([[float(surface_pressure)]]), params,
                staging=staging)

    def flat(a):
        return np.ascontiguousarray(np.broadcast_to(a, (samples, 1))).reshape(-1)

    sf, feas = flat(sol.spacefaring).astype(bool), flat(sol.feasible).astype(bool)
    codes = flat(sol.binding_code).astype(np.int64)
    out: dict[str, Any] = {
        "planet_mass": float(planet_mass), "surface_pressure": float(surface_pressure),
        "priors": str(priors.path) if priors.path else None,
        "prior_overrides": list(priors.overrides), "samples": samples, "sampler": sampler,
        "seed": seed, "staging": staging, "conf_level": conf_level, "n": samples,
        "replicates": reps,
    }
    rep = np.arange(samples) // (samples // reps)  # rows [r m, (r + 1) m): replicate r
    for key, hit in (("spacefaring", sf), ("feasible", feas)):
        r = probability_interval(np.bincount(rep[hit], minlength=reps),
                                 np.bincount(rep, minlength=reps), conf_level,
                                 iid=sampler == "mc")
        out[key] = {**r, "count": int(hit.sum())}
    counts = np.bincount(codes, minlength=len(BINDING_NAMES))
    out["binding"] = {name: float(counts[i] / samples) for i, name in enumerate(BINDING_NAMES)}
    out["n_feasible"] = int(feas.sum())
    probs = list(QUANTILES)
    if feas.any():
        lm = flat(sol.launch_mass)[feas] / TONNE
        eng = flat(sol.engines)[feas].astype(float)
        out["launch_mass_t"] = dict(zip(("q05", "q50", "q95"),
                                        map(float, np.quantile(lm, probs)), strict=True))
        out["engines"] = dict(zip(("q05", "q50", "q95"), map(float, np.quantile(eng, probs)),
                                  strict=True))
    else:
        out["launch_mass_t"] = out["engines"] = None
    return out


def format_probability(d: dict[str, Any]) -> str:
    """The text ``sfuq solve --priors`` prints."""
    cl = f"{100 * d['conf_level']:g}%"
    src = d["priors"] or "the priors"
    if d["prior_overrides"]:
        src += " with " + ", ".join(d["prior_overrides"])
    reps = (f", {d['replicates']} independent replicates" if d["replicates"] > 1 else "")
    lines = [f"Planet {d['planet_mass']:g} M_E, surface pressure {d['surface_pressure']:g} bar, "
             f"staging {d['staging']}: {d['n']} {d['sampler']} samples of {src} (seed "
             f"{d['seed']}{reps})", ""]
    for key, label in (("spacefaring", "P(spacefaring)"), ("feasible", "P(feasible vehicle)")):
        r = d[key]
        lines.append(f"{label:<19} = {r['p']:.4f} +/- {r['se']:.4f}  ({cl} interval "
                     f"{r['low']:.4f} - {r['high']:.4f}; {r['count']} of {d['n']})")
    lines.append(f"Intervals: {d['spacefaring']['method']}.")
    lines.append("Binding constraint (share of samples): " + ", ".join(
        f"{k} {v:.4f}" for k, v in d["binding"].items()))
    if d["launch_mass_t"] is None:
        lines.append("No sample gives a feasible vehicle: no launch mass or engine count to "
                     "summarize.")
    else:
        lm, eng = d["launch_mass_t"], d["engines"]
        lines += [f"Over the {d['n_feasible']} feasible samples:     5%            50%"
                  "            95%",
                  f"  launch mass [t]   {lm['q05']:>14,.1f} {lm['q50']:>14,.1f} "
                  f"{lm['q95']:>14,.1f}",
                  f"  engines [-]       {eng['q05']:>14,.1f} {eng['q50']:>14,.1f} "
                  f"{eng['q95']:>14,.1f}"]
    lines.append("Spacefaring = feasible vehicle, Ra >= 1e6 and Rm >= 50. The same sample as a "
                 "one-cell [map] run with this seed, sampler, sample size and replicates.")
    return "\n".join(lines)
