"""The one place where normalized actions and joint torques are converted.

The env's action space is ``Box(-1, 1, (2,))`` (what stable-baselines3's checker and PPO want);
inside the env an action ``a`` becomes the torque ``clip(a, -1, 1) * max_torque`` (N·m, per
joint). Classical controllers think in N·m and return ``torque_to_action(tau, max_torque)``,
which saturates at the limit exactly as the env would.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def action_to_torque_elements(action, max_torque):
    """Clip a normalized action to [-1, 1] and scale it to N·m (scalar or array formula)."""
    return np.minimum(np.maximum(action, -1.0), 1.0) * max_torque


def action_to_torque(action: ArrayLike, max_torque: ArrayLike) -> NDArray[np.float64]:
    """Torque (N·m) applied by the env for ``action``; out-of-range actions are clipped.

    Args:
        action: Normalized action(s), shape ``(..., 2)``.
        max_torque: Per-joint torque limit (N·m), shape ``(2,)`` or broadcastable.
    """
    return action_to_torque_elements(np.asarray(action, float), np.asarray(max_torque, float))


def torque_to_action(torque: ArrayLike, max_torque: ArrayLike) -> NDArray[np.float32]:
    """Normalized float32 action that makes the env apply ``torque`` (saturated at the limit).

    Args:
        torque: Desired joint torque(s) (N·m), shape ``(..., 2)``.
        max_torque: Per-joint torque limit (N·m), > 0.
    """
    a = np.asarray(torque, float) / np.asarray(max_torque, float)
    return np.clip(a, -1.0, 1.0).astype(np.float32)
