"""The smoothness ablation: each remedy's seeds on fresh episodes, a table and a Pareto plot.

Each method is a folder of training runs ``RUNS/METHOD/seed_K/`` (``two-link-arm train --config
agents/configs/ablation/METHOD.yaml --seed K --out RUNS/METHOD/seed_K``). The final agent of
every seed is evaluated with the engine on ``--episodes`` fresh episodes per scenario (seeds
``--test-seed`` +, never used in training); the classical controllers named by ``--controllers``
run on the same episodes. Per method and scenario the table gives, as the interquartile mean
(IQM) over seeds with a 95 % two-level stratified bootstrap interval (seeds resampled, then each
drawn seed's episodes; :func:`agents.eval.stats.seed_episode_bootstrap`):

* success (the IQM of the per-seed success rates);
* IAE, both joints (rad·s), TV(τ)/s, both joints (N·m/s), and the CAPS spectral smoothness
  ``Sm``, both joints (N·m), each the IQM of all episodes of all seeds; and the median TV.

The Pareto plot puts every method (and controller) at its IQM IAE against its IQM TV, log-log,
with the intervals as whiskers, one panel per scenario, and draws the non-dominated front (the
command is one line)::

    python agents/shipped/smoothness_ablation.py runs/abl
        --methods baseline caps gsde lowpass meanrate combo
        --scenarios random-targets random-masses tracking random-disturbance hardware
        --episodes 200 --test-seed 9000 --controllers ctc smc-bl smc-st --out runs/abl/summary
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents import io as aio
from agents.eval.engine import evaluate
from agents.eval.seeds import finished_runs
from agents.eval.stats import BOOTSTRAP_SEED, seed_episode_bootstrap
from agents.eval.tables import markdown_table
from agents.policy import load
from two_link_env.scenarios import get_scenario

SCORES: Final = ("iae", "torque_variation", "spectral_smoothness")
"""Per-episode scores (both joints summed) the table aggregates besides success."""


def episode_values(result: Any) -> dict[str, np.ndarray]:
    """Per episode: success (0/1) and the both-joint sums of :data:`SCORES`."""
    out = {"success": result.success().astype(np.float64)}
    for name in SCORES:
        out[name] = np.sum(result.metrics[name], axis=1).astype(np.float64)
    return out


def evaluate_method(
    runs: Sequence[Path], scenarios: Sequence[str], episodes: int, seed: int
) -> dict[str, list[dict[str, np.ndarray]]]:
    """``{scenario: [per-seed episode values, ...]}`` of one method's final agents."""
    out: dict[str, list[dict[str, np.ndarray]]] = {s: [] for s in scenarios}
    for run in runs:
        agent = load(run)
        for name in scenarios:
            scenario = get_scenario(name).with_overrides(episodes=episodes, seed=seed)
            out[name].append(episode_values(evaluate(agent, scenario, trajectories="none")))
    return out


def aggregate(per_seed: list[dict[str, np.ndarray]], rng: np.random.Generator) -> dict[str, Any]:
    """IQMs with intervals over seeds and episodes (one scenario of one method)."""
    row: dict[str, Any] = {"seeds": len(per_seed)}
    row["success"] = seed_episode_bootstrap([v["success"] for v in per_seed], "rate", rng)
    for name in SCORES:
        values = [v[name] for v in per_seed]
        row[name] = seed_episode_bootstrap(values, "pooled", rng)
    pooled = np.concatenate([v["torque_variation"] for v in per_seed])
    row["median_tv"] = float(np.median(pooled))
    row["per_seed_success"] = [float(v["success"].mean()) for v in per_seed]
    return row


def _estimate(e: Sequence[float], digits: int = 3, percent: bool = False) -> str:
    value, lo, hi = e
    if percent:
        return f"{100 * value:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
    return f"{value:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def table_markdown(summary: dict[str, Any]) -> str:
    """One table per scenario: a row per method (and controller)."""
    lines = []
    for scenario, rows in summary["results"].items():
        lines += [f"**{scenario}** ({summary['episodes']} episodes per seed)", ""]
        body = []
        for method, r in rows.items():
            body.append(
                [
                    f"`{method}`",
                    str(r["seeds"]),
                    _estimate(r["success"], percent=True),
                    _estimate(r["iae"]),
                    _estimate(r["torque_variation"]),
                    f"{r['median_tv']:.3g}",
                    _estimate(r["spectral_smoothness"]),
                ]
            )
        header = [
            "method",
            "seeds",
            "success IQM",
            "IAE IQM (rad·s)",
            "TV IQM (N·m/s)",
            "TV median",
            "Sm IQM (N·m)",
        ]
        lines += [markdown_table(header, body), ""]
    return "\n".join(lines)


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats on both coordinates (lower is better)."""
    front = []
    for i, (x, y) in enumerate(points):
        dominated = any(
            (x2 <= x and y2 <= y) and (x2 < x or y2 < y)
            for j, (x2, y2) in enumerate(points)
            if j != i
        )
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def plot_pareto(summary: dict[str, Any], path: Path) -> Path:
    """IAE against TV, log-log, a panel per scenario, whiskers and the front."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(summary["results"])
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.2 * len(scenarios), 4.0), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        rows = summary["results"][scenario]
        names = list(rows)
        pts = [(rows[m]["torque_variation"][0], rows[m]["iae"][0]) for m in names]
        for m, (x, y) in zip(names, pts, strict=True):
            tv, ia = rows[m]["torque_variation"], rows[m]["iae"]
            classical = m in summary["controllers"]
            ax.errorbar(
                x,
                y,
                xerr=[[x - tv[1]], [tv[2] - x]],
                yerr=[[y - ia[1]], [ia[2] - y]],
                fmt="s" if classical else "o",
                color="0.45" if classical else None,
                capsize=2,
                label=m,
            )
            ax.annotate(m, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        front = pareto_front(pts)
        ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("TV(τ)/s, both joints (N·m/s)")
        ax.set_ylabel("IAE, both joints (rad·s)")
        ax.set_title(scenario)
        ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    aio.atomic_write_bytes(path, _png(fig))
    plt.close(fig)
    return path


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    """Evaluate every method's seeds (and the controllers), write the summary and the plot."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", help="folder holding METHOD/seed_K/ run folders")
    p.add_argument("--methods", nargs="+", required=True)
    p.add_argument("--scenarios", nargs="+", required=True)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--test-seed", type=int, default=9000)
    p.add_argument("--controllers", nargs="*", default=[])
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    results: dict[str, dict[str, Any]] = {s: {} for s in args.scenarios}
    for method in args.methods:
        runs = finished_runs(Path(args.runs) / method)
        if not runs:
            print(f"no finished runs in {Path(args.runs) / method}", file=sys.stderr)
            return 2
        per = evaluate_method(runs, args.scenarios, args.episodes, args.test_seed)
        for scenario, seeds in per.items():
            results[scenario][method] = aggregate(seeds, rng)
        print(f"{method}: {len(runs)} seeds evaluated", flush=True)
    for name in args.controllers:
        for scenario in args.scenarios:
            sc = get_scenario(scenario).with_overrides(episodes=args.episodes, seed=args.test_seed)
            values = episode_values(evaluate(name, sc, trajectories="none"))
            results[scenario][name] = aggregate([values], rng)
    summary = {
        "methods": args.methods,
        "controllers": args.controllers,
        "episodes": args.episodes,
        "test_seed": args.test_seed,
        "results": results,
        "command": sys.argv,
        "wall_s": round(time.perf_counter() - t0, 1),
        "iqm": "interquartile mean; success over per-seed rates, scores over pooled episodes",
    }
    out = Path(args.out)
    aio.atomic_write_json(out / "ablation.json", summary)
    text = table_markdown(summary)
    aio.atomic_write_text(out / "ablation.md", text)
    plot_pareto(summary, out / "pareto.png")
    print(text, end="")
    print(f"wrote {out / 'ablation.md'}, ablation.json and pareto.png ({summary['wall_s']} s)")
    return 0


__all__ = ["aggregate", "episode_values", "pareto_front", "plot_pareto", "table_markdown"]

if __name__ == "__main__":
    sys.exit(main())
