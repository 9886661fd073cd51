"""rl-zoo3 support: the training features and shaping as one Gymnasium wrapper.

``python -m rl_zoo3.train`` builds its envs with ``gym.make`` and wraps each with the classes
named under ``env_wrapper`` in its hyperparameter file. :class:`TrainingEnvWrapper` is that
class for ``TwoLinkArm-v0``: it adds the observation features and the training-only reward
shaping of an experiment config to one env, with the same functions
(:meth:`FeatureConfig.apply <agents.policy.features.FeatureConfig.apply>`,
:meth:`ShapingConfig.env_action <agents.rl.config.ShapingConfig.env_action>`,
:meth:`ShapingConfig.shaped_reward <agents.rl.config.ShapingConfig.shaped_reward>`) that the
VecEnv of ``two-link-arm train`` applies to every arm.
:data:`~agents.rl.zoo_format.ZOO_CONFIG` is the shipped zoo file; ``tests/test_zoo.py`` checks
that it trains what the project's default config trains. :func:`export_zoo_agent` turns a zoo
run folder (PPO, SAC or TD3) into an agent folder, which :func:`agents.load
<agents.policy.agent.load>` and ``--policy agent:PATH`` read. (:mod:`agents.rl.zoo_format`
reads the zoo's files as the project's config.)
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import yaml
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.save_util import load_from_zip_file

from agents import io as aio
from agents.policy.agent_file import agent_file
from agents.policy.folder import AGENT_FILE, CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE
from agents.policy.sb3 import export_network
from agents.rl.algos import ALGO_NAMES
from agents.rl.config import ENV_ID, ConfigError, FeatureConfig, NormalizeConfig, ShapingConfig
from agents.rl.zoo_format import WRAPPER_NAME, read_zoo_yaml, wrapper_sections
from agents.schema import validate
from two_link_env.observation import ERROR, OBS_DIM
from two_link_env.simulation import EnvConfig

Obs = NDArray[np.float32]


def _section(cls: Any, value: Any, name: str) -> Any:
    """A :class:`FeatureConfig` or :class:`ShapingConfig` from itself, a mapping or ``None``."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        return validate(cls, value, WRAPPER_NAME, prefix=name, error=ConfigError)
    raise TypeError(
        f"{WRAPPER_NAME}: {name} must be a mapping, a {cls.__name__} or None, "
        f"got {type(value).__name__}"
    )


class TrainingEnvWrapper(gym.Wrapper[Obs, Any, Obs, Any]):
    """Observation features and training-only reward shaping on one ``TwoLinkArm-v0`` env.

    The single-env form of the VecEnv wrapper of ``two-link-arm train``: the policy's action is
    clipped to [-1, 1] and scaled by ``shaping.action_scale`` before it reaches the env; the
    observation gets the ``features`` appended; the reward gets the precision bonus and the
    action-rate penalty (the previous action is zero after each reset). The env receives the
    float32 action, as from the VecEnv wrapper (the ``direct`` action of
    :class:`agents.policy.actions.ActionMap`). The mean-action-rate penalty, which needs the
    policy, and the ``lowpass`` and ``rate`` actions are ``two-link-arm train``'s only. The
    env's ``info`` is passed through unchanged, so its ``reward_*`` terms stay the unshaped
    ones.

    Args:
        env: A ``TwoLinkArm-v0`` env (observations of shape ``(16,)``), possibly wrapped.
        features: The config's ``features`` as a mapping (``{error_scales: [...],
            velocity_scales: [...]}``) or a :class:`~agents.rl.config.FeatureConfig`; ``None``
            adds none.
        shaping: The config's ``shaping`` as a mapping or a
            :class:`~agents.rl.config.ShapingConfig`; ``None`` shapes nothing.

    Raises:
        ValueError: If the env's observations are not ``TwoLinkArm-v0``'s, or a section has an
            unknown key or an invalid value (the key is named).
        TypeError: If a section is neither a mapping, its config class nor ``None``.

    Examples:
        >>> import gymnasium as gym
        >>> import two_link_env
        >>> from agents.rl.zoo import TrainingEnvWrapper
        >>> env = TrainingEnvWrapper(
        ...     gym.make("TwoLinkArm-v0", task="random"),
        ...     features={"error_scales": [0.1, 0.02], "velocity_scales": [1.0]},
        ...     shaping={"precision_weight": 0.5, "action_rate_weight": 0.5},
        ... )
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape
        (22,)
    """

    def __init__(
        self,
        env: gym.Env[Obs, Any],
        features: Mapping[str, Any] | FeatureConfig | None = None,
        shaping: Mapping[str, Any] | ShapingConfig | None = None,
    ) -> None:
        """Wrap ``env``; see the class docstring."""
        shape = getattr(env.observation_space, "shape", None)
        if shape != (OBS_DIM,):
            raise ValueError(
                f"{WRAPPER_NAME} wraps TwoLinkArm-v0 (observations of shape ({OBS_DIM},)), "
                f"got an env with observation space {env.observation_space}"
            )
        super().__init__(env)
        self.features: FeatureConfig = _section(FeatureConfig, features, "features")
        self.shaping: ShapingConfig = _section(ShapingConfig, shaping, "shaping")
        if self.shaping.mean_action_rate_weight > 0:
            raise ValueError(
                f"{WRAPPER_NAME}: shaping.mean_action_rate_weight needs the policy's mean action "
                "while the env steps; train with two-link-arm train"
            )
        n = OBS_DIM + self.features.n_extra
        self.observation_space = spaces.Box(-np.inf, np.inf, (n,), np.float32)
        self._prev_action: NDArray[np.float32] = np.zeros(2, dtype=np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        """Reset the env; the previous action becomes zero."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._prev_action = np.zeros(2, dtype=np.float32)
        return self.features.apply(obs), info

    def step(
        self, action: NDArray[np.floating[Any]]
    ) -> tuple[Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env with the scaled action; return the features and the shaped reward."""
        env_action = self.shaping.env_action(action)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        obs = np.asarray(obs, dtype=np.float32)
        shaped = self.shaping.shaped_reward(
            float(reward), obs[ERROR], env_action, self._prev_action
        )
        self._prev_action = env_action
        return self.features.apply(obs), float(shaped), terminated, truncated, info


# --------------------------------------------------------------------------- zoo run folders


def export_zoo_agent(run: str | Path, out: str | Path, *, best: bool = False) -> Path:
    """Write an agent folder from a ``python -m rl_zoo3.train`` run folder.

    The agent folder (``model.zip``, ``vecnormalize.pkl``, ``agent.json``, ``config.yml`` and
    ``policy.npz``, written by :func:`~agents.policy.sb3.export_network`) is what
    :func:`agents.load <agents.policy.agent.load>` and ``two-link-arm evaluate --policy
    agent:OUT`` read. The run's algorithm (its ``args.yml``'s ``algo``: ``ppo``, ``sac`` or
    ``td3``) is recorded in ``agent.json``; the exporter reads its actor by the policy's class.
    The env settings come from the run's ``env_kwargs`` (the command line's ``--env-kwargs``, if
    given, as the zoo's ``enjoy`` does), the features and the action scale from its
    :class:`TrainingEnvWrapper` entry, the normalization from its saved ``VecNormalize``.

    Args:
        run: The zoo's run folder, ``LOGS/ALGO/TwoLinkArm-v0_N``.
        out: The agent folder to write (created; existing agent files in it are replaced).
        best: Export ``best_model.zip`` (saved by the zoo's evaluation) instead of the final
            model.

    Returns:
        ``out`` as a :class:`~pathlib.Path`.

    Raises:
        FileNotFoundError: If the run folder lacks the model or its ``config.yml``.
        ValueError: If the run was not PPO, SAC or TD3 on ``TwoLinkArm-v0``, its env keywords
            are invalid,
            or it used another env wrapper, a VecEnv wrapper or frame stacking (the message
            names the file).
    """
    run, out = Path(run), Path(out)
    stats = run / ENV_ID
    model = run / ("best_model.zip" if best else f"{ENV_ID}.zip")
    if not model.is_file():
        raise FileNotFoundError(f"rl-zoo3 model not found: {str(model)!r}")
    config_path = stats / "config.yml"
    hyperparams = read_zoo_yaml(config_path)
    if not isinstance(hyperparams, Mapping):
        raise ValueError(f"{str(config_path)!r}: expected a mapping of hyperparameters")
    args_path = stats / "args.yml"
    args = read_zoo_yaml(args_path) if args_path.is_file() else {}
    algo = str(args.get("algo", "ppo"))
    if algo not in ALGO_NAMES or str(args.get("env", ENV_ID)) != ENV_ID:
        raise ValueError(
            f"{str(args_path)!r}: a {args.get('algo')!r} run on {str(args.get('env'))!r}; "
            f"expected one of {', '.join(ALGO_NAMES)} on {ENV_ID!r}"
        )
    env_kwargs = dict(hyperparams.get("env_kwargs") or {})
    if args.get("env_kwargs") is not None:
        env_kwargs = dict(args["env_kwargs"])
    env_kwargs.pop("render_mode", None)
    try:
        env_config = EnvConfig.from_dict(env_kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{str(config_path)!r}: env_kwargs: {exc}") from None
    sections = wrapper_sections(hyperparams.get("env_wrapper"), str(config_path))
    features = _section(FeatureConfig, sections[0], "features")
    shaping = _section(ShapingConfig, sections[1], "shaping")
    for key in ("vec_env_wrapper", "frame_stack"):
        if hyperparams.get(key) is not None:
            raise ValueError(
                f"{str(config_path)!r}: the run used {key} {hyperparams[key]!r}, which an "
                "agent of this project does not apply"
            )
    vecnormalize = stats / VECNORMALIZE_FILE
    normalize: Any = NormalizeConfig(norm_obs=False, norm_reward=False)
    if vecnormalize.is_file():
        with vecnormalize.open("rb") as fh:
            normalize = pickle.load(fh)  # the zoo's VecNormalize: norm_obs, clip_obs, epsilon
    data, _, _ = load_from_zip_file(model, device="cpu")
    meta = agent_file(
        env_config=env_config,
        features=features,
        action_scale=shaping.action_scale,
        normalize=normalize,
        num_timesteps=int((data or {}).get("num_timesteps", 0)),
        seed=int(args.get("seed") or 0),
        algo=algo,
    )
    out.mkdir(parents=True, exist_ok=True)
    aio.atomic_write_bytes(out / MODEL_FILE, model.read_bytes())
    if vecnormalize.is_file():
        aio.atomic_write_bytes(out / VECNORMALIZE_FILE, vecnormalize.read_bytes())
    else:
        (out / VECNORMALIZE_FILE).unlink(missing_ok=True)
    aio.atomic_write_json(out / AGENT_FILE, meta.to_dict())
    header = f"# rl-zoo3 hyperparameters of {run} (exported by agents.rl.zoo.export_zoo_agent)\n"
    body = yaml.safe_dump({ENV_ID: dict(hyperparams)}, sort_keys=False, default_flow_style=None)
    aio.atomic_write_text(out / CONFIG_FILE, header + body)
    export_network(out)  # policy.npz: the agent acts in NumPy, without torch
    return out


__all__ = ["TrainingEnvWrapper", "export_zoo_agent"]
