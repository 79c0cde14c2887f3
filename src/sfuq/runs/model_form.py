"""The ``[model_form]`` run: every sample of the priors evaluated under every listed model form.

The run tests the model's structural choices rather than its parameters. Each of its
``samples`` draws of the priors (one parameter set) is solved under every form of ``forms``
(a form fixes the ascent, the staging rule and the delta-v split, :mod:`sfuq.forms`), so that
the forms are compared *paired*: the same parameters, another model. At every pressure of
``pressures`` each (draw, form) pair gets its ceiling (the ``ceilings`` table); with a
``planet_mass`` x ``surface_pressure`` grid, each is also solved at every grid point (the
``points`` table), from which the report draws P(spacefaring) per form.

Rows of the sample matrix
-------------------------
Row ``sample = draw * F + f`` (F forms) holds draw ``draw`` under form ``f`` (the index in
the run record's ``forms``): the forms of one draw are consecutive rows with the same
parameters. The matrix has the sampled parameters, then one integer code column per choice
that differs between the forms (``model_ascent``, ``model_staging``, ``model_dv_split``, in
that order): the index of the row's value in the run record's ``model.<choice>.choices``,
which the engine dispatches on (:func:`sfuq.forms.ceiling_rows`). Those columns are also in
``samples.parquet`` and in the stored tables.

A form names any of ``ascent``, ``staging`` and ``dv_split``; a choice it leaves out takes
the study's ``[model]`` value (its top-level ``staging``, the budget ascent and the equal split
when absent). The forms are weighted (``weights``, else the study's ``[model]`` weights of the
choices that differ, else equally) for the averages the report forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import MODEL_CHOICES, KeySpec
from ..errors import InputFileError
from ..priors import PriorSet
from ..reader import TableReader
from ..sampling import sample
from .base import RunKind, RunPlan, register
from .common import (
    BAR,
    GRID,
    GRID_SAMPLERS,
    KEEP_POINTS,
    MASS_GRID,
    MASSES,
    PRESSURE_GRID,
    SAMPLER,
    SAMPLES,
    check_cells,
    grid,
    keep,
    samples,
)

__all__ = ["DEFAULT_FORMS", "FORM_KEYS", "KEYS", "ModelFormKind", "ModelFormRun", "form_label",
           "resolve_forms"]

DEFAULT_FORMS: tuple[dict[str, str], ...] = ({"ascent": "budget"}, {"ascent": "integrated"})
"""The forms of a run that lists none: the paper's loss budget and the integrated ascent."""

FORM_KEYS = {k: KeySpec("string", "the study's [model] value", ", ".join(v),
                        f"the form's {k.replace('_', ' ')} (see [model])")
             for k, v in MODEL_CHOICES.items()}
"""The keys of one form (a table of ``model_form.forms``)."""

KEYS = {
    "forms": KeySpec("array of tables", '[{ascent = "budget"}, {ascent = "integrated"}]',
                     "two or more distinct forms, each a table of ascent, staging, dv_split",
                     "the model forms every sample is evaluated under (paired)"),
    "weights": KeySpec("list of numbers", "the study's [model] weights, else equal",
                       "one per form, each > 0, summing to 1",
                       "weight of each form in the averages over forms", "-"),
    "sampler": SAMPLER,
    "samples": SAMPLES,
    "pressures": KeySpec("list of numbers", "[0.1, 1.0, 10.0]", "non-empty, each >= 0",
                         "surface pressures at which every sample's ceiling is found under "
                         "each form", BAR),
    "planet_mass": KeySpec(GRID, "absent (no map)", MASS_GRID,
                           "planet masses of the P(spacefaring) grid (with surface_pressure)",
                           MASSES),
    "surface_pressure": KeySpec(GRID, "absent (no map)", PRESSURE_GRID,
                                "surface pressures of the P(spacefaring) grid", BAR),
    "keep_points": KEEP_POINTS,
}
"""The keys of ``[model_form]``."""


def form_label(form: dict[str, str]) -> str:
    """A form in words: ``ascent/staging/dv_split`` (``budget/reliability/equal``)."""
    return "/".join(form[k] for k in MODEL_CHOICES)


@dataclass(frozen=True)
class ModelFormRun:
    """Every sample of the priors under every model form.

    Attributes
    ----------
    sampler : str
        ``mc``, ``lhs`` or ``sobol``.
    samples : int
        Draws of the priors (each evaluated under every form).
    pressures : tuple of float
        Surface pressures of the ceilings [bar].
    forms : tuple of tuple of (str, str)
        The forms as given: (choice, value) pairs; a choice left out takes the study's
        ``[model]`` value (:func:`resolve_forms`).
    weights : tuple of float
        Weights of the forms [-] (empty: from the study's ``[model]``, else equal).
    planet_mass, surface_pressure : tuple of float
        The P(spacefaring) grid [Earth masses], [bar] (empty: no grid).
    keep_points : bool
        Store the tables (false: only the reductions).
    """

    sampler: str
    samples: int
    pressures: tuple[float, ...]
    forms: tuple[tuple[tuple[str, str], ...], ...]
    weights: tuple[float, ...] = ()
    planet_mass: tuple[float, ...] = ()
    surface_pressure: tuple[float, ...] = ()
    keep_points: bool = True

    extra_columns = len(MODEL_CHOICES)  # the code columns, at most one per choice

    def rows(self, dimension: int) -> int:
        """Rows of the sample matrix: every draw once per form."""
        return int(self.samples) * len(self.forms)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        cfg: dict[str, Any] = {"sampler": self.sampler, "samples": self.samples,
                               "pressures": list(self.pressures),
                               "forms": [dict(f) for f in self.forms]}
        if self.weights:
            cfg["weights"] = list(self.weights)
        if self.planet_mass:
            cfg.update(planet_mass=list(self.planet_mass),
                       surface_pressure=list(self.surface_pressure))
        return keep(cfg, self)


def _parse_forms(r: TableReader) -> tuple[tuple[tuple[str, str], ...], ...]:
    raw = r.get("forms", [dict(f) for f in DEFAULT_FORMS])
    if not isinstance(raw, list) or len(raw) < 2:
        r.fail("forms", f"expected a list of two or more tables {{ascent, staging, dv_split}}, "
               f"got {raw!r}")
    out = []
    for i, f in enumerate(raw):
        t = TableReader(r.path, f, f"{r.key('forms')}[{i}]", tuple(MODEL_CHOICES))
        pairs = []
        for key, allowed in MODEL_CHOICES.items():
            if t.has(key):
                pairs.append((key, t.string(key, choices=allowed)))
        if not pairs:
            t.fail("ascent", "an empty form: name at least one of " + ", ".join(MODEL_CHOICES))
        out.append(tuple(pairs))
    if len(set(out)) != len(out):
        r.fail("forms", "the same form is listed twice: each form must differ from the others")
    return tuple(out)


def _parse_weights(r: TableReader, n: int) -> tuple[float, ...]:
    if not r.has("weights"):
        return ()
    return r.weights("weights", n, "form")


def resolve_forms(study, config: ModelFormRun) -> tuple[list[dict[str, str]], list[float], str]:
    """The run's forms with every choice named, their weights and where the weights came from.

    A choice a form leaves out takes the study's ``[model]`` value; the weight of a form is the
    product of the study's weights of its choices (renormalized over the forms) when every
    choice that differs between the forms is uncertain in the study's ``[model]`` and lists
    the forms' values, else the forms weigh the same (unless ``weights`` is given).

    Raises
    ------
    sfuq.errors.InputFileError
        Naming ``model_form.forms`` when a form leaves out a choice the study's ``[model]``
        makes uncertain, or two forms become the same once completed.
    """
    model = getattr(study, "model", None)
    forms = []
    for i, pairs in enumerate(config.forms):
        given = dict(pairs)
        form = {}
        for key in MODEL_CHOICES:
            if key in given:
                form[key] = given[key]
                continue
            choice = getattr(model, key) if model is not None else None
            if choice is None:
                form[key] = study.staging if key == "staging" else MODEL_CHOICES[key][0]
            elif choice.uncertain:
                raise InputFileError(study.path, f"model_form.forms[{i}]",
                                     f"the form leaves out {key}, which [model] makes "
                                     f"uncertain ({', '.join(choice.choices)}): name it")
            else:
                form[key] = choice.value
        forms.append(form)
    if len({form_label(f) for f in forms}) != len(forms):
        raise InputFileError(study.path, "model_form.forms", "two forms are the same once the "
                             "choices they leave out take the study's [model] values")
    if config.weights:
        return forms, list(config.weights), "model_form.weights"
    varying = [k for k in MODEL_CHOICES if len({f[k] for f in forms}) > 1]
    if model is not None and all(getattr(model, k).uncertain and all(
            f[k] in getattr(model, k).choices for f in forms) for k in varying):
        w = [math.prod(getattr(model, k).weights[getattr(model, k).choices.index(f[k])]
                       for k in varying) for f in forms]
        total = math.fsum(w)
        return forms, [x / total for x in w], "the study's [model] weights"
    return forms, [1.0 / len(forms)] * len(forms), "equal weights"


def form_record(forms: list[dict[str, str]], weights: list[float], first: int
                ) -> tuple[dict[str, Any], list[str], np.ndarray]:
    """The model record of the run (:mod:`sfuq.forms`), its code columns and their values.

    Returns
    -------
    record : dict
        Per choice its ``choices`` (in order of first appearance among the forms) and their
        total ``weights``; a choice that differs between the forms also its ``column`` and the
        ``index`` of that column in the sample matrix (``first``, ``first + 1``, ...).
    columns : list of str
        The code columns, ``model_<choice>``.
    codes : numpy.ndarray, shape (F, len(columns))
        Each form's codes.
    """
    record: dict[str, Any] = {}
    columns, codes = [], []
    for key in MODEL_CHOICES:
        choices = list(dict.fromkeys(f[key] for f in forms))
        rec: dict[str, Any] = {"choices": choices, "weights": [
            math.fsum(w for f, w in zip(forms, weights, strict=True) if f[key] == c)
            for c in choices]}
        if len(choices) > 1:
            rec.update(column=f"model_{key}", index=first + len(columns))
            columns.append(f"model_{key}")
            codes.append([choices.index(f[key]) for f in forms])
        record[key] = rec
    return record, columns, np.array(codes, dtype=float).T.reshape(len(forms), len(columns))


class ModelFormKind(RunKind):
    """The ``[model_form]`` run kind."""

    name = "model_form"
    seed_index = 7
    table_spec = KeySpec("table", "absent", "see [model_form]",
                         "every sample under every model form (paired)")
    keys = {"model_form": KEYS, "model_form.forms": FORM_KEYS}
    tables = ("ceilings", "points")
    label = "sample x form rows"
    plural = "the model-form runs"
    config_class = ModelFormRun

    def parse(self, path: Path, table: Any, priors: PriorSet) -> ModelFormRun:
        r = TableReader(path, table, "model_form", tuple(KEYS))
        forms = _parse_forms(r)
        if r.has("planet_mass") != r.has("surface_pressure"):
            missing = "surface_pressure" if r.has("planet_mass") else "planet_mass"
            r.fail(missing, "the P(spacefaring) grid needs both planet_mass and "
                   "surface_pressure (or neither)")
        grid_given = r.has("planet_mass")
        if grid_given:
            check_cells(r, "planet_mass", "surface_pressure")
        return ModelFormRun(
            sampler=r.string("sampler", "sobol", choices=GRID_SAMPLERS),
            samples=samples(r),
            pressures=r.numbers("pressures", [0.1, 1.0, 10.0]),
            forms=forms,
            weights=_parse_weights(r, len(forms)),
            planet_mass=grid(r, "planet_mass", positive=True) if grid_given else (),
            surface_pressure=grid(r, "surface_pressure", positive=False) if grid_given else (),
            keep_points=r.boolean("keep_points", True),
        )

    def plan(self, study, config: ModelFormRun, rng: np.random.Generator) -> RunPlan:
        forms, weights, source = resolve_forms(study, config)
        n_forms = len(forms)
        draws = sample(study.priors, config.samples, config.sampler, rng=rng)
        d = draws.shape[1]
        record, columns, codes = form_record(forms, weights, d)
        values = np.concatenate([np.repeat(draws, n_forms, axis=0),
                                 np.tile(codes, (config.samples, 1))], axis=1)
        info: dict[str, Any] = {
            "sampler": config.sampler, "samples": config.samples,
            "forms": forms, "form_weights": weights, "weights_source": source,
            "row_layout": "sample = draw * forms + form",
            "pressures": [float(p) for p in config.pressures], "model": record,
        }
        pts = None
        if config.planet_mass:
            mm, pp = np.meshgrid(np.array(config.planet_mass),
                                 np.array(config.surface_pressure), indexing="ij")
            pts = np.column_stack([mm.ravel(), pp.ravel()])
            info.update(planet_mass=list(config.planet_mass),
                        surface_pressure=list(config.surface_pressure))
        return RunPlan(self.name, values, pts, np.array(config.pressures, dtype=float), info,
                       columns=[*study.priors.sampled, *columns])


register(ModelFormKind())
