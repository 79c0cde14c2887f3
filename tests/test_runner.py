"""The engine: stored tables, manifest, bit-identical backends, resume, verified loading."""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq import runner
from sfuq.errors import InputFileError, SfuqError
from sfuq.results import load_ceilings, load_manifest, load_run, load_samples, verify_study
from sfuq.runner import POINT_OUTPUTS, evaluate_chunk, run_study
from sfuq.sampling import sample
from sfuq.study import RUN_NAMES, load_study, sha256_file

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
name = "t"
priors = "priors/default.toml"
seed = 5

[ceiling]
sampler = "lhs"
samples = 6
pressures = [0.1, 1.0]

[sobol]
samples = 4
ceiling_pressures = [1.0]
points = [[1.0, 1.0], [10.0, 1.0]]

[map]
sampler = "sobol"
samples = 8
planet_mass = [0.5, 2.0, 8.0, 15.0]
surface_pressure = [0.1, 1.0]

[execution]
chunk_size = 48
"""
# chunk sizes (a ceiling counts as 20 evaluations): ceiling 1 sample (2 x 20), sobol 2 rows
# (2 + 20 each), map 1 sample (8 points and a ceiling at each of its 2 pressures)
N_CHUNKS = {"ceiling": 6, "sobol": 20, "map": 8}


def make_folder(base: Path, study: str = STUDY, priors: str = "default.toml") -> Path:
    base.mkdir(parents=True, exist_ok=True)
    (base / "priors").mkdir(exist_ok=True)
    shutil.copy(ROOT / "priors" / priors, base / "priors" / "default.toml")
    (base / "study.toml").write_text(textwrap.dedent(study))
    return base / "study.toml"


def chunk_hashes(manifest):
    return {run: {k: {t: f["sha256"] for t, f in c["files"].items()}
                  for k, c in rec["chunks"].items()}
            for run, rec in manifest["runs"].items()}


def all_tables(out: Path) -> dict[tuple[str, str], pd.DataFrame]:
    m = load_manifest(out)
    return {(run, t): load_run(out, run, t) for run, rec in m["runs"].items()
            for t in rec["tables"]}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The test study, run sequentially once."""
    base = tmp_path_factory.mktemp("ref")
    path = make_folder(base)
    out = base / "out"
    manifest = run_study(load_study(path), out, quiet=True)
    return path, out, manifest


class Counter:
    """Wraps evaluate_chunk; counts calls and optionally raises after ``fail_after`` calls."""

    def __init__(self, fail_after=None):
        self.calls = 0
        self.fail_after = fail_after

    def __call__(self, task):
        if self.fail_after is not None and self.calls >= self.fail_after:
            raise RuntimeError("simulated crash")
        self.calls += 1
        return evaluate_chunk(task)


def copy_results(reference, tmp_path):
    path, out, _ = reference
    shutil.copytree(path.parent, tmp_path / "copy", ignore=shutil.ignore_patterns("out"))
    shutil.copytree(out, tmp_path / "copy" / "out")
    return tmp_path / "copy" / "study.toml", tmp_path / "copy" / "out"


# --- what is stored -----------------------------------------------------------------------------


def test_manifest_records_provenance(reference):
    path, out, m = reference
    assert m == load_manifest(out)
    assert m["status"] == "complete"
    assert m["sfuq_version"]
    assert "git_commit" in m
    assert m["study"]["sha256"] == sha256_file(path)
    assert m["priors"]["sha256"] == sha256_file(path.parent / "priors" / "default.toml")
    assert m["seed"] == 5
    assert m["machine"]["cpu_count"] >= 1 and m["machine"]["platform"]
    assert m["backend"]["name"] == "sequential"
    assert m["timings"]["seconds"] > 0
    for run, n in N_CHUNKS.items():
        rec = m["runs"][run]
        assert rec["status"] == "complete"
        assert rec["n_chunks"] == n == len(rec["chunks"])
        for c in rec["chunks"].values():
            for f in c["files"].values():
                assert (out / "runs" / run / f["file"]).is_file()
                assert len(f["sha256"]) == 64 and f["rows"] > 0
    assert m["runs"]["sobol"]["rows"] == 4 * (8 + 2)
    assert not list(out.rglob("*.tmp"))


def test_tables_hold_samples_parameters_and_outputs(reference):
    path, out, m = reference
    study = load_study(path)
    names = list(study.priors.sampled)
    pts = load_run(out, "map", "points")
    assert len(pts) == 8 * 4 * 2 == m["runs"]["map"]["table_rows"]["points"]
    assert list(pts.columns) == ["sample", "planet_mass", "surface_pressure", *names,
                                 *POINT_OUTPUTS]
    assert isinstance(pts["binding"].dtype, pd.CategoricalDtype)
    assert set(pts["binding"].cat.categories) == {"none", "engines", "launch_mass", "staging"}
    assert pts["feasible"].dtype == bool and pts["spacefaring"].dtype == bool
    assert not (pts["spacefaring"] & ~pts["feasible"]).any()
    assert ((pts["binding"] == "none") == pts["feasible"]).all()
    np.testing.assert_array_equal(pts["sample"], np.repeat(np.arange(8), 8))
    # parameters in the table are the stored sample matrix
    smp = load_samples(out, "map").set_index("sample")
    np.testing.assert_array_equal(pts[names].to_numpy(), smp.loc[pts["sample"], names].to_numpy())
    # and the stored sample is the study's map child of SeedSequence(seed)
    child = np.random.SeedSequence(5).spawn(len(RUN_NAMES))[RUN_NAMES.index("map")]
    expect = sample(study.priors, 8, "sobol", rng=np.random.default_rng(child))
    np.testing.assert_array_equal(smp[names].to_numpy(), expect)
    # the launch mass grows with planet mass at fixed parameters where feasible
    one = pts[(pts["sample"] == 0) & (pts["surface_pressure"] == 1.0)]
    lm = one["launch_mass"].to_numpy()
    assert np.all(np.diff(lm[np.isfinite(lm)]) > 0)

    cei = load_ceilings(out, "ceiling")
    assert list(cei.columns) == ["sample", "surface_pressure", *names, "floor", "ceiling",
                                 "ceiling_binding"]
    assert len(cei) == 6 * 2
    assert ((cei["ceiling"] > 1.0) & (cei["ceiling"] < 100.0) | np.isinf(cei["ceiling"])).all()
    # the floor depends only on the sample's mass-radius exponent
    from sfuq.geophysics import geophysical_floor

    np.testing.assert_array_equal(cei["floor"], geophysical_floor(cei["mass_radius_exponent"]))
    # the map run finds every sample's ceiling and floor at each of its pressures
    mc = load_ceilings(out, "map")
    assert len(mc) == 8 * 2 and list(mc.columns) == list(cei.columns)
    np.testing.assert_array_equal(mc["surface_pressure"], np.tile([0.1, 1.0], 8))

    sob = load_run(out, "sobol", "points")
    assert len(sob) == 40 * 2
    child = np.random.SeedSequence(5).spawn(3)[RUN_NAMES.index("sobol")]
    salt = sample(study.priors, 4, "saltelli", rng=np.random.default_rng(child))
    np.testing.assert_array_equal(sob[names].to_numpy()[::2], salt)  # SALib row order
    assert len(load_ceilings(out, "sobol")) == 40


def test_paper_priors_give_the_nominal_ceiling(tmp_path):
    path = make_folder(tmp_path, 'priors = "priors/default.toml"\nseed = 1\n[ceiling]\n'
                       'sampler = "mc"\nsamples = 2\npressures = [1.0]\n', priors="paper.toml")
    run_study(load_study(path), tmp_path / "out", quiet=True)
    cei = load_ceilings(tmp_path / "out", "ceiling")
    np.testing.assert_allclose(cei["ceiling"], 11.58, atol=0.01)  # docs/model.md nominal at 1 bar
    assert (cei["ceiling_binding"] == "engines").all()


def test_a_run_does_not_depend_on_the_other_runs(reference, tmp_path):
    _, out, m = reference
    only_map = STUDY[: STUDY.index("[ceiling]")] + STUDY[STUDY.index("[map]"):]
    path = make_folder(tmp_path, only_map)
    m2 = run_study(load_study(path), tmp_path / "out", quiet=True)
    assert list(m2["runs"]) == ["map"]
    assert chunk_hashes(m2)["map"] == chunk_hashes(m)["map"]


# --- reproducibility across backends ------------------------------------------------------------


def test_two_loky_workers_are_bit_identical(reference, tmp_path):
    path, out, m = reference
    m2 = run_study(load_study(path), tmp_path / "out", n_jobs=2, quiet=True)
    assert m2["backend"]["name"] == "loky" and m2["backend"]["n_jobs"] == 2
    assert chunk_hashes(m2) == chunk_hashes(m)
    ref, new = all_tables(out), all_tables(tmp_path / "out")
    for key in ref:
        pd.testing.assert_frame_equal(new[key], ref[key], check_exact=True)


def test_dask_local_cluster_is_bit_identical(reference, tmp_path):
    from dask.distributed import LocalCluster

    path, out, m = reference
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        m2 = run_study(load_study(path), tmp_path / "out", scheduler=cluster.scheduler_address,
                       quiet=True)
    assert m2["backend"]["name"] == "dask"
    assert m2["backend"]["scheduler"].startswith("tcp://127.0.0.1:")
    assert chunk_hashes(m2) == chunk_hashes(m)
    ref, new = all_tables(out), all_tables(tmp_path / "out")
    for key in ref:
        pd.testing.assert_frame_equal(new[key], ref[key], check_exact=True)


# --- resume ---------------------------------------------------------------------------------------


def test_resume_recomputes_only_deleted_chunks(reference, tmp_path, monkeypatch):
    path, out = copy_results(reference, tmp_path)
    (out / "runs" / "map" / "chunk-00001.points.parquet").unlink()
    (out / "runs" / "ceiling" / "chunk-00004.ceilings.parquet").unlink()
    (out / "runs" / "sobol" / "chunk-00011.ceilings.parquet").unlink()
    counter = Counter()
    monkeypatch.setattr(runner, "evaluate_chunk", counter)
    m = run_study(load_study(path), out, resume=True, quiet=True)
    assert counter.calls == 3
    assert m["status"] == "complete"
    assert m["sessions"][-1]["computed"] == 3 and m["sessions"][-1]["resume"] is True
    assert chunk_hashes(m) == chunk_hashes(reference[2])
    verify_study(out)


def test_resume_after_a_crash(reference, tmp_path, monkeypatch):
    path = make_folder(tmp_path)
    out = tmp_path / "out"
    crash = Counter(fail_after=13)
    monkeypatch.setattr(runner, "evaluate_chunk", crash)
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_study(load_study(path), out, quiet=True)
    m = load_manifest(out)
    assert m["status"] == "failed" and "simulated crash" in m["error"]
    assert sum(len(r["chunks"]) for r in m["runs"].values()) == 13
    with pytest.raises(SfuqError, match="not complete"):
        load_run(out, "sobol", "points")
    partial = load_run(out, "sobol", "points", allow_incomplete=True)
    assert 0 < len(partial) < 80
    counter = Counter()
    monkeypatch.setattr(runner, "evaluate_chunk", counter)
    m = run_study(load_study(path), out, resume=True, quiet=True)
    assert counter.calls == sum(N_CHUNKS.values()) - 13
    assert chunk_hashes(m) == chunk_hashes(reference[2])
    # resuming a complete study computes nothing
    counter.calls = 0
    run_study(load_study(path), out, resume=True, quiet=True)
    assert counter.calls == 0


def test_fresh_run_recomputes_everything(reference, tmp_path, monkeypatch):
    path, out = copy_results(reference, tmp_path)
    counter = Counter()
    monkeypatch.setattr(runner, "evaluate_chunk", counter)
    # a fresh run into a directory that holds a study must be asked for
    with pytest.raises(SfuqError, match="already holds study 't'.*--overwrite"):
        run_study(load_study(path), out, quiet=True)
    assert counter.calls == 0
    run_study(load_study(path), out, overwrite=True, quiet=True)
    assert counter.calls == sum(N_CHUNKS.values())


def test_resume_refuses_a_changed_study(reference, tmp_path):
    path, out = copy_results(reference, tmp_path)
    path.write_text(path.read_text() + "# edited\n")
    with pytest.raises(SfuqError, match="study file changed"):
        run_study(load_study(path), out, resume=True, quiet=True)


def test_resume_refuses_changed_priors(reference, tmp_path):
    path, out = copy_results(reference, tmp_path)
    priors = path.parent / "priors" / "default.toml"
    priors.write_text(priors.read_text().replace("high = 0.14", "high = 0.15"))
    with pytest.raises(SfuqError, match="priors file changed"):
        run_study(load_study(path), out, resume=True, quiet=True)


def test_resume_refuses_other_sample_sizes(reference, tmp_path):
    path, out = copy_results(reference, tmp_path)
    with pytest.raises(SfuqError, match="configuration differs"):
        run_study(load_study(path).with_samples(2), out, resume=True, quiet=True)


def test_resume_without_results(tmp_path):
    path = make_folder(tmp_path)
    with pytest.raises(SfuqError, match="nothing to resume"):
        run_study(load_study(path), tmp_path / "out", resume=True, quiet=True)


# --- verified loading ---------------------------------------------------------------------------


def test_truncated_chunk_is_reported(reference, tmp_path):
    _, out = copy_results(reference, tmp_path)
    f = out / "runs" / "map" / "chunk-00001.points.parquet"
    f.write_bytes(f.read_bytes()[:-100])
    with pytest.raises(InputFileError, match=r"chunk-00001\.points\.parquet.*truncated"):
        load_run(out, "map")


def test_tampered_chunk_is_reported(reference, tmp_path):
    _, out = copy_results(reference, tmp_path)
    f = out / "runs" / "ceiling" / "chunk-00001.ceilings.parquet"
    data = bytearray(f.read_bytes())
    data[len(data) // 2] ^= 0xFF
    f.write_bytes(bytes(data))
    with pytest.raises(InputFileError, match=r"chunk-00001\.ceilings\.parquet.*altered"):
        load_ceilings(out, "ceiling")


def test_missing_chunk_file_and_entry_are_reported(reference, tmp_path):
    _, out = copy_results(reference, tmp_path)
    (out / "runs" / "map" / "chunk-00000.points.parquet").unlink()
    with pytest.raises(InputFileError, match="missing"):
        load_run(out, "map")
    m = json.loads((out / "manifest.json").read_text())
    del m["runs"]["sobol"]["chunks"]["4"]
    (out / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InputFileError, match=r"19 chunk\(s\) recorded, 20 expected"):
        load_run(out, "sobol")


def test_load_errors_name_the_problem(reference, tmp_path):
    _, out, _ = reference
    with pytest.raises(InputFileError, match="no such run"):
        load_run(out, "nope")
    with pytest.raises(InputFileError, match="no 'points' table"):
        load_run(out, "ceiling", "points")
    with pytest.raises(InputFileError, match="no manifest"):
        load_run(tmp_path, "map")


# --- command line -------------------------------------------------------------------------------


def cli(argv):
    from sfuq.cli import _Parser
    from sfuq.commands import run_command as cmd

    parser = _Parser(prog="sfuq")
    cmd.register(parser.add_subparsers(dest="command", parser_class=_Parser))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_run_with_overrides(tmp_path, capsys):
    path = make_folder(tmp_path)
    out = tmp_path / "cli"
    assert cli(["run", str(path), "--out", str(out), "--samples", "2", "--n-jobs", "1"]) == 0
    captured = capsys.readouterr()
    assert "complete" in captured.out and str(out) in captured.out
    assert "it/s" not in captured.err and "chunk/s" not in captured.err  # not a TTY: no bar
    m = load_manifest(out)
    assert m["config"]["runs"]["map"]["samples"] == 2
    assert m["runs"]["sobol"]["rows"] == 2 * 10
    assert cli(["run", str(path), "--out", str(out), "--samples", "2", "--resume",
                "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    with pytest.raises(SfuqError, match="configuration differs"):
        cli(["run", str(path), "--out", str(out), "--resume", "--quiet"])


# --- sensitivity map run and the recorded ceiling search ----------------------------------------

SMAP_STUDY = """\
name = "s"
priors = "priors/default.toml"
seed = 5

[sensitivity_map]
samples = 4
planet_mass = [0.5, 4.0, 15.0]
surface_pressure = [0.1, 10.0]

[execution]
chunk_size = 30
"""


def test_sensitivity_map_run_stores_a_saltelli_design_on_the_grid(tmp_path):
    from sfuq.analyses.sensitivity_map import map_outputs

    path = make_folder(tmp_path, SMAP_STUDY)
    study = load_study(path)
    out = tmp_path / "out"
    m = run_study(study, out, quiet=True)
    rec = m["runs"]["sensitivity_map"]
    names = list(study.priors.sampled)
    assert rec["status"] == "complete" and rec["tables"] == ["points"]
    assert rec["rows"] == 4 * (8 + 2)
    assert rec["n_chunks"] == 40 // (30 // 6)
    assert rec["problem"]["names"] == names and rec["factors"] == names
    assert rec["second_order"] is False and rec["groups"] == {}
    assert (rec["output"], rec["log10"], rec["cap"]) == ("engine_demand", True, 1.0e6)
    assert rec["planet_mass"] == [0.5, 4.0, 15.0] and rec["surface_pressure"] == [0.1, 10.0]
    assert "ceiling_search" not in rec  # no ceilings in this run
    pts = load_run(out, "sensitivity_map", "points")
    assert len(pts) == 40 * 6 == rec["table_rows"]["points"]
    assert list(pts.columns) == ["sample", "planet_mass", "surface_pressure", *names,
                                 *POINT_OUTPUTS]
    # the design is the run's child (index 3) of SeedSequence(seed), in SALib's row order
    child = np.random.SeedSequence(5).spawn(len(RUN_NAMES))[RUN_NAMES.index("sensitivity_map")]
    salt = sample(study.priors, 4, "saltelli", rng=np.random.default_rng(child))
    np.testing.assert_array_equal(pts[names].to_numpy()[::6], salt)
    y, masses, pressures = map_outputs(pts)
    assert y.shape == (40, 3, 2)
    np.testing.assert_array_equal(masses, [0.5, 4.0, 15.0])
    # a run's seed does not depend on the other runs: the same design alone or with a map
    both = SMAP_STUDY.replace("[execution]", "[map]\nsamples = 2\nplanet_mass = [1.0]\n"
                              "surface_pressure = [1.0]\n\n[execution]")
    m2 = run_study(load_study(make_folder(tmp_path / "b", both)), tmp_path / "b" / "out",
                   quiet=True)
    assert chunk_hashes(m2)["sensitivity_map"] == chunk_hashes(m)["sensitivity_map"]


def test_ceiling_search_is_recorded_and_used(reference):
    import dataclasses
    import io

    import pyarrow.parquet as pq

    from sfuq.envelope import CEILING_TOL, MASS_SEARCH_RANGE

    path, _, m = reference
    expect = {"mass_range": list(MASS_SEARCH_RANGE), "tol": CEILING_TOL, "unit": "Earth masses"}
    assert m["ceiling_search"] == expect
    assert m["runs"]["ceiling"]["ceiling_search"] == expect
    assert m["runs"]["sobol"]["ceiling_search"] == expect
    assert m["runs"]["map"]["ceiling_search"] == expect  # for the map's crossing masses
    tasks = list(runner.iter_chunk_tasks(load_study(path)))
    ceiling_tasks = [t for t in tasks if t.pressures is not None and len(t.pressures)]
    assert ceiling_tasks and all(t.mass_range == MASS_SEARCH_RANGE and t.tol == CEILING_TOL
                                 for t in ceiling_tasks)
    # the recorded range is what the search uses: a narrower one censors every ceiling
    res = evaluate_chunk(dataclasses.replace(ceiling_tasks[0], mass_range=(0.1, 2.0)))
    table = pq.read_table(io.BytesIO(res["tables"]["ceilings"][0])).to_pandas()
    assert np.isinf(table["ceiling"]).all()


def test_resume_refuses_a_changed_ceiling_search(reference, tmp_path):
    path, out = copy_results(reference, tmp_path)
    mpath = out / runner.MANIFEST_NAME
    m = json.loads(mpath.read_text())
    m["runs"]["ceiling"]["ceiling_search"]["tol"] = 0.01
    mpath.write_text(json.dumps(m))
    with pytest.raises(SfuqError, match="ceiling search range differs"):
        run_study(load_study(path), out, resume=True, quiet=True)


# --- where no vehicle exists ----------------------------------------------------------------------

NO_VEHICLE_STUDY = """\
name = "nv"
priors = "priors/default.toml"
seed = 3

[map]
sampler = "mc"
samples = 6
planet_mass = [1.0, 4.0, 10.0, 20.0]
surface_pressure = [0.1, 1.0]

[execution]
chunk_size = 40
"""
NO_VEHICLE = {"max_stages": 3}
"""With at most three stages no vehicle lifts off from 10 or 20 Earth masses, and one does from
1 and 4: the map holds points with and without a vehicle."""


@pytest.fixture(scope="module")
def no_vehicle(tmp_path_factory):
    """The study above, run once: (study, results directory)."""
    base = tmp_path_factory.mktemp("nv")
    study = load_study(make_folder(base, NO_VEHICLE_STUDY), NO_VEHICLE)
    run_study(study, base / "out", quiet=True)
    return study, base / "out"


def solved_again(study, pts: pd.DataFrame):
    """The stored rows solved again: the Solution whose outputs the table holds."""
    from sfuq.model import Params, solve

    params = Params(**study.priors.fixed,
                    **{p: pts[p].to_numpy(dtype=float) for p in study.priors.sampled})
    return solve(pts["planet_mass"].to_numpy(dtype=float),
                 pts["surface_pressure"].to_numpy(dtype=float), params, staging=study.staging)


def test_stored_points_are_missing_where_no_vehicle_exists(no_vehicle):
    import pyarrow.parquet as pq

    from sfuq.model import NO_VEHICLE_MASKED

    study, out = no_vehicle
    pts = load_run(out, "map", "points")
    sol = solved_again(study, pts)
    none = np.ma.getmaskarray(sol.stages)
    assert 0 < none.sum() < none.size
    np.testing.assert_array_equal(pts["binding"] == "staging", none)
    frame = sol.to_frame()
    for name in NO_VEHICLE_MASKED:  # as Solution.to_frame gives them: NaN, or NA for counts
        np.testing.assert_array_equal(pts[name].isna(), none, err_msg=name)
        pd.testing.assert_series_equal(pts[name], frame[name], check_dtype=False,
                                       check_exact=True)
    assert pts["stages"].dtype == "Int32" and pts["engines"].dtype == "Int32"
    assert np.isposinf(pts.loc[none, "launch_mass"]).all()  # the mass diverges: inf, as solved
    # the chunk files themselves hold nulls: pandas alone averages only the vehicles that exist
    files = sorted((out / "runs" / "map").glob("chunk-*.points.parquet"))
    start, with_none = 0, 0
    for f in files:
        table = pq.read_table(f)
        rows = slice(start, start + table.num_rows)
        start += table.num_rows
        chunk = pd.read_parquet(f)
        vehicle = ~none[rows]
        with_none += int((~vehicle).any())
        for name in NO_VEHICLE_MASKED:
            assert table.column(name).null_count == int((~vehicle).sum()), (f.name, name)
            want = np.ma.getdata(getattr(sol, name))[rows][vehicle].astype(float).mean()
            assert chunk[name].mean() == pytest.approx(want, rel=1e-12), (f.name, name)
        feasible = chunk["feasible"].to_numpy()
        assert chunk.loc[feasible, "launch_mass"].mean() == pytest.approx(
            sol.launch_mass[rows][feasible].mean(), rel=1e-12)
    assert start == len(pts) and with_none >= 2


def test_missing_values_are_bit_identical_across_workers(no_vehicle, tmp_path):
    study, out = no_vehicle
    m2 = run_study(study, tmp_path / "out", n_jobs=2, quiet=True)
    assert m2["backend"]["name"] == "loky"
    assert chunk_hashes(m2) == chunk_hashes(load_manifest(out))


# --- the sampled parameters are stored once per sample (format 4) ------------------------------


def _rewrite_chunks(out: Path, run: str, table: str, edit) -> None:
    """Replace every ``table`` chunk of ``run`` by ``edit(pyarrow table)`` and record the new
    files' sizes and hashes, as a writer of that data would have."""
    import hashlib
    import io

    import pyarrow.parquet as pq

    mpath = out / runner.MANIFEST_NAME
    m = json.loads(mpath.read_text())
    for c in m["runs"][run]["chunks"].values():
        f = c["files"][table]
        path = out / "runs" / run / f["file"]
        buf = io.BytesIO()
        pq.write_table(edit(pq.read_table(path)), buf)
        data = buf.getvalue()
        path.write_bytes(data)
        f.update(bytes=len(data), sha256=hashlib.sha256(data).hexdigest())
    mpath.write_text(json.dumps(m))


def test_chunks_store_the_parameters_once_in_the_sample_table(reference):
    import pyarrow.parquet as pq

    from sfuq.results import iter_chunk_tables

    path, out, m = reference
    names = list(load_study(path).priors.sampled)
    assert m["format"] == 4
    for run, rec in m["runs"].items():
        assert rec["joined_columns"] == names
        for c in rec["chunks"].values():
            for t in ("points", "ceilings"):
                if t in c["files"]:
                    cols = pq.read_schema(out / "runs" / run / c["files"][t]["file"]).names
                    assert cols[0] == "sample" and not set(cols) & set(names), (run, t)
    smp = load_samples(out, "map")
    # a reader asking for some columns gets the sample's parameters on every row, in its order
    want = ["isp_lower", "launch_mass", "structural_fraction"]
    got = [ch["points"] for ch in iter_chunk_tables(out, "map", ["points"], {"points": want})]
    assert all(list(g) == want for g in got)
    pts = load_run(out, "map", "points", columns=["sample", *want])
    for name in ("isp_lower", "structural_fraction"):
        expect = smp[name].to_numpy()[pts["sample"].to_numpy()]
        np.testing.assert_array_equal(np.concatenate([g[name] for g in got]), expect)
        np.testing.assert_array_equal(pts[name].to_numpy(), expect)


def test_results_that_store_the_parameters_in_every_chunk_still_read(reference, tmp_path):
    """A directory of format 3 (the parameters in every chunk, no joined_columns) reads the
    same tables."""
    path, out = copy_results(reference, tmp_path)
    before = all_tables(out)
    smp = {run: load_samples(out, run) for run in load_manifest(out)["runs"]}
    for run, rec in load_manifest(out)["runs"].items():
        for t in rec["tables"]:
            def inline(table, run=run, joined=tuple(rec["joined_columns"])):
                at = table.column_names.index("surface_pressure") + 1
                ids = table.column("sample").to_numpy()
                for k, name in enumerate(joined):
                    table = table.add_column(at + k, name,
                                             [smp[run][name].to_numpy()[ids]])
                return table
            _rewrite_chunks(out, run, t, inline)
    m = json.loads((out / runner.MANIFEST_NAME).read_text())
    m["format"] = 3
    for rec in m["runs"].values():
        rec.pop("joined_columns")
    (out / runner.MANIFEST_NAME).write_text(json.dumps(m))
    after = all_tables(out)
    assert before.keys() == after.keys()
    for k in before:
        pd.testing.assert_frame_equal(before[k], after[k], check_exact=True)
    # read, but not resumed: this sfuq writes format 4 only
    with pytest.raises(SfuqError, match="results of format 3, written by an older sfuq"):
        run_study(load_study(path), out, resume=True, quiet=True)


def test_a_chunk_pointing_outside_the_sample_table_is_refused(reference, tmp_path):
    import pyarrow as pa

    _, out = copy_results(reference, tmp_path)
    rows = load_manifest(out)["runs"]["map"]["rows"]

    def shift(table):
        ids = pa.array(table.column("sample").to_numpy() + rows)
        return table.set_column(0, "sample", ids)

    _rewrite_chunks(out, "map", "points", shift)
    with pytest.raises(InputFileError, match=r"chunk-00000\.points\.parquet.*sample indices "
                       rf"outside the sample table's rows 0 to {rows - 1}"):
        load_run(out, "map", "points")
    # a reader that asks only for stored columns does not need the sample table
    assert len(load_run(out, "map", "points", columns=["launch_mass"])) == 8 * 8


# --- flushing a run's files before its record says complete ----------------------------------


def _flush_record(tmp_path: Path) -> tuple[Path, dict]:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    chunks = {}
    for i in range(2):
        (run_dir / f"c{i}.npz").write_bytes(b"x")
        chunks[str(i)] = {"files": {"t": {"file": f"c{i}.npz"}}}
    return run_dir, {"chunks": chunks, "status": "running"}


def _failing_flush(bad: str, exc: BaseException):
    real = runner._flush

    def flush(run_dir, names, directory=False):
        if bad in names:
            raise exc
        return real(run_dir, names, directory)

    return flush


def test_a_run_whose_chunk_failed_to_flush_is_never_marked_complete(tmp_path, monkeypatch):
    """The last chunk's flush fails: the error is raised by the settle that finds it, and the
    run's own (later, successful) flush must not mark the run complete afterwards."""
    import errno

    run_dir, rec = _flush_record(tmp_path)
    monkeypatch.setattr(runner, "_flush", _failing_flush("c1.npz", OSError(errno.EIO, "EIO")))
    flushes = runner._Completions()
    flushes.chunk(run_dir, rec["chunks"]["0"]["files"])
    flushes.chunk(run_dir, rec["chunks"]["1"]["files"])
    flushes.run(run_dir, rec)
    for _, _, job in flushes.pending:
        job.exception()  # wait: every flush done
    with pytest.raises(OSError):
        flushes.settle()
    flushes.settle(wait=True, errors=False)  # as after a failure of the study
    flushes.close()
    assert rec["status"] == "running"


def test_a_run_whose_files_flush_is_marked_complete_and_its_directory_flushed(tmp_path,
                                                                               monkeypatch):
    run_dir, rec = _flush_record(tmp_path)
    dirs = []
    real = runner._flush_directory
    monkeypatch.setattr(runner, "_flush_directory", lambda p: (dirs.append(p), real(p)))
    flushes = runner._Completions()
    flushes.chunk(run_dir, rec["chunks"]["0"]["files"])
    flushes.run(run_dir, rec)
    flushes.settle(wait=True)
    flushes.close()
    assert rec["status"] == "complete" and dirs == [run_dir]


def test_ctrl_c_while_settling_after_a_failure_is_not_swallowed(tmp_path, monkeypatch):
    run_dir, rec = _flush_record(tmp_path)
    monkeypatch.setattr(runner, "_flush", _failing_flush("c0.npz", KeyboardInterrupt()))
    flushes = runner._Completions()
    flushes.chunk(run_dir, rec["chunks"]["0"]["files"])
    with pytest.raises(KeyboardInterrupt):
        flushes.settle(wait=True, errors=False)
    flushes.close()


def test_flush_skips_a_removed_file_but_raises_other_errors(tmp_path, monkeypatch):
    import errno

    run_dir, _ = _flush_record(tmp_path)
    runner._flush(run_dir, ["gone.npz", "c0.npz"])  # removed since: skipped
    real = runner.os.open

    def broken(path, *args, **kwargs):
        if str(path).endswith("c0.npz"):
            raise OSError(errno.EIO, "EIO", str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(runner.os, "open", broken)
    with pytest.raises(OSError, match="EIO"):
        runner._flush(run_dir, ["c0.npz"])


def test_a_directory_the_file_system_cannot_flush_is_passed_over(tmp_path, monkeypatch):
    import errno

    def refuse(fd):
        raise OSError(errno.EINVAL, "EINVAL")

    monkeypatch.setattr(runner.os, "fsync", refuse)
    runner._flush_directory(tmp_path)  # no error
