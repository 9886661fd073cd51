"""The training VecEnv: native batched arms (or ``DummyVecEnv``), monitor, features, shaping.

``base VecEnv -> VecMonitor -> TrainingWrapper (features, shaping) -> VecNormalize``. The base
VecEnv is the native batched adapter (:mod:`agents.rl.sb3_vec`) unless ``DummyVecEnv`` over
``gym.make`` envs is asked for; the run card says which.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents.rl.config import ENV_ID, ExperimentConfig, FeatureConfig, ShapingConfig
from two_link_env.observation import ERROR, OBS_DIM

VEC_ENVS: Final = ("auto", "native", "dummy")
"""Choices of the training VecEnv (``train --vec-env``)."""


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
        from agents.rl import sb3_vec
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
        raise ValueError("backend 'native' requested but agents.rl.sb3_vec is not available")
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
            err = np.array(obs[:, ERROR], dtype=np.float64)
            for i in np.flatnonzero(dones):
                term = infos[i].get("terminal_observation")
                if term is not None:
                    err[i] = term[ERROR]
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
