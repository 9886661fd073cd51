"""Trained PPO agents as policies: :func:`load` and the :class:`PPOAgent` it returns.

An *agent folder* (written by ``two-link-arm train``; see :mod:`agents.rl.training`) holds

* ``model.zip``: the stable-baselines3 PPO model (weights and optimizer state);
* ``vecnormalize.pkl``: the ``VecNormalize`` statistics the policy was trained with;
* ``policy.npz``: the action network and the frozen observation normalization as plain arrays
  (:mod:`agents.policy.network`), what the agent acts with;
* ``agent.json``: what the policy expects (:class:`~agents.policy.agent_file.AgentFile`: env
  id, observation layout, feature transform, the action scale and the torque limit its actions
  refer to, the training step count and seed);
* ``config.yml``: the resolved experiment config (to retrain it).

The agent applies exactly what training applied around the network: the feature transform (and,
with a ``lowpass`` or ``rate`` action, its last command appended), then the saved observation
normalization (frozen), then the deterministic policy, then its action parameterization
(:class:`~agents.policy.actions.ActionMap`: ``action_scale * clip(policy output)`` for the
default ``direct`` action); its actions are in units of its own torque limit
(:attr:`PPOAgent.max_torque`), which the policy resolver converts to another env's limit.

The network runs in NumPy: loading a folder with ``policy.npz`` imports neither torch nor
stable-baselines3. A folder without it (written before the file existed) is read through
stable-baselines3 and torch (:mod:`agents.policy.sb3`); its ``export_network`` adds the file to
such a folder.

The ``.zip`` and ``.pkl`` files are pickles underneath (as in stable-baselines3): load only files
you trust. ``policy.npz`` is read without unpickling.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.policy.actions import ActionMap, CommandMemory
from agents.policy.agent_file import AgentFile, read_agent_file
from agents.policy.folder import MODEL_FILE, agent_files
from agents.policy.network import PolicyNetwork, read_network
from agents.policy.shipped import SHIPPED_AGENTS, shipped_agent_path
from two_link_env.observation import OBS_DIM


class PPOAgent:
    """A trained PPO policy with the ``predict``/``reset`` interface of the baselines.

    Args:
        network: The deterministic action network (:func:`agents.policy.sb3.network_from_sb3`
            builds it from a stable-baselines3 policy).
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
        return f"PPOAgent(steps={self.meta.num_timesteps}{where})"


def load(path: str | Path) -> PPOAgent:
    """Load a trained agent from an agent folder or its ``model.zip``.

    Args:
        path: A folder written by ``two-link-arm train`` (a run folder, its ``best/`` folder, a
            checkpoint folder, a shipped agent), the ``.zip`` model inside one, or the name of
            a shipped agent (:data:`~agents.policy.shipped.SHIPPED_AGENTS`: ``"ppo"``,
            ``"ppo-robust"``; an existing path of that name wins).

    Returns:
        A :class:`PPOAgent` (``predict``/``reset``), its actions in units of
        :attr:`PPOAgent.max_torque`.

    Raises:
        FileNotFoundError: If the model, its ``agent.json`` or its statistics are missing.
        ValueError: If a file is corrupt, or the agent was trained for another env, observation
            layout or feature transform (the message names the file).
    """
    if isinstance(path, str) and path in SHIPPED_AGENTS and not Path(path).exists():
        shipped = shipped_agent_path(path)
        if shipped is None:
            raise FileNotFoundError(f"this install does not ship the agent {path!r}")
        path = shipped.parent
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no PPO agent at {str(path)!r}")
    model_path, vecnorm_path, meta_path, network_path = agent_files(path)
    for p in (model_path, meta_path):
        if not p.is_file():
            raise FileNotFoundError(f"PPO agent file not found: {str(p)!r}")
    meta = read_agent_file(meta_path)
    if model_path.name == MODEL_FILE and network_path.is_file():
        network, mean, var = read_network(network_path)
    else:  # a folder written before policy.npz: read through stable-baselines3
        from agents.policy.sb3 import read_sb3_folder

        network, mean, var = read_sb3_folder(model_path, vecnorm_path, meta)
    if not meta.norm_obs:
        mean = var = None
    elif mean is None or var is None:
        raise ValueError(
            f"{str(network_path)!r}: the agent normalizes observations but the file holds no "
            f"statistics"
        )
    try:
        return PPOAgent(network, meta, mean, var, path=path)
    except ValueError as exc:
        raise ValueError(f"PPO agent {str(path)!r}: {exc}") from None


__all__ = ["PPOAgent", "load"]
