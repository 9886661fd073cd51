"""Speed and memory of the batched evaluation engine, next to the vector env it drives.

Usage (from the repository root, JIT cache warm after the first run)::

    python -m benchmarks.evaluation --out benchmarks/results          # full run (a few minutes)
    python -m benchmarks.evaluation --out benchmarks/results --quick  # smoke run

Measured in one run, one core (``OMP_NUM_THREADS=1``, torch one thread):

* the native vector env stepping ``random-masses`` with random actions at N = 4096 (the peer);
* ``agents.eval.evaluate`` of ``smc-bl``, ``pid`` and ``ctc`` on ``random-masses`` with 4096
  episodes, and of the shipped PPO agent on ``random-targets``: policy-steps/s, and the ratio to
  the vector env's random-action speed measured just before (targets: >= 1 M and >= 0.3x for
  the baselines, >= 300 k for PPO);
* the wall time of ``two-link-arm evaluate --policy ppo --scenario random-targets --episodes 500
  --trajectories none`` as a fresh process (target < 5 s);
* the wall time of ``two-link-arm sweep`` over 11 mass scales x 11 amplitudes x 32 seeds for
  every default policy but the MPCs (``mpc``, ``mpc-of``: over ten times the others' time per arm
  and step, they would dominate the grid; ``benchmarks/mpc_solve_time.py`` measures them), in
  one process (``--workers 1``; target < 2 min);
* the wall time of the default ``two-link-arm compare`` (every default policy, ``mpc`` and
  ``mpc-of`` included, on the thesis's scenarios, the random ones with 200 episodes, and their
  200 N·m readings; figures included) as a fresh process, with its default ``--workers auto``
  (one worker process per idle CPU) and with ``--workers 1`` (target < 60 s, moonshot < 30 s);
* the peak resident memory of a 10 000-episode ``evaluate --trajectories none`` (target
  < 500 MB).

Writes ``evaluation.json`` and ``evaluation.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("TWO_LINK_ARM_TORCH_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

SWEEP_SCALES = [f"{x:g}" for x in np.round(np.linspace(0.5, 5.5, 11), 2)]
SWEEP_AMPLITUDES = [f"{x:g}" for x in np.linspace(0.0, 10.0, 11)]


def vector_env_speed(scenario: Any, n: int, steps: int) -> float:
    """Arm-steps/s of the native vector env on ``scenario``'s settings, random actions."""
    from two_link_env.vector import TwoLinkArmVectorEnv

    venv = TwoLinkArmVectorEnv(
        n, max_episode_steps=None, autoreset_mode="Disabled", **scenario.env_kwargs()
    )
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    venv.reset(seed=0)
    start = time.perf_counter()
    for k in range(steps):
        venv.step(actions[k])
    wall = time.perf_counter() - start
    venv.close()
    return n * steps / wall


def engine_speed(policy: str, scenario: Any, episodes: int) -> dict[str, float]:
    """Policy-steps/s of :func:`agents.eval.evaluate` with ``trajectories="none"``."""
    from agents.eval import evaluate

    start = time.perf_counter()
    result = evaluate(policy, scenario, episodes=episodes, trajectories="none")
    wall = time.perf_counter() - start
    steps = float(np.sum(result.steps))
    return {"wall_s": wall, "policy_steps_per_s": steps / wall, "success": result.success_rate()}


def cli(*args: str) -> tuple[float, int, str]:
    """Wall time, exit status and stderr tail of ``two-link-arm ARGS`` as a fresh process."""
    cmd = [sys.executable, "-m", "agents.cli", *args]
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    return time.perf_counter() - start, done.returncode, done.stderr[-500:]


def peak_memory_mb(episodes: int) -> float:
    """Peak RSS (MB) of a fresh ``evaluate --trajectories none`` of ``episodes`` episodes."""
    with tempfile.TemporaryDirectory() as tmp:
        code = (
            "import resource, sys\n"
            "from agents.cli import main\n"
            f"rc = main(['evaluate', '--policy', 'smc-bl', '--scenario', 'random-masses', "
            f"'--episodes', '{episodes}', '--trajectories', 'none', '--out', "
            f"{str(Path(tmp) / 'm')!r}, '-q', '--no-progress'])\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
            "sys.exit(rc)\n"
        )
        done = subprocess.run(
            [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
        )
    return int(done.stdout.split()[-1]) / 1024.0


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and write its files."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    args = parser.parse_args(argv)

    from agents.eval.policies import default_policies
    from two_link_env.scenarios import get_scenario

    n = 256 if args.quick else 4096
    masses = get_scenario("random-masses")
    targets = get_scenario("random-targets")
    # warm-up: compile or load every kernel, load the agent
    for name in ("smc-bl", "ppo"):
        engine_speed(name, masses, 8)
    rows: list[dict[str, Any]] = []
    peer = vector_env_speed(masses, n, 200 if args.quick else 1000)
    for name in ("smc-bl", "pid", "ctc"):
        r = engine_speed(name, masses, n)
        rows.append({"what": f"{name} on random-masses, {n} episodes", **r, "peer": peer})
    peer_targets = vector_env_speed(targets, n, 200 if args.quick else 1000)
    r = engine_speed("ppo", targets, n)
    rows.append({"what": f"ppo on random-targets, {n} episodes", **r, "peer": peer_targets})

    with tempfile.TemporaryDirectory() as tmp:
        episodes = "50" if args.quick else "500"
        wall_eval, rc, err = cli(
            "evaluate",
            "--policy",
            "ppo",
            "--scenario",
            "random-targets",
            "--episodes",
            episodes,
            "--trajectories",
            "none",
            "--out",
            str(Path(tmp) / "e"),
            "-q",
            "--no-progress",
        )
        if rc != 0:
            raise RuntimeError(f"evaluate failed: {err}")
        policies = [p for p in default_policies() if p not in ("mpc", "mpc-of")]
        seeds = "2" if args.quick else "32"
        scales = SWEEP_SCALES[:3] if args.quick else SWEEP_SCALES
        amps = SWEEP_AMPLITUDES[:3] if args.quick else SWEEP_AMPLITUDES
        wall_sweep, rc, err = cli(
            "sweep",
            "--policies",
            *policies,
            "--mass-scales",
            *scales,
            "--amplitudes",
            *amps,
            "--episodes",
            seeds,
            "--no-figures",
            "--out",
            str(Path(tmp) / "s"),
            "-q",
            "--no-progress",
            "--workers",
            "1",
        )
        if rc != 0:
            raise RuntimeError(f"sweep failed: {err}")
        compare = {}
        for workers in ("auto", "1"):
            extra = ["--episodes", "20"] if args.quick else []
            wall, rc, err = cli(
                "compare",
                "--out",
                str(Path(tmp) / f"c{workers}"),
                "-q",
                "--no-progress",
                "--workers",
                workers,
                *extra,
            )
            if rc != 0:
                raise RuntimeError(f"compare failed: {err}")
            card = json.loads((Path(tmp) / f"c{workers}" / "run_card.json").read_text())
            compare[workers] = {"wall_s": wall, "workers_used": card["settings"]["workers_used"]}
    sweep_episodes = len(policies) * len(scales) * len(amps) * int(seeds)
    memory = peak_memory_mb(1000 if args.quick else 10_000)

    report = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "quick": args.quick,
        "engine": rows,
        "cli_evaluate_ppo_500": {"wall_s": wall_eval, "episodes": int(episodes)},
        "cli_sweep": {
            "wall_s": wall_sweep,
            "episodes": sweep_episodes,
            "policies": policies,
            "mass_scales": scales,
            "amplitudes": amps,
            "seeds": int(seeds),
        },
        "peak_rss_mb_10000_episodes": memory,
        "cli_compare_default": compare,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "evaluation.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = [
        "| measurement | value | peer in the same run | ratio | target |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        target = ">= 300 k" if row["what"].startswith("ppo") else ">= 1 M and >= 0.3x"
        lines.append(
            f"| {row['what']} | {row['policy_steps_per_s'] / 1e6:.2f} M policy-steps/s | "
            f"vector env, random actions, same N: {row['peer'] / 1e6:.2f} M | "
            f"{row['policy_steps_per_s'] / row['peer']:.2f} | {target} |"
        )
    lines.append(
        f"| `evaluate --policy ppo --episodes {episodes} --trajectories none` (fresh process) | "
        f"{wall_eval:.1f} s | | | < 5 s |"
    )
    lines.append(
        f"| `sweep`: {len(scales)} x {len(amps)} cells x {seeds} seeds x {len(policies)} "
        f"policies = {sweep_episodes} episodes | {wall_sweep:.1f} s | | | < 2 min |"
    )
    for workers, c in compare.items():
        lines.append(
            f"| default `compare --workers {workers}` ({c['workers_used']} process(es), "
            f"figures included; fresh process) | {c['wall_s']:.1f} s | | | < 60 s |"
        )
    n_mem = 1000 if args.quick else 10_000
    lines.append(
        f"| peak memory of `evaluate --episodes {n_mem} --trajectories none` | {memory:.0f} MB "
        "| | | < 500 MB |"
    )
    table = "\n".join(lines) + "\n"
    (args.out / "evaluation.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
