"""The report is built from stored results only: synthetic Parquet chunks and a manifest in the
engine's layout (reports/<study>/runs/<run>/chunk-00000.<table>.parquet, manifest.json)."""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sfuq import cli, report
from sfuq.errors import SfuqError
from sfuq.outputs import SOBOL_OUTPUTS, spec_config
from sfuq.priors import load_priors
from sfuq.report import build_report
from sfuq.sampling import SaltelliDesign

NAMES = ["structural_fraction", "isp_upper", "thrust_to_weight"]
BOUNDS = {"structural_fraction": (0.06, 0.14), "isp_upper": (420.0, 460.0),
          "thrust_to_weight": (1.2, 1.8)}
BINDING = ["none", "engines", "launch_mass", "staging"]
SOBOL_POINTS = [(1.0, 1.0), (4.0, 1.0), (10.0, 1.0), (0.5, 10.0)]

PRIORS_TOML = """
[structural_fraction]
dist = "uniform"
low = 0.06
high = 0.14
unit = "-"
source = "synthetic test prior"

[isp_upper]
dist = "uniform"
low = 420.0
high = 460.0
unit = "s"
source = "synthetic test prior"

[thrust_to_weight]
dist = "uniform"
low = 1.2
high = 1.8
unit = "-"
source = "synthetic test prior"
"""


def _scale(u: np.ndarray) -> dict[str, np.ndarray]:
    return {n: BOUNDS[n][0] + u[:, j] * (BOUNDS[n][1] - BOUNDS[n][0]) for j, n in enumerate(NAMES)}


def _ceiling_of(u: np.ndarray) -> np.ndarray:
    """Synthetic ceiling [Earth masses]: falls with structural fraction, rises with Isp."""
    return 11.5 - 4.0 * (u[:, 0] - 0.5) + 1.5 * (u[:, 1] - 0.5) + 0.3 * (u[:, 2] - 0.5)


def _points(u: np.ndarray, masses, pressures) -> pd.DataFrame:
    """Points table in the engine's column order for every (sample, point)."""
    pts = np.array([(m, p) for m, p in zip(masses, pressures, strict=True)])
    n, k = u.shape[0], len(pts)
    uu = np.repeat(u, k, axis=0)
    m = np.tile(pts[:, 0], n)
    p = np.tile(pts[:, 1], n)
    cols: dict = {"sample": np.repeat(np.arange(n), k), "planet_mass": m,
                  "surface_pressure": p}
    for name, v in _scale(uu).items():
        cols[name] = v
    ceiling = _ceiling_of(uu)
    launch = 4.5e4 * m**2.6 * np.exp(1.5 * uu[:, 0] - 0.3 * uu[:, 1])
    demand = launch * 9.81 * 1.5 / (350 * 9.81 * 2600) * (1 + 0.2 * uu[:, 2])
    feasible = m < ceiling
    sf = feasible & (m > 0.12)
    cols.update(
        launch_mass=launch, stages=np.full(n * k, 3, dtype=np.int32),
        engines=np.ceil(demand).astype(np.int32), engine_demand=demand,
        mission_reliability=np.full(n * k, 0.91), expected_mass=launch / 0.91,
        delta_v=np.full(n * k, 1.2e4), escape_velocity=np.full(n * k, 1.1e4),
        surface_gravity=np.full(n * k, 9.8), gravity_loss=np.full(n * k, 1500.0),
        drag_loss=100.0 * p * (1 + uu[:, 2]), drag_fraction=0.01 * p * (0.5 + uu[:, 2]),
        first_stage_mass=0.8 * launch, feasible=feasible,
        binding=pd.Categorical(np.where(feasible, "none", "engines"), categories=BINDING),
        spacefaring=sf,
    )
    return pd.DataFrame(cols)


def _ceilings(u: np.ndarray, pressures, censor_every: int = 0) -> pd.DataFrame:
    n, k = u.shape[0], len(pressures)
    uu = np.repeat(u, k, axis=0)
    c = _ceiling_of(uu) * (1 - 0.002 * np.log10(np.tile(pressures, n)))
    if censor_every:
        c[::censor_every] = np.inf
    cols: dict = {"sample": np.repeat(np.arange(n), k), "surface_pressure": np.tile(pressures, n)}
    cols.update(_scale(uu))
    cols["floor"] = 0.08 + 0.004 * uu[:, 2]  # synthetic geophysical floor [Earth masses]
    cols["ceiling"] = c
    cols["ceiling_binding"] = pd.Categorical(
        np.where(np.isinf(c), "none", np.where(uu[:, 0] > 0.8, "launch_mass", "engines")),
        categories=BINDING)
    return pd.DataFrame(cols)


def _saltelli_unit(n: int, d: int, seed: int = 5) -> np.ndarray:
    from SALib.sample import sobol as salib_sobol

    prob = {"names": NAMES[:d], "num_vars": d, "bounds": [[0.0, 1.0]] * d}
    return salib_sobol.sample(prob, n, calc_second_order=False, seed=seed)


def _synthetic_tables() -> dict[tuple[str, str], pd.DataFrame]:
    rng = np.random.default_rng(3)
    u_ceiling = rng.random((200, 3))
    u_sobol = _saltelli_unit(64, 3)
    u_map = rng.random((60, 3))
    mm, pp = np.meshgrid(np.geomspace(0.1, 20, 10), [0.1, 1.0, 10.0], indexing="ij")
    return {
        ("ceiling", "ceilings"): _ceilings(u_ceiling, [0.1, 1.0, 10.0], censor_every=97),
        ("sobol", "points"): _points(u_sobol, *zip(*SOBOL_POINTS, strict=True)),
        ("sobol", "ceilings"): _ceilings(u_sobol, [1.0], censor_every=101),
        ("map", "points"): _points(u_map, mm.ravel(), pp.ravel()),
    }


def write_study(root, tables=None) -> "pathlib.Path":  # noqa: F821
    """Write synthetic stored results and a manifest like the engine's into root/reports/demo."""
    tables = _synthetic_tables() if tables is None else tables
    out = root / "reports" / "demo"
    priors = root / "priors.toml"
    priors.write_text(PRIORS_TOML)
    runs: dict = {}
    for (run, table), df in tables.items():
        d = out / "runs" / run
        d.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        pq.write_table(pa.Table.from_pandas(df, preserve_index=False), buf)
        data = buf.getvalue()
        fname = f"chunk-00000.{table}.parquet"
        (d / fname).write_bytes(data)
        if run not in runs:  # the sample table, as the engine stores it with every run
            sbuf = io.BytesIO()
            samples = df.drop_duplicates("sample")[["sample", *NAMES]]
            pq.write_table(pa.Table.from_pandas(samples, preserve_index=False), sbuf)
            (d / "samples.parquet").write_bytes(sbuf.getvalue())
            runs[run] = {"status": "complete", "n_chunks": 1, "tables": [],
                         "chunks": {"0": {"index": 0, "files": {}}},
                         "samples_file": {"file": "samples.parquet", "rows": len(samples),
                                          "bytes": len(sbuf.getvalue()),
                                          "sha256": hashlib.sha256(sbuf.getvalue()).hexdigest()}}
        rec = runs[run]
        rec["tables"].append(table)
        rec["chunks"]["0"]["files"][table] = {
            "file": fname, "rows": len(df), "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest()}
    if "sobol" in runs:
        design = SaltelliDesign(tuple(NAMES), 64, False)
        runs["sobol"].update(second_order=False, groups={}, factors=NAMES,
                             problem={"num_vars": 3, "names": NAMES, "bounds": [[0, 1]] * 3},
                             design=design.record(),
                             outputs=[spec_config(o) for o in SOBOL_OUTPUTS])
    sha = hashlib.sha256(priors.read_bytes()).hexdigest()
    manifest = {
        "format": 2, "kind": "sfuq-study-results", "status": "complete",
        "sfuq_version": "0.1.0", "git_commit": None,
        "study": {"name": "demo", "path": str(root / "demo.toml"), "sha256": "0" * 64},
        "priors": {"path": str(priors), "sha256": sha, "sampled": NAMES, "fixed": {},
                   "chain": [{"path": str(priors), "sha256": sha}], "overrides": [],
                   "resolved": load_priors(priors).resolved()},
        "seed": 7, "staging": "reliability",
        "config": {"name": "demo", "seed": 7, "staging": "reliability", "sampled": NAMES,
                   "runs": {"sobol": {"samples": 64, "second_order": False,
                                      "points": [list(p) for p in SOBOL_POINTS]}}
                   if "sobol" in runs else {}},
        "analyses": {"n_boot": 200, "num_resamples": 50, "ceiling_clip": 16.0},
        "runs": runs,
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return out


def _injected(tables):
    calls = []

    def load(study_dir, run, table):
        calls.append((run, table))
        if (run, table) not in tables:
            raise SfuqError(f"no table {table} in run {run}")
        return tables[(run, table)].copy()

    return load, calls


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One report from synthetic stored results, through the default loader (sfuq.results)."""
    pytest.importorskip("sfuq.results")
    root = tmp_path_factory.mktemp("study")
    study = write_study(root)
    paths = build_report(study)
    return study, paths


def test_report_files_written(built):
    study, paths = built
    assert paths["markdown"] == study / "report.md" and paths["markdown"].is_file()
    assert paths["html"].is_file()
    csvs = {p.stem for p in (study / "tables").glob("*.csv")}
    assert {"settings", "priors", "ceiling_spread", "sobol_indices", "sobol_nonfinite",
            "sobol_convergence", "envelope_boundaries", "envelope_boundaries_grid",
            "map_cells"} <= csvs
    pngs = {p.stem for p in (study / "figures").glob("*.png")}
    assert {"ceiling_distribution", "ceiling_ecdf", "sobol_indices", "map_probability",
            "map_launch_mass", "map_engines"} <= pngs
    assert any(p.startswith("sobol_convergence_") for p in pngs)


def test_report_html_is_self_contained(built):
    study, paths = built
    text = paths["html"].read_text()
    n_png = len(list((study / "figures").glob("*.png")))
    assert text.count("data:image/png;base64,") == n_png
    assert not re.search(r"<img[^>]+src='(?!data:)", text)


def test_report_summary_and_sections(built):
    study, paths = built
    md = paths["markdown"].read_text()
    assert "At 1 bar the ceiling lies between" in md
    # the synthetic ceiling depends most on the structural fraction
    assert re.search(r"matters most for the ceiling at 1 bar is structural_fraction "
                     r"\(S_T = [0-9.]+ ± [0-9.]+, S_1 = ", md)
    assert "P(ceiling < 10 M_E) = " in md and "Non-finite rules applied:" in md
    for heading in ("## Study settings", "### Priors", "## Spread of the ceiling",
                    "## Sobol' sensitivity indices", "## Probability-of-spacefaring maps",
                    "## Convergence diagnostics", "## Manifest"):
        assert heading in md
    assert "drawn from the resolved priors recorded in the manifest" in md
    # the censored ceiling in the sobol run is clipped at the search bound, and said so
    nf = pd.read_csv(study / "tables" / "sobol_nonfinite.csv").set_index("output")
    assert nf.loc["ceiling_1bar", "rule"] == "clip:16"  # from the manifest's [analyses]
    assert nf.loc["ceiling_1bar", "replaced"] >= 1
    # analysis options came from the manifest's [analyses]
    assert "200 resamples" in md


def test_report_tables_match_direct_analysis(built):
    from sfuq.analyses.boundaries import exact_boundaries
    from sfuq.analyses.maps import envelope_boundaries, map_table

    study, _ = built
    tables = _synthetic_tables()
    grid = envelope_boundaries(map_table(tables[("map", "points")]))
    stored = pd.read_csv(study / "tables" / "envelope_boundaries_grid.csv")
    np.testing.assert_allclose(stored.to_numpy(dtype=float), grid.to_numpy(dtype=float),
                               rtol=1e-9)
    # the boundaries are quantiles of the ceiling run's ceilings and floors ...
    exact = exact_boundaries(tables[("ceiling", "ceilings")])
    got = pd.read_csv(study / "tables" / "envelope_boundaries.csv")
    np.testing.assert_allclose(got[exact.columns].to_numpy(dtype=float),
                               exact.to_numpy(dtype=float), rtol=1e-12)
    assert np.isfinite(got["lower_mass_at_0.5"]).all()
    # ... with the grid interpolation beside them (the map shares all three pressures)
    g = grid.set_index("surface_pressure")
    for level in ("0.95", "0.5", "0.05"):
        want = g.loc[got["surface_pressure"], f"mass_at_{level}"].to_numpy()
        np.testing.assert_allclose(got[f"mass_at_{level}_grid"], want, rtol=1e-12)
        np.testing.assert_allclose(got[f"mass_at_{level}_grid_diff"],
                                   want - got[f"mass_at_{level}"], rtol=1e-9, atol=1e-12)


def test_report_is_reproducible(tmp_path):
    tables = _synthetic_tables()
    study = write_study(tmp_path, tables)
    load, calls = _injected(tables)
    for d in ("a", "b"):
        build_report(study, tmp_path / d, load_run=load, n_boot=50, num_resamples=20,
                     figures=False)
    assert not list((tmp_path / "a" / "figures").glob("*.png"))
    for name in ("ceiling_spread", "sobol_indices"):
        a = pd.read_csv(tmp_path / "a" / "tables" / f"{name}.csv")
        b = pd.read_csv(tmp_path / "b" / "tables" / f"{name}.csv")
        pd.testing.assert_frame_equal(a, b)
    assert ("map", "points") in calls


def test_report_degrades_without_runs_and_manifest(tmp_path):
    tables = {("ceiling", "ceilings"): _synthetic_tables()[("ceiling", "ceilings")]}
    d = tmp_path / "bare"
    d.mkdir()
    load, _ = _injected(tables)
    paths = build_report(d, load_run=load, n_boot=50, figures=False)
    md = paths["markdown"].read_text()
    assert "no manifest.json" in md
    assert "run `sobol` not read" in md
    assert "At 1 bar the ceiling lies between" in md


def test_report_no_results_is_an_error(tmp_path):
    load, _ = _injected({})
    with pytest.raises(SfuqError, match="no stored results"):
        build_report(tmp_path, load_run=load)
    with pytest.raises(SfuqError, match="no such results directory"):
        build_report(tmp_path / "missing", load_run=load)


def _cli_available() -> bool:
    import importlib

    try:
        for name in cli.COMMANDS:
            importlib.import_module(f"sfuq.commands.{name}_command")
    except ImportError:
        return False
    return True


def test_report_command(tmp_path, capsys):
    import argparse

    from sfuq.commands import report_command as command

    pytest.importorskip("sfuq.results")
    assert "report" in cli.COMMANDS
    tables = _synthetic_tables()
    del tables[("sobol", "points")], tables[("sobol", "ceilings")]
    study = write_study(tmp_path, tables)
    out = tmp_path / "rep"
    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    args = parser.parse_args(["report", str(study), "--out", str(out), "--n-boot", "50",
                              "--seed", "0", "--no-figures"])
    assert args.func(args) == 0
    assert (out / "report.html").is_file()
    assert "report.md" in capsys.readouterr().out
    if not _cli_available():
        pytest.skip("other subcommands of sfuq.cli are not importable yet")
    assert cli.main(["report", str(study), "--out", str(tmp_path / "rep2"),
                     "--n-boot", "50", "--no-figures"]) == 0
    capsys.readouterr()
    assert cli.main(["report", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sfuq report: error:") and err.count("\n") == 1


def _sensitivity_points(n: int = 32, cap_breakers: bool = True) -> pd.DataFrame:
    """A Saltelli design on a 3 x 2 grid: demand dominated by structural fraction at low mass
    and by Isp at high mass; some samples have no vehicle (inf demand)."""
    u = _saltelli_unit(n, 3)
    masses, pressures = [0.5, 3.0, 15.0], [0.1, 10.0]
    mm, pp = np.meshgrid(masses, pressures, indexing="ij")
    df = _points(u, mm.ravel(), pp.ravel())
    uu = np.repeat(u, len(mm.ravel()), axis=0)
    m = df["planet_mass"].to_numpy()
    w = np.log(m / 0.5) / np.log(30.0)
    df["engine_demand"] = 10.0 ** ((1 - w) * 2.0 * uu[:, 0] + w * 2.0 * uu[:, 1] + 0.1 * m)
    if cap_breakers:
        df.loc[(df["planet_mass"] == 15.0) & (uu[:, 2] > 0.97), "engine_demand"] = np.inf
    return df


def test_report_sensitivity_map_section(tmp_path):
    tables = _synthetic_tables()
    tables[("sensitivity_map", "points")] = _sensitivity_points()
    study = write_study(tmp_path, tables)
    mpath = study / "manifest.json"
    m = json.loads(mpath.read_text())
    m["runs"]["sensitivity_map"].update(
        output="engine_demand", log10=True, cap=300.0, factors=NAMES, samples=32,
        second_order=False, design=SaltelliDesign(tuple(NAMES), 32, False).record(),
        problem={"num_vars": 3, "names": NAMES, "bounds": [[0, 1]] * 3})
    # the search bound recorded in the manifest, not the module constant, clips the ceiling
    m["ceiling_search"] = {"mass_range": [0.1, 40.0], "tol": 1e-3, "unit": "Earth masses"}
    del m["analyses"]["ceiling_clip"]
    mpath.write_text(json.dumps(m))
    paths = build_report(study, num_resamples=20, n_boot=50)
    md = paths["markdown"].read_text()
    assert "## Sensitivity map (run `sensitivity_map`)" in md
    assert "this study stores none" not in md
    pngs = {p.stem for p in (study / "figures").glob("*.png")}
    assert {"sensitivity_map_ST", "sensitivity_dominant"} <= pngs
    smap = pd.read_csv(study / "tables" / "sensitivity_map.csv")
    assert len(smap) == 6 * 3 and np.isfinite(smap["ST"]).all()
    dom = pd.read_csv(study / "tables" / "sensitivity_dominant.csv").set_index("planet_mass")
    assert (dom.loc[0.5, "dominant"] == "structural_fraction").all()
    assert (dom.loc[15.0, "dominant"] == "isp_upper").all()
    # the explicit rule: inf (no vehicle) and values above the cap become the cap, and it is said
    raw = tables[("sensitivity_map", "points")]["engine_demand"].to_numpy()
    n_clip = int((raw > 300.0).sum())
    assert np.isinf(raw).any() and n_clip > np.isinf(raw).sum()
    assert f"clipped at min(value, 300 F-1 equivalents) before the log10 ({n_clip} of " in md
    assert "Which assumption decides where (largest S_T of log10 engine demand): " in md
    nf = pd.read_csv(study / "tables" / "sobol_nonfinite.csv").set_index("output")
    assert nf.loc["ceiling_1bar", "rule"] == "clip:40"
    assert "searched upward from 0.1 to 40 Earth masses" in md
    assert "search range from the manifest" in md


@pytest.fixture(scope="module")
def smoke8(tmp_path_factory):
    """The smoke study at 8 samples, run once: the tests below report on copies of it (a report
    writes into the results directory)."""
    from sfuq.runner import run_study
    from sfuq.study import load_study

    out = tmp_path_factory.mktemp("smoke8") / "out"
    run_study(load_study("studies/smoke.toml").with_samples(8), out, quiet=True)
    return out


def test_a_report_with_workers_leaves_joblib_usable(smoke8, tmp_path):
    """The report's worker processes are joblib's kind of loky executor, so that a study run
    with n_jobs > 1 in the same process afterwards reuses or replaces them instead of failing."""
    from sfuq.runner import run_study
    from sfuq.study import load_study

    study = load_study("studies/smoke.toml").with_samples(8)
    shutil.copytree(smoke8, tmp_path / "a")
    assert not build_report(tmp_path / "a", figures=False, n_jobs=2)["failures"]
    m = run_study(study, tmp_path / "b", n_jobs=2, quiet=True)
    assert m["status"] == "complete" and m["backend"]["name"] == "loky"


def test_a_run_and_the_report_share_joblib_loky_workers(smoke8, tmp_path):
    """The report's loky workers (those of a process with other threads) and the engine's loky
    backend ask joblib for its reusable pool with the same settings, so that switching between
    a run and a report keeps the pool instead of starting a new one."""
    from sfuq.runner import run_study
    from sfuq.study import load_study

    study = load_study("studies/smoke.toml").with_samples(8)
    pool = report._loky_executor(2)
    pid = pool.submit(os.getpid).result()
    m = run_study(study, tmp_path / "b", n_jobs=2, quiet=True)
    assert m["status"] == "complete" and m["backend"]["name"] == "loky"
    again = report._loky_executor(2)
    assert again is pool and not again._flags.shutdown
    assert pid != os.getpid()
    run_study(study, tmp_path / "c", n_jobs=2, quiet=True)
    assert report._loky_executor(2) is pool


def test_the_help_of_report_and_compare_shows_the_defaults_the_analyses_use():
    from sfuq.commands import _stored
    from sfuq.report import _DEFAULTS

    for key, value in _stored.DEFAULTS.items():
        assert _DEFAULTS[key] == value, key
    helps = {}
    for name in ("report", "compare"):
        p = cli.build_parser()._subparsers._group_actions[0].choices[name]
        helps[name] = {a.dest: a.help for a in p._actions}
        # every analysis option is left to the analysis, which applies its default
        assert all(a.default is None for a in p._actions
                   if a.dest in ("seed", "n_boot", "num_resamples", "conf_level"))
    assert "default 1000" in helps["compare"]["n_boot"]
    assert "[analyses] n_boot, else 1000" in helps["report"]["n_boot"]


def test_the_report_stops_the_workers_it_started(smoke8, tmp_path):
    """Run from a single-threaded process (as the command line is), the report forks its
    worker processes (on Linux) and they are gone when it returns, so that they hold neither
    memory nor the results directory's lock. In a fresh interpreter, since this one may hold
    other tests' threads (then the report uses joblib's loky workers instead)."""
    import subprocess
    import sys

    shutil.copytree(smoke8, tmp_path / "a")
    code = f"""
import sys, threading, psutil
from concurrent.futures import ProcessPoolExecutor
import sfuq.report as report
made = []
class Spy(report.Workers):
    def _pool(self):
        ex = super()._pool()
        made.append(type(ex))
        return ex
report.make_parallel = Spy
assert threading.active_count() == 1
res = report.build_report({str(tmp_path / "a")!r}, n_jobs=2, n_boot=20)
assert not res["failures"], res["failures"]
if sys.platform.startswith("linux"):
    assert made and all(t is ProcessPoolExecutor for t in made), made
left = [p for p in psutil.Process().children(recursive=True)
        if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
assert not left or not sys.platform.startswith("linux"), left
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]


@pytest.mark.parametrize("broken", ["renamed", "raises"])
def test_the_report_pool_falls_back_when_joblib_changes_its_private_attributes(monkeypatch,
                                                                               broken):
    import joblib
    import joblib.executor

    class Parallel:
        def __init__(self, **kwargs):
            if broken == "raises":
                raise RuntimeError("another joblib")

        def __enter__(self):
            return self  # no _backend

        def __exit__(self, *exc):
            return False

    sentinel = object()
    monkeypatch.setattr(joblib, "Parallel", Parallel)
    monkeypatch.setattr(joblib.executor, "get_memmapping_executor",
                        lambda n, **kwargs: sentinel)
    assert report._loky_executor(2) is sentinel
