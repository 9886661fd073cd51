r"""The optimal control problem that every MPC here solves, and its validated settings.

Every control period an MPC solves, for the measured state ``x0 = (q, q̇)``,

.. code-block:: text

    min  Σ_{k<N} h [ e_kᵀ W_q e_k + ė_kᵀ W_v ė_k + (τ_k - τr_k)ᵀ R (τ_k - τr_k) ]
         + w_T (e_Nᵀ W_q e_N + ė_Nᵀ W_v ė_N)
    s.t. x_0 = x0,   x_{k+1} = RK4(x_k, τ_k, h)   (the nominal model, k = 0..N-1)
         -τ_max <= τ_k <= τ_max                   (hard torque limits)

over ``N`` intervals of ``h = horizon / N`` (``rk4_steps`` RK4 steps each), with
``e_k = q_k - qd(t_k)``, ``ė_k = q̇_k - q̇d(t_k)``, the reference extrapolated from the
observation's ``qd, q̇d, q̈d`` with ``q̈d`` held (exact for a set point), and ``τr_k`` the
nominal inverse dynamics on the reference, so that holding the target costs no effort. The
first torque ``τ_0`` is applied for one period ``dt``; then the problem is solved again.

:class:`MPCCost` holds these settings; each solver's gains class adds its own options
(:class:`baselines.mpc.MPCGains` for the iLQR of ``mpc``,
:class:`baselines.mpc_ipopt.IpoptMPCGains` for the IPOPT reference ``mpc-ipopt``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.base import Pair, non_negative_pair, positive_pair
from two_link_env.params import _positive


def positive_int(name: str, value: Any, low: int = 1) -> int:
    """Validate an integer ``>= low`` (not a bool), naming ``name`` and the range."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True, slots=True)
class MPCCost:
    """Horizon and weights of the MPC problem (validated).

    Attributes:
        horizon: Prediction horizon (s), > 0 and at least one control period.
        intervals: Number of intervals ``N``, >= 1 (``h = horizon / N``).
        rk4_steps: RK4 steps per interval, >= 1.
        position_weight: ``W_q`` per joint (1/(rad²·s)), >= 0.
        velocity_weight: ``W_v`` per joint (1/(rad²/s²·s)), >= 0.
        torque_weight: ``R`` per joint (1/(N²·m²·s)), > 0.
        terminal_weight: ``w_T`` (s), >= 0: the terminal cost is ``w_T`` times the stage
            tracking cost.
    """

    horizon: float = 0.3
    intervals: int = 15
    rk4_steps: int = 1
    position_weight: Pair = (1000.0, 1000.0)
    velocity_weight: Pair = (10.0, 10.0)
    torque_weight: Pair = (1e-3, 1e-3)
    terminal_weight: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizon", _positive("horizon", self.horizon))
        for name in ("intervals", "rk4_steps"):
            object.__setattr__(self, name, positive_int(name, getattr(self, name)))
        for name in ("position_weight", "velocity_weight"):
            object.__setattr__(self, name, non_negative_pair(name, getattr(self, name)))
        object.__setattr__(
            self, "torque_weight", positive_pair("torque_weight", self.torque_weight)
        )
        weight = non_negative_pair("terminal_weight", self.terminal_weight)[0]
        object.__setattr__(self, "terminal_weight", weight)

    @property
    def interval(self) -> float:
        """The interval ``h = horizon / intervals`` (s)."""
        return self.horizon / self.intervals

    def check_period(self, dt: float) -> None:
        """Raise ``ValueError`` unless the horizon covers at least one control period ``dt``."""
        if self.horizon < dt:
            raise ValueError(
                f"horizon must be at least one control period dt={dt} s, got {self.horizon}"
            )
