"""The generated parts of the file-format and results references.

Every table below is built from the code's own tables (:data:`sfuq.study.SECTION_KEYS`, which
holds the output tables of :mod:`sfuq.outputs` too, :data:`sfuq.outputs.QUANTITIES`,
:data:`sfuq.priors.DISTRIBUTIONS`, :data:`sfuq.params.PARAMETERS`, the catalog reader's columns,
:data:`sfuq.runner.POINT_OUTPUTS` and :data:`sfuq.runner.UNITS`), so the pages cannot drift from
what the code accepts and writes. Where a description lives here (the meaning of a prior file's
metadata keys, of a catalog column, of an output column, of a manifest key), a key that the code
has and this file does not describe stops the build with a message naming it, and so does a
description of a key the code no longer has.

``render(template)`` replaces the markers ``{{ name }}`` of a page template by the tables of
:data:`BLOCKS`; :mod:`gen_pages` (run by mkdocs-gen-files during ``make docs``) and the tests
use it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from pathlib import Path

HERE = Path(__file__).resolve().parent
TEMPLATES = {"reference/files.md": HERE / "files.md.in",
             "reference/results.md": HERE / "results.md.in"}
"""Generated page (path inside the site) -> its template."""


class DocsDrift(RuntimeError):
    """The code has a key this reference does not describe, or the reverse."""


def _same_keys(what: str, code: Iterable[str], described: Iterable[str]) -> None:
    code, described = list(code), list(described)
    missing = [k for k in code if k not in described]
    stale = [k for k in described if k not in code]
    if missing or stale:
        raise DocsDrift(
            f"{what}: " + "; ".join(
                p for p in (f"not described: {', '.join(missing)}" if missing else "",
                            f"described but not in the code: {', '.join(stale)}" if stale
                            else "") if p)
            + " (edit docs/scripts/reference.py)")


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: tuple[str, ...], rows: Iterable[tuple]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Study files


def section_title(section: str) -> str:
    """How a section of :data:`sfuq.study.SECTION_KEYS` is headed in the reference."""
    if section == "":
        return "Top level"
    if section == "grid":
        return "Grid tables {start, stop, num, spacing}"
    if section == "frontier.axis":
        return "Frontier axes (the tables x and y of [frontier])"
    if section == "sobol.outputs":
        return "[[sobol.outputs]]"
    return f"[{section}]"


def study_keys() -> str:
    from sfuq.study import SECTION_KEYS

    out = []
    for section, keys in SECTION_KEYS.items():
        out.append(f"### {section_title(section)}\n")
        out.append(_table(("key", "type", "default", "allowed", "unit", "meaning"),
                          ((f"`{k}`", s.type, s.default, s.allowed, s.unit, s.meaning)
                           for k, s in keys.items())))
        out.append("")
    return "\n".join(out)


def analyses_keys() -> str:
    from sfuq.study import analysis_options

    return _table(("key", "allowed", "meaning"),
                  ((f"`{k}`", allowed, meaning) for k, allowed, meaning in analysis_options()))


def quantities() -> str:
    from sfuq.outputs import QUANTITIES

    kinds = {"continuous": "number", "integer": "integer", "boolean": "boolean (0 or 1)"}

    def cap(q) -> str:
        if q.table != "points":
            return "n/a (not in the map)"
        if q.cap is None:
            return "none"
        mantissa, exponent = f"{q.cap:.6e}".split("e")
        return f"{float(mantissa):g}e{int(exponent)}"

    return _table(("quantity", "table", "unit", "kind", "default cap (sensitivity map)",
                   "meaning"),
                  ((f"`{q.name}`", q.table, q.unit, kinds[q.kind], cap(q), q.description)
                   for q in QUANTITIES.values()))


# ---------------------------------------------------------------------------------------------
# Prior files

PRIOR_META = {
    "dist": ("string", "required", "the distribution family, one of the table below"),
    "unit": ("string", "required", "the parameter's unit, exactly as in the parameter table"),
    "source": ("string", "required", "where the range comes from (a citation)"),
    "note": ("string", '""', "free text"),
}
PRIOR_TOP = {
    "description": ("string", '""', "what the file is for"),
    "correlation": ("table", "absent (independent priors)", "rank correlations of pairs, below"),
    "extends": ("string", "absent", "another prior file (relative to this one) that this one "
                "changes: a table with dist replaces a parameter, one without changes single "
                "keys, [correlation] is replaced whole"),
}
CORRELATION_KEYS = {
    "method": ("string", "required", "rank correlation stated: one of the methods below"),
    "pairs": ("list of [parameter, parameter, correlation]", "required",
              "each pair once; two sampled parameters and a correlation in (-1, 1); "
              "[] states independence"),
    "source": ("string", '""', "a citation for the correlations"),
    "note": ("string", '""', "free text"),
}


def _priors_code_keys():
    from sfuq import priors

    return priors._META_KEYS, priors._TOP_LEVEL_KEYS, priors._CORRELATION_KEYS


def prior_keys() -> str:
    meta, top, corr = _priors_code_keys()
    _same_keys("prior file, keys of a parameter table", meta, PRIOR_META)
    _same_keys("prior file, top-level keys", top, PRIOR_TOP)
    return (
        "Top-level keys other than the parameters' tables:\n\n"
        + _table(("key", "type", "default", "meaning"),
                 ((f"`{k}`", *PRIOR_TOP[k]) for k in top))
        + "\n\nKeys of a parameter's table, besides the arguments of its distribution:\n\n"
        + _table(("key", "type", "default", "meaning"),
                 ((f"`{k}`", *PRIOR_META[k]) for k in meta))
    )


def distributions() -> str:
    """The registered families (one class each in sfuq.priors.families): name, arguments,
    meaning, and the arguments not in the parameter's unit."""
    from sfuq.priors import DISTRIBUTIONS

    def units(d) -> str:
        return ", ".join(f"`{a}` [{u}]" for a, u in d.units.items()) or "none"

    return _table(("dist", "arguments", "meaning", "arguments not in the parameter's unit"),
                  ((f"`{d.name}`", ", ".join(f"`{a}`" for a in d.args), d.description,
                    units(d)) for d in DISTRIBUTIONS.values()))


def correlation_keys() -> str:
    from sfuq.priors import CORRELATION_METHODS

    _, _, corr = _priors_code_keys()
    _same_keys("prior file, keys of [correlation]", corr, CORRELATION_KEYS)
    return (_table(("key", "type", "default", "meaning"),
                   ((f"`{k}`", *CORRELATION_KEYS[k]) for k in corr))
            + "\n\n"
            + _table(("method", "copula's Pearson correlation r of the normal scores"),
                     ((f"`{m}`", conv) for m, (_, _, conv) in CORRELATION_METHODS.items())))


def parameters() -> str:
    from sfuq.params import DEFAULT_UNCERTAIN, PARAMETERS

    return _table(("parameter", "nominal", "unit", "domain", "plausible range",
                   "uncertain by default", "meaning"),
                  ((f"`{p.name}`", f"{p.nominal:g}", p.unit,
                    p.domain + (" integer" if p.integer else ""),
                    p.plausible_range if p.plausible is not None else "the domain",
                    "yes" if p.name in DEFAULT_UNCERTAIN else "", p.description)
                   for p in PARAMETERS.values()))


# ---------------------------------------------------------------------------------------------
# Planet catalogs

CATALOG_COLUMNS = {
    "pl_name": "the planet's name; each planet once",
    "pl_bmasse": "mass [Earth masses]; a planet with an empty value is skipped (and listed)",
    "pl_bmasseerr1": "upper error of the mass, >= 0 [Earth masses]; empty: none",
    "pl_bmasseerr2": "lower error of the mass, <= 0 as the archive stores it [Earth masses]",
    "pl_bmassprov": "provenance of the mass, one of the provenances below",
    "pl_rade": "radius [Earth radii]; empty: the model's R = R_E mu^beta",
    "pl_radeerr1": "upper error of the radius, >= 0 [Earth radii]",
    "pl_radeerr2": "lower error of the radius, <= 0 [Earth radii]",
    "pl_bmasselim": "0 for a value, 1 or -1 for an upper or lower limit: a mass limit is skipped",
    "pl_radelim": "the same for the radius: a radius limit is not used",
    "pl_refname": "the reference (HTML tags removed)",
    "pl_bmasse_reflink": "reference of the mass, used when pl_refname is absent",
    "pl_rade_reflink": "reference of the radius; \"Calculated Value\" marks a radius the archive "
                       "computed from the mass, which is not used",
}


def catalog_columns() -> str:
    from sfuq import catalog

    _same_keys("planet catalog columns", catalog._COLUMNS, CATALOG_COLUMNS)
    return _table(("column", "required", "meaning"),
                  ((f"`{c}`", "yes" if c in catalog._REQUIRED else "", CATALOG_COLUMNS[c])
                   for c in catalog._COLUMNS))


def catalog_vocabulary() -> str:
    from sfuq.catalog import FLAGS, PROVENANCES

    return (_table(("pl_bmassprov", "meaning"), ((f"`{k}`", v) for k, v in PROVENANCES.items()))
            + "\n\n"
            + _table(("flag", "meaning"), ((f"`{k}`", v) for k, v in FLAGS.items())))


# ---------------------------------------------------------------------------------------------
# Results

OUTPUT_MEANINGS = {
    "launch_mass": "gross lift-off mass m0 of the chosen vehicle",
    "stages": "chosen stage count n*",
    "engines": "F-1-class engines on the first stage, N_eng (Eq. neng)",
    "engine_demand": "continuous engine demand P_tot / P_eng (the smooth form of N_eng)",
    "mission_reliability": "R_s^n* (Eq. rmission)",
    "expected_mass": "expected mass per successful mission, m0 R_s^-n* (Eq. mexp)",
    "delta_v": "total budget v_esc + dv_grav + dv_drag (Eq. dvbudget)",
    "escape_velocity": "v_esc = sqrt(2 G M / R)",
    "surface_gravity": "g = G M / R^2",
    "gravity_loss": "dv_grav",
    "drag_loss": "dv_drag, converged with the vehicle's size",
    "drag_fraction": "dv_drag / delta_v",
    "first_stage_mass": "wet mass m1 of the first (bottom) stage",
    "feasible": "a staging exists and both constraints hold (boolean)",
    "binding": "the constraint that binds: none, engines, launch_mass or staging",
    "spacefaring": "feasible and Ra >= 1e6 and Rm >= 50 (boolean)",
    "floor": "smallest planet mass that passes the geophysical screen (sfuq.envelope.floor)",
    "ceiling": "first infeasible planet mass at this pressure; inf when feasible up to the "
               "search bound",
    "ceiling_binding": "the constraint that binds just above the ceiling",
}
KEY_COLUMNS = {
    "sample": ("-", "row of the run's sample matrix (0-based)"),
    "planet_mass": ("Earth masses", "planet mass of the point"),
    "surface_pressure": ("bar", "surface pressure of the point"),
}

PLANET_COLUMNS = {
    "sample": ("-", "row of the run's sample matrix (0-based)"),
    "pl_index": ("-", "row of the catalog's usable planets (0-based)"),
    "pl_name": ("-", "the planet's name"),
    "design": ("-", "which design the row belongs to (sfuq.runs.planets.DESIGNS)"),
    "planet_mass": ("Earth masses", "the drawn planet mass"),
    "planet_radius": ("Earth radii", "the radius used: the measured one, one drawn from the "
                                     "mass-radius relation ([planets] radius = \"relation\"), "
                                     "or mu^beta"),
    "radius_measured": ("-", "whether planet_radius is a given radius, measured or drawn from "
                             "the relation, rather than the model's mu^beta (boolean)"),
    "surface_pressure": ("bar", "the drawn surface pressure"),
    "geophysics": ("-", "the geophysical screen, Ra >= 1e6 and Rm >= 50 (boolean)"),
    "rocky": ("-", "the composition screen: planet_radius at or below the pure-silicate "
                   "radius 1.07 M^(1/3.7) of the drawn mass (Zeng et al. 2016); true for the "
                   "model's mu^beta (boolean)"),
}
"""Columns of the ``planets`` table besides the sampled parameters and the point outputs."""
SAMPLE_COLUMNS = {
    "measured_radius": ("Earth radii", "[planets] samples.parquet: the drawn measured radius, "
                                       "or one drawn from the mass-radius relation (NaN: "
                                       "none, the model's R = R_E mu^beta)"),
}
"""Columns of a run's samples.parquet besides ``sample`` and the sampled parameters."""


def _unit(name: str) -> str:
    from sfuq.runner import UNITS

    return UNITS.get(name, "-")


JOINED_MEANING = ("the sample's value; not in the chunk file (results format 4): stored once "
                  "per sample in `samples.parquet`, joined by `sample` when read")


def output_columns() -> str:
    from sfuq.runner import CEILING_OUTPUTS, POINT_OUTPUTS, UNITS

    _same_keys("output columns", (*POINT_OUTPUTS, *CEILING_OUTPUTS), OUTPUT_MEANINGS)
    _same_keys("columns with a unit", UNITS,
               [k for k in UNITS if k in KEY_COLUMNS or k in OUTPUT_MEANINGS
                or k in PLANET_COLUMNS or k in SAMPLE_COLUMNS])
    for k, (u, _) in {**PLANET_COLUMNS, **SAMPLE_COLUMNS}.items():
        if k in UNITS and UNITS[k] != u:
            raise DocsDrift(f"unit of {k}: the code says {UNITS[k]}, this reference {u}")
    points = _table(("column", "unit", "meaning"),
                    [(f"`{k}`", u, m) for k, (u, m) in KEY_COLUMNS.items()]
                    + [("(each sampled parameter)", "its unit", JOINED_MEANING)]
                    + [(f"`{k}`", _unit(k), OUTPUT_MEANINGS[k]) for k in POINT_OUTPUTS])
    ceilings = _table(("column", "unit", "meaning"),
                      [(f"`{k}`", u, m) for k, (u, m) in KEY_COLUMNS.items()
                       if k != "planet_mass"]
                      + [("(each sampled parameter)", "its unit", JOINED_MEANING)]
                      + [(f"`{k}`", _unit(k), OUTPUT_MEANINGS[k]) for k in CEILING_OUTPUTS])
    planets = _table(("column", "unit", "meaning"),
                     [(f"`{k}`", u, m) for k, (u, m) in PLANET_COLUMNS.items()]
                     + [("(each sampled parameter)", "its unit", "the sample's value"),
                        ("(every points output above)", "", "as in points")])
    samples = _table(("column", "unit", "meaning"),
                     [("`sample`", "-", "row of the run's sample matrix (0-based)"),
                      ("(each sampled parameter)", "its unit", "the sample's value")]
                     + [(f"`{k}`", u, m) for k, (u, m) in SAMPLE_COLUMNS.items()])
    from sfuq.model import NO_VEHICLE_MASKED

    missing = ("Where no vehicle exists (`binding` = staging: no stage count up to max_stages "
               "can be built) the outputs " + ", ".join(f"`{k}`" for k in NO_VEHICLE_MASKED)
               + " are null (`sfuq.results.load_run` and pandas give NaN, and NA for the "
               "counts, as `Solution.to_frame` does); the masses and the engine demand are inf "
               "there.")
    return ("#### `points` (chunk-NNNNN.points.parquet)\n\n" + points + "\n\n" + missing
            + "\n\n#### `ceilings` (chunk-NNNNN.ceilings.parquet)\n\n" + ceilings
            + "\n\n#### `planets` (chunk-NNNNN.planets.parquet, the [planets] run)\n\n"
            + planets + "\n\n#### `samples.parquet`\n\n" + samples)


MANIFEST_KEYS = {
    "format": "version of the results layout (an integer); results of another format are "
              "refused with the command that regenerates them",
    "kind": '"sfuq-study-results"',
    "status": "running, complete or failed (with an error key)",
    "sfuq_version": "version of sfuq that wrote the results",
    "fingerprint": "model fingerprint: sha256 of the model's source modules and sfuq's version "
                   "(sha256, sfuq_version, modules); --resume refuses another model",
    "git_commit": "commit of the sfuq checkout, when it is one",
    "study": "the study file: name, path, sha256",
    "priors": "the prior file: path, sha256, sampled (names), fixed (name -> value), chain "
              "(every file of its extends chain with its sha256), overrides (--set), resolved "
              "(the priors the samples were drawn from, which the report shows; the files "
              "are not read again)",
    "seed": "the study's seed",
    "staging": "reliability or idealized",
    "ceiling_search": "mass_range [Earth masses] and tol of every ceiling search",
    "warnings": "one line per value of the study or its priors that lies outside its "
                "plausible range (inside the domain, so used as given; most often a unit "
                "slip), also printed by sfuq run and shown at the top of the report",
    "config": "what determines the results (compared on resume): name, seed, staging, "
              "chunk_size, sampled, runs",
    "analyses": "the study's [analyses] table",
    "units": "column -> unit of the Parquet tables",
    "backend": "name (sequential, threads, loky or dask), n_jobs, scheduler",
    "machine": "platform, machine, node, python, cpu_count, versions of the libraries",
    "created": "when the run started (ISO 8601, UTC)",
    "updated": "when the manifest was last written",
    "sessions": "one record per run or resume: started, resume, backend, computed and reused "
                "chunks, finished, seconds",
    "runs": "run name -> run record (below)",
    "timings": "wall-clock seconds of the study",
    "error": "what stopped a failed run",
}
"""Top-level keys of manifest.json."""

RUN_RECORD_KEYS = {
    "sampler": "mc, lhs, sobol or saltelli",
    "samples": "samples, or the base size N of a Saltelli design",
    "pressures": "pressures at which ceilings are found [bar]",
    "second_order": "Saltelli design with second-order rows",
    "groups": "groups of parameters treated as one factor",
    "factors": "the design's factors (parameters or groups), in order",
    "design": "the Saltelli design itself: names, groups, factors, n_base, second_order, step, "
              "rows and the unit-cube problem given to SALib",
    "problem": "the unit-cube problem given to SALib",
    "planet_mass": "grid of planet masses [Earth masses]",
    "surface_pressure": "grid of surface pressures [bar]",
    "output": "[sensitivity_map] output analysed",
    "log10": "[sensitivity_map] log10 of the capped output",
    "cap": "[sensitivity_map] cap [unit of the output]",
    "keep_points": "false when only the reductions are stored",
    "outputs": "[sobol], [sensitivity_map]: the outputs analysed, as read (sfuq.outputs)",
    "ceiling_pressures": "[sobol], [shapley]: pressures at which each row's ceiling is found [bar]",
    "points": "[sobol], [shapley]: (planet mass [Earth masses], pressure [bar]) solved per row",
    "correlated": "whether the priors are correlated (a [correlation] table)",
    "correlation": "the priors' rank correlations as recorded (method, pairs)",
    "names": "[frontier]: the columns of the sample matrix (grid and drawn parameters)",
    "frontiers": "[frontier]: each frontier's layout in the sample matrix (sfuq.runs.frontier)",
    "regional": "[ceiling]: the regional sensitivity's settings (targets [Earth masses], bins, "
                "each sampled parameter's grid)",
    "replicates": "[ceiling], [map]: independent replicates of the sample (rows [r m, (r + 1) m) "
                  "are replicate r); their spread gives the error bars",
    "iid": "[ceiling], [map]: whether the rows are independent draws (mc), so that the iid "
           "formulas describe them",
    "forms": "[model_form]: the model forms, each with ascent, staging and dv_split named",
    "form_weights": "[model_form]: the weight of each form in the averages over forms",
    "weights_source": "[model_form]: where the weights came from (model_form.weights, the "
                      "study's [model] weights, or equal weights)",
    "row_layout": "[model_form]: the rows of the sample matrix: sample = draw * forms + form",
    "ceiling_search": "the ceiling search of this run",
    "rows": "rows of the sample matrix",
    "chunk_samples": "samples per chunk",
    "points_per_sample": "vehicles solved per sample (rows of points per sample)",
    "ceilings_per_sample": "ceilings searched per sample",
    "tables": "tables stored (empty with keep_points = false)",
    "evaluated_tables": "tables evaluated (and reduced) per chunk",
    "joined_columns": "columns of the points and ceilings tables stored once per sample, in "
                      "samples.parquet, instead of on every row of the chunk files (the "
                      "sampled parameters and model codes; sfuq.results joins them back by "
                      "sample)",
    "n_chunks": "number of chunks",
    "reductions": "analysis -> version of its per-chunk reduction",
    "merged_reductions": "[map]: merged-NNNNN.reductions.npz, the reductions of the first "
                         "chunks chunks merged: file, sha256, bytes, rows (samples covered), "
                         "chunks",
    "samples_file": "samples.parquet: file, sha256, bytes, rows",
    "status": "running or complete",
    "chunks": "chunk index -> chunk record (below)",
    "table_rows": "table -> rows over all chunks",
    "timings": "sampling_seconds, evaluation_seconds",
}
"""Keys of a run record, ``manifest["runs"][run]`` (the union over the runs)."""

CHUNK_KEYS = {
    "index": "chunk number",
    "samples": "[first, last + 1) sample rows of the chunk",
    "files": "table (or reductions) -> file, rows, sha256, bytes",
    "seconds": "time the worker took",
}
"""Keys of a chunk record, ``manifest["runs"][run]["chunks"][index]``."""


def _key_table(keys: dict[str, str]) -> str:
    return _table(("key", "meaning"), ((f"`{k}`", v) for k, v in keys.items()))


def manifest_keys() -> str:
    return ("### Top level\n\n" + _key_table(MANIFEST_KEYS)
            + "\n\n### Run records, `runs.<run>`\n\n" + _key_table(RUN_RECORD_KEYS)
            + "\n\n### Chunk records, `runs.<run>.chunks.<index>`\n\n"
            + _key_table(CHUNK_KEYS))


BLOCKS: dict[str, Callable[[], str]] = {
    "study_keys": study_keys,
    "prior_keys": prior_keys,
    "distributions": distributions,
    "correlation_keys": correlation_keys,
    "parameters": parameters,
    "catalog_columns": catalog_columns,
    "catalog_vocabulary": catalog_vocabulary,
    "output_columns": output_columns,
    "manifest_keys": manifest_keys,
    "analyses_keys": analyses_keys,
    "quantities": quantities,
}
"""Marker name -> the function that renders its table."""

_MARKER = re.compile(r"\{\{\s*(\w+)\s*\}\}")


def render(template: str) -> str:
    """A page template with every ``{{ name }}`` marker replaced by its generated table."""
    def sub(m: re.Match) -> str:
        if m.group(1) not in BLOCKS:
            raise DocsDrift(f"unknown marker {m.group(0)} in a page template")
        return BLOCKS[m.group(1)]()

    return _MARKER.sub(sub, template)


def pages() -> dict[str, str]:
    """Every generated page: path inside the site -> Markdown."""
    return {dest: render(src.read_text()) for dest, src in TEMPLATES.items()}
