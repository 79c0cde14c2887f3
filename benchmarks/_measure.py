"""Memory of a benchmark child process and its descendants, shared by ``_study_child.py`` and
``_report_child.py`` (each runs one piece of work in a fresh process and prints one JSON line).

Memory is reported as VmHWM (the kernel's peak-RSS counter since exec) of this process and of
each descendant (loky workers), and as the peak of the summed RSS of the whole tree, sampled
every 250 ms with psutil (sampling more often slows the run measurably: psutil scans /proc).
Without psutil only this process's VmHWM is known. Imports nothing heavy, so that a child's
``import_s`` measures sfuq's imports alone.
"""

from __future__ import annotations

import os
import threading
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


def _tree_sampler(stop: threading.Event, peak: dict) -> None:
    try:
        import psutil
    except ImportError:
        return
    me = psutil.Process()
    while not stop.is_set():
        total = 0
        largest = 0
        try:
            procs = [me, *me.children(recursive=True)]
        except psutil.Error:
            procs = [me]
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
        stop.wait(SAMPLE_SECONDS)


def _final_hwm(peak: dict) -> None:
    try:
        import psutil
    except ImportError:
        return
    peaks = peak.setdefault("hwm", {})
    for p in psutil.Process().children(recursive=True):
        peaks[p.pid] = max(peaks.get(p.pid, 0), hwm(p.pid))


class Measured:
    """``with Measured() as m:`` samples the memory of this process tree while the block runs;
    afterwards ``m.memory()`` is the JSON record of it.

    On leaving, the VmHWM of the descendants still alive is read once more (a loky worker that
    is idle at the end keeps its peak).
    """

    def __init__(self) -> None:
        self.peak: dict[str, Any] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=_tree_sampler, args=(self._stop, self.peak),
                                        daemon=True)

    def __enter__(self) -> Measured:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        _final_hwm(self.peak)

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
