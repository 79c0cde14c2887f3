"""The registry of analyses: what each built-in analysis declares (report order, summary order,
bootstrap seed index, start order, options), what ``register`` refuses, and a toy plug-in
(``tests/heavy_ceilings.py``, outside ``src/``) that goes through run (its reduction computed in
loky workers), report, compare and verify."""

from __future__ import annotations

import importlib
import shutil
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses import ANALYSES, for_run, register, seed_index, summary_builders, unregister
from sfuq.analyses.base import COMMON_OPTIONS, Analysis, Option
from sfuq.compare import compare_studies
from sfuq.errors import InputFileError, SfuqError
from sfuq.report import build_report, execution_order
from sfuq.results import load_ceilings, verify_study
from sfuq.runner import run_study
from sfuq.study import analysis_options, load_study

ROOT = Path(__file__).resolve().parents[1]

SEEDS = {"spread": 0, "sobol": 1, "sensitivity_map": 2, "map": 3, "boundaries": 4,
         "planets": 5, "frontier": 6, "regional": 7, "shapley": 8,
         "model_form": 9}
"""The children of the report's SeedSequence the built-in analyses always drew from."""

REPORT_ORDER = ("spread", "sobol", "map", "sensitivity_map", "boundaries", "planets",
                "frontier", "regional", "shapley", "model_form")
SUMMARY_ORDER = ("spread", "sobol", "boundaries", "map", "sensitivity_map", "planets",
                 "frontier", "regional", "shapley", "model_form")
START_ORDER = ("sobol", "regional", "sensitivity_map", "map", "spread", "boundaries",
               "planets", "shapley", "frontier", "model_form")


# --- the registry ------------------------------------------------------------------------------


def test_the_builtin_analyses_keep_their_orders_and_seed_indices():
    assert tuple(a.name for a in ANALYSES) == REPORT_ORDER
    assert seed_index() == SEEDS
    assert tuple(b.__self__.name for b in summary_builders()) == SUMMARY_ORDER
    assert tuple(a.name for a in execution_order(ANALYSES)) == START_ORDER
    assert [a.name for a in for_run("ceiling")] == ["spread", "boundaries", "regional"]


def test_each_key_of_analyses_is_declared_once():
    keys = [k for k, _, _ in analysis_options()]
    assert len(keys) == len(set(keys))
    assert keys[:len(COMMON_OPTIONS)] == [o.name for o in COMMON_OPTIONS]
    assert {"sobol_nonfinite", "shapley_nonfinite", "rsa_targets"} <= set(keys)


class _Dummy(Analysis):
    run = "ceiling"

    def __init__(self, name, seed, options=()):
        self.name, self.seed_index, self.options = name, seed, options

    def reduce(self, columns, info):
        return {}

    def merge(self, parts, info):
        return None

    def section(self, rep, state, ctx):
        pass


@pytest.mark.parametrize(("name", "seed", "options", "message"), [
    ("spread", 50, (), "an analysis named 'spread' is already registered"),
    ("x", 3, (), "seed index 3 is already used by 'map'"),
    ("x", -1, (), "seed_index must be an integer >= 0"),
    ("x", 50, (Option("n_boot", "-", "-"),), "'n_boot' is already declared by the common"),
    ("x", 50, (Option("rsa_targets", "-", "-"),), "already declared by 'regional'"),
])
def test_register_refuses_a_taken_name_seed_index_or_option(name, seed, options, message):
    with pytest.raises(SfuqError, match=message):
        register(_Dummy(name, seed, options))
    assert tuple(a.name for a in ANALYSES) == REPORT_ORDER


def test_unregister_refuses_an_unknown_name():
    with pytest.raises(SfuqError, match="no analysis 'nope' is registered"):
        unregister("nope")


def test_shapley_nonfinite_is_settable_and_checked(tmp_path):
    body = ("\n[shapley]\npermutations = 2\nn_outer = 1\nn_inner = 2\nn_var = 4\n"
            "ceiling_pressures = [1.0]\n")
    ok = load_study(_folder(tmp_path / "a", body + '\n[analyses]\nshapley_nonfinite = '
                            '{ceiling_1bar = "error"}\n'))
    assert ok.analyses["shapley_nonfinite"] == {"ceiling_1bar": "error"}
    with pytest.raises(InputFileError, match="analyses.shapley_nonfinite.nope"):
        load_study(_folder(tmp_path / "b", body + '\n[analyses]\nshapley_nonfinite = '
                           '{nope = "error"}\n'))
    with pytest.raises(InputFileError, match="clip:<number>"):
        load_study(_folder(tmp_path / "c", body + '\n[analyses]\nshapley_nonfinite = '
                           '{ceiling_1bar = "clip:x"}\n'))


# --- a toy plug-in ---------------------------------------------------------------------------


def _folder(tmp_path: Path, runs: str) -> Path:
    (tmp_path / "priors").mkdir(parents=True)
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    path = tmp_path / "study.toml"
    path.write_text(textwrap.dedent("""\
        name = "heavy"
        priors = "priors/default.toml"
        seed = 5

        [execution]
        chunk_size = 64
        """) + textwrap.dedent(runs))
    return path


CEILING = "\n[ceiling]\nsamples = 32\npressures = [0.5, 1.0]\n"


@pytest.fixture
def heavy():
    """The toy plug-in, registered for one test (its module is importable from the tests
    folder, as loky workers import it)."""
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        toy = importlib.import_module("heavy_ceilings")
        plugin = toy.install()
        yield plugin
    finally:
        unregister("heavy_ceilings")
        sys.path.remove(str(Path(__file__).parent))


def test_the_toy_option_is_read_only_while_the_plugin_is_registered(tmp_path, heavy):
    path = _folder(tmp_path, CEILING + "\n[analyses]\nheavy_min_count = 2\n")
    assert load_study(path).analyses == {"heavy_min_count": 2}
    bad = _folder(tmp_path / "bad", CEILING + "\n[analyses]\nheavy_min_count = -1\n")
    with pytest.raises(InputFileError, match="analyses.heavy_min_count"):
        load_study(bad)
    unregister("heavy_ceilings")
    try:
        with pytest.raises(InputFileError, match="unknown key"):
            load_study(path)
    finally:
        register(heavy)


def test_a_toy_analysis_runs_in_workers_reports_compares_and_verifies(tmp_path, heavy):
    dirs = []
    for label, extra in (("a", ""), ("b", "\n[analyses]\nheavy_min_count = 3\n")):
        out = tmp_path / label / "out"
        m = run_study(load_study(_folder(tmp_path / label, CEILING + extra)), out, n_jobs=2,
                      quiet=True)
        assert m["backend"]["name"] == "loky" and len(m["runs"]["ceiling"]["chunks"]) > 1
        assert m["runs"]["ceiling"]["reductions"]["heavy_ceilings"] == 1
        verify_study(out)
        dirs.append(out)
    # the reductions the workers stored hold the counts of the stored ceilings
    ceilings = load_ceilings(dirs[0], "ceiling")
    res = build_report(dirs[0], tmp_path / "rep", figures=False, n_jobs=1)
    assert not res["failures"]
    t = pd.read_csv(tmp_path / "rep" / "tables" / "heavy_ceilings.csv")
    expected = ceilings.assign(above=ceilings["ceiling"] > 5.0).groupby(
        "surface_pressure")["above"].sum()
    assert t.set_index("surface_pressure")["above"].to_dict() == expected.to_dict()
    assert (t["flagged"] == (t["above"] >= 1)).all()
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## Heavy ceilings" in md
    assert f"{int(t['above'].sum())} of 64 ceilings lie above 5 Earth masses." in md
    res = compare_studies(dirs, tmp_path / "cmp", labels=["a", "b"], figures=False, n_jobs=1)
    assert not res["failures"]
    c = pd.read_csv(tmp_path / "cmp" / "tables" / "heavy_ceilings.csv")
    assert list(c.columns) == ["surface_pressure", "a", "b"]
    assert c["a"].tolist() == t["above"].tolist()
    assert "Heavy ceilings compared at 0.5, 1 bar." in (tmp_path / "cmp" / "report.md"
                                                         ).read_text()


class _Ghost(_Dummy):
    """A plug-in registered in the test process only (no ``module``)."""

    def reduce(self, columns, info):
        return {"n": np.array([len(columns["ceilings"]["ceiling"])])}


def test_a_plugin_without_its_module_is_refused_by_the_workers(tmp_path):
    """Registered in this process only, a plug-in is unknown to the loky workers (fresh
    interpreters that import the built-in analyses): the run fails naming it, instead of
    storing chunks without its reductions. In one process (n_jobs 1) it reduces."""
    ghost = register(_Ghost("ghost", 91))
    try:
        with pytest.raises(SfuqError, match=r"\['ghost'\] are not registered in this process"):
            run_study(load_study(_folder(tmp_path / "two", CEILING)), tmp_path / "two" / "out",
                      n_jobs=2, quiet=True)
        m = run_study(load_study(_folder(tmp_path / "one", CEILING)), tmp_path / "one" / "out",
                      n_jobs=1, quiet=True)
        assert m["runs"]["ceiling"]["reductions"]["ghost"] == ghost.version
    finally:
        unregister("ghost")


def test_the_report_draws_each_analysis_from_its_own_seed_child():
    # a plug-in with a later seed index changes no built-in analysis's generator
    old = np.random.default_rng(7).spawn(max(SEEDS.values()) + 1)
    new = np.random.default_rng(7).spawn(91)
    for name, i in SEEDS.items():
        assert np.array_equal(old[i].random(3), new[i].random(3)), name
