"""Known planets (run ``planets``, table ``planets``): reduction, merge, section.

Per chunk and planet the reduction keeps, over the rows of the probability sample: exact counts
(draws, spacefaring under the run's composition, spacefaring under any composition, rocky,
spacefaring and rocky, feasible vehicle, geophysical screen passed, and each binding
constraint, ``composition`` for a draw the composition screen rejects),
a log-bucket histogram (:class:`sfuq.stats.sketch.LogHistogram`) of the launch mass of relative
accuracy :data:`ALPHA_LAUNCH_MASS` and the exact count of each engine number, both over the
draws in which a vehicle exists (binding constraint other than ``staging``, so a vehicle over the
engine or launch-mass limit counts), and histograms of the mass and the radius used of relative
accuracy :data:`ALPHA_PLANET`, with the exact smallest and largest value of each (a quantile is
clipped into them: exact for a planet without errors, never further from the exact quantile).
Over the rows of the planets' Sobol' designs it keeps the analysed output and the
(composition-aware) spacefaring indicator of every row, which the merge places in design order.
Counts and histograms merge exactly and in any order.

The section writes ``tables/planets.csv`` (columns ``pl_name`` and ``p_spacefaring`` first; see
:meth:`Planets.planets_table`), the skipped catalog rows, the per-planet Sobol' indices of the
groups ``planet`` (its measured mass, radius and orientation), ``pressure`` (the unknown surface
pressure, when it is drawn) and ``technology`` (the sampled model parameters), estimated with
SALib (:func:`sfuq.stats.sobol.sobol_indices`) on the report's workers, and four figures: the
catalog on a mass-radius diagram with the rocky curves, the planets against the
probability-of-spacefaring map (drawn from the study's ``[map]`` run when it has one), a forest
plot of P(spacefaring) with its interval, and the Sobol' shares.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..catalog import FLAGS
from ..constants import TONNE
from ..errors import SfuqError
from ..figstyle import log_axis, margins
from ..massradius import ZENG2016_MASS_RANGE, earthlike_radius, silicate_radius
from ..outputs import as_float
from ..sampling import SaltelliDesign, spawn
from ..stats.differences import mover_difference
from ..stats.intervals import binomial_proportion, probability_interval
from ..stats.sketch import HistogramSum, LogHistogram, PairSum, unique_pairs
from ..stats.sobol import sobol_indices
from .base import Analysis, ReportContext, binding_codes, chunk_is_empty, nonempty_parts
from .common import compare_by_model, fmt, pm, side_by_side
from .maps import cell_edges, to_grid
from .registry import register

if TYPE_CHECKING:
    from matplotlib.figure import Figure

ALPHA_LAUNCH_MASS = 5.0e-3
"""Relative accuracy of the launch-mass quantiles (0.5%, as the map's medians)."""
ALPHA_PLANET = 1.0e-4
"""Relative accuracy of the quantiles of the mass and radius used (0.01%, far below every
measurement error of a catalog)."""
QUANTILES = (0.05, 0.5, 0.95)
"""Quantile levels of the per-planet launch mass, engines, mass and radius."""
FIRST_COLUMNS = ("pl_name", "p_spacefaring")
"""The first columns of ``tables/planets.csv``."""


def _planets(info: dict[str, Any]) -> list[dict[str, Any]]:
    planets = (info or {}).get("planets")
    if not planets:
        raise SfuqError("planets run: the run record lists no planets (a manifest of sfuq run "
                        "is needed)")
    return planets


def _output(info: dict[str, Any]) -> str | None:
    sobol = (info or {}).get("sobol")
    return None if not sobol else str(sobol.get("output", "engine_demand"))


class Planets(Analysis):
    """P(spacefaring) and its context per catalog planet, and the Sobol' split of its
    uncertainty into measurement, pressure and technology."""

    name = "planets"
    after = ("map",)  # the map it draws the planets on
    run = "planets"
    order = 60
    summary_order = 60
    seed_index = 5
    cost_rank = 6
    tables = ("planets",)
    version = 2
    columns = None  # the Sobol' output is a run setting; all columns are read

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def findings(self, summary: dict):
        """See :meth:`Analysis.findings`: how many catalog planets are likely spacefaring, and
        which group of assumptions decides most of them."""
        lines = summary_lines(summary)
        count = [x for x in lines if x.startswith("Known planets (")][:1]
        group = [x for x in lines if x.startswith("The group with the largest")][:1]
        return ([(x, ("planets_forest", "planets"), (x,)) for x in count]
                + [(x, ("planets_sobol",), (x,)) for x in group])

    def compare(self, ctx) -> bool:
        """See :func:`compare_planets`."""
        return compare_planets(ctx)

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}
        from ..model import BINDING_NAMES

        c = columns["planets"]
        k = len(_planets(info))
        pl = np.asarray(c["pl_index"], dtype=np.int64)
        if pl.size and (pl.min() < 0 or pl.max() >= k):
            raise SfuqError(f"planets run: pl_index outside 0..{k - 1}")
        design = np.asarray(c["design"], dtype=np.int64)
        main = design == 0
        g = pl[main]
        nb = len(BINDING_NAMES)
        b = binding_codes(c["binding"])[main].astype(np.int64)
        vehicle = b != BINDING_NAMES.index("staging")
        gv = g[vehicle]
        lm = np.asarray(c["launch_mass"], dtype=float)[main][vehicle]
        eng = np.asarray(c["engines"][main][vehicle], dtype=np.int64)  # (NA where no vehicle)
        if eng.size and eng.min() < 0:
            raise SfuqError("planets run: a vehicle with a negative engine count")
        eg, ev, ec = sum_pairs(gv, eng, np.ones(eng.size, dtype=np.int64))

        flags = _verdicts(c, info)

        def count(flag):
            return np.bincount(g[flags[flag][main]], minlength=k).astype(np.int64)

        mass = np.asarray(c["planet_mass"], dtype=float)[main]
        radius = np.asarray(c["planet_radius"], dtype=float)[main]
        out: dict[str, Any] = {
            "n_planets": np.array(k, dtype=np.int64),
            "n": np.bincount(g, minlength=k).astype(np.int64),
            "spacefaring": count("spacefaring"), "feasible": count("feasible"),
            "geophysics": count("geophysics"), "rocky": count("rocky"),
            "spacefaring_any": count("spacefaring_any"),
            "spacefaring_rocky": count("spacefaring_rocky"),
            # a draw screened out by its composition binds "composition" (code nb)
            "binding": np.bincount(g * (nb + 1) + np.where(flags["screened"][main], nb, b),
                                   minlength=k * (nb + 1)).reshape(k, nb + 1).astype(np.int64),
            "engines.group": eg, "engines.value": ev, "engines.count": ec,
            **LogHistogram.from_values(lm, gv, k, ALPHA_LAUNCH_MASS,
                                       what="launch mass").to_arrays("launch_mass"),
            **LogHistogram.from_values(mass, g, k, ALPHA_PLANET,
                                       what="planet mass").to_arrays("mass"),
            **LogHistogram.from_values(radius, g, k, ALPHA_PLANET,
                                       what="planet radius").to_arrays("radius"),
            **_extremes(lm, gv, k, "launch_mass"), **_extremes(mass, g, k, "mass"),
            **_extremes(radius, g, k, "radius"),
        }
        reps = int(info.get("replicates") or 1)
        if reps > 1:  # independent replicates: their spread gives the error bars
            r = _replicate_of(np.asarray(c["sample"], dtype=np.int64)[main], g, info)
            rg = r * k + g
            for key in _COUNTED:
                flag = flags[key][main]
                out[f"rep.{key}"] = np.bincount(rg[flag], minlength=reps * k).astype(np.int64)
            out["rep.n"] = np.bincount(rg, minlength=reps * k).astype(np.int64)
        out.update(_by_model_counts(c, info, flags, g, main, k, reps))
        s = design == 1
        column = _output(info)
        if column is not None and column not in c:
            raise SfuqError(f"planets run: no column {column!r} in the planets table")
        out["sobol.sample"] = np.asarray(c["sample"], dtype=np.int64)[s]
        out["sobol.value"] = (np.asarray(c[column], dtype=float)[s] if column is not None
                              else np.zeros(0))
        out["sobol.spacefaring"] = flags["spacefaring"][s]  # composition-aware
        return out

    def merge(self, parts, info):
        parts = nonempty_parts(parts)
        state: dict[str, Any] | None = None
        sob: dict[str, list] = {"sample": [], "value": [], "spacefaring": []}
        hists = ("launch_mass", "mass", "radius")
        for p in parts:
            for key in sob:
                sob[key].append(np.asarray(p[f"sobol.{key}"]))
            eng = (p["engines.group"], p["engines.value"], p["engines.count"])
            if state is None:
                state = {key: np.asarray(p[key]) for key in ("n", *_COUNTED, "binding")}
                state.update({h: HistogramSum() for h in hists})
                for h in hists:
                    state[h].add(LogHistogram.from_arrays(p, h))
                state.update({f"{h}.{e}": np.asarray(p[f"{h}.{e}"]) for h in hists
                              for e in ("min", "max")})
                state["engines"] = PairSum()
                state["engines"].add(*eng)
                state["n_planets"] = int(p["n_planets"])
                state.update({key: np.asarray(p[key]) for key in _REP_KEYS if key in p})
                state.update({key: np.asarray(p[key]) for key in p
                              if key.startswith(_BY_MODEL)})
                continue
            for key in _REP_KEYS:
                if key in p:
                    state[key] = state[key] + p[key]
            for key in p:
                if key.startswith(_BY_MODEL):
                    state[key] = state[key] + p[key]
            if int(p["n_planets"]) != state["n_planets"]:
                raise SfuqError("planets reductions of different catalogs cannot merge")
            for key in ("n", *_COUNTED, "binding"):
                state[key] = state[key] + p[key]
            for h in hists:
                state[h].add(LogHistogram.from_arrays(p, h))
                state[f"{h}.min"] = np.minimum(state[f"{h}.min"], p[f"{h}.min"])
                state[f"{h}.max"] = np.maximum(state[f"{h}.max"], p[f"{h}.max"])
            state["engines"].add(*eng)
        if state is None:
            raise SfuqError("planets run: no chunk to merge")
        state["engines"] = state["engines"].result()
        state.update({h: state[h].result() for h in hists})
        samples = np.concatenate(sob["sample"])
        order = np.argsort(samples, kind="stable")
        state["sobol"] = {"sample": samples[order],
                          "value": np.concatenate(sob["value"])[order],
                          "spacefaring": np.concatenate(sob["spacefaring"])[order]}
        return state

    # ------------------------------------------------------------------------------------

    def planets_table(self, state, info, conf_level: float = 0.95) -> pd.DataFrame:
        """One row per planet (catalog order).

        Columns: ``pl_name``; ``p_spacefaring`` [-] with its standard error ``_se`` and
        interval ``_low``/``_high`` at ``conf_level`` (binomial and Wilson for plain Monte
        Carlo draws; with R > 1 independent replicates, as a QMC sampler has, their spread and
        a Student-t interval), and always its iid binomial error ``_binomial_se`` and Wilson
        interval ``_wilson_low``/``_wilson_high``; the same (first three) for ``p_feasible``
        (a vehicle within the engine and launch-mass limits) and ``p_geophysics`` (Ra >= 1e6
        and Rm >= 50); ``p_rocky`` (radius at or below the pure-silicate radius of the mass),
        ``p_spacefaring_if_rocky`` (among the rocky draws; NaN without one) and
        ``p_spacefaring_any`` (the verdict of composition ``any``), each with ``_se``,
        ``_low`` and ``_high`` (:func:`sfuq.stats.intervals.probability_interval`);
        ``share_<constraint>`` of each binding constraint [-], ``share_composition`` the
        draws the composition screen rejects (0 under ``any``);
        ``launch_mass_t_q05/q50/q95`` [t] and ``engines_q05/q50/q95`` [-] over the draws with a
        vehicle (``n_vehicle`` of them); ``planet_mass_q05/q50/q95`` [Earth masses] and
        ``planet_radius_q05/q50/q95`` [Earth radii] used; ``radius_source`` (``measured``,
        ``relation`` or ``model`` R = R_E mu^beta); the catalog's mass and radius with their errors;
        ``mass_provenance``, ``minimum_mass``, ``flags`` (comma-separated),
        ``volatile_rich``, ``low_density_probability``, ``n``, ``reference``, ``line``.
        """
        from ..model import BINDING_NAMES

        planets = _planets(info)
        k = len(planets)
        if state["n_planets"] != k:
            raise SfuqError(f"planets run: {state['n_planets']} planets in the reductions, "
                            f"{k} in the run record")
        n = state["n"]
        t: dict[str, Any] = {"pl_name": [p["name"] for p in planets]}
        reps = state["rep.n"].size // k if "rep.n" in state else 1
        for key, col in (("spacefaring", "p_spacefaring"), ("feasible", "p_feasible"),
                         ("geophysics", "p_geophysics")):
            bp = binomial_proportion(state[key], n, conf_level=conf_level)
            t[col], t[f"{col}_se"] = bp["p"], bp["se"]
            t[f"{col}_low"], t[f"{col}_high"] = bp["low"], bp["high"]
            if reps > 1:  # the error bars of randomized QMC, from the replicates
                # one planet at a time: the replicates' spread, or the pooled count's Wilson
                # limits where every replicate agrees (never an interval of zero width)
                rn = state["rep.n"].reshape(reps, k)
                rh = state[f"rep.{key}"].reshape(reps, k)
                ci = []
                for i in range(k):
                    with np.errstate(invalid="ignore", divide="ignore"):
                        ci.append(probability_interval(rh[:, i], rn[:, i], conf_level,
                                                       iid=bool(info.get("iid", True))))
                t[f"{col}_se"] = np.array([x["se"] for x in ci], dtype=float)
                t[f"{col}_low"] = np.clip([x["low"] for x in ci], 0.0, 1.0)
                t[f"{col}_high"] = np.clip([x["high"] for x in ci], 0.0, 1.0)
            if key == "spacefaring":  # the iid binomial error and Wilson interval, always
                t[f"{col}_binomial_se"] = bp["se"]
                t[f"{col}_wilson_low"], t[f"{col}_wilson_high"] = bp["low"], bp["high"]
        self._composition_columns(t, state, info, conf_level, reps)
        with np.errstate(invalid="ignore", divide="ignore"):
            for j, b in enumerate((*BINDING_NAMES, "composition")):
                t[f"share_{b}"] = state["binding"][:, j] / n
        lm = _quantiles(state, "launch_mass") / TONNE
        eng = pair_quantiles(*state["engines"], k, QUANTILES)
        mass = _quantiles(state, "mass")
        radius = _quantiles(state, "radius")
        for j, q in enumerate(QUANTILES):
            t[f"launch_mass_t_q{round(100 * q):02d}"] = lm[:, j]
        for j, q in enumerate(QUANTILES):
            t[f"engines_q{round(100 * q):02d}"] = eng[:, j]
        t["n_vehicle"] = state["launch_mass"].n
        for j, q in enumerate(QUANTILES):
            t[f"planet_mass_q{round(100 * q):02d}"] = mass[:, j]
        for j, q in enumerate(QUANTILES):
            t[f"planet_radius_q{round(100 * q):02d}"] = radius[:, j]
        t["radius_source"] = [p.get("radius_source") or ("measured" if p["radius"] else "model")
                              for p in planets]
        for key, label in (("mass", "catalog_mass"), ("radius", "catalog_radius")):
            vals = [p[key] or [math.nan] * 3 for p in planets]
            t[label] = [x[0] for x in vals]
            t[f"{label}_err_plus"] = [x[1] for x in vals]
            t[f"{label}_err_minus"] = [x[2] for x in vals]
        t["mass_provenance"] = [p["mass_provenance"] for p in planets]
        t["minimum_mass"] = [bool(p["minimum_mass"]) for p in planets]
        t["flags"] = [",".join(p["flags"]) for p in planets]
        t["volatile_rich"] = [bool(p["volatile_rich"]) for p in planets]
        t["low_density_probability"] = [math.nan if p["low_density_probability"] is None
                                        else float(p["low_density_probability"])
                                        for p in planets]
        t["n"] = n
        t["reference"] = [p["reference"] for p in planets]
        t["line"] = [p["line"] for p in planets]
        return pd.DataFrame(t)

    @staticmethod
    def _composition_columns(t, state, info, conf_level, reps) -> None:
        """``p_rocky``, ``p_spacefaring_if_rocky`` and ``p_spacefaring_any`` with their standard
        errors and intervals (:func:`sfuq.stats.intervals.probability_interval`: the spread of
        the replicates, or Wilson's), into the table ``t``."""
        k = state["n"].size
        iid = bool(info.get("iid", True))
        for col, hits, of in (("p_rocky", "rocky", "n"),
                              ("p_spacefaring_if_rocky", "spacefaring_rocky", "rocky"),
                              ("p_spacefaring_any", "spacefaring_any", "n")):
            h = (state[f"rep.{hits}"].reshape(reps, k) if reps > 1
                 else state[hits].reshape(1, k))
            m = state[f"rep.{of}"].reshape(reps, k) if reps > 1 else state[of].reshape(1, k)
            vals = {x: np.full(k, np.nan) for x in ("p", "se", "low", "high")}
            for i in range(k):
                if m[:, i].sum() == 0:  # no rocky draw: no conditional verdict
                    continue
                with np.errstate(invalid="ignore", divide="ignore"):
                    r = probability_interval(h[:, i], m[:, i], conf_level, iid=iid)
                for x in vals:
                    vals[x][i] = r[x]
            t[col], t[f"{col}_se"] = vals["p"], vals["se"]
            t[f"{col}_low"], t[f"{col}_high"] = vals["low"], vals["high"]

    def sobol_tasks(self, state, info, opts, rng) -> tuple[list[dict], list[dict]]:
        """The per-planet Sobol' analyses to run (tasks for :func:`sobol_task`) and the rows of
        the planets that need none (one uncertain group, or none)."""
        planets = _planets(info)
        settings = info.get("sobol") or {}
        column = settings.get("output", "engine_demand")
        log10 = bool(settings.get("log10", True))
        cap = float(settings.get("cap", 1.0e6))
        label = f"log10_{column}" if log10 else column
        gens = spawn(rng, 2 * len(planets))
        sample = state["sobol"]["sample"]
        tasks, rows = [], []
        for i, p in enumerate(planets):
            design = p.get("sobol") or {}
            if not design.get("rows"):
                if settings:  # asked for, but this planet needs no design
                    factors = design.get("factors") or []
                    for f in factors:  # one group: it carries all of the variance
                        for out in (label, "spacefaring"):
                            rows.append({"pl_name": p["name"], "output": out, "factor": f,
                                         "S1": 1.0, "S1_conf": 0.0, "ST": 1.0, "ST_conf": 0.0,
                                         "n_base": 0, "status": design.get("why", "")})
                    if not factors:
                        rows.append({"pl_name": p["name"], "output": label, "factor": "-",
                                     "status": design.get("why", "")})
                continue
            start, stop = design["rows"]
            lo, hi = np.searchsorted(sample, [start, stop])
            if hi - lo != stop - start or not np.array_equal(sample[lo:hi],
                                                             np.arange(start, stop)):
                raise SfuqError(f"planets run: the Sobol' design of {p['name']} is incomplete "
                                f"({hi - lo} of {stop - start} rows)")
            # no vehicle: an infinite engine count like the demand (then the cap)
            raw = as_float(column, state["sobol"]["value"][lo:hi])
            y = np.where(raw > cap, cap, raw)
            if log10:
                with np.errstate(divide="ignore", invalid="ignore"):
                    y = np.log10(y)

            d = SaltelliDesign.from_record(design["design"])
            d.check(stop - start, f"planets run: Sobol' design of {p['name']}")
            problem = d.salib_problem()
            n_clip = int((raw > cap).sum())
            for j, (out, yy) in enumerate(((label, y), ("spacefaring", state["sobol"][
                    "spacefaring"][lo:hi].astype(float)))):
                tasks.append({"pl_name": p["name"], "output": out, "problem": problem, "y": yy,
                              "n_base": d.n_base, "num_resamples": opts["num_resamples"],
                              "conf_level": opts["conf_level"], "rng": gens[2 * i + j],
                              "clipped": n_clip if j == 0 else 0})
        return tasks, rows

    def section(self, rep, state, ctx: ReportContext) -> None:
        info = ctx.info
        planets = _planets(info)
        cl = ctx.opts["conf_level"]
        t = self.planets_table(state, info, cl)
        cat = info.get("catalog") or {}
        pressure = info.get("surface_pressure")
        pq = info.get("surface_pressure_quantiles") or [math.nan] * 3
        pressure_txt = _pressure_text(pressure, pq)
        n_draws = int(t["n"].min()) if len(t) else 0
        interval, errors = _error_method(info, cl)
        rep.heading("Known planets (run `planets`)")
        rep.para(
            f"P(spacefaring) of each of the {len(planets)} usable planets of the catalog "
            f"`{cat.get('file', '?')}` (SHA-256 {str(cat.get('sha256', ''))[:12]}), from "
            f"{n_draws} draws per planet ({info.get('sampler', '?')} sampler) of its mass and "
            "radius and of the sampled model parameters together. Measurement model: the "
            "catalog's asymmetric errors as a two-piece (split) normal truncated to positive "
            "values, mass and radius independent; a minimum mass m sin i is divided by sin i of "
            "an isotropic orientation (cos i uniform); with a radius (measured, or drawn from "
            "the relation below), g and v_esc come from it and the mass-radius exponent sets "
            f"only the geophysical screen, else R = R_E mu^beta. {_composition_text(info)} "
            f"Surface pressure: {pressure_txt}. P(spacefaring) = a feasible "
            "vehicle, the geophysical screen (Ra >= 1e6, Rm >= 50) and, under composition "
            f"`rocky`, a rocky draw; {errors} Launch mass "
            "and engine quantiles are over the "
            "draws in which a vehicle exists (one over the engine or launch-mass limit "
            f"counts), launch mass within {100 * ALPHA_LAUNCH_MASS:g}% of the exact quantile; "
            "mass and radius are those used; P(feasible) and P(geophysics) are the model's, "
            "at the radius used, whatever the composition."
        )
        shown = pd.DataFrame({
            "planet": t["pl_name"],
            "P(spacefaring)": [f"{fmt(p)} [{fmt(a)}, {fmt(b)}]" for p, a, b in
                               zip(t["p_spacefaring"], t["p_spacefaring_low"],
                                   t["p_spacefaring_high"], strict=True)],
            "P(rocky)": [f"{fmt(p)} [{fmt(a)}, {fmt(b)}]" for p, a, b in
                         zip(t["p_rocky"], t["p_rocky_low"], t["p_rocky_high"], strict=True)],
            "P(spacefaring if rocky)": t["p_spacefaring_if_rocky"],
            "P(spacefaring), any composition": t["p_spacefaring_any"],
            "P(feasible)": t["p_feasible"], "P(geophysics)": t["p_geophysics"],
            "binding (engines/launch mass/staging/composition)": [
                f"{fmt(a)}/{fmt(b)}/{fmt(c)}/{fmt(d)}" for a, b, c, d in
                zip(t["share_engines"], t["share_launch_mass"], t["share_staging"],
                    t["share_composition"], strict=True)],
            "launch mass [t] median (5-95%)": [_range(a, b, c) for a, b, c in zip(
                t["launch_mass_t_q50"], t["launch_mass_t_q05"], t["launch_mass_t_q95"],
                strict=True)],
            "engines median (5-95%)": [_range(a, b, c) for a, b, c in zip(
                t["engines_q50"], t["engines_q05"], t["engines_q95"], strict=True)],
            "mass [M_E] median (5-95%)": [_range(a, b, c) for a, b, c in zip(
                t["planet_mass_q50"], t["planet_mass_q05"], t["planet_mass_q95"],
                strict=True)],
            "radius [R_E] median (5-95%)": [
                _range(a, b, c) + ("" if s == "measured" else f" ({s})") for a, b, c, s in zip(
                    t["planet_radius_q50"], t["planet_radius_q05"], t["planet_radius_q95"],
                    t["radius_source"], strict=True)],
            "mass provenance": t["mass_provenance"],
            "flags": t["flags"].replace("", "-"),
        })
        rep.table("planets", t, f"Per planet: P(spacefaring) [-] with its {interval} "
                  f"(composition `{composition_of(info)[0]}`), P(rocky) with its interval, "
                  "P(spacefaring) of the rocky draws and under composition `any`, "
                  "P(feasible vehicle) and P(geophysical screen) [-], shares of the "
                  "binding constraints [-], launch mass [t] and first-stage engines [-] over "
                  "the draws with a vehicle, the mass [Earth masses] and radius [Earth radii] "
                  "used (relation: Chen & Kipping 2017; model: R = R_E mu^beta), provenance and "
                  "flags (CSV: every column, standard errors and Wilson limits included).",
                  shown=shown)
        _by_model_block(rep, state, ctx, interval)
        flags = sorted({f for p in planets for f in p["flags"]})
        if flags:
            rep.bullets([f"`{f}`: {FLAGS.get(f, f)}" for f in flags])
        skipped = cat.get("skipped") or []
        if skipped:
            rep.table("planets_skipped", pd.DataFrame(skipped, columns=["name", "line",
                                                                        "reason"]),
                      "Catalog rows skipped (no usable mass), with the reason; not computed.")
        ctx.summary["planets"] = {"table": t, "skipped": skipped, "conf_level": cl,
                                  "catalog": cat.get("file", "?"), "n": n_draws,
                                  "pressure": pressure_txt, "interval": interval,
                                  "composition": composition_of(info)}
        se = t["p_spacefaring_se"].to_numpy(dtype=float)
        ctx.summary.setdefault("diagnostics", []).append(
            f"Planets: {n_draws} draws per planet; largest standard error of P(spacefaring) "
            f"{fmt(float(np.nanmax(se)) if se.size else math.nan)} ({interval}).")

        sob = self._sobol_section(rep, state, ctx, t)
        map_table = (ctx.of("map").get("map") or {}).get("table")
        rep.figure("planets_mass_radius", plot_planets_mass_radius, (t,),
                   "The catalog on a mass-radius diagram: each planet at its catalog mass and "
                   "radius with their errors (grey bars: no measured radius, the median and 90% "
                   "range of the mass and radius used), coloured by P(spacefaring), hollow when "
                   "P(rocky) < 0.5, triangles for minimum masses, numbered as in the key. "
                   "Curves: the pure-silicate (CMF = 0) and Earth-like (CMF = 0.325) radii of "
                   "Zeng et al. (2016), dotted outside their fitted 1-8 Earth masses; above the "
                   "pure-silicate curve a planet is not rocky.")
        rep.figure("planets_map", plot_planets_map, (t, map_table, tuple(pq)),
                   ("The probability-of-spacefaring map of the study's `map` run (above) and "
                    "the catalog planets on the same mass axis (below)" if map_table is not None
                    else "The catalog planets (no `map` run in this study)")
                   + ": one row per planet, sorted by mass, marker at the median mass used, "
                   "bar its 90% range, colour P(spacefaring) (triangles: minimum masses, "
                   "hollow: P(rocky) < 0.5). Every planet has the same surface pressure "
                   "distribution (dashed lines on the map: its 90% range), so the planets are "
                   "not placed at a pressure.",
                   pressure_fixed=not isinstance(pressure, dict))
        rep.figure("planets_forest", plot_planets_forest, (t, cl),
                   f"P(spacefaring) per planet with its {interval} (filled); "
                   "P(feasible vehicle) hollow, P(rocky) crosses. Triangles: minimum mass "
                   "(m sin i); orange: flagged probably volatile-rich.")
        if sob is not None and len(sob):
            rep.figure("planets_sobol", plot_planets_sobol, (sob,),
                       "Total-order Sobol' index S_T of each group per planet, with confidence "
                       "half-widths.")

    def _sobol_section(self, rep, state, ctx, t) -> pd.DataFrame | None:
        info = ctx.info
        settings = info.get("sobol")
        rep.heading("Measurement or technology: Sobol' shares per planet", 3)
        if not settings:
            rep.para("The run has no Sobol' designs (`sobol = false`): the split of each "
                     "planet's uncertainty between its measurement and the technology is not "
                     "computed.")
            return None
        tasks, fixed_rows = self.sobol_tasks(state, info, ctx.opts, ctx.rng)
        results = ctx.parallel(sobol_task, tasks)
        rows = list(fixed_rows)
        n_clip = 0
        for task, res in zip(tasks, results, strict=True):
            n_clip += task["clipped"]
            if isinstance(res, str):
                rows.append({"pl_name": task["pl_name"], "output": task["output"],
                             "factor": "-", "status": f"not analysed: {res}"})
                continue
            for r in res:
                rows.append({"pl_name": task["pl_name"], "output": task["output"], **r})
        order = {p["name"]: i for i, p in enumerate(_planets(info))}
        cols = ["pl_name", "output", "factor", "S1", "S1_conf", "ST", "ST_conf", "n_base",
                "status"]
        sob = pd.DataFrame(rows, columns=cols)
        sob = sob.sort_values("pl_name", key=lambda s: s.map(order), kind="stable")
        sob = sob.reset_index(drop=True)
        column = settings.get("output", "engine_demand")
        log10 = bool(settings.get("log10", True))
        label = f"log10_{column}" if log10 else column
        cap = float(settings.get("cap", 1.0e6))
        n_base = int(settings.get("samples", 0))
        rep.para(
            f"Per planet, a Saltelli design of base N = {n_base} over its uncertain inputs in "
            "groups: `planet` (the measured mass, radius and orientation that have errors), "
            "`pressure` (the surface pressure, when it is drawn) and `technology` (every "
            "sampled model parameter, the mass-radius exponent included). First- and "
            f"total-order indices (SALib) of {label.replace('_', ' ')} (clipped at "
            f"{cap:g} before the log: inf, no vehicle, becomes the cap; {n_clip} value(s)) and "
            "of the spacefaring indicator (0/1: the split of the Bernoulli variance "
            f"p(1 - p)), with {100 * ctx.opts['conf_level']:g}% confidence half-widths from "
            f"{ctx.opts['num_resamples']} bootstrap resamples. A planet with one uncertain "
            "group (Earth and Mars have no errors) gets that group's share 1 by construction; "
            "an output that never varies has undefined indices (blank)."
        )
        rep.table("planets_sobol", sob, "Sobol' indices per planet, output and group.",
                  shown=_sobol_shown(sob, label, pm, fmt))
        ctx.summary["planets_sobol"] = {"table": sob, "label": label}
        return sob[sob["output"] == label]


_COUNTED = ("spacefaring", "feasible", "geophysics", "rocky", "spacefaring_any",
            "spacefaring_rocky")
"""The per-planet counts of the probability sample (and of each replicate)."""
_REP_KEYS = ("rep.n", *(f"rep.{k}" for k in _COUNTED))


_BY_MODEL = "bymodel."
"""Prefix of the reduction's counts per model choice."""


def _by_model_block(rep, state, ctx: ReportContext, interval: str) -> None:
    """The table of each planet's probabilities per model choice, when the run has an
    uncertain choice."""
    info = ctx.info
    by_model = planets_by_model(state, info, float(ctx.opts["conf_level"]))
    if by_model is None:
        return
    rep.para("The model's form is uncertain in this study: every draw also drew "
             + ", ".join(f"{k} ({' or '.join(c['choices'])})" for k, c in _model_choices(info))
             + " with the study's weights, and the table below splits each planet's "
               "P(spacefaring) by choice (the table above mixes them by their weights).")
    cells = by_model.assign(
        column=by_model["choice"] + " = " + by_model["model_value"],
        cell=[f"{fmt(p)} [{fmt(lo)}, {fmt(hi)}] (n {n})" for p, lo, hi, n in zip(
            by_model["p_spacefaring"], by_model["p_spacefaring_low"],
            by_model["p_spacefaring_high"], by_model["n"], strict=True)])
    shown = cells.pivot(index="pl_name", columns="column", values="cell").reindex(
        list(dict.fromkeys(by_model["pl_name"])))[list(dict.fromkeys(cells["column"]))]
    rep.table("planets_by_model", by_model,
              "Per planet and model choice: the draws of that choice (n) and their "
              f"P(spacefaring) and P(feasible vehicle) [-], each with its {interval} "
              "(shown: P(spacefaring) [interval] (n) per choice; every column in the CSV).",
              shown=shown.reset_index().rename(columns={"pl_name": "planet"}))
    ctx.summary["planets_by_model"] = by_model


def _model_choices(info: dict[str, Any] | None) -> list[tuple[str, dict[str, Any]]]:
    """(key, record) of each uncertain model choice of a run record (:mod:`sfuq.forms`)."""
    rec = (info or {}).get("model") or {}
    return [(k, c) for k, c in rec.items() if isinstance(c, dict) and "column" in c]


def _by_model_counts(c, info, flags, g, main, k: int, reps: int) -> dict[str, np.ndarray]:
    """Counts of the probability sample per planet and code of each uncertain model choice:
    ``bymodel.<column>.<n|spacefaring|feasible>``, shape (k * codes,) (planet major), and
    with R > 1 replicates ``bymodel.<column>.rep.<...>``, shape (R * k * codes,)."""
    out: dict[str, np.ndarray] = {}
    for _, rec in _model_choices(info):
        col = rec["column"]
        if col not in c:
            raise SfuqError(f"planets run: the model choice column {col!r} is missing")
        m = len(rec["choices"])
        code = np.asarray(c[col], dtype=np.int64)[main]
        if code.size and (code.min() < 0 or code.max() >= m):
            raise SfuqError(f"planets run: {col} outside 0..{m - 1}")
        cell = g * m + code
        r = (_replicate_of(np.asarray(c["sample"], dtype=np.int64)[main], g, info)
             if reps > 1 else None)
        for key in ("n", "spacefaring", "feasible"):
            hit = np.ones(cell.size, bool) if key == "n" else flags[key][main]
            out[f"{_BY_MODEL}{col}.{key}"] = np.bincount(cell[hit], minlength=k * m
                                                         ).astype(np.int64)
            if r is not None:
                out[f"{_BY_MODEL}{col}.rep.{key}"] = np.bincount(
                    (r * k * m + cell)[hit], minlength=reps * k * m).astype(np.int64)
    return out


def planets_by_model(state, info: dict[str, Any], conf_level: float = 0.95
                     ) -> pd.DataFrame | None:
    """P(spacefaring) and P(feasible) of each planet per value of each uncertain model choice
    (``planets_by_model.csv``); None when the run has no uncertain choice.

    Columns: ``pl_name``, ``choice`` (the key, e.g. ascent), ``model_code``, ``model_value``,
    ``n`` (draws of the probability sample with that value), ``p_spacefaring`` and
    ``p_feasible`` [-] with ``_se``, ``_low``, ``_high`` at ``conf_level``
    (:func:`sfuq.stats.intervals.probability_interval`: Wilson on the count for plain Monte
    Carlo draws and one replicate, the replicates' spread otherwise). One row per planet
    (catalog order) and value; a value no draw of a planet took has n = 0 and NaN.
    """
    choices = [(k, c) for k, c in _model_choices(info)
               if f"{_BY_MODEL}{c['column']}.n" in state]
    if not choices:
        return None
    planets = _planets(info)
    k = len(planets)
    iid = bool(info.get("iid", True))
    rows = []
    for key, rec in choices:
        col, m = rec["column"], len(rec["choices"])
        base = f"{_BY_MODEL}{col}"
        reps = (state[f"{base}.rep.n"].size // (k * m)) if f"{base}.rep.n" in state else 1

        def per(name, i, j, base=base, m=m, reps=reps):
            if reps > 1:
                return state[f"{base}.rep.{name}"].reshape(reps, k, m)[:, i, j]
            return state[f"{base}.{name}"].reshape(k, m)[i, j].reshape(1)

        for i, planet in enumerate(planets):
            for j, value in enumerate(rec["choices"]):
                n = per("n", i, j)
                row = {"pl_name": planet["name"], "choice": key, "model_code": j,
                       "model_value": value, "n": int(n.sum())}
                for name in ("spacefaring", "feasible"):
                    col_name = f"p_{name}"
                    if n.sum() == 0:
                        r = {"p": math.nan, "se": math.nan, "low": math.nan, "high": math.nan}
                    else:
                        with np.errstate(invalid="ignore", divide="ignore"):
                            r = probability_interval(per(name, i, j), n, conf_level, iid=iid)
                    row[col_name], row[f"{col_name}_se"] = float(r["p"]), float(r["se"])
                    row[f"{col_name}_low"] = float(np.clip(r["low"], 0.0, 1.0))
                    row[f"{col_name}_high"] = float(np.clip(r["high"], 0.0, 1.0))
                rows.append(row)
    return pd.DataFrame(rows)


def composition_of(info: dict[str, Any] | None) -> tuple[str, str]:
    """(composition, radius rule) of a planets run from its record; a record without them
    (stored before the composition screen existed) was computed as ``any`` and ``model``."""
    info = info or {}
    return str(info.get("composition", "any")), str(info.get("radius_rule", "model"))


def _verdicts(c, info) -> dict[str, np.ndarray]:
    """Per stored row: ``rocky`` (the composition screen; all rocky in a table stored without
    it), ``spacefaring_any`` (the model's verdict: a feasible vehicle and the geophysical
    screen), ``spacefaring`` (composition-aware: also rocky unless the composition is
    ``any``), ``spacefaring_rocky`` (spacefaring_any and rocky), ``screened`` (not rocky under
    ``rocky``: its binding constraint is ``composition``), ``feasible`` and ``geophysics``."""
    sf = np.asarray(c["spacefaring"], dtype=bool)
    rocky = (np.asarray(c["rocky"], dtype=bool) if "rocky" in c
             else np.ones(sf.shape, dtype=bool))
    screened = ~rocky if composition_of(info)[0] == "rocky" else np.zeros(sf.shape, bool)
    return {"rocky": rocky, "spacefaring_any": sf, "spacefaring": sf & ~screened,
            "spacefaring_rocky": sf & rocky, "screened": screened,
            "feasible": np.asarray(c["feasible"], dtype=bool),
            "geophysics": np.asarray(c["geophysics"], dtype=bool)}


def _replicate_of(sample: np.ndarray, planet: np.ndarray, info: dict[str, Any]) -> np.ndarray:
    """The replicate of each row of the probability sample: rows [start + r m, start +
    (r + 1) m) of a planet's block are replicate r (m = samples / replicates)."""
    starts = np.array([p["rows"][0] for p in _planets(info)], dtype=np.int64)
    m = int(info["samples"]) // int(info.get("replicates") or 1)
    return (sample - starts[planet]) // m


def sum_pairs(g, v, c) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sum the counts ``c`` over equal (group, integer value) pairs, sorted by group then value
    (exact, independent of the input order; values of any size, e.g. 10^18 engines):
    :func:`sfuq.stats.sketch.unique_pairs`."""
    return unique_pairs(*(np.asarray(a, dtype=np.int64) for a in (g, v, c)))


def pair_quantiles(g, v, c, n_groups: int, probs) -> np.ndarray:
    """Exact type-7 quantiles (as :func:`numpy.quantile`) per group of integer data given as
    (group, value, count) triples from :func:`sum_pairs`; shape (n_groups, len(probs)), NaN for
    an empty group."""
    p = np.atleast_1d(np.asarray(probs, dtype=float))
    out = np.full((n_groups, p.size), np.nan)
    for i in range(n_groups):
        sel = g == i
        if not sel.any():
            continue
        vals, cum = v[sel].astype(float), np.cumsum(c[sel])
        n = int(cum[-1])
        h = (n - 1) * p
        j = np.floor(h).astype(np.int64)
        lo = vals[np.searchsorted(cum, j + 1, side="left")]
        hi = vals[np.searchsorted(cum, np.minimum(j + 2, n), side="left")]
        out[i] = np.where(h == j, lo, lo + (hi - lo) * (h - j))
    return out


def _extremes(values: np.ndarray, groups: np.ndarray, k: int, prefix: str) -> dict[str, Any]:
    """Exact smallest and largest value per group (+inf / -inf for an empty group)."""
    lo, hi = np.full(k, np.inf), np.full(k, -np.inf)
    np.minimum.at(lo, groups, values)
    np.maximum.at(hi, groups, values)
    return {f"{prefix}.min": lo, f"{prefix}.max": hi}


def _quantiles(state, name: str) -> np.ndarray:
    """:data:`QUANTILES` of a merged histogram per planet, clipped into the exact extremes."""
    q = state[name].quantile(QUANTILES)
    with np.errstate(invalid="ignore"):
        return np.clip(q, state[f"{name}.min"][:, None], state[f"{name}.max"][:, None])


def _error_method(info: dict[str, Any], conf_level: float) -> tuple[str, str]:
    """(short name of the interval of P(spacefaring), a sentence on how the error bars are
    computed), matching the run's sampler."""
    reps = int(info.get("replicates") or 1)
    cl = f"{100 * conf_level:g}%"
    if reps > 1:
        return (f"{cl} Student-t interval from {reps} replicates",
                f"standard errors and {cl} Student-t intervals from the spread of the "
                f"estimates across {reps} independent replicates (randomized QMC: the points of "
                "one replicate are not independent draws, so the iid binomial error and Wilson "
                "interval, given in the CSV for reference, would not describe their error).")
    if info.get("iid", True):
        return (f"{cl} Wilson interval",
                f"binomial standard error sqrt(p(1-p)/n) and {cl} Wilson interval (exact "
                "formulas for independent draws).")
    return (f"{cl} Wilson interval (iid)",
            f"binomial standard error and {cl} Wilson interval (iid formulas: this run's "
            "sampler is not plain Monte Carlo and it has one replicate, so they only "
            "approximate its error).")


def _composition_text(info: dict[str, Any]) -> str:
    """The composition and radius rules of the run, in words."""
    composition, radius_rule = composition_of(info)
    if composition == "rocky":
        text = ("Composition `rocky`: a draw is rocky when its radius is at or below that of a "
                "pure-silicate (iron-free) planet of its mass, R = 1.07 M^(1/3.7) (Zeng et al. "
                "2016, fitted for 1-8 Earth masses and extrapolated outside); a draw that is "
                "not rocky has no solid surface at that radius and is not spacefaring (binding "
                "constraint `composition`).")
    else:
        text = ("Composition `any`: the radius is the launch surface whatever the planet's "
                "density (the rocky share is still shown).")
    if radius_rule == "relation":
        text += (" Radius `relation`: a planet without a measured radius gets one drawn at "
                 "each drawn mass from the probabilistic relation of Chen & Kipping (2017) "
                 "with its intrinsic scatter.")
    else:
        text += (" Radius `model`: a planet without a measured radius gets the model's "
                 "R = R_E mu^beta, a rocky radius by assumption.")
    return text


def _pressure_text(pressure, quantiles) -> str:
    """The surface pressure of the run in words [bar]."""
    if not isinstance(pressure, dict):
        return f"{fmt(float(pressure))} bar for every planet"
    args = ", ".join(f"{k}={fmt(v)}" for k, v in pressure.items() if k != "dist")
    return (f"unknown for every catalog planet, drawn from {pressure['dist']}({args}) bar (90% "
            f"range {fmt(quantiles[0])}-{fmt(quantiles[2])} bar)")


def _range(med, lo, hi) -> str:
    if not np.isfinite(med):
        return fmt(med)
    return f"{fmt(med)} ({fmt(lo)}-{fmt(hi)})"


def _sobol_shown(sob: pd.DataFrame, label: str, pm, fmt) -> pd.DataFrame:
    """One row per planet: S_T of each group for both outputs, as 'value ± half-width'."""
    rows = []
    for name, g in sob.groupby("pl_name", sort=False):
        row = {"planet": name}
        for out, tag in ((label, label.replace("_", " ")), ("spacefaring", "spacefaring")):
            for f in ("planet", "pressure", "technology"):
                r = g[(g["output"] == out) & (g["factor"] == f)]
                if not len(r):
                    row[f"{tag}: S_T {f}"] = "-"
                elif not np.isfinite(r["ST"].iloc[0]):
                    row[f"{tag}: S_T {f}"] = "undefined"
                else:
                    row[f"{tag}: S_T {f}"] = pm(float(r["ST"].iloc[0]),
                                                float(r["ST_conf"].iloc[0]))
        notes = []
        for out in (label, "spacefaring"):
            for s in g.loc[g["output"] == out, "status"].dropna().unique():
                if s and s != "analysed":
                    notes.append(f"{out.replace('_', ' ')}: {s}")
        row["note"] = "; ".join(dict.fromkeys(notes)) or "-"
        rows.append(row)
    return pd.DataFrame(rows)


def sobol_task(task: dict) -> list[dict] | str:
    """One planet's Sobol' indices of one output (runs on the report's workers): a row per
    group (``factor``, ``S1``, ``S1_conf``, ``ST``, ``ST_conf``, ``n_base``, ``status``), or
    the reason it could not be analysed."""
    try:
        r = sobol_indices(task["problem"], task["y"], n_base=task["n_base"],
                          second_order=False, num_resamples=task["num_resamples"],
                          conf_level=task["conf_level"], rng=task["rng"],
                          output_name=task["output"])
    except SfuqError as exc:
        return str(exc)
    status = "constant output: indices undefined" if r.constant else "analysed"
    return [{"factor": row.parameter, "S1": row.S1, "S1_conf": row.S1_conf, "ST": row.ST,
             "ST_conf": row.ST_conf, "n_base": int(row.n_base), "status": status}
            for row in r.indices.itertuples(index=False)]


# --------------------------------------------------------------------------------------------
# Figures


def _marker(row) -> str:
    return "v" if row["minimum_mass"] else "o"


def _hollow(row) -> bool:
    """Drawn hollow: more likely not rocky than rocky (P(rocky) < 0.5; probably volatile-rich)."""
    p = row.get("p_rocky", 1.0)
    return bool(np.isfinite(p) and p < 0.5)


def plot_planets_map(planets: pd.DataFrame, map_table: pd.DataFrame | None = None,
                     pressure_quantiles=(math.nan, math.nan, math.nan), *,
                     pressure_fixed: bool = False) -> Figure:
    """The planets against the probability-of-spacefaring map.

    Parameters
    ----------
    planets : pandas.DataFrame
        :meth:`Planets.planets_table`.
    map_table : pandas.DataFrame, optional
        The merged map table of a ``[map]`` run (:meth:`sfuq.analyses.maps.Map.map_table`):
        drawn in the upper panel, with contours at 0.05, 0.5 and 0.95; None: no upper panel.
    pressure_quantiles : (float, float, float)
        5%, 50% and 95% of the surface pressure [bar]: dashed lines mark the 90% range on the
        map (every planet has the same pressure distribution).
    pressure_fixed : bool
        The pressure is one number (one line at it).

    Returns
    -------
    matplotlib.figure.Figure
        Upper panel: log planet mass [Earth masses] against log surface pressure [bar], the
        map. Lower panel, on the same mass axis: one row per planet (sorted by mass, so that
        no label can collide and no planet is placed at a pressure it does not have), a marker
        at its median mass with its 90% mass range as a bar, coloured by P(spacefaring),
        hollow when P(rocky) < 0.5, a triangle for a minimum mass, and its name and
        P(spacefaring) beside it.
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    k = len(planets)
    has_map = map_table is not None and len(map_table)
    labelled = k <= MAX_LABELLED  # a large catalog (an archive download): rows without names
    head = 3.0  # empty rows above the planets, where the legend sits (it covers no planet)
    strip = 0.3 + (0.21 * (k + head) if labelled else min(12.0, 0.05 * k) + 0.6)
    top_h = 3.6 if has_map else 0.0
    fig = Figure(figsize=(10, 1.2 + strip + top_h + (0.35 if has_map else 0.0)))
    margins(fig, left=0.8, right=1.3, bottom=0.6, top=0.4,
            hspace=0.35 / max(1e-9, 0.5 * (strip + top_h)) if has_map else None)
    if has_map:
        ax_map, ax = fig.subplots(2, 1, sharex=True,
                                  gridspec_kw={"height_ratios": [top_h, strip]})
    else:
        ax_map, ax = None, fig.subplots()
    cmap, norm = colormaps["viridis"], Normalize(0.0, 1.0)
    m = planets["planet_mass_q50"].to_numpy(dtype=float)
    lo = planets["planet_mass_q05"].to_numpy(dtype=float)
    hi = planets["planet_mass_q95"].to_numpy(dtype=float)
    xmin, xmax = float(np.nanmin(lo)) / 1.3, float(np.nanmax(hi)) * 1.3
    if has_map:
        gm, gp, z = to_grid(map_table, "probability")
        ax_map.pcolormesh(cell_edges(gm, True), cell_edges(gp, True), z, cmap=cmap, norm=norm,
                          shading="flat", alpha=0.85)
        if gm.size > 1 and gp.size > 1 and np.isfinite(z).any():
            cs = ax_map.contour(gm, gp, z, levels=[0.05, 0.5, 0.95], colors=["w", "w", "k"],
                                linewidths=1.2, linestyles=[":", "-", "--"])
            ax_map.clabel(cs, fmt=lambda v: f"{v:g}", fontsize="small")
        xmin, xmax = min(xmin, float(gm.min())), max(xmax, float(gm.max()))
        log_axis(ax_map, "y")
        ax_map.set_ylim(float(gp.min()), float(gp.max()))
        ax_map.set_ylabel("surface pressure [bar]")
        _pressure_lines(ax_map, pressure_quantiles, pressure_fixed)
        ax_map.set_title("Probability-of-spacefaring map (above) and the catalog planets "
                         "(below, same mass axis)", fontsize="medium")
    order = np.argsort(m, kind="stable")
    span = math.log10(xmax / xmin)
    for row_i, i in enumerate(order):
        row = planets.iloc[i]
        y = k - 1 - row_i
        colour = cmap(norm(row["p_spacefaring"]))
        ax.plot([lo[i], hi[i]], [y, y], color="0.25", lw=1.0, zorder=2)
        ax.scatter([m[i]], [y], s=42 if labelled else 10, marker=_marker(row), zorder=3,
                   facecolors="none" if _hollow(row) else [colour],
                   edgecolors=[colour] if _hollow(row) else "k",
                   linewidths=2.0 if _hollow(row) else 0.8)
        if not labelled:
            continue
        label = f"{row['pl_name']}  P = {row['p_spacefaring']:.2f}"
        right = math.log10(hi[i] / xmin) < 0.62 * span  # room on the right of the bar
        ax.annotate(label, (hi[i] if right else lo[i], y), xytext=(4 if right else -4, 0),
                    textcoords="offset points", ha="left" if right else "right",
                    va="center", fontsize=7)
    log_axis(ax, "x")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(-0.7, k - 0.3 + (head if labelled else 0.12 * k + 3.0))
    ax.set_yticks([])
    ax.grid(True, axis="x", which="both", alpha=0.25)
    ax.set_xlabel("planet mass [Earth masses] (marker: median mass used; bar: its 90% range)")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker="o", ls="", mfc="0.6", mec="k", label="measured mass"),
               Line2D([], [], marker="v", ls="", mfc="0.6", mec="k", label="minimum mass"),
               Line2D([], [], marker="o", ls="", mfc="none", mec="0.3", mew=2.0,
                      label="P(rocky) < 0.5")]
    ax.legend(handles=handles, loc="upper left", fontsize="x-small", framealpha=0.9)
    cax = fig.add_axes((1 - 1.05 / fig.get_size_inches()[0], 0.6 / fig.get_size_inches()[1],
                        0.18 / fig.get_size_inches()[0],
                        1 - 1.0 / fig.get_size_inches()[1]))
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, label="P(spacefaring) [-]")
    if not has_map:
        ax.set_title("The catalog planets (no map run in this study)", fontsize="medium")
    return fig


MAX_LABELLED = 60
"""Most planets the planets figures name one by one (beyond: markers only)."""


def _pressure_lines(ax, pressure_quantiles, pressure_fixed: bool) -> None:
    """Dashed lines at the 5% and 95% surface pressure (or one line at a fixed pressure)."""
    p05, p50, p95 = (float(v) for v in pressure_quantiles)
    marks = (((p50, "pressure of every planet"),) if pressure_fixed else
             ((p05, "pressure 5%"), (p95, "pressure 95%")))
    for y, tag in marks:
        if not (np.isfinite(y) and y > 0):
            continue
        ax.axhline(y, color="0.25", lw=0.9, ls=(0, (6, 3)), zorder=2)
        ax.annotate(tag, (1.0, y), xycoords=("axes fraction", "data"), xytext=(-3, 2),
                    textcoords="offset points", ha="right", va="bottom", fontsize=7,
                    color="0.2")


def plot_planets_mass_radius(planets: pd.DataFrame) -> Figure:
    """The catalog on a mass-radius diagram.

    Log planet mass [Earth masses] against radius [Earth radii]: each planet at its catalog
    mass and radius with their errors, or, without a measured radius, at the median mass and
    radius used with their 90% ranges (grey bars; the radius from the mass-radius relation or
    the model's); coloured by P(spacefaring), hollow when P(rocky) < 0.5, triangles for
    minimum masses, numbered with a key (up to 30 planets). The pure-silicate (CMF = 0) and
    Earth-like (CMF = 0.325) curves of Zeng et al. (2016), solid over their fitted 1-8 Earth
    masses and dotted where extrapolated; a planet above the pure-silicate curve is not rocky.
    """
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    k = len(planets)
    fig = Figure(figsize=(10, 6.5))
    margins(fig, left=0.8, right=3.2, bottom=0.6, top=0.4)
    ax = fig.subplots()
    cmap, norm = colormaps["viridis"], Normalize(0.0, 1.0)
    measured = planets["radius_source"].to_numpy() == "measured"
    x = np.where(measured, planets["catalog_mass"], planets["planet_mass_q50"]).astype(float)
    y = np.where(measured, planets["catalog_radius"], planets["planet_radius_q50"]).astype(float)
    xe = np.where(measured, [planets["catalog_mass_err_minus"], planets["catalog_mass_err_plus"]],
                  [planets["planet_mass_q50"] - planets["planet_mass_q05"],
                   planets["planet_mass_q95"] - planets["planet_mass_q50"]]).astype(float)
    ye = np.where(measured,
                  [planets["catalog_radius_err_minus"], planets["catalog_radius_err_plus"]],
                  [planets["planet_radius_q50"] - planets["planet_radius_q05"],
                   planets["planet_radius_q95"] - planets["planet_radius_q50"]]).astype(float)
    xe, ye = np.nan_to_num(xe), np.nan_to_num(ye)
    xmin, xmax = float(np.nanmin(x - xe[0])) / 1.4, float(np.nanmax(x + xe[1])) * 1.4
    grid = np.geomspace(xmin, xmax, 200)
    a, b = ZENG2016_MASS_RANGE
    for fn, label, colour in ((silicate_radius, "pure silicate (CMF = 0)", "tab:brown"),
                              (earthlike_radius, "Earth-like (CMF = 0.325)", "tab:blue")):
        inside = (grid >= a) & (grid <= b)
        ax.plot(grid[inside], fn(grid[inside]), color=colour, lw=1.6, label=label)
        for part in (grid <= a, grid >= b):
            ax.plot(grid[part], fn(grid[part]), color=colour, lw=1.2, ls=":")
    for i in range(k):
        row = planets.iloc[i]
        colour = cmap(norm(row["p_spacefaring"]))
        ax.errorbar([x[i]], [y[i]], xerr=xe[:, [i]], yerr=ye[:, [i]], fmt="none",
                    ecolor="k" if measured[i] else "0.6", elinewidth=0.9, capsize=2, zorder=3)
        ax.scatter([x[i]], [y[i]], s=55, marker=_marker(row), zorder=4,
                   facecolors="none" if _hollow(row) else [colour],
                   edgecolors=[colour] if _hollow(row) else "k",
                   linewidths=2.0 if _hollow(row) else 0.8)
    log_axis(ax, "x")
    ax.set_xlim(xmin, xmax)
    top = float(np.nanmax(y + ye[1])) * 1.08
    ax.set_ylim(0.0, max(top, float(silicate_radius(xmax)) * 1.05))
    if k <= MAX_LABELLED // 2:  # beyond, numbers and a key would not fit: markers only
        _number_labels(ax, x, y)
    key = "" if k > MAX_LABELLED // 2 else "\n".join(
        f"{i + 1:>2}  {row['pl_name']}  ({row['p_spacefaring']:.2f}"
        + ("" if measured[i] else f"; R: {row['radius_source']}") + ")"
        for i, (_, row) in enumerate(planets.iterrows()))
    if key:
        ax.text(1.02, 1.0, "planet (P(spacefaring))\n" + key, transform=ax.transAxes,
                va="top", ha="left", fontsize=6.5, family="monospace")
    ax.set_xlabel("planet mass [Earth masses]")
    ax.set_ylabel("planet radius [Earth radii]")
    ax.legend(loc="upper left", fontsize="small", framealpha=0.9)
    ax.grid(True, which="both", alpha=0.25)
    from matplotlib.cm import ScalarMappable

    cax = ax.inset_axes((0.72, 0.05, 0.25, 0.03))
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, orientation="horizontal")
    cax.set_title("P(spacefaring) [-]", fontsize="small")
    bar.ax.tick_params(labelsize="small")
    ax.set_title("The catalog on a mass-radius diagram (hollow: P(rocky) < 0.5; grey bars: "
                 "radius not measured)", fontsize="medium")
    return fig


def _number_labels(ax, x, y, fontsize: float = 7.0) -> None:
    """Number each point (1, 2, ...) beside it, at the first of a ring of offsets whose text box
    overlaps no box placed before and no marker (greedy, in display points), with a leader
    line when the offset is the far ring."""
    fig = ax.figure
    to_pt = 72.0 / fig.dpi
    pts = ax.transData.transform(np.column_stack([x, y])) * to_pt
    boxes: list[tuple[float, float, float, float]] = []
    rings = [(dx * r, dy * r) for r in (7.0, 13.0, 20.0)
             for dx, dy in ((1, 1), (1, -1), (-1, 1), (-1, -1), (1.3, 0), (-1.3, 0), (0, 1.3),
                            (0, -1.3))]

    def free(b):
        if any(not (b[2] <= c[0] or b[0] >= c[2] or b[3] <= c[1] or b[1] >= c[3]) for c in boxes):
            return False
        return not any(b[0] - 3 < px < b[2] + 3 and b[1] - 3 < py < b[3] + 3 for px, py in pts)

    for i in np.argsort(x, kind="stable"):
        text = str(i + 1)
        w, h = 0.62 * fontsize * len(text), fontsize
        px, py = pts[i]
        chosen = rings[0]
        for dx, dy in rings:
            cx, cy = px + dx, py + dy
            b = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
            if free(b):
                chosen = (dx, dy)
                break
        cx, cy = px + chosen[0], py + chosen[1]
        boxes.append((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
        far = abs(chosen[0]) + abs(chosen[1]) > 20
        ax.annotate(text, (x[i], y[i]), xytext=chosen, textcoords="offset points",
                    ha="center", va="center", fontsize=fontsize, zorder=6,
                    arrowprops={"arrowstyle": "-", "color": "0.4", "lw": 0.5} if far else None)


def _name_margin(names) -> float:
    """Left margin [inch] that holds the longest planet name as a tick label (10 pt)."""
    return 0.25 + 0.078 * max((len(str(n)) for n in names), default=4)


def plot_planets_forest(planets: pd.DataFrame, conf_level: float = 0.95) -> Figure:
    """Forest plot: P(spacefaring) per planet with its interval (``p_spacefaring_low`` to
    ``_high``) [-], catalog order top to bottom; P(feasible vehicle) as hollow markers and
    P(rocky) as crosses; minimum masses as triangles, planets flagged probably volatile-rich in
    orange."""
    from matplotlib.figure import Figure

    k = len(planets)
    fig = Figure(figsize=(8, 1.3 + 0.32 * k))
    margins(fig, left=_name_margin(planets["pl_name"]), right=0.55, bottom=1.0, top=0.3)
    ax = fig.subplots()
    y = np.arange(k)[::-1]
    for i in range(k):
        row = planets.iloc[i]
        colour = "tab:orange" if row["volatile_rich"] else "tab:blue"
        p = row["p_spacefaring"]
        ax.errorbar([p], [y[i]], xerr=[[p - row["p_spacefaring_low"]],
                                       [row["p_spacefaring_high"] - p]],
                    fmt=_marker(row), color=colour, ms=6, capsize=3, lw=1.4)
        ax.scatter([row["p_feasible"]], [y[i]], marker=_marker(row), s=40, facecolors="none",
                   edgecolors="0.4", zorder=3)
        if "p_rocky" in row and np.isfinite(row["p_rocky"]):
            ax.scatter([row["p_rocky"]], [y[i]], marker="x", s=30, color="tab:brown", lw=1.2,
                       zorder=3)
        ax.text(1.03, y[i], f"{p:.3f}", va="center", fontsize=8,
                transform=ax.get_yaxis_transform())
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker="o", ls="", color="tab:blue", label="measured mass"),
               Line2D([], [], marker="v", ls="", color="tab:blue", label="minimum mass (m sin i)"),
               Line2D([], [], marker="o", ls="", color="tab:orange",
                      label="probably volatile-rich"),
               Line2D([], [], marker="o", ls="", mfc="none", mec="0.4",
                      label="P(feasible vehicle)"),
               Line2D([], [], marker="x", ls="", color="tab:brown", label="P(rocky)")]
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=3,
               fontsize="small", frameon=False)
    ax.set_yticks(y, planets["pl_name"])
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.7, k - 0.3)
    ax.axvline(0.5, color="0.7", lw=0.8, ls=":")
    ax.set_xlabel(f"P(spacefaring) [-] with its {100 * conf_level:g}% interval")
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title("Probability that each catalog planet is spacefaring", fontsize="medium")
    return fig


def plot_planets_sobol(sobol: pd.DataFrame) -> Figure:
    """Total-order Sobol' index S_T [-] of each group (planet, pressure, technology) per
    planet, with confidence half-widths, for one output."""
    from matplotlib.figure import Figure

    names = list(dict.fromkeys(sobol["pl_name"]))
    groups = [g for g in ("planet", "pressure", "technology") if (sobol["factor"] == g).any()]
    k = len(names)
    fig = Figure(figsize=(8, 1.0 + 0.36 * k))
    margins(fig, left=_name_margin(names), right=1.25, bottom=0.55, top=0.3)
    ax = fig.subplots()
    y = np.arange(k)[::-1]
    h = 0.8 / max(1, len(groups))
    colours = {"planet": "tab:green", "pressure": "tab:purple", "technology": "tab:gray"}
    for j, g in enumerate(groups):
        st, err = np.full(k, np.nan), np.zeros(k)
        for i, name in enumerate(names):
            r = sobol[(sobol["pl_name"] == name) & (sobol["factor"] == g)]
            if len(r):
                st[i], err[i] = float(r["ST"].iloc[0]), float(r["ST_conf"].iloc[0])
        ax.barh(y + 0.4 - h * (j + 0.5), np.nan_to_num(st), height=h, xerr=np.nan_to_num(err),
                color=colours.get(g, None), label=g, capsize=2, error_kw={"lw": 0.8})
    ax.set_yticks(y, names)
    top = np.nanmax(np.r_[1.0, (sobol["ST"] + sobol["ST_conf"]).to_numpy(dtype=float)])
    ax.set_xlim(0, 1.05 * top)
    ax.set_ylim(-0.6, k - 0.4)
    ax.set_xlabel("total-order Sobol' index S_T [-]")
    output = str(sobol["output"].iloc[0]).replace("_", " ") if len(sobol) else ""
    ax.set_title(f"Which uncertainty decides each planet's {output}", fontsize="medium")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small", frameon=False)
    ax.grid(True, axis="x", alpha=0.3)
    return fig


# --------------------------------------------------------------------------------------------
# Summary


def summary_lines(summary: dict) -> list[str]:
    """Summary sentences on the catalog planets."""
    s = summary.get("planets")
    if not s:
        return []
    t = s["table"]
    cl = s["conf_level"]
    lines = []
    p = t["p_spacefaring"].to_numpy(dtype=float)
    hi = int((p >= 0.95).sum())
    lo = int((p <= 0.05).sum())
    worst = t.iloc[int(np.nanargmin(p))] if p.size else None
    text = (f"Known planets ({len(t)} of catalog `{s['catalog']}`, {s['n']} draws each; surface "
            f"pressure {s['pressure']}): {hi} have P(spacefaring) >= 0.95, {lo} have <= 0.05 "
            f"and {len(t) - hi - lo} lie between")
    if worst is not None:
        text += (f"; the least likely is {worst['pl_name']} (P = {fmt(worst['p_spacefaring'])}, "
                 f"{s.get('interval', f'{100 * cl:g}% interval')} "
                 f"{fmt(worst['p_spacefaring_low'])}-{fmt(worst['p_spacefaring_high'])})")
    lines.append(text + ".")
    mid = t[(p > 0.05) & (p < 0.95)]
    if len(mid):
        lines.append("Uncertain: " + "; ".join(
            f"{r['pl_name']} {fmt(r['p_spacefaring'])} [{fmt(r['p_spacefaring_low'])}, "
            f"{fmt(r['p_spacefaring_high'])}]" for _, r in mid.iterrows()) + ".")
    composition, radius_rule = s.get("composition", ("any", "model"))
    vol = t[t["volatile_rich"]]
    rocky = t["p_rocky"].to_numpy(dtype=float) if "p_rocky" in t else np.ones(len(t))
    if composition == "rocky":
        out = t[rocky < 0.5]
        lines.append(f"Composition screen `rocky` (radius rule `{radius_rule}`): "
                     + (f"{len(out)} planet(s) are more likely not rocky than rocky "
                        f"({', '.join(out['pl_name'])}) and lose the draws in which they have "
                        "no solid surface" if len(out) else "every planet is more likely rocky "
                        "than not") + ".")
    elif len(vol):
        lines.append(f"{len(vol)} planet(s) are flagged probably volatile-rich "
                     f"({', '.join(vol['pl_name'])}); under composition `any` their "
                     "probabilities take the measured radius as a solid surface.")
    if s["skipped"]:
        lines.append("Skipped catalog rows (no usable mass): " + "; ".join(
            f"{r['name']} (line {r['line']}: {r['reason']})" for r in s["skipped"]) + ".")
    so = summary.get("planets_sobol")
    if so is not None:
        sob, label = so["table"], so["label"]
        sel = sob[(sob["output"] == label) & (sob["status"] == "analysed")]
        if len(sel):
            lead = sel.loc[sel.groupby("pl_name", sort=False)["ST"].idxmax()]
            counts = lead["factor"].value_counts()
            lines.append(
                f"The group with the largest total-order index of {label.replace('_', ' ')}: "
                + ", ".join(f"{f} for {n} planet(s)" for f, n in counts.items())
                + f" (of {len(lead)} with a Sobol' design).")
    return lines


# --------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def compare_planets(ctx) -> bool:
    """The comparison of the known planets (:meth:`Planets.compare`): per planet every study
    holds, P(spacefaring) with its limits in each study (the table ``planets`` of its own
    report) and the difference to the baseline with the MOVER interval built from the two
    studies' limits."""
    rep = ctx.rep
    rep.heading("Known planets")
    have = ctx.comparable("planets", "planets", "the known planets", "planets")
    if have is None:
        return False
    cl = float(ctx.opts["conf_level"])
    tables = {s.label: PLANETS.planets_table(s.states["planets"], s.info("planets"), cl)
              for s in have}
    cols = ["p_spacefaring", "p_spacefaring_low", "p_spacefaring_high"]
    t = side_by_side(ctx, tables, ["pl_name"], cols, ["p_spacefaring"], "planet(s)")
    if t.empty:
        rep.para("The studies share no planet.")
        return False
    base = have[0].label
    shown = pd.DataFrame({"planet": t["pl_name"]})
    for s in have:
        k = s.label
        shown[k] = [f"{fmt(p)} [{fmt(a)}, {fmt(b)}]" for p, a, b in
                    zip(*(t[f"{k} {c}"] for c in cols), strict=True)]
    for s in have[1:]:
        k, d = s.label, f"{s.label} - {base}"
        lims = [mover_difference(*r) for r in zip(*(t[f"{base} {c}"] for c in cols),
                                                  *(t[f"{k} {c}"] for c in cols), strict=True)]
        t[f"{d} p_spacefaring_low"] = [v[1] for v in lims]
        t[f"{d} p_spacefaring_high"] = [v[2] for v in lims]
        shown[d] = [f"{fmt(v)} [{fmt(a)}, {fmt(b)}]" for v, a, b in zip(
            t[f"{d} p_spacefaring"], t[f"{d} p_spacefaring_low"], t[f"{d} p_spacefaring_high"],
            strict=True)]
    rep.para(
        f"P(spacefaring) [-] of every planet the studies share, with its {100 * cl:g}% limits "
        "as in each study's own report (table `planets`), and the difference to "
        f"{base} with the MOVER interval built from the two studies' limits.")
    rep.table("planets_comparison", t, "P(spacefaring) per planet side by side.", shown=shown)
    for s in have[1:]:
        d = t[f"{s.label} - {base} p_spacefaring"].abs()
        if d.notna().any():
            i = int(np.nanargmax(d.to_numpy(dtype=float)))  # skipped rows are NaN
            ctx.summary.append(
                f"P(spacefaring) changes most for {t['pl_name'].iloc[i]}: "
                f"{fmt(t[f'{base} p_spacefaring'].iloc[i])} in {base}, "
                f"{fmt(t[f'{s.label} p_spacefaring'].iloc[i])} in {s.label}.")
    ests = ("p_spacefaring", "p_feasible")
    compare_by_model(
        ctx, {s.label: planets_by_model(s.states["planets"], s.info("planets"), cl)
              for s in have},
        name="planets_by_model_comparison", what="the known planets", keys=["pl_name"],
        values=["n", *(f"{c}{x}" for c in ests for x in ("", "_low", "_high"))],
        differences=list(ests), movers=tuple((c, f"{c}_low", f"{c}_high") for c in ests),
        intro="Per planet: P(spacefaring) and P(feasible vehicle) [-] among the draws of the "
              "choice (`n` of them) with their limits (as in `planets_by_model`).")
    return True


PLANETS = Planets()
register(PLANETS)
