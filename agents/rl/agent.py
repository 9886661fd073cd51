"""Trained PPO agents as policies: :func:`load` and the :class:`PPOAgent` it returns.

An *agent folder* (written by ``two-link-arm train``; see :mod:`agents.rl.training`) holds

* ``model.zip``: the stable-baselines3 PPO model (weights and optimizer state);
* ``vecnormalize.pkl``: the ``VecNormalize`` statistics the policy was trained with;
* ``policy.npz``: the action network and the frozen observation normalization as plain arrays
  (:mod:`agents.rl.network`), what the agent acts with;
* ``agent.json``: what the policy expects (env id, observation layout, feature transform, the
  action scale and the torque limit its actions refer to, the training step count and seed);
* ``config.yml``: the resolved experiment config (to retrain it).

The agent applies exactly what training applied before the network: the feature transform,
then the saved observation normalization (frozen), then the deterministic policy; its actions
are ``action_scale * clip(policy output)`` in units of its own torque limit
(:attr:`PPOAgent.max_torque`), which the policy resolver converts to another env's limit.

The network runs in NumPy: loading a folder with ``policy.npz`` imports neither torch nor
stable-baselines3. A folder without it (written before the file existed) is read through
stable-baselines3 and torch; :func:`export_network` adds the file to such a folder.

The ``.zip`` and ``.pkl`` files are pickles underneath (as in stable-baselines3): load only files
you trust. ``policy.npz`` is read without unpickling.
"""

from __future__ import annotations

import json
import math
import os
import pickle
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from agents.rl.network import NETWORK_FILE, PolicyNetwork, network_bytes, read_network
from two_link_env.observation import OBS_DIM, OBS_NAMES

MODEL_FILE: Final = "model.zip"
VECNORMALIZE_FILE: Final = "vecnormalize.pkl"
AGENT_FILE: Final = "agent.json"
CONFIG_FILE: Final = "config.yml"
AGENT_FORMAT: Final = 1
"""Version of the ``agent.json`` layout."""


class PPOAgent:
    """A trained PPO policy with the ``predict``/``reset`` interface of the baselines.

    Args:
        network: The deterministic action network (:func:`agents.rl.network.network_from_sb3`
            builds it from a stable-baselines3 policy).
        meta: The agent's ``agent.json`` content (see :func:`agent_meta`).
        obs_mean: Running mean of the (feature-augmented) observation, or ``None`` (no
            normalization).
        obs_var: Running variance, same shape as ``obs_mean``.
        path: Where the agent was loaded from (for messages).
    """

    def __init__(
        self,
        network: PolicyNetwork,
        meta: dict[str, Any],
        obs_mean: NDArray[np.float64] | None,
        obs_var: NDArray[np.float64] | None,
        path: Path | None = None,
    ) -> None:
        """Wrap ``network``; see the class docstring."""
        from agents.rl.config import FeatureConfig

        self.network = network
        self.meta = meta
        self.path = path
        self.features = FeatureConfig(
            error_scales=tuple(meta["features"]["error_scales"]),
            velocity_scales=tuple(meta["features"]["velocity_scales"]),
        )
        self.action_scale = float(meta["action_scale"])
        self._mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self._std = None if obs_var is None else np.sqrt(np.asarray(obs_var) + meta["epsilon"])
        self._clip = float(meta["clip_obs"])
        self.input_dim = OBS_DIM + self.features.n_extra
        if network.input_dim != self.input_dim or network.output_dim != 2:
            raise ValueError(
                f"the network maps {network.input_dim} inputs to {network.output_dim} outputs; "
                f"this agent needs {self.input_dim} (observation and features) to 2"
            )
        if self._mean is not None and self._mean.shape != (self.input_dim,):
            raise ValueError(
                f"normalization statistics have shape {self._mean.shape}, the policy expects "
                f"({self.input_dim},)"
            )

    @property
    def max_torque(self) -> tuple[float, float]:
        """Torque limit (N·m) the agent's normalized actions refer to (its training env's)."""
        mt = self.meta["max_torque"]
        return (float(mt[0]), float(mt[1]))

    @property
    def dt(self) -> float:
        """Control period (s) the agent was trained at."""
        return float(self.meta["dt"])

    def normalize(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        """The network input for env observations ``(..., OBS_DIM)``: features, then scaling."""
        x = self.features.apply(observation)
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

        Args:
            observation: Env observation(s).
            state: Unused (the policy has no memory); returned unchanged.
            episode_start: Unused.
            deterministic: Must be ``True``: the agent acts with its policy's mean action
                (sampling needs the training-time model).

        Returns:
            ``(action, state)``: float32 actions in [-1, 1] of shape ``(2,)`` or ``(N, 2)``.

        Raises:
            ValueError: If the observation does not have ``OBS_DIM`` entries in its last axis,
                or ``deterministic`` is false.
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
        out = self.network(self.normalize(obs).reshape(-1, self.input_dim))
        action = np.clip(out.reshape(*obs.shape[:-1], 2), -1.0, 1.0) * self.action_scale
        return action.astype(np.float32), state

    def reset(self) -> None:
        """Nothing to clear: the policy is memoryless."""

    def __repr__(self) -> str:
        where = "" if self.path is None else f" from {str(self.path)!r}"
        return f"PPOAgent(steps={self.meta.get('num_timesteps')}{where})"


def agent_meta(
    *,
    env_config: Any,
    features: Any,
    action_scale: float,
    normalize: Any,
    num_timesteps: int,
    seed: int,
) -> dict[str, Any]:
    """The ``agent.json`` content for a policy trained on ``env_config``."""
    return {
        "format": AGENT_FORMAT,
        "algo": "ppo",
        "env_id": "TwoLinkArm-v0",
        "observation": list(OBS_NAMES),
        "observation_dim": OBS_DIM,
        "action_dim": 2,
        "features": {
            "error_scales": list(features.error_scales),
            "velocity_scales": list(features.velocity_scales),
        },
        "action_scale": float(action_scale),
        "max_torque": [float(v) for v in env_config.max_torque],
        "dt": float(env_config.dt),
        "norm_obs": bool(normalize.norm_obs),
        "clip_obs": float(normalize.clip_obs),
        "epsilon": float(normalize.epsilon),
        "num_timesteps": int(num_timesteps),
        "seed": int(seed),
    }


def _agent_files(path: Path) -> tuple[Path, Path, Path]:
    if path.is_dir():
        folder, model = path, path / MODEL_FILE
    else:
        folder, model = path.parent, path
    return model, folder / VECNORMALIZE_FILE, folder / AGENT_FILE


def _read_meta(meta_path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read agent file {str(meta_path)!r}: {exc}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"agent file {str(meta_path)!r} is not a JSON object")
    if meta.get("algo") != "ppo" or meta.get("env_id") != "TwoLinkArm-v0":
        raise ValueError(
            f"{str(meta_path)!r} describes a {meta.get('algo')!r} agent for "
            f"{meta.get('env_id')!r}; expected a 'ppo' agent for 'TwoLinkArm-v0'"
        )
    if meta.get("observation") != list(OBS_NAMES):
        raise ValueError(
            f"{str(meta_path)!r}: the agent was trained on observation layout "
            f"{meta.get('observation')}, this env has {list(OBS_NAMES)}; retrain it"
        )
    missing = [
        k
        for k in ("features", "action_scale", "max_torque", "dt", "clip_obs", "epsilon")
        if k not in meta
    ]
    if missing:
        raise ValueError(f"agent file {str(meta_path)!r} lacks key(s) {missing}")
    _check_meta_values(meta, meta_path)
    return meta


def _positive_numbers(value: Any, length: int | None) -> bool:
    if not isinstance(value, list) or (length is not None and len(value) != length):
        return False
    return all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        for v in value
    )


def _check_meta_values(meta: dict[str, Any], meta_path: Path) -> None:
    """Reject an ``agent.json`` whose values have the wrong type, shape or range."""
    where = f"agent file {str(meta_path)!r}"
    features = meta["features"]
    if not isinstance(features, dict) or set(features) != {"error_scales", "velocity_scales"}:
        raise ValueError(f"{where}: 'features' must map error_scales/velocity_scales to lists")
    for key, value in features.items():
        if not _positive_numbers(value, None):
            raise ValueError(f"{where}: features.{key} must be a list of numbers > 0")
    if not _positive_numbers(meta["max_torque"], 2):
        raise ValueError(f"{where}: 'max_torque' must be 2 numbers > 0 (N·m)")
    for key in ("action_scale", "dt", "clip_obs", "epsilon"):
        if not _positive_numbers([meta[key]], 1):
            raise ValueError(f"{where}: {key!r} must be a finite number > 0")
    if not meta["action_scale"] <= 1:
        raise ValueError(f"{where}: 'action_scale' must be in (0, 1], got {meta['action_scale']}")


def _read_obs_stats(path: Path, dim: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    try:
        with path.open("rb") as fh:
            vecnorm = pickle.load(fh)
        mean = np.asarray(vecnorm.obs_rms.mean, dtype=np.float64)
        var = np.asarray(vecnorm.obs_rms.var, dtype=np.float64)
    except FileNotFoundError:
        raise FileNotFoundError(f"normalization statistics not found: {str(path)!r}") from None
    except Exception as exc:
        raise ValueError(
            f"cannot read VecNormalize statistics {str(path)!r}: {type(exc).__name__}: {exc}"
        ) from None
    if mean.shape != (dim,) or var.shape != (dim,):
        raise ValueError(
            f"{str(path)!r}: normalization statistics have shape {mean.shape}, the policy "
            f"expects ({dim},)"
        )
    return mean, var


def load(path: str | Path) -> PPOAgent:
    """Load a trained agent from an agent folder or its ``model.zip``.

    Args:
        path: A folder written by ``two-link-arm train`` (a run folder, its ``best/`` folder, a
            checkpoint folder, a shipped agent), the ``.zip`` model inside one, or the name of
            a shipped agent (:data:`SHIPPED_AGENTS`: ``"ppo"``, ``"ppo-robust"``; an existing
            path of that name wins).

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
    model_path, vecnorm_path, meta_path = _agent_files(path)
    for p in (model_path, meta_path):
        if not p.is_file():
            raise FileNotFoundError(f"PPO agent file not found: {str(p)!r}")
    meta = _read_meta(meta_path)
    network_path = model_path.parent / NETWORK_FILE
    if model_path.name == MODEL_FILE and network_path.is_file():
        network, mean, var = read_network(network_path)
    else:
        network, mean, var = _network_from_sb3_files(model_path, vecnorm_path, meta)
    if not meta.get("norm_obs", True):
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


def _network_from_sb3_files(
    model_path: Path, vecnorm_path: Path, meta: dict[str, Any]
) -> tuple[PolicyNetwork, NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """The network and normalization of a folder without ``policy.npz`` (needs torch and SB3)."""
    _apply_thread_setting()
    try:
        model = _load_policy(model_path)
        from agents.rl.network import network_from_sb3

        network = network_from_sb3(model.policy)
    except Exception as exc:
        raise ValueError(
            f"cannot load PPO model {str(model_path)!r}: {type(exc).__name__}: {exc}"
        ) from None
    from agents.rl.config import FeatureConfig

    features = FeatureConfig(
        error_scales=tuple(meta["features"]["error_scales"]),
        velocity_scales=tuple(meta["features"]["velocity_scales"]),
    )
    dim = OBS_DIM + features.n_extra
    obs_shape = getattr(model.observation_space, "shape", None)
    act_shape = getattr(model.action_space, "shape", None)
    if obs_shape != (dim,) or act_shape != (2,):
        raise ValueError(
            f"{str(model_path)!r}: the model takes observations {obs_shape} and actions "
            f"{act_shape}; this env's agent needs ({dim},) and (2,)"
        )
    mean = var = None
    if meta.get("norm_obs", True):
        mean, var = _read_obs_stats(vecnorm_path, dim)
    return network, mean, var


def export_network(path: str | Path) -> Path:
    """Write ``policy.npz`` into an agent folder that lacks it (read through SB3 and torch).

    Args:
        path: An agent folder (see :func:`load`).

    Returns:
        The path of the written file (written atomically).

    Raises:
        FileNotFoundError: If the folder's model or agent file is missing.
        ValueError: If a file is corrupt or describes another kind of agent.
    """
    from agents import io as aio

    folder = Path(path)
    model_path, vecnorm_path, meta_path = _agent_files(folder)
    for p in (model_path, meta_path):
        if not p.is_file():
            raise FileNotFoundError(f"PPO agent file not found: {str(p)!r}")
    meta = _read_meta(meta_path)
    network, mean, var = _network_from_sb3_files(model_path, vecnorm_path, meta)
    target = model_path.parent / NETWORK_FILE
    aio.atomic_write_bytes(target, network_bytes(network, mean, var))
    return target


class _NoOptimizer:
    """Stands in for the policy's optimizer: acting needs none.

    torch's optimizers import its compiler stack on first use: seconds of start-up.
    """

    def __init__(self, params: Any, lr: float = 0.0, **kwargs: Any) -> None:
        del params, lr, kwargs


class _PolicyOnly:
    """What acting needs of a saved SB3 model: its policy network and spaces."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.observation_space = policy.observation_space
        self.action_space = policy.action_space


def _load_policy(model_path: Path) -> _PolicyOnly:
    """The policy network of a saved PPO ``model.zip``, without its optimizer or schedules."""
    from stable_baselines3.common.save_util import load_from_zip_file

    # Schedules are not needed to act; replacing them avoids unpickling training-only objects.
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    data, params, _ = load_from_zip_file(model_path, device="cpu", custom_objects=custom)
    if data is None or params is None or "policy" not in params:
        raise ValueError("not a stable-baselines3 model (no data or policy parameters)")
    kwargs = {**data.get("policy_kwargs", {}), "optimizer_class": _NoOptimizer}
    policy = data["policy_class"](
        data["observation_space"], data["action_space"], lambda _: 0.0, **kwargs
    )
    policy.load_state_dict(params["policy"])
    policy.set_training_mode(False)
    return _PolicyOnly(policy)


THREADS_VARIABLE: Final = "TWO_LINK_ARM_TORCH_THREADS"
"""Environment variable: torch threads used by loaded agents and training (the CLI sets 1)."""


def _apply_thread_setting() -> None:
    value = os.environ.get(THREADS_VARIABLE)
    if value:
        import torch

        torch.set_num_threads(int(value))


SHIPPED_AGENTS: Final = ("ppo", "ppo-robust")
"""Names of the agents shipped with the package, each in ``agents/shipped/<name>/``: ``ppo``
(set points of the nominal arm) and ``ppo-robust`` (the task mixture: set points, moving
references, randomized masses, disturbances)."""


def shipped_agent_path(name: str = "ppo") -> Path | None:
    """Path of a shipped agent's ``model.zip`` (``agents/shipped/<name>/``, importlib.resources).

    Args:
        name: One of :data:`SHIPPED_AGENTS`.

    Returns:
        The path, or ``None`` if this install does not ship that agent.

    Raises:
        ValueError: If ``name`` is not a shipped agent's name.
    """
    if name not in SHIPPED_AGENTS:
        raise ValueError(f"unknown shipped agent {name!r}; shipped agents: {list(SHIPPED_AGENTS)}")
    from importlib.resources import files

    path = Path(str(files("agents") / "shipped" / name / MODEL_FILE))
    return path if path.is_file() else None


__all__ = [
    "SHIPPED_AGENTS",
    "PPOAgent",
    "agent_meta",
    "export_network",
    "load",
    "shipped_agent_path",
]
