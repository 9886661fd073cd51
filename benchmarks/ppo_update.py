"""PPO training speed of the lean update (``ppo_update: lean``) next to SB3's own, in one run.

Both train the default config (``agents/configs/ppo_two_link_arm.yaml``: 16 arms, 256 steps per
rollout, 10 epochs of minibatches of 256) on the project's training VecEnv (native arms,
monitor, features and shaping, ``VecNormalize``), with torch on one thread, and differ only in
``ppo_update``. Each repeat runs every variant in turn (round robin), so a load change on a
shared machine hits them alike; the figures are medians over the repeats. Per variant the
rollout time (``collect_rollouts``) and the update time (``train``) are reported as well.

Usage (from the repository root)::

    python -m benchmarks.ppo_update --out benchmarks/results            # ~1 min
    python -m benchmarks.ppo_update --out benchmarks/results --quick    # smoke run

Writes ``ppo_update.json`` and ``ppo_update.md`` to ``--out``.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from agents.cli.argtypes import positive_int  # noqa: E402  (after the path is set)
from agents.cli.parser import Parser  # noqa: E402

VARIANTS = ("lean", "sb3")


def measure(update: str, iterations: int, seed: int = 0) -> dict[str, float]:
    """Train ``iterations`` rollouts+updates of the default config with ``ppo_update``."""
    from agents.rl.config import default_config
    from agents.rl.envs import make_training_venv
    from agents.rl.experiment import resolve
    from agents.rl.lean_ppo import ppo_class

    experiment = resolve(default_config().replace(ppo_update=update))
    config = experiment.config
    venv, _ = make_training_venv(experiment, seed)
    model = ppo_class(update)(config.policy, venv, seed=seed, device="cpu", **experiment.ppo_kwargs)
    per_iteration = config.n_envs * int(config.ppo.get("n_steps", 2048))
    model.learn(per_iteration)  # warm-up: compiled env step, first allocations
    spent = {"train": 0.0, "collect": 0.0}
    train, collect = model.train, model.collect_rollouts

    def timed_train() -> None:
        t = time.perf_counter()
        train()
        spent["train"] += time.perf_counter() - t

    def timed_collect(*args: Any, **kwargs: Any) -> bool:
        t = time.perf_counter()
        done = collect(*args, **kwargs)
        spent["collect"] += time.perf_counter() - t
        return done

    model.train, model.collect_rollouts = timed_train, timed_collect  # type: ignore[method-assign]
    t0 = time.perf_counter()
    model.learn(iterations * per_iteration, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    venv.close()
    return {
        "steps_per_s": iterations * per_iteration / wall,
        "update_ms": 1e3 * spent["train"] / iterations,
        "rollout_ms": 1e3 * spent["collect"] / iterations,
    }


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m benchmarks.ppo_update", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    p.add_argument("--repeats", type=positive_int, default=5)
    p.add_argument(
        "--iterations", type=positive_int, default=8, help="rollouts+updates per measurement"
    )
    p.add_argument("--quick", action="store_true", help="1 repeat of 1 iteration")
    args = p.parse_args(argv)
    if args.quick:
        args.repeats, args.iterations = 1, 1
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    from agents.io import atomic_write_json, atomic_write_text

    torch.set_num_threads(1)
    raw: dict[str, list[dict[str, float]]] = {v: [] for v in VARIANTS}
    for _ in range(args.repeats):
        for v in VARIANTS:
            raw[v].append(measure(v, args.iterations))
    med = {v: {k: statistics.median(r[k] for r in raw[v]) for k in raw[v][0]} for v in VARIANTS}
    ratio = med["lean"]["steps_per_s"] / med["sb3"]["steps_per_s"]
    result = {
        "benchmark": "ppo_update",
        "config": "agents/configs/ppo_two_link_arm.yaml",
        "repeats": args.repeats,
        "iterations": args.iterations,
        "raw": raw,
        "median": med,
        "lean_over_sb3": ratio,
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "load_average_1min_at_end": round(os.getloadavg()[0], 2),
    }
    lines = [
        "# PPO training speed: lean update against SB3's update",
        "",
        f"Default config, {args.iterations} rollouts+updates of 4096 steps per measurement, "
        f"median of {args.repeats} round-robin repeats, torch 1 thread "
        f"(1-min load at the end: {result['load_average_1min_at_end']}).",
        "",
        "| ppo_update | env steps/s | update per rollout (ms) | rollout (ms) |",
        "|---|---|---|---|",
    ]
    for v in VARIANTS:
        m = med[v]
        lines.append(
            f"| {v} | {m['steps_per_s']:,.0f} | {m['update_ms']:.0f} | {m['rollout_ms']:.0f} |"
        )
    lines += ["", f"lean / sb3: **{ratio:.2f}×** env steps/s."]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "ppo_update.json", result)
    atomic_write_text(out / "ppo_update.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
