"""The non-finite rule of an output: what a variance-based analysis does with NaN and infinities.

A Sobol' or Shapley estimator averages products of outputs; one NaN or infinity makes every
index NaN (and SALib would quietly treat NaN as 0). So an output is checked before it is
analysed, under a rule spelled as a string (the study file, the manifest and the report all
carry it in this form):

* ``"error"`` - any NaN or infinity refuses the output;
* ``"clip:<value>"`` - ``+inf`` (e.g. a ceiling censored at the upper bound of the search, or a
  launch mass where no vehicle exists) becomes ``value``, a finite number in the unit of the
  output as analysed (after its transform); NaN and ``-inf`` are still refused.

:func:`parse_nonfinite` is the one reader of the rule and :func:`clip_rule` its writer;
:func:`check_finite` applies it. Depends on numpy and :mod:`sfuq.errors` only.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SfuqError

__all__ = ["check_finite", "clip_rule", "parse_nonfinite"]


def parse_nonfinite(rule: str) -> float | None:
    """The clip value of a non-finite rule, or None for ``"error"``.

    Parameters
    ----------
    rule : str
        ``"error"`` or ``"clip:<value>"``.

    Returns
    -------
    float or None
        The finite value replacing ``+inf`` [unit of the output], or None (rule ``"error"``).

    Raises
    ------
    SfuqError
        Any other rule, or a clip value that is not a finite number.
    """
    if rule == "error":
        return None
    if isinstance(rule, str) and rule.startswith("clip:"):
        try:
            value = float(rule[5:])
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise SfuqError(f"nonfinite rule {rule!r}: the clip value must be a finite number")
        return value
    raise SfuqError(f"nonfinite rule {rule!r}: expected 'error' or 'clip:<value>'")


def clip_rule(value: float) -> str:
    """``clip:<value>`` as :func:`parse_nonfinite` reads it back, exactly (the short form
    ``%g`` where it round-trips, else the full ``repr``)."""
    short = f"{value:g}"
    return f"clip:{short if float(short) == value else repr(float(value))}"


def check_finite(Y, *, output_name: str = "output", nonfinite: str = "error", labels=None,
                 purpose: str = "Sobol analysis"):
    """Check model outputs for NaN and infinities before an analysis, applying the rule.

    Parameters
    ----------
    Y : array_like
        Model outputs in design order [unit of the output].
    output_name : str
        Name used in messages and in the returned record.
    nonfinite : {"error", "clip:<value>"}
        ``"error"``: any NaN or infinity raises :class:`~sfuq.errors.SfuqError`. ``"clip:<value>"``:
        ``+inf`` is replaced by ``value`` (e.g. the upper bound of the ceiling search, for a
        ceiling censored at that bound); NaN and ``-inf`` still raise.
    labels : array_like, optional
        Sample labels (e.g. the ``sample`` column) used in messages; default the positions
        (then called rows).
    purpose : str
        What the values are for, in messages (e.g. "Sobol analysis", "Shapley effects").

    Returns
    -------
    Y : numpy.ndarray
        The outputs as a float array, with the rule applied.
    record : dict
        ``output``, ``rule``, ``n``, ``n_nonfinite`` and ``n_replaced``, for the report.

    Raises
    ------
    SfuqError
        Naming the output, the number of bad values and the first bad sample labels.
    """
    value = parse_nonfinite(nonfinite)
    y = np.asarray(Y, dtype=float).ravel().copy()
    what = "samples" if labels is not None else "rows"
    labels = np.arange(y.size) if labels is None else np.asarray(labels).ravel()
    bad = ~np.isfinite(y)
    record = {"output": output_name, "rule": nonfinite, "n": int(y.size),
              "n_nonfinite": int(bad.sum()), "n_replaced": 0}
    if not bad.any():
        return y, record
    fatal = bad if value is None else (np.isnan(y) | np.isneginf(y))
    if fatal.any():
        first = labels[fatal][:10].tolist()
        n_nan = int(np.isnan(y).sum())
        n_pinf = int(np.isposinf(y).sum())
        n_ninf = int(np.isneginf(y).sum())
        hint = (" (for a censored ceiling, pass nonfinite='clip:<search bound>')"
                if n_pinf and value is None else "")
        raise SfuqError(
            f"{output_name}: {int(fatal.sum())} of {y.size} value(s) not usable for {purpose} "
            f"(NaN {n_nan}, +inf {n_pinf}, -inf {n_ninf}; rule {nonfinite!r}); "
            f"first bad {what} {first}{hint}"
        )
    pinf = np.isposinf(y)
    y[pinf] = value
    record["n_replaced"] = int(pinf.sum())
    return y, record
