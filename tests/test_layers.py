"""The layer contract of the package, checked on its import graph (read with ``ast``, nothing
imported).

Every ``import`` and ``from ... import`` of a module under ``src/sfuq`` counts, those inside
functions included; relative imports are resolved, and ``from pkg import name`` where
``pkg.name`` is a module is an import of that module (else of ``pkg``). The checks:

(a) no import cycle among the modules of the package;
(b) each module imports only modules of its own layer or of lower ones (:data:`LAYERS`), and
    every module belongs to a layer;
(c) no private name (a leading underscore, not a dunder) is imported from another module of the
    package, with ``from x import _y`` or as ``x._y`` on an imported module; the compiled kernel
    ``sfuq._kernel`` is imported, as a module, only by :data:`KERNEL_USERS`;
(d) no function outside the compiled kernel is longer than :data:`MAX_FUNCTION_LINES` lines;
(e) no module name exists both at the top of the package and in a subpackage;
(f) an import of the package inside a function is one of :data:`DEFERRED`, each with its reason
    (the package docstring, :mod:`sfuq`, lists them for readers), and importing the study
    parser or the report loads neither the compiled kernel nor matplotlib's figures where that
    is the reason.

The layers (:data:`LAYERS`) are the target layout of the package with two placements the code
showed better: ``outputs`` (the outputs a Sobol' or sensitivity-map table names) sits with the
run kinds, whose tables it parses, because its non-finite rule is a statistic's
(:mod:`sfuq.stats.nonfinite`); and ``columns`` (the columns a solution is stored as) sits in the
model layer, below the run kinds and the engine that both store solutions. ``storage`` and the
engine are two layers (the engine writes through the storage, never the reverse), and the
analyses lie below the study, which reads their options.

A check that fails today is marked ``xfail(strict=True)`` with the figures of today in its
reason: once the code meets it, the mark makes the test fail, and the mark goes. Each failing
check prints its violations (``pytest -rx`` shows the reason, ``-s`` the list).
"""

from __future__ import annotations

import ast
import fnmatch
import os
import subprocess
import sys
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

PACKAGE = "sfuq"
SRC = Path(__file__).resolve().parents[1] / "src"

LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    # leaf modules every layer shares: the package's namespace (its version), errors,
    # conventions, the figure layout, user paths, the study-table reader, physical constants
    ("base", ("__init__", "errors", "conventions", "figstyle", "inputfiles", "reader",
              "constants")),
    # the model: parameters, the physics modules, the readable reference, the compiled kernel,
    # and the columns a solution is stored as
    ("model", ("params", "atmosphere", "geophysics", "planet", "staging", "engines",
               "missions", "reference", "_jit", "_kernel", "model", "envelope", "columns",
               "_ascent", "ascent", "_dvsplit", "dvsplit", "forms")),
    # distributions, their files and dependence; samplers and designs; measured planets
    ("data", ("priors", "priors.*", "copula", "sampling", "sampling.*", "catalog",
              "measurements", "massradius")),
    # estimators with no study knowledge: intervals, sketches, Sobol', Shapley, delta/PAWN
    ("stats", ("stats", "stats.*")),
    # one module per run kind: its study table, design, stored columns, seed index; and the
    # outputs a run's table names (their non-finite rule is a statistic's)
    ("runs", ("runs", "runs.*", "outputs")),
    # one module per analysis: reduce, merge, section, figures, options, compare hook; they
    # know the runs' records, never the engine, the storage or the report
    ("analyses", ("analyses", "analyses.*")),
    # the study file: its tables are the run kinds', its [analyses] options the analyses'
    ("study", ("study", "plausibility")),
    # the results directory and its manifest, locks, integrity, fingerprints
    ("storage", ("storage", "storage.*", "lock", "integrity", "fingerprint")),
    # chunks, backends, resume; reading stored runs back; planet probabilities
    ("engine", ("engine", "engine.*", "runner", "results", "probability")),
    # the document model, the report and the comparison
    ("report", ("report", "report.*", "compare", "compare.*", "scenario", "paper",
                "figures_paper")),
    ("cli", ("cli", "commands", "commands.*")),
)
"""Layers from the bottom up, each with the patterns (:mod:`fnmatch`, names relative to the
package; the package itself is ``__init__``) of its modules. A module imports only its own layer
and those below."""

KERNEL = f"{PACKAGE}._kernel"
KERNEL_USERS = (f"{PACKAGE}.model", f"{PACKAGE}.envelope", f"{PACKAGE}._dvsplit",
                f"{PACKAGE}.dvsplit")
"""The only modules that import the compiled kernel."""

MAX_FUNCTION_LINES = 120

DEFERRED: dict[tuple[str, str], str] = {
    ("model", "_kernel"): "one vehicle of sfuq solve runs the kernel interpreted, without numba",
    ("runner", "envelope"): "the compiled kernel stays out of the report (results imports runner)",
    ("runner", "model"): "the compiled kernel stays out of the report (results imports runner)",
    ("runner", "forms"): "the compiled kernel stays out of the report (results imports runner)",
    ("forms", "dvsplit"): "the optimal split's compiled code only for the rows that use it",
    ("runs.planets", "model"): "the compiled kernel stays out of the study parser (it imports "
                               "every run kind)",
    ("runs.planets", "forms"): "the compiled kernel stays out of the study parser (it imports "
                               "every run kind)",
    ("study", "analyses"): "the analyses (and matplotlib) stay out of the study parser",
    ("analyses.base", "model"): "the compiled kernel stays out of the report",
    ("analyses.common", "envelope"): "the compiled kernel stays out of the report",
    ("analyses.frontier", "model"): "the compiled kernel stays out of the report",
    ("analyses.maps", "envelope"): "the compiled kernel stays out of the report",
    ("analyses.model_form", "forms"): "the compiled kernel stays out of the report",
    ("analyses.spread", "forms"): "the compiled kernel stays out of the report",
    ("analyses.spread", "model"): "the compiled kernel stays out of the report",
    ("analyses.planets", "model"): "the compiled kernel stays out of the report",
    ("analyses.regional", "stats.delta"): "the compiled delta estimator (numba) stays out of "
                                           "the report's imports",
    ("stats.sobol", "stats.sobol_sums"): "the compiled Sobol' bootstrap sums (numba) stay out "
                                         "of the report's imports",
    ("storage", "analyses.base"): "the analyses (and matplotlib) stay out of the readers that "
                                  "unpack no reduction (sfuq verify)",
    ("commands.reproduce_command", "figures_paper"): "seaborn and the paper's figures only "
                                                     "when sfuq reproduce draws them",
    # one rule for every command module: it imports at its top only what builds its parser
    # (sfuq.conventions, sfuq.errors, sfuq.constants), and what runs the command in the
    # functions that run it
    **dict.fromkeys([
        ("commands.compare_command", "compare"),
        ("commands.priors_command", "priors"),
        ("commands.priors_command", "sampling"),
        ("commands.report_command", "report"),
        ("commands.reproduce_command", "paper"),
        ("commands.run_command", "integrity"),
        ("commands.run_command", "plausibility"),
        ("commands.run_command", "priors"),
        ("commands.run_command", "runner"),
        ("commands.run_command", "study"),
        ("commands.solve_command", "geophysics"),
        ("commands.solve_command", "model"),
        ("commands.solve_command", "params"),
        ("commands.solve_command", "plausibility"),
        ("commands.solve_command", "runs.planets"),
        ("commands.solve_command", "priors"),
        ("commands.solve_command", "probability"),
        ("commands.solve_command", "staging"),
        ("commands.verify_command", "fingerprint"),
        ("commands.verify_command", "integrity"),
        ("commands.verify_command", "lock"),
    ], "a command's --help and argument errors load no scientific stack"),
    ("commands.solve_command", "ascent"): "the integrated ascent's compiled code only for "
                                          "sfuq solve --ascent integrated",
    ("commands.solve_command", "dvsplit"): "the optimal split's compiled code only for "
                                           "sfuq solve --dv-split optimal",
}
"""Imports of the package allowed inside a function: (importing module, imported module),
names relative to the package, to the reason. The package docstring says the same."""

PENDING: dict[str, str] = {}
"""Modules (:mod:`fnmatch` patterns) whose function-level imports are not checked yet, with
why. This table only shrinks."""


# --- the import graph -------------------------------------------------------------------------


@dataclass
class Module:
    name: str  # dotted
    path: Path
    is_package: bool
    tree: ast.Module
    imports: dict[str, int] = field(default_factory=dict)  # module -> first line
    private: set[tuple[int, str]] = field(default_factory=set)  # (line, what)


def _discover() -> dict[str, Module]:
    out = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if is_package else parts)
        out[name] = Module(name, path, is_package, ast.parse(path.read_text(), str(path)))
    return out


def _absolute(mod: Module, level: int, name: str | None) -> str:
    """The module a relative import of ``mod`` names."""
    base = mod.name.split(".") if mod.is_package else mod.name.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join([*base, *([name] if name else [])])


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@cache
def graph() -> dict[str, Module]:
    """Every module of the package with the modules of the package it imports, and the
    private names it takes from them."""
    mods = _discover()
    for mod in mods.values():
        bound: dict[str, str] = {}  # local name -> module it is bound to (any scope)

        def add(target: str, line: int, mod=mod) -> None:
            if target != mod.name and target in mods:
                mod.imports.setdefault(target, line)

        for node in ast.walk(mod.tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] == PACKAGE:
                        add(a.name, node.lineno)
                        if a.asname:
                            bound[a.asname] = a.name
                        else:
                            bound[a.name.split(".")[0]] = a.name.split(".")[0]
            elif isinstance(node, ast.ImportFrom):
                base = (_absolute(mod, node.level, node.module) if node.level
                        else node.module or "")
                if base.split(".")[0] != PACKAGE:
                    continue
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    if sub in mods:
                        add(sub, node.lineno)
                        bound[a.asname or a.name] = sub
                    else:
                        add(base, node.lineno)
                        if _private(a.name):
                            mod.private.add((node.lineno, f"from {base} import {a.name}"))
        for node in ast.walk(mod.tree):  # x._y on a module bound above
            if isinstance(node, ast.Attribute) and _private(node.attr):
                owner = _dotted(node.value, bound)
                if owner is not None and owner in mods and owner != mod.name:
                    mod.private.add((node.lineno, f"{owner}.{node.attr}"))
    return mods


def _dotted(node: ast.AST, bound: dict[str, str]) -> str | None:
    """The module an expression such as ``spread`` or ``sfuq.analyses.base`` names, if any."""
    if isinstance(node, ast.Name):
        return bound.get(node.id)
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value, bound)
        return None if head is None else f"{head}.{node.attr}"
    return None


def cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm,
    iterative), each sorted, largest first."""
    mods = graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []
    for root in mods:
        if root in index:
            continue
        work = [(root, iter(mods[root].imports))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(mods[w].imports)))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        found.append(sorted(comp))
    return sorted(found, key=lambda c: (-len(c), c))


def a_cycle(component: list[str]) -> list[str]:
    """One cycle through the first module of a component (shortest, breadth-first)."""
    mods = graph()
    members = set(component)
    start = component[0]
    paths = {start: [start]}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in mods[v].imports:
            if w == start:
                return [*paths[v], start]
            if w in members and w not in paths:
                paths[w] = [*paths[v], w]
                queue.append(w)
    return component


def layer_of(name: str) -> int | None:
    """Index in :data:`LAYERS` of a module, None if it is in no layer."""
    rel = name[len(PACKAGE) + 1:] if name != PACKAGE else "__init__"
    for i, (_, patterns) in enumerate(LAYERS):
        if any(fnmatch.fnmatchcase(rel, p) for p in patterns):
            return i
    return None


def layer_violations() -> list[str]:
    out = [f"{m}: in no layer" for m in graph() if layer_of(m) is None]
    for m, mod in graph().items():
        lm = layer_of(m)
        for t, line in mod.imports.items():
            lt = layer_of(t)
            if lm is not None and lt is not None and lt > lm:
                out.append(f"{m} ({LAYERS[lm][0]}) imports {t} ({LAYERS[lt][0]}) "
                           f"at line {line}")
    return out


def private_imports() -> list[str]:
    out = []
    for m, mod in graph().items():
        out += [f"{m}:{line}: {what}" for line, what in sorted(mod.private)]
        if KERNEL in mod.imports and m not in KERNEL_USERS:
            out.append(f"{m}:{mod.imports[KERNEL]}: imports {KERNEL}")
    return out


def long_functions() -> list[tuple[str, int]]:
    """(module.qualified_name, lines) of every function longer than the limit, longest first
    (lines from ``def`` to the function's last line, decorators left out)."""
    out = []
    for m, mod in graph().items():
        if m == KERNEL:
            continue

        def visit(node, prefix, m=m):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = child.end_lineno - child.lineno + 1
                    if n > MAX_FUNCTION_LINES:
                        out.append((f"{m}.{prefix}{child.name}", n))
                    visit(child, f"{prefix}{child.name}.")
                elif isinstance(child, ast.ClassDef):
                    visit(child, f"{prefix}{child.name}.")
                else:
                    visit(child, prefix)

        visit(mod.tree, "")
    return sorted(out, key=lambda x: (-x[1], x[0]))


def twins() -> list[str]:
    """Names of modules (or packages) both at the top of the package and in a subpackage."""
    top: set[str] = set()
    nested: dict[str, list[str]] = {}
    for m in graph():
        parts = m.split(".")[1:]
        if len(parts) == 1:
            top.add(parts[0])
        elif len(parts) > 1:
            nested.setdefault(parts[-1], []).append(m)
    return sorted(f"{PACKAGE}.{n} and {', '.join(sorted(nested[n]))}"
                  for n in top & set(nested))


def function_imports() -> list[tuple[str, int, str]]:
    """(module, line, imported module) of every import of the package inside a function,
    names relative to the package."""
    mods = graph()
    out = []

    def rel(name: str) -> str:
        return name[len(PACKAGE) + 1:] if name != PACKAGE else "__init__"

    for m, mod in mods.items():
        for fn in ast.walk(mod.tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                targets = []
                if isinstance(node, ast.Import):
                    targets = [a.name for a in node.names if a.name.split(".")[0] == PACKAGE]
                elif isinstance(node, ast.ImportFrom):
                    base = (_absolute(mod, node.level, node.module) if node.level
                            else node.module or "")
                    if base.split(".")[0] == PACKAGE:
                        targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                                   for a in node.names]
                out += [(rel(m), node.lineno, rel(t)) for t in dict.fromkeys(targets)
                        if t in mods and t != m]
    return sorted(set(out))


def _pending(module: str) -> bool:
    return any(fnmatch.fnmatchcase(module, p) for p in PENDING)


def _show(title: str, lines) -> str:
    lines = list(lines)
    text = f"{title} ({len(lines)}):\n  " + "\n  ".join(map(str, lines))
    print(text)
    return text


# --- the checks --------------------------------------------------------------------------------


def test_the_graph_reads_every_module_and_resolves_imports():
    """The walk itself: every module is read, function-level and relative imports count, and
    ``from pkg import module`` is an import of the module."""
    mods = graph()
    assert {f"{PACKAGE}.model", f"{PACKAGE}.analyses", f"{PACKAGE}.analyses.base",
            f"{PACKAGE}.commands.run_command"} <= set(mods)
    assert f"{PACKAGE}._kernel" in mods[f"{PACKAGE}.model"].imports
    assert f"{PACKAGE}.analyses.spread" in mods[f"{PACKAGE}.analyses"].imports  # from . import
    assert f"{PACKAGE}.errors" in mods[f"{PACKAGE}.analyses.base"].imports  # from ..errors
    assert not any(t not in mods for m in mods.values() for t in m.imports)
    inner = [n for n in ast.walk(mods[f"{PACKAGE}.report"].tree)
             if isinstance(n, ast.FunctionDef) and any(
                 isinstance(x, (ast.Import, ast.ImportFrom)) for x in ast.walk(n))]
    assert inner, "expected imports inside functions to test that they count"


def test_every_layer_pattern_names_a_known_layer_once():
    names = [n for n, _ in LAYERS]
    assert len(names) == len(set(names))
    patterns = [p for _, ps in LAYERS for p in ps]
    assert len(patterns) == len(set(patterns))


def test_no_import_cycle():
    found = cycles()
    assert not found, _show("import cycles", [
        f"{len(c)} modules: {', '.join(c)}; e.g. {' -> '.join(a_cycle(c))}" for c in found])


def test_each_module_imports_only_its_own_or_lower_layers():
    found = layer_violations()
    assert not found, _show("layer violations", found)


def test_no_private_name_is_imported_across_modules():
    found = private_imports()
    assert not found, _show("private names imported across modules", found)


def test_no_function_outside_the_kernel_is_too_long():
    found = long_functions()
    assert not found, _show(f"functions longer than {MAX_FUNCTION_LINES} lines",
                            [f"{n}: {k} lines" for n, k in found])


def test_no_module_name_at_the_top_and_in_a_subpackage():
    found = twins()
    assert not found, _show("twin modules", found)


def test_every_function_level_import_is_a_documented_deferral():
    found = [(m, line, t) for m, line, t in function_imports() if not _pending(m)]
    unlisted = [f"sfuq.{m}:{line}: imports sfuq.{t}" for m, line, t in found
                if (m, t) not in DEFERRED]
    assert not unlisted, _show("imports inside functions, not in DEFERRED", unlisted)
    stale = [f"{m} -> {t}" for m, t in DEFERRED if not any(
        (m, t) == (fm, ft) for fm, _, ft in found)]
    assert not stale, _show("DEFERRED entries no function imports any more", stale)
    doc = ast.get_docstring(graph()[PACKAGE].tree)
    undocumented = [f"{m} -> {t}" for m, t in DEFERRED
                    if f"sfuq.{m}" not in doc.replace("``", "")]
    assert not undocumented, _show("deferred imports the package docstring does not name",
                                   undocumented)


def test_the_deferrals_hold_the_study_parser_and_the_report_stay_light():
    """What :data:`DEFERRED` gives as reasons: the study parser and the report load no compiled
    kernel, the study parser and ``sfuq verify``'s reader no matplotlib."""
    code = ("import sys, sfuq.study, sfuq.report, sfuq.results, sfuq.integrity, sfuq.cli; "
            "print(sorted(m for m in ('sfuq._kernel', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(SRC)}, check=True).stdout
    assert out.strip() == "[]", out
    code = ("import sys, sfuq.study, sfuq.integrity; "
            "print('matplotlib' in sys.modules, 'sfuq.analyses' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(SRC)}, check=True).stdout
    assert out.split() == ["False", "False"], out


def test_the_engine_and_the_analyses_load_no_matplotlib_until_a_figure_is_drawn():
    """A run evaluates the analyses' reductions in its chunks, so the engine imports every
    analysis module; their plot functions import matplotlib when they draw, so that a run (and
    a report without figures) does not pay for its import."""
    code = ("import sys, sfuq.runner, sfuq.runs, sfuq.analyses, sfuq.figstyle; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('matplotlib', 'seaborn')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(SRC)}, check=True).stdout
    assert out.strip() == "[]", out


HEAVY = ("numpy", "pandas", "scipy", "numba", "matplotlib", "pyarrow", "seaborn")
"""Third-party packages that the command line's parsers do not load."""


def test_the_command_line_parses_and_helps_without_the_scientific_stack():
    """What the command modules' deferrals give (:data:`DEFERRED`): in a fresh process,
    ``sfuq --help``, every ``sfuq COMMAND --help`` and an argument error of each command load
    none of :data:`HEAVY` (a structural check of ``sys.modules``, not a timing)."""
    code = (
        "import sys, contextlib, io\n"
        "from sfuq import cli\n"
        "argvs = [['--help']] + [[c, '--help'] for c in cli.COMMANDS] + "
        "[[c, '--no-such-option'] for c in cli.COMMANDS] + [['no-such-command']]\n"
        "statuses = []\n"
        "for argv in argvs:\n"
        "    with contextlib.redirect_stdout(io.StringIO()), "
        "contextlib.redirect_stderr(io.StringIO()):\n"
        "        try:\n"
        "            cli.main(argv)\n"
        "        except SystemExit as exc:\n"
        "            statuses.append(exc.code)\n"
        f"print(statuses, sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(SRC)}, check=True).stdout
    n = len(_commands())
    assert out.strip() == f"{[0] * (n + 1) + [2] * (n + 1)} []", out


def _commands() -> tuple[str, ...]:
    from sfuq.cli import COMMANDS

    return COMMANDS
