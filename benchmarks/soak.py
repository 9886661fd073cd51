"""Scale and soak: a million-episode evaluation, a streamed sweep, a 65 536-arm vector env.

Usage (from the repository root, JIT cache warm after the first run)::

    python -m benchmarks.soak --out benchmarks/results                  # everything (long)
    python -m benchmarks.soak --out benchmarks/results --only evaluate --episodes 10000 1000000
    python -m benchmarks.soak --out benchmarks/results --quick          # smoke run

Each measurement runs as a fresh process (one thread), so that its peak resident memory
(``ru_maxrss``) is its own:

* **evaluate**: ``two-link-arm evaluate --policy smc-bl --scenario random-masses --episodes N
  --trajectories none`` for each N of ``--episodes`` (targets: peak < 500 MB at N = 10⁶, and
  the time per episode at the largest N within ±15 % of the smallest N's: wall time, and the
  process's CPU time, which another process on the machine disturbs less). The smallest N runs
  again after the largest, as the peer that shows how far the shared machine drifted meanwhile.
  ``--dt`` (default 0.01 s, the scenario's) shortens the episodes (fewer steps, same duration)
  where a full-length run of 10⁶ episodes does not fit.
* **sweep**: ``two-link-arm sweep`` over 11 mass scales × 11 amplitudes for two policies, at
  two sizes (``--sweep-episodes``, episodes per cell), with ``--workers 2``: the driver's
  share of the wall time (its own CPU time over the wall time, the workers' excluded; target
  < 10 %) and the driver's peak memory, which must not grow with the sweep while
  ``sweep.csv`` does.
* **vector**: the native vector env with N = 4096, 16 384 and 65 536 arms, reset and stepped
  through autoresets: memory retained and peak per arm above the imports (target: the same
  per arm at every N, i.e. linear in N).

Writes ``soak.json`` and ``soak.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "TWO_LINK_ARM_TORCH_THREADS": "1"}

SCALES = ["0.5", "1", "1.5", "2", "2.5", "3", "3.5", "4", "4.5", "5", "5.5"]
AMPLITUDES = ["0", "1", "2", "3", "4", "5", "6", "7", "8", "9", "10"]

MEASURE = textwrap.dedent(
    """
    import json, os, resource, sys, time
    from agents.cli.app import main  # the libraries load before the clocks start
    import agents.eval.engine, agents.eval.sweep, scipy.stats
    def cpu():
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return usage.ru_utime + usage.ru_stime
    wall, used = time.perf_counter(), cpu()
    code = main(json.loads(sys.argv[1]))
    print(json.dumps({
        "code": code,
        "wall_s": time.perf_counter() - wall,
        "cpu_s": cpu() - used,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }))
    """
)
"""Runs one command in this fresh process (libraries loaded first): its wall time, its own CPU
time (not its workers'), its peak memory."""

VECTOR = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    from two_link_env.vector import TwoLinkArmVectorEnv

    def rss():
        with open("/proc/self/status") as fh:
            fields = dict(line.split(":", 1) for line in fh)
        return int(fields["VmRSS"].split()[0]) / 1024, int(fields["VmHWM"].split()[0]) / 1024

    n, steps = int(sys.argv[1]), int(sys.argv[2])
    warm = TwoLinkArmVectorEnv(8, max_episode_steps=5)  # compile or load the kernel first
    warm.reset(seed=0)
    warm.step(np.zeros((8, 2), np.float32))
    warm.close()
    base, _ = rss()
    start = time.perf_counter()
    env = TwoLinkArmVectorEnv(n, max_episode_steps=25)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (n, 2)).astype(np.float32)
    resets = 0
    for _ in range(steps):
        *_, terminated, truncated, _info = env.step(actions)
        resets += int(np.sum(terminated | truncated))
    wall = time.perf_counter() - start
    now, peak = rss()
    print(json.dumps({"n": n, "base_mb": base, "retained_mb": now - base,
                      "peak_mb": peak - base, "episodes_ended": resets, "wall_s": wall}))
    """
)
"""Builds, resets and steps an N-arm vector env in this fresh process; its memory above the
imports (and a warmed kernel)."""


def _run(code: str, *args: str) -> dict[str, Any]:
    done = subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"benchmark process failed: {done.stderr.strip()[-2000:]}")
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def command(argv: list[str]) -> dict[str, Any]:
    """``two-link-arm ARGV`` in a fresh process: wall and CPU time, peak memory."""
    result = _run(MEASURE, json.dumps(argv))
    if result["code"] != 0:
        raise RuntimeError(f"two-link-arm {' '.join(argv)} exited {result['code']}")
    return result


def evaluate(episodes: int, dt: str | None, out: Path) -> dict[str, Any]:
    """The evaluate command with ``episodes`` episodes; its time per episode and memory."""
    argv = ["evaluate", "--policy", "smc-bl", "--scenario", "random-masses"]
    argv += ["--episodes", str(episodes), "--trajectories", "none", "--out", str(out)]
    argv += ["--force", "-q", "--no-progress", *(["--dt", dt] if dt else [])]
    measured = command(argv)
    card = json.loads((out / "run_card.json").read_text())
    measured["episodes"] = episodes
    measured["command_s"] = card["wall_time_s"]  # the run as its card times it
    measured["ms_per_episode"] = 1000 * card["wall_time_s"] / episodes
    measured["cpu_ms_per_episode"] = 1000 * measured["cpu_s"] / episodes  # less load-sensitive
    measured["metrics_csv_mb"] = (out / "metrics.csv").stat().st_size / 1e6
    return measured


def sweep(episodes: int, out: Path) -> dict[str, Any]:
    """The sweep command with ``episodes`` per cell, two worker processes."""
    argv = ["sweep", "--policies", "pid", "smc-bl", "--scenario", "thesis-nominal"]
    argv += ["--mass-scales", *SCALES, "--amplitudes", *AMPLITUDES]
    argv += ["--episodes", str(episodes), "--workers", "2", "--no-figures"]
    argv += ["--out", str(out), "--force", "-q", "--no-progress"]
    measured = command(argv)
    measured["episodes"] = 2 * len(SCALES) * len(AMPLITUDES) * episodes
    measured["driver_share"] = measured["cpu_s"] / measured["wall_s"]
    measured["sweep_csv_mb"] = (out / "sweep.csv").stat().st_size / 1e6
    return measured


def linear_fit(runs: list[dict[str, Any]], key: str) -> dict[str, float]:
    """``key`` (MB) against the arms N as ``a + b N``: the KiB per arm between the sizes.

    Linear in N when the slope between consecutive sizes is the same at every size.
    """
    slopes = [1024 * (b[key] - a[key]) / (b["n"] - a["n"]) for a, b in itertools.pairwise(runs)]
    return {"kib_per_arm": slopes, "spread": max(slopes) / min(slopes) - 1 if slopes else 0.0}


def vector(n: int, steps: int) -> dict[str, Any]:
    """Memory per arm of an ``n``-arm vector env after ``steps`` steps (autoresets included)."""
    measured = _run(VECTOR, str(n), str(steps))
    measured["retained_kib_per_arm"] = 1024 * measured["retained_mb"] / n
    measured["peak_kib_per_arm"] = 1024 * measured["peak_mb"] / n
    return measured


def machine() -> dict[str, Any]:
    """The machine and its load when the run started and ended."""
    return {"platform": platform.platform(), "cpus": os.cpu_count(), "load": os.getloadavg()}


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown tables."""
    lines = ["# Scale and soak", "", f"Machine: {report['machine_start']}", ""]
    if "evaluate" in report:
        lines += [
            "| evaluate, episodes | wall (s) | command (s) | ms / episode | CPU ms / episode |"
            " peak MB | metrics.csv MB |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in report["evaluate"]:
            lines.append(
                f"| {r['episodes']:,} | {r['wall_s']:.1f} | {r['command_s']:.1f} | "
                f"{r['ms_per_episode']:.3f} | {r['cpu_ms_per_episode']:.3f} | "
                f"{r['peak_mb']:.0f} | {r['metrics_csv_mb']:.0f} |"
            )
        lines.append("")
    if "sweep" in report:
        lines += [
            "| sweep, episodes | wall (s) | driver CPU (s) | driver share | driver peak MB |"
            " sweep.csv MB |",
            "|---|---|---|---|---|---|",
        ]
        for r in report["sweep"]:
            lines.append(
                f"| {r['episodes']:,} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                f"{100 * r['driver_share']:.1f} % | {r['peak_mb']:.0f} | "
                f"{r['sweep_csv_mb']:.0f} |"
            )
        lines.append("")
    if "vector" in report:
        lines += [
            "| vector env, arms | retained KiB/arm | peak KiB/arm | episodes ended | wall (s) |",
            "|---|---|---|---|---|",
        ]
        for r in report["vector"]:
            lines.append(
                f"| {r['n']:,} | {r['retained_kib_per_arm']:.2f} | {r['peak_kib_per_arm']:.2f} |"
                f" {r['episodes_ended']:,} | {r['wall_s']:.1f} |"
            )
        fit = report["vector_fit"]
        lines += [
            "",
            "Between consecutive sizes, KiB per added arm: retained "
            + ", ".join(f"{v:.2f}" for v in fit["retained_mb"]["kib_per_arm"])
            + "; peak "
            + ", ".join(f"{v:.2f}" for v in fit["peak_mb"]["kib_per_arm"]),
            "",
        ]
    lines.append(f"Machine at the end: {report['machine_end']}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the measurements asked for and write ``soak.json`` and ``soak.md``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    parser.add_argument("--only", nargs="+", choices=["evaluate", "sweep", "vector"], default=None)
    parser.add_argument("--episodes", nargs="+", type=int, default=None, metavar="N")
    parser.add_argument("--dt", default=None, help="evaluate's --dt (default: the scenario's)")
    parser.add_argument("--sweep-episodes", nargs="+", type=int, default=None, metavar="N")
    args = parser.parse_args(argv)
    parts = args.only or ["evaluate", "sweep", "vector"]
    report: dict[str, Any] = {"machine_start": machine(), "dt": args.dt}
    with tempfile.TemporaryDirectory() as tmp:
        if "evaluate" in parts:
            sizes = args.episodes or ([200, 2000] if args.quick else [10_000, 100_000, 1_000_000])
            runs = [evaluate(n, args.dt, Path(tmp) / f"e{n}") for n in sorted(sizes)]
            runs.append(evaluate(min(sizes), args.dt, Path(tmp) / "peer"))  # the drift
            report["evaluate"] = runs
            for r in runs:
                print(f"evaluate {r['episodes']}: {r}", file=sys.stderr, flush=True)
        if "sweep" in parts:
            sizes = args.sweep_episodes or ([1, 4] if args.quick else [32, 320])
            report["sweep"] = [sweep(n, Path(tmp) / f"s{n}") for n in sizes]
        if "vector" in parts:
            sizes = [256, 1024] if args.quick else [4096, 16_384, 65_536]
            report["vector"] = [vector(n, 20 if args.quick else 100) for n in sizes]
            report["vector_fit"] = {
                key: linear_fit(report["vector"], key) for key in ("retained_mb", "peak_mb")
            }
    report["machine_end"] = machine()
    report["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "soak.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / "soak.md").write_text(markdown(report))
    print(markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
