"""Forward kinematics of the arm: elbow and tip positions, and the tip Jacobian (pure, batched)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from two_link_env.params import ArmParams


def _q(q: ArrayLike) -> NDArray[np.float64]:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim < 1 or q.shape[-1] != 2:
        raise ValueError(f"q must have shape (..., 2), got {q.shape}")
    return q


def elbow_position(q: ArrayLike, params: ArmParams) -> NDArray[np.float64]:
    """Position ``(x1, y1)`` (m) of the elbow mass; ``y`` points up, angles from the vertical."""
    q = _q(q)
    return np.stack([params.l1 * np.sin(q[..., 0]), params.l1 * np.cos(q[..., 0])], -1)


def tip_position(q: ArrayLike, params: ArmParams) -> NDArray[np.float64]:
    """Position ``(x2, y2)`` (m) of the tip mass."""
    q = _q(q)
    a = q[..., 0] + q[..., 1]
    elbow = elbow_position(q, params)
    return elbow + np.stack([params.l2 * np.sin(a), params.l2 * np.cos(a)], -1)


def tip_jacobian(q: ArrayLike, params: ArmParams) -> NDArray[np.float64]:
    """Jacobian ``∂(x2, y2)/∂(q1, q2)``, shape ``(..., 2, 2)``."""
    q = _q(q)
    a = q[..., 0] + q[..., 1]
    c1, s1, ca, sa = np.cos(q[..., 0]), np.sin(q[..., 0]), np.cos(a), np.sin(a)
    l1, l2 = params.l1, params.l2
    row_x = np.stack([l1 * c1 + l2 * ca, l2 * ca], -1)
    row_y = np.stack([-l1 * s1 - l2 * sa, -l2 * sa], -1)
    return np.stack([row_x, row_y], -2)
