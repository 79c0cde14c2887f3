"""Prior files: reading one, the ``extends`` chains of scenarios, and ``--set`` overrides.

A prior file may build on another::

    extends = "default.toml"           # relative to this file
    description = "isp_lower known to 340-360 s"

    [isp_lower]                        # no dist: change single keys of the extended table
    low = 340.0

A table with ``dist`` replaces the extended file's table of that parameter; a table without
it changes only the keys it gives; ``[correlation]`` is replaced as a whole
(:func:`resolve_prior_file`). Overrides (``sfuq run --set isp_lower.low=340``) change the
resolved data the same way (:func:`parse_overrides`, :func:`apply_overrides`), and
:func:`load_priors` does all of it and checks the result (:func:`sfuq.priors.parse_priors`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import InputFileError, SfuqError
from ..inputfiles import read_toml, resolve_input
from ..params import PARAMETERS
from .priorset import META_KEYS, PriorSet, parse_priors

__all__ = ["MAX_EXTENDS", "apply_overrides", "load_priors", "parse_overrides",
           "resolve_prior_file"]

MAX_EXTENDS = 64
"""Most prior files one ``extends`` chain may hold (the file itself included); a longer chain
is refused, naming the file where the walk stopped."""


def resolve_prior_file(path: str | Path) -> tuple[dict[str, Any], tuple[Path, ...],
                                                  dict[str, str]]:
    """The data of a prior file with the files it ``extends`` merged in.

    Parameters
    ----------
    path : path-like
        A prior file.

    Returns
    -------
    data : dict
        One resolved file: no ``extends``, a table per parameter, ``description`` and
        ``correlation`` as they end up.
    chain : tuple of pathlib.Path
        The file, then the file it extends, and so on (each as resolved on disk).
    origins : dict
        Per parameter (and ``correlation``), the file that last set or changed its table.

    Raises
    ------
    sfuq.errors.InputFileError
        A file missing, unreadable or not TOML (see :func:`sfuq.inputfiles.resolve_input`),
        ``extends`` not a file name, a cycle (the chain is named), a chain longer than
        :data:`MAX_EXTENDS` files, or a table that changes keys of a parameter the extended
        file does not have.
    """
    return _resolve(Path(path))


def _resolve(path: Path):
    """Walk the ``extends`` chain from ``path`` to the file that extends none (iteratively, at
    most :data:`MAX_EXTENDS` files), then merge from that file back to ``path``."""
    here = resolve_input(path, "prior file")
    files: list[tuple[Path, Path, dict]] = []  # (path as named, resolved, data), child first
    while True:
        if here in (f[1] for f in files):
            cycle = " -> ".join(f[1].name for f in (*files, (path, here)))
            raise InputFileError(files[-1][0], "extends", "the files extend each other in a "
                                 f"cycle: {cycle}")
        if len(files) == MAX_EXTENDS:
            raise InputFileError(files[-1][0], "extends", f"the chain of prior files extending "
                                 f"each other is longer than {MAX_EXTENDS} files, the most "
                                 f"sfuq follows (it starts at {files[0][0]})")
        data = read_toml(path, "prior file")
        files.append((path, here, data))
        ext = data.get("extends")
        if ext is None:
            break
        if not isinstance(ext, str) or not ext.strip():
            raise InputFileError(path, "extends", f"expected the name of a prior file (relative "
                                 f"to this one), got {ext!r}")
        parent_path = path.parent / ext
        here = resolve_input(parent_path, "prior file", named_by=(path, "extends", ext))
        path = parent_path

    root_path, root_here, root = files[-1]
    merged = dict(root)
    origins = {k: str(root_path) for k in root if k not in ("description", "extends")}
    chain: tuple[Path, ...] = (root_here,)
    for path, here, data in reversed(files[:-1]):
        parent, ext = merged, data["extends"]
        merged = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in parent.items()}
        for key, value in data.items():
            if key == "extends":
                continue
            if key in ("description", "correlation") or not isinstance(value, Mapping) or (
                    "dist" in value):
                merged[key] = value  # a whole table (or a malformed one, refused by the parser)
            elif key not in parent:
                raise InputFileError(path, key, f"changes keys of {key}, which the extended "
                                     f"file {ext} does not have: give a whole table with "
                                     "dist = ...")
            else:
                merged[key] = {**parent[key], **value}
            if key != "description":
                origins[key] = str(path)
        if "description" not in data:
            base = parent.get("description", "")
            merged["description"] = (f"{path.stem}: extends {ext}"
                                     + (f" ({base})" if isinstance(base, str) and base else ""))
        chain = (here, *chain)
    return merged, chain, origins


def parse_overrides(items) -> dict[str, Any]:
    """``["isp_lower.low=340", "drag_coefficient=0.3", ...]`` as ``{"isp_lower.low": 340.0,
    ...}``, checking the names (values of ``dist``, ``unit``, ``source`` and ``note`` stay
    strings, the others are numbers).

    Raises
    ------
    sfuq.errors.SfuqError
        A malformed item, an unknown parameter (the valid ones listed) or a value that is not a
        number.
    """
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = str(item).partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise SfuqError(f"--set expects NAME=VALUE or NAME.KEY=VALUE, got {item!r}")
        param, _, key = name.partition(".")
        if param not in PARAMETERS:
            raise SfuqError(f"--set {name}: unknown parameter {param!r}; valid names: "
                            + ", ".join(PARAMETERS))
        if key in META_KEYS:
            out[name] = value
            continue
        try:
            out[name] = float(value)
        except ValueError:
            raise SfuqError(f"--set {name}: expected a number, got {value!r}") from None
    return out


def apply_overrides(data: Mapping[str, Any], origins: Mapping[str, str],
                    overrides: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """Resolved prior data with overrides applied (see :func:`parse_overrides`).

    ``NAME.KEY = value`` changes one key of the parameter's table (the parameter must have
    one); ``NAME = value`` fixes the parameter at ``value`` [unit of the parameter].

    Returns
    -------
    data, origins
        The changed data, and the origins with ``--set NAME...`` for every changed parameter.

    Raises
    ------
    sfuq.errors.SfuqError
        A key change for a parameter that the priors do not have.
    """
    data = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    origins = dict(origins)
    for name, value in overrides.items():
        param, _, key = name.partition(".")
        label = f"--set {name}={value:g}" if isinstance(value, float) else f"--set {name}={value}"
        if key:
            if param not in data or not isinstance(data[param], Mapping):
                raise SfuqError(f"{label}: the priors have no table for {param} (it keeps its "
                                f"nominal value); use --set {param}=VALUE to fix it at a value")
            data[param][key] = value
        else:
            if isinstance(value, str):
                raise SfuqError(f"{label}: expected a number")
            data[param] = {"dist": "fixed", "value": value, "unit": PARAMETERS[param].unit,
                           "source": label[len("--set "):] + " (set on the command line)"}
        origins[param] = label
    return data, origins


def load_priors(path: str | Path, overrides: Mapping[str, Any] | None = None) -> PriorSet:
    """Read and check a prior file (and the files it extends).

    Parameters
    ----------
    path : path-like
        A ``priors/*.toml`` file.
    overrides : mapping, optional
        Changes after reading (see :func:`parse_overrides`), e.g. ``{"isp_lower.low": 340.0}``.

    Returns
    -------
    PriorSet

    Raises
    ------
    sfuq.errors.InputFileError
        If a file is missing, is not valid TOML, or any prior is wrong; the message names the
        file (or the override), the parameter and what is wrong.
    """
    path = Path(path)
    data, chain, origins = resolve_prior_file(path)
    labels: tuple[str, ...] = ()
    if overrides:
        data, origins = apply_overrides(data, origins, overrides)
        labels = tuple(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in overrides.items())
    return parse_priors(data, path, origins=origins, chain=chain, overrides=labels)


