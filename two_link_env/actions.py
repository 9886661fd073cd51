"""The one place where normalized actions and joint torques are converted.

The env's action space is ``Box(-1, 1, (2,))`` (what stable-baselines3's checker and PPO want);
inside the env an action ``a`` becomes the torque ``clip(a, -1, 1) * max_torque`` (N·m, per
joint). Classical controllers think in N·m and return ``torque_to_action(tau, max_torque)``,
which saturates at the limit exactly as the env would.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

ACTION_KINDS: Final = "fiu"
"""NumPy dtype kinds an action may have: float, signed and unsigned int. Strings, bytes,
complex, bool and object arrays are refused (NumPy would convert most of them silently)."""


def as_actions(
    action: Any,
    shape: tuple[int, ...],
    *,
    name: str = "action",
    stepped: NDArray[np.bool_] | None = None,
    check_finite: bool = True,
) -> NDArray[np.floating | np.integer]:
    """Validate normalized action(s): the one check of every env's ``step``.

    Cheap enough for the vector env's batch: one dtype test, one shape test and one vectorized
    finiteness test, no copy. Finite values outside [-1, 1] are accepted (the env clips them).

    Args:
        action: The action(s): an array (or array-like) of real numbers of shape ``shape``.
        shape: The required shape: ``(2,)`` for one arm, ``(N, 2)`` for a batch.
        name: The argument's name in error messages.
        stepped: Rows whose actions must be finite (a vector env's arms that are being reset
            may send anything real); ``None``: every row.
        check_finite: ``False`` leaves the NaN/inf test to the caller (the single env: the
            compiled step refuses them before it changes anything, with the same message).

    Returns:
        The actions, ready to be copied into a float64 buffer: ``action`` itself if it is an
        array (a long double one is converted, so that out-of-range values show up as inf).

    Raises:
        TypeError: If ``action`` is not an array of real numbers (the message names its dtype).
        ValueError: If it has the wrong shape, or a stepped action is NaN or infinite.
    """
    if not isinstance(action, np.ndarray):
        try:
            action = np.asarray(action)
        except (TypeError, ValueError):  # ragged or unconvertible sequences
            raise TypeError(
                f"{name} must be a numeric array of shape {shape}, got {type(action).__name__} "
                f"{action!r}"
            ) from None
    dtype = action.dtype
    if dtype.kind not in ACTION_KINDS:
        raise TypeError(
            f"{name} must be a numeric array of shape {shape} with a float or int dtype, got an "
            f"array of dtype {dtype}"
        )
    if action.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {action.shape}")
    if dtype.itemsize > 8 and dtype.kind == "f":  # long double: too large values become inf
        with np.errstate(over="ignore"):
            action = action.astype(np.float64)
    if (
        check_finite
        and not np.isfinite(action).all()
        and (stepped is None or not np.isfinite(action[stepped]).all())
    ):
        raise ValueError(f"{name} must be finite (no NaN or inf); got {action.tolist()}")
    return action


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
