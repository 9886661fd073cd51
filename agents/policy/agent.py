"""Trained agents as policies: :func:`load` and the :class:`TrainedAgent` it returns.

An *agent folder* (written by ``two-link-arm train``, whatever the algorithm: PPO, SAC or TD3;
see :mod:`agents.rl.training`) holds

* ``model.zip``: the stable-baselines3 model (weights and optimizer state);
* ``vecnormalize.pkl``: the ``VecNormalize`` statistics the policy was trained with;
* ``policy.npz``: the action network and the frozen observation normalization as plain arrays
  (:mod:`agents.policy.network`), what the agent acts with;
* ``agent.json``: what the policy expects (:class:`~agents.policy.agent_file.AgentFile`: the
  algorithm that trained it, env id, observation layout, feature transform, the action scale
  and the torque limit its actions refer to, the training step count and seed);
* ``config.yml``: the resolved experiment config (to retrain it).

The agent applies exactly what training applied around the network: the feature transform (and,
with a ``lowpass`` or ``rate`` action, its last command appended), then the saved observation
normalization (frozen), then the deterministic policy (PPO's Gaussian mean, SAC's ``tanh`` of
its squashed Gaussian's mean, TD3's actor), then its action parameterization
(:class:`~agents.policy.actions.ActionMap`: ``action_scale * clip(policy output)`` for the
default ``direct`` action); its actions are in units of its own torque limit
(:attr:`TrainedAgent.max_torque`), which the policy resolver converts to another env's limit.

The network runs in NumPy: loading a folder imports neither torch nor stable-baselines3.

**Agent folders are data.** :func:`load` reads only ``agent.json`` (JSON, checked against its
schema) and ``policy.npz`` (arrays, read with ``allow_pickle=False``), so an agent folder from
anyone can be evaluated without running any of its code; a damaged or mislabelled file is a
``ValueError`` naming it. The ``.zip`` and ``.pkl`` files are pickles underneath (as in
stable-baselines3), and unpickling runs whatever code the file names: they are read only when
asked for by name (``trust_pickle=True``, ``--trust-pickle``) for a folder without
``policy.npz`` (:mod:`agents.policy.sb3`, which also exports that file), by ``train --resume``
(the run's own checkpoints) and by the rl-zoo3 exporter (the zoo run's files).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policy.actions import ActionMap, CommandMemory
from agents.policy.agent_file import AgentFile, read_agent_file
from agents.policy.folder import AGENT_FILE, MODEL_FILE, VECNORMALIZE_FILE, agent_files
from agents.policy.network import NETWORK_FILE, PolicyNetwork, read_network
from agents.policy.shipped import SHIPPED_AGENTS, shipped_agent_path
from two_link_env.observation import OBS_DIM


class TrainedAgent:
    """A trained policy (PPO, SAC, TD3) with the ``predict``/``reset`` interface of the baselines.

    Args:
        network: The deterministic action network (:func:`agents.policy.sb3.network_from_sb3`
            builds it from a stable-baselines3 policy of any registered algorithm).
        meta: The agent's ``agent.json`` (see :func:`agents.policy.agent_file.agent_file`).
        obs_mean: Running mean of the (feature-augmented) observation, or ``None`` (no
            normalization).
        obs_var: Running variance, same shape as ``obs_mean``.
        path: Where the agent was loaded from (for messages).
    """

    def __init__(
        self,
        network: PolicyNetwork,
        meta: AgentFile,
        obs_mean: NDArray[np.float64] | None,
        obs_var: NDArray[np.float64] | None,
        path: Path | None = None,
    ) -> None:
        """Wrap ``network``; see the class docstring."""
        self.network = network
        self.meta = meta
        self.path = path
        self.features = meta.features
        self.action_scale = float(meta.action_scale)
        self.actions = ActionMap(meta.action, float(meta.dt), self.action_scale)
        self._memory = CommandMemory()
        self._mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self._std = None if obs_var is None else np.sqrt(np.asarray(obs_var) + meta.epsilon)
        self._clip = float(meta.clip_obs)
        self.input_dim = meta.input_dim
        if network.input_dim != self.input_dim or network.output_dim != 2:
            raise ValueError(
                f"the network maps {network.input_dim} inputs to {network.output_dim} outputs; "
                f"this agent needs {self.input_dim} (observation, features and last command) "
                "to 2"
            )
        if self._mean is not None and self._mean.shape != (self.input_dim,):
            raise ValueError(
                f"normalization statistics have shape {self._mean.shape}, the policy expects "
                f"({self.input_dim},)"
            )

    @property
    def algo(self) -> str:
        """The algorithm that trained the policy (``agent.json``'s ``algo``)."""
        return self.meta.algo

    @property
    def max_torque(self) -> tuple[float, float]:
        """Torque limit (N·m) the agent's normalized actions refer to (its training env's)."""
        return self.meta.max_torque

    @property
    def dt(self) -> float:
        """Control period (s) the agent was trained at."""
        return self.meta.dt

    def normalize(
        self, observation: NDArray[np.float32], command: NDArray[np.float32] | None = None
    ) -> NDArray[np.float32]:
        """The network input for env observations ``(..., OBS_DIM)``: features, then scaling.

        Args:
            observation: Env observation(s).
            command: The last command(s) ``(..., 2)``, appended after the features when the
                action parameterization has memory (zeros if ``None``).
        """
        x = self.features.apply(observation)
        if self.actions.stateful:
            last = np.zeros((*x.shape[:-1], 2), np.float32) if command is None else command
            x = self.actions.policy_input(x, last)
        if self._mean is None or self._std is None:
            return x
        z = np.clip((x - self._mean) / self._std, -self._clip, self._clip)
        return z.astype(np.float32)

    def predict(
        self,
        observation: NDArray[np.float32],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """Normalized action(s) for one observation ``(16,)`` or a batch ``(N, 16)``.

        With a ``direct`` action the agent has no memory. With a ``lowpass`` or ``rate`` action
        its memory is each arm's last command, kept as the baselines keep theirs: returned as
        ``state``, used instead of the stored one when passed back, zero for rows where
        ``episode_start`` is true and after :meth:`reset`.

        Args:
            observation: Env observation(s).
            state: The last command(s) ``(2,)`` or ``(N, 2)`` returned by the previous call
                (``None``: the stored ones); unused and returned unchanged with a ``direct``
                action.
            episode_start: Bool per row (or one bool): rows that start an episode.
            deterministic: Must be ``True``: the agent acts with its policy's mean action
                (sampling needs the training-time model).

        Returns:
            ``(action, state)``: float32 actions in [-1, 1] of shape ``(2,)`` or ``(N, 2)``, and
            the new memory (the commands, for a stateful action).

        Raises:
            ValueError: If the observation does not have ``OBS_DIM`` entries in its last axis,
                ``deterministic`` is false, or ``state``/``episode_start`` have a wrong shape.
        """
        if not deterministic:
            raise ValueError(
                "deterministic=False is not supported: a loaded agent acts with its policy's "
                "mean action"
            )
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != OBS_DIM:
            raise ValueError(
                f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), got {obs.shape}"
            )
        if not self.actions.stateful:
            out = self.network(self.normalize(obs).reshape(-1, self.input_dim))
            return self.actions.command(out.reshape(*obs.shape[:-1], 2)), state
        rows = obs.reshape(-1, OBS_DIM)
        last = self._memory.rows(len(rows), state, episode_start)
        out = self.network(self.normalize(rows, last))
        command = self.actions.command(out, last)
        self._memory.store(command)
        if obs.ndim == 1:
            return command[0], command[0].copy()
        return command, command.copy()

    def reset(self) -> None:
        """Forget the last commands (nothing to clear for a ``direct`` action)."""
        self._memory.reset()

    def __repr__(self) -> str:
        where = "" if self.path is None else f" from {str(self.path)!r}"
        return f"TrainedAgent({self.meta.algo}, steps={self.meta.num_timesteps}{where})"


PPOAgent = TrainedAgent
"""The name :class:`TrainedAgent` had when PPO was the only algorithm."""


def load(path: str | Path, *, trust_pickle: bool = False) -> TrainedAgent:
    """Load a trained agent from an agent folder: its ``agent.json`` and ``policy.npz``.

    Only those two files are read, as JSON and as arrays (``allow_pickle=False``): loading an
    agent folder from anyone runs none of its code. A folder without ``policy.npz`` (written
    before the file existed) holds the agent only in stable-baselines3's ``model.zip`` and
    ``vecnormalize.pkl``, which are pickles: unpickling runs whatever code the file names, so
    they are read only with ``trust_pickle=True``, or once by ``two-link-arm export-policy``,
    which writes the folder's ``policy.npz``.

    Args:
        path: A folder written by ``two-link-arm train`` (a run folder, its ``best/`` folder, a
            checkpoint folder, a shipped agent), the ``model.zip`` inside one, or the name of
            a shipped agent (:data:`~agents.policy.shipped.SHIPPED_AGENTS`: ``"ppo"``,
            ``"ppo-robust"``, ``"ppo-smooth"``, ``"sac-robust"``; an existing path of that name
            wins). With
            ``trust_pickle``, also
            a stable-baselines3 model of another name (its folder's ``agent.json`` and
            ``vecnormalize.pkl`` beside it).
        trust_pickle: Read ``model.zip`` and ``vecnormalize.pkl`` (with stable-baselines3 and
            torch) when the folder has no ``policy.npz``. Only for files you trust.

    Returns:
        A :class:`TrainedAgent` (``predict``/``reset``), its actions in units of
        :attr:`TrainedAgent.max_torque`.

    Raises:
        FileNotFoundError: If ``agent.json`` or ``policy.npz`` is missing (the message says how
            to export the latter), or with ``trust_pickle`` the model or its statistics.
        ValueError: If a file is damaged or not what its name says, or the agent was trained
            for another env, observation layout or feature transform (the message names the
            file).
    """
    if isinstance(path, str) and path in SHIPPED_AGENTS and not Path(path).exists():
        shipped = shipped_agent_path(path)
        if shipped is None:
            raise FileNotFoundError(f"this install does not ship the agent {path!r}")
        path = shipped.parent
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no agent at {str(path)!r}")
    if path.name in (NETWORK_FILE, AGENT_FILE) and not path.is_dir():
        path = path.parent  # a file of the folder names the folder
    model_path, vecnorm_path, meta_path, network_path = agent_files(path)
    folder = meta_path.parent
    pickled_model = model_path.name != MODEL_FILE  # a model.zip of another name
    if pickled_model or not network_path.exists():
        if not trust_pickle:
            raise FileNotFoundError(
                f"{str(folder)!r} has no {NETWORK_FILE}: its agent is only in "
                f"stable-baselines3's {model_path.name} and {VECNORMALIZE_FILE}, pickles that run "
                "code when read; if you trust them, export the agent once with `two-link-arm "
                f"export-policy {folder} --trust-pickle` (or read them on every run with "
                "--trust-pickle, trust_pickle=True in Python)"
            )
        require_file(model_path, "stable-baselines3 model")
    require_file(meta_path, "agent file")
    meta = read_agent_file(meta_path)
    if not pickled_model and network_path.exists():
        require_file(network_path, "network file")
        network, mean, var = read_network(network_path)
        where = network_path
    else:  # trusted: read through stable-baselines3 and torch
        from agents.policy.sb3 import read_sb3_folder

        network, mean, var = read_sb3_folder(model_path, vecnorm_path, meta)
        where = model_path
    if not meta.norm_obs:
        mean = var = None
    elif mean is None or var is None:
        raise ValueError(
            f"{str(where)!r}: the agent normalizes observations (agent.json says norm_obs) but "
            "the file holds no statistics"
        )
    try:
        return TrainedAgent(network, meta, mean, var, path=path)
    except ValueError as exc:
        raise ValueError(f"{str(where)!r} does not fit {str(meta_path)!r}: {exc}") from None


def require_file(path: Path, what: str) -> None:
    """Raise unless ``path`` is a regular file (not a folder, a pipe or a device).

    Raises:
        FileNotFoundError: If nothing is there.
        ValueError: If something other than a regular file is there.
    """
    if not path.exists():
        raise FileNotFoundError(f"{what} not found: {str(path)!r}")
    if not path.is_file():
        raise ValueError(f"{what} {str(path)!r} is not a regular file")


__all__ = ["PPOAgent", "TrainedAgent", "load", "require_file"]
