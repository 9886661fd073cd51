"""Observation layout shared by the env, the controllers and the agents.

The observation is a float32 vector of length :data:`OBS_DIM`. Angles are **unwrapped** (the
thesis move is exactly π per joint); sin/cos features are provided for learning agents, and the
unwrapped angle, the reference and its derivatives for tracking controllers, so that no
controller ever needs the simulator's state. Measurement noise, when enabled, is added to the
measured ``q`` and ``dq`` before every feature (cos/sin, error) is computed from them.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import NDArray

OBS_NAMES: Final = (
    "cos_q1", "cos_q2", "sin_q1", "sin_q2",
    "q1", "q2", "dq1", "dq2",
    "qd1", "qd2", "dqd1", "dqd2", "ddqd1", "ddqd2",
    "e1", "e2",
)  # fmt: skip
"""Name of each observation entry, in order. ``e = q - qd`` (rad)."""

OBS_UNITS: Final = (
    "-", "-", "-", "-",
    "rad", "rad", "rad/s", "rad/s",
    "rad", "rad", "rad/s", "rad/s", "rad/s²", "rad/s²",
    "rad", "rad",
)  # fmt: skip
"""Unit of each observation entry."""

OBS_DIM: Final = len(OBS_NAMES)

COS_Q: Final = slice(0, 2)
SIN_Q: Final = slice(2, 4)
Q: Final = slice(4, 6)
DQ: Final = slice(6, 8)
QD: Final = slice(8, 10)
DQD: Final = slice(10, 12)
DDQD: Final = slice(12, 14)
ERROR: Final = slice(14, 16)


def observation_elements(obs, i, sin1, cos1, sin2, cos2, q1, q2, dq1, dq2, qd1, qd2, dqd1, dqd2,
                         ddqd1, ddqd2):  # fmt: skip
    """Write row ``i`` of ``obs`` (kernel formula) from the measured state and the reference.

    ``sin1 .. cos2`` are those of the measured angles ``q1, q2``; the error is ``q - qd``.
    """
    obs[i, 0] = cos1
    obs[i, 1] = cos2
    obs[i, 2] = sin1
    obs[i, 3] = sin2
    obs[i, 4] = q1
    obs[i, 5] = q2
    obs[i, 6] = dq1
    obs[i, 7] = dq2
    obs[i, 8] = qd1
    obs[i, 9] = qd2
    obs[i, 10] = dqd1
    obs[i, 11] = dqd2
    obs[i, 12] = ddqd1
    obs[i, 13] = ddqd2
    obs[i, 14] = q1 - qd1
    obs[i, 15] = q2 - qd2


def unpack(obs: NDArray[np.floating]) -> dict[str, NDArray[np.float64]]:
    """Split observation(s) of shape ``(..., OBS_DIM)`` into named float64 pairs.

    Returns:
        ``{"q", "dq", "qd", "dqd", "ddqd", "e"}``, each of shape ``(..., 2)``.

    Raises:
        ValueError: If the last axis is not :data:`OBS_DIM` long.
    """
    obs = np.asarray(obs)
    if obs.ndim < 1 or obs.shape[-1] != OBS_DIM:
        raise ValueError(f"observation must have shape (..., {OBS_DIM}), got {obs.shape}")
    obs64 = obs.astype(np.float64, copy=False)
    return {
        "q": obs64[..., Q],
        "dq": obs64[..., DQ],
        "qd": obs64[..., QD],
        "dqd": obs64[..., DQD],
        "ddqd": obs64[..., DDQD],
        "e": obs64[..., ERROR],
    }
