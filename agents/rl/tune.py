"""Hyperparameter search with Ray Tune: ``two-link-arm tune --space SPACE.yaml --out DIR``.

The search space file (:mod:`agents.rl.search_space`; examples:
``agents/configs/search_spaces/ppo.yaml`` and ``sac.yaml``) names the settings searched and
their distributions, and optionally the algorithm (its default config is then the base); every
other setting is the base config's. Optuna's
TPE sampler (through Ray Tune's ``OptunaSearch``) proposes the trials, each trains the base
config's algorithm
(:func:`agents.rl.training.train`, one CPU) for the per-trial budget and reports every periodic
evaluation's success rate through the training run's evaluation hook; ASHA stops the weak
trials early on it. A trial that fails (an invalid sampled config, a crash) is recorded with its
error and the search goes on.

Output (built in a staging folder and moved into place at the end)::

    DIR/best_config.yml   the base config with the best trial's settings: train --config takes it
    DIR/trials.csv        one row per trial: status, settings, success, steps, error
    DIR/trials.md         the same table in Markdown, best first
    DIR/trials/           Ray Tune's own files (each trial's run folder, results)
    DIR/run_card.json

Only ``two-link-arm tune`` imports this module (after checking that Ray is installed); it
imports Ray.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from ray import tune
from ray.tune.schedulers import ASHAScheduler
from ray.tune.search.optuna import OptunaSearch

from agents import io as aio
from agents.eval.distributed import ray_session
from agents.eval.tables import markdown_table
from agents.policy.threads import one_thread
from agents.rl import training
from agents.rl.config import (
    ConfigError,
    ExperimentConfig,
    config_from_dict,
    default_config,
    dump_config,
    load_config,
)
from agents.rl.experiment import resolve
from agents.rl.search_space import SearchSpace, apply_settings, check_space_keys, load_space

METRIC: Final = "success_rate"
"""What the search maximizes: the periodic evaluation's success rate."""

BEST_CONFIG: Final = "best_config.yml"
TRIALS_CSV: Final = "trials.csv"
TRIALS_MD: Final = "trials.md"
TRIALS_DIR: Final = "trials"


# --------------------------------------------------------------------------- one trial


def run_trial(
    sampled: dict[str, Any],
    *,
    base: dict[str, Any],
    space: SearchSpace,
    timesteps: int | None,
    n_envs: int | None,
    seed: int,
) -> None:
    """One trial in a Ray Tune worker: train and report every evaluation to Tune."""
    one_thread()
    config = apply_settings(config_from_dict(base, "<base>"), space.decode(sampled))
    experiment = training.prepare(config, timesteps=timesteps, n_envs=n_envs)
    if experiment.config.eval.freq <= 0:
        raise ConfigError("eval.freq is 0: a trial needs periodic evaluations to report")

    def report(entry: dict[str, Any]) -> None:
        tune.report(
            {
                METRIC: entry["success_rate"],
                "num_timesteps": entry["num_timesteps"],
                "mean_tail_error": entry["mean_tail_error"],
                "mean_return": entry["mean_return"],
            }
        )

    run_dir = Path(tune.get_context().get_trial_dir()) / "run"
    training.train(experiment, run_dir, seed=seed, on_evaluation=report, log=lambda _m: None)


# --------------------------------------------------------------------------- the search


@dataclass(frozen=True)
class TrialRow:
    """One trial of the table."""

    trial: str
    status: str
    settings: dict[str, Any]
    best_success: float | None
    best_at: int | None
    last_success: float | None
    num_timesteps: int | None
    mean_tail_error: float | None
    error: str


def _first_line(error: Any) -> str:
    """One line for a trial's error: the original exception's type and first line."""
    cause = getattr(error, "cause", None)
    if isinstance(cause, BaseException):
        error = cause
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return f"{type(error).__name__}: {lines[0] if lines else ''}"


def _rows(grid: Any, space: SearchSpace, budget: int) -> list[TrialRow]:
    rows = []
    for result in grid:
        frame = result.metrics_dataframe
        config = result.config or {}
        trial = str((result.metrics or {}).get("trial_id") or Path(str(result.path)).name)
        settings = space.decode(config) if config else {}
        if frame is not None and len(frame) and METRIC in frame:
            order = sorted(
                range(len(frame)),
                key=lambda i: (frame[METRIC].iloc[i], -frame["mean_tail_error"].iloc[i]),
            )
            best = order[-1]
            best_success = float(frame[METRIC].iloc[best])
            best_at = int(frame["num_timesteps"].iloc[best])
            last_success = float(frame[METRIC].iloc[-1])
            steps = int(frame["num_timesteps"].iloc[-1])
            tail = float(frame["mean_tail_error"].iloc[best])
        else:
            best_success = last_success = tail = None  # type: ignore[assignment]  # no evaluation: blank cells
            best_at = steps = None  # type: ignore[assignment]
        if result.error is not None:
            status = "error"
        elif steps is not None and steps < budget:
            status = "stopped early"
        else:
            status = "finished"
        error = "" if result.error is None else _first_line(result.error)
        rows.append(
            TrialRow(
                trial, status, settings, best_success, best_at, last_success, steps, tail, error
            )
        )
    return sorted(rows, key=_rank, reverse=True)


def _rank(row: TrialRow) -> tuple[float, float]:
    if row.best_success is None:
        return (-1.0, -math.inf)
    tail = row.mean_tail_error if row.mean_tail_error is not None else math.inf
    return (row.best_success, -tail)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


def trial_table(rows: Sequence[TrialRow], space: SearchSpace) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the trial table (best first)."""
    keys = [d.key for d in space.dimensions]
    header = ["trial", "status", *keys, "best success", "at step", "last success", "steps",
              "tail error (rad)", "error"]  # fmt: skip
    body = [
        [
            r.trial,
            r.status,
            *(_cell(r.settings.get(k)) for k in keys),
            _cell(r.best_success),
            _cell(r.best_at),
            _cell(r.last_success),
            _cell(r.num_timesteps),
            _cell(r.mean_tail_error),
            r.error,
        ]
        for r in rows
    ]
    return header, body


def tune_hyperparameters(
    space_path: str | Path,
    out: str | Path,
    *,
    config: str | Path | ExperimentConfig | None = None,
    trials: int = 20,
    timesteps: int | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    address: str | None = None,
    force: bool = False,
    verbose: int = 1,
    log: Callable[[str], None] | None = None,
    command: Sequence[str] | None = None,
) -> tuple[Path, list[TrialRow]]:
    """Search hyperparameters; write ``best_config.yml`` and the trial table into ``out``.

    Args:
        space_path: The search space file.
        out: Output folder (new or empty, or an earlier tune output with ``force``).
        config: Base config (default: the shipped default config of the space's ``algo``,
            PPO's tuned one for a space without ``algo``); it must train the space's ``algo``.
        trials: Number of trials.
        timesteps: Training steps per trial (default: the base config's ``n_timesteps``).
        n_envs: Training arms per trial (default: the base config's).
        seed: Training seed of every trial (the trials differ only in their settings) and of
            the TPE sampler.
        address: The Ray cluster (see :func:`agents.eval.backends.open_backend`).
        force: Replace an earlier output in ``out``.
        verbose: Ray Tune's verbosity (0 silent).
        log: Where progress lines go (default: stderr).
        command: Command line for the run card.

    Returns:
        The output folder and the trials, best first.

    Raises:
        SearchSpaceError: For an invalid space file, or one searching a keyword the base
            config's algorithm does not take.
        agents.rl.config.ConfigError: For an invalid base config, or one of another algorithm
            than the space's.
        RuntimeError: If every trial failed (their errors are in the message).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be an int >= 1, got {trials!r}")
    log = log or (lambda m: print(m, file=sys.stderr, flush=True))
    space = load_space(space_path)
    if config is None:
        base = default_config(space.algo or "ppo")
    elif isinstance(config, ExperimentConfig):
        base = config
    else:
        base = load_config(config)
    if space.algo is not None and base.algo != space.algo:
        raise ConfigError(
            f"{config}: the base config trains algo {base.algo!r}, the search space "
            f"{str(space_path)!r} searches {space.algo!r}"
        )
    check_space_keys(space, base.algo, str(space_path))
    resolve(base, str(config or "<default config>"))  # a bad base fails here, not in every trial
    budget = timesteps if timesteps is not None else base.n_timesteps
    base_data = base.to_dict()
    os.environ.setdefault("TUNE_DISABLE_SIGINT_HANDLER", "1")  # Ctrl-C ends the command
    started = _now()
    with aio.OutputDir(out, force) as folder, ray_session(address):
        trainable = tune.with_resources(
            tune.with_parameters(
                run_trial,
                base=base_data,
                space=space,
                timesteps=timesteps,
                n_envs=n_envs,
                seed=seed,
            ),
            {"cpu": 1},
        )
        searcher = OptunaSearch(
            metric=METRIC, mode="max", seed=seed, points_to_evaluate=space.initial_points() or None
        )
        scheduler = ASHAScheduler(
            time_attr="num_timesteps",
            max_t=budget,
            grace_period=max(1, base.eval.freq),
            reduction_factor=2,
        )
        tuner = tune.Tuner(
            trainable,
            param_space=space.param_space(),
            tune_config=tune.TuneConfig(
                metric=METRIC,
                mode="max",
                search_alg=searcher,
                scheduler=scheduler,
                num_samples=trials,
            ),
            run_config=tune.RunConfig(
                name=TRIALS_DIR,
                storage_path=str(folder.staging.resolve()),
                verbose=verbose,
                failure_config=tune.FailureConfig(max_failures=0, fail_fast=False),
            ),
        )
        grid = tuner.fit()
        rows = _rows(grid, space, budget)
        header, body = trial_table(rows, space)
        _write_tables(folder, header, body)
        ok = [r for r in rows if r.best_success is not None]
        if not ok:
            errors = "; ".join(f"{r.trial}: {r.error}" for r in rows)
            raise RuntimeError(f"every trial failed ({errors})")
        best = ok[0]
        best_config = apply_settings(base, best.settings)
        aio.atomic_write_text(
            folder / BEST_CONFIG,
            f"# Best of {len(rows)} trials of `two-link-arm tune` ({budget} steps each): "
            f"trial {best.trial}, evaluation success {best.best_success:.3g} at step "
            f"{best.best_at}.\n# n_timesteps is the base config's; train with "
            "`two-link-arm train --config best_config.yml`.\n" + dump_config(best_config),
        )
        card = aio.run_card(
            "tune",
            settings={
                "space": str(space_path),
                "config": None if config is None else str(config),
                "trials": trials,
                "timesteps_per_trial": budget,
                "n_envs": n_envs,
                "seed": seed,
                "address": address,
                "searcher": "optuna tpe",
                "scheduler": "asha",
                "metric": METRIC,
            },
            command_line=list(sys.argv if command is None else command),
            wall_time_s=round(_now() - started, 3),
            best=best.trial,
            failed=[r.trial for r in rows if r.status == "error"],
        )
        aio.atomic_write_json(folder / aio.RUN_CARD, card)
    failed = sum(r.status == "error" for r in rows)
    log(
        f"{len(rows)} trials ({failed} failed); best: trial {best.trial}, success "
        f"{best.best_success:.3g}; wrote {Path(out) / BEST_CONFIG}"
    )
    return Path(out), rows


def _write_tables(folder: aio.OutputDir, header: list[str], body: list[list[str]]) -> None:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(body)
    aio.atomic_write_text(folder / TRIALS_CSV, buf.getvalue())
    aio.atomic_write_text(
        folder / TRIALS_MD,
        "# Trials (best first)\n\n" + markdown_table(header, body) + "\n"
        "- best success: the highest periodic evaluation success of the trial (ties: the lower "
        "tail error); stopped early: ASHA ended the trial before its budget.\n",
    )


def _now() -> float:
    return time.perf_counter()


tune_ppo = tune_hyperparameters
"""The name :func:`tune_hyperparameters` had when PPO was the only algorithm."""

__all__ = ["BEST_CONFIG", "TrialRow", "trial_table", "tune_hyperparameters", "tune_ppo"]
