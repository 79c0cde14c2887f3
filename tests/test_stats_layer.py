"""The statistics layer stays below the studies: what sfuq.stats imports (imports inside functions
counted), that no module of the statistics, run-kind and analysis packages has a twin of the same
name at the top of the package, and that they import no private name of another module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "sfuq"

STATS_MAY_IMPORT = {"sfuq.errors", "sfuq.conventions", "sfuq.priors", "sfuq.priors.copula",
                    "sfuq.sampling"}
"""The sfuq modules an estimator may use (a distribution, a design's layout); no study, run,
results directory or report."""


def _module(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, absolute module, imported names) of every sfuq import in a file."""
    me = _module(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("sfuq"):
                out.append((node.lineno, mod, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name, []) for a in node.names if a.name.startswith("sfuq")]
    return out


@pytest.mark.parametrize("path", sorted((SRC / "stats").glob("*.py")), ids=lambda p: p.name)
def test_the_estimators_import_no_study_aware_module(path):
    for line, mod, names in _imports(path):
        targets = {f"{mod}.{n}" if mod == "sfuq" else mod for n in names} or {mod}
        for target in targets:
            assert target.startswith("sfuq.stats") or target in STATS_MAY_IMPORT, (
                f"{path.name}:{line} imports {target}")


@pytest.mark.parametrize("package", ["stats", "runs", "analyses"])
def test_no_module_name_is_both_at_the_top_and_in_a_subpackage(package):
    top = {p.stem for p in SRC.glob("*.py") if p.stem != "__init__"}
    inner = {p.stem for p in (SRC / package).glob("*.py") if p.stem != "__init__"}
    assert not top & inner, f"{sorted(top & inner)} in sfuq/ and sfuq/{package}/"


@pytest.mark.parametrize("package", ["stats", "runs", "analyses"])
def test_no_private_name_of_another_module_is_imported(package):
    for path in sorted((SRC / package).glob("*.py")):
        me = _module(path)
        for line, mod, names in _imports(path):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            assert mod == me or not private, f"{path.name}:{line} imports {private} from {mod}"
