"""Time-to-competence of PPO on ``random-targets``: wall time until the evaluation success rate
first reaches 90 %.

Trains with the project's own trainer (``agents.rl.training.train``, the tuned default config unless
``--config``) and stops at the first periodic evaluation whose success rate reaches the
config's ``eval.success_threshold`` (0.9): 20 deterministic ``random-targets`` episodes on fixed
seeds, success = both joints within 0.02 rad over the last second. Reports the wall time from
the start of learning (evaluation and checkpoint time included), the training-only time, and the
step count; writes ``time_to_competence.json`` and ``.md`` to ``--out``.

``--from-run DIR`` reads the numbers of an existing run folder instead of training (e.g. the
shipped agent's run, ``agents/shipped/ppo``).

``--seeds 0-4`` (or ``0,2,5``) measures several seeds, one training after the other, and
reports the median and range of the wall time to competence over them (a seed that never
reaches it counts as above every measured time: the median is then "not reached" once half
the seeds miss); ``--from-runs DIR`` reads ``DIR/seed_K/`` of a multi-seed training instead
(the same measurement: the wall time of the first evaluation at or above the threshold, from
the start of learning, evaluation time included).

Usage::

    python benchmarks/time_to_competence.py --seed 0
    python benchmarks/time_to_competence.py --seeds 0-4
    python benchmarks/time_to_competence.py --seeds 0-4 \\
        --config agents/configs/ppo_two_link_arm_robust.yaml
    python benchmarks/time_to_competence.py --seeds 0-4 --from-runs runs/ppo-seeds
    python benchmarks/time_to_competence.py --from-run agents/shipped/ppo
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _report(card: dict, source: str, process_wall: float | None) -> dict:
    ttc = card.get("time_to_competence")
    evals = card.get("evaluations", [])
    return {
        "benchmark": "time_to_competence",
        "source": source,
        "seed": card.get("seed"),
        "backend": card.get("backend"),
        "n_envs": next(iter(card["settings"].values()))["n_envs"],
        "success_threshold": (ttc or {}).get("success_threshold", 0.9),
        "reached": ttc is not None,
        "wall_time_s": None if ttc is None else ttc["wall_time_s"],
        "train_time_s": None if ttc is None else ttc["train_time_s"],
        "num_timesteps": None if ttc is None else ttc["num_timesteps"],
        "run_wall_time_s": card.get("wall_time_s"),
        "process_wall_time_s": process_wall,
        "evaluations": evals,
        "cpu_count": os.cpu_count(),
        "load_average_1min_at_end": (
            round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None
        ),
        "platform": platform.platform(),
        "libraries": card.get("libraries"),
    }


def _markdown(r: dict) -> str:
    lines = [
        "# PPO time-to-competence on random-targets",
        "",
        f"Source: `{r['source']}`, seed {r['seed']}, {r['n_envs']} arms on the {r['backend']} "
        f"VecEnv, {r['cpu_count']} CPUs (1-min load at the end: {r['load_average_1min_at_end']}).",
        "",
        "| reached | success threshold | wall time (s) | training-only time (s) | env steps |",
        "|---|---|---|---|---|",
        f"| {'yes' if r['reached'] else 'no'} | {r['success_threshold']:.0%} | "
        f"{r['wall_time_s']} | {r['train_time_s']} | {r['num_timesteps']} |",
        "",
        "Whole process (imports, env compile, training to competence, saving): "
        + (
            "n/a (read from a run)"
            if r["process_wall_time_s"] is None
            else f"{r['process_wall_time_s']} s."
        ),
        "",
        "Evaluations (fixed-seed episodes, deterministic actions):",
        "",
        "| env steps | wall (s) | success rate | mean tail error (rad) |",
        "|---|---|---|---|",
    ]
    for e in r["evaluations"]:
        tail = e.get("mean_tail_error")
        tail_s = "inf" if tail is None else f"{tail:.4f}"
        lines.append(
            f"| {e['num_timesteps']} | {e['wall_time_s']:.0f} | {e['success_rate']:.2f} | "
            f"{tail_s} |"
        )
    return "\n".join(lines) + "\n"


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> ``[0, 1, 2, 3, 4]``; ``"0,2,5"`` -> ``[0, 2, 5]`` (ranges and lists mix)."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            lo, hi = (int(v) for v in part.split("-", 1))
            if hi < lo:
                raise argparse.ArgumentTypeError(f"empty seed range {part!r}")
            seeds += range(lo, hi + 1)
        elif part:
            seeds.append(int(part))
    if not seeds:
        raise argparse.ArgumentTypeError(f"no seeds in {text!r}")
    return seeds


def aggregate(reports: list[dict]) -> dict:
    """Median and range of the wall time to competence over seeds (a miss counts as +inf)."""
    import math

    import numpy as np

    times = [r["wall_time_s"] if r["reached"] else math.inf for r in reports]
    finite = [t for t in times if math.isfinite(t)]
    med = float(np.median(times))
    return {
        "seeds": [r["seed"] for r in reports],
        "wall_time_s": times,
        "num_timesteps": [r["num_timesteps"] for r in reports],
        "reached": sum(r["reached"] for r in reports),
        "median_wall_time_s": med if math.isfinite(med) else None,
        "min_wall_time_s": min(finite) if finite else None,
        "max_wall_time_s": max(times) if finite and len(finite) == len(times) else None,
    }


def _aggregate_markdown(agg: dict, reports: list[dict], config: str) -> str:
    def fmt(v: float | None) -> str:
        return "not reached" if v is None else f"{v:.0f} s"

    lines = [
        "# PPO time-to-competence on random-targets, several seeds",
        "",
        f"Config `{config}`; {agg['reached']}/{len(reports)} seeds reached "
        f"{reports[0]['success_threshold']:.0%} evaluation success. Median "
        f"**{fmt(agg['median_wall_time_s'])}**, range {fmt(agg['min_wall_time_s'])} - "
        f"{fmt(agg['max_wall_time_s'])} (wall time from the start of learning).",
        "",
        "| seed | reached | wall time (s) | training-only time (s) | env steps | source |",
        "|---|---|---|---|---|---|",
    ]
    for r in reports:
        lines.append(
            f"| {r['seed']} | {'yes' if r['reached'] else 'no'} | {r['wall_time_s']} | "
            f"{r['train_time_s']} | {r['num_timesteps']} | `{r['source']}` |"
        )
    return "\n".join(lines) + "\n"


def _fresh(config: str | None, seed: int, timesteps: int | None) -> dict:
    from agents.rl.training import train

    with tempfile.TemporaryDirectory(prefix="ttc-") as tmp:
        t0 = time.perf_counter()
        run_dir = train(
            config,
            Path(tmp) / "run",
            seed=seed,
            timesteps=timesteps,
            stop_at_competence=True,
            command=sys.argv,
        )
        wall = time.perf_counter() - t0
        card = json.loads((run_dir / "run_card.json").read_text())
    return _report(card, "fresh training run (benchmarks/time_to_competence.py)", round(wall, 1))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seeds", type=parse_seeds, default=None, help="several seeds: 0-4 or 0,2")
    p.add_argument("--config", default=None, help="experiment YAML (default: the tuned one)")
    p.add_argument("--timesteps", type=int, default=None, help="step cap (default: config's)")
    p.add_argument("--from-run", default=None, metavar="DIR", help="read an existing run")
    p.add_argument(
        "--from-runs", default=None, metavar="DIR", help="read DIR/seed_K/ of a multi-seed run"
    )
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = p.parse_args(argv)

    t_start = time.perf_counter()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("TWO_LINK_ARM_TORCH_THREADS", "1")
    from agents.io import atomic_write_json, atomic_write_text

    out = Path(args.out)
    if args.seeds is not None or args.from_runs is not None:
        seeds = args.seeds if args.seeds is not None else [args.seed]
        reports = []
        for k in seeds:
            if args.from_runs is not None:
                run_dir = Path(args.from_runs) / f"seed_{k}"
                card = json.loads((run_dir / "run_card.json").read_text())
                reports.append(_report(card, str(run_dir), None))
            else:
                reports.append(_fresh(args.config, k, args.timesteps))
            r = reports[-1]
            print(
                f"seed {k}: "
                + (
                    f"{r['wall_time_s']:.0f} s, {r['num_timesteps']} steps"
                    if r["reached"]
                    else "not reached"
                ),
                flush=True,
            )
        agg = aggregate(reports)
        config = args.config or (
            "(from the runs)" if args.from_runs else "agents/configs/ppo_two_link_arm.yaml"
        )
        result = {
            "benchmark": "time_to_competence_seeds",
            "config": config,
            **agg,
            "per_seed": reports,
            "process_wall_time_s": round(time.perf_counter() - t_start, 1),
        }
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / "time_to_competence_seeds.json", result)
        atomic_write_text(
            out / "time_to_competence_seeds.md", _aggregate_markdown(agg, reports, config)
        )
        med = agg["median_wall_time_s"]
        print(
            f"median {'not reached' if med is None else f'{med:.0f} s'} over seeds {seeds} "
            f"(range {agg['min_wall_time_s']} - {agg['max_wall_time_s']} s; "
            f"{agg['reached']}/{len(seeds)} reached)"
        )
        print(f"wrote {out / 'time_to_competence_seeds.json'} and .md")
        return 0 if agg["reached"] == len(seeds) else 1
    if args.from_run is not None:
        run_dir = Path(args.from_run)
        card = json.loads((run_dir / "run_card.json").read_text())
        report = _report(card, str(run_dir), None)
    else:
        report = _fresh(args.config, args.seed, args.timesteps)
        report["process_wall_time_s"] = round(time.perf_counter() - t_start, 1)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "time_to_competence.json", report)
    atomic_write_text(out / "time_to_competence.md", _markdown(report))
    if report["reached"]:
        print(
            f"time to competence: {report['wall_time_s']:.0f} s wall "
            f"({report['train_time_s']:.0f} s training only, {report['num_timesteps']} steps, "
            f"success >= {report['success_threshold']:.0%})"
        )
    else:
        print("competence not reached within the step budget")
    print(f"wrote {out / 'time_to_competence.json'} and .md")
    return 0 if report["reached"] else 1


if __name__ == "__main__":
    sys.exit(main())
