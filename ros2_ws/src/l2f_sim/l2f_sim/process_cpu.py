"""CPU time of a run's processes over its flight, from Linux's ``/proc/<pid>/stat``.

Where a closed-loop run's 2 cores went (the simulator, each UAS host, the service, the
recorder) is what limits a fleet; the launcher samples every process' CPU time while the
run goes on (:class:`CpuSampler`), and the flight's share is the difference between two
instants, each interpolated between the samples around it. A process that has exited
keeps its last sample. Without ``/proc`` (not Linux) nothing is sampled and the figures
are absent, never wrong.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 0.01


def process_cpu_s(pid: int) -> float | None:
    """User + system CPU time of process ``pid``, all its threads [s]; None if it is gone.

    Its children are not counted (the launcher's own reaped children would be).
    """
    try:
        text = Path(f"/proc/{int(pid)}/stat").read_text()
    except OSError:
        return None
    # The fields after the command (in parentheses, which may hold spaces) start at field
    # 3, the state; utime and stime are fields 14 and 15.
    fields = text[text.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) * _TICK_S


class CpuSampler:
    """CPU time of labelled processes, sampled at most every ``period_s`` of wall clock."""

    def __init__(self, pids: Mapping[str, int], period_s: float = 0.1) -> None:
        if not np.isfinite(period_s) or period_s <= 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self._pids = dict(pids)
        self._period = float(period_s)
        self._times: list[float] = []
        self._cpu: dict[str, list[float]] = {label: [] for label in self._pids}
        self._last: dict[str, float] = {}

    def sample(self, now: float | None = None, force: bool = False) -> None:
        """Read every process' CPU time (``now``: time.monotonic()).

        Unless ``force``, not again within ``period_s`` of the last sample.
        """
        now = time.monotonic() if now is None else float(now)
        if self._times and (
            now <= self._times[-1] or (not force and now - self._times[-1] < self._period)
        ):
            return
        readings = {label: process_cpu_s(pid) for label, pid in self._pids.items()}
        if not self._last and all(cpu is None for cpu in readings.values()):
            return  # no /proc (or nothing started yet): nothing to sample
        self._times.append(now)
        for label, cpu in readings.items():
            if cpu is None:  # exited (and reaped): its last sample
                cpu = self._last.get(label)
            else:
                self._last[label] = cpu
            self._cpu[label].append(np.nan if cpu is None else cpu)

    def between(self, start: float, end: float) -> dict[str, float]:
        """Label -> CPU seconds spent between the monotonic times ``start`` and ``end``.

        Each end is interpolated between its two nearest samples; a label without a
        sample on both sides of the window is left out.
        """
        if end <= start or len(self._times) < 2:
            return {}
        t = np.asarray(self._times)
        if start < t[0] or end > t[-1]:
            start, end = max(start, t[0]), min(end, t[-1])
            if end <= start:
                return {}
        out = {}
        for label, series in self._cpu.items():
            cpu = np.asarray(series)
            ok = np.isfinite(cpu)
            if ok.sum() < 2 or t[ok][0] > start or t[ok][-1] < end:
                continue
            a, b = np.interp([start, end], t[ok], cpu[ok])
            out[label] = float(b - a)
        return out
