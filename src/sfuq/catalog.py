"""Planet catalogs: the NASA Exoplanet Archive's Planetary Systems Composite Parameters CSV.

The archive (https://exoplanetarchive.ipac.caltech.edu, table ``pscomppars``) writes its CSV
downloads as leading ``#`` comment lines, one header row and one row per planet;
:func:`read_catalog` reads such a file unchanged. Columns used (every other one is ignored):

- ``pl_name``: the planet's name (required; each planet once);
- ``pl_bmasse``: mass [Earth masses] (required column; a planet with an empty value is skipped);
- ``pl_bmasseerr1``, ``pl_bmasseerr2``: its upper error (>= 0) and lower error (<= 0, as the
  archive stores it) [Earth masses]; an empty error means no error on that side;
- ``pl_bmassprov``: the mass provenance (required): ``Mass`` or ``Msin(i)/sin(i)`` (true
  masses), ``Msini`` (a minimum mass) or ``M-R relationship`` (inferred from the radius);
- ``pl_rade``, ``pl_radeerr1``, ``pl_radeerr2``: radius and errors [Earth radii]; an empty
  radius means none measured (a ``[planets]`` run then draws one from a mass-radius relation,
  or takes the model's R = R_E mu^beta: its ``radius`` key);
- ``pl_bmasselim``, ``pl_radelim`` (optional): limit flags, 0 for a value, 1 or -1 for an upper
  or lower limit; a planet whose mass is a limit is skipped, a radius that is a limit is not
  used;
- ``pl_rade_reflink`` (optional): where the radius comes from; the archive fills radii it does
  not have from the mass with a mass-radius relation and marks them "Calculated Value": such a
  radius is not a measurement and is not used (flag ``radius_calculated``);
- ``pl_refname`` (optional; else ``pl_bmasse_reflink``): the reference, HTML tags removed.

A value that is not a number, not finite or outside its range stops the reading with a
one-line :class:`sfuq.errors.InputFileError` naming the file, the line, the planet and the
column; a planet without a usable mass (none, or only a limit) is not an error: it is returned in
:attr:`Catalog.skipped` with the reason, never dropped silently.

How a row is read (the physics is in :mod:`sfuq.measurements`):

- masses and radii become positive-truncated split normals, independent of each other;
- a minimum mass (``Msini``) of a planet without a measured radius becomes a true mass with an
  isotropic orientation; a ``Msini`` planet *with* a measured radius transits, so sin i is
  within a few parts in 10^3 of 1 and its minimum mass is taken as its mass (flag
  ``msini_transiting``). Keep ``pl_rade_reflink`` in an archive download (it is there by
  default): without it a radius calculated by the archive cannot be told from a measured one;
- Earth radii are taken to be the model's R_E = 6371 km (mean radius). Exoplanet radii are
  usually quoted in equatorial Earth radii (6378.1 km, IAU 2015 Resolution B3), 0.11% larger;
  that is below every radius error of the shipped catalog and moves g by 0.2%.

Flags (:data:`FLAGS`) travel with the planet into every result: ``large_radius`` and
``low_density`` mark it as probably volatile-rich (for the reader; what decides is the
composition screen of a ``[planets]`` run, draw by draw: :mod:`sfuq.runs.planets`),
``mass_from_radius`` a mass that was not measured, ``msini_transiting``, ``radius_calculated``
and ``radius_limit`` the choices above.
"""

from __future__ import annotations

import csv
import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .errors import InputFileError
from .inputfiles import MAX_CATALOG_BYTES, read_input
from .measurements import (
    LOW_DENSITY_PROBABILITY,
    ROCKY_RADIUS_MAX,
    Measurement,
    low_density_probability,
)

__all__ = ["MAX_CATALOG_ROWS", "PROVENANCES", "FLAGS", "VOLATILE_FLAGS", "Planet",
           "SkippedPlanet", "Catalog", "read_catalog"]

MAX_CATALOG_ROWS = 100_000
"""Most planet rows a catalog may hold, checked before any row is read into a planet (the
archive lists about six thousand confirmed planets)."""

PROVENANCES = {
    "Mass": "measured mass",
    "Msin(i)/sin(i)": "measured mass (minimum mass and inclination)",
    "Msini": "minimum mass m sin i",
    "M-R relationship": "mass inferred from the radius with a mass-radius relation",
}
"""Mass provenances of the archive (``pl_bmassprov``) and what each means."""

FLAGS = {
    "large_radius": f"radius above {ROCKY_RADIUS_MAX:g} Earth radii: probably volatile-rich "
                    "(Rogers 2015)",
    "low_density": "less dense than an Earth-like rock at one sigma (Zeng et al. 2016): "
                   "probably volatile-rich, unless poorer in iron than Earth",
    "mass_from_radius": "mass inferred from the radius, not measured",
    "msini_transiting": "minimum mass of a transiting planet, taken as its mass (sin i ~ 1)",
    "radius_calculated": "radius calculated by the archive from the mass, not measured: the "
                         "run's radius rule is used",
    "radius_limit": "radius given only as a limit: the run's radius rule is used",
}
"""Flags a planet can carry, and what each means."""
VOLATILE_FLAGS = ("large_radius", "low_density")
"""The flags that mark a planet as probably volatile-rich."""

_COLUMNS = ("pl_name", "pl_bmasse", "pl_bmasseerr1", "pl_bmasseerr2", "pl_bmassprov",
            "pl_rade", "pl_radeerr1", "pl_radeerr2", "pl_bmasselim", "pl_radelim", "pl_refname",
            "pl_bmasse_reflink", "pl_rade_reflink")
_REQUIRED = ("pl_name", "pl_bmasse", "pl_bmassprov")
_TAG = re.compile(r"<[^>]*>")
_CALCULATED = re.compile(r"calculated[ _]value", re.IGNORECASE)


@dataclass(frozen=True)
class Planet:
    """One planet of a catalog.

    Attributes
    ----------
    name : str
        ``pl_name``.
    mass : Measurement
        The catalog mass [Earth masses]: the minimum mass m sin i when :attr:`minimum_mass`.
    mass_provenance : str
        A key of :data:`PROVENANCES`.
    radius : Measurement or None
        The measured radius [Earth radii]; None: none measured.
    reference : str
        Where the values come from (``pl_refname`` or ``pl_bmasse_reflink``, as plain text).
    line : int
        Line of the row in the file (1 = the first line).
    flags : tuple of str
        Keys of :data:`FLAGS`.
    low_density_probability : float or None
        P(less dense than an Earth-like rock) [-] under the measurement model; None without a
        measured radius or with a mass inferred from the radius.
    """

    name: str
    mass: Measurement
    mass_provenance: str
    radius: Measurement | None
    reference: str
    line: int
    flags: tuple[str, ...]
    low_density_probability: float | None

    @property
    def minimum_mass(self) -> bool:
        """The mass is m sin i and the true mass is drawn with an isotropic inclination."""
        return self.mass_provenance == "Msini" and self.radius is None

    @property
    def volatile_rich(self) -> bool:
        """Flagged as probably volatile-rich (``large_radius`` or ``low_density``)."""
        return any(f in VOLATILE_FLAGS for f in self.flags)


@dataclass(frozen=True)
class SkippedPlanet:
    """A catalog row that gives no usable mass: ``name``, ``line`` (in the file) and ``reason``."""

    name: str
    line: int
    reason: str


@dataclass(frozen=True)
class Catalog:
    """A planet catalog read by :func:`read_catalog`.

    Attributes
    ----------
    path : str
        The file.
    sha256 : str
        SHA-256 of the file's bytes (hex), for manifests.
    planets : tuple of Planet
        In file order.
    skipped : tuple of SkippedPlanet
        Rows without a usable mass, in file order.
    """

    path: str
    sha256: str
    planets: tuple[Planet, ...]
    skipped: tuple[SkippedPlanet, ...]

    def __len__(self) -> int:
        return len(self.planets)

    def __iter__(self):
        return iter(self.planets)

    def __getitem__(self, name: str) -> Planet:
        for p in self.planets:
            if p.name == name:
                return p
        raise KeyError(f"{name!r} is not a planet of {self.path}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.planets)

    def to_frame(self) -> pd.DataFrame:
        """One row per planet: ``pl_name``, mass and its errors [Earth masses], provenance,
        radius and its errors [Earth radii] (NaN: the model's radius), ``minimum_mass``,
        ``flags`` (comma-separated), ``volatile_rich``, ``low_density_probability``,
        ``reference`` and ``line``."""
        nan = math.nan
        rows = [{
            "pl_name": p.name, "mass": p.mass.value, "mass_err_plus": p.mass.err_plus,
            "mass_err_minus": p.mass.err_minus, "mass_provenance": p.mass_provenance,
            "radius": p.radius.value if p.radius else nan,
            "radius_err_plus": p.radius.err_plus if p.radius else nan,
            "radius_err_minus": p.radius.err_minus if p.radius else nan,
            "minimum_mass": p.minimum_mass, "flags": ",".join(p.flags),
            "volatile_rich": p.volatile_rich,
            "low_density_probability": (nan if p.low_density_probability is None
                                        else p.low_density_probability),
            "reference": p.reference, "line": p.line,
        } for p in self.planets]
        return pd.DataFrame(rows, columns=[
            "pl_name", "mass", "mass_err_plus", "mass_err_minus", "mass_provenance", "radius",
            "radius_err_plus", "radius_err_minus", "minimum_mass", "flags", "volatile_rich",
            "low_density_probability", "reference", "line"])

    def skipped_frame(self) -> pd.DataFrame:
        """One row per skipped planet: ``pl_name``, ``line``, ``reason``."""
        return pd.DataFrame([{"pl_name": s.name, "line": s.line, "reason": s.reason}
                             for s in self.skipped], columns=["pl_name", "line", "reason"])


class _Row:
    """One data row: its fields by column, and errors that name the file, line and planet."""

    def __init__(self, path, line, fields, index):
        self.path, self.line, self.fields, self.index = path, line, fields, index
        self.name = self.text("pl_name") if "pl_name" in index else ""

    def fail(self, column, problem):
        who = f" ({self.name})" if self.name else ""
        raise InputFileError(self.path, f"line {self.line}{who}, column {column}", problem)

    def text(self, column) -> str:
        """The stripped field, "" when the column is absent."""
        i = self.index.get(column)
        return "" if i is None else self.fields[i].strip()

    def number(self, column, unit):
        """The field as a finite float, or None when empty."""
        s = self.text(column)
        if s == "":
            return None
        try:
            x = float(s)
        except ValueError:
            x = math.nan
        if not math.isfinite(x):
            self.fail(column, f"expected a finite number [{unit}], got {s!r}")
        return x

    def limit_flag(self, column) -> int:
        x = self.number(column, "-")
        if x is None:
            return 0
        if x not in (-1.0, 0.0, 1.0):
            self.fail(column, "must be 0, 1 or -1 (a value, an upper or a lower limit), got "
                              f"{self.text(column)}")
        return int(x)

    def measurement(self, value_col, plus_col, minus_col, unit) -> Measurement | None:
        """The value with its errors, or None when the value is empty."""
        value = self.number(value_col, unit)
        if value is None:
            return None
        if value <= 0.0:
            self.fail(value_col, f"must be > 0 [{unit}], got {self.text(value_col)}")
        plus = self.number(plus_col, unit)
        if plus is not None and plus < 0.0:
            self.fail(plus_col, f"must be >= 0 [{unit}] (the upper error), got "
                                f"{self.text(plus_col)}")
        minus = self.number(minus_col, unit)
        if minus is not None and minus > 0.0:
            self.fail(minus_col, f"must be <= 0 [{unit}] (the archive stores the lower error "
                                 f"as a negative number), got {self.text(minus_col)}")
        return Measurement(value, 0.0 if plus is None else plus,
                           0.0 if minus is None else -minus)


def _decode(path: Path) -> tuple[str, str]:
    data = read_input(path, "catalog", MAX_CATALOG_BYTES)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputFileError(path, None, f"not a UTF-8 text file ({exc.reason} at byte "
                                         f"{exc.start})") from None
    return text, hashlib.sha256(data).hexdigest()


def _split(path, line_no, line) -> list[str]:
    try:
        return next(csv.reader([line], strict=True))
    except csv.Error as exc:
        raise InputFileError(path, f"line {line_no}", f"not a valid CSV row ({exc})") from None


def read_catalog(path) -> Catalog:
    """Read a planet catalog in the archive's Planetary Systems Composite Parameters format.

    Parameters
    ----------
    path : str or Path
        A CSV file: ``#`` comment lines (anywhere; the archive writes them first), blank lines,
        one header row, one row per planet (a quoted field may not span lines). See the module
        docstring for the columns.

    Returns
    -------
    Catalog
        The planets (with flags), the skipped rows with their reasons, and the file's SHA-256.

    Raises
    ------
    InputFileError
        For a missing or unreadable file, a missing column, a row of the wrong length, a value
        that is not a finite number or is outside its range, an unknown mass provenance or a
        planet listed twice: one line naming the file, the line (and planet) and the column.
    """
    path = Path(path)
    text, digest = _decode(path)
    lines = [(i, s) for i, s in enumerate(text.splitlines(), start=1)
             if s.strip() and not s.lstrip().startswith("#")]
    if not lines:
        raise InputFileError(path, None, "no header row (the file has only comments or is "
                                         "empty)")
    header_line, header_text = lines[0]
    header = [h.strip() for h in _split(path, header_line, header_text)]
    index: dict[str, int] = {}
    for i, h in enumerate(header):
        if h in _COLUMNS and h in index:
            raise InputFileError(path, f"line {header_line}, column {h}",
                                 "appears twice in the header")
        index.setdefault(h, i)
    for col in _REQUIRED:
        if col not in index:
            raise InputFileError(path, f"line {header_line}, column {col}",
                                 "missing from the header (the archive's Planetary Systems "
                                 "Composite Parameters columns are expected)")
    if len(lines) == 1:
        raise InputFileError(path, None, "no planet rows after the header")
    if len(lines) - 1 > MAX_CATALOG_ROWS:
        raise InputFileError(path, None, f"{len(lines) - 1} planet rows, more than the "
                             f"{MAX_CATALOG_ROWS} a catalog may hold (every planet gets its own "
                             "sample): split it into several catalogs")

    planets, skipped, seen = [], [], {}
    for line_no, line in lines[1:]:
        fields = _split(path, line_no, line)
        row = _Row(path, line_no, fields + [""] * max(0, len(header) - len(fields)), index)
        if len(fields) != len(header):
            row.fail("(all)", f"the row has {len(fields)} fields, the header {len(header)}")
        if not row.name:
            row.fail("pl_name", "empty (every row needs a planet name)")
        if row.name in seen:
            row.fail("pl_name", f"{row.name!r} is also on line {seen[row.name]}; list each "
                                "planet once")
        seen[row.name] = line_no
        planet = _planet(row)
        if isinstance(planet, SkippedPlanet):
            skipped.append(planet)
        else:
            planets.append(planet)
    return Catalog(path=str(path), sha256=digest, planets=tuple(planets),
                   skipped=tuple(skipped))


def _planet(row: _Row) -> Planet | SkippedPlanet:
    """A row as a Planet, or as a SkippedPlanet when it has no usable mass."""
    mass_limit = row.limit_flag("pl_bmasselim")
    mass = row.measurement("pl_bmasse", "pl_bmasseerr1", "pl_bmasseerr2", "Earth masses")
    radius_limit = row.limit_flag("pl_radelim")
    radius = row.measurement("pl_rade", "pl_radeerr1", "pl_radeerr2", "Earth radii")
    if mass is None:
        return SkippedPlanet(row.name, row.line, "no mass (pl_bmasse is empty)")
    if mass_limit:
        kind = "an upper" if mass_limit == 1 else "a lower"
        return SkippedPlanet(row.name, row.line, f"the mass is only {kind} limit "
                                                 f"(pl_bmasselim = {mass_limit})")
    provenance = row.text("pl_bmassprov")
    if provenance not in PROVENANCES:
        got = repr(provenance) if provenance else "empty"
        row.fail("pl_bmassprov", f"must be one of {', '.join(PROVENANCES)}; got {got}")
    flags = []
    if radius is not None and radius_limit:
        radius = None
        flags.append("radius_limit")
    elif radius is not None and _CALCULATED.search(row.text("pl_rade_reflink")):
        radius = None
        flags.append("radius_calculated")
    p_low = None
    if radius is not None:
        if radius.value > ROCKY_RADIUS_MAX:
            flags.append("large_radius")
        if provenance == "M-R relationship":
            flags.append("mass_from_radius")
        else:
            p_low = low_density_probability(mass, radius)
            if p_low >= LOW_DENSITY_PROBABILITY:
                flags.append("low_density")
        if provenance == "Msini":
            flags.append("msini_transiting")
    elif provenance == "M-R relationship":
        flags.append("mass_from_radius")
    reference = _TAG.sub("", row.text("pl_refname") or row.text("pl_bmasse_reflink")).strip()
    return Planet(name=row.name, mass=mass, mass_provenance=provenance, radius=radius,
                  reference=reference, line=row.line, flags=tuple(flags),
                  low_density_probability=p_low)
