"""Where the time goes: pyinstrument over a callable, time summed into named categories.

Each sampled stack's self time goes to the category of its innermost frame that matches a
rule in :data:`RULES` (so numpy called from SALib counts as SALib, pyarrow called from the
engine counts as Parquet). numba frames show up under ``sfuq/_kernel.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

# (category, test on (file path, function name)); the innermost matching frame wins.
RULES: tuple[tuple[str, Callable[[str, str], bool]], ...] = (
    ("imports / start-up", lambda f, fn: "importlib" in f or fn == "<module>" and "site-" in f),
    ("kernel (numba)", lambda f, fn: f.endswith("sfuq/_kernel.py")),
    ("geophysics (numpy)", lambda f, fn: f.endswith("sfuq/geophysics.py")),
    ("solve/ceiling wrappers", lambda f, fn: f.endswith(("sfuq/model.py", "sfuq/envelope.py",
                                                          "sfuq/params.py"))),
    ("sampling", lambda f, fn: "SALib/sample" in f or f.endswith("sfuq/sampling.py")
     or "sfuq/priors/" in f or "scipy/stats" in f),
    ("SALib analysis", lambda f, fn: "SALib/analyze" in f or "SALib/util" in f),
    ("engine: columns", lambda f, fn: f.endswith("sfuq/runner.py") and fn in (
        "evaluate_chunk", "flat", "_binding_array")),
    ("Parquet encode/decode", lambda f, fn: "pyarrow" in f or fn in (
        "_parquet_bytes", "_samples_bytes", "_read_verified")),
    ("files: write, fsync, SHA-256, manifest", lambda f, fn: fn in (
        "_atomic_write", "_sha256", "sha256_file", "_save_manifest", "_file_ok", "dumps")),
    ("pandas tables", lambda f, fn: "/pandas/" in f),
    ("joblib / loky", lambda f, fn: "joblib" in f or "loky" in f),
)


def _categorize(frame, current: str, out: dict[str, float]) -> None:
    path = frame.file_path or ""
    fn = frame.function or ""
    for name, test in RULES:
        if test(path, fn):
            current = name
            break
    if not frame.children:
        out[current] = out.get(current, 0.0) + frame.time
        return
    child_time = 0.0
    for c in frame.children:
        child_time += c.time
        _categorize(c, current, out)
    rest = frame.time - child_time
    if rest > 0:
        out[current] = out.get(current, 0.0) + rest


def profile(fn: Callable[[], Any], text_path: Path | None = None,
            interval: float = 0.001) -> dict[str, Any]:
    """Run ``fn`` under pyinstrument; return seconds per category (and write the text tree)."""
    from pyinstrument import Profiler

    prof = Profiler(interval=interval)
    prof.start()
    try:
        fn()
    finally:
        session = prof.stop()
    root = session.root_frame()
    cats: dict[str, float] = {}
    if root is not None:
        _categorize(root, "other", cats)
    total = sum(cats.values())
    if text_path is not None:
        text_path.write_text(prof.output_text(unicode=False, color=False, show_all=False))
    ordered = dict(sorted(cats.items(), key=lambda kv: -kv[1]))
    return {
        "seconds": round(session.duration, 4),
        "categories_s": {k: round(v, 4) for k, v in ordered.items()},
        "categories_pct": {k: round(100 * v / total, 1) for k, v in ordered.items()} if total
        else {},
        "text": str(text_path) if text_path else None,
    }
