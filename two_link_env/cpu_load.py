"""How many CPUs other processes leave free: what sizes the vector env's threads and worker pools.

A thread that another process keeps off its core stalls every step that waits for it: on two
cores with another process busy, two threads of the compiled step ran 4 to 20 times slower than
one (``benchmarks/contention.py``).
So the thread count follows the free CPUs, measured over short windows while the env runs.

Linux: the busy time of the CPUs this process may run on (``/proc/stat``, steal time included)
less this process's own CPU time over the same window, so the threads of this process never
count against themselves. Elsewhere: the 1-minute load average less this process's own use,
where the platform has one; otherwise unknown.
"""

from __future__ import annotations

import math
import os
import time
from typing import Final

FREE_CPU_WINDOW: Final = 0.2
"""Seconds of wall time over which :class:`FreeCpus` measures (one estimate per window)."""
THREAD_MARGIN: Final = 0.25
"""How far the free CPUs may fall short of a thread count: ``k`` threads need ``k - 0.25`` free
CPUs, so a core that another process keeps a third busy does not count as free."""


def usable_cpus() -> frozenset[int] | None:
    """The CPUs this process may run on (its affinity), or ``None`` where that is unknown."""
    try:
        return frozenset(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return None


def cpu_jiffies(cpus: frozenset[int] | None = None) -> tuple[int, int] | None:
    """``(busy, total)`` clock ticks since boot of ``cpus`` (all if ``None``), or ``None``.

    From Linux's ``/proc/stat``: every field counts as busy but idle and iowait; steal (time a
    hypervisor gave to another machine) counts as busy too. ``None`` where the file is missing.
    """
    try:
        with open("/proc/stat", encoding="ascii") as fh:
            busy = total = 0
            for line in fh:
                if not line.startswith("cpu"):
                    break
                name, *fields = line.split()
                if name == "cpu" or (cpus is not None and int(name[3:]) not in cpus):
                    continue
                ticks = [int(v) for v in fields[:8]]  # guest time is already in user time
                idle = ticks[3] + (ticks[4] if len(ticks) > 4 else 0)
                busy += sum(ticks) - idle
                total += sum(ticks)
    except (OSError, ValueError):
        return None
    return (busy, total) if total > 0 else None


def _load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # pragma: no cover - Windows
        return None


class FreeCpus:
    """CPUs that other processes left free over the last window; cheap enough to poll every step.

    :meth:`poll` returns the estimate of the last completed window of :data:`FREE_CPU_WINDOW`
    seconds (``None`` until the first window ends, and where nothing can be measured). The
    process's own CPU time (all its threads) is subtracted from the busy time, so the estimate
    does not change with the number of threads this process runs. Without ``/proc/stat`` the
    busy CPUs are the 1-minute load average, which lags by tens of seconds.

    Args:
        window: Seconds between estimates, > 0.
    """

    def __init__(self, window: float = FREE_CPU_WINDOW) -> None:
        """See the class docstring."""
        self.window = window
        self._cpus = usable_cpus()
        self.count = len(self._cpus) if self._cpus else (os.cpu_count() or 1)
        """The CPUs this process may run on."""
        self._jiffies = cpu_jiffies(self._cpus)
        self.measurable = self._jiffies is not None or _load_average() is not None
        """Whether this platform tells how busy its CPUs are."""
        self._free: float | None = None
        self._wall, self._own = time.perf_counter(), time.process_time()
        self._due = self._wall + window

    def poll(self) -> float | None:
        """Free CPUs over the last completed window (``>= 0``), or ``None`` if unknown."""
        wall = time.perf_counter()
        if wall < self._due or not self.measurable:
            return self._free
        self._due = wall + self.window
        own = time.process_time()
        own_cpus = max(0.0, own - self._own) / (wall - self._wall)  # 0 in a fresh fork
        if self._jiffies is None:  # pragma: no cover - not Linux
            busy = min(float(self.count), _load_average() or 0.0)
        else:
            jiffies = cpu_jiffies(self._cpus)
            if jiffies is None or jiffies[1] <= self._jiffies[1]:
                return self._free  # no tick yet: measure over a longer window
            busy_ticks, total_ticks = (a - b for a, b in zip(jiffies, self._jiffies, strict=True))
            busy = self.count * busy_ticks / total_ticks
            self._jiffies = jiffies
        self._wall, self._own = wall, own
        self._free = max(0.0, self.count - max(0.0, busy - own_cpus))
        return self._free

    def threads(self, most: int) -> int:
        """Threads to run now: one per free CPU (less :data:`THREAD_MARGIN`), 1 to ``most``.

        1 until the first window has been measured; ``most`` where nothing can be measured.
        """
        if not self.measurable:
            return most
        free = self.poll()
        if free is None:
            return 1
        return max(1, min(most, math.floor(free + THREAD_MARGIN)))


def idle_cpus(sample_s: float = 0.1) -> int:
    """CPUs not busy with other work right now (at least 1), measured over ``sample_s`` seconds.

    Blocks for ``sample_s``; for a decision taken once, such as the size of a worker pool.
    """
    meter = FreeCpus(window=sample_s)
    time.sleep(sample_s)
    free = meter.poll()
    if free is None:
        return meter.count
    return max(1, min(meter.count, int(free + 0.5)))
