"""Results across training seeds: a folder of ``seed_K/`` runs summarized, two ways.

* :func:`summarize_runs` reads each run's card (its periodic evaluations): per seed the final and
  best evaluation success and the time to competence, and across seeds their median and
  interquartile mean (IQM) with 95 % percentile bootstraps over seeds
  (:func:`agents.eval.stats.bootstrap`). ``two-link-arm train --summarize OUT`` writes it as
  ``OUT/seeds.json`` and ``OUT/seeds.md``.
* :func:`evaluate_runs` evaluates each run's final agent on fixed episodes instead: on selection
  seeds, to rank the runs (for choosing the one to ship), and on test seeds never used in
  training or selection, whose success and IAE get the IQM over seeds with a 95 % two-level
  stratified bootstrap (:func:`agents.eval.stats.seed_episode_bootstrap`: per scenario the seeds
  resampled, then the episodes of each drawn seed). The shipped agents' ``README.md`` numbers
  come from it (``agents/shipped/summarize_seeds.py``).

Seeds that never reached competence count as ``inf`` steps in the time to competence (its
median is ``inf`` when half of them never did).
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents import io as aio
from agents.eval.engine import evaluate
from agents.eval.stats import bootstrap, seed_episode_bootstrap
from agents.eval.tables import markdown_table
from agents.policy import load
from agents.policy.folder import MODEL_FILE
from two_link_env.scenarios import get_scenario

SEED_DIR: Final = "seed_{seed}"
"""Run folder of seed ``K`` inside a folder of seed runs."""
SUMMARY_JSON: Final = "seeds.json"
SUMMARY_MD: Final = "seeds.md"

_SEED_DIR_RE: Final = re.compile(r"^seed_(\d+)$")


def seed_runs(out: str | Path) -> dict[int, Path]:
    """``{seed: folder}`` of every ``seed_K/`` under ``out`` that holds a run card."""
    found = {}
    folder = Path(out)
    if folder.is_dir():
        for child in folder.iterdir():
            match = _SEED_DIR_RE.match(child.name)
            if match and (child / aio.RUN_CARD).is_file():
                found[int(match.group(1))] = child
    return dict(sorted(found.items()))


def read_card(folder: Path) -> dict[str, Any] | None:
    """A run folder's card, or ``None`` if it is missing or unreadable."""
    try:
        card = json.loads((folder / aio.RUN_CARD).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return card if isinstance(card, dict) else None


# --------------------------------------------------------------------------- from the run cards


def seed_row(seed: int, card: dict[str, Any]) -> dict[str, Any]:
    """One seed's line of the summary, from its run card."""
    evaluations = card.get("evaluations") or []
    final = evaluations[-1] if evaluations else None
    best = card.get("best")
    ttc = card.get("time_to_competence")
    settings = (card.get("settings") or {}).get("TwoLinkArm-v0", {})
    return {
        "seed": seed,
        "status": card.get("status"),
        "num_timesteps": card.get("num_timesteps"),
        "wall_time_s": card.get("wall_time_s"),
        "final_success": None if final is None else final["success_rate"],
        "final_at": None if final is None else final["num_timesteps"],
        "best_success": None if best is None else best["success_rate"],
        "best_at": None if best is None else best["num_timesteps"],
        "time_to_competence_steps": None if ttc is None else ttc["num_timesteps"],
        "time_to_competence_s": None if ttc is None else ttc["wall_time_s"],
        "success_threshold": settings.get("eval", {}).get("success_threshold"),
    }


def _aggregate(values: Sequence[float]) -> dict[str, Any]:
    return {
        "n": len(values),
        "median": bootstrap(values, "median").to_dict(),
        "iqm": bootstrap(values, "iqm").to_dict(),
    }


def summarize_runs(out: str | Path, write: bool = True) -> dict[str, Any]:
    """The across-seed summary of every ``seed_K/`` run under ``out``, from the run cards.

    Works on any folder of seed runs (``train --seeds``, or ``train --seed K --out OUT/seed_K``
    run by hand).

    Args:
        out: The folder holding ``seed_K/`` run folders.
        write: Also write ``out/seeds.json`` and ``out/seeds.md``.

    Returns:
        ``{"seeds": [per-seed rows], "aggregate": {...}, "confidence": 0.95}``.

    Raises:
        FileNotFoundError: If ``out`` holds no ``seed_K/`` run.
        ValueError: If a run card cannot be read.
    """
    runs = seed_runs(out)
    if not runs:
        raise FileNotFoundError(f"{str(out)!r} holds no seed_K/ run folder with a {aio.RUN_CARD}")
    rows = []
    for seed, folder in runs.items():
        card = read_card(folder)
        if card is None:
            raise ValueError(f"cannot read {str(folder / aio.RUN_CARD)!r}")
        rows.append(seed_row(seed, card))
    aggregate: dict[str, Any] = {}
    for key in ("final_success", "best_success"):
        values = [r[key] for r in rows if r[key] is not None]
        aggregate[key] = _aggregate(values) if values else None
    ttc = [
        math.inf if r["time_to_competence_steps"] is None else r["time_to_competence_steps"]
        for r in rows
        if r["final_success"] is not None
    ]
    aggregate["time_to_competence_steps"] = _aggregate(ttc) if ttc else None
    aggregate["reached_competence"] = sum(r["time_to_competence_steps"] is not None for r in rows)
    summary = {"seeds": rows, "aggregate": aggregate, "confidence": 0.95}
    if write:
        aio.atomic_write_json(Path(out) / SUMMARY_JSON, summary)
        aio.atomic_write_text(Path(out) / SUMMARY_MD, runs_markdown(summary))
    return summary


def _num(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, float) and math.isinf(value):
        return "never"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _interval(estimate: dict[str, float] | None) -> str:
    if estimate is None:
        return "–"
    value, low, high = estimate["value"], estimate["low"], estimate["high"]
    return f"{_num(value)} [{_num(low)}, {_num(high)}]"


def runs_markdown(summary: dict[str, Any]) -> str:
    """``seeds.md``: the per-seed table and the across-seed aggregates of :func:`summarize_runs`."""
    header = [
        "seed", "status", "steps", "final success", "best success (at step)",
        "time to competence (steps)", "time to competence (s)",
    ]  # fmt: skip
    rows = [
        [
            str(r["seed"]),
            str(r["status"]),
            _num(r["num_timesteps"]),
            _num(r["final_success"]),
            f"{_num(r['best_success'])} ({_num(r['best_at'])})",
            "never"
            if r["time_to_competence_steps"] is None and r["final_success"] is not None
            else _num(r["time_to_competence_steps"]),
            _num(r["time_to_competence_s"]),
        ]
        for r in summary["seeds"]
    ]
    agg = summary["aggregate"]
    names = {
        "final_success": "final evaluation success",
        "best_success": "best evaluation success",
        "time_to_competence_steps": "time to competence (steps; never = inf)",
    }
    agg_rows = [
        [
            title,
            str(agg[key]["n"]) if agg[key] else "0",
            _interval(agg[key]["median"] if agg[key] else None),
            _interval(agg[key]["iqm"] if agg[key] else None),
        ]
        for key, title in names.items()
    ]
    thresholds = {r["success_threshold"] for r in summary["seeds"]} - {None}
    threshold = ", ".join(f"{t:.0%}" for t in sorted(thresholds)) or "the config's threshold"
    return (
        "# Training seeds\n\n"
        + markdown_table(header, rows)
        + "\n## Across seeds\n\n"
        + markdown_table(["measure", "seeds", "median [95% CI]", "IQM [95% CI]"], agg_rows)
        + f"\n- {agg['reached_competence']} of {len(summary['seeds'])} seeds reached "
        f"competence (evaluation success >= {threshold}).\n"
        "- IQM: interquartile mean (mean of the middle half of the seeds); intervals are 95 % "
        "percentile bootstraps over seeds.\n"
    )


# --------------------------------------------------------------------------- by evaluation


def finished_runs(out: str | Path) -> list[Path]:
    """The ``seed_K/`` folders under ``out`` that hold a final agent, in seed order."""
    return sorted(
        (d for d in Path(out).glob("seed_*") if (d / MODEL_FILE).is_file()),
        key=lambda d: int(d.name.split("_")[1]),
    )


def episode_scores(
    runs: Sequence[Path], scenarios: Sequence[str], episodes: int, seed: int
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{scenario: {run: {"success": bool[], "iae": float[]}}}`` of each run's final agent.

    Every run meets the same episodes (seeds ``seed, seed + 1, ...``); IAE is summed over both
    joints (rad·s).
    """
    out: dict[str, dict[str, dict[str, Any]]] = {}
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


def _per_run(data: dict[str, Any], runs: Sequence[Path], scenarios: Sequence[str]) -> dict:
    return {
        r.name: {
            s: {
                "success_rate": float(data[s][r.name]["success"].mean()),
                "mean_iae": float(data[s][r.name]["iae"].mean()),
            }
            for s in scenarios
        }
        for r in runs
    }


def evaluate_runs(
    out: str | Path,
    scenarios: Sequence[str],
    *,
    select_episodes: int = 200,
    select_seed: int = 7000,
    episodes: int = 500,
    test_seed: int = 9000,
) -> dict[str, Any]:
    """Evaluate every seed's final agent, rank the seeds and aggregate them on test episodes.

    Args:
        out: The folder holding ``seed_K/`` run folders.
        scenarios: The scenarios evaluated.
        select_episodes: Episodes per scenario for the ranking.
        select_seed: First seed of the ranking's episodes.
        episodes: Episodes per scenario for the reported numbers.
        test_seed: First seed of the reported episodes (used neither in training nor in
            ranking).

    Returns:
        ``runs``, ``scenarios``, ``selection`` and ``test`` (episodes, seed, per run and scenario
        the success rate and mean IAE), ``ranking`` (best first: by the worst scenario's success,
        then the mean success, then the mean IAE, on the ranking episodes), ``aggregate`` (per
        scenario the IQMs of success and IAE with their intervals, ``(value, low, high)``) and
        ``training`` (each run's steps, wall time and time to competence).

    Raises:
        FileNotFoundError: If ``out`` holds no finished run.
    """
    started = time.perf_counter()
    runs = finished_runs(out)
    if not runs:
        raise FileNotFoundError(f"no finished runs in {out}")
    select = episode_scores(runs, scenarios, select_episodes, select_seed)
    test = episode_scores(runs, scenarios, episodes, test_seed)
    sel, tst = _per_run(select, runs, scenarios), _per_run(test, runs, scenarios)

    def key(run: str) -> tuple[float, float, float]:
        rates = [sel[run][s]["success_rate"] for s in scenarios]
        iaes = [sel[run][s]["mean_iae"] for s in scenarios]
        return (min(rates), float(np.mean(rates)), -float(np.mean(iaes)))

    ranking = sorted(sel, key=key, reverse=True)
    aggregate = {}
    rng = np.random.default_rng(0)
    for s in scenarios:
        succ = [test[s][r.name]["success"].astype(float) for r in runs]
        iae = [test[s][r.name]["iae"] for r in runs]
        aggregate[s] = {
            "success_iqm": seed_episode_bootstrap(succ, "rate", rng),
            "iae_iqm": seed_episode_bootstrap(iae, "pooled", rng),
        }
    cards = {r.name: read_card(r) or {} for r in runs}
    return {
        "runs": str(out),
        "scenarios": list(scenarios),
        "selection": {"episodes": select_episodes, "seed": select_seed, "per_run": sel},
        "test": {"episodes": episodes, "seed": test_seed, "per_run": tst},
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
        "wall_s": round(time.perf_counter() - started, 1),
    }


def evaluation_markdown(summary: dict[str, Any]) -> str:
    """The Markdown of :func:`evaluate_runs`: per seed on the test episodes, then across seeds."""
    sel, tst, scenarios = summary["selection"], summary["test"], summary["scenarios"]
    ranking = summary["ranking"]
    lines = [
        f"Selection: {sel['episodes']} episodes per scenario, seeds {sel['seed']}+; "
        f"test: {tst['episodes']} episodes, seeds {tst['seed']}+.",
        "",
        "| seed | rank | " + " | ".join(f"{s} success / IAE" for s in scenarios) + " |",
        "|---|---|" + "---|" * len(scenarios),
    ]
    for run, per in tst["per_run"].items():
        cells = [f"{per[s]['success_rate']:.1%} / {per[s]['mean_iae']:.3f}" for s in scenarios]
        lines.append(f"| {run} | {ranking.index(run) + 1} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| scenario | success IQM [95 % CI] | IAE IQM (rad·s) [95 % CI] |",
        "|---|---|---|",
    ]
    for s in scenarios:
        a, b = summary["aggregate"][s]["success_iqm"], summary["aggregate"][s]["iae_iqm"]
        lines.append(
            f"| {s} | {a[0]:.1%} [{a[1]:.1%}, {a[2]:.1%}] | {b[0]:.3f} [{b[1]:.3f}, {b[2]:.3f}] |"
        )
    return "\n".join(lines) + "\n"


__all__ = [
    "SEED_DIR",
    "SUMMARY_JSON",
    "SUMMARY_MD",
    "evaluate_runs",
    "evaluation_markdown",
    "finished_runs",
    "runs_markdown",
    "seed_runs",
    "summarize_runs",
]
