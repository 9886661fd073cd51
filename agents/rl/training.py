"""Train an agent (PPO, SAC, TD3) on ``TwoLinkArm-v0``: the library behind ``two-link-arm train``.

:func:`train` resolves an :class:`~agents.rl.config.ExperimentConfig` once
(:func:`agents.rl.experiment.resolve`: scenario + env keywords, optional domain randomization,
the SB3 keywords), builds the training env from the result, wraps it as
``base VecEnv -> VecMonitor -> TrainingWrapper (features, shaping) -> VecNormalize``, and runs
the config's algorithm (:data:`agents.rl.algos.ALGOS`: PPO with the project's lean update or
SB3's, SAC and TD3 with SB3's own) with a callback that evaluates, checkpoints and keeps the run
card.

An off-policy run (SAC, TD3) keeps its replay buffer in memory only: checkpoints hold the model
(weights, optimizers, step count) and the normalization, so ``--resume`` continues with an empty
buffer, which refills as training goes on (``learning_starts`` is not waited for again).

The base VecEnv is the native batched adapter (:mod:`agents.rl.sb3_vec`) when it is available and
SB3's ``DummyVecEnv`` over ``gym.make`` envs otherwise; the run card says which.

Run folder (``--out DIR``)::

    run_card.json        command line, resolved config, seeds, versions, wall time, status,
                         evaluation history, time to competence
    config.yml           the resolved config (scenario folded in): retrains the same run
    model.zip  vecnormalize.pkl  agent.json     the final agent (agents.load(DIR))
    best/                the agent of the best evaluation (same three files + config.yml)
    checkpoints/step_000100000/    periodic checkpoints (same files), the last few kept
    tb/                  TensorBoard logs

Seeding: one seed ``s`` (drawn, printed and saved if not given) seeds the algorithm (torch,
NumPy, Python ``random``; SB3's exploration noise draws from NumPy's generator) and the training
arms (arm ``i`` reset with ``s + i``); evaluation uses its own fixed seeds (``eval.seed + i``),
the same at every evaluation.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np
import torch
from stable_baselines3.common.utils import set_random_seed

from agents import io as aio
from agents.policy.folder import CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE
from agents.policy.threads import torch_threads
from agents.processes import sigterm_as_interrupt
from agents.rl.algos import algo as algo_entry
from agents.rl.config import (
    ENV_ID,
    ConfigError,
    ExperimentConfig,
    default_config,
    dump_config,
    load_config,
)
from agents.rl.envs import attach_mean_policy, make_training_venv
from agents.rl.experiment import Experiment, resolve
from agents.rl.run import TrainCallback, TrainingRun
from agents.rl.saving import CHECKPOINT_DIR, checkpoints, save_top_level

TB_DIR: Final = "tb"


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by Ctrl-C after saving a checkpoint; ``run_dir`` can be resumed."""

    def __init__(self, run_dir: Path, checkpoint: Path) -> None:
        super().__init__(f"interrupted; checkpoint saved in {checkpoint}")
        self.run_dir = run_dir
        self.checkpoint = checkpoint


def _check_run_dir(out_dir: Path, force: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise aio.OutputExistsError(f"--out {str(out_dir)!r} is a file, not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()):
        if not force:
            raise aio.OutputExistsError(
                f"--out {str(out_dir)!r} exists and is not empty; pass --force to replace it, "
                "--resume to continue it, or choose another folder"
            )
        if not (out_dir / aio.RUN_CARD).is_file():
            raise aio.OutputExistsError(
                f"--out {str(out_dir)!r} is not empty and has no {aio.RUN_CARD}; refusing to "
                "replace a folder that two-link-arm did not write, even with --force"
            )


def _prepare_run_dir(out_dir: Path, force: bool) -> Path | None:
    """Make ``out_dir`` empty; a previous run (``--force``) is moved aside and returned.

    The caller deletes the old run once the new one has saved something, and puts it back if
    the new one fails before that.
    """
    _check_run_dir(out_dir, force)
    old = None
    if out_dir.is_dir() and any(out_dir.iterdir()):
        old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.parent))
        os.replace(out_dir, old / "run")
    out_dir.mkdir(parents=True, exist_ok=True)
    return old


def draw_seed() -> int:
    """A fresh seed from the OS entropy pool (printed and saved by the trainer)."""
    entropy = np.random.SeedSequence().entropy  # an int when drawn from the OS
    if not isinstance(entropy, int):  # pragma: no cover - only given entropy is not an int
        raise TypeError(f"unexpected entropy {entropy!r}")
    return entropy % 2**31


def _set_threads() -> None:
    threads = torch_threads()
    torch.set_num_threads(1 if threads is None else threads)


def train(
    config: Experiment | ExperimentConfig | str | Path | None,
    out_dir: str | Path,
    *,
    timesteps: int | None = None,
    seed: int | None = None,
    n_envs: int | None = None,
    scenario: str | None = None,
    force: bool = False,
    backend: str = "auto",
    progress_bar: bool = False,
    log: Callable[[str], None] | None = None,
    command: Sequence[str] | None = None,
    stop_at_competence: bool = False,
    on_evaluation: Callable[[dict[str, Any]], None] | None = None,
    algo: str | None = None,
) -> Path:
    """Train the config's algorithm from ``config`` into the new run folder ``out_dir``.

    Args:
        config: A resolved :class:`~agents.rl.experiment.Experiment`, an
            :class:`ExperimentConfig`, a YAML path, or ``None`` for the default config of
            ``algo`` (PPO's tuned one without ``algo``).
        out_dir: The run folder; it must not exist or be empty unless ``force``.
        timesteps: Overrides ``n_timesteps``.
        seed: The run's seed; ``None`` draws one (printed through ``log`` and saved).
        n_envs: Overrides ``n_envs``.
        scenario: Overrides the training ``scenario`` (a built-in name or a YAML path).
        force: Replace an existing run folder (only one that holds a run card).
        backend: Training VecEnv: ``"auto"``, ``"native"`` or ``"dummy"``.
        progress_bar: Show SB3's progress bar (needs tqdm and rich).
        log: Where progress lines go (default: stderr).
        command: The command line recorded in the run card (default ``sys.argv``).
        stop_at_competence: Stop at the first evaluation reaching ``eval.success_threshold``
            (the time-to-competence benchmark); the final agent is saved as usual.
        on_evaluation: Called with each periodic evaluation's history entry (see
            :class:`agents.rl.run.TrainingRun`).
        algo: The algorithm (``train --algo``): picks the default config when ``config`` is
            ``None``, and must be the config's ``algo`` otherwise.

    Returns:
        The run folder.

    Raises:
        agents.io.OutputExistsError: If ``out_dir`` exists, is not empty and ``force`` is false.
        agents.rl.config.ConfigError: For an invalid config, or an ``algo`` that is not the
            config's.
        TrainingInterrupted: After Ctrl-C; a checkpoint was saved and the run can be resumed.
    """
    # resolved once, and everything that can be checked is, before anything is written
    if isinstance(config, Experiment) and timesteps is n_envs is scenario is algo is None:
        experiment = config
    else:
        experiment = prepare(
            config, timesteps=timesteps, n_envs=n_envs, scenario=scenario, algo=algo
        )
    log = log or _stderr
    out_dir = Path(out_dir)
    _check_run_dir(out_dir, force)
    if seed is None:
        seed = draw_seed()
        log(f"seed not given; drew seed {seed} (saved in the run card)")
    _check_seed(seed)
    old = _prepare_run_dir(out_dir, force)
    try:
        return _start(
            out_dir,
            experiment,
            seed,
            command,
            backend,
            progress_bar,
            log,
            stop_at_competence,
            on_evaluation,
        )
    except TrainingInterrupted:
        raise  # the new run holds a checkpoint: the replaced run is not needed
    except BaseException:
        if old is not None:  # nothing of the new run worth keeping: restore the old one
            shutil.rmtree(out_dir, ignore_errors=True)
            os.replace(old / "run", out_dir)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def prepare(
    config: Experiment | ExperimentConfig | str | Path | None,
    *,
    timesteps: int | None = None,
    n_envs: int | None = None,
    scenario: str | None = None,
    algo: str | None = None,
) -> Experiment:
    """The resolved experiment of a run, with the command line's overrides applied.

    Args:
        config: An :class:`Experiment` (its config), an :class:`ExperimentConfig`, a YAML path
            or ``None`` (the default config of ``algo``, PPO's tuned one without it).
        timesteps: Overrides ``n_timesteps``.
        n_envs: Overrides ``n_envs``.
        scenario: Overrides the training ``scenario``.
        algo: The algorithm asked for (``train --algo``); a config of another algorithm is
            refused (its keywords are that algorithm's).

    Raises:
        ValueError: For an unknown ``algo`` (the registered ones named).
        agents.rl.config.ConfigError: For an invalid config or override (the file named), or
            a config whose ``algo`` is not ``algo``.
    """
    if algo is not None:
        algo_entry(algo)  # an unknown name fails before any file is read
    if config is None:
        source, config = "<default config>", default_config(algo or "ppo")
    elif isinstance(config, Experiment):
        source, config = "<config>", config.config
    elif isinstance(config, ExperimentConfig):
        source = "<config>"
    else:
        source, config = str(config), load_config(config)
    if algo is not None and config.algo != algo:
        raise ConfigError(
            f"{source}: --algo {algo}, but the config trains algo {config.algo!r} (its keywords "
            f"are {config.algo}'s); drop --algo or give a config with algo: {algo}"
        )
    changes: dict[str, Any] = {}
    if timesteps is not None:
        changes["n_timesteps"] = timesteps
    if n_envs is not None:
        changes["n_envs"] = n_envs
    if scenario is not None:
        changes["scenario"] = scenario
    if changes:
        config = config.replace(**changes)
    return resolve(config, source)


def _start(
    out_dir: Path,
    experiment: Experiment,
    seed: int,
    command: Sequence[str] | None,
    backend: str,
    progress_bar: bool,
    log: Callable[[str], None],
    stop_at_competence: bool,
    on_evaluation: Callable[[dict[str, Any]], None] | None = None,
) -> Path:
    """Write the run card and config of a new run in ``out_dir`` and train it."""
    config = experiment.config
    card = aio.run_card(
        "train",
        settings=config.to_dict(),
        seed=seed,
        algo=config.algo,
        env_id=ENV_ID,
        run_name=f"{ENV_ID}__{config.algo}__{seed}__"
        f"{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}",
        command_line=list(sys.argv if command is None else command),
        status="starting",
        evaluations=[],
        time_to_competence=None,
        resumed=[],
    )
    aio.atomic_write_text(out_dir / CONFIG_FILE, dump_config(config))
    aio.atomic_write_json(out_dir / aio.RUN_CARD, card)
    return _learn(
        out_dir,
        experiment,
        seed,
        card,
        None,
        backend,
        progress_bar,
        log,
        stop_at_competence,
        on_evaluation,
    )


def resume(
    run_dir: str | Path,
    *,
    timesteps: int | None = None,
    backend: str = "auto",
    progress_bar: bool = False,
    log: Callable[[str], None] | None = None,
    command: Sequence[str] | None = None,
) -> Path:
    """Continue a run from its last checkpoint (model, optimizer, step count, normalization).

    A finished run whose budget is reached is left as it is (the log says there is nothing to
    do); a larger ``timesteps`` trains it on.

    Args:
        run_dir: A run folder written by :func:`train`.
        timesteps: New total step budget (default: the config's ``n_timesteps``).
        backend: Training VecEnv (see :func:`train`).
        progress_bar: Show SB3's progress bar.
        log: Where progress lines go.
        command: Command line recorded in the run card.

    Returns:
        The run folder.

    Raises:
        FileNotFoundError: If ``run_dir`` has no run card, config or checkpoint.
        ValueError: If its files are unreadable.
    """
    run_dir = Path(run_dir)
    log = log or _stderr
    card_path = run_dir / aio.RUN_CARD
    if not card_path.is_file():
        raise FileNotFoundError(f"--resume {str(run_dir)!r}: no {aio.RUN_CARD} (not a run folder)")
    try:
        card = json.loads(card_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {str(card_path)!r}: {exc}") from None
    config_path = run_dir / CONFIG_FILE
    config = load_config(config_path)
    if timesteps is not None:
        config = config.replace(n_timesteps=timesteps)
    experiment = resolve(config, str(config_path))
    found = checkpoints(run_dir)
    if not found:
        raise FileNotFoundError(f"--resume {str(run_dir)!r}: no checkpoint in {CHECKPOINT_DIR}/")
    steps, ckpt = found[-1]
    evaluations = card.get("evaluations") or [{}]
    evaluated = config.eval.freq <= 0 or evaluations[-1].get("num_timesteps") == steps
    if card.get("status") == "finished" and steps >= config.n_timesteps and evaluated:
        log(
            f"nothing to do: {run_dir} finished its {steps} steps (to train on, give a larger "
            f"budget: --resume {run_dir} --timesteps N with N > {steps})"
        )
        return run_dir
    card.setdefault("resumed", []).append(
        {
            "from_checkpoint": str(ckpt.relative_to(run_dir)),
            "num_timesteps": steps,
            "command_line": list(sys.argv if command is None else command),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
    )
    card["settings"] = experiment.config.to_dict()
    # After a hard kill the card may be ahead of the last checkpoint: forget what is redone.
    card["evaluations"] = [e for e in card.get("evaluations", []) if e["num_timesteps"] <= steps]
    ttc = card.get("time_to_competence")
    if ttc is not None and ttc["num_timesteps"] > steps:
        card["time_to_competence"] = None
    card["num_timesteps"] = steps
    aio.atomic_write_text(config_path, dump_config(experiment.config))
    log(f"resuming {run_dir} from {ckpt.name} ({steps} steps)")
    return _learn(run_dir, experiment, int(card["seed"]), card, ckpt, backend, progress_bar, log)


def _learn(
    run_dir: Path,
    experiment: Experiment,
    seed: int,
    card: dict[str, Any],
    checkpoint: Path | None,
    backend: str,
    progress_bar: bool,
    log: Callable[[str], None],
    stop_at_competence: bool = False,
    on_evaluation: Callable[[dict[str, Any]], None] | None = None,
) -> Path:
    config = experiment.config
    entry = algo_entry(config.algo)
    algo = entry.sb3_class(config)
    _set_threads()
    if checkpoint is None:
        venv, name = make_training_venv(experiment, seed, backend)
        model = algo(
            config.policy,
            venv,
            seed=seed,
            device="cpu",
            verbose=0,
            tensorboard_log=str(run_dir / TB_DIR),
            **experiment.algo_kwargs,
        )
    else:
        steps_done = int(checkpoint.name.split("_")[1])
        # A fresh but recorded seed for the continued part (the arms restart their episodes).
        cont_seed = seed + steps_done
        venv, name = make_training_venv(
            experiment, cont_seed, backend, checkpoint / VECNORMALIZE_FILE
        )
        kw = experiment.algo_kwargs
        model = algo.load(
            checkpoint / MODEL_FILE,
            env=venv,
            device="cpu",
            tensorboard_log=str(run_dir / TB_DIR),
            custom_objects={k: kw[k] for k in ("learning_rate", "clip_range") if k in kw},
        )
        set_random_seed(cont_seed)
        card["resumed"][-1]["seed"] = cont_seed
    if config.shaping.mean_action_rate_weight > 0:
        attach_mean_policy(venv, model.policy)
    card["backend"] = name
    log(f"training {entry.title} on {name} VecEnv x{config.n_envs}, seed {seed} -> {run_dir}")
    run = TrainingRun(run_dir, experiment, seed, card, venv, log, stop_at_competence, on_evaluation)
    callback = TrainCallback(run)
    remaining = config.n_timesteps - model.num_timesteps
    try:
        if remaining > 0:
            with sigterm_as_interrupt():  # SIGTERM saves a checkpoint too
                model.learn(
                    total_timesteps=remaining,
                    callback=callback,
                    reset_num_timesteps=checkpoint is None,
                    tb_log_name=card["run_name"],
                    progress_bar=progress_bar,
                )
    except KeyboardInterrupt:
        ckpt = run.checkpoint(model, model.num_timesteps, keep=True)
        card["status"] = "interrupted"
        run.write_card(model.num_timesteps)
        venv.close()
        raise TrainingInterrupted(run_dir, ckpt) from None
    n = model.num_timesteps
    if config.eval.freq > 0 and (
        not card["evaluations"] or card["evaluations"][-1]["num_timesteps"] != n
    ):
        run.evaluate(model, n)
    run.checkpoint(model, n)
    save_top_level(run_dir, model, venv, run.meta(n))
    card["status"] = "finished"
    run.write_card(n)
    venv.close()
    ttc = card.get("time_to_competence")
    if ttc is not None:
        log(
            f"time to competence: {ttc['wall_time_s']:.0f} s wall ({ttc['num_timesteps']} steps, "
            f"success >= {ttc['success_threshold']:.0%})"
        )
    log(f"done: {n} steps in {run.wall():.0f} s; agent in {run_dir}")
    return run_dir


def _check_seed(seed: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int in [0, 2**31), got {seed!r}")
    if not 0 <= seed < 2**31:
        raise ValueError(f"seed must be an int in [0, 2**31), got {seed}")


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


__all__ = ["TrainingInterrupted", "prepare", "resume", "train"]
