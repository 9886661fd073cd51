"""The training VecEnv: native batched arms (or ``DummyVecEnv``), monitor, features, shaping.

``base VecEnv -> VecMonitor -> TrainingWrapper (features, action parameterization, shaping) ->
VecNormalize``. The base
VecEnv is the native batched adapter (:mod:`agents.rl.sb3_vec`) unless ``DummyVecEnv`` over
``gym.make`` envs is asked for; the run card says which. A task mixture (``env_mixture``) is
one base VecEnv per group, concatenated by :class:`ConcatVecEnv` into one VecEnv whose arm ``i``
is seeded ``seed + i`` as without a mixture.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    VecEnv,
    VecEnvWrapper,
    VecMonitor,
    VecNormalize,
)

import two_link_env  # noqa: F401  (registers the env)
from agents.policy.actions import ActionConfig, ActionMap
from agents.rl.caps import policy_mean
from agents.rl.config import ENV_ID, VEC_ENVS, FeatureConfig, ShapingConfig
from agents.rl.experiment import EnvGroup, Experiment
from agents.rl.sb3_vec import TwoLinkArmVecEnv
from two_link_env.observation import ERROR, OBS_DIM
from two_link_env.simulation import ENV_KEYS


def env_kwargs(env_config: Any) -> dict[str, Any]:
    """Keywords for ``gym.make(ENV_ID, **kwargs)`` that rebuild ``env_config`` exactly."""
    kwargs = {key: getattr(env_config, attr) for key, attr in ENV_KEYS.items()}
    kwargs["disturbance"] = env_config.disturbances or None
    return kwargs


def make_env(env_config: Any, seed: int, rank: int) -> Callable[[], Any]:
    """A thunk building training arm ``rank`` (CleanRL style), actions seeded ``seed + rank``."""

    def thunk() -> Any:
        env = gym.make(ENV_ID, **env_kwargs(env_config))
        env.action_space.seed(seed + rank)
        return env

    return thunk


def make_base_venv(env_config: Any, n_envs: int, seed: int, backend: str = "auto") -> Any:
    """The un-normalized training VecEnv of ``n_envs`` arms, seeded ``seed, seed + 1, ...``.

    Args:
        env_config: The training env settings.
        n_envs: Number of arms.
        seed: Seed of arm 0.
        backend: ``"native"`` (the batched adapter, :mod:`agents.rl.sb3_vec`), ``"dummy"``
            (``DummyVecEnv``) or ``"auto"`` (native).
    """
    if backend not in VEC_ENVS:
        raise ValueError(f"backend must be 'auto', 'native' or 'dummy', got {backend!r}")
    if backend != "dummy":
        venv: Any = TwoLinkArmVecEnv(n_envs, seed=seed, **env_kwargs(env_config))
    else:
        venv = DummyVecEnv([make_env(env_config, seed, i) for i in range(n_envs)])
        venv.seed(seed)
    return venv


def backend_name(venv: Any) -> str:
    """``"native"`` or ``"dummy"`` for a venv built by :func:`make_base_venv` (or a mixture)."""
    parts = getattr(venv, "venvs", [venv])
    return "dummy" if isinstance(parts[0], DummyVecEnv) else "native"


class ConcatVecEnv(VecEnv):
    """Several VecEnvs with equal spaces stepped as one: arms of ``venvs[0]`` come first.

    Each part keeps its own settings (a task mixture). ``seed(s)`` seeds arm ``i`` of the
    whole with ``s + i`` (part ``k`` gets ``s + offset_k``); ``set_options``, attribute
    access and ``env_method`` are routed to the parts by index.

    Args:
        venvs: The parts, each an SB3 ``VecEnv`` with the same observation and action
            spaces.

    Raises:
        ValueError: If ``venvs`` is empty or the spaces differ.
    """

    def __init__(self, venvs: list[Any]) -> None:
        if not venvs:
            raise ValueError("ConcatVecEnv needs at least one VecEnv")
        first = venvs[0]
        for v in venvs[1:]:
            if v.observation_space != first.observation_space:
                raise ValueError("ConcatVecEnv: the parts' observation spaces differ")
            if v.action_space != first.action_space:
                raise ValueError("ConcatVecEnv: the parts' action spaces differ")
        self.venvs = list(venvs)
        sizes = [v.num_envs for v in venvs]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        super().__init__(int(sum(sizes)), first.observation_space, first.action_space)
        self.reset_infos = [{} for _ in range(self.num_envs)]

    def _slices(self) -> list[slice]:
        return [slice(a, b) for a, b in zip(self.offsets[:-1], self.offsets[1:], strict=True)]

    def _split(self, indices: Any) -> list[list[int]]:
        """Global indices -> local indices per part (parts without any get [])."""
        out: list[list[int]] = [[] for _ in self.venvs]
        for i in self._get_indices(indices):
            k = int(np.searchsorted(self.offsets, i, side="right") - 1)
            out[k].append(int(i - self.offsets[k]))
        return out

    def seed(self, seed: int | None = None) -> Any:
        """Seed arm ``i`` with ``seed + i`` (for the next reset)."""
        seeds: list[Any] = []
        for v, off in zip(self.venvs, self.offsets[:-1], strict=False):
            seeds += list(v.seed(None if seed is None else int(seed + off)) or [])
        return seeds

    def set_options(self, options: Any = None) -> None:
        """One mapping for every arm, or a list with one per arm."""
        if isinstance(options, list):
            for v, sl in zip(self.venvs, self._slices(), strict=True):
                v.set_options(options[sl])
        else:
            for v in self.venvs:
                v.set_options(options)

    def reset(self) -> Any:
        """Reset every part; the observations concatenated in arm order."""
        obs = np.concatenate([v.reset() for v in self.venvs])
        self.reset_infos = [info for v in self.venvs for info in v.reset_infos]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Send each part its rows of ``actions``."""
        for v, sl in zip(self.venvs, self._slices(), strict=True):
            v.step_async(actions[sl])

    def step_wait(self) -> Any:
        """Step every part; obs, rewards, dones and infos concatenated in arm order."""
        results = [v.step_wait() for v in self.venvs]
        obs = np.concatenate([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        self.reset_infos = [info for v in self.venvs for info in v.reset_infos]
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close every part."""
        for v in self.venvs:
            v.close()

    def get_images(self) -> Any:
        """Frames of every part, in order."""
        return [img for v in self.venvs for img in v.get_images()]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """One value per index, read from the part that holds the arm."""
        out: list[Any] = []
        for v, local in zip(self.venvs, self._split(indices), strict=True):
            if local:
                out += v.get_attr(attr_name, local)
        return out

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set the attribute on the parts that hold the indices."""
        for v, local in zip(self.venvs, self._split(indices), strict=True):
            if local:
                v.set_attr(attr_name, value, local)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call the method on the parts that hold the indices; one result per index."""
        out: list[Any] = []
        for v, local in zip(self.venvs, self._split(indices), strict=True):
            if local:
                out += v.env_method(method_name, *method_args, indices=local, **method_kwargs)
        return out

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """Per index, whether that arm's env is wrapped by ``wrapper_class``."""
        out: list[bool] = []
        for v, local in zip(self.venvs, self._split(indices), strict=True):
            if local:
                out += v.env_is_wrapped(wrapper_class, local)
        return out


def make_mixture_venv(groups: Sequence[EnvGroup], seed: int, backend: str = "auto") -> Any:
    """One VecEnv over the training groups; arm ``i`` of the whole gets ``seed + i``.

    A single group is its base VecEnv itself (no wrapper), exactly as without a mixture.
    """
    parts = []
    offset = 0
    for group in groups:
        parts.append(make_base_venv(group.env, group.n_envs, seed + offset, backend))
        offset += group.n_envs
    return parts[0] if len(parts) == 1 else ConcatVecEnv(parts)


MeanPolicy = Callable[[NDArray[np.float32]], NDArray[np.float32]]
"""The policy's deterministic (mean) output for its un-normalized inputs ``(n, d)``."""


class TrainingWrapper(VecEnvWrapper):
    """Features on the observation, the action parameterization, shaping on the reward.

    The policy's output becomes the env's command through ``actions``
    (:class:`~agents.policy.actions.ActionMap`, the map a trained agent applies too); with a
    ``lowpass`` or ``rate`` action the observation gains the last command (zero after a reset).

    Args:
        venv: The base (monitored) VecEnv.
        features: Extra observation features (also applied to ``terminal_observation``).
        shaping: Reward bonus, action-rate penalties and action scale.
        actions: The action parameterization (``None``: ``direct`` with the shaping's scale).
    """

    def __init__(
        self,
        venv: Any,
        features: FeatureConfig,
        shaping: ShapingConfig,
        actions: ActionMap | None = None,
    ) -> None:
        if actions is None:
            actions = ActionMap(ActionConfig(), dt=1.0, scale=shaping.action_scale)
        n = OBS_DIM + features.n_extra + actions.config.n_inputs
        obs_space = spaces.Box(-np.inf, np.inf, (n,), np.float32)
        super().__init__(venv, observation_space=obs_space)
        self.features = features
        self.shaping = shaping
        self.actions = actions
        self.mean_policy: MeanPolicy | None = None
        self.prev_action = np.zeros((self.num_envs, 2), dtype=np.float32)
        self.action = np.zeros((self.num_envs, 2), dtype=np.float32)
        self.prev_mean = np.zeros((self.num_envs, 2))
        self.mean = np.zeros((self.num_envs, 2))
        self.policy_obs = np.zeros((self.num_envs, n), dtype=np.float32)

    def attach_mean_policy(self, mean_policy: MeanPolicy) -> None:
        """Give the wrapper the policy's mean output (``shaping.mean_action_rate_weight``)."""
        self.mean_policy = mean_policy

    def _observe(self, obs: NDArray[np.float32], command: NDArray[np.float32]) -> Any:
        return self.actions.policy_input(self.features.apply(obs), command)

    def reset(self) -> Any:
        """Reset the arms; the previous command (and mean action) becomes zero."""
        self.prev_action[:] = 0.0
        self.prev_mean[:] = 0.0
        self.policy_obs = self._observe(np.asarray(self.venv.reset(), np.float32), self.prev_action)
        return self.policy_obs

    def step_async(self, actions: np.ndarray) -> None:
        """Send the env the commands of the policy's ``actions``."""
        if self.shaping.mean_action_rate_weight > 0:
            if self.mean_policy is None:
                raise RuntimeError(
                    "shaping.mean_action_rate_weight > 0: attach the policy's mean output "
                    "first (TrainingWrapper.attach_mean_policy)"
                )
            mean = np.clip(np.asarray(self.mean_policy(self.policy_obs), np.float64), -1, 1)
            self.mean = mean * self.shaping.action_scale
        self.action = self.actions.command(actions, self.prev_action)
        self.venv.step_async(self.action)

    def step_wait(self) -> Any:
        """The step's observations with the features (and command), and the shaped rewards."""
        raw, rewards, dones, infos = self.venv.step_wait()
        obs = np.asarray(raw, dtype=np.float32)  # a Box observation: one array
        err = np.array(obs[:, ERROR], dtype=np.float64)
        for i in np.flatnonzero(dones):
            term = infos[i].get("terminal_observation")
            if term is not None:
                err[i] = term[ERROR]
                infos[i]["terminal_observation"] = self._observe(term, self.action[i])
        rewards = self.shaping.shaped_reward(
            rewards, err, self.action, self.prev_action, self.mean, self.prev_mean
        )
        done = np.asarray(dones)[:, None]
        self.prev_action = np.where(done, np.float32(0.0), self.action)
        self.prev_mean = np.where(done, 0.0, self.mean)
        self.policy_obs = self._observe(obs, self.prev_action)
        return self.policy_obs, rewards.astype(np.float32), dones, infos


def attach_mean_policy(venv: Any, policy: Any) -> None:
    """Let the training VecEnv of :func:`make_training_venv` compute ``policy``'s mean action.

    The mean-action-rate penalty (``shaping.mean_action_rate_weight``) needs it: the wrapper
    normalizes its last observations with ``venv``'s current statistics (those the policy
    acted on) and asks for the action the deployed agent would take: for an unsquashed SB3
    actor-critic its actor's output (:func:`agents.rl.caps.policy_mean`, without the
    distribution ``predict`` builds), for any other policy ``policy.predict(...,
    deterministic=True)``; the wrapper clips it to [-1, 1].
    """
    wrapper = venv.venv
    if not isinstance(venv, VecNormalize) or not isinstance(wrapper, TrainingWrapper):
        raise TypeError("attach_mean_policy needs the VecEnv of make_training_venv")

    def mean(obs: NDArray[np.float32]) -> NDArray[np.float32]:
        x = venv.normalize_obs(obs)
        if isinstance(policy, ActorCriticPolicy) and not policy.squash_output:
            with th.no_grad():
                out = policy_mean(policy, th.as_tensor(x, dtype=th.float32, device=policy.device))
            return out.cpu().numpy()
        action, _ = policy.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float32)

    wrapper.attach_mean_policy(mean)


def make_training_venv(
    experiment: Experiment,
    seed: int,
    backend: str = "auto",
    vecnormalize_path: Path | None = None,
) -> tuple[Any, str]:
    """The full training VecEnv (normalized) of ``experiment``, and the backend name.

    One base VecEnv per training group (:attr:`Experiment.groups`), concatenated, arm ``i``
    seeded ``seed + i``. ``vecnormalize_path`` restores saved statistics (resume) instead of
    starting fresh.
    """
    config = experiment.config
    base = make_mixture_venv(experiment.groups, seed, backend)
    name = backend_name(base)
    actions = ActionMap(config.action, experiment.env_config.dt, config.shaping.action_scale)
    venv: Any = TrainingWrapper(VecMonitor(base), config.features, config.shaping, actions)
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
            gamma=config.discount,
            epsilon=n.epsilon,
        )
    return venv, name
