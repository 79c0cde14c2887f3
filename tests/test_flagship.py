"""The shipped studies: studies/default.toml (the flagship) loads and has the runs and outputs
its comments describe; studies/paper.toml (every parameter fixed) gives back the paper's
deterministic ceilings as a degenerate distribution, and the report handles degenerate outputs
(undefined Sobol' indices)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq import cli
from sfuq.envelope import CEILING_TOL, ceiling
from sfuq.report import build_report
from sfuq.results import load_ceilings, load_manifest
from sfuq.study import RUN_NAMES, load_study

ROOT = Path(__file__).resolve().parents[1]

# docs/model.md "Constraints, feasibility, ceiling": nominal ceilings 11.58 Earth masses at 0.1 bar,
# 11.58 at 1 bar, 11.56 at 10 bar (printed to 0.01; located to a 1e-3 bracket)
PAPER_CEILINGS = {0.1: 11.58, 1.0: 11.58, 10.0: 11.56}


def _log_spaced(values) -> bool:
    r = np.diff(np.log(np.asarray(values)))
    return bool(np.allclose(r, r[0]))


def test_default_study_loads_and_has_the_flagship_shape():
    s = load_study(ROOT / "studies" / "default.toml")
    assert s.name == "default"
    # the flagship's runs and its two technology frontiers (known planets have their own study,
    # studies/planets.toml)
    assert set(s.runs) == {"ceiling", "sobol", "map", "sensitivity_map", "frontier"}
    assert set(s.runs) <= set(RUN_NAMES) and len(s.frontier.frontiers) == 2
    assert s.priors_path == (ROOT / "priors" / "default.toml").resolve()
    assert s.priors.dimension == 8
    assert s.ceiling.pressures == (0.1, 1.0, 10.0)
    # Sobol outputs of the flagship study: ceiling at 1 bar; launch mass at 1, 4, 10 M_E (1 bar);
    # engine demand at 10 M_E (1 bar); drag fraction at 0.5 M_E and 10 bar
    assert s.sobol.ceiling_pressures == (1.0,)
    assert set(s.sobol.points) == {(1.0, 1.0), (4.0, 1.0), (10.0, 1.0), (0.5, 10.0)}
    assert 2**12 <= s.sobol.samples <= 2**14 and s.sobol.samples & (s.sobol.samples - 1) == 0
    m, p = s.map.planet_mass, s.map.surface_pressure
    assert len(m) >= 40 and len(p) >= 15
    np.testing.assert_allclose([m[0], m[-1], p[0], p[-1]], [0.1, 20.0, 0.1, 10.0])
    assert _log_spaced(m) and _log_spaced(p)
    sm = s.sensitivity_map
    assert sm.output == "engine_demand" and sm.log10 and math.isfinite(sm.cap)
    assert len(sm.planet_mass) < len(m) and len(sm.surface_pressure) < len(p)
    assert s.analyses["convergence_target"] == 0.05


def test_paper_study_loads():
    s = load_study(ROOT / "studies" / "paper.toml")
    assert s.priors.dimension == 0  # everything fixed
    assert s.priors_path == (ROOT / "priors" / "paper.toml").resolve()
    assert s.ceiling.pressures == tuple(PAPER_CEILINGS)


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """studies/paper.toml through the command line, with a small --samples override."""
    out = tmp_path_factory.mktemp("paper") / "out"
    assert cli.main(["run", str(ROOT / "studies" / "paper.toml"), "--samples", "4",
                     "--out", str(out), "--quiet"]) == 0
    return out


def test_paper_study_gives_the_deterministic_ceilings(paper_run):
    m = load_manifest(paper_run)
    assert m["config"]["runs"]["ceiling"]["samples"] == 4
    assert m["ceiling_search"]["tol"] == CEILING_TOL == 1e-3
    cei = load_ceilings(paper_run, "ceiling")
    for p, printed in PAPER_CEILINGS.items():
        c = cei.loc[cei["surface_pressure"] == p, "ceiling"].to_numpy()
        assert c.size == 4
        assert np.ptp(c) == 0.0  # degenerate: every sample is the paper's vehicle
        assert round(float(c[0]), 2) == printed
        # and the same ceiling as the deterministic search, to its bracket
        assert abs(c[0] - float(ceiling(p).mass)) <= CEILING_TOL
    assert (cei["ceiling_binding"] == "engines").all()


def test_report_of_the_paper_study_is_degenerate_and_graceful(paper_run, tmp_path):
    paths = build_report(paper_run, tmp_path / "rep", n_boot=50, n_jobs=1)
    md = paths["markdown"].read_text()
    assert "At 1 bar the ceiling is 11.58 Earth masses in all 4 samples (a degenerate " in md
    assert "11.56 at 10 bar" in md
    assert "nan" not in md.lower().replace("nanmax", "")
    s = pd.read_csv(tmp_path / "rep" / "tables" / "ceiling_spread.csv")
    assert (s["q05"] == s["q95"]).all() and (s["std_uncensored"] == 0).all()
    assert (s["p_below_10"] == 0).all()
    figs = {p.stem for p in (tmp_path / "rep" / "figures").glob("*.png")}
    assert {"ceiling_distribution", "ceiling_ecdf", "map_probability"} <= figs


def test_sobol_indices_of_a_constant_output_are_undefined(tmp_path):
    """The paper's model with one sampled parameter that moves none of the Sobol' outputs (a
    looser launch-mass limit: the engine limit binds first), so every output is constant."""
    (tmp_path / "priors").mkdir()
    priors = (ROOT / "priors" / "paper.toml").read_text() + (
        '\n[max_launch_mass]\ndist = "uniform"\nlow = 4.0e8\nhigh = 8.0e8\nunit = "kg"\n'
        'source = "test: looser than the Cheops limit, never binding before the engines"\n'
    )
    (tmp_path / "priors" / "inert.toml").write_text(priors)
    study = tmp_path / "inert.toml"
    study.write_text(
        'priors = "priors/inert.toml"\nseed = 3\n[sobol]\nsamples = 4\n'
        "ceiling_pressures = [1.0]\n"
        "points = [[1.0, 1.0], [4.0, 1.0], [10.0, 1.0], [0.5, 10.0]]\n"
    )
    out = tmp_path / "out"
    assert cli.main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    paths = build_report(out, num_resamples=10, n_jobs=1)
    nf = pd.read_csv(out / "tables" / "sobol_nonfinite.csv")
    assert len(nf) == 6
    assert (nf["status"] == "constant output: indices undefined").all()
    ind = pd.read_csv(out / "tables" / "sobol_indices.csv")
    # undefined, not 0
    assert ind[["S1", "S1_conf", "ST", "ST_conf"]].isna().all().all()
    md = paths["markdown"].read_text()
    assert "Sobol' indices undefined (the output is the same in every sample): ceiling at 1 bar" \
        in md
    assert "matters most" not in md
    assert (out / "figures" / "sobol_indices.png").is_file()
    shutil.rmtree(out / "runs")  # keep tmp small
