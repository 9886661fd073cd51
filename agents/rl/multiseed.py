"""Several training seeds of one config: ``two-link-arm train --seeds 0-4 --out OUT``.

Each seed ``K`` is an ordinary run folder ``OUT/seed_K/`` (:func:`agents.rl.training.train`
with ``seed=K``), trained from the one config saved as ``OUT/config.yml``; ``OUT/seeds_plan.json``
lists the seeds. With the local backend the seeds train one after another; with Ray each seed is
a Ray task (one CPU, one torch thread), all in parallel. A seed's task trains its run, or resumes
it from its last checkpoint if one exists, so an interrupted multi-seed run continues with
``train --resume OUT`` (every unfinished seed resumes; finished ones are left alone).

When every seed is done, the across-seed summary (:func:`agents.eval.seeds.summarize_runs`)
writes ``OUT/seeds.json`` and ``OUT/seeds.md``; ``two-link-arm train --summarize OUT`` writes it
for any folder of ``seed_K/`` runs.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

from agents import io as aio
from agents.eval.backends import import_ray
from agents.eval.seeds import SEED_DIR, SUMMARY_MD, read_card, seed_runs, summarize_runs
from agents.policy.folder import CONFIG_FILE
from agents.policy.threads import one_thread
from agents.rl import training
from agents.rl.config import dump_config
from agents.rl.saving import checkpoints

PLAN_FILE: Final = "seeds_plan.json"
"""The seeds and settings of a multi-seed run (marks the folder as one)."""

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
    folder = seed_dir(out, seed)
    card = read_card(folder)
    if card is not None and card.get("status") == "finished" and timesteps is None:
        return folder
    if card is not None and checkpoints(folder):
        return training.resume(
            folder, timesteps=timesteps, backend=vec_env, log=log, command=command
        )
    return training.train(
        Path(out) / CONFIG_FILE,
        folder,
        timesteps=timesteps,
        seed=seed,
        force=True,
        backend=vec_env,
        log=log,
        command=command,
    )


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
    algo: str | None = None,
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
        algo: The algorithm asked for (see :func:`agents.rl.training.prepare`).

    Returns:
        The multi-seed folder.

    Raises:
        ValueError: For no seeds, or a seed given twice.
        agents.io.OutputExistsError: If ``out`` may not be used.
        agents.rl.training.TrainingInterrupted: After Ctrl-C (resume with ``--resume out``).
    """
    seeds = parse_seeds([str(s) for s in seeds])
    experiment = training.prepare(
        config, timesteps=timesteps, n_envs=n_envs, scenario=scenario, algo=algo
    )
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
    log = log or _stderr
    command = list(command or sys.argv)
    if backend == "local":
        for seed in seeds:
            try:
                train_or_resume(
                    out, seed, timesteps=timesteps, vec_env=vec_env, log=log, command=command
                )
            except training.TrainingInterrupted as exc:
                raise training.TrainingInterrupted(out, exc.checkpoint) from None
    elif backend == "ray":
        _run_on_ray(out, seeds, timesteps, vec_env, address, command)
    else:
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    summarize_runs(out)
    log(f"seeds {', '.join(map(str, seeds))} done; summary in {out / SUMMARY_MD}")
    return out


INTERRUPT_GRACE_S: Final = 120.0
"""After Ctrl-C, how long the driver waits for the seeds' tasks to save their checkpoints."""


def _seed_task(out: str, seed: int, timesteps: int | None, vec_env: str, command: list[str]) -> str:
    """One seed in a Ray worker (one torch thread); its lines go to the driver tagged."""
    one_thread()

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
    ray = import_ray()
    from agents.eval.distributed import MAX_RETRIES, gather, ray_session  # imports Ray

    with ray_session(address):
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_seed_task)
        refs = {
            task.remote(str(out.resolve()), seed, timesteps, vec_env, command): seed
            for seed in seeds
        }
        gather(refs, lambda _seed, _folder: None, cancel_force=False, grace_s=INTERRUPT_GRACE_S)


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


__all__ = [
    "PLAN_FILE",
    "is_multiseed",
    "parse_seeds",
    "resume_seeds",
    "seed_dir",
    "train_or_resume",
    "train_seeds",
]
