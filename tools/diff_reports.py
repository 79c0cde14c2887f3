"""Diff every table of two report trees: the check that a refactoring left the numbers alone.

Usage::

    python tools/diff_reports.py BEFORE AFTER

``BEFORE`` and ``AFTER`` are the ``reports/`` folders written by ``make report`` in two
checkouts. Every ``*.csv`` under either is compared byte for byte with the file of the same
relative path under the other; a file present on one side only is a difference too. Cells that
are both ISO 8601 time stamps (when a run started or ended, in ``settings.csv``) count as equal:
they differ between any two runs. For each differing table the first differing cells are
printed (row, column, both values). Exit status 0 when every table is identical, 1 otherwise.
"""

from __future__ import annotations

import csv
import re
import sys
from pathlib import Path

_STAMP = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?([+-]\d\d:\d\d|Z)?$")


def _cells_equal(u: str, v: str) -> bool:
    return u == v or bool(_STAMP.match(u) and _STAMP.match(v))


def _rows(path: Path) -> list[list[str]]:
    with path.open(newline="") as fh:
        return list(csv.reader(fh))


def _same(a: Path, b: Path) -> bool:
    if a.read_bytes() == b.read_bytes():
        return True
    ra, rb = _rows(a), _rows(b)
    return len(ra) == len(rb) and all(
        len(x) == len(y) and all(_cells_equal(u, v) for u, v in zip(x, y, strict=True))
        for x, y in zip(ra, rb, strict=True))


def _tables(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in sorted(root.rglob("*.csv"))}


def _first_cells(a: Path, b: Path, limit: int = 5) -> list[str]:
    ra, rb = _rows(a), _rows(b)
    out = []
    if len(ra) != len(rb):
        out.append(f"    {len(ra)} rows against {len(rb)}")
    header = ra[0] if ra else []
    for i, (x, y) in enumerate(zip(ra, rb, strict=False)):
        for j, (u, v) in enumerate(zip(x, y, strict=False)):
            if not _cells_equal(u, v):
                col = header[j] if j < len(header) else str(j)
                out.append(f"    row {i}, column {col}: {u!r} against {v!r}")
                if len(out) >= limit:
                    return out
        if len(x) != len(y):
            out.append(f"    row {i}: {len(x)} fields against {len(y)}")
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[0])
        print("usage: python tools/diff_reports.py BEFORE AFTER")
        return 2
    before, after = (Path(a) for a in argv)
    ta, tb = _tables(before), _tables(after)
    differing = 0
    for name in sorted(set(ta) | set(tb)):
        if name not in ta or name not in tb:
            side = "after" if name not in ta else "before"
            print(f"{name}: only {side}")
            differing += 1
        elif not _same(ta[name], tb[name]):
            print(f"{name}: differs")
            print("\n".join(_first_cells(ta[name], tb[name])))
            differing += 1
    same = sum(1 for n in set(ta) & set(tb) if _same(ta[n], tb[n]))
    print(f"{same} tables identical, {differing} differing or missing")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
