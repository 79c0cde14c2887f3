"""Subcommands of the sfuq command line: one module each, ``<command>_command.py`` (so that no
module here shares its name with the module of the package it drives, e.g. :mod:`sfuq.report`),
loaded by :mod:`sfuq.cli` only for the command that runs."""

from __future__ import annotations

import argparse

from ..conventions import JOBS_RULE, jobs_problem


def jobs_option(text: str) -> int:
    """The argparse type of every ``--n-jobs``: a worker count of
    :data:`sfuq.conventions.JOBS_RULE` (k >= 1, or -1 for all cores), checked by
    :func:`sfuq.conventions.jobs_problem` like ``[execution] n_jobs`` and the API's
    ``n_jobs``, so that a bad count is refused before anything starts."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {JOBS_RULE}, got {text!r}") from None
    problem = jobs_problem(n)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return n
