"""``agent.json``: what a trained policy expects, described once as a pydantic model.

The file says which env and observation layout the policy was trained on, the feature transform
and the observation normalization it applies, the action parameterization that turns its output
into the env's command (:mod:`agents.policy.actions`), the torque limit and control period its
actions refer to, and its training step count and seed. ``two-link-arm schema agent`` writes its
JSON Schema. Files of layout 1 written before ``norm_obs``, ``num_timesteps`` or ``seed`` were
recorded, or before ``action``, read with their defaults (``action``: ``direct``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import BeforeValidator, Field, model_validator

from agents.policy.actions import ActionConfig
from agents.policy.features import FeatureConfig
from agents.schema import (
    Count,
    Flag,
    Name,
    NonNegativeCount,
    Positive,
    SchemaError,
    StrictModel,
    UnitFraction,
    fail,
    validate,
)
from two_link_env.observation import OBS_DIM, OBS_NAMES

AGENT_FORMAT: Final = 1
"""Version of the ``agent.json`` layout."""


class AgentFileError(SchemaError):
    """An ``agent.json`` that does not describe a policy this env can run."""


def _torque_pair(value: Any) -> Any:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in value)
    ):
        raise fail(f"expected 2 numbers > 0 (N·m, per joint), got {value!r}")
    return tuple(value)


class AgentFile(StrictModel):
    """The content of ``agent.json``.

    Attributes:
        format: Layout version (:data:`AGENT_FORMAT`).
        algo: The algorithm that trained the policy (``"ppo"``, ``"sac"``, ``"td3"``, a name of
            :data:`agents.rl.algos.ALGOS`); the policy acts from ``policy.npz`` whichever it is.
        env_id: ``"TwoLinkArm-v0"``.
        observation: Names of the env's observation entries, in order; they must be this env's.
        observation_dim: Length of the env's observation.
        action_dim: Length of the action (2).
        features: The feature transform applied before the network.
        action_scale: The policy's output in [-1, 1] is multiplied by this, in (0, 1].
        action: The action parameterization (``direct``, ``lowpass`` or ``rate``).
        max_torque: Torque limit (N·m per joint) the actions refer to (the training env's).
        dt: Control period (s) the agent was trained at.
        norm_obs: Whether observations are normalized (the statistics are in ``policy.npz``).
        clip_obs: Normalized observations are clipped to ``[-clip_obs, clip_obs]``.
        epsilon: Added to the variance before the square root.
        num_timesteps: Training steps the policy had when saved.
        seed: The training run's seed.
    """

    format: Literal[1] = AGENT_FORMAT
    algo: Name
    env_id: Literal["TwoLinkArm-v0"]
    observation: Annotated[list[str], Field(strict=False)]
    observation_dim: Count = OBS_DIM
    action_dim: Literal[2] = 2
    features: FeatureConfig
    action_scale: UnitFraction
    action: ActionConfig = Field(default_factory=ActionConfig)
    max_torque: Annotated[tuple[Positive, Positive], BeforeValidator(_torque_pair)]
    dt: Positive
    norm_obs: Flag = True
    clip_obs: Positive
    epsilon: Positive
    num_timesteps: NonNegativeCount | None = None
    seed: NonNegativeCount | None = None

    @model_validator(mode="after")
    def _same_layout(self) -> AgentFile:
        if self.observation != list(OBS_NAMES):
            raise ValueError(
                f"the agent was trained on observation layout {self.observation}, this env has "
                f"{list(OBS_NAMES)}; retrain it"
            )
        return self

    @property
    def input_dim(self) -> int:
        """Length of the network's input: the observation, the features, the last command."""
        return OBS_DIM + self.features.n_extra + self.action.n_inputs

    def to_dict(self) -> dict[str, Any]:
        """The JSON content (plain data; the action with its kind's parameter only)."""
        return {**self.model_dump(mode="json"), "action": self.action.to_dict()}


def agent_file(
    *,
    env_config: Any,
    features: FeatureConfig,
    action_scale: float,
    normalize: Any,
    num_timesteps: int,
    seed: int,
    action: ActionConfig | None = None,
    algo: str = "ppo",
) -> AgentFile:
    """The ``agent.json`` of a policy trained on ``env_config``.

    ``normalize`` is the ``VecNormalize`` (or its settings) the policy was trained with: its
    ``norm_obs``, ``clip_obs`` and ``epsilon`` are recorded; ``action`` is the action
    parameterization (``None``: ``direct``); ``algo`` the algorithm that trained it.
    """
    return AgentFile(
        algo=algo,
        env_id="TwoLinkArm-v0",
        observation=list(OBS_NAMES),
        features=features,
        action_scale=float(action_scale),
        action=ActionConfig() if action is None else action,
        max_torque=(float(env_config.max_torque[0]), float(env_config.max_torque[1])),
        dt=float(env_config.dt),
        norm_obs=bool(normalize.norm_obs),
        clip_obs=float(normalize.clip_obs),
        epsilon=float(normalize.epsilon),
        num_timesteps=int(num_timesteps),
        seed=int(seed),
    )


def read_agent_file(path: Path) -> AgentFile:
    """Read and validate an ``agent.json``.

    Raises:
        ValueError: If the file is unreadable, not JSON, or not a valid agent file (the message
            names the file and the key).
    """
    where = f"agent file {str(path)!r}"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {where}: {exc}") from None
    return validate(AgentFile, data, where, error=AgentFileError)


__all__ = ["AGENT_FORMAT", "AgentFile", "AgentFileError", "agent_file", "read_agent_file"]
