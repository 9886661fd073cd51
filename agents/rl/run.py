"""One training run's bookkeeping: evaluation schedule, best agent, checkpoints, run card.

The SB3 callback (:class:`TrainCallback`) hands every step count to :class:`TrainingRun`, which
evaluates the current policy on fixed seeds with the batched engine
(:func:`agents.eval.engine.evaluate`, the same episodes and success rule as ``evaluate``),
keeps the best agent, writes checkpoints and keeps the run card up to date.
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents import io as aio
from agents.eval.engine import evaluate
from agents.policy.agent_file import AgentFile, agent_file
from agents.policy.network import affine_kernel
from agents.rl.config import dump_config
from agents.rl.experiment import Experiment
from agents.rl.saving import (
    BEST_DIR,
    CHECKPOINT_DIR,
    KEEP_CHECKPOINTS,
    agent_from_model,
    checkpoints,
    save_agent,
)


@dataclass(frozen=True)
class EvalSummary:
    """What a periodic evaluation reports (from the engine's result).

    Attributes:
        success_rate: Fraction of episodes reaching the target on both joints and staying
            there (the ``success`` of :mod:`two_link_env.metrics`; a diverged episode fails).
        mean_return: Mean undiscounted env return (the env's reward, no shaping).
        mean_tail_error: Mean over episodes of the largest ``|e|`` of either joint over the tail
            (rad), the ``tail_error`` metric; success is ``tail_error <= success_tol``.
    """

    success_rate: float
    mean_return: float
    mean_tail_error: float

    @classmethod
    def of(cls, result: Any) -> EvalSummary:
        """Summarize an :class:`agents.eval.results.EvalResult`."""
        tail = np.max(result.metrics["tail_error"], axis=1)
        return cls(
            result.success_rate(),
            float(np.mean(result.returns)),
            float(np.mean(tail)) if np.isfinite(tail).all() else math.inf,
        )


class TrainingRun:
    """State of one training run (evaluation schedule, history, files); used by the callback.

    ``on_evaluation``, if given, is called with every evaluation's history entry (steps, wall
    time, success rate, ...) once it is recorded: a hyperparameter search reports through it.
    """

    def __init__(
        self,
        run_dir: Path,
        experiment: Experiment,
        seed: int,
        card: dict[str, Any],
        venv: Any,
        log: Callable[[str], None],
        stop_at_competence: bool = False,
        on_evaluation: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self.stop_at_competence = stop_at_competence
        self.on_evaluation = on_evaluation
        self.run_dir = run_dir
        self.experiment = experiment
        self.config = config = experiment.config
        self.seed = seed
        self.card = card
        self.venv = venv
        self.log = log
        ec = config.eval
        self.config_text = dump_config(config)
        hist = card.setdefault("evaluations", [])
        self.best_key = max((self._key(h) for h in hist), default=None)
        last = card.get("num_timesteps", 0)
        self.next_eval = next_multiple(last, ec.freq)
        self.next_ckpt = next_multiple(last, config.checkpoint_freq)
        self.wall_before = float(card.get("wall_time_s", 0.0))
        self.eval_time = float(card.get("eval_time_s", 0.0))
        self.t0 = time.perf_counter()

    @staticmethod
    def _key(h: dict[str, Any]) -> tuple[float, float]:
        tail = h.get("mean_tail_error")
        return (h["success_rate"], -(math.inf if tail is None else tail))

    def wall(self) -> float:
        """Wall time of the run so far (s), across resumes."""
        return self.wall_before + (time.perf_counter() - self.t0)

    def meta(self, num_timesteps: int) -> AgentFile:
        """The ``agent.json`` of the policy at ``num_timesteps``."""
        return agent_file(
            env_config=self.experiment.env_config,
            features=self.config.features,
            action_scale=self.config.shaping.action_scale,
            action=self.config.action,
            normalize=self.config.normalize,
            num_timesteps=num_timesteps,
            seed=self.seed,
            algo=self.config.algo,
        )

    def started(self, model: Any) -> None:
        """Mark the run as running in its card (the evaluator's compiled code ready first)."""
        # Compiling (or reading the cache of) the network's product during a periodic
        # evaluation would put Numba's compiler where Ctrl-C lands: it swallows the interrupt.
        affine_kernel()
        self.card["status"] = "running"
        self.write_card(model.num_timesteps)

    def on_step(self, model: Any, n: int) -> bool:
        """Evaluate/checkpoint when due; ``False`` stops training (competence reached)."""
        ec = self.config.eval
        if ec.freq > 0 and n >= self.next_eval:
            self.next_eval = next_multiple(n, ec.freq)
            self.evaluate(model, n)
        if self.config.checkpoint_freq > 0 and n >= self.next_ckpt:
            self.next_ckpt = next_multiple(n, self.config.checkpoint_freq)
            self.checkpoint(model, n)
        if self.stop_at_competence and self.card.get("time_to_competence") is not None:
            self.log(f"competence reached at {n} steps; stopping (stop_at_competence)")
            return False
        return True

    def evaluate(self, model: Any, n: int) -> dict[str, Any]:
        """Evaluate the current policy on the fixed evaluation seeds; keep it if it is the best."""
        ec = self.config.eval
        t = time.perf_counter()
        agent = agent_from_model(model, self.venv, self.meta(n))
        res = EvalSummary.of(
            evaluate(
                agent, self.experiment.eval_scenario, ec.episodes, ec.seed, trajectories="none"
            )
        )
        self.eval_time += time.perf_counter() - t
        wall = self.wall()
        entry = {
            "num_timesteps": int(n),
            "wall_time_s": round(wall, 3),
            "train_time_s": round(wall - self.eval_time, 3),
            "success_rate": res.success_rate,
            "mean_return": res.mean_return,
            "mean_tail_error": res.mean_tail_error,
        }
        self.card["evaluations"].append(entry)
        thr = self.config.eval.success_threshold
        if res.success_rate >= thr and self.card.get("time_to_competence") is None:
            self.card["time_to_competence"] = {
                "success_threshold": thr,
                "num_timesteps": int(n),
                "wall_time_s": entry["wall_time_s"],
                "train_time_s": entry["train_time_s"],
            }
        # A resumed run whose checkpoint already holds its whole budget never calls learn(),
        # so SB3 has set up no logger: the evaluation then goes to the run card only.
        logger = getattr(model, "_logger", None)
        if logger is not None:
            logger.record("eval/success_rate", res.success_rate)
            logger.record("eval/mean_return", res.mean_return)
            logger.record("eval/mean_tail_error", res.mean_tail_error)
            logger.record("charts/wall_time_s", wall)
        if self.best_key is None or self._key(entry) > self.best_key:
            self.best_key = self._key(entry)
            save_agent(self.run_dir / BEST_DIR, model, self.venv, self.meta(n), self.config_text)
            self.card["best"] = entry
        self.log(
            f"[eval] steps={n} success={res.success_rate:.2f} "
            f"tail_error={res.mean_tail_error:.4f} rad return={res.mean_return:.1f} "
            f"wall={wall:.0f}s"
        )
        self.write_card(n)
        if self.on_evaluation is not None:
            self.on_evaluation(entry)
        return entry

    def checkpoint(self, model: Any, n: int, keep: bool = False) -> Path:
        """Save a checkpoint at step ``n`` (``keep``: never deleted); prune the oldest."""
        folder = self.run_dir / CHECKPOINT_DIR / f"step_{n:09d}"
        save_agent(folder, model, self.venv, self.meta(n), self.config_text)
        if keep:
            (folder / "KEEP").write_text("interrupt checkpoint\n", encoding="utf-8")
        periodic = [p for _, p in checkpoints(self.run_dir) if not (p / "KEEP").exists()]
        for old in periodic[:-KEEP_CHECKPOINTS]:
            shutil.rmtree(old, ignore_errors=True)
        self.write_card(n)
        return folder

    def write_card(self, n: int) -> None:
        """Write the run card as of step ``n``."""
        self.card["num_timesteps"] = int(n)
        self.card["wall_time_s"] = round(self.wall(), 3)
        self.card["eval_time_s"] = round(self.eval_time, 3)
        aio.atomic_write_json(self.run_dir / aio.RUN_CARD, self.card)


def next_multiple(n: int, freq: int) -> int:
    """The next multiple of ``freq`` after ``n`` (never, for ``freq <= 0``)."""
    if freq <= 0:
        return sys.maxsize
    return (n // freq + 1) * freq


class TrainCallback(BaseCallback):
    """SB3's callback that drives a :class:`TrainingRun`.

    Periodic evaluation (the best agent kept), checkpoints and run-card updates.
    """

    def __init__(self, run: TrainingRun) -> None:
        super().__init__(verbose=0)
        self.run = run

    def _on_training_start(self) -> None:
        self.run.started(self.model)

    def _on_step(self) -> bool:
        return self.run.on_step(self.model, self.num_timesteps)
