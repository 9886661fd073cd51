r"""Computed-torque PD control (the thesis's literature-review CTC), a third reference.

With ``e = q - qd`` and ``ė = q̇ - q̇d``::

    τ = M̂(q) [q̈d - Kd ė - Kp e] + ĉ(q, q̇) + Ĝ(q) + b̂ q̇

computed as ``inverse_dynamics(q, q̇, q̈d - Kd ė - Kp e, nominal)``. With an exact model the
loop is linear and decoupled, ``ë + Kd ė + Kp e = 0`` per joint. The default gains
(:data:`CTC_GAINS`) place both poles at ``-ωn`` with ``ωn = 4`` rad/s (critically damped,
``Kp = ωn²``, ``Kd = 2 ωn``): the same rate as the sliding surface ``λ = 4`` of the thesis's
SMC, so the two model-based laws are compared at equal bandwidth. The thesis gives no CTC gains.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import Controller, FloatArray, Pair, non_negative_pair
from two_link_env.dynamics import inverse_dynamics
from two_link_env.params import ArmParams


@dataclass(frozen=True, slots=True)
class CTCGains:
    """Computed-torque PD gains (validated; a scalar applies to both joints).

    Attributes:
        kp: Position gain (1/s²), >= 0.
        kd: Velocity gain (1/s), >= 0.
    """

    kp: Pair = (16.0, 16.0)
    kd: Pair = (8.0, 8.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", non_negative_pair("kp", self.kp))
        object.__setattr__(self, "kd", non_negative_pair("kd", self.kd))


CTC_GAINS = CTCGains()
"""Default gains: critically damped at ``ωn = 4`` rad/s (not from the thesis)."""


class ComputedTorque(Controller):
    """Computed-torque PD tracking controller (memoryless); see the module docstring."""

    memory_size: ClassVar[int] = 0

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: CTCGains = CTC_GAINS,
    ) -> None:
        """Build the controller.

        Args:
            dt: Control period (s), > 0.
            max_torque: Per-joint torque limit (N·m), > 0.
            nominal: The controller's model.
            gains: The PD gains.

        Raises:
            TypeError: If ``gains`` is not :class:`CTCGains`.
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        if not isinstance(gains, CTCGains):
            raise TypeError(f"gains must be CTCGains, got {type(gains).__name__}")
        self.gains = gains
        self._kp, self._kd = np.array(gains.kp), np.array(gains.kd)

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        de = obs["dq"] - obs["dqd"]
        v = obs["ddqd"] - self._kd * de - self._kp * obs["e"]
        return inverse_dynamics(obs["q"], obs["dq"], v, self.nominal), memory

    def __repr__(self) -> str:
        return f"ComputedTorque(gains={self.gains}, dt={self.dt})"
