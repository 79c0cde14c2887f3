"""``sfuq solve``: one optimized vehicle, stage by stage.

Prints the vehicle for one planet mass and surface pressure with the nominal parameters or with
some changed by ``--set name=value``: each stage (counted from the top) with its Isp, delta-v,
wet, propellant and structural mass in tonnes; the delta-v budget; engines; reliability;
geophysics; the constraints and which one binds. ``--json`` prints the same as JSON.

With ``--priors FILE`` it samples the priors instead and prints the probability that the
planet is spacefaring, with its interval, P(feasible), the binding-constraint shares and the
5/50/95% points of launch mass and engine count (:func:`sfuq.probability.planet_probability`).
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

from ..constants import TONNE
from ..conventions import STAGING_RULES, option_type
from ..errors import SfuqError

if TYPE_CHECKING:
    from ..model import Params

# The parser needs only the light modules above; the model (numpy, the compiled kernel), the
# priors and the probabilities are imported by the functions that use them (deferred: see the
# package docstring), so that ``sfuq solve --help`` and its argument errors load neither.

STAGES_SHOWN = 10
"""Stages listed at each end of a vehicle with more than twice as many (without --all-stages)."""
ASCENT_CHOICES = ("budget", "integrated")
"""The ascent models of ``--ascent`` (:data:`sfuq.ascent.ASCENT_MODELS`)."""
DV_SPLIT_CHOICES = ("equal", "optimal")
"""The delta-v splits of ``--dv-split`` (:data:`sfuq.dvsplit.DV_SPLITS`)."""


def register(subparsers):
    """Add the ``solve`` subcommand."""
    p = subparsers.add_parser(
        "solve",
        help="optimize one vehicle and print it stage by stage",
        description=("Optimize the launch vehicle for one planet mass and surface pressure and "
                     "print its stages, delta-v budget, engines, reliability, geophysics and "
                     "constraints; with --priors, the probability that the planet is "
                     "spacefaring under those priors."),
    )
    p.add_argument("--mass", type=float, default=1.0, metavar="M",
                   help="planet mass [Earth masses] (default: %(default)s)")
    p.add_argument("--pressure", type=float, default=1.0, metavar="P",
                   help="surface pressure [bar] (default: %(default)s)")
    p.add_argument("--set", dest="overrides", action="extend", nargs="+", default=[],
                   metavar="NAME=VALUE",
                   help="change a parameter from its nominal value, e.g. structural_fraction=0.12 "
                        "(repeatable; units as in sfuq.params.PARAMETERS); with --priors, "
                        "change the priors (isp_lower.low=340)")
    p.add_argument("--staging", choices=STAGING_RULES, default="reliability",
                   help="stage-count rule (default: %(default)s)")
    p.add_argument("--dv-split", choices=DV_SPLIT_CHOICES, default="equal",
                   help="how the stages share the delta-v: 'equal' (the paper, Eq. mwet) or "
                        "'optimal', the split of least launch mass (docs/model.md; default: "
                        "%(default)s)")
    p.add_argument("--ascent", choices=ASCENT_CHOICES, default="budget",
                   help="also fly the vehicle: 'integrated' prints the integrated ascent's "
                        "gravity, drag and steering losses beside the budget's (docs/ascent.md; "
                        "default: %(default)s, the budget alone)")
    p.add_argument("--all-stages", action="store_true",
                   help=f"list every stage (default: top and bottom {STAGES_SHOWN} of long "
                        "vehicles)")
    p.add_argument("--json", action="store_true", help="print the solution as JSON")
    q = p.add_argument_group(
        "probability under priors",
        "with --priors, sample the priors instead and print P(spacefaring) with its interval, "
        "P(feasible), the binding-constraint shares and the 5/50/95% points of launch mass "
        "and engine count, e.g. sfuq solve --mass 8 --pressure 5 --priors "
        "priors/default.toml; --set then changes the priors (isp_lower.low=340 or "
        "drag_coefficient=0.3)")
    q.add_argument("--priors", default=None, metavar="FILE", help="prior file (priors/*.toml)")
    q.add_argument("--samples", type=option_type("samples"), default=4096, metavar="N",
                   help="prior samples (default: %(default)s)")
    q.add_argument("--seed", type=option_type("seed"), default=0,
                   help="seed; the sample is that of a [map] run of a study with this seed "
                        "(default: %(default)s)")
    q.add_argument("--sampler", choices=("mc", "lhs", "sobol"), default=None,
                   help="how the priors are sampled (default: sobol; with --radius the draws "
                        "are plain Monte Carlo, as in a [planets] run)")
    q.add_argument("--replicates", type=option_type("replicates"), default=None, metavar="R",
                   help="independent replicates of the sample, whose spread gives the "
                        "interval (default as for a [map] run: 8 for sobol and lhs when N is a "
                        "multiple of 8 and at least 64, else 1)")
    q.add_argument("--conf-level", type=option_type("conf_level"), default=0.95,
                   help="coverage of the intervals (default: %(default)s)")
    m = p.add_argument_group(
        "a measured planet",
        "with --radius, the vehicle launches from the measured radius and the planet is "
        "screened for composition as in a [planets] run: rocky when the radius is at or below "
        "that of a pure-silicate planet of its mass (Zeng et al. 2016); with --priors, the "
        "mass and radius are drawn with their errors, e.g. sfuq solve --mass 8.17 --mass-err "
        "0.43 --radius 2.742 --radius-err 0.05 --priors priors/default.toml")
    m.add_argument("--radius", type=float, default=None, metavar="R",
                   help="measured planet radius [Earth radii]")
    m.add_argument("--mass-err", type=float, default=0.0, metavar="DM",
                   help="one-sigma error of --mass [Earth masses] (with --priors; default 0)")
    m.add_argument("--radius-err", type=float, default=0.0, metavar="DR",
                   help="one-sigma error of --radius [Earth radii] (with --priors; default 0)")
    m.add_argument("--composition", choices=("rocky", "any"), default="rocky",
                   help="rocky: a planet above the pure-silicate radius has no solid surface "
                        "and is not spacefaring; any: the radius is the launch surface "
                        "whatever the density (default: %(default)s)")
    p.set_defaults(func=run)
    return p


def parse_overrides(items) -> dict[str, float]:
    """``["name=value", ...]`` to ``{name: float}``, checking names against PARAMETERS.

    Raises
    ------
    SfuqError
        For a malformed item, an unknown name (listing the valid ones) or a value that is not a
        number. Domain checks are left to :class:`Params` (:class:`sfuq.errors.DomainError`).
    """
    from ..params import PARAMETERS

    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise SfuqError(f"--set expects NAME=VALUE, got {item!r}")
        if name not in PARAMETERS:
            raise SfuqError(f"--set: unknown parameter {name!r}; valid names: "
                            + ", ".join(PARAMETERS))
        try:
            out[name] = float(value)
        except ValueError:
            raise SfuqError(f"--set {name}: expected a number, got {value!r}") from None
    return out


def _scalar(x):
    """A 0-d array or numpy scalar as a plain Python value (inf, NaN and masked as None)."""
    import numpy as np

    if np.ma.is_masked(x):
        return None
    v = np.asarray(x).item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _scaled(x, factor: float):
    """``factor`` times a scalar output, or None where it has no value (no vehicle)."""
    v = _scalar(x)
    return None if v is None else factor * v


def describe(planet_mass: float, surface_pressure: float, params: Params,
             staging: str = "reliability", dv_split: str = "equal",
             interpreted: bool = False) -> dict:
    """Everything ``sfuq solve`` prints, as plain Python values.

    Parameters
    ----------
    planet_mass : float
        [Earth masses].
    surface_pressure : float
        [bar].
    params : Params
        Scalar parameters.
    staging : {"reliability", "idealized"}
    dv_split : {"equal", "optimal"}
        How the stages share the delta-v (:data:`sfuq.dvsplit.DV_SPLITS`).
    interpreted : bool
        Solve the equal split's vehicle with the kernel's source run in the interpreter
        (:func:`sfuq.model.solve`, the same numbers): one vehicle takes milliseconds that way,
        against most of a second to import numba and load the compiled kernel.

    Returns
    -------
    dict
        Masses in tonnes, speeds in km/s, fractions in percent where the key says so.
    """
    import numpy as np

    from ..geophysics import (
        convection_label,
        dynamo_label,
        magnetic_reynolds_number,
        rayleigh_number,
    )
    from ..model import Params, solve
    from ..params import PARAMETERS
    from ..staging import stage_isp, stage_wet_masses

    p = {name: float(np.asarray(getattr(params, name))) for name in Params.names()}
    split = (p["structural_fraction"], p["isp_upper"], p["isp_lower"], p["payload_mass"])
    if dv_split == "optimal":
        from ..dvsplit import solve_optimal
        from ..dvsplit import stage_wet_masses as optimal_wet_masses

        sol = solve_optimal(planet_mass, surface_pressure, params, staging=staging)
    else:
        sol = solve(planet_mass, surface_pressure, params, staging=staging,
                    interpreted=interpreted)
    built = bool(sol.buildable)
    n = int(sol.stages) if built else 0
    stages = []
    if built:
        if dv_split == "optimal":
            dvs, wet = optimal_wet_masses(float(sol.delta_v), n, *split)
        else:
            wet = stage_wet_masses(float(sol.delta_v), n, *split)
            dvs = [float(sol.delta_v) / n] * n
        eps = p["structural_fraction"]
        for k, (m, dvi) in enumerate(zip(wet, dvs, strict=True), start=1):
            stages.append(dict(
                stage=k, isp_s=float(stage_isp(k, p["isp_upper"], p["isp_lower"])),
                delta_v_kms=dvi / 1e3, wet_t=m / TONNE,
                propellant_t=(1.0 - eps) * m / TONNE, structure_t=eps * m / TONNE))
    ra = float(rayleigh_number(planet_mass, p["mass_radius_exponent"]))
    rm = float(magnetic_reynolds_number(planet_mass, p["mass_radius_exponent"]))
    engines = int(sol.engines) if built else None
    m0 = float(sol.launch_mass)
    engine_rule = staging == "reliability"
    constraints = [
        dict(name="staging", test=f"some n <= max_stages = {p['max_stages']:g} can be built",
             ok=built, applies=True),
        dict(name="engines", test=(f"N_eng = {engines} <= N_max = {p['max_engines']:g}" if built
                                   else f"N_eng <= N_max = {p['max_engines']:g}"),
             ok=built and engines <= p["max_engines"], applies=engine_rule and built),
        dict(name="launch_mass", test=(f"m0 = {m0 / TONNE:,.1f} t <= "
                                       f"{p['max_launch_mass'] / TONNE:,.0f} t" if built
                                       else f"m0 <= {p['max_launch_mass'] / TONNE:,.0f} t"),
             ok=built and m0 <= p["max_launch_mass"], applies=built),
    ]
    return dict(
        planet_mass=float(planet_mass), surface_pressure=float(surface_pressure),
        staging=staging, dv_split=dv_split,
        changed={k: v for k, v in p.items() if v != PARAMETERS[k].nominal},
        parameters=p,
        stages=stages, n_stages=n,
        payload_t=p["payload_mass"] / TONNE, launch_mass_t=_scalar(sol.launch_mass / TONNE),
        first_stage_mass_t=_scalar(sol.first_stage_mass / TONNE),
        surface_gravity=float(sol.surface_gravity),
        budget=dict(escape_velocity_kms=float(sol.escape_velocity) / 1e3,
                    gravity_loss_kms=float(sol.gravity_loss) / 1e3,
                    drag_loss_kms=_scaled(sol.drag_loss, 1e-3),
                    total_kms=_scaled(sol.delta_v, 1e-3),
                    drag_fraction_percent=_scaled(sol.drag_fraction, 100.0),
                    drag_iterations=int(sol.drag_iterations)),
        engines=dict(count=engines, demand=_scalar(sol.engine_demand)),
        mission_reliability=_scalar(sol.mission_reliability),
        expected_mass_t=_scalar(sol.expected_mass / TONNE),
        geophysics=dict(rayleigh=ra, convection=str(convection_label(ra)), magnetic_reynolds=rm,
                        dynamo=str(dynamo_label(rm))),
        constraints=constraints,
        binding=str(np.ravel(sol.binding)[0]),
        feasible=bool(sol.feasible), spacefaring=bool(sol.spacefaring),
    )


def _finite(d):
    """:func:`describe`'s output for JSON: a value beyond the range of a double (inf, e.g. the
    gravity of a planet of 1e308 Earth masses) is null, as a value that does not exist is."""
    if isinstance(d, dict):
        return {k: _finite(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_finite(v) for v in d]
    return None if isinstance(d, float) and not math.isfinite(d) else d


def _shown(v, spec: str) -> str:
    """A value of :func:`describe` formatted by ``spec``; None (a value beyond the range of a
    double, or none) in words."""
    return "beyond the range of a double" if v is None else format(v, spec)


def format_text(d: dict, all_stages: bool = False) -> str:
    """The human-readable report of :func:`describe`'s output.

    Parameters
    ----------
    d : dict
        From :func:`describe`.
    all_stages : bool
        List every stage; otherwise vehicles with more than 2 x :data:`STAGES_SHOWN` stages show
        the top and bottom :data:`STAGES_SHOWN`.
    """
    from ..params import PARAMETERS

    yes = {True: "yes", False: "no"}
    g = d["surface_gravity"]
    lines = [f"Planet {d['planet_mass']:g} M_E (g = {g:.2f} m/s^2), surface pressure "
             f"{d['surface_pressure']:g} bar, staging {d['staging']}"
             + (", optimal delta-v split" if d.get("dv_split") == "optimal" else "")]
    if not g < 1e6:  # an extreme mass: g in few digits, and inf said in words
        lines[0] = lines[0].replace(f"g = {g:.2f}", f"g = {g:.4g}")
    if not math.isfinite(g):
        lines.append("The surface gravity of this mass is beyond the range of a double "
                     "(inf): no vehicle can lift off.")
    if d["changed"]:
        lines.append("Changed parameters: " + ", ".join(
            f"{k} = {v:g} [{PARAMETERS[k].unit}]" for k, v in d["changed"].items()))
    lines.append("")
    if d["stages"]:
        lines.append(f"Vehicle: {d['n_stages']} stages, launch mass {d['launch_mass_t']:,.3f} t, "
                     f"payload {d['payload_t']:g} t")
        head = (f"{'stage':>5}  {'Isp [s]':>7}  {'dv_i [km/s]':>11}  {'wet [t]':>14}  "
                f"{'propellant [t]':>14}  {'structure [t]':>13}")
        lines += [head, "-" * len(head),
                  f"{'pay':>5}  {'':>7}  {'':>11}  {d['payload_t']:>14,.3f}"]
        shown = d["stages"]
        if not all_stages and len(shown) > 2 * STAGES_SHOWN:
            shown = shown[:STAGES_SHOWN] + [None] + shown[-STAGES_SHOWN:]
        for s in shown:
            if s is None:
                lines.append(f"{'...':>5}  ({d['n_stages'] - 2 * STAGES_SHOWN} more stages; "
                             "--all-stages shows them)")
                continue
            lines.append(f"{s['stage']:>5}  {s['isp_s']:>7.0f}  {s['delta_v_kms']:>11.3f}  "
                         f"{s['wet_t']:>14,.3f}  {s['propellant_t']:>14,.3f}  "
                         f"{s['structure_t']:>13,.3f}")
        lines.append("-" * len(head))
        tot = sum(s["wet_t"] for s in d["stages"])  # launch mass = payload + sum of wet masses
        lines.append(f"{'m0':>5}  {'':>7}  {d['budget']['total_kms']:>11.3f}  "
                     f"{tot + d['payload_t']:>14,.3f}  "
                     f"{sum(s['propellant_t'] for s in d['stages']):>14,.3f}  "
                     f"{sum(s['structure_t'] for s in d['stages']):>13,.3f}")
        lines.append(f"Stage 1 sits under the payload; stage {d['n_stages']} is the first stage "
                     "(lit at lift-off); m0 = payload + the wet masses.")
    else:
        lines.append("Vehicle: no stage count up to max_stages can be built "
                     "(eps exp(dv_i / (Isp g0)) >= 1 for every n)")
    b = d["budget"]

    def num(v):
        return f"{v:8.3f}" if v is not None else f"{'n/a':>8}"

    lines += ["", "Delta-v budget [km/s]",
              f"  escape velocity  {num(b['escape_velocity_kms'])}",
              f"  gravity loss     {num(b['gravity_loss_kms'])}",
              f"  drag loss        {num(b['drag_loss_kms'])}",
              f"  total            {num(b['total_kms'])}",
              f"  drag fraction    {num(b['drag_fraction_percent'])} %  "
              f"(drag fixed point: {b['drag_iterations']} passes)", ""]
    if d["stages"]:
        e = d["engines"]
        lines += [f"Engines: {e['count']} first-stage F-1-class engines (demand "
                  f"{_shown(e['demand'], '.2f')})",
                  f"Mission reliability R_mission = R_s^{d['n_stages']} = "
                  f"{_shown(d['mission_reliability'], '.4f')}; expected mass per success "
                  f"{_shown(d['expected_mass_t'], ',.1f')} t"]
    g = d["geophysics"]
    lines += [f"Geophysics: Ra = {g['rayleigh']:.3g} (convection {g['convection']}), "
              f"Rm = {g['magnetic_reynolds']:.3g} (dynamo {g['dynamo']})", "", "Constraints:"]
    for c in d["constraints"]:
        if c["applies"]:
            state = "ok" if c["ok"] else "FAILS"
        else:
            state = "n/a (no vehicle)" if not d["stages"] else f"n/a ({d['staging']} staging)"
        lines.append(f"  {c['name']:<12} {c['test']:<44} {state}")
    lines += [f"Binding constraint: {d['binding']}",
              f"Feasible: {yes[d['feasible']]}; spacefaring: {yes[d['spacefaring']]}"]
    return "\n".join(lines)


def run(args) -> int:
    """Run ``sfuq solve``; an SfuqError (a bad value) becomes a one-line error (exit 2) in the
    CLI."""
    if args.radius is not None:
        return run_measured(args)
    if args.mass_err or args.radius_err or args.composition != "rocky":
        raise SfuqError("--mass-err, --radius-err and --composition apply to a measured "
                        "planet: give its --radius")
    if args.priors is not None:
        if args.dv_split != "equal":
            raise SfuqError("--dv-split optimal solves one vehicle; it does not apply with "
                            "--priors")
        if args.ascent != "budget":
            raise SfuqError("--ascent integrated flies one vehicle; it does not apply with "
                            "--priors")
        return run_priors(args)
    from ..model import Params
    from ..plausibility import print_warnings, value_warnings

    overrides = parse_overrides(args.overrides)
    params = Params(**overrides)  # the domains first: a value outside is an error
    print_warnings([*value_warnings(overrides, "--set"),
                    *value_warnings({"surface_pressure": args.pressure}, "--pressure")])
    # one vehicle of the budget model runs interpreted, without numba; the optimal split and
    # the integrated ascent load the compiled code anyway
    d = describe(args.mass, args.pressure, params, staging=args.staging, dv_split=args.dv_split,
                 interpreted=args.ascent == "budget" and args.dv_split == "equal")
    if args.ascent == "integrated":
        d["integrated"] = describe_integrated(args.mass, args.pressure, params, args.staging,
                                              dv_split=args.dv_split)
    if args.json:
        print(json.dumps(_finite(d), indent=2, allow_nan=False))
    else:
        text = format_text(d, all_stages=args.all_stages)
        if "integrated" in d:
            text += "\n\n" + format_integrated(d)
        print(text)
    return 0


def describe_integrated(planet_mass: float, surface_pressure: float, params: Params,
                        staging: str = "reliability", dv_split: str = "equal") -> dict:
    """The integrated ascent's vehicle (:func:`sfuq.ascent.solve_integrated`), for
    ``--ascent integrated``: speeds in km/s, masses in tonnes, None where no vehicle exists."""
    import numpy as np

    from ..ascent import KICK_ANGLE, KICK_SPEED, solve_integrated  # only for --ascent integrated

    s = solve_integrated(planet_mass, surface_pressure, params, staging=staging,
                         dv_split=dv_split)
    built = int(s.stages) > 0

    def kms(x):
        return float(x) / 1e3 if built else None

    return dict(
        stages=int(s.stages), delta_v_kms=kms(s.delta_v),
        escape_velocity_kms=float(s.escape_velocity) / 1e3,
        gravity_loss_kms=kms(s.gravity_loss), drag_loss_kms=kms(s.drag_loss),
        steering_loss_kms=kms(s.steering_loss),
        launch_mass_t=_scaled(s.launch_mass, 1.0 / TONNE) if built else None,
        engines=int(s.engines) if built else None, binding=str(np.ravel(s.binding)[0]),
        feasible=bool(s.feasible), flight_time_s=float(s.flight_time) if built else None,
        converged=bool(s.converged), kick_speed=KICK_SPEED, kick_angle_deg=KICK_ANGLE)


def format_text_row(label: str, budget, integrated, spec: str) -> str:
    """One row of the side-by-side table of :func:`format_integrated`."""
    def cell(v):
        return f" {'n/a':>11}" if v is None else f" {format(v, spec):>11}"
    return f"  {label:<17}{cell(budget)}{cell(integrated)}"


def format_integrated(d: dict) -> str:
    """The budget's ascent and the integrated one side by side (``--ascent integrated``)."""
    b, i = d["budget"], d["integrated"]
    yes = {True: "yes", False: "no"}
    lines = ["Ascent: the budget's losses and the integrated ascent's (docs/ascent.md):",
             f"a vertical rise to {i['kick_speed']:g} m/s, a pitch kick of "
             f"{i['kick_angle_deg']:g} deg, a gravity turn, flown to escape",
             f"  {'[km/s]':<17} {'budget':>11} {'integrated':>11}",
             format_text_row("escape velocity", b["escape_velocity_kms"],
                             i["escape_velocity_kms"], ".3f"),
             format_text_row("gravity loss", b["gravity_loss_kms"], i["gravity_loss_kms"], ".3f"),
             format_text_row("drag loss", b["drag_loss_kms"], i["drag_loss_kms"], ".3f"),
             format_text_row("steering loss", None, i["steering_loss_kms"], ".3f"),
             format_text_row("total delta-v", b["total_kms"], i["delta_v_kms"], ".3f"),
             format_text_row("stages", d["n_stages"] or None, i["stages"] or None, "d"),
             format_text_row("launch mass [t]", d["launch_mass_t"], i["launch_mass_t"], ",.1f"),
             format_text_row("engines", d["engines"]["count"], i["engines"], "d"),
             f"  {'binding':<17} {d['binding']:>11} {i['binding']:>11}",
             f"  {'feasible':<17} {yes[d['feasible']]:>11} {yes[i['feasible']]:>11}"]
    if not i["converged"] and i["stages"]:
        lines.append("  (the integrated budget sits where the stage count switches: each count "
                     "was settled with the count held, the lower expected mass kept)")
    return "\n".join(lines)


def run_priors(args) -> int:
    """``sfuq solve --priors``: the probability that the planet is spacefaring."""
    from ..plausibility import print_warnings, prior_warnings, value_warnings
    from ..priors import load_priors
    from ..priors import parse_overrides as prior_overrides
    from ..probability import format_probability, planet_probability

    if args.all_stages:
        raise SfuqError("--all-stages lists one vehicle's stages; it does not apply with "
                        "--priors")
    priors = load_priors(args.priors, prior_overrides(args.overrides))
    print_warnings([*prior_warnings(priors),
                    *value_warnings({"surface_pressure": args.pressure}, "--pressure")])
    d = planet_probability(priors, args.mass, args.pressure, samples=args.samples,
                           sampler=args.sampler or "sobol", seed=args.seed,
                           staging=args.staging,
                           conf_level=args.conf_level, replicates=args.replicates)
    print(json.dumps(d, indent=2, allow_nan=False) if args.json else format_probability(d))
    return 0


def run_measured(args) -> int:
    """``sfuq solve --radius``: one measured planet under the rules of a ``[planets]`` run
    (:func:`sfuq.runs.planets.nominal_verdict`, or with --priors
    :func:`sfuq.runs.planets.measured_planet`)."""
    from ..model import Params
    from ..plausibility import print_warnings, prior_warnings, value_warnings
    from ..priors import load_priors
    from ..priors import parse_overrides as prior_overrides
    from ..runs.planets import format_measured, format_nominal, measured_planet, nominal_verdict

    if args.all_stages:
        raise SfuqError("--all-stages lists one vehicle's stages; it does not apply with "
                        "--radius")
    if args.ascent != "budget":
        raise SfuqError("--ascent integrated flies one vehicle of the model's planet; it does "
                        "not apply with --radius")
    given = [f"--{k}" for k in ("sampler", "replicates") if getattr(args, k) is not None]
    if given:
        raise SfuqError(f"{' and '.join(given)} {'does' if len(given) == 1 else 'do'} not apply "
                        "with --radius: a measured planet's draws are plain Monte Carlo, as in "
                        "a [planets] run")
    if args.dv_split != "equal":
        raise SfuqError("--dv-split optimal solves one vehicle of the model's planet; it does "
                        "not apply with --radius")
    pressure_warnings = value_warnings({"surface_pressure": args.pressure}, "--pressure")
    if args.priors is None:
        if args.mass_err or args.radius_err:
            raise SfuqError("--mass-err and --radius-err need --priors (without priors the "
                            "nominal planet is solved once)")
        overrides = parse_overrides(args.overrides)
        params = Params(**overrides)  # the domains first: a value outside is an error
        print_warnings([*value_warnings(overrides, "--set"), *pressure_warnings])
        d = nominal_verdict(args.mass, args.radius, args.pressure, params,
                            composition=args.composition, staging=args.staging)
        print(json.dumps(_finite(d), indent=2, allow_nan=False) if args.json
              else format_nominal(d))
        return 0
    priors = load_priors(args.priors, prior_overrides(args.overrides))
    print_warnings([*prior_warnings(priors), *pressure_warnings])
    d = measured_planet(priors, args.mass, args.radius, args.pressure, mass_err=args.mass_err,
                        radius_err=args.radius_err, composition=args.composition,
                        samples=args.samples, seed=args.seed, staging=args.staging,
                        conf_level=args.conf_level)
    print(json.dumps(d, indent=2, allow_nan=False) if args.json else format_measured(d))
    return 0
