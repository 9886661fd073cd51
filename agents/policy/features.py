"""The observation features a policy sees besides the env's observation (``features``).

One description, used by the experiment config (its ``features`` section, applied to every
training arm) and by ``agent.json`` (applied again when the agent acts).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from agents.schema import Positive, StrictModel
from two_link_env.observation import DQ, DQD, ERROR


class FeatureConfig(StrictModel):
    """Extra observation features computed from the env's observation (policy input only).

    Normalized angle errors of 0.02 rad are tiny next to errors of several radians, so a policy
    sees them poorly; ``tanh(e / s)`` for a few scales ``s`` zooms in on the target.

    Attributes:
        error_scales: Scales (rad) of the ``tanh(e / s)`` features, two per scale.
        velocity_scales: Scales (rad/s) of the ``tanh((dq - dqd) / s)`` features.
    """

    error_scales: tuple[Positive, ...] = Field(default=(), strict=False)
    velocity_scales: tuple[Positive, ...] = Field(default=(), strict=False)

    @property
    def n_extra(self) -> int:
        """Number of features added to the env's observation."""
        return 2 * (len(self.error_scales) + len(self.velocity_scales))

    def to_dict(self) -> dict[str, list[float]]:
        """Plain data (the scales as lists)."""
        return {
            "error_scales": list(self.error_scales),
            "velocity_scales": list(self.velocity_scales),
        }

    def apply(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Append the features to observations of shape ``(..., OBS_DIM)`` (float32)."""
        obs = np.asarray(obs, dtype=np.float32)
        if self.n_extra == 0:
            return obs
        e = obs[..., ERROR].astype(np.float64)
        de = (obs[..., DQ] - obs[..., DQD]).astype(np.float64)
        extra = [np.tanh(e / s) for s in self.error_scales]
        extra += [np.tanh(de / s) for s in self.velocity_scales]
        return np.concatenate([obs, *(x.astype(np.float32) for x in extra)], axis=-1)


__all__ = ["FeatureConfig"]
