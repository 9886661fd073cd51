r"""Nonlinear MPC for a batch of arms at once (``mpc``): control-limited iLQR in Numba.

The controller solves the problem of :mod:`baselines.mpc_cost` (the same cost, model and torque
limits as the IPOPT reference ``mpc-ipopt``, :mod:`baselines.mpc_ipopt`) for every arm of a
batch in one compiled call (:func:`baselines.mpc_solver.solve_arms`): single shooting with
iLQR, the Gauss–Newton Riccati pass on the analytic Jacobians of the RK4 step
(:func:`two_link_env.dynamics.linearize_step`'s element functions), each stage's box QP solved
exactly (control-limited DDP, Tassa et al. 2014), and a backtracking forward pass. The plan
respects the torque limits by construction: every input is clamped into the box.

Real-time iteration
-------------------

Every control period the previous plan, shifted by ``dt`` (linear interpolation, the last torque
held), is the warm start, and the solver runs at most ``iterations`` iLQR iterations from it
(``cold_iterations`` at an episode's first step, from the reference's holding torque, clipped).
It stops early when the predicted decrease falls below ``tol`` (relative). One iteration per
step (the default) is the real-time iteration of Diehl et al. (2005): the optimum moves little
in one control period, so the plan tracks it, and the closed loop stays within a fraction of a
percent of IPOPT's solved to convergence every step (tested within 2 %). Run to convergence
(``cold_iterations=100``), the solver reaches IPOPT's optimum (tested: cost within 1 %).

Fallback
--------

A step **falls back** when the solver has no usable plan: the rollout of the warm start is not
finite (the prediction diverged), or no iteration could lower the cost while the plan was not
converged. The arm then applies the warm start's first torque (the previous plan's torque at the
current time; at a cold start the reference's holding torque, clipped) and keeps that plan. Every
fallback is counted in the arm's memory (``fallbacks``, read by :meth:`solver_counts`; the
evaluation engine reports it per episode). The torque is always finite and within the limits.

The actuator
------------

The controller models the actuator that carries its command to the joints
(:class:`~two_link_env.actuators.Actuator`, the env's own description; ``actuator=`` of the
constructor, and ``baselines.make`` passes the env's), as a practitioner's MPC would:

* **Transport delay** (``delay`` control periods). A command is planned for the state the arm
  will be in when it arrives: the controller keeps the commands it has sent but the joints have
  not yet received, predicts the arm's state through them with its nominal model from the
  measurement, and plans from that state and the reference at that time. An episode starts
  with no command in flight (the joints get zero torque until the first one arrives).
* **Motor lag and rate limit** (``time_constant`` T, ``rate_limit`` R). The joint torques join
  the state, ``x = (q, q̇, τ)``, the command is the bounded input, and each interval's RK4 sees
  the exact solution of ``τ̇ = clip((u - τ) / T, -R, R)`` at its stages
  (:mod:`baselines.mpc_model`). The joint torques are not measured: the controller keeps its
  own record of them, advanced every period by the same exact solution under the command that
  reached the joints (:meth:`ModelPredictiveController.joint_torque_estimate`). With the
  actuator's true settings that record *is* the joint torque (to rounding; tested), so the
  prediction through delay and lag is exact up to the arm's own model error and RK4's.

A drawn setting (a ``hardware-random`` lag of U(10, 40) ms) is modelled by the geometric
centre of its range (:func:`~baselines.mpc_model.model_actuator`). The sensor (encoder
quantization, a filtered difference velocity) is not modelled: the measurement is taken as the
state.

Memory per arm (the policy's ``state``): :data:`MEMORY_FIELDS`, then the plan ``N × 2``, then
the commands in flight ``delay × 2`` (oldest first), then, with a lagged actuator, the record
of the joint torques (2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Final

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import Controller, FloatArray
from baselines.mpc_cost import MPCCost, positive_int
from baselines.mpc_model import IDEAL_ACTUATOR, is_lagged, model_actuator, model_row
from baselines.mpc_solver import ACTUATED_SOLVER, SOLVER, STATUS_FALLBACK
from two_link_env.actuators import Actuator
from two_link_env.params import ArmParams, _positive

MEMORY_FIELDS: Final = ("has_plan", "solves", "fallbacks", "iterations")
"""Named leading entries of each arm's memory (counts of the current episode); the plan
follows."""


@dataclass(frozen=True, slots=True)
class MPCGains(MPCCost):
    """The MPC problem (:class:`~baselines.mpc_cost.MPCCost`) and the iLQR's budget (validated).

    Attributes:
        iterations: iLQR iterations per control step from the previous plan, >= 1.
        cold_iterations: iLQR iterations at an episode's first step, >= 1.
        line_search: Step halvings tried per iteration (``α = 1, ½, ...``), >= 0.
        tol: Convergence tolerance on the predicted decrease relative to ``1 + cost``, > 0.
    """

    iterations: int = 1
    cold_iterations: int = 30
    line_search: int = 10
    tol: float = 1e-9

    def __post_init__(self) -> None:
        MPCCost.__post_init__(self)
        for name in ("iterations", "cold_iterations"):
            object.__setattr__(self, name, positive_int(name, getattr(self, name)))
        object.__setattr__(self, "line_search", positive_int("line_search", self.line_search, 0))
        object.__setattr__(self, "tol", _positive("tol", self.tol))


MPC_GAINS = MPCGains()
"""Default settings: the reference's problem (0.3 s in 15 intervals of 20 ms), one iteration per
step from the previous plan (the real-time iteration), thirty at an episode's start."""


class ModelPredictiveController(Controller):
    """Batched nonlinear MPC by control-limited iLQR; see the module docstring.

    Attributes:
        gains: The settings.
        actuator: The modelled actuator (fixed settings).
        delay: Its transport delay (control periods).
        lagged: Whether the joint torques are states of the model (a lag or a rate limit).
        interval: The interval ``h`` (s).
    """

    memory_size: ClassVar[int] = 0  # set per instance (it depends on the number of intervals)

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: MPCGains = MPC_GAINS,
        actuator: Actuator = IDEAL_ACTUATOR,
    ) -> None:
        """Validate the settings and prepare the solver's arrays.

        Args:
            dt: Control period (s), > 0.
            max_torque: Per-joint torque limit (N·m), > 0: the hard bound of the plan.
            nominal: The controller's model of the arm: the plan's dynamics.
            gains: Horizon, weights and iteration budget.
            actuator: The controller's model of the actuator (see "The actuator" in the module
                docstring); drawn settings are modelled by their ranges' geometric centres.

        Raises:
            TypeError: If ``gains`` is not :class:`MPCGains` or ``actuator`` not an
                :class:`~two_link_env.actuators.Actuator`.
            ValueError: If the horizon is shorter than one control period.
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        if not isinstance(gains, MPCGains):
            raise TypeError(f"gains must be MPCGains, got {type(gains).__name__}")
        gains.check_period(self.dt)
        self.gains = gains
        self.actuator = model_actuator(actuator)
        self.delay = self.actuator.delay
        self.lagged = is_lagged(self.actuator)
        self._solver = ACTUATED_SOLVER if self.lagged else SOLVER
        self.interval = gains.interval
        self._model = model_row(nominal, self.actuator)
        weights = [*gains.position_weight, *gains.velocity_weight]
        self._weights = np.array([*weights, 0.0, 0.0] if self.lagged else weights)
        self._torque_weights = np.array(gains.torque_weight)
        self._plan_start = len(MEMORY_FIELDS)
        self._pending_start = self._plan_start + 2 * gains.intervals
        self._torque_start = self._pending_start + 2 * self.delay
        size = self._torque_start + (2 if self.lagged else 0)
        self.memory_size = size  # type: ignore[misc]
        step = self.interval / gains.rk4_steps
        self._period_substeps = max(1, math.ceil(self.dt / step - 1e-9))
        """RK4 steps per control period when the model predicts over one (at most ``h``'s)."""

    # -- what a subclass changes ---------------------------------------------------------------

    def _model_torque(self, x: FloatArray, memory: FloatArray) -> FloatArray:
        """Torque ``(N, 2)`` the prediction adds at the joints (none here).

        Called before the solve with the model's states at the measurement (the measured
        ``(q, q̇)``, and the joint torques where the model has them); a subclass may update its
        part of ``memory`` in place.
        """
        del memory
        return np.zeros((x.shape[0], 2))

    def _after_solve(self, x: FloatArray, applied: FloatArray, memory: FloatArray) -> None:
        """Called after the solve with the model's states at the measurement.

        ``applied`` is the command that reaches the actuator over the coming period: the one
        sent now, or with a delay the one sent ``delay`` periods ago. Nothing here.
        """

    # -- the law -------------------------------------------------------------------------------

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        rows = memory.shape[0]
        n = self.gains.intervals
        parts = [obs["q"], obs["dq"]]
        if self.lagged:
            parts.append(memory[:, self._torque_start : self._torque_start + 2])
        x0 = np.ascontiguousarray(np.concatenate(parts, axis=1))
        refs = np.ascontiguousarray(np.concatenate([obs["qd"], obs["dqd"], obs["ddqd"]], axis=1))
        dist = np.ascontiguousarray(self._model_torque(x0, memory), dtype=np.float64)
        queue_end = self._pending_start + 2 * self.delay
        pending = memory[:, self._pending_start : queue_end].reshape(rows, self.delay, 2).copy()
        start = x0
        if self.delay:
            start = np.empty_like(x0)
            self._solver.predict_through_delay(
                x0, pending, dist, self._model, self.dt, self._period_substeps, start
            )
        plans = memory[:, self._plan_start : self._pending_start].reshape(rows, n, 2).copy()
        has_plan = memory[:, 0].copy()
        tau = np.empty((rows, 2))
        status = np.empty(rows, dtype=np.int64)
        iters = np.empty(rows, dtype=np.int64)
        g = self.gains
        self._solver.solve_arms(
            start, refs, self.delay * self.dt, dist, plans, has_plan, self._model, self.interval,
            g.rk4_steps, self._weights, self._torque_weights, g.terminal_weight,
            -self._max_torque, self._max_torque, self.dt / self.interval, g.iterations,
            g.cold_iterations, g.line_search, g.tol, tau, status, iters,
        )  # fmt: skip
        memory[:, self._plan_start : self._pending_start] = plans.reshape(rows, 2 * n)
        memory[:, 0] = has_plan
        memory[:, 1] += 1.0
        memory[:, 2] += status == STATUS_FALLBACK
        memory[:, 3] += iters
        applied = tau
        if self.delay:  # the oldest command reaches the joint now; the new one joins the queue
            applied = pending[:, 0].copy()
            queue = np.concatenate([pending[:, 1:], tau[:, None]], axis=1)
            memory[:, self._pending_start : queue_end] = queue.reshape(rows, 2 * self.delay)
        self._after_solve(x0, applied, memory)
        if self.lagged:
            taus = np.empty((rows, 2))
            self._solver.advance_actuators(x0[:, 4:6], applied, self._model, self.dt, taus)
            memory[:, self._torque_start : self._torque_start + 2] = taus
        return tau, memory

    # -- memory --------------------------------------------------------------------------------

    def solver_counts(self, state: ArrayLike | None = None) -> dict[str, FloatArray]:
        """Solves, fallbacks and iLQR iterations of the current episode per arm.

        Args:
            state: A policy state (``(memory_size,)`` or ``(N, memory_size)``); ``None`` reads
                the stored memory.

        Returns:
            ``{"solves", "fallbacks", "iterations"}``, each of shape ``state.shape[:-1]``
            (integers as floats).

        Raises:
            ValueError: If ``state`` has the wrong last dimension.
        """
        memory = self._memory if state is None else np.asarray(state, dtype=np.float64)
        if memory is None:
            return {k: np.zeros(0) for k in MEMORY_FIELDS[1:]}
        if memory.shape[-1] != self.memory_size:
            raise ValueError(f"state must have shape (..., {self.memory_size}), got {memory.shape}")
        return {k: memory[..., i].copy() for i, k in enumerate(MEMORY_FIELDS) if i > 0}

    def joint_torque_estimate(self, state: ArrayLike | None = None) -> FloatArray:
        """The controller's record of the joint torques ``(..., 2)`` (N·m).

        The torques at the next measurement: the end of the period the last command was sent
        in (the env's ``info["tau"]`` of that step).

        Raises:
            ValueError: Without a lagged actuator in the model (the joint torque is then the
                command that arrives), before the first call, or for a state of the wrong size.
        """
        if not self.lagged:
            raise ValueError("no joint torque record: the modelled actuator has no lag or limit")
        memory = self._memory if state is None else np.asarray(state, dtype=np.float64)
        if memory is None:
            raise ValueError("no joint torque record yet: call predict first")
        if memory.shape[-1] != self.memory_size:
            raise ValueError(f"state must have shape (..., {self.memory_size}), got {memory.shape}")
        return memory[..., self._torque_start : self._torque_start + 2].copy()

    def plan(self, state: ArrayLike | None = None) -> FloatArray:
        """The stored plans ``(..., N, 2)`` (N·m), from ``state`` or the memory."""
        memory = self._memory if state is None else np.asarray(state, dtype=np.float64)
        if memory is None:
            raise ValueError("no plan yet: call predict first")
        n = self.gains.intervals
        plans = memory[..., self._plan_start : self._pending_start]
        return plans.reshape(*plans.shape[:-1], n, 2).copy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(gains={self.gains}, actuator={self.actuator}, dt={self.dt})"
