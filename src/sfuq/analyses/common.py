"""Number formatting and manifest look-ups shared by the report's sections."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..outputs import SOBOL_OUTPUTS, OutputSpec, as_float
from ..params import Params
from ..stats.differences import mover_difference
from .base import Option

__all__ = ["fmt", "pm", "sig", "slug", "prose", "ceiling_search", "deterministic_ceilings",
           "ceiling_clip", "out_of_range", "nonfinite_option", "shared_values", "leader_lines",
           "side_by_side", "compare_by_model"]


def nonfinite_option(key: str, run: str, outputs_of, meaning: str):
    """The ``[analyses]`` key ``key``: a table of output name = ``"error"`` or
    ``"clip:<number>"``, the non-finite rule of each output of run ``run`` overriding the
    output's own.

    Parameters
    ----------
    outputs_of : callable
        ``outputs_of(config) -> list of str``: the output names of the run's configuration.
    """
    allowed = "a table of output name = \"error\" or \"clip:<number>\""

    def parse(r, runs: dict) -> dict[str, str]:
        raw = r.get(key)
        if not isinstance(raw, dict):
            r.fail(key, f"expected {allowed}, got {raw!r}")
        cfg = runs.get(run)
        names = list(outputs_of(cfg)) if cfg is not None else []
        rules = {}
        for name, rule in raw.items():
            where = f"{key}.{name}"
            if name not in names:
                r.fail(where, f"not an output of the [{run}] run; its outputs are: "
                       + (", ".join(names) or f"(no [{run}] run)"))
            ok = isinstance(rule, str) and (rule == "error" or (
                rule.startswith("clip:") and _finite_number(rule[5:])))
            if not ok:
                r.fail(where, f"expected \"error\" or \"clip:<number>\", got {rule!r}")
            rules[name] = rule
        return rules

    return Option(key, allowed, meaning, parse)


def shared_values(arrays) -> list[float]:
    """The values (e.g. pressures [bar]) every one of ``arrays`` holds, increasing."""
    shared = set(float(p) for p in arrays[0])
    for a in arrays[1:]:
        shared &= {float(p) for p in a}
    return sorted(shared)


def _finite_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def fmt(v: Any) -> str:
    """A table cell or a number in running text (4 significant digits, '-' for NaN)."""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v == 0:
            return "0"
        if abs(v) >= 1e5 or abs(v) < 1e-3:
            return f"{v:.3e}"
        return f"{v:.4g}"
    return str(v)


def pm(value: float, err: float) -> str:
    """``value ± err`` with the error to two significant digits and the value to match."""
    if not (math.isfinite(value) and math.isfinite(err)) or err <= 0:
        return f"{fmt(value)} ± {fmt(err)}"
    digits = max(0, 1 - int(math.floor(math.log10(err))))
    return f"{value:.{digits}f} ± {err:.{digits}f}"


def sig(v: float, digits: int = 3) -> str:
    """A mass for running text: ``digits`` significant figures."""
    if v is None or not math.isfinite(v):
        return fmt(v)
    return f"{v:#.{digits}g}".rstrip(".")


def slug(name: str) -> str:
    """A file-name-safe version of an output name."""
    return "".join(ch if ch.isalnum() else "_" for ch in name)


def prose(label: str) -> str:
    """A table description without its trailing unit, for running text."""
    return label.rsplit(" [", 1)[0] if label.endswith("]") else label


def ceiling_search(manifest: dict[str, Any]) -> tuple[list[float], float | None, str]:
    """(mass_range [Earth masses], tol [Earth masses] or None, where it came from)."""
    runs = manifest.get("runs") or {}
    for rec in (runs.get("ceiling") or {}, runs.get("sobol") or {}, runs.get("frontier") or {},
                manifest):
        search = rec.get("ceiling_search")
        if search and "mass_range" in search:
            return ([float(v) for v in search["mass_range"]],
                    float(search["tol"]) if "tol" in search else None, "the manifest")
    from ..envelope import CEILING_TOL, MASS_SEARCH_RANGE

    return ([float(v) for v in MASS_SEARCH_RANGE], float(CEILING_TOL),
            "the current sfuq.envelope (not recorded in the manifest)")


def deterministic_ceilings(values: dict[str, np.ndarray], pressures,
                           manifest: dict[str, Any]) -> np.ndarray:
    """Ceilings of a few fixed parameter sets, with the study's staging rule and search.

    Parameters
    ----------
    values : dict of str to array_like
        Parameter -> K values [the parameter's unit]; the parameters not named keep the
        paper's values.
    pressures : array_like
        P surface pressures [bar].
    manifest : dict
        The study's manifest: its ``staging`` and ``ceiling_search``.

    Returns
    -------
    numpy.ndarray
        Shape (P, K) [Earth masses]; ``inf`` above the search bound.
    """
    from ..envelope import ceiling

    (lo, hi), tol, _ = ceiling_search(manifest)
    params = Params(**{n: np.asarray(v, dtype=float)[None, :] for n, v in values.items()})
    kw = {"tol": tol} if tol else {}
    return ceiling(np.asarray(pressures, dtype=float)[:, None], params,
                   staging=str(manifest.get("staging") or "reliability"),
                   mass_range=(lo, hi), **kw).mass


def ceiling_clip(analyses: dict[str, Any], manifest: dict[str, Any] | None = None) -> float:
    """The value a censored ceiling takes in a Sobol' analysis [Earth masses]: the study's
    ``[analyses] ceiling_clip``, else the upper bound of the ceiling search."""
    if "ceiling_clip" in analyses:
        return float(analyses["ceiling_clip"])
    return ceiling_search(manifest or {})[0][1]


def out_of_range(index, conf) -> np.ndarray:
    """Whether a Sobol' index lies outside [-conf, 1 + conf] (conf its confidence half-width):
    an index that its own interval does not reconcile with [0, 1], so the estimate cannot be
    trusted (too few samples, or an output dominated by a cap). NaN (undefined) is not
    flagged."""
    i = np.asarray(index, dtype=float)
    c = np.nan_to_num(np.asarray(conf, dtype=float), nan=0.0)
    with np.errstate(invalid="ignore"):
        return (i < -c) | (i > 1.0 + c)


# --------------------------------------------------------------------------------------------
# Output values of a design, per chunk (the Sobol' and Shapley runs)


def _select(df: pd.DataFrame, spec: OutputSpec, table_name: str) -> pd.Series:
    need = ["sample", spec.column, "surface_pressure"]
    if spec.planet_mass is not None:
        need.append("planet_mass")
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise SfuqError(f"{table_name} table: column(s) {missing} missing for {spec.name}")
    mask = np.isclose(df["surface_pressure"].to_numpy(dtype=float), spec.surface_pressure,
                      rtol=1e-9, atol=0.0)
    where = f"surface_pressure = {spec.surface_pressure:g} bar"
    if spec.planet_mass is not None:
        mask &= np.isclose(df["planet_mass"].to_numpy(dtype=float), spec.planet_mass,
                           rtol=1e-9, atol=0.0)
        where += f", planet_mass = {spec.planet_mass:g} Earth masses"
    sel = df.loc[mask, ["sample", spec.column]]
    if sel.empty:
        have = sorted(df["surface_pressure"].unique().tolist())
        extra = ""
        if spec.planet_mass is not None:
            extra = f", planet masses {sorted(df['planet_mass'].unique().tolist())}"
        raise SfuqError(
            f"{spec.name}: no rows of the {table_name} table at {where} "
            f"(pressures {have}{extra})"
        )
    if sel["sample"].duplicated().any():
        dup = sel.loc[sel["sample"].duplicated(), "sample"].head(5).tolist()
        raise SfuqError(f"{spec.name}: samples {dup} appear more than once at {where}")
    s = sel.set_index("sample")[spec.column].sort_index()
    # no vehicle: NaN, and an infinite engine count like the demand
    s = pd.Series(as_float(spec.column, s), index=s.index)
    if spec.log10:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.log10(s)
    return s.rename(spec.name)


def sobol_outputs(
    points=None, ceilings=None, *, outputs=SOBOL_OUTPUTS, skip_missing: bool = False
) -> pd.DataFrame:
    """The Sobol' study's outputs, one row per design sample.

    Parameters
    ----------
    points : pandas.DataFrame, optional
        The "sobol" run's points table (``sample``, ``planet_mass`` [Earth masses],
        ``surface_pressure`` [bar], ``launch_mass`` [kg], ``engine_demand`` [-],
        ``drag_fraction`` [-], ...).
    ceilings : pandas.DataFrame, optional
        The "sobol" run's ceilings table (``sample``, ``surface_pressure``, ``ceiling``).
    outputs : sequence of OutputSpec
        What to extract; default :data:`SOBOL_OUTPUTS`.
    skip_missing : bool
        Leave out an output whose table or evaluation point is missing instead of raising; the
        reasons are in ``DataFrame.attrs["skipped"]`` (output name -> message).

    Returns
    -------
    pandas.DataFrame
        Index ``sample`` (sorted), one column per output [unit in :attr:`OutputSpec.label`].
        Non-finite values are kept (log10 of a zero or infinite launch mass is -inf or inf);
        :func:`sobol_indices` decides what to do with them.

    Raises
    ------
    SfuqError
        A needed table or evaluation point is missing, a sample repeats, or the outputs do not
        share the same samples.
    """
    tables = {"points": points, "ceilings": ceilings}
    cols = []
    skipped: dict[str, str] = {}
    for spec in outputs:
        try:
            df = tables.get(spec.table)
            if df is None:
                raise SfuqError(f"{spec.name}: the {spec.table} table is needed")
            cols.append(_select(df, spec, spec.table))
        except SfuqError as exc:
            if not skip_missing:
                raise
            skipped[spec.name] = str(exc)
    if not cols:
        out = pd.DataFrame(index=pd.Index([], name="sample"))
    else:
        if not all(c.index.equals(cols[0].index) for c in cols):
            raise SfuqError("Sobol outputs: the tables do not cover the same samples")
        out = pd.concat(cols, axis=1).sort_index()
    out.index.name = "sample"
    out.attrs["skipped"] = skipped
    return out


def _select_columns(columns: dict | None, spec: OutputSpec, table_name: str
                    ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_select` on a chunk's column dict: (samples, increasing; the output's values at
    them [its unit]), the same values and errors, without building a table."""
    if columns is None:
        raise SfuqError(f"{spec.name}: the {table_name} table is needed")
    need = ["sample", spec.column, "surface_pressure"]
    if spec.planet_mass is not None:
        need.append("planet_mass")
    missing = [c for c in need if c not in columns]
    if missing:
        raise SfuqError(f"{table_name} table: column(s) {missing} missing for {spec.name}")
    mask = np.isclose(np.asarray(columns["surface_pressure"], dtype=float),
                      spec.surface_pressure, rtol=1e-9, atol=0.0)
    if spec.planet_mass is not None:
        mask &= np.isclose(np.asarray(columns["planet_mass"], dtype=float), spec.planet_mass,
                           rtol=1e-9, atol=0.0)
    rows = np.flatnonzero(mask)
    sample = np.asarray(columns["sample"])[rows]
    order = np.argsort(sample, kind="stable")
    sample = sample[order]
    if rows.size == 0 or (sample.size > 1 and (sample[1:] == sample[:-1]).any()):
        # the error of the table path, word for word
        _select(pd.DataFrame({c: columns[c] for c in need}), spec, table_name)
    y = as_float(spec.column, columns[spec.column][rows[order]])
    if spec.log10:
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.log10(y)
    return sample.astype(np.int64), y


def reduce_outputs(columns: dict, specs, *, skip_missing: bool) -> dict[str, np.ndarray]:
    """The scalar outputs a design's analysis reads, for the design rows of one chunk.

    ``columns``: the chunk's tables (``points``, ``ceilings``) as column dicts; ``specs``: the
    run's output specifications (:class:`sfuq.outputs.OutputSpec`; see :func:`sobol_outputs`,
    whose values and errors these are, read from the columns without building tables).
    Returns ``sample``, ``values`` (rows x outputs, each in its own unit), ``names`` and the
    outputs skipped with why (``skipped_names``, ``skipped_why``).
    """
    names: list[str] = []
    samples: list[np.ndarray] = []
    values: list[np.ndarray] = []
    skipped: dict[str, str] = {}
    for spec in specs:
        try:
            s, y = _select_columns(columns.get(spec.table), spec, spec.table)
        except SfuqError as exc:
            if not skip_missing:
                raise
            skipped[spec.name] = str(exc)
            continue
        names.append(spec.name)
        samples.append(s)
        values.append(y)
    if samples and not all(np.array_equal(s, samples[0]) for s in samples):
        raise SfuqError("Sobol outputs: the tables do not cover the same samples")
    sample = samples[0] if samples else np.zeros(0, dtype=np.int64)
    # column by column in memory, as a table's values are: the stored reductions keep their
    # bytes (np.save records the memory order)
    table = (np.asfortranarray(np.column_stack(values), dtype=float) if values
             else np.zeros((0, 0), dtype=float))
    return {
        "sample": sample,
        "values": table.reshape(len(sample), len(names)),
        "names": np.array(names, dtype=str),
        "skipped_names": np.array(list(skipped), dtype=str),
        "skipped_why": np.array(list(skipped.values()), dtype=str),
    }


class OutputFold:
    """Merges :func:`reduce_outputs` parts: one table of the outputs by design row.

    With ``rows`` (the design's number of rows, from the run's record) every part is written
    into one table of that size as it comes, so the merge holds the outputs once; without it,
    the parts are concatenated and sorted."""

    def __init__(self, run: str, rows: int | None = None):
        self.run = run
        self.rows = rows
        self.samples: list[np.ndarray] = []
        self.values: list[np.ndarray] = []
        self.table: np.ndarray | None = None
        self.seen: np.ndarray | None = None
        self.names: list[str] | None = None
        self.skipped: dict[str, str] = {}

    def add(self, part: dict) -> None:
        n = [str(x) for x in part["names"]]
        if self.names is None:
            self.names = n
            self.skipped = dict(zip((str(x) for x in part["skipped_names"]),
                                    (str(x) for x in part["skipped_why"]), strict=True))
            if self.rows is not None:
                self.table = np.full((int(self.rows), len(n)), np.nan)
                self.seen = np.zeros(int(self.rows), dtype=bool)
        elif n != self.names:
            raise SfuqError(f"{self.run} run: chunks hold different outputs "
                            f"({self.names} vs {n})")
        s = np.asarray(part["sample"], dtype=np.int64)
        v = np.asarray(part["values"], dtype=float).reshape(-1, len(n))
        if self.table is None:
            self.samples.append(s)
            self.values.append(v)
            return
        if s.size and (s.min() < 0 or s.max() >= self.rows):
            raise SfuqError(f"{self.run} run: a chunk holds design rows outside 0 .. "
                            f"{self.rows - 1}")
        if self.seen[s].any() or np.unique(s).size != s.size:
            raise SfuqError(f"{self.run} run: design row(s) held by more than one chunk "
                            f"(e.g. {s[self.seen[s]][:3].tolist()})")
        self.table[s] = v
        self.seen[s] = True

    def frame(self):
        """The outputs (columns) by ``sample`` (sorted), ``attrs["skipped"]`` the outputs
        left out with why."""
        if self.names is None:
            raise SfuqError(f"{self.run} run: no chunk to merge")
        if self.table is not None:
            samples = np.flatnonzero(self.seen)
            values = self.table if samples.size == self.rows else self.table[samples]
        else:
            values, samples = np.concatenate(self.values), np.concatenate(self.samples)
            if samples.size > 1 and not np.all(samples[1:] > samples[:-1]):
                order = np.argsort(samples, kind="stable")
                values, samples = values[order], samples[order]
        self.values = self.samples = []
        out = pd.DataFrame(values, index=pd.Index(samples, name="sample"),
                           columns=self.names, copy=False)
        out.attrs["skipped"] = self.skipped
        return out


EXACT_LIMIT = 1 << 20
"""Largest number of samples of a run whose values the reductions keep exactly (the ceilings of
a ceiling run, the crossings of a map, ...); above it a report reads the histograms."""


def run_pressures(columns: dict, info: dict) -> np.ndarray:
    """The surface pressures [bar] of a run: its record's ``pressures`` grid, else the distinct
    pressures of the chunk's ``surface_pressure`` column."""
    grid = info.get("pressures")
    if grid is None:
        return np.unique(np.asarray(columns["surface_pressure"], dtype=float))
    return np.asarray(grid, dtype=float)


def exact_run(info: dict, n_rows: int) -> bool:
    """Whether a run is small enough (at most :data:`EXACT_LIMIT` samples; ``n_rows`` when its
    record does not say) for its reductions to keep every value."""
    samples = info.get("samples")
    return (samples if samples is not None else n_rows) <= EXACT_LIMIT


def nearest_1_bar(pressures) -> int:
    """Index of the surface pressure nearest 1 bar in log pressure (0 when none is positive):
    the pressure a report's summary quotes."""
    p = np.asarray(pressures, dtype=float)
    if not (p > 0).any():
        return 0
    return int(np.argmin(np.abs(np.log(np.maximum(p, 1e-12)))))


def leader_lines(t: pd.DataFrame, labels: list[str], what: str) -> list[str]:
    """Summary sentences of a comparison of rankings: per output, whether the leading parameter
    (rank 1 in the ``<label> rank`` columns of ``t``) is the same in every study."""
    lines = []
    same, changed = [], []
    for out, g in t.groupby("output", sort=False):
        tops = {}
        for lab in labels:
            col = f"{lab} rank"
            if col in g and (g[col] == 1).any():
                tops[lab] = g.loc[g[col] == 1, "parameter"].iloc[0]
        if len(tops) == len(labels) and len(set(tops.values())) == 1:
            same.append(f"{out} ({next(iter(tops.values()))})")
        elif tops:
            changed.append(f"{out}: " + ", ".join(f"{p} in {lab}" for lab, p in tops.items()))
    if changed:
        lines.append(f"The leading parameter (largest {what}) changes for " + "; ".join(changed)
                     + ".")
    if same:
        lines.append("The leading parameter is the same in every study for " + ", ".join(same)
                     + ".")
    return lines



def side_by_side(ctx, tables: dict[str, pd.DataFrame], keys: list[str], values: list[str],
                 differences: list[str], what: str) -> pd.DataFrame:
    """A comparison table: the rows every study's table has (the same ``keys``), each study's
    ``values`` as ``<label> <column>`` and, per other study, ``<label> - <baseline> <column>``
    of each of ``differences`` [the column's unit].

    Parameters
    ----------
    ctx : sfuq.analyses.base.CompareContext
        The rows only some studies have go to its ``left_out`` (as ``what``).
    tables : dict
        Study label -> its own report's table, the baseline first.
    keys, values, differences : list of str
        Columns identifying a row, set side by side, and differenced.
    what : str
        What a row is, plural ("planets"), for the line left out.
    """
    labels = list(tables)
    base = labels[0]
    t = None
    for lab, tab in tables.items():
        part = tab[keys + values].rename(columns={v: f"{lab} {v}" for v in values})
        t = part if t is None else t.merge(part, on=keys, how="inner")
    for lab, tab in tables.items():
        extra = len(tab) - len(tab.merge(t[keys], on=keys, how="inner"))
        if extra:
            ctx.left_out.append(f"{lab}: {extra} {what} (not in every study)")
    for lab in labels[1:]:
        for v in differences:
            with np.errstate(invalid="ignore"):
                t[f"{lab} - {base} {v}"] = t[f"{lab} {v}"] - t[f"{base} {v}"]
    return t.reset_index(drop=True)


# --------------------------------------------------------------------------------------------
# Comparison of the tables split by model choice (sfuq compare)

CHOICE_KEYS = ["choice", "model_value"]
"""The columns that name a block of a ``*_by_model`` table: the choice's key and its value
(the code may differ between studies that list the values in another order)."""


def _choice_values(t: pd.DataFrame) -> list[tuple[str, str]]:
    """The (choice, value) blocks of a ``*_by_model`` table, in its order."""
    return list(dict.fromkeys(zip(t["choice"].astype(str), t["model_value"].astype(str),
                                  strict=True)))


def with_choice(table: pd.DataFrame, choice: str, code: int, value: str) -> pd.DataFrame:
    """A copy of ``table`` with the columns ``choice``, ``model_code`` and ``model_value`` in
    front: the rows of one value of an uncertain model choice in a ``*_by_model`` table."""
    t = table.copy()
    t.insert(0, "model_value", value)
    t.insert(0, "model_code", code)
    t.insert(0, "choice", choice)
    return t


def compare_by_model(ctx, tables: dict[str, pd.DataFrame | None], *, name: str, what: str,
                     keys: list[str], values: list[str], differences: list[str],
                     movers: tuple = (), intro: str = "", max_shown: int | None = None,
                     own: str = "", shown: list[str] | None = None,
                     also: list[str] = ()) -> bool:
    """The comparison of one table split by model choice (a ``*_by_model`` table of each
    study's report), under a level-3 heading: for every (choice, value) that every study
    splits by, its rows side by side (:func:`side_by_side` on the keys ``choice``,
    ``model_value`` and ``keys``), the differences to the baseline of ``differences`` and,
    for each ``(estimate, low, high)`` of ``movers``, the MOVER interval of the estimate's
    difference from the two studies' limits (``<label> - <baseline> <low>``, ``... <high>``).

    Parameters
    ----------
    ctx : sfuq.analyses.base.CompareContext
    tables : dict
        Study label -> its ``*_by_model`` table (None or empty: the study has no split), the
        baseline first.
    name : str
        The comparison's table name (``<name>.csv``).
    what : str
        What is split, for the text ("the ceiling spread").
    keys, values, differences : list of str
        As for :func:`side_by_side` (the choice columns are added to ``keys``).
    movers : tuple of (str, str, str)
        Estimates with their limits whose differences get a MOVER interval.
    intro : str
        The paragraph's description of the columns (units).
    max_shown : int, optional
        Show only the rows where the first difference changes most (the CSV has all).
    own : str
        The name of the studies' own table, for the text (default ``name`` without
        ``_comparison``).
    shown : list of str, optional
        The estimates of ``differences`` shown in the report (default all; the CSV has all).
    also : list of str
        Columns of ``values`` shown per study before them, without a difference (e.g. the
        dominant parameter's name).

    Returns
    -------
    bool
        Whether a table was written. Nothing is written when no study has a split; when only
        one has, ``what`` is added to ``ctx.unsplit`` (the comparison says so once per pair
        of studies and lists it as left out; a context without it gets the heading and the
        note here); when the studies split by different choices, the text says so and the
        left-out list names what is not compared.
    """
    rep = ctx.rep
    split = {k: t for k, t in tables.items() if t is not None and len(t)}
    if not split:
        return False
    unsplit = getattr(ctx, "unsplit", None)
    if len(split) < 2 and unsplit is not None:  # one note per pair of studies, in the head
        (only,) = split
        rest = ", ".join(k for k in tables if k != only)
        unsplit.setdefault((only, rest, _blocks_text(split[only])), []).append(what)
        return False
    rep.heading(f"{what[0].upper()}{what[1:]} per model choice", 3)
    if len(split) < 2:
        (only,) = split
        rest = ", ".join(k for k in tables if k != only)
        rep.para(f"Only {only} splits {what} by model choice (its uncertain choices: "
                 + _blocks_text(split[only]) + f"); {rest} has none (every choice of its "
                 "model fixed, or no split stored), so the split is not compared (the pooled "
                 f"table above mixes the choices of {only} by their weights).")
        ctx.left_out.append(f"{what} per model choice (a split in {only} only)")
        return False
    shared, note = _shared_blocks(ctx, tables, split, what)
    if not shared:
        rep.para(note.strip())
        return False
    keep = {k: t[[b in shared for b in zip(t["choice"].astype(str),
                                             t["model_value"].astype(str), strict=True)]]
            for k, t in split.items()}
    t = side_by_side(ctx, keep, CHOICE_KEYS + list(keys), list(values), list(differences),
                     f"{what} row(s) per model choice")
    if t.empty:
        rep.para(f"The studies share no row of {what} under any choice value." + note)
        return False
    labels = list(split)
    base = labels[0]
    _add_movers(t, labels, movers)
    shown_rows = t
    if max_shown is not None and len(t) > max_shown and differences:
        order = t[f"{labels[1]} - {base} {differences[0]}"].abs().to_numpy(dtype=float)
        shown_rows = t.iloc[np.argsort(-np.nan_to_num(order, nan=-1.0),
                                       kind="stable")[:max_shown]]
    shown_t = _shown_by_model(shown_rows, labels, keys, movers, also,
                              differences if shown is None else shown)
    own = own or name.removesuffix("_comparison")
    cl = f"{100 * float(ctx.opts['conf_level']):g}%"
    rep.para(
        f"{what[0].upper()}{what[1:]} under each value of each uncertain model choice, as each "
        f"study's own report gives them (its table `{own}`: the same samples and seeds"
        + same_options_text(ctx) + "), side by side for every choice value the studies split "
        "by, with the difference "
        f"to {base}"
        + (f" and its {cl} MOVER interval built from the two studies' limits" if movers
           else "") + ". " + intro + note
        + (f" Shown: the {len(shown_rows)} rows where it changes most; the CSV has all "
           f"{len(t)}." if len(shown_rows) < len(t) else ""))
    rep.table(name, t, f"{what[0].upper()}{what[1:]} per model choice side by side.",
              shown=shown_t)
    return True


def same_options_text(ctx) -> str:
    """How far a per-choice comparison repeats the studies' reports: the options too, unless
    some study's report takes others from its ``[analyses]`` table."""
    differing = [s.label for s in getattr(ctx, "studies", ())
                 if getattr(s, "option_differences", None)]
    if not differing:
        return ", and the same options"
    return (", and the same options except for " + ", ".join(differing) + ", whose report "
            "takes other options from its `[analyses]` table (see above): its numbers here "
            "are this comparison's")


def _shared_blocks(ctx, tables: dict, split: dict, what: str
                   ) -> tuple[list[tuple[str, str]], str]:
    """The (choice, value) blocks every study of ``split`` has, and the text on the studies
    without a split and on the blocks not every study has (both also listed as left out)."""
    blocks = {k: _choice_values(t) for k, t in split.items()}
    shared = [b for b in next(iter(blocks.values())) if all(b in v for v in blocks.values())]
    missing = [k for k in tables if k not in split]
    note = ""
    if missing:
        note += (" " + ", ".join(missing) + " has no split by model choice (every choice of "
                 "its model fixed, or no split stored): it is left out of this table.")
        ctx.left_out.append(f"{', '.join(missing)}: {what} per model choice (no split by "
                            "model choice)")
    if any(set(v) != set(shared) for v in blocks.values()):
        note += (" The studies split by different model choices ("
                 + "; ".join(f"{k}: {_blocks_text(t)}" for k, t in split.items()) + "): "
                 + ("only the values every study splits by are compared, "
                    + ", ".join(f"{c} = {v}" for c, v in shared) + "." if shared else
                    "they share no choice value, so nothing is compared."))
        for k, bl in blocks.items():
            extra = [f"{c} = {v}" for c, v in bl if (c, v) not in shared]
            if extra:
                ctx.left_out.append(f"{k}: {what} under " + ", ".join(extra)
                                    + " (a choice value not split by every study)")
    return shared, note


def _add_movers(t: pd.DataFrame, labels: list[str], movers) -> None:
    """Add to a comparison table ``t`` the MOVER limits ``<label> - <baseline> <low>`` and
    ``... <high>`` of the difference of each ``(estimate, low, high)`` of ``movers``."""
    base = labels[0]
    for lab in labels[1:]:
        d = f"{lab} - {base}"
        for est, lo, hi in movers:
            mv = [mover_difference(*r) for r in zip(
                *(t[f"{base} {c}"] for c in (est, lo, hi)),
                *(t[f"{lab} {c}"] for c in (est, lo, hi)), strict=True)]
            t[f"{d} {lo}"] = [v[1] for v in mv]
            t[f"{d} {hi}"] = [v[2] for v in mv]


def _shown_by_model(rows: pd.DataFrame, labels: list[str], keys, movers, also,
                    estimates) -> pd.DataFrame:
    """The report's view of a per-choice comparison: the keys, the ``also`` columns of each
    study, then per estimate each study's value and each difference, with its limits where
    ``movers`` has them."""
    base = labels[0]
    limits = {est: (lo, hi) for est, lo, hi in movers}
    out = rows[CHOICE_KEYS + list(keys)].rename(columns={"model_value": "value"})

    def cell(col, est):
        if est not in limits:
            return list(rows[col])
        lo, hi = limits[est]
        pre = col[: -len(est)]
        return [f"{fmt(v)} [{fmt(a)}, {fmt(b)}]" for v, a, b in
                zip(rows[col], rows[pre + lo], rows[pre + hi], strict=True)]

    for col in also:
        for lab in labels:
            out[f"{lab} {col}"] = list(rows[f"{lab} {col}"])
    for est in estimates:
        for lab in labels:
            out[f"{lab} {est}"] = cell(f"{lab} {est}", est)
        for lab in labels[1:]:
            out[f"{lab} - {base} {est}"] = cell(f"{lab} - {base} {est}", est)
    return out


def _blocks_text(t: pd.DataFrame) -> str:
    """``ascent (budget, integrated)``: the choices and values of a ``*_by_model`` table."""
    by: dict[str, list[str]] = {}
    for c, v in _choice_values(t):
        by.setdefault(c, []).append(v)
    return "; ".join(f"{c} ({', '.join(v)})" for c, v in by.items())
