"""Memory of a benchmark child process and its descendants, shared by ``_study_child.py`` and
``_report_child.py`` (each runs one piece of work in a fresh process and prints one JSON line).

Memory is reported as VmHWM (the kernel's peak-RSS counter) of this process and of each
descendant (loky or forked workers), and as the peak of the summed RSS of the whole tree,
sampled every 250 ms with psutil (sampling more often slows the run measurably: psutil scans
/proc) by a separate sampler process. Without psutil only this process's VmHWM is known.
Imports nothing heavy, so that a child's ``import_s`` measures sfuq's imports alone.
"""

from __future__ import annotations

import os
from typing import Any

SAMPLE_SECONDS = 0.25
"""Interval of the RSS sampling [s]."""


def hwm(pid: int | str = "self") -> int:
    """VmHWM of a process [bytes]: its own peak RSS since exec (0 if unreadable)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _sample_tree(root: int, peak: dict, skip: int) -> None:
    """One sample of the process tree below ``root`` (``skip``: the sampler itself)."""
    import psutil

    try:
        top = psutil.Process(root)
        procs = [top, *(c for c in top.children(recursive=True) if c.pid != skip)]
    except psutil.Error:
        return
    total = largest = 0
    for p in procs:
        try:
            rss = p.memory_info().rss
        except psutil.Error:
            continue
        total += rss
        largest = max(largest, rss)
        peaks = peak.setdefault("hwm", {})
        peaks[p.pid] = max(peaks.get(p.pid, 0), hwm(p.pid))
    peak["largest"] = max(peak.get("largest", 0), largest)
    peak["bytes"] = max(peak.get("bytes", 0), total)
    peak["processes"] = max(peak.get("processes", 0), len(procs))


def _sampler_main(root: int) -> None:
    """The sampler process: samples the tree of ``root`` until its stdin closes, then prints
    the peaks as one JSON line."""
    import json
    import select
    import sys

    peak: dict[str, Any] = {}
    try:
        import psutil  # noqa: F401
    except ImportError:
        sys.stdin.read()
        print(json.dumps(peak))
        return
    while True:
        _sample_tree(root, peak, os.getpid())
        ready, _, _ = select.select([sys.stdin], [], [], SAMPLE_SECONDS)
        if ready and not sys.stdin.read(1):  # closed: the measured block is over
            break
    _sample_tree(root, peak, os.getpid())
    peak["hwm"] = {str(k): v for k, v in peak.get("hwm", {}).items()}
    print(json.dumps(peak))


class Measured:
    """``with Measured() as m:`` samples the memory of this process tree while the block runs;
    afterwards ``m.memory()`` is the JSON record of it.

    The sampling runs in a separate process (this module run as a script), not in a thread of
    the measured one: ``sfuq report`` forks its workers only from a process without other
    threads, as the command line is, and the benchmark must measure that path. A descendant's
    VmHWM is read at every sample (every :data:`SAMPLE_SECONDS`) and once more at the end for
    those still alive.
    """

    def __init__(self) -> None:
        self.peak: dict[str, Any] = {}
        self._proc = None

    def __enter__(self) -> Measured:
        import subprocess
        import sys

        self._proc = subprocess.Popen([sys.executable, __file__, str(os.getpid())],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        return self

    def __exit__(self, *exc) -> None:
        import json

        self._proc.stdin.close()
        out = self._proc.stdout.read()
        self._proc.wait()
        try:
            got = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
        except ValueError:
            got = {}
        self.peak.update(got)
        self.peak["hwm"] = {int(k): v for k, v in got.get("hwm", {}).items()}
        self.peak["hwm"].pop(self._proc.pid, None)

    def memory(self) -> dict[str, Any]:
        """``hwm_self_bytes`` (this process), ``hwm_workers_bytes`` (each descendant's VmHWM,
        largest first), ``tree_peak_bytes`` (sampled peak of the summed RSS) and
        ``tree_processes`` (most processes seen at once); the last two None without psutil."""
        return {
            "hwm_self_bytes": hwm(),
            "hwm_workers_bytes": sorted((v for k, v in self.peak.get("hwm", {}).items()
                                         if k != os.getpid()), reverse=True),
            "tree_peak_bytes": self.peak.get("bytes"),
            "tree_processes": self.peak.get("processes"),
        }


if __name__ == "__main__":
    import sys

    _sampler_main(int(sys.argv[1]))
