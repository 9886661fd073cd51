"""Threads of the vector env's compiled step while another process holds a core.

Usage (from the repository root)::

    python -m benchmarks.contention --out benchmarks/results           # about 5 minutes
    python -m benchmarks.contention --out benchmarks/results --quick   # smoke run (seconds)

Two phases in one run: the machine as found, then with a busy process (a Python loop, pinned to
the last CPU this process may use) that this command starts before the phase and stops after it;
the busy process also dies with the command (``PR_SET_PDEATHSIG`` on Linux, and it watches its
parent). In each phase, at each ``N``, these run round-robin in short windows (so that a change of
the machine's other load hits them alike), ``--rounds`` times:

* the native vector env (every feature off; observation, reward, info and autoreset on every
  step) with ``num_threads`` = 1, 2 and ``"auto"``: the env picks its threads from the free CPUs;
* the bare compiled step (``ArmBatch.step``) on one thread and on two threads whatever the load
  (a fixed count: what ``num_threads=2`` did before it measured the free CPUs), for reference.

The figure is each one's arm-steps/s divided by its one-thread peer's in the same round (median,
min–max): for the env the target is at least 0.9 while the busy process runs. The share of steps
that ran on more than one thread says what the env chose. Every peer steps for a second before
a phase's first window, so that the env's measurement of the free CPUs is the phase's. Writes
``contention.json`` (every window, the machine) and ``contention.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NoReturn

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from agents.cli.argtypes import positive_int
from agents.io import atomic_write_json, atomic_write_text
from two_link_env.cpu_load import FreeCpus
from two_link_env.simulation import ArmBatch, EnvConfig
from two_link_env.vector import TwoLinkArmVectorEnv

ROOT = Path(__file__).resolve().parents[1]

TARGET = 0.9
"""Least ratio to one thread allowed while the busy process runs."""

BUSY_LOOP = """
import ctypes, os, signal, sys
parent, cpu = int(sys.argv[1]), int(sys.argv[2])
try:
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    os.sched_setaffinity(0, {cpu})
except (AttributeError, OSError):
    pass
n = 0
while os.getppid() == parent:  # the parent's death also ends the loop where prctl is missing
    while n < 5_000_000:
        n += 1
    n = 0
"""
"""The busy process: one core held by a Python loop until its parent stops it or dies."""


@dataclass
class Settings:
    """Sizes of one run."""

    sizes: tuple[int, ...] = (4096, 16384)
    window_steps: int = 100
    forced_window_steps: int = 20
    """Windows of the fixed two threads are shorter: under contention they run far slower."""
    rounds: int = 20
    max_episode_steps: int = 1000
    settle_seconds: float = 1.0

    @classmethod
    def quick(cls) -> Settings:
        """Tiny sizes for a smoke run."""
        return cls(sizes=(1024,), window_steps=10, forced_window_steps=5, rounds=2,
                   max_episode_steps=50, settle_seconds=0.3)  # fmt: skip


@contextlib.contextmanager
def busy_core() -> Iterator[subprocess.Popen[bytes]]:
    """A process that keeps one CPU busy while the block runs; stopped and reaped after it."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
    proc = subprocess.Popen(
        [sys.executable, "-c", BUSY_LOOP, str(os.getpid()), str(cpus[-1])],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
    )
    try:
        yield proc
    finally:
        proc.kill()
        proc.wait()


class FixedThreads(FreeCpus):
    """A thread count that ignores the free CPUs (the reference rows)."""

    def __init__(self, threads: int) -> None:
        """See the class docstring."""
        super().__init__()
        self.fixed = threads

    def threads(self, most: int) -> int:
        """Always ``min(fixed, most)``."""
        return min(self.fixed, most)


class Peer:
    """One env or bare batch of the run, with pre-drawn actions, stepped in windows."""

    def __init__(self, n: int, steps: int, settings: Settings, *, threads: int | str = 1,
                 forced: int | None = None) -> None:  # fmt: skip
        """A vector env with ``num_threads=threads``, or with ``forced`` a bare batch."""
        self.n, self.steps = n, steps
        rng = np.random.default_rng(0)
        self.actions = rng.uniform(-0.1, 0.1, size=(64, n, 2)).astype(np.float32)
        self.envs: TwoLinkArmVectorEnv | None = None
        self.batch: ArmBatch | None = None
        if forced is None:
            self.envs = TwoLinkArmVectorEnv(
                n, max_episode_steps=settings.max_episode_steps, num_threads=threads
            )
            self.envs.reset(seed=0)
        else:
            self.batch = ArmBatch(EnvConfig(), n, num_threads=forced,
                                  free_cpus=FixedThreads(forced))  # fmt: skip
            self.batch.load_rows(np.arange(n), None)
        self._s = 0

    def _step(self) -> int:
        action = self.actions[self._s % 64]
        self._s += 1
        if self.envs is not None:
            self.envs.step(action)
            return self.envs.threads_in_use
        assert self.batch is not None
        self.batch.action[:] = action
        self.batch.step()
        return self.batch.threads_in_use

    def settle(self, seconds: float) -> None:
        """Step for ``seconds`` (the env's free-CPU measurement then covers this phase)."""
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            self._step()

    def window(self) -> tuple[float, float]:
        """Arm-steps/s over one window and the fraction of its steps on more than one thread."""
        threaded = 0
        t0 = time.perf_counter()
        for _ in range(self.steps):
            threaded += self._step() > 1
        return self.n * self.steps / (time.perf_counter() - t0), threaded / self.steps

    def close(self) -> None:
        """Close the env, if any."""
        if self.envs is not None:
            self.envs.close()


PEERS: dict[str, str] = {
    "env, num_threads=1": "env, num_threads=1",
    "env, num_threads=2": "env, num_threads=1",
    'env, num_threads="auto"': "env, num_threads=1",
    "bare step, 1 thread": "bare step, 1 thread",
    "bare step, 2 threads whatever the load": "bare step, 1 thread",
}
"""Each peer and the one-thread peer its ratio is taken to."""


def make_peers(n: int, settings: Settings) -> dict[str, Peer]:
    """The :data:`PEERS` at size ``n``."""
    w, wf = settings.window_steps, settings.forced_window_steps
    return {
        "env, num_threads=1": Peer(n, w, settings, threads=1),
        "env, num_threads=2": Peer(n, w, settings, threads=2),
        'env, num_threads="auto"': Peer(n, w, settings, threads="auto"),
        "bare step, 1 thread": Peer(n, w, settings, forced=1),
        "bare step, 2 threads whatever the load": Peer(n, wf, settings, forced=2),
    }


def summary(values: Sequence[float]) -> dict[str, float]:
    """Median, min and max."""
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def measure_phase(peers: dict[str, Peer], settings: Settings) -> dict[str, dict[str, Any]]:
    """Every peer's windows, round-robin, and each one's ratio to its one-thread peer."""
    for peer in peers.values():
        peer.settle(settings.settle_seconds)
    rates: dict[str, list[float]] = {k: [] for k in peers}
    threaded: dict[str, list[float]] = {k: [] for k in peers}
    for _ in range(settings.rounds):
        for key, peer in peers.items():
            rate, share = peer.window()
            rates[key].append(rate)
            threaded[key].append(share)
    return {
        key: {
            "rates": rates[key],
            "rate": summary(rates[key]),
            "ratio_to_one_thread": summary(
                [r / o for r, o in zip(rates[key], rates[PEERS[key]], strict=True)]
            ),
            "threaded_share": summary(threaded[key]),
        }
        for key in peers
    }


def run(settings: Settings, progress: Any = lambda s: None) -> dict[str, Any]:
    """Measure both phases at every size."""
    results: dict[str, Any] = {}
    load_start = list(os.getloadavg())
    for n in settings.sizes:
        peers = make_peers(n, settings)
        progress(f"N={n}, the machine as found")
        results[f"{n}/as_found"] = measure_phase(peers, settings)
        progress(f"N={n}, a busy process on one core")
        with busy_core():
            results[f"{n}/busy"] = measure_phase(peers, settings)
        for peer in peers.values():
            peer.close()
    import numba

    layer: str
    try:
        layer = numba.threading_layer()
    except ValueError:  # no step ran on threads
        layer = "not started"
    return {
        "settings": asdict(settings),
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpu_count": os.cpu_count(),
            "numba_threads": getattr(numba.config, "NUMBA_NUM_THREADS", 1),
            "threading_layer": layer,
            "loadavg_at_start": load_start,
            "loadavg_at_end": list(os.getloadavg()),
        },
        "target": TARGET,
        "results": results,
    }


def markdown(result: dict[str, Any]) -> str:
    """The table of a :func:`run` result."""
    m = result["machine"]
    lines = [
        "# Threads under contention",
        "",
        f"Machine: {m['platform']}, {m['cpu_count']} CPUs, Numba {m['numba_threads']} threads "
        f"({m['threading_layer']}); load average {m['loadavg_at_start'][0]:.2f} at the start, "
        f"{m['loadavg_at_end'][0]:.2f} at the end. {result['settings']['rounds']} rounds of "
        f"windows of {result['settings']['window_steps']} steps (the fixed two threads: "
        f"{result['settings']['forced_window_steps']}). Target for the env with the busy "
        f"process: ratio >= {result['target']}.",
        "",
        "| N | phase | what | arm-steps/s, median (min–max) | ratio to 1 thread, "
        "median (min–max) | steps on > 1 thread |",
        "|---|---|---|---|---|---|",
    ]
    for key, phase in result["results"].items():
        n, name = key.split("/")
        for what, r in phase.items():
            rate, ratio = r["rate"], r["ratio_to_one_thread"]
            lines.append(
                f"| {n} | {name.replace('_', ' ')} | {what} | {rate['median'] / 1e6:.2f} M "
                f"({rate['min'] / 1e6:.2f}–{rate['max'] / 1e6:.2f}) | {ratio['median']:.2f} "
                f"({ratio['min']:.2f}–{ratio['max']:.2f}) | "
                f"{100 * r['threaded_share']['median']:.0f} % |"
            )
    return "\n".join(lines) + "\n"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2, no traceback
        self.exit(2, f"benchmarks.contention: error: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit status."""
    parser = _Parser(prog="python -m benchmarks.contention", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results",
                        help="output folder (default: benchmarks/results)")  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run")
    parser.add_argument("--rounds", type=positive_int, default=None,
                        help="rounds per phase (default 20; 2 with --quick)")  # fmt: skip
    args = parser.parse_args(argv)
    settings = Settings.quick() if args.quick else Settings()
    if args.rounds is not None:
        settings.rounds = args.rounds
    result = run(settings, progress=lambda s: print(f"[contention] {s}", file=sys.stderr))
    table = markdown(result)
    atomic_write_json(args.out / "contention.json", result)
    atomic_write_text(args.out / "contention.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
