"""Scenarios: prior files that extend others (whole tables and single keys replaced, a cycle
refused), ``sfuq run --set`` recorded in the manifest and the report, and every file of the
chain hashed (a changed extended file refuses a resume)."""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.cli import main as cli_main
from sfuq.errors import InputFileError, SfuqError
from sfuq.priors import load_priors, parse_overrides, parse_priors
from sfuq.results import load_samples

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def pri(tmp_path):
    d = tmp_path / "priors"
    d.mkdir()
    for f in ("default.toml", "correlated.toml"):
        shutil.copy(ROOT / "priors" / f, d / f)
    return d


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


SCENARIO = """
    extends = "default.toml"

    [isp_lower]
    low = 340.0
    note = "scenario: only good kerosene engines"

    [drag_coefficient]
    dist = "fixed"
    value = 0.3
    unit = "-"
    source = "scenario"
    """


def test_extends_with_overrides(pri):
    base = load_priors(pri / "default.toml")
    s = load_priors(write(pri / "isp340.toml", SCENARIO))
    assert s["isp_lower"].dist == "uniform" and s["isp_lower"].args == {"low": 340.0,
                                                                         "high": 360.0}
    assert s["isp_lower"].source == base["isp_lower"].source  # a single key changed
    assert s["isp_lower"].note == "scenario: only good kerosene engines"
    assert s["drag_coefficient"].fixed and s.fixed == {"drag_coefficient": 0.3}
    assert s.sampled == tuple(n for n in base.sampled if n != "drag_coefficient")
    for name in s.sampled:
        if name != "isp_lower":
            assert s[name] == base[name], name
    # the description says which scenario this is, not the extended file's
    assert s.description.startswith("isp340: extends default.toml (Default priors")
    assert s.chain == ((pri / "isp340.toml").resolve(), (pri / "default.toml").resolve())
    assert Path(s.origins["isp_lower"]).name == "isp340.toml"
    assert Path(s.origins["structural_fraction"]).name == "default.toml"
    # the resolved priors are one file's data that gives back the same priors
    again = parse_priors(json.loads(json.dumps(s.resolved())))
    assert again.priors == s.priors and again.description == s.description


def test_chains_of_files_and_correlation_replaced_whole(pri):
    write(pri / "b.toml", 'extends = "correlated.toml"\ndescription = "b"\n'
          "[stage_reliability]\nhigh = 0.99\n")
    c = load_priors(write(pri / "c.toml", 'extends = "b.toml"\n[isp_upper]\nlow = 430.0\n'
                          '[correlation]\nmethod = "spearman"\npairs = []\n'))
    assert [p.name for p in c.chain] == ["c.toml", "b.toml", "correlated.toml"]
    assert c["stage_reliability"].args["high"] == 0.99 and c["isp_upper"].args["low"] == 430.0
    assert load_priors(pri / "b.toml").correlated and not c.correlated


def test_a_cycle_is_refused(pri):
    write(pri / "a.toml", 'extends = "b.toml"\n')
    write(pri / "b.toml", 'extends = "a.toml"\n')
    with pytest.raises(InputFileError) as info:
        load_priors(pri / "a.toml")
    msg = str(info.value)
    assert info.value.key == "extends" and "a.toml -> b.toml -> a.toml" in msg and "cycle" in msg
    write(pri / "self.toml", 'extends = "self.toml"\n')
    with pytest.raises(InputFileError, match="self.toml -> self.toml"):
        load_priors(pri / "self.toml")


@pytest.mark.parametrize("text,file,key,fragment", [
    ('extends = "default.toml"\n[isp_lower]\nlow = 400.0\n', "bad.toml", "isp_lower",
     "reversed bounds"),
    ('extends = "default.toml"\n[payload_mass]\nlow = 400.0\n', "bad.toml", "payload_mass",
     "does not have"),
    ('extends = "missing.toml"\n', "bad.toml", "extends", "not found"),
    ('extends = 3\n', "bad.toml", "extends", "expected the name of a prior file"),
    ('extends = "default.toml"\n[isp_lower]\nlo = 340.0\n', "bad.toml", "isp_lower",
     "unexpected argument(s) lo"),
])
def test_errors_name_the_file_that_made_them(pri, text, file, key, fragment):
    with pytest.raises(InputFileError) as info:
        load_priors(write(pri / "bad.toml", text))
    msg = str(info.value)
    assert Path(info.value.path).name == file and info.value.key == key, msg
    assert fragment in msg and "\n" not in msg


def test_overrides(pri):
    o = parse_overrides(["isp_lower.low=340", "drag_coefficient=0.3", "isp_upper.source=me"])
    assert o == {"isp_lower.low": 340.0, "drag_coefficient": 0.3, "isp_upper.source": "me"}
    s = load_priors(pri / "default.toml", o)
    assert s["isp_lower"].args["low"] == 340.0 and s.fixed == {"drag_coefficient": 0.3}
    assert s["isp_upper"].source == "me"
    assert s.overrides == ("isp_lower.low=340", "drag_coefficient=0.3", "isp_upper.source=me")
    assert s.origins["isp_lower"] == "--set isp_lower.low=340"
    for bad, fragment in ((["isp_lower"], "NAME=VALUE"), (["isp_lowr.low=3"], "unknown"),
                          (["isp_lower.low=abc"], "expected a number")):
        with pytest.raises(SfuqError, match=fragment):
            parse_overrides(bad)
    with pytest.raises(SfuqError, match="no table for payload_mass"):
        load_priors(pri / "default.toml", {"payload_mass.low": 3.0})
    with pytest.raises(InputFileError) as info:  # the override is named, not the file
        load_priors(pri / "default.toml", {"isp_lower.low": 370.0})
    assert str(info.value).startswith("--set isp_lower.low=370: isp_lower: reversed bounds")


# --- recorded in the manifest and the report --------------------------------------------------


STUDY = """
    priors = "priors/{priors}"
    seed = 3

    [ceiling]
    sampler = "mc"
    samples = 8
    pressures = [1.0]
    """


def test_set_is_recorded_in_the_manifest_and_the_report(pri, tmp_path, capsys):
    study = write(tmp_path / "s.toml", STUDY.format(priors="default.toml"))
    out = tmp_path / "out"
    argv = ["run", str(study), "--out", str(out), "--quiet", "--set", "isp_lower.low=340",
            "--set", "drag_coefficient=0.3"]
    assert cli_main(argv) == 0
    m = json.loads((out / "manifest.json").read_text())
    assert m["config"]["prior_overrides"] == ["isp_lower.low=340", "drag_coefficient=0.3"]
    assert m["priors"]["overrides"] == m["config"]["prior_overrides"]
    assert m["priors"]["resolved"]["isp_lower"]["low"] == 340.0
    assert "drag_coefficient" not in m["priors"]["sampled"]
    samples = load_samples(out, "ceiling")
    assert samples["isp_lower"].min() >= 340.0 and "drag_coefficient" not in samples
    assert cli_main(["report", str(out), "--no-figures", "--n-jobs", "1"]) == 0
    md = (out / "report.md").read_text()
    assert "`sfuq run --set`): `isp_lower.low=340`, `drag_coefficient=0.3`" in md
    settings = pd.read_csv(out / "tables" / "settings.csv").set_index("setting")
    assert settings.loc["prior overrides (--set)", "value"] == ("isp_lower.low=340, "
                                                                 "drag_coefficient=0.3")
    table = pd.read_csv(out / "tables" / "priors.csv").set_index("parameter")
    assert table.loc["isp_lower", "distribution"] == "uniform(low=340, high=360)"
    assert table.loc["isp_lower", "set in"] == "--set isp_lower.low=340"
    assert table.loc["isp_upper", "set in"] == "default.toml"
    # a resume must use the same overrides
    capsys.readouterr()
    assert cli_main(["run", str(study), "--out", str(out), "--quiet", "--resume",
                     "--set", "isp_lower.low=345"]) == 2
    assert "--set" in capsys.readouterr().err
    assert cli_main([*argv, "--resume"]) == 0
    # a bad --set is one line, exit 2
    assert cli_main(["run", str(study), "--out", str(tmp_path / "x"), "--set", "isp_lowr=3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown parameter 'isp_lowr'" in err


def test_every_file_of_the_chain_is_hashed(pri, tmp_path, capsys):
    write(pri / "isp340.toml", SCENARIO)
    study = write(tmp_path / "s.toml", STUDY.format(priors="isp340.toml"))
    out = tmp_path / "out"
    assert cli_main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    m = json.loads((out / "manifest.json").read_text())
    chain = m["priors"]["chain"]
    assert [Path(c["path"]).name for c in chain] == ["isp340.toml", "default.toml"]
    from sfuq.study import sha256_file

    assert [c["sha256"] for c in chain] == [sha256_file(c["path"]) for c in chain]
    assert cli_main(["report", str(out), "--no-figures", "--n-jobs", "1"]) == 0
    md = (out / "report.md").read_text()
    assert "Description: isp340: extends default.toml" in md
    links = pd.read_csv(out / "tables" / "prior_chain.csv")
    assert [Path(f).name for f in links["file"]] == ["isp340.toml", "default.toml"]
    assert links.columns.tolist() == ["file", "role", "sha256"]
    assert links["sha256"].tolist() == [c["sha256"] for c in chain]
    samples = load_samples(out, "ceiling")
    assert np.all(samples["isp_lower"].between(340.0, 360.0))
    # the extended file changes: the results no longer match it, a resume is refused
    default = pri / "default.toml"
    default.write_text(default.read_text().replace("high = 465.0", "high = 470.0"))
    capsys.readouterr()
    assert cli_main(["run", str(study), "--out", str(out), "--quiet", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "default.toml" in err and "extended by isp340.toml" in err and "changed" in err
    assert cli_main(["report", str(out), "--no-figures", "--n-jobs", "1"]) == 0
    # the report reads nothing outside the results: it shows the hashes recorded at the run
    links = pd.read_csv(out / "tables" / "prior_chain.csv")
    assert links["sha256"].tolist() == [c["sha256"] for c in chain]
    assert sha256_file(default) != chain[1]["sha256"]
    assert "the file itself is not read" in (out / "report.md").read_text()
    # the report still shows the priors the samples were drawn from
    table = pd.read_csv(out / "tables" / "priors.csv").set_index("parameter")
    assert table.loc["isp_upper", "distribution"] == "uniform(low=420, high=465)"
