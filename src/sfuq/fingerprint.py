"""A fingerprint of the model code, so that a study is never resumed with a different model.

``sfuq run`` records :func:`model_fingerprint` in the manifest (key ``fingerprint``), and
``sfuq run --resume`` refuses a directory whose recorded fingerprint differs from the running
code's (:func:`fingerprint_difference` says how): finished chunks computed by one model and new
chunks by another would not be one study.

The fingerprint is the SHA-256 of the sfuq version and of the source of every module that
decides a stored number (:data:`MODEL_MODULES`: the compiled kernel, the solver and ceiling
search, the physics, the parameters and constants, the model forms and the integrated ascent,
the samplers and the priors, the catalog reader, the measurement sampling, the grids of the
technology frontiers, and the run kinds, whose modules draw every run's sample matrix), each
module's text with its line endings normalized to ``\\n``, so that the same release checked
out on another system gives the same fingerprint. The digest of each module is recorded too,
so that a refusal can name the modules that changed.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path
from typing import Any

from . import __version__
from .runs import run_kinds

__all__ = ["MODEL_MODULES", "fingerprint_difference", "model_fingerprint", "model_modules"]

_PACKAGE = Path(__file__).resolve().parent

_FIXED_MODULES = ("_kernel", "model", "envelope", "planet", "atmosphere", "staging", "engines",
                  "geophysics", "missions", "params", "constants", "sampling",
                  *sorted(f"priors/{p.stem}" for p in (_PACKAGE / "priors").glob("*.py")),
                  "catalog", "measurements", "massradius", "runs/base", "runs/common",
                  "forms", "ascent", "_ascent", "dvsplit", "_dvsplit")
"""The modules that decide stored numbers besides the run kinds' own (every module of the
priors package: the families, the copula, the files; the model forms, the integrated
ascent and the optimal delta-v split, which solve the rows of a study with a ``[model]`` table)."""


def model_modules() -> tuple[str, ...]:
    """The modules whose source enters the fingerprint, as paths below the package without
    ``.py``: the model, the samplers and the priors package, the catalog reader and the
    measurements, the frontier grids, the run kinds' shared code (``runs/base``,
    ``runs/common``) and the module of every registered run kind that lives in the package
    (each draws its run's sample matrix), from the registry."""
    kinds = []
    for kind in run_kinds():
        file = getattr(sys.modules.get(type(kind).__module__), "__file__", None)
        path = Path(file).resolve() if file else None
        if path is not None and path.is_relative_to(_PACKAGE):
            kinds.append(path.relative_to(_PACKAGE).with_suffix("").as_posix())
    return tuple(dict.fromkeys((*_FIXED_MODULES, *kinds)))


MODEL_MODULES = model_modules()
"""Modules of :mod:`sfuq` whose source enters the fingerprint (:func:`model_modules` when
:mod:`sfuq.fingerprint` was imported)."""


def _source(name: str) -> bytes:
    path = _PACKAGE / f"{name}.py"
    return path.read_bytes().replace(b"\r\n", b"\n")


def model_fingerprint() -> dict[str, Any]:
    """The fingerprint of the installed model code.

    Returns
    -------
    dict
        ``sha256`` (hex digest of the version and every module's source), ``sfuq_version`` and
        ``modules`` (file name, e.g. ``"_kernel.py"``, to the SHA-256 of its source).
    """
    total = hashlib.sha256()
    total.update(f"sfuq {__version__}\n".encode())
    modules = {}
    for name in model_modules():
        text = _source(name)
        digest = hashlib.sha256(text).hexdigest()
        modules[f"{name}.py"] = digest
        total.update(f"{name}.py {len(text)} {digest}\n".encode())
    return {"sha256": total.hexdigest(), "sfuq_version": __version__, "modules": modules}


def fingerprint_difference(recorded: Any, current: dict[str, Any] | None = None) -> str | None:
    """How a recorded fingerprint differs from the current code's, in words; None if equal.

    Parameters
    ----------
    recorded : dict or None
        The manifest's ``fingerprint`` (None: it records none, which differs from any).
    current : dict, optional
        Default :func:`model_fingerprint`.

    Returns
    -------
    str or None
        E.g. ``"written by sfuq 0.1.0 with model fingerprint 3f2a..., this is sfuq 0.1.0 with
        9c1d... (changed: _kernel.py)"``.
    """
    current = model_fingerprint() if current is None else current
    if not isinstance(recorded, dict) or not recorded.get("sha256"):
        return (f"recorded with no model fingerprint, this is sfuq "
                f"{current['sfuq_version']} with model fingerprint {current['sha256'][:12]}")
    if recorded["sha256"] == current["sha256"]:
        return None
    changes = []
    if recorded.get("sfuq_version") != current["sfuq_version"]:
        changes.append(f"version {recorded.get('sfuq_version')} -> {current['sfuq_version']}")
    old = recorded.get("modules") if isinstance(recorded.get("modules"), dict) else {}
    new = current["modules"]
    changed = sorted(m for m in set(old) | set(new) if old.get(m) != new.get(m))
    if changed:
        changes.append("changed: " + ", ".join(changed))
    return (f"written by sfuq {recorded.get('sfuq_version', '?')} with model fingerprint "
            f"{str(recorded['sha256'])[:12]}, this is sfuq {current['sfuq_version']} with "
            f"{current['sha256'][:12]}" + (f" ({'; '.join(changes)})" if changes else ""))
