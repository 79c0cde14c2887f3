"""``sfuq solve --priors``: P(spacefaring) of one planet against a one-cell [map] run with the
same seed and sampler, and the report of that one-cell map."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.cli import main as cli_main
from sfuq.model import BINDING_NAMES
from sfuq.results import load_run

ROOT = Path(__file__).resolve().parents[1]
PRIORS = ROOT / "priors" / "default.toml"


def solve_json(capsys, *argv):
    assert cli_main(["solve", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def one_cell_study(tmp_path, seed, sampler, samples, mass, pressure, extra=""):
    path = tmp_path / f"cell-{seed}-{sampler}.toml"
    path.write_text(textwrap.dedent(f"""\
        priors = "{PRIORS}"
        seed = {seed}
        [map]
        sampler = "{sampler}"
        samples = {samples}
        planet_mass = [{mass}]
        surface_pressure = [{pressure}]
        """) + extra)
    return path


@pytest.mark.parametrize("seed,sampler,samples,mass,pressure", [
    (20261214, "sobol", 512, 8.0, 5.0),
    (3, "mc", 300, 11.0, 1.0),
    (5, "lhs", 200, 0.2, 0.5),   # geophysics: small planets are feasible, not spacefaring
])
def test_probability_equals_a_one_cell_map_run(tmp_path, capsys, seed, sampler, samples, mass,
                                               pressure):
    d = solve_json(capsys, "--mass", str(mass), "--pressure", str(pressure), "--priors",
                   str(PRIORS), "--samples", str(samples), "--seed", str(seed), "--sampler",
                   sampler)
    study = one_cell_study(tmp_path, seed, sampler, samples, mass, pressure)
    out = tmp_path / f"out-{seed}"
    assert cli_main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    pts = load_run(out, "map", "points")
    assert len(pts) == samples
    sf, feas = pts["spacefaring"].to_numpy(), pts["feasible"].to_numpy()
    assert d["n"] == samples
    assert d["spacefaring"]["count"] == int(sf.sum()) and d["spacefaring"]["p"] == sf.mean()
    assert d["feasible"]["count"] == int(feas.sum())
    binding = pts["binding"].astype(str)
    for name in BINDING_NAMES:
        assert d["binding"][name] == pytest.approx((binding == name).mean(), abs=0.0)
    if feas.any():
        lm = pts.loc[feas, "launch_mass"].to_numpy() / 1e3
        eng = pts.loc[feas, "engines"].to_numpy(dtype=float)
        assert list(d["launch_mass_t"].values()) == list(np.quantile(lm, [0.05, 0.5, 0.95]))
        assert list(d["engines"].values()) == list(np.quantile(eng, [0.05, 0.5, 0.95]))
    low, high = d["spacefaring"]["low"], d["spacefaring"]["high"]
    assert low <= d["spacefaring"]["p"] <= high
    reps = 1 if sampler == "mc" else 8  # a [map] run's default replicates
    assert d["replicates"] == reps
    if reps > 1 and 0 < sf.mean() < 1:
        assert d["spacefaring"]["method"] == "Student-t interval from 8 independent replicates"
        from sfuq.stats.intervals import replicate_interval

        per = sf.reshape(reps, -1).mean(axis=1)  # rows [r m, (r + 1) m) are replicate r
        se, lo, hi = replicate_interval(per, 0.95)
        assert d["spacefaring"]["se"] == se and (low, high) == (max(0.0, lo), min(1.0, hi))
    elif sampler == "mc":
        assert d["spacefaring"]["method"] == "Wilson score interval"
    # and the report's one-cell map says the same
    assert cli_main(["report", str(out), "--no-figures", "--n-jobs", "1"]) == 0
    cells = pd.read_csv(out / "tables" / "map_cells.csv")
    assert len(cells) == 1 and cells["probability"].iloc[0] == d["spacefaring"]["p"]
    assert cells["feasible_probability"].iloc[0] == d["feasible"]["p"]
    if feas.any():
        assert cells["median_engines"].iloc[0] == d["engines"]["q50"]
    md = (out / "report.md").read_text()
    summary = md.split("## Summary")[1].split("## Study settings")[0]
    from sfuq.analyses.common import fmt

    assert (f"On the map's one planet mass, {mass:g} Earth masses, the probability of being "
            f"spacefaring is {fmt(d['spacefaring']['p'])} at {pressure:g} bar (95% interval "
            f"{fmt(low)}-{fmt(high)}, {d['spacefaring']['method']}; ") in summary
    # no boundary interpolated on a one-mass grid (the "-" and "inf" of a one-square map);
    # the boundaries the map states are quantiles of its samples' crossing masses
    assert not (out / "tables" / "envelope_boundaries_grid.csv").exists()
    assert "interpolated between grid masses" not in summary
    assert "falls below" not in summary or "quantiles of the ceilings of the map's" in summary
    assert "no map is drawn" in md


def test_one_cell_report_draws_no_one_square_map(tmp_path, capsys):
    study = one_cell_study(tmp_path, 1, "sobol", 64, 8.0, 5.0)
    out = tmp_path / "out"
    assert cli_main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    assert cli_main(["report", str(out), "--n-jobs", "1"]) == 0
    assert not list((out / "figures").glob("map_*.png"))
    # one planet mass at several pressures: still no boundary, but a map column is drawn
    study = one_cell_study(tmp_path, 2, "sobol", 64, 8.0, "1.0, 5.0")
    out = tmp_path / "col"
    assert cli_main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    assert cli_main(["report", str(out), "--n-jobs", "1"]) == 0
    assert (out / "figures" / "map_probability.png").is_file()
    md = (out / "report.md").read_text()
    assert "at 1 bar (95% interval" in md and "at 5 bar (95% interval" in md
    capsys.readouterr()


def test_text_output_and_errors(capsys):
    assert cli_main(["solve", "--mass", "8", "--pressure", "5", "--priors", str(PRIORS),
                     "--samples", "64", "--set", "isp_lower.low=340"]) == 0
    out = capsys.readouterr().out
    assert "P(spacefaring)      = " in out and "(95% interval " in out
    assert "with isp_lower.low=340" in out and "8 independent replicates" in out
    assert cli_main(["solve", "--mass", "8", "--pressure", "5", "--priors", str(PRIORS),
                     "--samples", "64"]) == 0
    assert "Intervals: Student-t interval from 8 independent replicates." in (
        capsys.readouterr().out)
    assert cli_main(["solve", "--mass", "8", "--pressure", "5", "--priors", str(PRIORS),
                     "--samples", "64", "--replicates", "1"]) == 0
    out = capsys.readouterr().out
    assert "Intervals: Wilson score interval (an iid formula" in out

    assert "launch mass [t]" in out
    for argv, fragment in ((["--mass", "-1"], "--mass must be a positive"),
                           (["--all-stages"], "--all-stages"),
                           (["--samples", "0"], "--samples"),
                           (["--samples", "64", "--replicates", "7"], "--replicates"),
                           (["--set", "isp_lower.low=400"], "reversed bounds")):
        try:
            status = cli_main(["solve", "--priors", str(PRIORS), *argv])
        except SystemExit as exc:  # argparse refuses a bad option before the command runs
            status = exc.code
        assert status == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and fragment in err, err
