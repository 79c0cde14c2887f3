"""A toy analysis plug-in, defined outside ``sfuq`` (tests/test_analyses_registry.py): the count
of ceilings above 5 Earth masses per pressure of a ``ceiling`` run.

The engine reduces chunks in worker processes, which know only the built-in analyses; this
module registers the plug-in when it is imported, and the analysis names it as its ``module``,
so that a loky or Dask worker imports it before reducing a chunk. The test process registers
and unregisters it explicitly (:func:`install`), so that no other test sees it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from sfuq.analyses import register
from sfuq.analyses.base import Analysis, Option, chunk_is_empty, grid_index, nonempty_parts
from sfuq.analyses.common import run_pressures, shared_values
from sfuq.analyses.registry import analyses

THRESHOLD = 5.0
"""Ceilings above this are counted [Earth masses]."""


def _parse_min_count(r, runs):
    v = r.get("heavy_min_count")
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        r.fail("heavy_min_count", f"expected an integer >= 0, got {v!r}")
    return v


class HeavyCeilings(Analysis):
    """Per pressure of the ceiling run: rows and ceilings above :data:`THRESHOLD`."""

    name = "heavy_ceilings"
    run = "ceiling"
    tables = ("ceilings",)
    columns = {"ceilings": ("surface_pressure", "ceiling")}
    order = 200
    summary_order = 200
    seed_index = 90
    compares = True
    module = "heavy_ceilings"
    options = (Option("heavy_min_count", "an integer >= 0",
                      "pressures with at least this many heavy ceilings are flagged (default 1)",
                      _parse_min_count),)

    def reduce(self, columns, info):
        if chunk_is_empty(columns):
            return {}
        c = columns["ceilings"]
        pressures = run_pressures(c, info)
        g = grid_index(c["surface_pressure"], pressures, "ceilings surface_pressure")
        above = np.asarray(c["ceiling"], dtype=float) > THRESHOLD
        return {"pressures": np.asarray(pressures, dtype=float),
                "n": np.bincount(g, minlength=len(pressures)).astype(np.int64),
                "above": np.bincount(g, weights=above, minlength=len(pressures)).astype(np.int64)}

    def merge(self, parts, info):
        state = None
        for p in nonempty_parts(parts):
            if state is None:
                state = {k: np.array(v) for k, v in p.items()}
            else:
                state["n"] = state["n"] + p["n"]
                state["above"] = state["above"] + p["above"]
        return state

    def section(self, rep, state, ctx):
        least = int(ctx.analyses.get("heavy_min_count", 1))
        t = pd.DataFrame({"surface_pressure": state["pressures"], "n": state["n"],
                          "above": state["above"], "flagged": state["above"] >= least})
        rep.heading("Heavy ceilings")
        rep.table("heavy_ceilings", t, f"Ceilings above {THRESHOLD:g} Earth masses per "
                  "pressure [bar].")
        ctx.summary["heavy_ceilings"] = t

    def summary_lines(self, summary):
        t = summary.get("heavy_ceilings")
        if t is None:
            return []
        return [f"{int(t['above'].sum())} of {int(t['n'].sum())} ceilings lie above "
                f"{THRESHOLD:g} Earth masses."]

    def compare(self, ctx):
        have = ctx.holding(self.name)
        ctx.rep.heading("Heavy ceilings")
        if len(have) < 2:
            return False
        pressures = shared_values([s.states[self.name]["pressures"] for s in have])
        rows = []
        for p in pressures:
            row = {"surface_pressure": p}
            for s in have:
                st = s.states[self.name]
                k = int(np.flatnonzero(st["pressures"] == p)[0])
                row[s.label] = int(st["above"][k])
            rows.append(row)
        ctx.rep.table("heavy_ceilings", pd.DataFrame(rows), "Heavy ceilings side by side.")
        ctx.summary.append("Heavy ceilings compared at " + ", ".join(f"{p:g}" for p in pressures)
                           + " bar.")
        return True


def install() -> HeavyCeilings:
    """Register the plug-in (if it is not registered) and return it."""
    for a in analyses():
        if a.name == HeavyCeilings.name:
            return a
    return register(HeavyCeilings())


install()  # importing this module registers the plug-in (as a worker process does)
