"""Train PPO on ``TwoLinkArm-v0``: the library behind ``two-link-arm train``.

:func:`train` builds the training env from an :class:`~agents.config.ExperimentConfig`
(scenario + env keywords, optional domain randomization), wraps it as
``base VecEnv -> VecMonitor -> TrainingWrapper (features, shaping) -> VecNormalize``, and runs
stable-baselines3's PPO with a callback that evaluates, checkpoints and keeps the run card.

The base VecEnv is the native batched adapter (:mod:`agents.sb3_vec`) when it is available and
SB3's ``DummyVecEnv`` over ``gym.make`` envs otherwise; the run card says which.

Run folder (``--out DIR``)::

    run_card.json        command line, resolved config, seeds, versions, wall time, status,
                         evaluation history, time to competence
    config.yml           the resolved config (scenario folded in): retrains the same run
    model.zip  vecnormalize.pkl  agent.json     the final agent (agents.load(DIR))
    best/                the agent of the best evaluation (same three files + config.yml)
    checkpoints/step_000100000/    periodic checkpoints (same files), the last few kept
    tb/                  TensorBoard logs

Seeding: one seed ``s`` (drawn, printed and saved if not given) seeds PPO (torch, NumPy,
Python ``random``) and the training arms (arm ``i`` reset with ``s + i``); evaluation uses its
own fixed seeds (``eval.seed + i``), the same at every evaluation.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import pickle
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents import io as aio
from agents.config import (
    ENV_ID,
    ExperimentConfig,
    FeatureConfig,
    ShapingConfig,
    config_from_dict,
    dump_config,
    load_config,
    resolve_env_config,
    resolved,
    sb3_kwargs,
)
from agents.ppo import (
    AGENT_FILE,
    CONFIG_FILE,
    MODEL_FILE,
    VECNORMALIZE_FILE,
    PPOAgent,
    agent_meta,
)
from two_link_env.observation import OBS_DIM

CHECKPOINT_DIR: Final = "checkpoints"
BEST_DIR: Final = "best"
TB_DIR: Final = "tb"
KEEP_CHECKPOINTS: Final = 3
"""Number of periodic checkpoints kept (older ones are deleted; the interrupt one is kept)."""

_CKPT_RE: Final = re.compile(r"^step_(\d{9,})$")


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by Ctrl-C after saving a checkpoint; ``run_dir`` can be resumed."""

    def __init__(self, run_dir: Path, checkpoint: Path) -> None:
        super().__init__(f"interrupted; checkpoint saved in {checkpoint}")
        self.run_dir = run_dir
        self.checkpoint = checkpoint


# --------------------------------------------------------------------------- envs


def env_kwargs(env_config: Any) -> dict[str, Any]:
    """Keywords for ``gym.make(ENV_ID, **kwargs)`` that rebuild ``env_config`` exactly."""
    from two_link_env.scenarios import ENV_KEYS

    kwargs = {key: getattr(env_config, attr) for key, attr in ENV_KEYS.items()}
    kwargs["disturbance"] = env_config.disturbances or None
    return kwargs


def make_env(env_config: Any, seed: int, rank: int) -> Callable[[], Any]:
    """A thunk building training arm ``rank`` (CleanRL style), actions seeded ``seed + rank``."""

    def thunk() -> Any:
        import gymnasium as gym

        import two_link_env  # noqa: F401  (registers the env)

        env = gym.make(ENV_ID, **env_kwargs(env_config))
        env.action_space.seed(seed + rank)
        return env

    return thunk


def _native_adapter() -> Any:
    """The native batched SB3 adapter class, or ``None`` if it is not available."""
    try:
        from agents import sb3_vec
    except ImportError:
        return None
    return getattr(sb3_vec, "TwoLinkArmVecEnv", None)


def make_base_venv(env_config: Any, n_envs: int, seed: int, backend: str = "auto") -> Any:
    """The un-normalized training VecEnv of ``n_envs`` arms, seeded ``seed, seed + 1, ...``.

    Args:
        env_config: The training env settings.
        n_envs: Number of arms.
        seed: Seed of arm 0.
        backend: ``"native"`` (the batched adapter), ``"dummy"`` (``DummyVecEnv``) or
            ``"auto"`` (native when available).
    """
    if backend not in ("auto", "native", "dummy"):
        raise ValueError(f"backend must be 'auto', 'native' or 'dummy', got {backend!r}")
    adapter = _native_adapter() if backend != "dummy" else None
    if backend == "native" and adapter is None:
        raise ValueError("backend 'native' requested but agents.sb3_vec is not available")
    if adapter is not None:
        venv = adapter(n_envs, seed=seed, **env_kwargs(env_config))
    else:
        from stable_baselines3.common.vec_env import DummyVecEnv

        venv = DummyVecEnv([make_env(env_config, seed, i) for i in range(n_envs)])
        venv.seed(seed)
    return venv


def backend_name(venv: Any) -> str:
    """``"native"`` or ``"dummy"`` for a venv built by :func:`make_base_venv`."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    return "dummy" if isinstance(venv, DummyVecEnv) else "native"


def _training_wrapper_class() -> type:
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class TrainingWrapper(VecEnvWrapper):
        """Features on the observation, precision bonus on the reward, scaled actions.

        Args:
            venv: The base (monitored) VecEnv.
            features: Extra observation features (also applied to ``terminal_observation``).
            shaping: Reward bonus, action-rate penalty and action scale.
        """

        def __init__(self, venv: Any, features: FeatureConfig, shaping: ShapingConfig) -> None:
            n = OBS_DIM + features.n_extra
            obs_space = spaces.Box(-np.inf, np.inf, (n,), np.float32)
            super().__init__(venv, observation_space=obs_space)
            self.features = features
            self.shaping = shaping
            self.prev_action = np.zeros((self.num_envs, 2))
            self.action = np.zeros((self.num_envs, 2))

        def reset(self) -> Any:
            self.prev_action[:] = 0.0
            return self.features.apply(self.venv.reset())

        def step_async(self, actions: np.ndarray) -> None:
            a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
            self.action = a * self.shaping.action_scale
            self.venv.step_async(self.action)

        def step_wait(self) -> Any:
            obs, rewards, dones, infos = self.venv.step_wait()
            err = np.array(obs[:, 14:16], dtype=np.float64)
            for i in np.flatnonzero(dones):
                term = infos[i].get("terminal_observation")
                if term is not None:
                    err[i] = term[14:16]
                    infos[i]["terminal_observation"] = self.features.apply(term)
            w = self.shaping.precision_weight
            if w > 0:
                norm = np.sqrt(np.sum(err * err, axis=1))
                rewards = rewards + w * np.exp(-norm / self.shaping.precision_scale)
            wr = self.shaping.action_rate_weight
            if wr > 0:
                da = self.action - self.prev_action
                rewards = rewards - wr * np.sum(da * da, axis=1)
            self.prev_action = np.where(np.asarray(dones)[:, None], 0.0, self.action)
            return self.features.apply(obs), rewards.astype(np.float32), dones, infos

    return TrainingWrapper


def make_training_venv(
    config: ExperimentConfig,
    env_config: Any,
    seed: int,
    n_envs: int,
    backend: str = "auto",
    vecnormalize_path: Path | None = None,
) -> tuple[Any, str]:
    """The full training VecEnv (normalized) and the backend name.

    ``vecnormalize_path`` restores saved statistics (resume) instead of starting fresh.
    """
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    base = make_base_venv(env_config, n_envs, seed, backend)
    name = backend_name(base)
    venv = _training_wrapper_class()(VecMonitor(base), config.features, config.shaping)
    if vecnormalize_path is not None:
        venv = VecNormalize.load(str(vecnormalize_path), venv)
        venv.training = True
    else:
        n = config.normalize
        venv = VecNormalize(
            venv,
            norm_obs=n.norm_obs,
            norm_reward=n.norm_reward,
            clip_obs=n.clip_obs,
            clip_reward=n.clip_reward,
            gamma=config.gamma,
            epsilon=n.epsilon,
        )
    return venv, name


# --------------------------------------------------------------------------- evaluation


@dataclasses.dataclass(frozen=True)
class QuickEval:
    """Result of :func:`evaluate_success` (one evaluation during training).

    Attributes:
        success_rate: Fraction of episodes reaching the target (both joints within
            ``success_tol`` over the tail) and not diverging.
        mean_return: Mean undiscounted env return (the env's reward, no shaping).
        mean_tail_error: Mean over episodes of the largest ``|e|`` over the tail (rad).
        successes: Per-episode success flags.
    """

    success_rate: float
    mean_return: float
    mean_tail_error: float
    successes: tuple[bool, ...]


def evaluate_success(
    policy: Any,
    scenario: Any,
    seed: int,
    episodes: int,
    success_tol: float | None = None,
    tail: float | None = None,
) -> QuickEval:
    """Run ``episodes`` deterministic episodes (seeds ``seed + i``) in one batch and score them.

    Uses the criterion of ``agents.evaluation`` (:func:`two_link_env.metrics.success` on the
    pre-step error ``q - qd`` of each joint; a diverged episode fails) on the native vector env,
    whose arm ``i`` reset with ``seed`` is the single env reset with ``seed + i``, so evaluation
    stays cheap next to training.

    Args:
        policy: Object with ``predict(obs_batch, deterministic=True)`` whose actions refer to
            ``policy.max_torque`` (or to the scenario's limit when it has none).
        scenario: A :class:`~two_link_env.scenarios.Scenario`.
        seed: Reset seed of episode 0.
        episodes: Number of episodes, >= 1.
        success_tol: Tolerance (rad); default :data:`~two_link_env.metrics.DEFAULT_SUCCESS_TOL`.
        tail: Fraction of the episode scored; default :data:`~two_link_env.metrics.DEFAULT_TAIL`.
    """
    from two_link_env import metrics
    from two_link_env.actions import action_to_torque, torque_to_action
    from two_link_env.vector import TwoLinkArmVectorEnv

    tol = metrics.DEFAULT_SUCCESS_TOL if success_tol is None else success_tol
    tail = metrics.DEFAULT_TAIL if tail is None else tail
    steps = scenario.steps()
    venv = TwoLinkArmVectorEnv(
        episodes, max_episode_steps=None, autoreset_mode="Disabled", **scenario.env_kwargs()
    )
    env_limit = np.asarray(scenario.config.max_torque, dtype=float)
    own = getattr(policy, "max_torque", None)
    own = env_limit if own is None else np.asarray(own, dtype=float)
    rescale = not np.array_equal(own, env_limit)
    err = np.zeros((steps, episodes, 2))
    returns = np.zeros(episodes)
    alive = np.ones(episodes, dtype=bool)
    obs, info = venv.reset(seed=int(seed))
    for k in range(steps):
        err[k] = np.where(alive[:, None], info["q"] - info["qd"], np.inf)
        action, _ = policy.predict(obs, deterministic=True)
        if rescale:
            action = torque_to_action(action_to_torque(action, own), env_limit)
        obs, reward, terminated, _, info = venv.step(np.asarray(action, dtype=np.float32))
        returns += np.where(alive, reward, 0.0)
        alive &= ~np.asarray(terminated, dtype=bool)
    venv.close()
    times = np.arange(steps) * scenario.config.dt
    start = min(int(np.ceil((1.0 - tail) * steps)), steps - 1)
    ok = tuple(
        bool(all(metrics.success(times, err[:, i, j], tol, tail) for j in range(2)))
        for i in range(episodes)
    )
    tail_err = np.max(np.abs(err[start:]), axis=(0, 2))
    mean_tail = float(np.mean(tail_err)) if np.isfinite(tail_err).all() else math.inf
    return QuickEval(float(np.mean(ok)), float(np.mean(returns)), mean_tail, ok)


# --------------------------------------------------------------------------- saving


def _obs_stats(venv: Any) -> tuple[np.ndarray | None, np.ndarray | None]:
    if not venv.norm_obs:
        return None, None
    return venv.obs_rms.mean.copy(), venv.obs_rms.var.copy()


def agent_from_model(model: Any, venv: Any, meta: dict[str, Any]) -> PPOAgent:
    """The in-memory agent for ``model`` with the current (frozen) normalization of ``venv``."""
    mean, var = _obs_stats(venv)
    return PPOAgent(model, meta, mean, var)


def _model_bytes(model: Any) -> bytes:
    buf = io.BytesIO()
    model.save(buf)
    return buf.getvalue()


def _vecnormalize_bytes(venv: Any) -> bytes:
    return pickle.dumps(venv)


def save_agent(folder: Path, model: Any, venv: Any, meta: dict[str, Any], config_text: str) -> Path:
    """Write an agent folder atomically: built beside ``folder`` and renamed into place."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.partial-", dir=folder.parent))
    aio.make_public(staging)
    try:
        (staging / MODEL_FILE).write_bytes(_model_bytes(model))
        (staging / VECNORMALIZE_FILE).write_bytes(_vecnormalize_bytes(venv))
        (staging / AGENT_FILE).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
        (staging / CONFIG_FILE).write_text(config_text, encoding="utf-8")
        old = None
        if folder.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old-", dir=folder.parent))
            os.replace(folder, old / "x")
        os.replace(staging, folder)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return folder


def _save_top_level(run_dir: Path, model: Any, venv: Any, meta: dict[str, Any]) -> None:
    aio.atomic_write_bytes(run_dir / MODEL_FILE, _model_bytes(model))
    aio.atomic_write_bytes(run_dir / VECNORMALIZE_FILE, _vecnormalize_bytes(venv))
    aio.atomic_write_json(run_dir / AGENT_FILE, meta)


def checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    """``(num_timesteps, folder)`` of every complete checkpoint of a run, oldest first."""
    root = Path(run_dir) / CHECKPOINT_DIR
    found = []
    if root.is_dir():
        for p in root.iterdir():
            m = _CKPT_RE.match(p.name)
            if m and (p / MODEL_FILE).is_file() and (p / VECNORMALIZE_FILE).is_file():
                found.append((int(m.group(1)), p))
    return sorted(found)


# --------------------------------------------------------------------------- the callback


def _callback_class() -> type:
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainCallback(BaseCallback):
        """Periodic evaluation (best agent kept), checkpoints and run-card updates."""

        def __init__(self, run: _Run) -> None:
            super().__init__(verbose=0)
            self.run = run

        def _on_training_start(self) -> None:
            self.run.started(self.model)

        def _on_step(self) -> bool:
            return self.run.on_step(self.model, self.num_timesteps)

    return TrainCallback


class _Run:
    """State of one training run (evaluation schedule, history, files); used by the callback."""

    def __init__(
        self,
        run_dir: Path,
        config: ExperimentConfig,
        env_config: Any,
        seed: int,
        card: dict[str, Any],
        venv: Any,
        log: Callable[[str], None],
        stop_at_competence: bool = False,
    ) -> None:
        from two_link_env.scenarios import get_scenario

        self.stop_at_competence = stop_at_competence
        self.run_dir = run_dir
        self.config = config
        self.env_config = env_config
        self.seed = seed
        self.card = card
        self.venv = venv
        self.log = log
        ec = config.eval
        self.eval_scenario = get_scenario(ec.scenario)
        self.config_text = dump_config(config)
        hist = card.setdefault("evaluations", [])
        self.best_key = max((self._key(h) for h in hist), default=None)
        last = card.get("num_timesteps", 0)
        self.next_eval = _next_multiple(last, ec.freq)
        self.next_ckpt = _next_multiple(last, config.checkpoint_freq)
        self.wall_before = float(card.get("wall_time_s", 0.0))
        self.eval_time = float(card.get("eval_time_s", 0.0))
        self.t0 = time.perf_counter()

    @staticmethod
    def _key(h: dict[str, Any]) -> tuple[float, float]:
        tail = h.get("mean_tail_error")
        return (h["success_rate"], -(math.inf if tail is None else tail))

    def wall(self) -> float:
        return self.wall_before + (time.perf_counter() - self.t0)

    def meta(self, num_timesteps: int) -> dict[str, Any]:
        return agent_meta(
            env_config=self.env_config,
            features=self.config.features,
            action_scale=self.config.shaping.action_scale,
            normalize=self.config.normalize,
            num_timesteps=num_timesteps,
            seed=self.seed,
        )

    def started(self, model: Any) -> None:
        self.card["status"] = "running"
        self.write_card(model.num_timesteps)

    def on_step(self, model: Any, n: int) -> bool:
        """Evaluate/checkpoint when due; ``False`` stops training (competence reached)."""
        ec = self.config.eval
        if ec.freq > 0 and n >= self.next_eval:
            self.next_eval = _next_multiple(n, ec.freq)
            self.evaluate(model, n)
        if self.config.checkpoint_freq > 0 and n >= self.next_ckpt:
            self.next_ckpt = _next_multiple(n, self.config.checkpoint_freq)
            self.checkpoint(model, n)
        if self.stop_at_competence and self.card.get("time_to_competence") is not None:
            self.log(f"competence reached at {n} steps; stopping (stop_at_competence)")
            return False
        return True

    def evaluate(self, model: Any, n: int) -> dict[str, Any]:
        ec = self.config.eval
        t = time.perf_counter()
        agent = agent_from_model(model, self.venv, self.meta(n))
        res = evaluate_success(agent, self.eval_scenario, ec.seed, ec.episodes)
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
        logger = model.logger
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
        return entry

    def checkpoint(self, model: Any, n: int, keep: bool = False) -> Path:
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
        self.card["num_timesteps"] = int(n)
        self.card["wall_time_s"] = round(self.wall(), 3)
        self.card["eval_time_s"] = round(self.eval_time, 3)
        aio.atomic_write_json(self.run_dir / aio.RUN_CARD, self.card)


def _next_multiple(n: int, freq: int) -> int:
    if freq <= 0:
        return sys.maxsize
    return (n // freq + 1) * freq


# --------------------------------------------------------------------------- train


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
    return int(np.random.SeedSequence().entropy % (2**31))


def _set_threads() -> None:
    import torch

    torch.set_num_threads(int(os.environ.get("TWO_LINK_ARM_TORCH_THREADS", "1")))


def train(
    config: ExperimentConfig | str | Path | None,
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
) -> Path:
    """Train PPO from ``config`` into the new run folder ``out_dir``.

    Args:
        config: An :class:`ExperimentConfig`, a YAML path, or ``None`` for the tuned default.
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

    Returns:
        The run folder.

    Raises:
        agents.io.OutputExistsError: If ``out_dir`` exists, is not empty and ``force`` is false.
        agents.config.ConfigError: For an invalid config.
        TrainingInterrupted: After Ctrl-C; a checkpoint was saved and the run can be resumed.
    """
    if config is None:
        from agents.config import default_config

        config = default_config()
    elif not isinstance(config, ExperimentConfig):
        config = load_config(config)
    changes: dict[str, Any] = {}
    if timesteps is not None:
        changes["n_timesteps"] = timesteps
    if n_envs is not None:
        changes["n_envs"] = n_envs
    if scenario is not None:
        changes["scenario"] = scenario
    if changes:
        config = config.replace(**changes)
    config = resolved(config)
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
            out_dir, config, seed, command, backend, progress_bar, log, stop_at_competence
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


def _start(
    out_dir: Path,
    config: ExperimentConfig,
    seed: int,
    command: Sequence[str] | None,
    backend: str,
    progress_bar: bool,
    log: Callable[[str], None],
    stop_at_competence: bool,
) -> Path:
    """Write the run card and config of a new run in ``out_dir`` and train it."""
    card = aio.run_card(
        "train",
        settings=config.to_dict(),
        seed=seed,
        algo="ppo",
        env_id=ENV_ID,
        run_name=f"{ENV_ID}__ppo__{seed}__{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}",
        command_line=list(sys.argv if command is None else command),
        status="starting",
        evaluations=[],
        time_to_competence=None,
        resumed=[],
    )
    aio.atomic_write_text(out_dir / CONFIG_FILE, dump_config(config))
    aio.atomic_write_json(out_dir / aio.RUN_CARD, card)
    return _learn(out_dir, config, seed, card, None, backend, progress_bar, log, stop_at_competence)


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
    config = load_config(run_dir / CONFIG_FILE)
    if timesteps is not None:
        config = config.replace(n_timesteps=timesteps)
    found = checkpoints(run_dir)
    if not found:
        raise FileNotFoundError(f"--resume {str(run_dir)!r}: no checkpoint in {CHECKPOINT_DIR}/")
    steps, ckpt = found[-1]
    card.setdefault("resumed", []).append(
        {
            "from_checkpoint": str(ckpt.relative_to(run_dir)),
            "num_timesteps": steps,
            "command_line": list(sys.argv if command is None else command),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
    )
    card["settings"] = config.to_dict()
    # After a hard kill the card may be ahead of the last checkpoint: forget what is redone.
    card["evaluations"] = [e for e in card.get("evaluations", []) if e["num_timesteps"] <= steps]
    ttc = card.get("time_to_competence")
    if ttc is not None and ttc["num_timesteps"] > steps:
        card["time_to_competence"] = None
    card["num_timesteps"] = steps
    aio.atomic_write_text(run_dir / CONFIG_FILE, dump_config(config))
    log(f"resuming {run_dir} from {ckpt.name} ({steps} steps)")
    return _learn(run_dir, config, int(card["seed"]), card, ckpt, backend, progress_bar, log)


def _learn(
    run_dir: Path,
    config: ExperimentConfig,
    seed: int,
    card: dict[str, Any],
    checkpoint: Path | None,
    backend: str,
    progress_bar: bool,
    log: Callable[[str], None],
    stop_at_competence: bool = False,
) -> Path:
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    _set_threads()
    env_config = resolve_env_config(config)
    if checkpoint is None:
        venv, name = make_training_venv(config, env_config, seed, config.n_envs, backend)
        model = PPO(
            config.policy,
            venv,
            seed=seed,
            device="cpu",
            verbose=0,
            tensorboard_log=str(run_dir / TB_DIR),
            **sb3_kwargs(config),
        )
    else:
        steps_done = int(checkpoint.name.split("_")[1])
        # A fresh but recorded seed for the continued part (the arms restart their episodes).
        cont_seed = seed + steps_done
        venv, name = make_training_venv(
            config, env_config, cont_seed, config.n_envs, backend, checkpoint / VECNORMALIZE_FILE
        )
        kw = sb3_kwargs(config)
        model = PPO.load(
            checkpoint / MODEL_FILE,
            env=venv,
            device="cpu",
            tensorboard_log=str(run_dir / TB_DIR),
            custom_objects={k: kw[k] for k in ("learning_rate", "clip_range") if k in kw},
        )
        set_random_seed(cont_seed)
        card["resumed"][-1]["seed"] = cont_seed
    card["backend"] = name
    log(f"training PPO on {name} VecEnv x{config.n_envs}, seed {seed} -> {run_dir}")
    run = _Run(run_dir, config, env_config, seed, card, venv, log, stop_at_competence)
    callback = _callback_class()(run)
    remaining = config.n_timesteps - model.num_timesteps
    try:
        if remaining > 0:
            with _sigterm_as_interrupt():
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
    _save_top_level(run_dir, model, venv, run.meta(n))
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


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Treat SIGTERM like Ctrl-C while training (a checkpoint is saved either way)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _check_seed(seed: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int in [0, 2**31), got {seed!r}")
    if not 0 <= seed < 2**31:
        raise ValueError(f"seed must be an int in [0, 2**31), got {seed}")


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


__all__ = [
    "TrainingInterrupted",
    "checkpoints",
    "config_from_dict",
    "evaluate_success",
    "make_base_venv",
    "make_env",
    "make_training_venv",
    "resume",
    "save_agent",
    "train",
]
