"""``sfuq verify DIR``: check a results directory end to end against its manifest.

For users who move results between machines: every file the manifest records (each run's sample
table and every chunk file, whatever its table) must exist and match the recorded size, SHA-256
and Parquet row count, and each run must hold all its chunks. Prints what it checked; exit
status 0 when everything matches and the study is complete, 2 otherwise (a damaged or missing
file, an incomplete study without ``--partial``, or a run writing to the directory).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SfuqError


def register(subparsers) -> None:
    """Add the ``verify`` subcommand."""
    p = subparsers.add_parser(
        "verify", help="check a results directory against its manifest",
        description=(
            "Check a study's results directory (written by `sfuq run`) end to end: every file "
            "the manifest records must be present and match its size, SHA-256 and row count, "
            "and every run must hold all its chunks. Prints what was checked; exits with "
            "status 2 at any problem (all problems are listed)."
        ),
    )
    p.add_argument("study_dir", metavar="DIR", help="results directory (holds manifest.json)")
    p.add_argument("--partial", action="store_true",
                   help="accept a study that did not complete (check the files it records)")
    p.set_defaults(func=main)


def _rel(path: Path, base: Path) -> str:
    try:
        return str(path.relative_to(base))
    except ValueError:
        return str(path)


def main(args) -> int:
    """Verify ``args.study_dir``; returns the exit status."""
    from ..fingerprint import fingerprint_difference  # (deferred: see the package docstring)
    from ..integrity import check_study, results_directory
    from ..lock import shared

    directory = results_directory(args.study_dir)
    with shared(directory, purpose="verify it"):
        check = check_study(directory)
    m = check.manifest
    print(f"{directory / 'manifest.json'}: study {(m.get('study') or {}).get('name')!r}, "
          f"seed {m.get('seed')}, status {m.get('status')}, created {m.get('created')}, "
          f"updated {m.get('updated')}")
    fp = m.get("fingerprint")
    diff = fingerprint_difference(fp)
    if isinstance(fp, dict) and fp.get("sha256"):
        print(f"model: sfuq {fp.get('sfuq_version')}, fingerprint {str(fp['sha256'])[:12]} ("
              + ("the same as this sfuq's: --resume possible here" if diff is None else
                 f"not this sfuq's: {diff}") + ")")
    else:
        print("model: the manifest records no fingerprint (--resume refused)")
    for rc in check.runs.values():
        tables = "; ".join(f"{t} {n} rows" for t, n in rc.rows.items()) or "no tables"
        samples = next((f for f in rc.files if f.key.endswith(".samples_file")), None)
        srows = f"; sample table {samples.rows} rows" if samples and samples.rows else ""
        print(f"run {rc.name}: {rc.status}, {rc.n_chunks - len(rc.missing)} of {rc.n_chunks} "
              f"chunk(s); {tables}{srows}")
    for name in check.not_started:
        print(f"run {name}: not started")
    files = check.files
    size = sum(f.bytes or 0 for f in files)
    print(f"checked {len(files)} file(s), {size:,} bytes, against the manifest (presence, size, "
          "SHA-256, Parquet rows)")
    if check.unrecorded:
        print("not recorded in the manifest (never read): "
              + ", ".join(_rel(p, directory) for p in check.unrecorded))
    for problem in check.problems:
        print(f"BAD {problem}")
    if check.problems:
        raise SfuqError(f"{directory}: {len(check.problems)} problem(s), the first: "
                        f"{check.problems[0]}")
    if not check.complete:
        study = (m.get("study") or {}).get("path") or "STUDY"
        missing = ", ".join(check.missing_runs()) or "none"
        if not args.partial:
            raise SfuqError(
                f"{directory}: every recorded file matches, but the study is {check.status} "
                f"(runs missing: {missing}): finish it with `sfuq run {study} --resume`, or "
                "pass --partial to accept it"
            )
        print(f"OK (partial): every recorded file matches; the study is {check.status}, runs "
              f"missing: {missing}")
        return 0
    print("OK: every recorded file matches the manifest and the study is complete")
    return 0
