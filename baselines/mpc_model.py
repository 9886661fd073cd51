r"""The MPCs' prediction model: one shooting interval of the nominal arm and its actuator.

The model has two forms, told apart by the size of the state (:func:`state_size`):

* **Ideal actuator** (the default): the state is ``x = (q1, q2, q̇1, q̇2)`` and the input ``u``
  is the joint torque, held over the interval: ``n`` classical RK4 steps of the nominal arm
  (:func:`~two_link_env.dynamics.rk4_substeps_jacobian_elements` with its Jacobians,
  :func:`~two_link_env.dynamics.rk4_substeps_elements` without, to the same bits).
* **First-order motor lag with a rate limit**: the joint torques join the state,
  ``x = (q1, q2, q̇1, q̇2, τ1, τ2)``, and the input is the *command* ``u``, held over the
  interval. The joint torque follows ``τ̇ = clip((u - τ) / T, -R, R)`` from the interval's
  ``τ``; its exact solution (:func:`~two_link_env.actuators.actuator_torque_elements`, the
  env's own formula) is evaluated at every RK4 stage time, as the env's integrator does, and
  ``τ' = τ(h)`` is the next state's torque.

In both, a torque ``d`` (a disturbance estimate) and the moving joints' Coulomb friction
``-c sign(q̇)`` (taken at the interval's start and held, like the input) are added to the joint
torque at every stage (:func:`model_torque`).

**The lag's Jacobian.** In each of its regimes the exact solution can be written
``τ(t) = u - (u - τ0) g`` with ``g`` its own derivative with respect to ``τ0``, so that
``∂τ/∂τ0 = g`` and ``∂τ/∂u = 1 - g`` (:func:`lag_elements`): ``g = e^(-t/T)`` on the
exponential, ``g = 1`` on a rate-limited ramp (``u`` does not matter yet), ``g = e^(-(t - t_s)/T)``
after a ramp that ended at ``t_s = (|u - τ0| - R T) / R`` (differentiating ``t_s`` gives the same
form), and without a lag (``T = 0``) ``g = 1`` on the ramp and 0 once the command is reached.
The interval's Jacobian is forward-mode differentiation through the RK4 stages with respect to
``z = (q, q̇, τ0, u)`` (:func:`actuated_step_jacobian_elements`), rows of eight entries.

A model row (:data:`MODEL_SIZE` entries) holds ``a1 .. a5, b1, b2, c1, c2, T1, T2, R1, R2``: the
base parameters, viscous and Coulomb friction, the lag's time constants (s) and the rate limits
(N·m/s, ``inf`` for none).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Final, cast

import numpy as np

from two_link_env.actuators import Actuator, actuator_torque_elements, lagged_torque_elements
from two_link_env.dynamics import (
    acceleration_elements,
    acceleration_jacobian_elements,
    base_parameters,
    rk4_substeps_elements,
    rk4_substeps_jacobian_elements,
)
from two_link_env.params import ArmParams, UniformAbsolute, UniformScale

NX: Final = 4
"""State size of the model with an ideal actuator ``(q1, q2, q̇1, q̇2)``."""
NX_ACTUATED: Final = 6
"""State size of the model with a lagged actuator ``(q1, q2, q̇1, q̇2, τ1, τ2)``."""
NU: Final = 2
"""Input size: joint torques (ideal actuator) or commands (lagged)."""

MODEL_SIZE: Final = 13
"""Entries of a model row: ``a1 .. a5, b1, b2, c1, c2, T1, T2, R1, R2``."""

IDEAL_ACTUATOR: Final = Actuator()
"""The actuator a model assumes unless told otherwise: no delay, no lag, no rate limit."""


# -- the controllers' model of the actuator ---------------------------------------------------


Setting = float | UniformAbsolute | UniformScale
"""A per-joint actuator setting: fixed, or drawn per episode."""


def _centre(value: Setting) -> float:
    """A fixed value for a per-joint actuator setting: itself, or a drawn one's geometric centre."""
    if isinstance(value, (UniformAbsolute, UniformScale)):  # a scale is relative to 1 here
        return math.sqrt(value.low * value.high)
    return float(value)


def model_actuator(actuator: Actuator) -> Actuator:
    """The fixed actuator a controller models for ``actuator``, which may be drawn per episode.

    A fixed setting is kept. A drawn time constant or rate limit is modelled by the geometric
    centre ``√(low · high)`` of its range: the value whose ratio to either end is the same, so
    that the worst relative error of the model over the range is smallest (for the
    ``hardware-random`` actuators, 10-40 ms and 2500-10 000 N·m/s, that is 20 ms and
    5000 N·m/s, the ``hardware`` arm's, each at most a factor of 2 off).

    Raises:
        TypeError: If ``actuator`` is not an :class:`~two_link_env.actuators.Actuator`.
    """
    if not isinstance(actuator, Actuator):
        raise TypeError(f"actuator must be an Actuator, got {type(actuator).__name__}")
    lag = cast("tuple[Setting, Setting]", actuator.time_constant)  # pairs after validation
    rate = cast("tuple[Setting, Setting] | None", actuator.rate_limit)
    return replace(
        actuator,
        time_constant=(_centre(lag[0]), _centre(lag[1])),
        rate_limit=None if rate is None else (_centre(rate[0]), _centre(rate[1])),
    )


def is_lagged(actuator: Actuator) -> bool:
    """Whether the joint torque is a state of ``actuator`` (a lag or a rate limit on a joint)."""
    return actuator.time_constant != (0.0, 0.0) or actuator.rate_limit is not None


def model_row(params: ArmParams, actuator: Actuator = IDEAL_ACTUATOR) -> np.ndarray:
    """The model row of ``params`` and ``actuator`` (drawn settings: :func:`model_actuator`)."""
    actuator = model_actuator(actuator)
    lag = cast("tuple[float, float]", actuator.time_constant)
    rate = cast("tuple[float, float] | None", actuator.rate_limit) or (math.inf, math.inf)
    row = np.array([*base_parameters(params), *params.friction, *params.coulomb, *lag, *rate])
    if row.size != MODEL_SIZE:  # pragma: no cover - a layout change must touch both
        raise AssertionError("model row layout out of date")
    return row


# -- scalar formulas (compiled by baselines.mpc_solver) ----------------------------------------


def state_size():
    """The model's state size, :data:`NX` (ideal actuator).

    Every function of the model and the solver takes the state's size from here, so that the
    compiler sees a constant; the solver is compiled a second time with
    :func:`actuated_state_size` in its place for the lagged model.
    """
    return NX


def actuated_state_size():
    """:data:`NX_ACTUATED`: :func:`state_size` of the lagged model."""
    return NX_ACTUATED


def model_torque(u1, u2, dq1, dq2, d1, d2, c1, c2):
    """Torque the prediction model applies: input plus ``d`` minus the moving joints' Coulomb.

    The Coulomb torque ``-c sign(q̇)`` is taken at the start of each interval and held over it
    (like the input), so the interval's Jacobians are those of the smooth model
    (:func:`~two_link_env.dynamics.linearize` treats it the same way: zero derivative away from
    ``q̇ = 0``).
    """
    return u1 + d1 - c1 * np.sign(dq1), u2 + d2 - c2 * np.sign(dq2)


def lag_elements(tau0, u, time_constant, rate_limit, t):
    """``(τ(t), g)``: the lagged joint torque ``t`` after ``tau0`` under ``u``, and ``∂τ/∂τ0``.

    ``τ`` is :func:`~two_link_env.actuators.actuator_torque_elements`'s (the env's bits, with
    its ``e^(-t/T)`` computed once for both); ``∂τ/∂u = 1 - g`` (see the module docstring).
    """
    ad = abs(u - tau0)
    if time_constant == 0.0:
        tau = lagged_torque_elements(tau0, u, time_constant, rate_limit, t, 0.0)
        g = 0.0 if (rate_limit == np.inf or ad <= rate_limit * t) else 1.0
        return tau, g
    decay = np.exp(-t / time_constant)
    tau = lagged_torque_elements(tau0, u, time_constant, rate_limit, t, decay)
    band = rate_limit * time_constant  # inf without a rate limit
    if ad <= band:
        return tau, decay
    t_switch = (ad - band) / rate_limit
    return tau, (1.0 if t <= t_switch else np.exp(-(t - t_switch) / time_constant))


def actuated_step_elements(q1, q2, dq1, dq2, ts1, ts2, tm1, tm2, te1, te2,
                           a1, a2, a3, a4, a5, b1, b2, h):  # fmt: skip
    """One RK4 step of size ``h`` with the joint torques given at its start, middle and end."""
    hh = 0.5 * h
    k1d1, k1d2 = acceleration_elements(q1, q2, dq1, dq2, ts1, ts2, a1, a2, a3, a4, a5, b1, b2)
    x1, x2, v1, v2 = q1 + hh * dq1, q2 + hh * dq2, dq1 + hh * k1d1, dq2 + hh * k1d2
    a_1, a_2 = acceleration_elements(x1, x2, v1, v2, tm1, tm2, a1, a2, a3, a4, a5, b1, b2)
    k2q1, k2q2, k2d1, k2d2 = v1, v2, a_1, a_2
    x1, x2, v1, v2 = q1 + hh * k2q1, q2 + hh * k2q2, dq1 + hh * k2d1, dq2 + hh * k2d2
    a_1, a_2 = acceleration_elements(x1, x2, v1, v2, tm1, tm2, a1, a2, a3, a4, a5, b1, b2)
    k3q1, k3q2, k3d1, k3d2 = v1, v2, a_1, a_2
    x1, x2, v1, v2 = q1 + h * k3q1, q2 + h * k3q2, dq1 + h * k3d1, dq2 + h * k3d2
    a_1, a_2 = acceleration_elements(x1, x2, v1, v2, te1, te2, a1, a2, a3, a4, a5, b1, b2)
    s = h / 6.0
    return (
        q1 + s * (dq1 + 2.0 * (k2q1 + k3q1) + v1),
        q2 + s * (dq2 + 2.0 * (k2q2 + k3q2) + v2),
        dq1 + s * (k1d1 + 2.0 * (k2d1 + k3d1) + a_1),
        dq2 + s * (k1d2 + 2.0 * (k2d2 + k3d2) + a_2),
    )


def _chain(j, p0, p1, p2, p3, g1, g2):
    """A stage's acceleration row over ``z = (q, q̇, τ0, u)`` (eight entries).

    ``j`` is :func:`~two_link_env.dynamics.acceleration_jacobian_elements`'s row with respect to
    ``(x, τ)`` at the stage, ``p_m`` the rows of the stage's state and ``g_j`` the stage torque's
    ``∂τ_j/∂τ0_j`` (``∂τ_j/∂u_j = 1 - g_j``).
    """
    j0, j1, j2, j3, j4, j5 = j[0], j[1], j[2], j[3], j[4], j[5]
    return (
        j0 * p0[0] + j1 * p1[0] + j2 * p2[0] + j3 * p3[0],
        j0 * p0[1] + j1 * p1[1] + j2 * p2[1] + j3 * p3[1],
        j0 * p0[2] + j1 * p1[2] + j2 * p2[2] + j3 * p3[2],
        j0 * p0[3] + j1 * p1[3] + j2 * p2[3] + j3 * p3[3],
        j0 * p0[4] + j1 * p1[4] + j2 * p2[4] + j3 * p3[4] + j4 * g1,
        j0 * p0[5] + j1 * p1[5] + j2 * p2[5] + j3 * p3[5] + j5 * g2,
        j0 * p0[6] + j1 * p1[6] + j2 * p2[6] + j3 * p3[6] + j4 * (1.0 - g1),
        j0 * p0[7] + j1 * p1[7] + j2 * p2[7] + j3 * p3[7] + j5 * (1.0 - g2),
    )


def _axpy(e, c, d):
    """``e + c d`` for rows ``e``, ``d`` of eight entries."""
    return (
        e[0] + c * d[0], e[1] + c * d[1], e[2] + c * d[2], e[3] + c * d[3],
        e[4] + c * d[4], e[5] + c * d[5], e[6] + c * d[6], e[7] + c * d[7],
    )  # fmt: skip


def _rk4(e, s, d1, d2, d3, d4):
    """``e + s (d1 + 2 (d2 + d3) + d4)`` for rows of eight entries."""
    return (
        e[0] + s * (d1[0] + 2.0 * (d2[0] + d3[0]) + d4[0]),
        e[1] + s * (d1[1] + 2.0 * (d2[1] + d3[1]) + d4[1]),
        e[2] + s * (d1[2] + 2.0 * (d2[2] + d3[2]) + d4[2]),
        e[3] + s * (d1[3] + 2.0 * (d2[3] + d3[3]) + d4[3]),
        e[4] + s * (d1[4] + 2.0 * (d2[4] + d3[4]) + d4[4]),
        e[5] + s * (d1[5] + 2.0 * (d2[5] + d3[5]) + d4[5]),
        e[6] + s * (d1[6] + 2.0 * (d2[6] + d3[6]) + d4[6]),
        e[7] + s * (d1[7] + 2.0 * (d2[7] + d3[7]) + d4[7]),
    )


def actuated_step_jacobian_elements(q1, q2, dq1, dq2, p, ts1, ts2, tm1, tm2, te1, te2,
                                    gs1, gs2, gm1, gm2, ge1, ge2, a1, a2, a3, a4, a5, b1, b2,
                                    h):  # fmt: skip
    """:func:`actuated_step_elements` (same bits) and the step's rows over ``z``.

    ``p`` holds the four rows ``∂(q, q̇)/∂z`` at the step's start (unit rows at an interval's
    start); ``g`` the stage torques' ``∂τ/∂τ0`` at the start, middle and end. Returns the new
    state and its four rows.
    """
    hh = 0.5 * h
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        q1, q2, dq1, dq2, ts1, ts2, a1, a2, a3, a4, a5, b1, b2
    )
    k1d1, k1d2 = a_1, a_2
    p0, p1, p2, p3 = p
    d1 = (p2, p3, _chain(j1, p0, p1, p2, p3, gs1, gs2), _chain(j2, p0, p1, p2, p3, gs1, gs2))
    x1, x2, v1, v2 = q1 + hh * dq1, q2 + hh * dq2, dq1 + hh * k1d1, dq2 + hh * k1d2
    r = (_axpy(p0, hh, d1[0]), _axpy(p1, hh, d1[1]), _axpy(p2, hh, d1[2]), _axpy(p3, hh, d1[3]))
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        x1, x2, v1, v2, tm1, tm2, a1, a2, a3, a4, a5, b1, b2
    )
    k2q1, k2q2, k2d1, k2d2 = v1, v2, a_1, a_2
    d2 = (r[2], r[3], _chain(j1, r[0], r[1], r[2], r[3], gm1, gm2),
          _chain(j2, r[0], r[1], r[2], r[3], gm1, gm2))  # fmt: skip
    x1, x2, v1, v2 = q1 + hh * k2q1, q2 + hh * k2q2, dq1 + hh * k2d1, dq2 + hh * k2d2
    r = (_axpy(p0, hh, d2[0]), _axpy(p1, hh, d2[1]), _axpy(p2, hh, d2[2]), _axpy(p3, hh, d2[3]))
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        x1, x2, v1, v2, tm1, tm2, a1, a2, a3, a4, a5, b1, b2
    )
    k3q1, k3q2, k3d1, k3d2 = v1, v2, a_1, a_2
    d3 = (r[2], r[3], _chain(j1, r[0], r[1], r[2], r[3], gm1, gm2),
          _chain(j2, r[0], r[1], r[2], r[3], gm1, gm2))  # fmt: skip
    x1, x2, v1, v2 = q1 + h * k3q1, q2 + h * k3q2, dq1 + h * k3d1, dq2 + h * k3d2
    r = (_axpy(p0, h, d3[0]), _axpy(p1, h, d3[1]), _axpy(p2, h, d3[2]), _axpy(p3, h, d3[3]))
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        x1, x2, v1, v2, te1, te2, a1, a2, a3, a4, a5, b1, b2
    )
    d4 = (r[2], r[3], _chain(j1, r[0], r[1], r[2], r[3], ge1, ge2),
          _chain(j2, r[0], r[1], r[2], r[3], ge1, ge2))  # fmt: skip
    s = h / 6.0
    rows = (
        _rk4(p0, s, d1[0], d2[0], d3[0], d4[0]),
        _rk4(p1, s, d1[1], d2[1], d3[1], d4[1]),
        _rk4(p2, s, d1[2], d2[2], d3[2], d4[2]),
        _rk4(p3, s, d1[3], d2[3], d3[3], d4[3]),
    )
    return (
        q1 + s * (dq1 + 2.0 * (k2q1 + k3q1) + v1),
        q2 + s * (dq2 + 2.0 * (k2q2 + k3q2) + v2),
        dq1 + s * (k1d1 + 2.0 * (k2d1 + k3d1) + a_1),
        dq2 + s * (k1d2 + 2.0 * (k2d2 + k3d2) + a_2),
        rows,
    )


def stage_torques(x, u, d, model, t):
    """The model's joint torques at time ``t`` of an interval, and their ``∂τ/∂τ0``.

    Lagged state ``x`` (six entries): :func:`lag_elements` from ``x``'s torques, plus ``d`` and
    the Coulomb torque of :func:`model_torque`. Returns ``(τ1, τ2, g1, g2)``.
    """
    tau1, g1 = lag_elements(x[4], u[0], model[9], model[11], t)
    tau2, g2 = lag_elements(x[5], u[1], model[10], model[12], t)
    t1, t2 = model_torque(tau1, tau2, x[2], x[3], d[0], d[1], model[7], model[8])
    return t1, t2, g1, g2


def actuated_interval_next(x, u, d, model, h, n, out):
    """:func:`interval_next` of the lagged model (state of six entries)."""
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    ts1, ts2, _, _ = stage_torques(x, u, d, model, 0.0)
    for i in range(n):
        tm1, tm2, _, _ = stage_torques(x, u, d, model, (i + 0.5) * h)
        te1, te2, _, _ = stage_torques(x, u, d, model, (i + 1) * h)
        q1, q2, dq1, dq2 = actuated_step_elements(
            q1, q2, dq1, dq2, ts1, ts2, tm1, tm2, te1, te2,
            model[0], model[1], model[2], model[3], model[4], model[5], model[6], h,
        )  # fmt: skip
        ts1, ts2 = te1, te2
    tau1 = actuator_torque_elements(x[4], u[0], model[9], model[11], n * h)
    tau2 = actuator_torque_elements(x[5], u[1], model[10], model[12], n * h)
    out[0], out[1], out[2], out[3], out[4], out[5] = q1, q2, dq1, dq2, tau1, tau2


_UNIT_ROWS: Final = (
    (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
)


def actuated_interval_linearized(x, u, d, model, h, n, out, a, b):
    """:func:`interval_linearized` of the lagged model: ``a`` (6, 6), ``b`` (6, 2)."""
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    rows = _UNIT_ROWS
    ts1, ts2, gs1, gs2 = stage_torques(x, u, d, model, 0.0)
    for i in range(n):
        tm1, tm2, gm1, gm2 = stage_torques(x, u, d, model, (i + 0.5) * h)
        te1, te2, ge1, ge2 = stage_torques(x, u, d, model, (i + 1) * h)
        q1, q2, dq1, dq2, rows = actuated_step_jacobian_elements(
            q1, q2, dq1, dq2, rows, ts1, ts2, tm1, tm2, te1, te2, gs1, gs2, gm1, gm2, ge1, ge2,
            model[0], model[1], model[2], model[3], model[4], model[5], model[6], h,
        )  # fmt: skip
        ts1, ts2, gs1, gs2 = te1, te2, ge1, ge2
    tau1, g1 = lag_elements(x[4], u[0], model[9], model[11], n * h)
    tau2, g2 = lag_elements(x[5], u[1], model[10], model[12], n * h)
    out[0], out[1], out[2], out[3], out[4], out[5] = q1, q2, dq1, dq2, tau1, tau2
    for i in range(NX):
        row = rows[i]
        a[i, 0], a[i, 1], a[i, 2], a[i, 3] = row[0], row[1], row[2], row[3]
        a[i, 4], a[i, 5], b[i, 0], b[i, 1] = row[4], row[5], row[6], row[7]
    for i in range(NX, NX_ACTUATED):
        for j in range(NX_ACTUATED):
            a[i, j] = 0.0
        b[i, 0], b[i, 1] = 0.0, 0.0
    a[4, 4], b[4, 0] = g1, 1.0 - g1
    a[5, 5], b[5, 1] = g2, 1.0 - g2


def interval_next(x, u, d, model, h, n, out):
    """``out = F(x, u + d)``: one shooting interval of ``n`` RK4 steps of size ``h``.

    The lagged model where :func:`state_size` is :data:`NX_ACTUATED`, else the ideal one.
    ``out`` may be ``x`` itself (the state is read before it is written).
    """
    if state_size() == NX_ACTUATED:
        actuated_interval_next(x, u, d, model, h, n, out)
        return
    t1, t2 = model_torque(u[0], u[1], x[2], x[3], d[0], d[1], model[7], model[8])
    out[0], out[1], out[2], out[3] = rk4_substeps_elements(
        x[0], x[1], x[2], x[3], t1, t2,
        model[0], model[1], model[2], model[3], model[4], model[5], model[6], h, n,
    )  # fmt: skip


def interval_linearized(x, u, d, model, h, n, out, a, b):
    """:func:`interval_next` (same bits) and its Jacobians ``a = ∂F/∂x``, ``b = ∂F/∂u``."""
    if state_size() == NX_ACTUATED:
        actuated_interval_linearized(x, u, d, model, h, n, out, a, b)
        return
    t1, t2 = model_torque(u[0], u[1], x[2], x[3], d[0], d[1], model[7], model[8])
    out[0], out[1], out[2], out[3], rows = rk4_substeps_jacobian_elements(
        x[0], x[1], x[2], x[3], t1, t2,
        model[0], model[1], model[2], model[3], model[4], model[5], model[6], h, n,
    )  # fmt: skip
    for i in range(NX):
        row = rows[i]
        a[i, 0], a[i, 1], a[i, 2], a[i, 3] = row[0], row[1], row[2], row[3]
        b[i, 0], b[i, 1] = row[4], row[5]


def advance_actuators(taus, commands, model, dt, out):
    """The joint torques ``out`` (A, 2) ``dt`` after ``taus`` under held ``commands`` (A, 2).

    The lag's exact solution (:func:`~two_link_env.actuators.actuator_torque_elements`), as the
    env computes a joint torque at the end of a control period.
    """
    for i in range(taus.shape[0]):
        for j in range(NU):
            out[i, j] = actuator_torque_elements(
                taus[i, j], commands[i, j], model[9 + j], model[11 + j], dt
            )


MODEL_FUNCTIONS: Final = (
    state_size,
    model_torque,
    lag_elements,
    actuated_step_elements,
    _chain,
    _axpy,
    _rk4,
    actuated_step_jacobian_elements,
    stage_torques,
    actuated_interval_next,
    actuated_interval_linearized,
    interval_next,
    interval_linearized,
    advance_actuators,
)
"""The model's scalar formulas, callees first (:mod:`baselines.mpc_solver` compiles them over
the arm's and the actuator's element functions)."""
