"""Across-seed results of a multi-seed training, the numbers of ``agents/shipped/*/README.md``.

Evaluates the final agent of every ``RUNS/seed_K/`` on each scenario (episodes on fixed seeds:
``--select-seed`` for choosing the seed to ship, ``--test-seed`` for the reported numbers, never
used in training or selection), and writes per-seed success and IAE and the across-seed
aggregates: the interquartile mean (IQM, Agarwal et al. 2021) with a 95 % percentile interval
of a two-level stratified bootstrap (per scenario: resample the seeds, then the episodes of each
drawn seed; 2000 resamples, generator seed 0). Success is the IQM of the per-seed success rates;
IAE (summed over both joints, rad·s) the IQM of all episodes of all seeds. ``rliable`` 1.2.0
installs here but does not import (its ``arch`` dependency fails against the installed pandas),
so the bootstrap is written out below with NumPy (``scipy.stats.trim_mean`` for the IQM).

Usage::

    python agents/shipped/summarize_seeds.py runs/ppo-robust-seeds \
        --scenarios random-targets random-masses tracking random-disturbance \
        --select-episodes 200 --select-seed 7000 --episodes 500 --test-seed 9000 \
        --out runs/ppo-robust-seeds/summary
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

RESAMPLES = 2000


def iqm(x: np.ndarray) -> float:
    """Interquartile mean (mean of the middle 50 %, ``scipy.stats.trim_mean(x, 0.25)``)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(x, dtype=float), 0.25))


def two_level_bootstrap(
    per_seed: list[np.ndarray], statistic: str, rng: np.random.Generator
) -> tuple[float, float, float]:
    """IQM and its 95 % interval, resampling seeds and then each drawn seed's episodes.

    ``statistic``: ``"rate"`` (IQM of per-seed means) or ``"pooled"`` (IQM of all episodes).
    """

    def stat(groups: list[np.ndarray]) -> float:
        if statistic == "rate":
            return iqm(np.array([g.mean() for g in groups]))
        return iqm(np.concatenate(groups))

    point = stat(per_seed)
    n = len(per_seed)
    draws = np.empty(RESAMPLES)
    for b in range(RESAMPLES):
        seeds = rng.integers(0, n, n)
        groups = [per_seed[k][rng.integers(0, per_seed[k].size, per_seed[k].size)] for k in seeds]
        draws[b] = stat(groups)
    lo, hi = np.percentile(draws, [2.5, 97.5])
    return point, float(lo), float(hi)


def evaluate_runs(runs: list[Path], scenarios: list[str], episodes: int, seed: int) -> dict:
    """``{scenario: {run: {"success": bool[], "iae": float[]}}}`` of each run's final agent."""
    from agents.eval.engine import evaluate
    from agents.policy import load
    from two_link_env.scenarios import get_scenario

    out: dict = {}
    for name in scenarios:
        sc = get_scenario(name)
        out[name] = {}
        for run in runs:
            res = evaluate(load(run), sc, episodes, seed, trajectories="none")
            out[name][run.name] = {
                "success": np.all(res.metrics["success"], axis=1) & ~res.diverged,
                "iae": res.metrics["iae"].sum(axis=1),
            }
    return out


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

    t0 = time.perf_counter()
    runs = sorted(
        (d for d in Path(args.runs).glob("seed_*") if (d / "model.zip").is_file()),
        key=lambda d: int(d.name.split("_")[1]),
    )
    if not runs:
        print(f"no finished runs in {args.runs}", file=sys.stderr)
        return 2
    select = evaluate_runs(runs, args.scenarios, args.select_episodes, args.select_seed)
    test = evaluate_runs(runs, args.scenarios, args.episodes, args.test_seed)

    def per_run(data: dict) -> dict:
        return {
            r.name: {
                s: {
                    "success_rate": float(data[s][r.name]["success"].mean()),
                    "mean_iae": float(data[s][r.name]["iae"].mean()),
                }
                for s in args.scenarios
            }
            for r in runs
        }

    sel, tst = per_run(select), per_run(test)

    def key(run: str) -> tuple[float, float, float]:
        rates = [sel[run][s]["success_rate"] for s in args.scenarios]
        iaes = [sel[run][s]["mean_iae"] for s in args.scenarios]
        return (min(rates), float(np.mean(rates)), -float(np.mean(iaes)))

    ranking = sorted(sel, key=key, reverse=True)
    aggregate = {}
    rng = np.random.default_rng(0)
    for s in args.scenarios:
        succ = [test[s][r.name]["success"].astype(float) for r in runs]
        iae = [test[s][r.name]["iae"] for r in runs]
        aggregate[s] = {
            "success_iqm": two_level_bootstrap(succ, "rate", rng),
            "iae_iqm": two_level_bootstrap(iae, "pooled", rng),
        }
    cards = {r.name: json.loads((r / "run_card.json").read_text()) for r in runs}
    summary = {
        "runs": str(args.runs),
        "scenarios": args.scenarios,
        "selection": {"episodes": args.select_episodes, "seed": args.select_seed, "per_run": sel},
        "test": {"episodes": args.episodes, "seed": args.test_seed, "per_run": tst},
        "ranking": ranking,
        "aggregate": aggregate,
        "training": {
            r: {
                "num_timesteps": c.get("num_timesteps"),
                "wall_time_s": c.get("wall_time_s"),
                "time_to_competence": c.get("time_to_competence"),
            }
            for r, c in cards.items()
        },
        "command": sys.argv,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    lines = [
        f"Selection: {args.select_episodes} episodes per scenario, seeds {args.select_seed}+; "
        f"test: {args.episodes} episodes, seeds {args.test_seed}+.",
        "",
        "| seed | rank | " + " | ".join(f"{s} success / IAE" for s in args.scenarios) + " |",
        "|---|---|" + "---|" * len(args.scenarios),
    ]
    for r in runs:
        cells = [
            f"{tst[r.name][s]['success_rate']:.1%} / {tst[r.name][s]['mean_iae']:.3f}"
            for s in args.scenarios
        ]
        lines.append(f"| {r.name} | {ranking.index(r.name) + 1} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| scenario | success IQM [95 % CI] | IAE IQM (rad·s) [95 % CI] |",
        "|---|---|---|",
    ]
    for s in args.scenarios:
        a, b = aggregate[s]["success_iqm"], aggregate[s]["iae_iqm"]
        lines.append(
            f"| {s} | {a[0]:.1%} [{a[1]:.1%}, {a[2]:.1%}] | {b[0]:.3f} [{b[1]:.3f}, {b[2]:.3f}] |"
        )
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"ranking (selection seeds): {ranking}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
