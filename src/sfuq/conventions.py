"""Conventions shared across sfuq, each defined once.

The stage-count rules, the names of the binding constraints, the execution backends and the
meaning of a worker count are used by the compiled kernel, the model, the study files, the
engine and the analyses alike; they are defined here and imported everywhere else, and so is
:class:`KeySpec`, the description of one key of an input file, which the readers of study
files and of their output tables (:mod:`sfuq.study`, :mod:`sfuq.outputs`) share. This module
imports nothing heavy (no numpy, no numba), so that the study parser and the analyses can read
them without loading the kernel.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass

from .errors import DomainError

__all__ = ["STAGING_RULES", "ASCENT_RULES", "DV_SPLIT_RULES", "MODEL_CHOICES", "WEIGHT_TOL",
           "INTEGRATED_CEILING_STEP",
           "BINDING_NAMES", "NO_VEHICLE_MASKED", "BACKENDS", "JOBS_RULE",
           "KeySpec", "jobs_problem", "check_jobs", "resolve_jobs", "cpu_count", "Rule", "RULES",
           "option_type", "MAX_SAMPLE_BYTES", "human_bytes"]

STAGING_RULES: tuple[str, ...] = ("reliability", "idealized")
"""Stage-count rules. ``reliability``: n* minimizes m0 R_s^-n and both constraints apply (the
paper's full model, Eq. nstar); ``idealized``: n* minimizes m0 and only the launch-mass limit
applies (the paper's Table 3)."""

ASCENT_RULES: tuple[str, ...] = ("budget", "integrated")
"""Ascent models: ``budget``, the paper's loss budget (:func:`sfuq.model.solve`), the default;
``integrated``, the sized vehicle flown to escape (:func:`sfuq.ascent.solve_integrated`)."""

DV_SPLIT_RULES: tuple[str, ...] = ("equal", "optimal")
"""Splits of the delta-v budget across the stages: ``equal`` (the paper's Eq. mwet), the
default; ``optimal``, the split that minimizes the launch mass given each stage's specific
impulse and structural fraction (Lagrange multipliers, :mod:`sfuq.dvsplit`)."""

MODEL_CHOICES: dict[str, tuple[str, ...]] = {"ascent": ASCENT_RULES, "staging": STAGING_RULES,
                                             "dv_split": DV_SPLIT_RULES}
"""The model's structural choices (the keys of a study's ``[model]`` table) and their allowed
values, the default first (staging's default is the study's top-level ``staging``)."""

INTEGRATED_CEILING_STEP = 0.05
"""Scan step of the integrated ascent's ceiling search [Earth masses] (that of
:func:`sfuq.ascent.ceiling_integrated`), recorded in a run's model record."""

WEIGHT_TOL = 1e-9
"""How far the weights of an uncertain model choice may sum from 1 [-]."""

BINDING_NAMES: tuple[str, ...] = ("none", "engines", "launch_mass", "staging")
"""Binding constraint by code (the index in this tuple): 0 none (feasible), 1 engines
(N_eng > N_max), 2 launch_mass (m0 > m0_max), 3 staging (no stage count up to max_stages can be
built)."""

NO_VEHICLE_MASKED = ("mission_reliability", "delta_v", "drag_loss", "drag_fraction", "stages",
                     "engines")
"""Outputs that have no value where no vehicle can be built: masked there in
:class:`sfuq.model.Solution` (:mod:`numpy.ma`), missing in :meth:`sfuq.model.Solution.to_frame`
and in the stored tables (NaN, or pandas' NA for the counts). The masses and the engine demand
are ``inf`` there instead (the vehicle's mass diverges), which no mean or quantile takes for a
finite number."""

BACKENDS: tuple[str, ...] = ("loky", "dask", "threads")
"""Execution backends of a study (``[execution] backend``): ``loky`` worker processes on this
machine, a ``dask`` cluster, or ``threads`` of this process (no worker to start: the compiled
kernel, the Parquet encoder and the hashing release the GIL)."""

JOBS_RULE = "a positive integer or -1 (all cores)"
"""What a worker count may be, for threads (``workers``) and processes (``n_jobs``) alike:
k >= 1 workers, or -1 for one per core this process may run on (joblib's convention)."""


MAX_SAMPLE_BYTES = 2 << 30
"""Largest sample matrix a run may draw [bytes]: the engine holds a run's whole sample matrix
(rows x sampled parameters, float64) in memory, about three times over while it is drawn and
stored, so a larger study (or ``sfuq solve --priors --samples``) is refused before anything
runs."""


def human_bytes(nbytes: float) -> str:
    """A size in bytes as ``2 GiB``, ``7.45 TiB``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if nbytes < 1024 or unit == "EiB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1024
    return f"{nbytes:.3g}"


def jobs_problem(n) -> str | None:
    """Why ``n`` is not a valid worker count (see :data:`JOBS_RULE`), or None if it is."""
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n == 0 or n < -1:
        return f"must be {JOBS_RULE}, got {n!r}"
    return None


def check_jobs(n, what: str = "n_jobs") -> int:
    """Check a worker count and return it as an int.

    Parameters
    ----------
    n : int
        Workers [-]: k >= 1, or -1 for all cores.
    what : str
        Name used in the message.

    Raises
    ------
    sfuq.errors.DomainError
        If ``n`` is not :data:`JOBS_RULE`.
    """
    problem = jobs_problem(n)
    if problem is not None:
        raise DomainError(f"{what} {problem}")
    return int(n)


def cpu_count() -> int:
    """Cores this process may run on (its CPU affinity where the system tells it) [-]."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def resolve_jobs(n, what: str = "n_jobs") -> int:
    """A checked worker count with -1 replaced by :func:`cpu_count` [-]; None means 1."""
    if n is None:
        return 1
    n = check_jobs(n, what)
    return cpu_count() if n == -1 else n


@dataclass(frozen=True)
class KeySpec:
    """One key a table of an input file accepts: a row of the file-format reference.

    The tables of these (:data:`sfuq.study.SECTION_KEYS`, :data:`sfuq.outputs.OUTPUT_KEY_SPECS`,
    :data:`sfuq.outputs.SENSITIVITY_OUTPUT_KEY_SPECS`) list exactly the keys the readers accept
    (the tests compare them), and the reference is generated from them.

    Attributes
    ----------
    type : str
        What the value is, as written in TOML (``integer``, ``string``, ``list of numbers``, ...).
    default : str
        The value used when the key is absent, or ``required``.
    allowed : str
        The values or the range the reader accepts (in ``unit``).
    meaning : str
        What the key does, in one line.
    unit : str
        Unit of the value: ``-`` for a dimensionless number or a count, empty for a value that
        is not a number (a string, a boolean, a table).
    """

    type: str
    default: str
    allowed: str
    meaning: str
    unit: str = ""


ANALYSIS_DEFAULTS = {"n_boot": 1000, "num_resamples": 100, "conf_level": 0.95,
                     "convergence_target": 0.05}
"""Defaults of the report's analysis options where neither the call nor the study's
``[analyses]`` table sets them: bootstrap resamples of the ceiling quantiles, SALib's Sobol'
resamples, confidence level [-], target confidence half-width of the Sobol' indices [-]."""


@dataclass(frozen=True)
class Rule:
    """What one option may be, for the study-file key and the command-line option alike.

    A value that a study file's key and a command-line option both set (``seed`` and
    ``--seed``, ``[analyses] n_boot`` and ``--n-boot``, ...) is checked by the one rule of
    :data:`RULES`, so that the file and the command line accept the same values and refuse the
    others with the same words.

    Attributes
    ----------
    kind : str
        ``integer`` (a whole number; a boolean is not one) or ``number`` (finite).
    low, high : float
        Bounds of the allowed range, in the option's unit.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    """

    kind: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    @property
    def allowed(self) -> str:
        """The allowed values in words: ``an integer >= 2``, ``a number in (0, 1)``."""
        what = "an integer" if self.kind == "integer" else "a number"
        if math.isinf(self.high):
            return f"{what} {'>' if self.low_open else '>='} {_fmt(self.low)}"
        if math.isinf(self.low):
            return f"{what} {'<' if self.high_open else '<='} {_fmt(self.high)}"
        return (f"{what} in {'(' if self.low_open else '['}{_fmt(self.low)}, "
                f"{_fmt(self.high)}{')' if self.high_open else ']'}")

    def problem(self, value) -> str | None:
        """Why ``value`` breaks the rule (``must be an integer >= 2, got 0``), or None."""
        if self.kind == "integer":
            ok = not isinstance(value, bool) and isinstance(value, numbers.Integral)
        else:
            ok = (not isinstance(value, bool) and isinstance(value, numbers.Real)
                  and math.isfinite(value))
        if ok:
            ok = ((value > self.low) if self.low_open else (value >= self.low)) and (
                (value < self.high) if self.high_open else (value <= self.high))
        return None if ok else f"must be {self.allowed}, got {value!r}"


def _fmt(v: float) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


RULES: dict[str, Rule] = {
    "seed": Rule("integer", 0),
    "samples": Rule("integer", 1),
    "replicates": Rule("integer", 1),
    "n_boot": Rule("integer", 2),
    "num_resamples": Rule("integer", 2),
    "conf_level": Rule("number", 0.0, 1.0, low_open=True, high_open=True),
    "convergence_target": Rule("number", 0.0, 1.0, low_open=True),
    "ceiling_clip": Rule("number", 0.0, low_open=True),
}
"""The rule of every value that a study file and a command line both set, by its study-file
key (the option is the key with ``-`` for ``_``: ``n_boot`` is ``--n-boot``): ``seed`` (the
study's seed, ``--seed`` of ``solve``, ``report`` and ``compare``) [-]; ``samples`` and
``replicates`` (a run's, ``--samples`` and ``--replicates``) [-]; the ``[analyses]`` keys
``n_boot``, ``num_resamples`` [-], ``conf_level`` and ``convergence_target`` [-] and
``ceiling_clip`` [Earth masses]."""


def option_type(key: str):
    """The argparse ``type`` of the command-line option of ``RULES[key]``: it parses the text
    and checks it by the rule, so that argparse refuses a bad value (exit 2, one line naming
    the option and the allowed range) before the command reads anything."""
    import argparse

    rule = RULES[key]

    def parse(text: str):
        try:
            value = int(text) if rule.kind == "integer" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {rule.allowed}, got {text!r}") from None
        problem = rule.problem(value)
        if problem is not None:
            raise argparse.ArgumentTypeError(problem)
        return value

    parse.__name__ = rule.kind  # argparse names the type in its messages
    return parse
