"""The documentation: the file-format and results references against what the code accepts and
writes, every ``sfuq`` command line of the pages against the command's parser, the site's build
with warnings as errors, and no shipped file pointing at the project's tracker or outside the
repository. (The pages' Python examples run from docs/conftest.py; the docstrings' examples
under pytest's doctest.)"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sfuq import catalog, priors
from sfuq.cli import build_parser
from sfuq.errors import InputFileError
from sfuq.params import PARAMETERS
from sfuq.priors import DISTRIBUTIONS, parse_priors
from sfuq.runner import CEILING_OUTPUTS, POINT_OUTPUTS, UNITS, run_study
from sfuq.sampling import SAMPLERS
from sfuq.study import (
    RUN_NAMES,
    SECTION_KEYS,
    SENSITIVITY_OUTPUTS,
    load_study,
    parse_study,
)

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_PRIORS = ROOT / "priors" / "default.toml"


def _load_reference():
    spec = importlib.util.spec_from_file_location(
        "docs_reference", ROOT / "docs" / "scripts" / "reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


reference = _load_reference()

MODEL_FORM_RECORD_KEYS = ("forms", "form_weights", "weights_source", "row_layout")
"""Run-record keys only a [model_form] run writes."""
PAGES = reference.pages()
FILES_PAGE = PAGES["reference/files.md"]
RESULTS_PAGE = PAGES["reference/results.md"]


def _valid_keys(exc: InputFileError) -> list[str]:
    """The key list of an "unknown key; valid keys ... are: a, b" error."""
    m = re.search(r"unknown key; valid keys.* are: (.*)$", str(exc))
    assert m, f"not an unknown-key error: {exc}"
    return [k.strip() for k in m.group(1).split(",")]


def _study_with(section: str, table) -> dict:
    """A study whose only doubtful table is ``section`` (the others valid)."""
    data = {"priors": str(DEFAULT_PRIORS), "seed": 1}
    if section not in RUN_NAMES:
        data["ceiling"] = {"samples": 1, "pressures": [1.0]}
    data[section] = table
    return data


PROBES = {
    "": lambda bogus: {**_study_with("ceiling", {"samples": 1, "pressures": [1.0]}), **bogus},
    "grid": lambda bogus: _study_with("map", {"samples": 1, "planet_mass": bogus,
                                              "surface_pressure": [1.0]}),
    "planets.sobol": lambda bogus: _study_with("planets", {
        "catalog": str(ROOT / "planets" / "known.csv"), "samples": 1, "sobol": bogus}),
    "frontier.axis": lambda bogus: _study_with("frontier", {"x": bogus}),
    "sobol.outputs": lambda bogus: _study_with("sobol", {"samples": 4, "outputs": [
        {"quantity": "ceiling", "surface_pressure": 1.0, **bogus}]}),
    "model_form.forms": lambda bogus: _study_with("model_form", {
        "samples": 1, "forms": [{"ascent": "budget", **bogus}, {"ascent": "integrated"}]}),
    "sensitivity_map.output": lambda bogus: _study_with("sensitivity_map", {
        "samples": 4, "planet_mass": [1.0], "surface_pressure": [1.0],
        "output": {"quantity": "launch_mass", **bogus}}),
}
"""Section -> a study in which only that section holds an unknown key, for the sections that
are not a top-level table (a top-level table is probed by itself)."""


def _accepted_keys(section: str, tmp_path: Path) -> list[str]:
    """The keys a section's reader accepts, from the error an unknown key gets."""
    bogus = {"no_such_key": 1}
    if section in PROBES:
        data = PROBES[section](bogus)
    elif "." in section:
        pytest.fail(f"no probe for the nested section [{section}]: add one to PROBES")
    else:
        data = _study_with(section, bogus)
    with pytest.raises(InputFileError, match="unknown key") as err:
        parse_study(data, tmp_path / "probe.toml")
    return _valid_keys(err.value)


# ---------------------------------------------------------------------------------------------
# Study files


@pytest.mark.parametrize("section", list(SECTION_KEYS))
def test_study_readers_accept_exactly_the_documented_keys(section, tmp_path):
    assert _accepted_keys(section, tmp_path) == list(SECTION_KEYS[section])


def test_every_table_of_a_study_file_is_a_documented_section(tmp_path):
    top = _accepted_keys("", tmp_path)
    tables = [k for k, s in SECTION_KEYS[""].items() if s.type.startswith("table")]
    assert set(RUN_NAMES) <= set(tables)
    assert all(t in top for t in tables)
    for t in tables:
        if t != "analyses":  # passed through to the report, any keys
            assert t in SECTION_KEYS, f"[{t}] has no table of keys in SECTION_KEYS"


def _page_sections(page: str) -> dict[str, str]:
    """Heading text -> the text under it, up to the next heading."""
    parts = re.split(r"^#{2,4} (.+)$", page, flags=re.MULTILINE)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def _table_keys(text: str) -> list[str]:
    """First-column keys (`key`) of the Markdown table rows in ``text``."""
    return re.findall(r"^\| `([^`]+)` \|", text, flags=re.MULTILINE)


def test_file_format_page_lists_every_study_key_and_no_other():
    sections = _page_sections(FILES_PAGE)
    for section, keys in SECTION_KEYS.items():
        title = reference.section_title(section)
        assert title in sections, f"no section {title!r} on the file-format page"
        assert _table_keys(sections[title]) == list(keys)
    # the allowed values shown are the code's own
    assert SECTION_KEYS["sensitivity_map"]["output"].allowed.split(", ") == list(
        SENSITIVITY_OUTPUTS)
    assert SECTION_KEYS["ceiling"]["sampler"].allowed.split(", ") == [
        k for k in SAMPLERS if k != "saltelli"]


def test_every_number_of_a_study_file_has_a_unit_and_nothing_else_does():
    numeric = ("number", "integer", "list of numbers", "list of [mass, pressure]")
    for section, keys in SECTION_KEYS.items():
        for key, spec in keys.items():
            where = f"[{section}] {key} ({spec.type})"
            if spec.type.startswith(numeric):
                assert spec.unit, f"{where}: no unit"
            else:
                assert not spec.unit, f"{where}: a unit for a value that is not a number"


def test_the_output_tables_apply_their_documented_defaults_and_ranges(tmp_path):
    from sfuq.outputs import (
        NONFINITE_RULES,
        OUTPUT_KEY_SPECS,
        QUANTITIES,
        SENSITIVITY_OUTPUT_KEY_SPECS,
        TRANSFORMS,
        output_name,
    )

    sobol, smap = SECTION_KEYS["sobol.outputs"], SECTION_KEYS["sensitivity_map.output"]
    assert sobol is OUTPUT_KEY_SPECS and smap is SENSITIVITY_OUTPUT_KEY_SPECS
    assert sobol["quantity"].allowed.split(", ") == list(QUANTITIES)
    assert smap["quantity"].allowed.split(", ") == list(SENSITIVITY_OUTPUTS)
    assert sobol["nonfinite"].allowed.split(", ") == list(NONFINITE_RULES)
    for spec in (sobol["transform"], smap["transform"]):
        assert spec.allowed.split(";")[0].split(", ") == list(TRANSFORMS)

    def outputs(*tables):
        data = _study_with("sobol", {"samples": 4, "outputs": list(tables)})
        return parse_study(data, tmp_path / "s.toml").sobol.outputs

    def sensitivity(table):
        data = _study_with("sensitivity_map", {"samples": 4, "planet_mass": [1.0],
                                               "surface_pressure": [1.0], "output": table})
        return parse_study(data, tmp_path / "s.toml").sensitivity_map

    # the defaults shown are the ones applied
    vehicle, ceiling = outputs({"quantity": "launch_mass", "planet_mass": 2.0,
                                "surface_pressure": 0.0}, {"quantity": "ceiling",
                                                           "surface_pressure": 1.0})
    assert sobol["transform"].default == '"none"' and not vehicle.log10
    assert sobol["nonfinite"].default == '"clip" for the ceiling, else "error"'
    assert (ceiling.nonfinite, vehicle.nonfinite) == ("clip", "error")
    assert vehicle.name == output_name("launch_mass", 2.0, 0.0, "none")
    assert sobol["name"].default.endswith(output_name("launch_mass", 6.0, 1.0, "log10"))
    s = sensitivity({"quantity": "launch_mass"})
    assert smap["transform"].default == '"log10"' and s.log10
    assert s.cap == QUANTITIES["launch_mass"].cap
    # the ranges shown are the ones enforced: surface_pressure >= 0 (0 was accepted above),
    # planet_mass > 0, cap > 0
    assert (sobol["surface_pressure"].allowed, sobol["planet_mass"].allowed,
            smap["cap"].allowed) == (">= 0", "> 0", "> 0")
    for table, key in (({"quantity": "launch_mass", "planet_mass": 2.0,
                         "surface_pressure": -1e-9}, "surface_pressure"),
                       ({"quantity": "launch_mass", "planet_mass": 0.0,
                         "surface_pressure": 1.0}, "planet_mass")):
        with pytest.raises(InputFileError) as err:
            outputs(table)
        assert err.value.key == f"sobol.outputs[0].{key}"
    with pytest.raises(InputFileError) as err:
        sensitivity({"quantity": "launch_mass", "cap": 0.0})
    assert err.value.key == "sensitivity_map.output.cap"
    assert sensitivity({"quantity": "launch_mass", "cap": 1e-300}).cap == 1e-300


def test_shipped_studies_use_only_documented_keys():
    for path in sorted((ROOT / "studies").glob("*.toml")):
        load_study(path)  # strict: an undocumented key would be refused


# ---------------------------------------------------------------------------------------------
# Prior files


def test_file_format_page_lists_every_distribution_parameter_and_prior_key():
    rows = _table_keys(FILES_PAGE)
    for d in DISTRIBUTIONS.values():
        row = re.search(rf"^\| `{d.name}` \| (.*?) \|", FILES_PAGE, flags=re.MULTILINE)
        assert row, d.name
        assert re.findall(r"`(\w+)`", row.group(1)) == list(d.args)
    for name in PARAMETERS:
        assert name in rows
    for key in (*priors._META_KEYS, *priors._TOP_LEVEL_KEYS, *priors._CORRELATION_KEYS):
        assert key in rows
    for method in priors.CORRELATION_METHODS:
        assert method in rows


def _prior(**extra):
    return {"dist": "uniform", "low": 0.06, "high": 0.14, "unit": "-", "source": "test", **extra}


def test_prior_reader_accepts_the_documented_keys_and_refuses_others():
    ps = parse_priors({"description": "d", "structural_fraction": _prior(note="n"),
                       "isp_lower": {"dist": "uniform", "low": 300.0, "high": 360.0,
                                     "unit": "s", "source": "test"},
                       "correlation": {"method": "spearman", "source": "s", "note": "n",
                                       "pairs": [["structural_fraction", "isp_lower", 0.3]]}})
    assert ps.correlated
    assert set(reference.PRIOR_META) == {"dist", "unit", "source", "note"}
    with pytest.raises(InputFileError, match="unexpected argument"):
        parse_priors({"structural_fraction": _prior(no_such_key=1.0)})
    with pytest.raises(InputFileError, match="unknown key") as err:
        parse_priors({"structural_fraction": _prior(), "isp_lower": _prior(unit="s"),
                      "correlation": {"method": "spearman", "pairs": [], "no_such_key": 1}})
    assert _valid_keys(err.value) == list(reference.CORRELATION_KEYS)


def test_a_key_the_reference_does_not_describe_stops_the_build(monkeypatch):
    monkeypatch.setattr(catalog, "_COLUMNS", (*catalog._COLUMNS, "pl_new_column"))
    with pytest.raises(reference.DocsDrift, match="pl_new_column"):
        reference.catalog_columns()
    monkeypatch.setattr(priors, "_CORRELATION_KEYS", ("method", "pairs"))
    with pytest.raises(reference.DocsDrift, match="not in the code: source, note"):
        reference.correlation_keys()


# ---------------------------------------------------------------------------------------------
# Planet catalogs


def test_file_format_page_lists_every_catalog_column_provenance_and_flag():
    rows = _table_keys(FILES_PAGE)
    for key in (*catalog._COLUMNS, *catalog.PROVENANCES, *catalog.FLAGS):
        assert key in rows, key


# ---------------------------------------------------------------------------------------------
# Results


@pytest.fixture(scope="module")
def smoke_results(tmp_path_factory):
    """The smoke study (all four runs) at 8 samples, two chunks per run where it can."""
    study = load_study(ROOT / "studies" / "smoke.toml").with_samples(8)
    study = study.with_execution(chunk_size=64)
    out = tmp_path_factory.mktemp("smoke")
    return run_study(study, out, quiet=True, overwrite=True), out


def test_results_page_documents_every_manifest_key_of_a_run(smoke_results):
    manifest, out = smoke_results
    assert set(manifest) <= set(reference.MANIFEST_KEYS)
    assert set(reference.MANIFEST_KEYS) - set(manifest) <= {"error"}  # a failed run's only
    seen = set()
    for rec in manifest["runs"].values():
        assert set(rec) <= set(reference.RUN_RECORD_KEYS), set(rec) - set(
            reference.RUN_RECORD_KEYS)
        seen |= set(rec)
        for chunk in rec["chunks"].values():
            assert set(chunk) == set(reference.CHUNK_KEYS)
    # keep_points is recorded only when false; the smoke study has no [model_form] run, whose
    # record keys tests/test_model_form_run.py checks against this page
    assert set(reference.RUN_RECORD_KEYS) - seen <= {"keep_points", *MODEL_FORM_RECORD_KEYS}
    for key in (*reference.MANIFEST_KEYS, *reference.RUN_RECORD_KEYS, *reference.CHUNK_KEYS):
        assert f"| `{key}` |" in RESULTS_PAGE
    assert manifest["units"] == UNITS


def test_results_page_documents_every_column_and_file(smoke_results):
    manifest, out = smoke_results
    sampled = set(manifest["priors"]["sampled"])
    documented = set(_table_keys(RESULTS_PAGE))
    layout = RESULTS_PAGE.split("## Layout", 1)[1].split("##", 1)[0]
    patterns = {"samples.parquet": r"samples\.parquet",
                "chunk-NNNNN.points.parquet": r"chunk-\d{5}\.points\.parquet",
                "chunk-NNNNN.ceilings.parquet": r"chunk-\d{5}\.ceilings\.parquet",
                "chunk-NNNNN.reductions.npz": r"chunk-\d{5}\.reductions\.npz",
                "merged-NNNNN.reductions.npz": r"merged-\d{5}\.reductions\.npz"}
    for name in patterns:
        assert name in layout
    for run in manifest["runs"]:
        for f in (out / "runs" / run).iterdir():
            assert any(re.fullmatch(p, f.name) for p in patterns.values()), f
            if f.suffix == ".parquet":
                cols = set(pq.read_schema(f).names)
                assert cols - sampled <= documented, cols - sampled - documented
    for name in (*POINT_OUTPUTS, *CEILING_OUTPUTS):
        row = re.search(rf"^\| `{name}` \| ([^|]+) \|", RESULTS_PAGE, flags=re.MULTILINE)
        assert row and row.group(1).strip() == UNITS.get(name, "-"), name
    for top in (p.name for p in out.iterdir()):
        assert top in layout, f"{top} is not in the layout"


# ---------------------------------------------------------------------------------------------
# Command lines and the site


def _shell_blocks(text: str):
    """The command lines of the shell blocks: every line of a ``sh`` or ``bash`` block, the
    ``$ `` lines of a ``console`` block (the others are output); continued lines joined."""
    for kind, block in re.findall(r"^```(sh|bash|console)\n(.*?)^```", text,
                                  flags=re.MULTILINE | re.DOTALL):
        block = re.sub(r"\\\n\s*", " ", block)
        lines = block.splitlines()
        if kind == "console":
            lines = [line[2:] for line in lines if line.startswith("$ ")]
        yield "\n".join(lines)


def _sfuq_lines():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md")),
             *sorted((ROOT / "docs" / "scripts").glob("*.md.in"))]
    for path in files:
        for block in _shell_blocks(path.read_text()):
            for line in block.splitlines():
                for cmd in line.split(" #", 1)[0].split("&&"):
                    cmd = cmd.strip().rstrip("&").strip()
                    if cmd.startswith("sfuq "):
                        yield path.relative_to(ROOT), cmd


SFUQ_LINES = list(_sfuq_lines())


def test_the_pages_show_command_lines():
    assert len(SFUQ_LINES) >= 20
    assert {str(p) for p, _ in SFUQ_LINES} >= {"README.md", "docs/tutorial.md"}


@pytest.mark.parametrize("where,line", SFUQ_LINES, ids=[f"{p}:{l}" for p, l in SFUQ_LINES])
def test_every_command_line_of_the_pages_parses(where, line, capsys):
    try:
        args = build_parser().parse_args(shlex.split(line)[1:])
    except SystemExit:
        pytest.fail(f"{where}: `{line}` does not parse: {capsys.readouterr().err.strip()}")
    assert callable(args.func)


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    # make test installs the docs extra; make test-min (the dev extra at its floors) does not
    pytest.importorskip("mkdocs", reason="the docs extra (make docs) is not installed")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "DISABLE_MKDOCS_2_WARNING": "true",
           "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for page in ("model", "checked", "tutorial", "python", "reference/files",
                 "reference/results", "reference/api"):
        assert (tmp_path / "site" / page / "index.html").is_file(), page
    api = (tmp_path / "site" / "reference" / "api" / "index.html").read_text()
    assert "sfuq.model.solve" in api and "planet_radius" in api
    assert not re.search(r":(func|class|data|mod):", api)  # Sphinx roles shown as code


def test_readme_points_to_the_model_page():
    readme = (ROOT / "README.md").read_text()
    assert "docs/model.md" in readme
    assert "make docs" in readme


# ---------------------------------------------------------------------------------------------
# No pointers users cannot follow

_FORBIDDEN = (
    re.compile("issue" + r" #\d"),                 # the project's tracker
    re.compile(re.escape("MODEL" + ".md")),        # a specification outside the repository
    re.compile(re.escape(".." + "/shared")),
    re.compile(re.escape("/work" + "/")),
)
_TEXT = {".py", ".md", ".toml", ".txt", ".csv", ".in", ".yml", ".yaml", ".cfg", ".json", ""}


def _shipped_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
        files = [ROOT / f for f in out]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (e.g. an sdist)
        skip = {".git", ".venv", "site", "reports", "__pycache__", ".pytest_cache"}
        files = [p for p in ROOT.rglob("*") if p.is_file()
                 and not skip & set(p.relative_to(ROOT).parts)]
    # benchmarks/results.json is measurement output (machine, timings, a failed benchmark's
    # traceback), not text written for users
    return [f for f in files if f.is_file() and (f.suffix in _TEXT or f.name == "Makefile")
            and f.relative_to(ROOT).as_posix() != "benchmarks/results.json"]


def test_no_shipped_file_points_to_the_tracker_or_outside_the_repository():
    files = _shipped_files()
    assert any(f.name == "README.md" for f in files) and len(files) > 50
    bad = []
    for f in files:
        for i, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
            if any(p.search(line) for p in _FORBIDDEN):
                bad.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()[:100]}")
    assert not bad, "\n".join(bad)


# ---------------------------------------------------------------------------------------------
# The file examples in the readers' docstrings


def _literal_blocks(doc: str) -> list[str]:
    """The reST literal blocks (after a line ending in ``::``) of a docstring, dedented."""
    blocks, lines = [], doc.splitlines()
    for i, line in enumerate(lines):
        if line.rstrip().endswith("::"):
            body = []
            for nxt in lines[i + 1:]:
                if nxt.strip() and not nxt.startswith("    "):
                    break
                body.append(nxt[4:])
            # a paragraph of prose inside the block (a note between tables) is not part of
            # the example: keep the paragraphs that start as TOML does
            paras = "\n".join(body).strip("\n").split("\n\n")
            blocks.append("\n\n".join(
                q for q in paras if re.match(r"\s*(\[|[A-Za-z_]\w* = )", q)))
    return blocks


def test_the_study_file_example_of_sfuq_study_loads(tmp_path):
    import tomllib

    import sfuq.study

    (block,) = _literal_blocks(sfuq.study.__doc__)
    data = tomllib.loads(block)
    (tmp_path / "priors").mkdir()
    (tmp_path / "priors" / "default.toml").write_text(DEFAULT_PRIORS.read_text())
    (tmp_path / "planets").mkdir()
    (tmp_path / "planets" / "known.csv").write_text((ROOT / "planets" / "known.csv").read_text())
    (tmp_path / "studies").mkdir()
    study = parse_study(data, tmp_path / "studies" / "example.toml")
    assert set(study.runs) == set(RUN_NAMES)


def test_the_prior_file_examples_of_sfuq_priors_load():
    import tomllib

    blocks = _literal_blocks(priors.__doc__)[:2]  # a parameter table, then [correlation]
    base = tomllib.loads(DEFAULT_PRIORS.read_text())
    data = {**base, **tomllib.loads(blocks[0]), **tomllib.loads(blocks[1])}
    ps = parse_priors(data)
    assert ps["structural_fraction"].describe() == "uniform(low=0.06, high=0.14)"
    assert ps.correlated


def test_every_module_with_a_docstring_example_is_doctested():
    import tomllib

    paths = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"][
        "ini_options"]["testpaths"]
    with_examples = {str(f.relative_to(ROOT)) for f in (ROOT / "src" / "sfuq").rglob("*.py")
                     if ">>> " in f.read_text()}
    assert with_examples and with_examples <= set(paths), with_examples - set(paths)
