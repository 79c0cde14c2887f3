"""Typed access to one table of a TOML input file, with errors naming the file and the key.

:class:`TableReader` is how every table of a study file is read: the top level and
``[execution]`` by :mod:`sfuq.study`, each run's table by its run kind (:mod:`sfuq.runs`), the
output tables by :mod:`sfuq.outputs`. It refuses unknown keys at once (listing the valid ones)
and reads each value with a check of its type and range; every problem is an
:class:`sfuq.errors.InputFileError` naming the file, the key (``prefix.key``) and the problem.

Planet masses are in Earth masses and pressures in bar, as everywhere at the edges of sfuq.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NoReturn

from .conventions import RULES, WEIGHT_TOL
from .errors import InputFileError

__all__ = ["TableReader", "check_values"]


class TableReader:
    """Typed access to one table of an input file.

    Parameters
    ----------
    path : pathlib.Path
        The file (named in every error).
    table : mapping
        The parsed table; anything else is refused ("expected a table").
    prefix : str
        The table's name in errors, e.g. ``"map"`` or ``"sobol.outputs[2]"`` (``""``: the top
        level).
    allowed : tuple of str
        The keys the table accepts; any other is refused with the list of valid keys.

    Raises
    ------
    sfuq.errors.InputFileError
        If ``table`` is not a table or holds a key not in ``allowed``.
    """

    def __init__(self, path: Path, table: Any, prefix: str, allowed: tuple[str, ...]):
        self.path = path
        self.prefix = prefix
        if not isinstance(table, Mapping):
            raise InputFileError(path, prefix or None, f"expected a table, got {table!r}")
        self.table = table
        unknown = [k for k in table if k not in allowed]
        if unknown:
            raise InputFileError(
                path, self.key(unknown[0]),
                f"unknown key; valid keys{' of [' + prefix + ']' if prefix else ''} are: "
                f"{', '.join(allowed)}",
            )

    def key(self, k: str) -> str:
        """The full name of key ``k`` (``prefix.k``), as errors name it."""
        return f"{self.prefix}.{k}" if self.prefix else k

    def fail(self, k: str, problem: str) -> NoReturn:
        """Raise :class:`sfuq.errors.InputFileError` for key ``k``."""
        raise InputFileError(self.path, self.key(k), problem)

    def has(self, k: str) -> bool:
        """Whether the table gives key ``k``."""
        return k in self.table

    def get(self, k: str, default: Any = ...):
        """The raw value of ``k``; without ``default`` the key is required."""
        if k not in self.table:
            if default is ...:
                self.fail(k, "missing (required)")
            return default
        return self.table[k]

    def integer(self, k: str, default: Any = ..., minimum: int | None = None) -> int:
        """An integer (not a boolean), at least ``minimum`` when given."""
        v = self.get(k, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(k, f"expected an integer, got {v!r}")
        if minimum is not None and v < minimum:
            self.fail(k, f"must be >= {minimum}, got {v}")
        return v

    def ruled(self, k: str, default: Any = ..., rule: str | None = None):
        """The value of ``k`` checked by ``RULES[rule or k]`` (:data:`sfuq.conventions.RULES`),
        the rule the command-line option of the same name is checked by."""
        spec = RULES[rule or k]
        v = (self.integer(k, default) if spec.kind == "integer"
             else self.number(k, self.get(k, default)))
        problem = spec.problem(v)
        if problem is not None:
            self.fail(k, problem)
        return v

    def boolean(self, k: str, default: Any = ...) -> bool:
        """``true`` or ``false``."""
        v = self.get(k, default)
        if not isinstance(v, bool):
            self.fail(k, f"expected true or false, got {v!r}")
        return v

    def string(self, k: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        """A string, one of ``choices`` when given."""
        v = self.get(k, default)
        if not isinstance(v, str):
            self.fail(k, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            self.fail(k, f"{v!r} is not one of: {', '.join(choices)}")
        return v

    def weights(self, k: str, n: int, per: str) -> tuple[float, ...]:
        """Weights of ``n`` alternatives (one ``per`` choice or form) [-]: numbers in (0, 1]
        that sum to 1 within :data:`sfuq.conventions.WEIGHT_TOL` (as given: not
        renormalized)."""
        w = self.get(k)
        if (not isinstance(w, list) or len(w) != n
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in w)):
            self.fail(k, f"expected {n} numbers, one per {per}, got {w!r}")
        if not all(math.isfinite(x) and 0 < x <= 1 for x in w):
            self.fail(k, f"each weight must be a number in (0, 1], got {w!r}")
        if abs(math.fsum(w) - 1.0) > WEIGHT_TOL:
            self.fail(k, f"the weights must sum to 1 (within {WEIGHT_TOL:g}), they sum to "
                      f"{math.fsum(w)!r}")
        return tuple(float(x) for x in w)

    def number(self, k: str, v: Any) -> float:
        """``v`` (a value of key ``k``) as a finite float."""
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(k, f"expected a finite number, got {v!r}")
        return float(v)

    def numbers(self, k: str, default: Any = ..., positive: bool = False,
                allow_empty: bool = False) -> tuple[float, ...]:
        """A list of finite numbers: planet masses (``positive``, each > 0 [Earth masses]) or
        pressures (each >= 0 [bar]); non-empty unless ``allow_empty``."""
        v = self.get(k, default)
        if not isinstance(v, list):
            self.fail(k, f"expected a list of numbers, got {v!r}")
        if not v and not allow_empty:
            self.fail(k, "empty list: give at least one value")
        out = tuple(self.number(k, x) for x in v)
        check_values(self, k, out, positive)
        return out


def check_values(r: TableReader, k: str, values: Iterable[float], positive: bool) -> None:
    """Refuse a planet mass <= 0 [Earth masses] (``positive``) or a pressure < 0 [bar] in
    ``values`` (read from key ``k`` of ``r``)."""
    what = "planet mass" if positive else "surface pressure"
    for x in values:
        if positive and not x > 0:
            r.fail(k, f"non-positive {what} {x:g}: masses must be > 0 [Earth masses]")
        if not positive and x < 0:
            r.fail(k, f"negative {what} {x:g}: pressures must be >= 0 [bar]")
