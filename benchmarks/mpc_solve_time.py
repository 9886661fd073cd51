"""Solve time of the ``mpc`` controller per control step.

Runs ``mpc`` on one episode of ``thesis-nominal`` under the 200 N·m limit (the move saturates
the torque, the hardest part for the solver) and on the first ``--episodes`` episodes of
``random-targets``, and reports the median, 90th percentile and maximum wall time of one IPOPT
solve (warm-started, one arm), plus the solver failures. Prints a JSON line.

Usage::

    python benchmarks/mpc_solve_time.py --seconds 10 --episodes 2
"""

from __future__ import annotations

import argparse
import json
import os
import platform

import gymnasium as gym
import numpy as np

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from two_link_env.scenarios import get_scenario


def solve_times(scenario_name: str, episodes: int, seconds: float, **env_overrides) -> dict:
    scenario = get_scenario(scenario_name)
    steps = round(seconds / scenario.config.dt)
    kwargs = {**scenario.env_kwargs(), **env_overrides}
    env = gym.make_vec(
        "TwoLinkArm-v0", num_envs=episodes, vectorization_mode="vector_entry_point",
        max_episode_steps=steps, **kwargs,
    )  # fmt: skip
    policy = baselines.make("mpc", env, nominal=scenario.nominal)
    obs, _ = env.reset(seed=scenario.seed)
    state = None
    for k in range(steps):
        action, state = policy.predict(obs, state=state, episode_start=np.full(episodes, k == 0))
        obs, *_ = env.step(action)
    env.close()
    times = np.array(policy.solve_times) * 1e3
    return {
        "scenario": scenario_name,
        "solves": int(times.size),
        "median_ms": round(float(np.median(times)), 3),
        "p90_ms": round(float(np.percentile(times, 90)), 3),
        "max_ms": round(float(times.max()), 3),
        "failures": int(policy.solver_counts(state)["failures"].sum()),
    }


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="episode length (s)")
    parser.add_argument("--episodes", type=int, default=2, help="random-targets episodes")
    args = parser.parse_args(argv)
    results = [
        solve_times("thesis-nominal", 1, args.seconds, max_torque=200.0),
        solve_times("random-targets", args.episodes, args.seconds),
    ]
    machine = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "omp_threads": os.environ.get("OMP_NUM_THREADS"),
    }
    for result in results:
        print(json.dumps({**result, **machine}))
    return results


if __name__ == "__main__":
    main()
