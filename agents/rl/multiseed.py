"""Several training seeds of one config: ``two-link-arm train --seeds 0-4 --out OUT``.

Each seed ``K`` is an ordinary run folder ``OUT/seed_K/`` (:func:`agents.rl.training.train`
with ``seed=K``), trained from the one config saved as ``OUT/config.yml``; ``OUT/seeds_plan.json``
lists the seeds. With the local backend the seeds train one after another; with Ray each seed is
a Ray task (one CPU, one torch thread), all in parallel. A seed's task trains its run, or resumes
it from its last checkpoint if one exists, so an interrupted multi-seed run continues with
``train --resume OUT`` (every unfinished seed resumes; finished ones are left alone).

The across-seed summary (:func:`summarize`) reads any folder of ``seed_K/`` runs, however they
were trained, and writes ``OUT/seeds.json`` and ``OUT/seeds.md``: per seed the final and best
evaluation success and the time to competence, and across seeds the median and interquartile
mean with 95 % bootstrap intervals (:mod:`agents.eval.stats`)::

    python -m agents.rl.multiseed summarize OUT
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

from agents import io as aio

SEED_DIR: Final = "seed_{seed}"
"""Run folder of seed ``K`` inside a multi-seed folder."""
PLAN_FILE: Final = "seeds_plan.json"
"""The seeds and settings of a multi-seed run (marks the folder as one)."""
CONFIG_FILE: Final = "config.yml"
SUMMARY_JSON: Final = "seeds.json"
SUMMARY_MD: Final = "seeds.md"

_SEED_DIR_RE: Final = re.compile(r"^seed_(\d+)$")
_RANGE_RE: Final = re.compile(r"^(\d+)-(\d+)$")


# --------------------------------------------------------------------------- seeds


def parse_seeds(tokens: Sequence[str]) -> list[int]:
    """Seeds from ``["0", "1", "2"]`` or ranges ``["0-4"]`` (inclusive), in order, no repeats.

    Raises:
        ValueError: For a token that is not a seed or a range ``A-B`` with ``A <= B``, a seed
            outside ``[0, 2**31)``, or a seed given twice.
    """
    seeds: list[int] = []
    for token in tokens:
        text = str(token).strip()
        match = _RANGE_RE.match(text)
        if match:
            lo, hi = int(match.group(1)), int(match.group(2))
            if lo > hi:
                raise ValueError(f"seeds: range {text!r} runs backwards; write it low-high")
            seeds.extend(range(lo, hi + 1))
        elif text.isdigit():
            seeds.append(int(text))
        else:
            raise ValueError(f"seeds: expected a seed (0, 1, ...) or a range A-B, got {text!r}")
    if not seeds:
        raise ValueError("seeds: give at least one seed")
    for seed in seeds:
        if not 0 <= seed < 2**31:
            raise ValueError(f"seeds: {seed} is outside [0, 2**31)")
    repeated = sorted({s for s in seeds if seeds.count(s) > 1})
    if repeated:
        raise ValueError(f"seeds: given more than once: {repeated}")
    return seeds


def seed_dir(out: str | Path, seed: int) -> Path:
    """``OUT/seed_K``."""
    return Path(out) / SEED_DIR.format(seed=seed)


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


def is_multiseed(path: str | Path) -> bool:
    """Whether ``path`` is a multi-seed folder (it has a plan, or seed runs and no run card)."""
    path = Path(path)
    if (path / PLAN_FILE).is_file():
        return True
    return not (path / aio.RUN_CARD).is_file() and bool(seed_runs(path))


# --------------------------------------------------------------------------- one seed


def train_or_resume(
    out: str | Path,
    seed: int,
    *,
    timesteps: int | None = None,
    vec_env: str = "auto",
    log: Callable[[str], None] | None = None,
    command: Sequence[str] | None = None,
) -> Path:
    """Bring seed ``seed`` of the multi-seed folder ``out`` to the end of its budget.

    A finished run is left as it is, a run with a checkpoint is resumed from it, anything else
    (no run yet, or one stopped before its first checkpoint) trains from the start. Running it
    again after any interruption therefore never redoes finished work, which is what makes a
    seed's Ray task safe to retry.

    Returns:
        The seed's run folder.
    """
    from agents.rl import training
    from agents.rl.saving import checkpoints

    folder = seed_dir(out, seed)
    card = _read_card(folder)
    if card is not None and card.get("status") == "finished" and timesteps is None:
        return folder
    if card is not None and checkpoints(folder):
        return training.resume(
            folder, timesteps=timesteps, backend=vec_env, log=log, command=command
        )
    return training.train(
        Path(out) / CONFIG_FILE, folder, timesteps=timesteps, seed=seed, force=True,
        backend=vec_env, log=log, command=command,
    )  # fmt: skip


def _read_card(folder: Path) -> dict[str, Any] | None:
    try:
        return json.loads((folder / aio.RUN_CARD).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


# --------------------------------------------------------------------------- many seeds


def _prepare(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise aio.OutputExistsError(f"--out {str(out)!r} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise aio.OutputExistsError(
                f"--out {str(out)!r} exists and is not empty; pass --force to replace it, "
                "--resume to continue it, or choose another folder"
            )
        if not is_multiseed(out):
            raise aio.OutputExistsError(
                f"--out {str(out)!r} is not empty and is not a multi-seed run; refusing to "
                "replace it, even with --force"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def train_seeds(
    config: Any,
    out: str | Path,
    seeds: Sequence[int],
    *,
    timesteps: int | None = None,
    n_envs: int | None = None,
    scenario: str | None = None,
    force: bool = False,
    vec_env: str = "auto",
    backend: str = "local",
    address: str | None = None,
    log: Callable[[str], None] | None = None,
    command: Sequence[str] | None = None,
) -> Path:
    """Train one run per seed into ``out/seed_K/`` and write the across-seed summary.

    Args:
        config: An :class:`~agents.rl.config.ExperimentConfig`, a YAML path, or ``None`` for the
            tuned default.
        out: The multi-seed folder (new or empty, or a multi-seed folder with ``force``).
        seeds: The seeds (see :func:`parse_seeds`).
        timesteps: Overrides ``n_timesteps``.
        n_envs: Overrides ``n_envs``.
        scenario: Overrides the training scenario.
        force: Replace an earlier multi-seed run in ``out``.
        vec_env: Training VecEnv of every seed (``auto``, ``native``, ``dummy``).
        backend: ``local`` (one seed after another) or ``ray`` (one Ray task per seed).
        address: With ``ray``: the cluster (see :func:`agents.eval.backends.open_backend`).
        log: Where progress lines go (default: stderr).
        command: The command line recorded in the run cards.

    Returns:
        The multi-seed folder.

    Raises:
        ValueError: For no seeds, or a seed given twice.
        agents.io.OutputExistsError: If ``out`` may not be used.
        agents.rl.training.TrainingInterrupted: After Ctrl-C (resume with ``--resume out``).
    """
    from agents.rl.config import dump_config
    from agents.rl.training import prepare

    seeds = parse_seeds([str(s) for s in seeds])
    experiment = prepare(config, timesteps=timesteps, n_envs=n_envs, scenario=scenario)
    out = Path(out)
    _prepare(out, force)
    aio.atomic_write_text(out / CONFIG_FILE, dump_config(experiment.config))
    plan = {"seeds": seeds, "vec_env": vec_env, "command_line": list(command or sys.argv)}
    aio.atomic_write_json(out / PLAN_FILE, plan)
    return _run_plan(out, seeds, None, vec_env, backend, address, log, command)


def resume_seeds(
    out: str | Path,
    *,
    timesteps: int | None = None,
    vec_env: str | None = None,
    backend: str = "local",
    address: str | None = None,
    log: Callable[[str], None] | None = None,
    command: Sequence[str] | None = None,
) -> Path:
    """Continue every unfinished seed of the multi-seed folder ``out``, then summarize.

    Raises:
        FileNotFoundError: If ``out`` has no plan (``seeds_plan.json``) and no config.
    """
    out = Path(out)
    plan_path = out / PLAN_FILE
    if not plan_path.is_file() or not (out / CONFIG_FILE).is_file():
        raise FileNotFoundError(
            f"--resume {str(out)!r}: no {PLAN_FILE} and {CONFIG_FILE} (not a folder written by "
            "train --seeds); resume each seed_K/ folder on its own"
        )
    plan = json.loads(plan_path.read_text(encoding="utf-8"))
    vec_env = vec_env or plan.get("vec_env", "auto")
    return _run_plan(out, plan["seeds"], timesteps, vec_env, backend, address, log, command)


def _run_plan(
    out: Path,
    seeds: Sequence[int],
    timesteps: int | None,
    vec_env: str,
    backend: str,
    address: str | None,
    log: Callable[[str], None] | None,
    command: Sequence[str] | None,
) -> Path:
    from agents.rl.training import TrainingInterrupted

    log = log or _stderr
    command = list(command or sys.argv)
    if backend == "local":
        for seed in seeds:
            try:
                train_or_resume(
                    out, seed, timesteps=timesteps, vec_env=vec_env, log=log, command=command
                )
            except TrainingInterrupted as exc:
                raise TrainingInterrupted(out, exc.checkpoint) from None
    elif backend == "ray":
        _run_on_ray(out, seeds, timesteps, vec_env, address, command)
    else:
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    summarize(out)
    log(f"seeds {', '.join(map(str, seeds))} done; summary in {out / SUMMARY_MD}")
    return out


INTERRUPT_GRACE_S: Final = 120.0
"""After Ctrl-C, how long the driver waits for the seeds' tasks to save their checkpoints."""


def _seed_task(out: str, seed: int, timesteps: int | None, vec_env: str, command: list[str]) -> str:
    """One seed in a Ray worker (one torch thread); its lines go to the driver tagged."""
    import os

    os.environ["TWO_LINK_ARM_TORCH_THREADS"] = "1"

    def log(msg: str) -> None:
        print(f"[seed {seed}] {msg}", file=sys.stderr, flush=True)

    folder = train_or_resume(
        out, seed, timesteps=timesteps, vec_env=vec_env, log=log, command=command
    )
    return str(folder)


def _run_on_ray(
    out: Path,
    seeds: Sequence[int],
    timesteps: int | None,
    vec_env: str,
    address: str | None,
    command: list[str],
) -> None:
    """Every seed as a Ray task, all at once; Ctrl-C interrupts them (each saves a checkpoint).

    The tasks write into ``out`` themselves: on a cluster it must be on a filesystem every
    node sees.
    """
    from agents.eval.backends import import_ray

    ray = import_ray()
    from agents.eval.distributed import MAX_RETRIES, gather, ray_session

    with ray_session(address):
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_seed_task)
        refs = {
            task.remote(str(out.resolve()), seed, timesteps, vec_env, command): seed
            for seed in seeds
        }
        gather(refs, lambda _seed, _folder: None, cancel_force=False, grace_s=INTERRUPT_GRACE_S)


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- the summary


def seed_row(seed: int, card: dict[str, Any]) -> dict[str, Any]:
    """One seed's line of the summary, from its run card."""
    evaluations = card.get("evaluations") or []
    final = evaluations[-1] if evaluations else None
    best = card.get("best")
    ttc = card.get("time_to_competence")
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
        "success_threshold": (card.get("settings") or {}).get("TwoLinkArm-v0", {}).get(
            "eval", {}).get("success_threshold"),
    }  # fmt: skip


def _aggregate(values: Sequence[float]) -> dict[str, Any]:
    from agents.eval.stats import bootstrap

    return {
        "n": len(values),
        "median": bootstrap(values, "median").to_dict(),
        "iqm": bootstrap(values, "iqm").to_dict(),
    }


def summarize(out: str | Path, write: bool = True) -> dict[str, Any]:
    """The across-seed summary of every ``seed_K/`` run under ``out``.

    Works on any folder of seed runs (``train --seeds``, or ``train --seed K --out OUT/seed_K``
    run by hand). Seeds that never reached competence count as ``inf`` steps in the time to
    competence (its median is ``inf`` when half of them never did).

    Args:
        out: The folder holding ``seed_K/`` run folders.
        write: Also write ``out/seeds.json`` and ``out/seeds.md``.

    Returns:
        ``{"seeds": [per-seed rows], "aggregate": {...}}``.

    Raises:
        FileNotFoundError: If ``out`` holds no ``seed_K/`` run.
    """
    runs = seed_runs(out)
    if not runs:
        raise FileNotFoundError(f"{str(out)!r} holds no seed_K/ run folder with a {aio.RUN_CARD}")
    rows = []
    for seed, folder in runs.items():
        card = _read_card(folder)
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
        aio.atomic_write_text(Path(out) / SUMMARY_MD, summary_markdown(summary))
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


def summary_markdown(summary: dict[str, Any]) -> str:
    """``seeds.md``: the per-seed table and the across-seed aggregates."""
    from agents.eval.tables import markdown_table

    header = [
        "seed", "status", "steps", "final success", "best success (at step)",
        "time to competence (steps)", "time to competence (s)",
    ]  # fmt: skip
    rows = [
        [
            str(r["seed"]), str(r["status"]), _num(r["num_timesteps"]), _num(r["final_success"]),
            f"{_num(r['best_success'])} ({_num(r['best_at'])})",
            "never" if r["time_to_competence_steps"] is None and r["final_success"] is not None
            else _num(r["time_to_competence_steps"]),
            _num(r["time_to_competence_s"]),
        ]
        for r in summary["seeds"]
    ]  # fmt: skip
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


# --------------------------------------------------------------------------- command line


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.rl.multiseed summarize OUT``: write ``seeds.json`` and ``seeds.md``."""
    parser = argparse.ArgumentParser(
        prog="python -m agents.rl.multiseed",
        description="Summarize a folder of seed_K/ training runs across seeds.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("summarize", help="write OUT/seeds.json and OUT/seeds.md")
    p.add_argument("out", metavar="OUT", help="folder holding seed_K/ run folders")
    args = parser.parse_args(argv)
    try:
        summarize(args.out)
    except (FileNotFoundError, ValueError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(Path(args.out) / SUMMARY_MD)
    return 0


if __name__ == "__main__":
    sys.exit(main())
