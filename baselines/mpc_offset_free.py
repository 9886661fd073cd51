r"""Offset-free nonlinear MPC (``mpc-of``): ``mpc`` with an input-disturbance observer.

A model that is wrong (a heavier payload, friction it does not know) or a constant torque
acting on the arm leaves plain MPC with a steady-state error: its plan holds the *model* on
the target, not the arm. The practitioner's remedy (Muske & Badgwell 2002; Pannocchia &
Rawlings 2003) is to add a disturbance to the model that an observer estimates from what the
model failed to predict, and to plan with it.

The model here is the nominal arm with a constant torque ``d`` added at the joints,
``x_{k+1} = F(x_k, τ_k + d)`` (with a lagged actuator in the model, ``d`` is added to the lagged
joint torque, not to the command: a load torque or friction acts on the joint). Every control
period the observer compares the measured joint velocities with those the model predicted over
the last period from the last measurement and the command that reached the actuator,
``v - v̂``, and updates

.. code-block:: text

    d ← d + L · B_v⁻¹ (v - v̂),    L = 1 - exp(-dt / T_o)

where ``B_v = ∂v̂/∂d`` is the velocity block of the step's Jacobian with respect to a torque
held over it (the element functions of :func:`~two_link_env.dynamics.linearize_step`, compiled
in :func:`baselines.mpc_solver.update_disturbances`): ``B_v⁻¹ (v - v̂)`` is the constant torque that
would have explained the whole prediction error, and ``L`` spreads the correction over the
observer's time constant ``T_o``. The MPC then plans with ``d`` in the model and in the
reference torque (``τr = ID(ref) - d``, the command that holds the disturbed model on the
target).

Why the offset goes: at a steady state the prediction error is zero, so the disturbed model
holds the arm where it is with the torque applied; the plan from a state at rest off the target
would move it, so the applied torque would change — hence a steady state with a constant torque
can only sit on the target. The hard torque limits apply to the command ``τ``; while they bind,
no controller removes an offset.

The observer's speed is a robustness choice. A model error that is not a constant torque makes
``d`` follow the motion: with the plant ten times heavier than the model (``thesis-heavy``) the
estimate cancels about 90 % of every command, a step later, and a fast observer turns that into
an oscillation. Measured on the default comparison's scenarios (one episode of the thesis
scenarios, 50 of the random ones): ``T_o = 0.05 s`` fails ``thesis-heavy`` with a torque
variation of 2·10⁴ N·m/s, ``T_o = 0.5 s`` (the default) settles it (IAE 3.9 rad·s against
plain ``mpc``'s 5.8, which does not settle) at the price of 2-3 % more IAE on ``random-masses``
and ``random-disturbance`` and a slower removal of offsets (seconds, not tenths).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import FloatArray
from baselines.mpc import ModelPredictiveController, MPCGains
from baselines.mpc_model import IDEAL_ACTUATOR
from two_link_env.actuators import Actuator
from two_link_env.params import ArmParams, _positive

OBSERVER_FIELDS: Final = ("has_previous", "d1", "d2", "u1", "u2", "q1", "q2", "dq1", "dq2")
"""The observer's part of each arm's memory, after the MPC's: the estimate ``d`` (N·m), the
command that reached the actuator over the last period and the model's state at its start
(followed by its joint torques ``tau1``, ``tau2`` when the model's actuator is lagged)."""


@dataclass(frozen=True, slots=True)
class OffsetFreeMPCGains(MPCGains):
    """:class:`~baselines.mpc.MPCGains` and the observer's time constant (validated).

    Attributes:
        observer_time_constant: ``T_o`` (s), > 0: how fast the disturbance estimate follows
            the prediction error (``L = 1 - exp(-dt / T_o)`` per control period).
    """

    observer_time_constant: float = 0.5

    def __post_init__(self) -> None:
        MPCGains.__post_init__(self)
        value = _positive("observer_time_constant", self.observer_time_constant)
        object.__setattr__(self, "observer_time_constant", value)


OFFSET_FREE_MPC_GAINS = OffsetFreeMPCGains()
"""Default settings: ``mpc``'s, and an observer time constant of 0.5 s (see the module docstring
for why not faster)."""


class OffsetFreeMPC(ModelPredictiveController):
    """``mpc`` planning with an estimated input disturbance; see the module docstring.

    Memory per arm: the MPC's (:data:`baselines.mpc.MEMORY_FIELDS`, the plan, the commands in
    flight, the joint torque record), then :data:`OBSERVER_FIELDS` (and the joint torques with a
    lagged actuator). :meth:`disturbance_estimate` reads ``d``.
    """

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: OffsetFreeMPCGains = OFFSET_FREE_MPC_GAINS,
        actuator: Actuator = IDEAL_ACTUATOR,
    ) -> None:
        """Validate the settings and prepare the solver's arrays.

        Args:
            dt: Control period (s), > 0.
            max_torque: Per-joint torque limit (N·m), > 0: the hard bound of the plan.
            nominal: The controller's model: the plan's and the observer's dynamics.
            gains: Horizon, weights, iteration budget and observer time constant.
            actuator: The controller's model of the actuator, as for ``mpc`` (the observer
                predicts through it, under the command that reached the actuator).

        Raises:
            TypeError: If ``gains`` is not :class:`OffsetFreeMPCGains` or ``actuator`` not an
                :class:`~two_link_env.actuators.Actuator`.
            ValueError: If the horizon is shorter than one control period.
        """
        if not isinstance(gains, OffsetFreeMPCGains):
            raise TypeError(f"gains must be OffsetFreeMPCGains, got {type(gains).__name__}")
        super().__init__(
            dt=dt, max_torque=max_torque, nominal=nominal, gains=gains, actuator=actuator
        )
        self._observer_start = self.memory_size
        size = self._observer_start + len(OBSERVER_FIELDS) + (2 if self.lagged else 0)
        self.memory_size = size  # type: ignore[misc]
        self._gain = 1.0 - math.exp(-self.dt / gains.observer_time_constant)

    def _model_torque(self, x: FloatArray, memory: FloatArray) -> FloatArray:
        o = self._observer_start
        self._solver.update_disturbances(
            memory, o, x, self._model, self.dt, self._period_substeps, self._gain
        )
        return memory[:, o + 1 : o + 3].copy()

    def _after_solve(self, x: FloatArray, applied: FloatArray, memory: FloatArray) -> None:
        o = self._observer_start
        memory[:, o] = 1.0
        memory[:, o + 3 : o + 5] = applied
        memory[:, o + 5 : o + 5 + x.shape[1]] = x

    def disturbance_estimate(self, state: ArrayLike | None = None) -> FloatArray:
        """The observer's estimate ``d`` (N·m), ``(..., 2)``, from ``state`` or the memory.

        Raises:
            ValueError: Before the first call, or for a state of the wrong size.
        """
        memory = self._memory if state is None else np.asarray(state, dtype=np.float64)
        if memory is None:
            raise ValueError("no estimate yet: call predict first")
        if memory.shape[-1] != self.memory_size:
            raise ValueError(f"state must have shape (..., {self.memory_size}), got {memory.shape}")
        o = self._observer_start
        return memory[..., o + 1 : o + 3].copy()
