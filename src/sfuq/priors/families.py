"""Distribution families of prior files: one class per family, and their registry.

A family is what the ``dist`` key of a prior's table names. Its class says everything sfuq
needs to know about it: the arguments a table must give (:attr:`Family.args`) and what they
mean and in which unit (for the file-format reference, generated from these classes), the
problem with a set of arguments (:meth:`Family.check`), the support (:meth:`Family.support`),
the frozen :mod:`scipy.stats` distribution (:meth:`Family.frozen`), the inverse CDF that maps
points of the unit interval to values (:meth:`Family.ppf`) and the mean. The class joins the
registry :data:`DISTRIBUTIONS` through the :func:`register` decorator; nothing else in sfuq names
a family, so that adding one is writing one class (``docs/python.md``, "Adding a prior family").

Values are in the parameter's unit (SI, except ``pump_pressure_rise`` in bar); shape arguments
are dimensionless (:attr:`Family.units`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from scipy import stats

from ..errors import SfuqError
from ..params import ParamSpec

__all__ = [
    "DISTRIBUTIONS",
    "U_HIGH",
    "U_LOW",
    "Beta",
    "BoundedFamily",
    "Family",
    "Fixed",
    "LogNormal",
    "LogUniform",
    "Normal",
    "Triangular",
    "TruncNormal",
    "Uniform",
    "as_number",
    "check_args",
    "family",
    "freeze",
    "register",
    "support",
    "unregister",
]

U_LOW = 2.0**-53
"""Smallest probability an inverse CDF is evaluated at [-]: unit-interval coordinates are kept
strictly inside (0, 1) so that the inverse CDF of an unbounded family stays finite and a
half-open domain bound is never hit exactly."""
U_HIGH = 1.0 - 2.0**-53
"""Largest probability an inverse CDF is evaluated at [-] (see :data:`U_LOW`)."""

DISTRIBUTIONS: dict[str, Family] = {}
"""Distribution families of prior files, keyed by the ``dist`` value (in registration order):
one instance of each registered :class:`Family` subclass."""


def as_number(value: Any) -> float | None:
    """``value`` as a float if it is an int or a float (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


class Family:
    """One distribution family a prior file may name (subclass it and :func:`register` it).

    Class attributes
    ----------------
    name : str
        The value of ``dist`` in a file; a lower-case identifier.
    args : tuple of str
        The arguments a table of this family must give, in the order of the documentation.
    description : str
        What the arguments mean (a line of the file-format reference).
    units : dict of str to str
        The unit of each argument that is not in the parameter's unit (``"-"`` for a shape
        number); the others are in the unit of the parameter.
    infinite : tuple of str
        Arguments that may be ``inf`` or ``-inf`` (every other must be a finite number).
    sampled : bool
        False for a constant: a parameter with such a prior is not a column of a sample.
    unbounded : bool
        True when the support reaches infinity, so that an error about the parameter's domain
        suggests ``truncnorm`` instead.

    Notes
    -----
    A subclass overrides :meth:`frozen` (a :mod:`scipy.stats` distribution), or :meth:`ppf`
    and :meth:`mean` for a family scipy does not have, and :meth:`check` and :meth:`support`
    when its arguments are not the bounds ``low`` and ``high`` (the defaults read those).
    Every method takes the arguments as a mapping of name to float [unit of the parameter].
    """

    name: ClassVar[str]
    args: ClassVar[tuple[str, ...]]
    description: ClassVar[str]
    units: ClassVar[dict[str, str]] = {}
    infinite: ClassVar[tuple[str, ...]] = ()
    sampled: ClassVar[bool] = True
    unbounded: ClassVar[bool] = False

    def __repr__(self) -> str:
        return f"<family {self.name}({', '.join(self.args)})>"

    def check(self, a: Mapping[str, float]) -> str | None:
        """The problem with arguments ``a`` (one sentence), or None if they are valid.

        The base checks that every argument is a finite number (or infinite where
        :attr:`infinite` allows); a subclass adds its own rules after ``super().check(a)``.
        """
        for k, v in a.items():
            if math.isnan(v) or (math.isinf(v) and k not in self.infinite):
                return f"argument {k} must be a finite number, got {v!r}"
        return None

    def support(self, a: Mapping[str, float]) -> tuple[float, float, bool, bool]:
        """``(low, high, low attained, high attained)``: the interval the values take [unit of
        the parameter]; the default is ``[low, high]``, closed where finite."""
        lo, hi = a["low"], a["high"]
        return lo, hi, math.isfinite(lo), math.isfinite(hi)

    def frozen(self, a: Mapping[str, float]):
        """The frozen :mod:`scipy.stats` distribution (None for a family without one); ``a``
        must have passed :meth:`check`."""
        return None

    def ppf(self, a: Mapping[str, float], u: np.ndarray, frozen=None) -> np.ndarray:
        """Inverse CDF at probabilities ``u`` [-] (already inside (0, 1), see :data:`U_LOW`).

        Parameters
        ----------
        a : mapping
            Arguments [unit of the parameter].
        u : numpy.ndarray
            Probabilities [-].
        frozen : scipy frozen distribution, optional
            :meth:`frozen` of ``a``, when the caller keeps it (it is built otherwise).

        Returns
        -------
        numpy.ndarray
            Values [unit of the parameter], not rounded.
        """
        frozen = self.frozen(a) if frozen is None else frozen
        return np.asarray(frozen.ppf(u), dtype=float)

    def mean(self, a: Mapping[str, float], frozen=None) -> float:
        """Mean of the distribution [unit of the parameter]."""
        frozen = self.frozen(a) if frozen is None else frozen
        return float(frozen.mean())

    def domain_problem(self, spec: ParamSpec, a: Mapping[str, float]) -> str | None:
        """Whether the support fits the physical domain of the parameter ``spec``: the problem,
        or None.

        Values of an integer parameter are rounded, so there the rounded ends of the support
        must be in the domain; otherwise each end must be inside it, an attained end inside a
        closed bound.
        """
        lo, hi, lo_closed, hi_closed = self.support(a)
        if spec.integer:
            if spec.contains(float(np.rint(lo))) and spec.contains(float(np.rint(hi))):
                return None
            return (f"support [{lo:g}, {hi:g}] rounds outside the domain {spec.domain} "
                    f"(an integer) [{spec.unit}]")
        if (_endpoint_ok(lo, lo_closed, spec.low, spec.low_open, "low")
                and _endpoint_ok(hi, hi_closed, spec.high, spec.high_open, "high")):
            return None
        interval = f"{'[' if lo_closed else '('}{lo:g}, {hi:g}{']' if hi_closed else ')'}"
        msg = (f"support {interval} of {self.name} leaves the physical domain {spec.domain} "
               f"[{spec.unit}]")
        if self.unbounded:
            msg += (f"; {self.name} is unbounded there, use truncnorm with low and high inside "
                    f"{spec.domain}")
        return msg


def _endpoint_ok(x: float, closed: bool, bound: float, bound_open: bool, side: str) -> bool:
    """Whether the end ``x`` of a support (attained if ``closed``) lies inside a domain bound."""
    if side == "low":
        return x > bound or (x == bound and not (closed and bound_open))
    return x < bound or (x == bound and not (closed and bound_open))


class BoundedFamily(Family):
    """A family with bounds ``low`` < ``high`` among its arguments, values clipped into them."""

    def check(self, a):
        problem = super().check(a)
        if problem:
            return problem
        lo, hi = a["low"], a["high"]
        if not lo < hi:
            what = "empty" if lo == hi else "reversed"
            return f"{what} bounds: low = {lo:g} must be smaller than high = {hi:g}"
        if not (math.isfinite(lo) and math.isfinite(hi)) and "low" not in self.infinite:
            return f"bounds must be finite for {self.name}, got [{lo:g}, {hi:g}]"
        return None

    def ppf(self, a, u, frozen=None):
        x = super().ppf(a, u, frozen)
        # scipy's inverse CDFs can round one unit in the last place past a bound
        return np.clip(x, float(a["low"]), float(a["high"]))


def _positive(a: Mapping[str, float], key: str, what: str) -> str | None:
    """The problem if argument ``key`` is not > 0 (``what``: "scale" or "shape")."""
    if not a[key] > 0:
        return f"non-positive {what}: {key} = {a[key]:g} must be > 0"
    return None


def register(cls: type[Family]) -> type[Family]:
    """Class decorator: add a family to :data:`DISTRIBUTIONS` (one instance of ``cls``).

    Returns
    -------
    type
        ``cls``, unchanged.

    Raises
    ------
    sfuq.errors.SfuqError
        If ``cls`` is not a :class:`Family`, its name is not a lower-case identifier or is
        taken, or its arguments are not a tuple of distinct identifiers (none of them ``dist``,
        ``unit``, ``source`` or ``note``).
    """
    if not (isinstance(cls, type) and issubclass(cls, Family)):
        raise SfuqError(f"{cls!r} is not a subclass of sfuq.priors.Family")
    name = getattr(cls, "name", None)
    if not (isinstance(name, str) and name.isidentifier() and name == name.lower()):
        raise SfuqError(f"family {cls.__name__}: name must be a lower-case identifier, "
                        f"got {name!r}")
    if name in DISTRIBUTIONS:
        raise SfuqError(f"distribution family {name!r} is already registered "
                        f"({DISTRIBUTIONS[name]!r})")
    args = getattr(cls, "args", None)
    if not (isinstance(args, tuple) and all(isinstance(k, str) and k.isidentifier()
                                            for k in args) and len(set(args)) == len(args)):
        raise SfuqError(f"family {name!r}: args must be a tuple of distinct names, got {args!r}")
    reserved = [k for k in args if k in ("dist", "unit", "source", "note")]
    if reserved:
        raise SfuqError(f"family {name!r}: argument {reserved[0]!r} is a key of every prior "
                        "table, not an argument")
    if not isinstance(getattr(cls, "description", None), str):
        raise SfuqError(f"family {name!r}: description must be a string (what the arguments "
                        "mean)")
    DISTRIBUTIONS[name] = cls()
    return cls


def unregister(name: str) -> Family:
    """Remove a family from :data:`DISTRIBUTIONS` (for tests and plug-ins) and return it.

    Raises
    ------
    sfuq.errors.SfuqError
        If no family of that name is registered.
    """
    try:
        return DISTRIBUTIONS.pop(name)
    except KeyError:
        raise SfuqError(f"no distribution family {name!r} is registered") from None


def family(dist: str) -> Family:
    """The registered family called ``dist``.

    Raises
    ------
    sfuq.errors.SfuqError
        If there is none (the message lists the registered families).
    """
    try:
        return DISTRIBUTIONS[dist]
    except (KeyError, TypeError):
        raise SfuqError(f"unknown distribution {dist!r}; valid distributions are: "
                        f"{', '.join(DISTRIBUTIONS)}") from None


def support(dist: str, a: Mapping[str, float]) -> tuple[float, float, bool, bool]:
    """The support of distribution ``dist`` with arguments ``a``: (low, high, whether low is
    attained, whether high is), in the parameter's unit (:meth:`Family.support`)."""
    return family(dist).support(a)


def freeze(dist: str, a: Mapping[str, float]):
    """The frozen :mod:`scipy.stats` distribution of ``dist`` with arguments ``a`` (None for
    ``fixed``); the arguments must have passed :func:`check_args` (:meth:`Family.frozen`)."""
    return family(dist).frozen(a)


def check_args(dist: str, a: Mapping[str, float]) -> str | None:
    """The problem with the arguments of a distribution, or None (:meth:`Family.check`)."""
    return family(dist).check(a)


# ---------------------------------------------------------------------------------------------
# The families


@register
class Uniform(BoundedFamily):
    """Uniform on [low, high]."""

    name = "uniform"
    args = ("low", "high")
    description = "uniform on [low, high]"

    def frozen(self, a):
        return stats.uniform(loc=a["low"], scale=a["high"] - a["low"])


@register
class LogUniform(BoundedFamily):
    """Log-uniform on [low, high]: the logarithm is uniform."""

    name = "loguniform"
    args = ("low", "high")
    description = "log-uniform on [low, high], 0 < low < high"

    def check(self, a):
        problem = super().check(a)
        if problem is None and not a["low"] > 0:
            return f"loguniform needs low > 0, got low = {a['low']:g}"
        return problem

    def frozen(self, a):
        return stats.loguniform(a["low"], a["high"])


@register
class Normal(Family):
    """Normal with mean and standard deviation (unbounded)."""

    name = "normal"
    args = ("mean", "std")
    description = "normal (unbounded; only for unbounded parameters)"
    unbounded = True

    def check(self, a):
        return super().check(a) or _positive(a, "std", "scale")

    def support(self, a):
        return -math.inf, math.inf, False, False

    def frozen(self, a):
        return stats.norm(loc=a["mean"], scale=a["std"])


@register
class TruncNormal(BoundedFamily):
    """Normal(mean, std) truncated to [low, high]; either bound may be infinite."""

    name = "truncnorm"
    args = ("mean", "std", "low", "high")
    description = "normal(mean, std) truncated to [low, high]"
    infinite = ("low", "high")

    def check(self, a):
        return super().check(a) or _positive(a, "std", "scale")

    def frozen(self, a):
        m, s = a["mean"], a["std"]
        return stats.truncnorm((a["low"] - m) / s, (a["high"] - m) / s, loc=m, scale=s)


@register
class LogNormal(Family):
    """exp(N(log(median), sigma^2)), on (0, inf)."""

    name = "lognormal"
    args = ("median", "sigma")
    description = "exp(N(log(median), sigma^2)); support (0, inf)"
    units = {"sigma": "-"}
    unbounded = True

    def check(self, a):
        return (super().check(a) or _positive(a, "sigma", "scale")
                or _positive(a, "median", "scale"))

    def support(self, a):
        return 0.0, math.inf, False, False

    def frozen(self, a):
        return stats.lognorm(s=a["sigma"], scale=a["median"])


@register
class Triangular(BoundedFamily):
    """Triangular on [low, high] with its peak at mode."""

    name = "triangular"
    args = ("low", "mode", "high")
    description = "triangular on [low, high] peaking at mode"

    def check(self, a):
        problem = super().check(a)
        if problem is None and not a["low"] <= a["mode"] <= a["high"]:
            return (f"mode = {a['mode']:g} must lie in [low, high] = [{a['low']:g}, "
                    f"{a['high']:g}]")
        return problem

    def frozen(self, a):
        width = a["high"] - a["low"]
        return stats.triang((a["mode"] - a["low"]) / width, loc=a["low"], scale=width)


@register
class Beta(BoundedFamily):
    """Beta(a, b) scaled from [0, 1] to [low, high]."""

    name = "beta"
    args = ("a", "b", "low", "high")
    description = "beta(a, b) scaled to [low, high]"
    units = {"a": "-", "b": "-"}

    def check(self, a):
        return super().check(a) or _positive(a, "a", "shape") or _positive(a, "b", "shape")

    def frozen(self, a):
        return stats.beta(a["a"], a["b"], loc=a["low"], scale=a["high"] - a["low"])


@register
class Fixed(Family):
    """A constant: the parameter is set to ``value`` and not sampled."""

    name = "fixed"
    args = ("value",)
    description = "a constant"
    sampled = False

    def support(self, a):
        return a["value"], a["value"], True, True

    def ppf(self, a, u, frozen=None):
        return np.full(np.shape(u), float(a["value"]))

    def mean(self, a, frozen=None):
        return float(a["value"])

    def domain_problem(self, spec, a):
        value = a["value"]
        if not bool(spec.contains(value)):
            kind = " (an integer)" if spec.integer else ""
            return f"value {value:g} is outside the domain {spec.domain}{kind} [{spec.unit}]"
        return None
