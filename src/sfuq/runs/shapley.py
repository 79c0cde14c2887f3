"""The ``[shapley]`` run: Shapley effects of the ceiling and point outputs, valid under
correlated priors.

The sample matrix is a Shapley design (:func:`draw_design`): ``n_var``
independent draws of the joint prior, then nested blocks of conditional draws for the subsets
of each ordering of the parameters. Every row is solved at the run's points (the ``points``
table) and its ceiling found at its ceiling pressures (the ``ceilings`` table).
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import MODEL_CHOICES, KeySpec
from ..errors import InputFileError, SfuqError
from ..priors import PriorSet
from ..reader import TableReader
from ..sampling import with_factors
from ..stats.shapley import (
    EXACT_MAX_DIMENSION,
    random_orderings,
    shapley_design,
    shapley_rows,
)
from .base import RunKind, RunPlan, register
from .common import (
    BAR,
    KEEP_POINTS,
    MASSES,
    evaluations,
    factor_priors,
    keep,
    model_columns,
    model_factors,
    sampled_info,
    with_model,
)
from .sobol import MODEL_GROUP

__all__ = ["KEYS", "ShapleyKind", "ShapleyRun", "by_model_designs", "design_layout",
           "draw_design"]

KEYS = {
    "permutations": KeySpec('integer, or "exact"', "required",
                            '>= 1, or "exact" (all d! orderings, d <= 12)',
                            "random orderings of the sampled parameters", "-"),
    "n_outer": KeySpec("integer", "1", ">= 1", "outer draws per subset of an ordering", "-"),
    "n_inner": KeySpec("integer", "3", ">= 2", "inner (conditional) draws per outer draw",
                       "-"),
    "n_var": KeySpec("integer", "10000", ">= 2", "independent draws for Var(Y)", "-"),
    "ceiling_pressures": KeySpec("list of numbers", "[1.0]", "each >= 0; may be empty",
                                 "pressures at which the ceiling of every row is found",
                                 BAR),
    "points": KeySpec("list of [mass, pressure] pairs", "[]", "mass > 0, pressure >= 0",
                      "(planet mass, surface pressure) vehicles solved on every row",
                      f"[{MASSES}, {BAR}]"),
    "keep_points": KEEP_POINTS,
}
"""The keys of ``[shapley]``."""


@dataclass(frozen=True)
class ShapleyRun:
    """Shapley effects (Owen 2014) of the ceiling and point outputs, valid for dependent priors.

    The design (:func:`sfuq.stats.shapley.shapley_design`) is ``n_var`` independent draws of the
    joint prior (for Var(Y)) followed by nested blocks: for each subset J of an ordering,
    ``n_outer`` draws of the parameters outside J, each with ``n_inner`` draws of J from the
    copula's conditional given them (estimator of Song, Nelson and Staum 2016).

    Attributes
    ----------
    permutations : int or "exact"
        Number of random orderings of the parameters, or ``"exact"``: all d! orderings through
        the 2^d - 2 subsets (d <= :data:`sfuq.stats.shapley.EXACT_MAX_DIMENSION`).
    n_outer : int
        Outer draws per subset (>= 1); Song et al. suggest 1 with random orderings.
    n_inner : int
        Inner draws per outer draw (>= 2); Song et al. suggest 3.
    n_var : int
        Independent draws of all parameters for Var(Y) (>= 2).
    ceiling_pressures : tuple of float
        Pressures at which the ceiling is found on every row [bar].
    points : tuple of (float, float)
        (planet mass [Earth masses], surface pressure [bar]) solved on every row.
    """

    permutations: int | str
    n_outer: int = 1
    n_inner: int = 3
    n_var: int = 10_000
    ceiling_pressures: tuple[float, ...] = (1.0,)
    points: tuple[tuple[float, float], ...] = ()
    keep_points: bool = True

    sampler = "shapley"

    @property
    def samples(self) -> int:
        """Independent draws of the joint prior (``n_var``)."""
        return self.n_var

    def rows(self, dimension: int) -> int:
        """Model evaluations of the design for ``dimension`` sampled parameters."""
        return shapley_rows(dimension, self.permutations, self.n_outer, self.n_inner,
                            self.n_var)

    def with_samples(self, n: int) -> ShapleyRun:
        """A copy with ``n_var = n`` and, for random orderings, ``n`` orderings (the exact
        variant keeps all of its orderings and ``n_outer``)."""
        perms = self.permutations if self.permutations == "exact" else n
        return dataclasses.replace(self, n_var=max(2, n), permutations=perms)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return keep({
            "sampler": self.sampler,
            "permutations": self.permutations,
            "n_outer": self.n_outer,
            "n_inner": self.n_inner,
            "n_var": self.n_var,
            "ceiling_pressures": list(self.ceiling_pressures),
            "points": [list(p) for p in self.points],
        }, self)


class ShapleyKind(RunKind):
    """The ``[shapley]`` run kind."""

    name = "shapley"
    seed_index = 6
    table_spec = KeySpec("table", "absent", "see [shapley]",
                         "Shapley effects, valid under correlated priors")
    keys = {"shapley": KEYS}
    tables = ("points", "ceilings")
    label = "design rows"
    plural = "the Shapley runs"
    size_keys = ("permutations", "n_outer", "n_inner", "n_var")
    config_class = ShapleyRun

    def parse(self, path: Path, table: Any, priors: PriorSet) -> ShapleyRun:
        r = TableReader(path, table, "shapley", tuple(KEYS))
        perms = r.get("permutations")
        d = priors.dimension
        if perms == "exact":
            if d > EXACT_MAX_DIMENSION:
                r.fail("permutations",
                       f"'exact' costs all 2^d - 2 = {2**d - 2} subsets of the d = {d} sampled "
                       f"parameters (allowed for d <= {EXACT_MAX_DIMENSION}); give a number of "
                       "random orderings (an integer >= 1) instead")
        elif isinstance(perms, bool) or not isinstance(perms, int) or perms < 1:
            r.fail("permutations",
                   f"expected a number of random orderings (an integer >= 1) or \"exact\", got "
                   f"{perms!r}")
        n_outer = r.integer("n_outer", 1, minimum=1)
        n_inner = r.integer("n_inner", 3, minimum=2)
        n_var = r.integer("n_var", 10_000, minimum=2)
        cps, pts = evaluations(r)
        if d == 0:
            raise InputFileError(path, "shapley", "the priors sample no parameter: nothing to "
                                 "analyze")
        keep_points = r.boolean("keep_points", True)
        return ShapleyRun(perms, n_outer, n_inner, n_var, cps, pts, keep_points=keep_points)

    def plan(self, study, config: ShapleyRun, rng: np.random.Generator) -> RunPlan:
        priors = study.priors
        info = sampled_info(config)
        # the uncertain model choices are players too (independent of the parameters); two or
        # more of them make one player, the model form, against the parameters
        dist = factor_priors(study)
        model = model_columns(study)
        groups = {MODEL_GROUP: model} if len(model) >= 2 else None
        values, design = draw_design(dist if dist is priors else dist.copula(), config, rng,
                                     groups=groups)
        splits = by_model_designs(study, config, rng, values.shape[0])
        if splits:
            values = np.concatenate([values, *(v for v, _ in splits)])
        pts = np.array(config.points, dtype=float).reshape(-1, 2)
        pressures = np.array(config.ceiling_pressures, dtype=float)
        info.update(
            design=design, ceiling_pressures=[float(v) for v in pressures],
            points=[[float(m), float(p)] for m, p in pts], correlated=priors.correlated,
            correlation=priors.correlation.config() if priors.correlated else None,
        )
        if splits:
            info["design_by_model"] = [rec for _, rec in splits]
        with_model(study, info, priors.dimension)
        return RunPlan(self.name, values, pts, pressures, info,
                       columns=list(dist.sampled) if dist is not priors else None)

    def with_samples(self, config: ShapleyRun, n: int) -> ShapleyRun:
        """See :meth:`ShapleyRun.with_samples`."""
        return config.with_samples(n)


register(ShapleyKind())


# --------------------------------------------------------------------------------------------
# The design


def _orderings_hash(perms: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(perms, dtype="<i8").tobytes()).hexdigest()


def _child(seq: np.random.SeedSequence, k: int) -> np.random.SeedSequence:
    """Child ``k`` of ``seq`` (what ``seq.spawn`` gives first time, whatever was spawned)."""
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, k))


def draw_design(priors, run, rng: np.random.Generator, groups: dict[str, list[str]] | None = None
                ) -> tuple[np.ndarray, dict[str, Any]]:
    """The sample matrix of a ``shapley`` run and the design record for the manifest.

    Parameters
    ----------
    priors : sfuq.priors.PriorSet or sfuq.priors.copula.GaussianCopula
        The study's priors (their sampled parameters, coupled by their copula).
    run : sfuq.runs.shapley.ShapleyRun
        The run.
    rng : numpy.random.Generator
        The run's generator, made from a SeedSequence: child 0 of that sequence draws the
        random orderings, child 1 the rest of the design.
    groups : dict of str to list of str, optional
        Players made of several columns (:func:`sfuq.stats.shapley.shapley_design`); the
        run groups two or more uncertain model choices into :data:`MODEL_GROUP`.

    Returns
    -------
    values : numpy.ndarray, shape (rows, d)
        Design rows [units of the parameters], columns in ``priors.sampled`` order.
    record : dict
        The layout of :func:`sfuq.stats.shapley.shapley_design` (JSON-ready) without ``subsets`` and
        ``permutations``; for random orderings ``orderings`` holds their seed
        (``entropy``, ``spawn_key``) and ``sha256``. :func:`design_layout` rebuilds the layout.
    """
    seq = rng.bit_generator.seed_seq
    if not isinstance(seq, np.random.SeedSequence):
        raise SfuqError("shapley run: the run's generator must come from a SeedSequence")
    order_seq, design_seq = _child(seq, 0), _child(seq, 1)
    d = priors.dimension - sum(len(v) - 1 for v in (groups or {}).values())  # players
    orderings = None
    if run.permutations != "exact":
        orderings = random_orderings(d, run.permutations, np.random.default_rng(order_seq))
    values, layout = shapley_design(priors, run.permutations, run.n_outer, run.n_inner,
                                    n_var=run.n_var, rng=np.random.default_rng(design_seq),
                                    orderings=orderings, groups=groups)
    record = {k: v for k, v in layout.items() if k not in ("subsets", "permutations")}
    record["orderings"] = None if orderings is None else {
        "entropy": int(order_seq.entropy), "spawn_key": [int(k) for k in order_seq.spawn_key],
        "sha256": _orderings_hash(orderings)}
    return values, record


BY_MODEL_KEY = 2
"""First spawn key of the seeds of the per-choice designs (:func:`by_model_designs`): the
run's own design draws from children 0 and 1 of the run's sequence. The run's sequence must
never spawn a third child: its key would be that of these seeds, built here by hand as
(..., 2, choice's index, value's code)."""


def by_model_designs(study, run, rng: np.random.Generator, offset: int
                     ) -> list[tuple[np.ndarray, dict[str, Any]]]:
    """The Shapley designs of the study's model under each value of each uncertain choice.

    For every uncertain model choice (in the order of :data:`sfuq.conventions.MODEL_CHOICES`)
    and every one of its values, the same design as the run's (orderings, ``n_outer``,
    ``n_inner``, ``n_var``) with that choice held at that value: its players are the sampled
    parameters and the study's other uncertain choices (two or more of them one player,
    :data:`MODEL_GROUP`), so that its effects are those of the model conditional on that
    value. Each design draws from a seed of its own, child (:data:`BY_MODEL_KEY`, choice's
    index in ``MODEL_CHOICES``, value's code) of the run's sequence, so it depends neither on
    the run's own design (whose rows stay those of a study without the split) nor on the
    other choices' designs.

    Parameters
    ----------
    study : sfuq.study.Study
        The study.
    run : ShapleyRun
        The run.
    rng : numpy.random.Generator
        The run's generator (made from a SeedSequence; only its sequence is used).
    offset : int
        Rows of the sample matrix before the first of these designs (the run's own design).

    Returns
    -------
    list of (values, record)
        One entry per (choice, value): the rows (shape (rows, columns), every column of the
        run's sample matrix, the held choice's column set to the value's code) and a
        JSON-ready record: ``choice``, ``column``, ``model_code``, ``model_value``,
        ``offset`` (its first row in the sample matrix) and ``design`` (as in
        :func:`draw_design`). Empty for a study without an uncertain choice.
    """
    model = getattr(study, "model", None)
    if model is None or not model.uncertain:
        return []
    seq = rng.bit_generator.seed_seq
    if not isinstance(seq, np.random.SeedSequence):
        raise SfuqError("shapley run: the run's generator must come from a SeedSequence")
    priors = study.priors
    factors = model_factors(study)
    columns = list(priors.sampled) + [c for c, _ in factors]
    out = []
    for choice in model.uncertain:
        others = [(c, w) for c, w in factors if c != choice.column]
        dist = with_factors(priors, others)
        rest = [c for c, _ in others]
        groups = {MODEL_GROUP: rest} if len(rest) >= 2 else None
        cols = list(dist.sampled)
        where = [cols.index(c) if c != choice.column else -1 for c in columns]
        for code, value in enumerate(choice.choices):
            child = np.random.SeedSequence(
                seq.entropy, spawn_key=(*seq.spawn_key, BY_MODEL_KEY,
                                        list(MODEL_CHOICES).index(choice.key), code))
            sub, record = draw_design(dist if dist is priors else dist.copula(), run,
                                      np.random.default_rng(child), groups=groups)
            values = np.empty((sub.shape[0], len(columns)))
            for j, k in enumerate(where):
                values[:, j] = float(code) if k < 0 else sub[:, k]
            out.append((values, {"choice": choice.key, "column": choice.column,
                                 "model_code": code, "model_value": value,
                                 "offset": int(offset), "design": record}))
            offset += sub.shape[0]
    return out


def design_layout(record: dict[str, Any] | None) -> dict[str, Any]:
    """The full layout of a stored Shapley design, for :func:`sfuq.stats.shapley.shapley_effects`.

    Parameters
    ----------
    record : dict
        The ``design`` record of the run in the manifest (see :func:`draw_design`).

    Returns
    -------
    dict
        The record with ``subsets`` and (random orderings) ``permutations`` (int64 array,
        shape (n_perm, d)) filled in.

    Raises
    ------
    SfuqError
        If the record is missing or incomplete, or the orderings drawn again from their seed do
        not match the recorded SHA-256 (another numpy may draw other orderings from one seed).
    """
    if not isinstance(record, dict):
        raise SfuqError("shapley run: the manifest records no design (run the study again)")
    need = ("variant", "names", "dimension", "n_perm", "n_outer", "n_inner", "n_var",
            "n_blocks", "rows", "correlation", "orderings")
    missing = [k for k in need if k not in record]
    if missing:
        raise SfuqError(f"shapley run: the design record lacks {', '.join(missing)}")
    layout = dict(record)
    d = int(record["dimension"])
    if record["variant"] == "exact":
        layout["subsets"] = list(range(1, (1 << d) - 1))
        layout["permutations"] = None
    else:
        rec = record["orderings"] or {}
        try:
            seq = np.random.SeedSequence(int(rec["entropy"]),
                                         spawn_key=tuple(int(k) for k in rec["spawn_key"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise SfuqError(f"shapley run: unreadable orderings record ({exc})") from None
        perms = random_orderings(d, int(record["n_perm"]), np.random.default_rng(seq))
        if _orderings_hash(perms) != rec.get("sha256"):
            raise SfuqError(
                "shapley run: the orderings drawn again from their recorded seed differ from "
                "those of the run (SHA-256 mismatch; this numpy draws other permutations from "
                "one seed): build the report with the numpy that ran the study, or run it again")
        bits = np.left_shift(np.int64(1), perms[:, : d - 1])
        layout["subsets"] = [int(v) for v in np.cumsum(bits, axis=1).ravel()]
        layout["permutations"] = perms
    if len(layout["subsets"]) != int(record["n_blocks"]):
        raise SfuqError(f"shapley run: {len(layout['subsets'])} subsets for a design of "
                        f"{record['n_blocks']} blocks")
    return layout
