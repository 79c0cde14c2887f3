"""The sensitivity map (run ``sensitivity_map``): reduction, merge, section.

One Saltelli design solved in every cell of a coarse (planet mass x pressure) grid; per cell the
Sobol' indices of one output. The reduction of a chunk is that output for the chunk's design
rows in every cell (one float64 per row and cell, the raw value before the cap and the log), so
the report never reads the points table. The cells are independent SALib analyses spread over
the report's workers.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..outputs import as_float
from .base import Analysis, ReportContext
from .common import out_of_range
from .maps import cells, grids


def _labels():
    from ..outputs import QUANTITIES

    return {k: (q.description, q.unit) for k, q in QUANTITIES.items() if q.table == "points"}


OUTPUT_LABELS = _labels()
"""Description and unit of each output the sensitivity map may analyse."""


def _settings(info: dict, manifest: dict | None = None) -> tuple[str, bool, float | None]:
    cfg = (((manifest or {}).get("config") or {}).get("runs") or {}).get("sensitivity_map") or {}
    column = info.get("output", cfg.get("output", "engine_demand"))
    log10 = bool(info.get("log10", cfg.get("log10", True)))
    cap = info.get("cap", cfg.get("cap", 1.0e6))
    return column, log10, None if cap is None else float(cap)


class SensitivityMap(Analysis):
    """Per-cell total-order indices and the dominant parameter."""

    name = "sensitivity_map"
    run = "sensitivity_map"
    tables = ("points",)
    version = 1

    @property
    def columns(self):
        return None  # the output column is a run setting; all columns are read

    def reduce(self, columns, info):
        columns = columns["points"]
        column, _, _ = _settings(info)
        if column not in columns:
            raise SfuqError(f"sensitivity_map run: no column {column!r} in the points table")
        masses, pressures = grids(columns, info)
        c = cells(columns, masses, pressures)
        sample = np.asarray(columns["sample"], dtype=np.int64)
        rows = np.unique(sample)
        r = np.searchsorted(rows, sample)
        n_cells = masses.size * pressures.size
        y = np.full((rows.size, n_cells), np.nan)
        seen = np.zeros((rows.size, n_cells), dtype=bool)
        if seen[r, c].any() or np.unique(r * n_cells + c).size != r.size:
            raise SfuqError("sensitivity_map run: a (design row, cell) appears twice")
        y[r, c] = np.asarray(columns[column], dtype=float)
        seen[r, c] = True
        if not seen.all():
            raise SfuqError(f"sensitivity_map run: {int((~seen).sum())} (design row, cell) "
                            "pair(s) missing from the points table")
        return {"planet_mass": masses, "surface_pressure": pressures, "sample": rows,
                "values": y}

    def merge(self, parts, info):
        samples, values, grid = [], [], None
        for p in parts:
            g = (np.asarray(p["planet_mass"]), np.asarray(p["surface_pressure"]))
            if grid is None:
                grid = g
            elif not (np.array_equal(grid[0], g[0]) and np.array_equal(grid[1], g[1])):
                raise SfuqError("sensitivity-map reductions of different grids cannot merge")
            samples.append(np.asarray(p["sample"]))
            values.append(np.asarray(p["values"], dtype=float))
        if grid is None:
            raise SfuqError("sensitivity_map run: no chunk to merge")
        s = np.concatenate(samples)
        order = np.argsort(s, kind="stable")
        if not np.array_equal(s[order], np.arange(s.size)):
            raise SfuqError("sensitivity_map run: the design rows are not 0..N-1")
        y = np.concatenate(values)[order]
        return {"planet_mass": grid[0], "surface_pressure": grid[1], "values": y}

    def section(self, rep, state, ctx: ReportContext) -> None:
        from .. import maps
        from .common import fmt

        opts = ctx.opts
        rep.heading("Sensitivity map (run `sensitivity_map`)")
        column, log10, cap = _settings(ctx.info, ctx.manifest)
        from .sobol import analysis_problem, design_of

        design, _ = design_of(ctx.manifest, "sensitivity_map")
        problem = analysis_problem(design)
        what, unit = OUTPUT_LABELS.get(column, (column.replace("_", " "), "-"))
        label = f"log10 {what}" if log10 else what
        m = np.asarray(state["planet_mass"], dtype=float)
        p = np.asarray(state["surface_pressure"], dtype=float)
        om, op = np.argsort(m), np.argsort(p)
        raw = state["values"].reshape(-1, m.size, p.size)[:, om][:, :, op]
        raw = as_float(column, raw)  # no vehicle: an infinite engine count like the demand
        m, p = m[om], p[op]
        n_inf = int(np.isposinf(raw).sum())
        if cap is None:
            n_cap, y = 0, raw
        else:
            n_cap = int((np.isfinite(raw) & (raw > cap)).sum())
            y = np.where(raw > cap, cap, raw)
        finite = raw[np.isfinite(raw)]
        largest = float(finite.max()) if finite.size else float("nan")
        if log10:
            with np.errstate(divide="ignore", invalid="ignore"):
                y = np.log10(y)
        rows = y.shape[0]
        design.check(rows, "sensitivity_map run: stored outputs per cell")
        smap = maps.sensitivity_map(
            problem, y, m, p, n_base=design.n_base, num_resamples=opts["num_resamples"],
            conf_level=opts["conf_level"], rng=ctx.rng, output_name=label.replace(" ", "_"),
            on_error="nan", parallel=ctx.parallel,
        )
        smap["out_of_range"] = (out_of_range(smap["S1"], smap["S1_conf"])
                                | out_of_range(smap["ST"], smap["ST_conf"]))
        dom = maps.dominant_parameter(smap)
        # inf (no vehicle) and finite values above the cap
        share = ((raw > cap) if cap is not None else np.zeros(raw.shape, bool)).mean(axis=0)
        mm, pp = np.meshgrid(m, p, indexing="ij")
        clipped = pd.DataFrame({"planet_mass": mm.ravel(), "surface_pressure": pp.ravel(),
                                "clipped_share": share.ravel()})
        dom = dom.merge(clipped, on=["planet_mass", "surface_pressure"], how="left")
        flagged = smap.groupby(["planet_mass", "surface_pressure"], sort=False)[
            "out_of_range"].any().rename("out_of_range").reset_index()
        dom = dom.merge(flagged, on=["planet_mass", "surface_pressure"], how="left")
        n_flag_cells = int(dom["out_of_range"].sum())
        n_flag = int(smap["out_of_range"].sum())
        worst = dom.loc[dom["clipped_share"].idxmax()] if len(dom) else None
        status = smap.drop_duplicates(["planet_mass", "surface_pressure"])["status"]
        n_cells = int(status.size)
        n_const = int((status == "constant").sum())
        n_bad = int((~status.isin(["analysed", "constant"])).sum())
        if cap is not None:
            cap_txt = f"{cap:g}".replace("e+0", "e").replace("e+", "e")
            rule = (f"{what} clipped at min(value, {cap_txt} {unit})"
                    + (" before the log10" if log10 else ""))
        else:
            cap_txt = "none"
            rule = f"{what} not capped: a cell with an infinite value is not analysed"
        rep.para(
            f"Total-order Sobol' indices S_T of {label} [{'log10 ' if log10 else ''}{unit}] in "
            f"each of the {n_cells} cells of a coarse grid ({m.size} planet masses from "
            f"{fmt(m[0])} to {fmt(m[-1])} Earth masses x {p.size} pressures from {fmt(p[0])} "
            f"to {fmt(p[-1])} bar), from one Saltelli design of {rows} rows (base N = "
            f"{design.n_base}) solved in every cell; confidence half-widths at "
            f"{100 * opts['conf_level']:g}% from {opts['num_resamples']} bootstrap resamples. "
            + (f"Non-finite rule: where no vehicle exists the {what} is inf; the "
               f"{rule.replace(' clipped', ' is clipped', 1)}, so such a sample counts as the "
               f"cap instead of reaching SALib. Applied to {n_inf} infinite and "
               f"{n_cap} finite values above the cap, of {raw.size} "
               f"({100 * (n_inf + n_cap) / max(1, raw.size):.2g}%). " if cap is not None else
               f"Non-finite rule: the {rule} ({n_inf} infinite values of {raw.size}). ")
            + (f"The cap lies below {n_cap} finite values (the largest is {fmt(largest)} "
               f"{unit}): those indices describe the capped output, not the {what}; a cap "
               "above the largest finite value replaces only the missing vehicles. "
               if n_cap else "")
            + (f"The most clipped cell is {fmt(worst['planet_mass'])} Earth masses, "
               f"{fmt(worst['surface_pressure'])} bar ({100 * worst['clipped_share']:.3g}% of "
               "its samples; per-cell shares in the CSV `clipped_share`), where the indices "
               "describe the capped output. " if worst is not None
               and worst["clipped_share"] > 0 else "")
            + "A cell whose output is the same in every sample has undefined indices (blank, "
            f"'none' dominant): {n_const} cell(s). An index outside [-CI, 1 + CI] (CI its "
            "confidence half-width) cannot be reconciled with its definition and is flagged "
            f"(`out_of_range` in the CSVs, '!' in the table): {n_flag} index(es) in "
            f"{n_flag_cells} cell(s)."
            + (f" {n_bad} cell(s) could not be analysed (reason in the CSV `status`)." if n_bad
               else "")
        )
        wide = dom.assign(cell=[
            (f"{d.replace('_', ' ')} ({v:.2f})" if np.isfinite(v) else "undefined")
            + (" !" if bad else "")
            for d, v, bad in zip(dom["dominant"], dom["dominant_index"], dom["out_of_range"],
                                 strict=True)])
        grid = wide.pivot(index="surface_pressure", columns="planet_mass", values="cell")
        grid = grid.sort_index(ascending=False)
        shown = grid.reset_index().rename(columns={"surface_pressure": "pressure [bar]"})
        shown.columns = [c if isinstance(c, str) else f"{fmt(c)} M_E" for c in shown.columns]
        rep.table("sensitivity_map", smap, f"S1 and ST of {label} per cell and parameter.",
                  shown=False)
        rep.table("sensitivity_dominant", dom, "Dominant parameter per cell (largest ST; the "
                  "runner-up index shows near ties; the CSV adds the share of clipped "
                  "samples).", shown=shown if m.size <= 14 else False)
        rep.figure("sensitivity_map_ST", maps.plot_sensitivity_maps, (smap,),
                   f"Total-order index S_T of {label} per grid cell, one panel per parameter.",
                   output_label=label)
        rep.figure("sensitivity_dominant", maps.plot_dominant_map, (dom,),
                   f"Parameter with the largest S_T of {label} in each cell (value printed).",
                   output_label=label)
        counts = dom["dominant"].value_counts()
        ctx.summary["sensitivity_map"] = {"dominant": dom, "counts": counts, "label": label,
                                          "rule": rule, "n_clipped": n_inf + n_cap,
                                          "n": raw.size, "n_cells": n_cells,
                                          "n_cap_finite": n_cap, "cap": cap_txt, "unit": unit,
                                          "what": what, "largest": largest,
                                          "n_flagged": n_flag, "n_flagged_cells": n_flag_cells}
        ctx.summary.setdefault("rules", []).append(
            f"sensitivity map: {rule} ({n_inf + n_cap} of {raw.size} values)")


def summary_lines(summary: dict) -> list[str]:
    """The summary sentence on which assumption decides where."""
    from .common import fmt, sig

    sm = summary.get("sensitivity_map")
    if sm is None:
        return []
    counts = sm["counts"]
    dom = sm["dominant"]
    parts = []
    all_p = dom["surface_pressure"].nunique()
    for name, k in counts.items():
        cells_ = dom[dom["dominant"] == name]
        m0, m1 = cells_["planet_mass"].min(), cells_["planet_mass"].max()
        where = (f"{sig(m0)} Earth masses" if m0 == m1 else
                 f"{sig(m0)}-{sig(m1)} Earth masses")
        if cells_["surface_pressure"].nunique() < all_p:
            p0, p1 = cells_["surface_pressure"].min(), cells_["surface_pressure"].max()
            where += f", {fmt(p0)} bar" if p0 == p1 else f", {fmt(p0)}-{fmt(p1)} bar"
        parts.append(f"{name} in {k} of {sm['n_cells']} cells ({where})"
                     if name != "none" else f"undefined in {k} cells")
    lines = [f"Which assumption decides where (largest S_T of {sm['label']}): "
             + "; ".join(parts) + "."]
    if sm.get("n_flagged"):
        bad = dom[dom["out_of_range"]]
        where = ", ".join(f"{fmt(a)} Earth masses at {fmt(b)} bar" for a, b in
                          zip(bad["planet_mass"].head(4), bad["surface_pressure"].head(4),
                              strict=True))
        more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
        lines.append(
            f"Sensitivity map: {sm['n_flagged']} index(es) in {sm['n_flagged_cells']} of "
            f"{sm['n_cells']} cells lie outside [-CI, 1 + CI] ({where}{more}; flagged "
            "`out_of_range`): those estimates are not trustworthy (more samples, or a cap "
            "that does not dominate the output).")
    if sm.get("n_cap_finite"):
        lines.append(
            f"Sensitivity map: the cap of {sm['cap']} {sm['unit']} clips "
            f"{sm['n_cap_finite']} finite values of the {sm['what']} (of {sm['n']}; the "
            f"largest is {fmt(sm['largest'])} {sm['unit']}), so where they occur the indices "
            "describe the cap, not the output; set [sensitivity_map.output] cap above the "
            "largest finite value.")
    return lines
