"""Across-seed results of a multi-seed training, the numbers of ``agents/shipped/*/README.md``.

Evaluates the final agent of every ``RUNS/seed_K/`` on each scenario and writes per-seed success
and IAE and the across-seed aggregates (:func:`agents.eval.seeds.evaluate_runs`: episodes on
fixed seeds, ``--select-seed`` for choosing the seed to ship, ``--test-seed`` for the reported
numbers, never used in training or selection; the interquartile mean with a 95 % interval of a
two-level stratified bootstrap)::

    python agents/shipped/summarize_seeds.py runs/ppo-robust-seeds \
        --scenarios random-targets random-masses tracking random-disturbance \
        --select-episodes 200 --select-seed 7000 --episodes 500 --test-seed 9000 \
        --out runs/ppo-robust-seeds/summary
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents import io as aio
from agents.eval.seeds import evaluate_runs, evaluation_markdown


def main(argv: list[str] | None = None) -> int:
    """Evaluate every seed, rank them on the selection seeds, write ``summary.json``/``.md``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", help="folder holding seed_K/ run folders")
    p.add_argument("--scenarios", nargs="+", required=True)
    p.add_argument("--select-episodes", type=int, default=200)
    p.add_argument("--select-seed", type=int, default=7000)
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--test-seed", type=int, default=9000)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    try:
        summary = evaluate_runs(
            args.runs,
            args.scenarios,
            select_episodes=args.select_episodes,
            select_seed=args.select_seed,
            episodes=args.episodes,
            test_seed=args.test_seed,
        )
    except FileNotFoundError as exc:
        print(exc, file=sys.stderr)
        return 2
    wall_s = summary.pop("wall_s")
    summary.update(command=sys.argv, wall_s=wall_s)
    text = evaluation_markdown(summary)
    out = Path(args.out)
    aio.atomic_write_json(out / "summary.json", summary)
    aio.atomic_write_text(out / "summary.md", text)
    print(text, end="")
    print(f"ranking (selection seeds): {summary['ranking']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
