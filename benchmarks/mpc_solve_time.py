"""Time per arm and control step of the batched MPC, next to the IPOPT reference in one run.

Usage (from the repository root, JIT cache warm after the first run)::

    python -m benchmarks.mpc_solve_time --out benchmarks/results          # about 1.5 minutes
    python -m benchmarks.mpc_solve_time --out benchmarks/results --quick  # smoke run

Measured on one core (``OMP_NUM_THREADS=1``), closed loop on the native vector env, only the
policy's ``predict`` on the clock:

* ``mpc`` and ``mpc-of`` with N = 200 arms (one episode per arm) of every random built-in
  scenario, whole 10 s episodes: wall time per arm and step, amortized over the batch (target:
  at most 100 µs), with the iLQR iterations per step and the fallbacks; on ``hardware`` and
  ``hardware-random`` the MPCs model the actuator (the state ``(q, q̇, τ)``);
* ``mpc`` on one arm (the thesis move under 200 N·m), the cost of one call for one arm;
* ``mpc-ipopt`` on the first second of two arms of the same scenarios (it solves arm after arm
  to IPOPT's tolerance, so the batch size does not change its time per arm), and the ratio of
  its time to ``mpc``'s.

The configurations are measured round-robin inside each of ``--repeats`` repeats, so a load
change on the shared machine hits all of them alike; every figure is the median over the
repeats (min–max given). Writes ``mpc_solve_time.json`` and ``mpc_solve_time.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from agents.cli.argtypes import positive_int
from agents.io import atomic_write_json, atomic_write_text
from two_link_env.scenarios import get_scenario

RANDOM_SCENARIOS = ("random-targets", "random-masses", "tracking", "random-disturbance")
ACTUATED_SCENARIOS = ("hardware", "hardware-random")
"""Scenarios whose actuator (delay, lag, rate limit) the MPCs model: the state (q, q̇, τ).
``mpc-ipopt`` solves the problem without the actuator, so it is not timed on them."""
TARGET_US = 100.0


def closed_loop(name: str, scenario_name: str, arms: int, steps: int, **env_overrides) -> dict:
    """One closed-loop run: time of ``predict`` per arm and step (µs), iterations, fallbacks."""
    scenario = get_scenario(scenario_name)
    venv = gym.make_vec(
        "TwoLinkArm-v0", num_envs=arms, vectorization_mode="vector_entry_point",
        max_episode_steps=None, **{**scenario.env_kwargs(), **env_overrides},
    )  # fmt: skip
    policy = baselines.make(name, venv, nominal=scenario.nominal)
    obs, _ = venv.reset(seed=scenario.seed)
    state = None
    clock = 0.0
    for k in range(steps):
        start = np.full(arms, k == 0)
        t0 = time.perf_counter()
        action, state = policy.predict(obs, state=state, episode_start=start)
        clock += time.perf_counter() - t0
        obs, *_ = venv.step(action)
    venv.close()
    counts = policy.solver_counts(state)
    return {
        "us_per_arm_step": clock / (arms * steps) * 1e6,
        "iterations_per_step": float(np.sum(counts.get("iterations", 0.0)) / (arms * steps)),
        "fallbacks": int(np.sum(counts["fallbacks"])),
    }


def configurations(quick: bool) -> list[dict[str, Any]]:
    """What is measured: name, scenario, arms, steps, env overrides."""
    arms, steps = (8, 50) if quick else (200, 1000)
    ipopt_arms, ipopt_steps = (1, 5) if quick else (2, 100)
    scenarios = RANDOM_SCENARIOS[:1] if quick else RANDOM_SCENARIOS
    out: list[dict[str, Any]] = []
    for s in scenarios:
        out.append({"policy": "mpc", "scenario": s, "arms": arms, "steps": steps})
        out.append({"policy": "mpc-of", "scenario": s, "arms": arms, "steps": steps})
        out.append({"policy": "mpc-ipopt", "scenario": s, "arms": ipopt_arms,
                    "steps": ipopt_steps})  # fmt: skip
    for s in () if quick else ACTUATED_SCENARIOS:
        out.append({"policy": "mpc", "scenario": s, "arms": arms, "steps": steps})
        out.append({"policy": "mpc-of", "scenario": s, "arms": arms, "steps": steps})
    out.append({"policy": "mpc", "scenario": "thesis-nominal", "arms": 1, "steps": steps,
                "overrides": {"max_torque": 200.0}})  # fmt: skip
    return out


def summary(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]  # one line, exit 2
        self.exit(2, f"benchmarks.mpc_solve_time: error: {message}\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="python -m benchmarks.mpc_solve_time",
                     description=__doc__.splitlines()[0])  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--quick", action="store_true", help="tiny sizes (smoke run)")
    parser.add_argument("--repeats", type=positive_int, default=None, help="default 3 (quick 1)")
    args = parser.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    configs = configurations(args.quick)
    for c in configs:  # warm-up: JIT caches, CasADi's solver build
        closed_loop(c["policy"], c["scenario"], 1, 2, **c.get("overrides", {}))
    runs: list[list[dict]] = [[] for _ in configs]
    for _ in range(repeats):
        for i, c in enumerate(configs):
            overrides = c.get("overrides", {})
            runs[i].append(
                closed_loop(c["policy"], c["scenario"], c["arms"], c["steps"], **overrides)
            )
    rows = []
    for c, r in zip(configs, runs, strict=True):
        rows.append({
            **{k: v for k, v in c.items() if k != "overrides"},
            "max_torque": c.get("overrides", {}).get("max_torque"),
            "us_per_arm_step": summary([x["us_per_arm_step"] for x in r]),
            "iterations_per_step": r[-1]["iterations_per_step"],
            "fallbacks": r[-1]["fallbacks"],
            "repeats": r,
        })  # fmt: skip
    ipopt = {r["scenario"]: r["us_per_arm_step"]["median"] for r in rows
             if r["policy"] == "mpc-ipopt"}  # fmt: skip
    report = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "omp_threads": os.environ.get("OMP_NUM_THREADS"),
        },
        "quick": args.quick,
        "repeats": repeats,
        "target_us_per_arm_step": TARGET_US,
        "rows": rows,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "mpc_solve_time.json", report)
    lines = [
        "| policy | scenario | arms | µs per arm and step (median, min–max) | iLQR iterations "
        "per step | fallbacks | `mpc-ipopt` / this | target |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        t = r["us_per_arm_step"]
        scen = r["scenario"] + (" @200 N·m" if r["max_torque"] else "")
        ratio = ipopt.get(r["scenario"])
        ratio_text = f"{ratio / t['median']:.0f}×" if ratio and r["policy"] != "mpc-ipopt" else ""
        is_target = r["policy"] != "mpc-ipopt" and r["arms"] >= 200
        target = (
            f"≤ {TARGET_US:g} µs {'✓' if t['median'] <= TARGET_US else '✗'}" if is_target else ""
        )
        iters = f"{r['iterations_per_step']:.2f}" if r["policy"] != "mpc-ipopt" else ""
        lines.append(
            f"| `{r['policy']}` | `{scen}` | {r['arms']} | {t['median']:.1f} "
            f"({t['min']:.1f}–{t['max']:.1f}) | {iters} | {r['fallbacks']} | {ratio_text} | "
            f"{target} |"
        )
    table = "\n".join(lines) + "\n"
    atomic_write_text(args.out / "mpc_solve_time.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
