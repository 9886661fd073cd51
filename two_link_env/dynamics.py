r"""Lagrangian dynamics of the planar two-link arm: pure, batch-ready functions.

Model: point masses ``m1``, ``m2`` at the ends of massless links ``l1``, ``l2``; angles
from the **upward vertical**, ``q2`` relative to link 1. With ``x1 = l1 sin q1``,
``y1 = l1 cos q1``, ``x2 = x1 + l2 sin(q1+q2)``, ``y2 = y1 + l2 cos(q1+q2)``,
``PE = g (m1 y1 + m2 y2)`` and ``KE = ½ q̇ᵀ M(q) q̇``, Euler–Lagrange gives

.. math::  M(q)\,\ddot q + c(q,\dot q) + G(q) = \tau + \tau_{dist} - b\,\dot q

with

* ``M11 = (m1+m2) l1² + m2 l2² + 2 m2 l1 l2 cos q2``
* ``M12 = M21 = m2 l2² + m2 l1 l2 cos q2``,  ``M22 = m2 l2²``
* ``h = m2 l1 l2 sin q2``,  ``c = [-h (2 q̇1 q̇2 + q̇2²), +h q̇1²]``
* ``G = [-(m1+m2) g l1 sin q1 - m2 g l2 sin(q1+q2), -m2 g l2 sin(q1+q2)]``

Errors in the thesis that are **not** copied here:

1. *Joint-2 Coriolis term.* The thesis prints ``-m2 l1 l2 sin q2 · q̇1 q̇2`` (eq. 3.26 and the
   ``C`` vector after it). The Lagrangian gives ``+m2 l1 l2 sin q2 · q̇1²`` (the thesis's own
   eq. 4.27 uses this form). :func:`coriolis` implements the correct ``+h q̇1²``; the test suite
   re-derives it symbolically.
2. *Saturation function* (eq. 4.35) is printed as 0 inside the boundary layer; it is ``s/Φ``
   there (see ``baselines.smc``).
3. *SMC sign conventions* (``e = qd - q`` mixed with ``e = q - qd``, and the switching term at
   torque level): see ``baselines.smc`` for the consistent law.

Every function takes arrays with any leading batch shape (``q[..., 0]`` is joint 1) and an
:class:`~two_link_env.params.ArmParams`. The scalar "element" functions at the bottom hold the
formulas once; they are compiled by Numba for the step kernel and broadcast by NumPy here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from two_link_env.params import ArmParams, _positive
from two_link_env.trig import sincos

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# Element formulas: written once, on scalars or broadcastable arrays.
# ---------------------------------------------------------------------------------------------


def mass_matrix_elements(c2, m1, m2, l1, l2):
    """Entries ``(M11, M12, M22)`` of the symmetric inertia matrix, from ``c2 = cos q2``."""
    m22 = m2 * l2 * l2
    m12 = m22 + m2 * l1 * l2 * c2
    m11 = (m1 + m2) * l1 * l1 + m22 + 2.0 * m2 * l1 * l2 * c2
    return m11, m12, m22


def coriolis_elements(s2, dq1, dq2, m2, l1, l2):
    """Coriolis/centrifugal vector ``c = [-h (2 q̇1 q̇2 + q̇2²), +h q̇1²]``, ``h = m2 l1 l2 s2``.

    ``s2 = sin q2``.

    The ``+h q̇1²`` of joint 2 is the Lagrangian's result; the thesis's eq. 3.26 prints
    ``-h q̇1 q̇2`` there, which is wrong (thesis error 1).
    """
    h = m2 * l1 * l2 * s2
    return -h * (2.0 * dq1 * dq2 + dq2 * dq2), h * dq1 * dq1


def gravity_elements(s1, s12, m1, m2, l1, l2, g):
    """Gravity torque vector ``G(q)`` from ``s1 = sin q1`` and ``s12 = sin(q1 + q2)``.

    Angles are measured from the upward vertical.
    """
    g2 = -m2 * g * l2 * s12
    g1 = -(m1 + m2) * g * l1 * s1 + g2
    return g1, g2


def trig_elements(q1, q2):
    """``(sin q1, sin q2, cos q2, sin(q1 + q2))``: the only transcendental terms of the model.

    ``sin(q1 + q2)`` is expanded so that each angle needs one sine and one cosine, both from
    :func:`~two_link_env.trig.sincos` (libm; the step kernel compiles the vectorizable
    :func:`~two_link_env.trig.sincos_poly` in its place).
    """
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    return s1, s2, c2, s1 * c2 + c1 * s2


def mass_solve_elements(m11, m12, m22, r1, r2):
    """``M⁻¹ r`` for the symmetric ``M = [[m11, m12], [m12, m22]]``: the closed-form 2×2 inverse."""
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    return (m22 * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det


def acceleration_elements(q1, q2, dq1, dq2, tau1, tau2, m1, m2, l1, l2, g, b1, b2):
    """Joint accelerations ``q̈ = M⁻¹ (τ - c - G - b q̇)`` by the closed-form 2×2 inverse."""
    s1, s2, cos2, s12 = trig_elements(q1, q2)
    m11, m12, m22 = mass_matrix_elements(cos2, m1, m2, l1, l2)
    c1, c2 = coriolis_elements(s2, dq1, dq2, m2, l1, l2)
    g1, g2 = gravity_elements(s1, s12, m1, m2, l1, l2, g)
    r1 = tau1 - c1 - g1 - b1 * dq1
    r2 = tau2 - c2 - g2 - b2 * dq2
    return mass_solve_elements(m11, m12, m22, r1, r2)


def inverse_dynamics_elements(q1, q2, dq1, dq2, ddq1, ddq2, m1, m2, l1, l2, g, b1, b2):
    """Joint torques ``τ = M q̈ + c + G + b q̇`` (the inverse of :func:`acceleration_elements`)."""
    s1, s2, cos2, s12 = trig_elements(q1, q2)
    m11, m12, m22 = mass_matrix_elements(cos2, m1, m2, l1, l2)
    c1, c2 = coriolis_elements(s2, dq1, dq2, m2, l1, l2)
    g1, g2 = gravity_elements(s1, s12, m1, m2, l1, l2, g)
    tau1 = m11 * ddq1 + m12 * ddq2 + c1 + g1 + b1 * dq1
    tau2 = m12 * ddq1 + m22 * ddq2 + c2 + g2 + b2 * dq2
    return tau1, tau2


def energy_elements(q1, q2, dq1, dq2, m1, m2, l1, l2, g):
    """Kinetic and potential energy ``(KE, PE)`` in joules."""
    m11, m12, m22 = mass_matrix_elements(np.cos(q2), m1, m2, l1, l2)
    ke = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    y1 = l1 * np.cos(q1)
    y2 = y1 + l2 * np.cos(q1 + q2)
    pe = g * (m1 * y1 + m2 * y2)
    return ke, pe


def rk4_step_elements(q1, q2, dq1, dq2, tau1, tau2, m1, m2, l1, l2, g, b1, b2, h):
    """One classical RK4 step of size ``h`` with the torque held constant (zero-order hold)."""
    hh = 0.5 * h
    a1, a2 = acceleration_elements(q1, q2, dq1, dq2, tau1, tau2, m1, m2, l1, l2, g, b1, b2)
    k1q1, k1q2, k1d1, k1d2 = dq1, dq2, a1, a2
    x1, x2, v1, v2 = q1 + hh * k1q1, q2 + hh * k1q2, dq1 + hh * k1d1, dq2 + hh * k1d2
    a1, a2 = acceleration_elements(x1, x2, v1, v2, tau1, tau2, m1, m2, l1, l2, g, b1, b2)
    k2q1, k2q2, k2d1, k2d2 = v1, v2, a1, a2
    x1, x2, v1, v2 = q1 + hh * k2q1, q2 + hh * k2q2, dq1 + hh * k2d1, dq2 + hh * k2d2
    a1, a2 = acceleration_elements(x1, x2, v1, v2, tau1, tau2, m1, m2, l1, l2, g, b1, b2)
    k3q1, k3q2, k3d1, k3d2 = v1, v2, a1, a2
    x1, x2, v1, v2 = q1 + h * k3q1, q2 + h * k3q2, dq1 + h * k3d1, dq2 + h * k3d2
    a1, a2 = acceleration_elements(x1, x2, v1, v2, tau1, tau2, m1, m2, l1, l2, g, b1, b2)
    s = h / 6.0
    return (
        q1 + s * (k1q1 + 2.0 * (k2q1 + k3q1) + v1),
        q2 + s * (k1q2 + 2.0 * (k2q2 + k3q2) + v2),
        dq1 + s * (k1d1 + 2.0 * (k2d1 + k3d1) + a1),
        dq2 + s * (k1d2 + 2.0 * (k2d2 + k3d2) + a2),
    )


def rk4_substeps_elements(q1, q2, dq1, dq2, tau1, tau2, m1, m2, l1, l2, g, b1, b2, h, n):
    """``n`` RK4 steps of size ``h`` (:func:`rk4_step_elements`) with the torque held."""
    for _ in range(n):
        q1, q2, dq1, dq2 = rk4_step_elements(
            q1, q2, dq1, dq2, tau1, tau2, m1, m2, l1, l2, g, b1, b2, h
        )
    return q1, q2, dq1, dq2


STEP_ELEMENTS = (
    sincos,
    trig_elements,
    mass_matrix_elements,
    coriolis_elements,
    gravity_elements,
    mass_solve_elements,
    acceleration_elements,
    rk4_step_elements,
)
"""The formulas of one RK4 step, callees first: what the step kernel compiles (inlined)."""

ELEMENT_FUNCTIONS = (
    *STEP_ELEMENTS,
    inverse_dynamics_elements,
    energy_elements,
    rk4_substeps_elements,
)
"""All the scalar formulas, callees first: what :func:`two_link_env._jit.jit_family` compiles."""


# ---------------------------------------------------------------------------------------------
# Public batch API.
# ---------------------------------------------------------------------------------------------


def _split(x: ArrayLike, n: int, name: str) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise ValueError(f"{name} must have shape (..., {n}), got {arr.shape}")
    return arr


def _p(params: ArmParams):
    if not isinstance(params, ArmParams):
        raise TypeError(f"params must be ArmParams, got {type(params).__name__}")
    return params.m1, params.m2, params.l1, params.l2, params.g


def mass_matrix(q: ArrayLike, params: ArmParams) -> FloatArray:
    """Inertia matrix ``M(q)``, shape ``(..., 2, 2)``, symmetric positive definite.

    Args:
        q: Joint angles (rad), shape ``(..., 2)``.
        params: Arm parameters.
    """
    q = _split(q, 2, "q")
    m1, m2, l1, l2, _ = _p(params)
    m11, m12, m22 = mass_matrix_elements(np.cos(q[..., 1]), m1, m2, l1, l2)
    m22 = np.broadcast_to(m22, m11.shape)
    return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)


def solve_mass_matrix(q: ArrayLike, rhs: ArrayLike, params: ArmParams) -> FloatArray:
    """``M(q)⁻¹ rhs`` by the closed-form 2×2 inverse, shape ``(..., 2)``.

    Args:
        q: Joint angles (rad), shape ``(..., 2)``.
        rhs: Right-hand side (e.g. torques, N·m), shape ``(..., 2)``.
        params: Arm parameters.
    """
    q, rhs = _split(q, 2, "q"), _split(rhs, 2, "rhs")
    m1, m2, l1, l2, _ = _p(params)
    m11, m12, m22 = mass_matrix_elements(np.cos(q[..., 1]), m1, m2, l1, l2)
    x1, x2 = mass_solve_elements(m11, m12, m22, rhs[..., 0], rhs[..., 1])
    return np.stack(np.broadcast_arrays(x1, x2), -1)


def coriolis(q: ArrayLike, dq: ArrayLike, params: ArmParams) -> FloatArray:
    """Coriolis and centrifugal torques ``c(q, q̇)`` (N·m), shape ``(..., 2)``."""
    q, dq = _split(q, 2, "q"), _split(dq, 2, "dq")
    _, m2, l1, l2, _ = _p(params)
    c1, c2 = coriolis_elements(np.sin(q[..., 1]), dq[..., 0], dq[..., 1], m2, l1, l2)
    return np.stack(np.broadcast_arrays(c1, c2), -1)


def coriolis_matrix(q: ArrayLike, dq: ArrayLike, params: ArmParams) -> FloatArray:
    """Christoffel-form ``C(q, q̇)``: ``c = C q̇`` and ``Ṁ - 2C`` skew-symmetric, ``(..., 2, 2)``."""
    q, dq = _split(q, 2, "q"), _split(dq, 2, "dq")
    _, m2, l1, l2, _ = _p(params)
    h = m2 * l1 * l2 * np.sin(q[..., 1])
    dq1, dq2 = dq[..., 0], dq[..., 1]
    row1 = np.stack([-h * dq2, -h * (dq1 + dq2)], -1)
    row2 = np.stack([h * dq1, np.zeros_like(h * dq1)], -1)
    return np.stack([row1, row2], -2)


def gravity(q: ArrayLike, params: ArmParams) -> FloatArray:
    """Gravity torques ``G(q)`` (N·m), shape ``(..., 2)``."""
    q = _split(q, 2, "q")
    m1, m2, l1, l2, g = _p(params)
    s1, _, _, s12 = trig_elements(q[..., 0], q[..., 1])
    return np.stack(gravity_elements(s1, s12, m1, m2, l1, l2, g), -1)


def friction_torque(dq: ArrayLike, params: ArmParams) -> FloatArray:
    """Viscous friction torque ``-b q̇`` (N·m), shape ``(..., 2)``."""
    dq = _split(dq, 2, "dq")
    _p(params)
    return -np.asarray(params.friction) * dq


def forward_dynamics(x: ArrayLike, tau: ArrayLike, params: ArmParams) -> FloatArray:
    """State derivative ``ẋ = (q̇, q̈)`` for ``x = (q1, q2, q̇1, q̇2)``, shape ``(..., 4)``.

    Args:
        x: State (rad, rad/s), shape ``(..., 4)``.
        tau: Total joint torque including any disturbance (N·m), shape ``(..., 2)``.
        params: Arm parameters (friction included).
    """
    x, tau = _split(x, 4, "x"), _split(tau, 2, "tau")
    m1, m2, l1, l2, g = _p(params)
    b1, b2 = params.friction
    a1, a2 = acceleration_elements(
        x[..., 0], x[..., 1], x[..., 2], x[..., 3], tau[..., 0], tau[..., 1],
        m1, m2, l1, l2, g, b1, b2,
    )  # fmt: skip
    shape = np.broadcast_shapes(x.shape[:-1], tau.shape[:-1])
    out = np.empty((*shape, 4))
    out[..., 0], out[..., 1] = x[..., 2], x[..., 3]
    out[..., 2], out[..., 3] = a1, a2
    return out


def inverse_dynamics(q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, params: ArmParams) -> FloatArray:
    """Torque ``τ = M q̈ + c + G + b q̇`` that produces ``ddq`` (N·m), shape ``(..., 2)``."""
    q, dq, ddq = _split(q, 2, "q"), _split(dq, 2, "dq"), _split(ddq, 2, "ddq")
    m1, m2, l1, l2, g = _p(params)
    b1, b2 = params.friction
    tau1, tau2 = inverse_dynamics_elements(
        q[..., 0], q[..., 1], dq[..., 0], dq[..., 1], ddq[..., 0], ddq[..., 1],
        m1, m2, l1, l2, g, b1, b2,
    )  # fmt: skip
    shape = np.broadcast_shapes(q.shape, dq.shape, ddq.shape)
    out = np.empty(shape)
    out[..., 0], out[..., 1] = tau1, tau2
    return out


def energy(x: ArrayLike, params: ArmParams) -> tuple[FloatArray, FloatArray]:
    """Kinetic and potential energy (J) of state ``x``, each of shape ``x.shape[:-1]``."""
    x = _split(x, 4, "x")
    m1, m2, l1, l2, g = _p(params)
    ke, pe = energy_elements(x[..., 0], x[..., 1], x[..., 2], x[..., 3], m1, m2, l1, l2, g)
    return np.asarray(ke), np.asarray(pe)


def total_energy(x: ArrayLike, params: ArmParams) -> FloatArray:
    """``KE + PE`` (J); conserved by the continuous dynamics with ``τ = 0`` and no friction."""
    ke, pe = energy(x, params)
    return ke + pe


def rk4_step(
    x: ArrayLike, tau: ArrayLike, dt: float, params: ArmParams, substeps: int = 1
) -> FloatArray:
    """Advance the state by ``dt`` with ``substeps`` RK4 steps, torque held (zero-order hold).

    This is the integrator the environment uses (same formulas, compiled there).

    Args:
        x: State, shape ``(..., 4)``.
        tau: Torque held over the interval (N·m), shape ``(..., 2)``.
        dt: Interval (s), > 0.
        params: Arm parameters.
        substeps: Number of equal RK4 steps, >= 1.
    """
    dt = _positive("dt", dt)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    x, tau = _split(x, 4, "x"), _split(tau, 2, "tau")
    m1, m2, l1, l2, g = _p(params)
    b1, b2 = params.friction
    q1, q2, dq1, dq2 = rk4_substeps_elements(
        x[..., 0], x[..., 1], x[..., 2], x[..., 3], tau[..., 0], tau[..., 1],
        m1, m2, l1, l2, g, b1, b2, dt / substeps, int(substeps),
    )  # fmt: skip
    return np.stack(np.broadcast_arrays(q1, q2, dq1, dq2), -1)
