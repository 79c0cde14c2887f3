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

import os
from dataclasses import dataclass

from .errors import DomainError

__all__ = ["STAGING_RULES", "BINDING_NAMES", "BACKENDS", "JOBS_RULE", "KeySpec", "jobs_problem",
           "check_jobs", "resolve_jobs", "cpu_count"]

STAGING_RULES: tuple[str, ...] = ("reliability", "idealized")
"""Stage-count rules. ``reliability``: n* minimizes m0 R_s^-n and both constraints apply (the
paper's full model, Eq. nstar); ``idealized``: n* minimizes m0 and only the launch-mass limit
applies (the paper's Table 3)."""

BINDING_NAMES: tuple[str, ...] = ("none", "engines", "launch_mass", "staging")
"""Binding constraint by code (the index in this tuple): 0 none (feasible), 1 engines
(N_eng > N_max), 2 launch_mass (m0 > m0_max), 3 staging (no stage count up to max_stages can be
built)."""

BACKENDS: tuple[str, ...] = ("loky", "dask")
"""Execution backends of a study (``[execution] backend``)."""

JOBS_RULE = "a positive integer or -1 (all cores)"
"""What a worker count may be, for threads (``workers``) and processes (``n_jobs``) alike:
k >= 1 workers, or -1 for one per core this process may run on (joblib's convention)."""


def jobs_problem(n) -> str | None:
    """Why ``n`` is not a valid worker count (see :data:`JOBS_RULE`), or None if it is."""
    import numbers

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
