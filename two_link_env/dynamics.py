r"""Lagrangian dynamics of the planar two-link arm: pure, batch-ready functions.

Model: link ``i`` has mass ``mi``, length ``li``, its centre of mass at ``lci`` from joint ``i``
along the link and inertia ``Ii`` about that centre (:class:`~two_link_env.params.ArmParams`;
the default ``lc = l``, ``I = 0`` is the thesis's point mass at the tip). Angles are measured
from the **upward vertical**, ``q2`` relative to link 1. Euler–Lagrange gives

.. math::  M(q)\,\ddot q + c(q,\dot q) + G(q) = \tau + \tau_{dist} - b\,\dot q - \tau_{c}

with

* ``M11 = m1 lc1² + I1 + m2 (l1² + lc2² + 2 l1 lc2 cos q2) + I2``
* ``M12 = M21 = m2 (lc2² + l1 lc2 cos q2) + I2``,  ``M22 = m2 lc2² + I2``
* ``h = m2 l1 lc2 sin q2``,  ``c = [-h (2 q̇1 q̇2 + q̇2²), +h q̇1²]``
* ``G = [-(m1 lc1 + m2 l1) g sin q1 - m2 lc2 g sin(q1+q2), -m2 lc2 g sin(q1+q2)]``

and ``τ_c`` the Coulomb friction (``c sign(q̇)`` while a joint moves; at rest whatever holds it,
up to ``±c``; see :func:`joint_accelerations`). All of ``M``, ``c`` and ``G`` are linear in the
five **base parameters** (:func:`base_parameters`)

* ``a1 = m1 lc1² + I1 + m2 l1²``, ``a2 = m2 lc2² + I2``, ``a3 = m2 l1 lc2``,
* ``a4 = (m1 lc1 + m2 l1) g``, ``a5 = m2 lc2 g``,

so that ``M11 = a1 + a2 + 2 a3 cos q2``, ``M12 = a2 + a3 cos q2``, ``M22 = a2``,
``h = a3 sin q2`` and ``G = [-a4 sin q1 - a5 sin(q1+q2), -a5 sin(q1+q2)]``. The formulas below
take the base parameters; they are the same numbers the adaptive controller estimates.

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

from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from two_link_env.params import ArmParams, _positive
from two_link_env.trig import sincos

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# Element formulas: written once, on scalars or broadcastable arrays.
# ---------------------------------------------------------------------------------------------


def mass_matrix_elements(c2, a1, a2, a3):
    """Entries ``(M11, M12, M22)`` of the symmetric inertia matrix, from ``c2 = cos q2``."""
    m12 = a2 + a3 * c2
    m11 = a1 + a2 + 2.0 * a3 * c2
    return m11, m12, a2


def coriolis_elements(s2, dq1, dq2, a3):
    """Coriolis/centrifugal vector ``c = [-h (2 q̇1 q̇2 + q̇2²), +h q̇1²]``, ``h = a3 s2``.

    ``s2 = sin q2`` and ``a3 = m2 l1 lc2``.

    The ``+h q̇1²`` of joint 2 is the Lagrangian's result; the thesis's eq. 3.26 prints
    ``-h q̇1 q̇2`` there, which is wrong (thesis error 1).
    """
    h = a3 * s2
    return -h * (2.0 * dq1 * dq2 + dq2 * dq2), h * dq1 * dq1


def gravity_elements(s1, s12, a4, a5):
    """Gravity torque vector ``G(q)`` from ``s1 = sin q1`` and ``s12 = sin(q1 + q2)``.

    Angles are measured from the upward vertical; ``a4 = (m1 lc1 + m2 l1) g``, ``a5 = m2 lc2 g``.
    """
    g2 = -a5 * s12
    g1 = -a4 * s1 + g2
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


def smooth_torque_elements(q1, q2, dq1, dq2, tau1, tau2, a3, a4, a5, b1, b2, s1, s2, s12):
    """``r = τ - c - G - b q̇``: every torque on the joints except Coulomb friction."""
    c1, c2 = coriolis_elements(s2, dq1, dq2, a3)
    g1, g2 = gravity_elements(s1, s12, a4, a5)
    return tau1 - c1 - g1 - b1 * dq1, tau2 - c2 - g2 - b2 * dq2


def acceleration_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2):
    """Joint accelerations ``q̈ = M⁻¹ (τ - c - G - b q̇)`` by the closed-form 2×2 inverse."""
    s1, s2, cos2, s12 = trig_elements(q1, q2)
    m11, m12, m22 = mass_matrix_elements(cos2, a1, a2, a3)
    r1, r2 = smooth_torque_elements(q1, q2, dq1, dq2, tau1, tau2, a3, a4, a5, b1, b2, s1, s2, s12)
    return mass_solve_elements(m11, m12, m22, r1, r2)


def _clamp(x, lo, hi):
    return min(max(x, lo), hi)


def _adjugate_form(m11, m12, m22, u1, u2):
    """``det(M) · uᵀ M⁻¹ u``: the objective of :func:`coulomb_mode_elements` up to ``2 / det``."""
    return m22 * u1 * u1 - 2.0 * m12 * u1 * u2 + m11 * u2 * u2


def coulomb_mode_elements(m11, m12, m22, r1, r2, dq1, dq2, cf1, cf2):
    """Coulomb torques ``(f1, f2)`` and stick flags ``(stuck1, stuck2)`` (1.0 or 0.0).

    A moving joint gets ``f = -c sign(q̇)``. For the joints at rest (``q̇`` exactly 0) ``f`` is
    the minimizer of ``(r + f)ᵀ M⁻¹ (r + f)`` over the box ``|f_j| <= c_j`` (the moving joints'
    ``f`` fixed): Gauss's principle of least constraint with the friction bounds. A joint at rest
    whose ``f_j`` is strictly inside its bounds keeps ``q̈_j = 0`` (it sticks); one at a bound
    breaks away against it. The box minimum is the unconstrained ``f = -r`` if that fits, else on
    an edge: one coordinate at a bound and the other at its clamped optimum; the four edge
    candidates are compared by the objective.

    ``r`` is every torque but Coulomb friction (:func:`smooth_torque_elements`), ``M`` the
    inertia matrix, ``cf`` the Coulomb levels (N·m).
    """
    lo1 = -cf1 if dq1 == 0.0 else (-cf1 if dq1 > 0.0 else cf1)
    hi1 = cf1 if dq1 == 0.0 else lo1
    lo2 = -cf2 if dq2 == 0.0 else (-cf2 if dq2 > 0.0 else cf2)
    hi2 = cf2 if dq2 == 0.0 else lo2
    # unconstrained: both joints held
    f1, f2 = -r1, -r2
    inside = (lo1 <= f1) & (f1 <= hi1) & (lo2 <= f2) & (f2 <= hi2)
    # edges: f1 at a bound, f2 optimal given f1 (and the reverse)
    best = np.inf
    b1, b2 = f1, f2
    for e in range(4):
        if e < 2:
            g1 = lo1 if e == 0 else hi1
            g2 = _clamp(-r2 + m12 / m11 * (r1 + g1), lo2, hi2)
        else:
            g2 = lo2 if e == 2 else hi2
            g1 = _clamp(-r1 + m12 / m22 * (r2 + g2), lo1, hi1)
        value = _adjugate_form(m11, m12, m22, r1 + g1, r2 + g2)
        take = value < best
        best = value if take else best
        b1 = g1 if take else b1
        b2 = g2 if take else b2
    f1 = f1 if inside else b1
    f2 = f2 if inside else b2
    stuck1 = 1.0 if (dq1 == 0.0) & (lo1 < f1) & (f1 < hi1) else 0.0
    stuck2 = 1.0 if (dq2 == 0.0) & (lo2 < f2) & (f2 < hi2) else 0.0
    return f1, f2, stuck1, stuck2


def constrained_acceleration_elements(m11, m12, m22, r1, r2, stuck1, stuck2):
    """``q̈`` from ``M q̈ = r`` with the stuck joints held (``q̈_j = 0``, 1.0 in ``stuck_j``).

    One joint held leaves the other's own row: ``q̈_o = r_o / M_oo``; both held, ``q̈ = 0``.
    ``r`` includes the Coulomb torque of the moving joints.
    """
    return held_acceleration_elements(m11, m12, m22, r1, r2, stuck1, stuck2, 1.0 / m11, 1.0 / m22)


def held_acceleration_elements(m11, m12, m22, r1, r2, stuck1, stuck2, inv_m11, inv_m22):
    """:func:`constrained_acceleration_elements` given ``1 / M11`` and ``1 / M22``."""
    a1, a2 = mass_solve_elements(m11, m12, m22, r1, r2)
    b1 = 0.0 if stuck1 != 0.0 else (r1 * inv_m11 if stuck2 != 0.0 else a1)
    b2 = 0.0 if stuck2 != 0.0 else (r2 * inv_m22 if stuck1 != 0.0 else a2)
    return b1, b2


def inverse_dynamics_elements(q1, q2, dq1, dq2, ddq1, ddq2, a1, a2, a3, a4, a5, b1, b2):
    """Joint torques ``τ = M q̈ + c + G + b q̇`` (the inverse of :func:`acceleration_elements`)."""
    s1, s2, cos2, s12 = trig_elements(q1, q2)
    m11, m12, m22 = mass_matrix_elements(cos2, a1, a2, a3)
    c1, c2 = coriolis_elements(s2, dq1, dq2, a3)
    g1, g2 = gravity_elements(s1, s12, a4, a5)
    tau1 = m11 * ddq1 + m12 * ddq2 + c1 + g1 + b1 * dq1
    tau2 = m12 * ddq1 + m22 * ddq2 + c2 + g2 + b2 * dq2
    return tau1, tau2


def energy_elements(q1, q2, dq1, dq2, a1, a2, a3, a4, a5):
    """Kinetic and potential energy ``(KE, PE)`` in joules.

    ``PE = a4 cos q1 + a5 cos(q1 + q2)`` is ``g`` times the heights of the two centres of mass,
    weighted by their masses (zero at joint 1's height).
    """
    m11, m12, m22 = mass_matrix_elements(np.cos(q2), a1, a2, a3)
    ke = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    pe = a4 * np.cos(q1) + a5 * np.cos(q1 + q2)
    return ke, pe


def rk4_stages_elements(q1, q2, dq1, dq2, k1d1, k1d2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h):
    """Stages 2-4 of a classical RK4 step of size ``h`` from the first stage's ``q̈``.

    Returns the new state and the fourth stage's slope ``(v1, v2, q̈1, q̈2)``; with the
    derivative at the new state (the next step's first stage, when the torque is the same) the
    pair gives the step's embedded error estimate (see :func:`rk4_error_elements`).
    """
    hh = 0.5 * h
    x1, x2, v1, v2 = q1 + hh * dq1, q2 + hh * dq2, dq1 + hh * k1d1, dq2 + hh * k1d2
    a_1, a_2 = acceleration_elements(x1, x2, v1, v2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2)
    k2q1, k2q2, k2d1, k2d2 = v1, v2, a_1, a_2
    x1, x2, v1, v2 = q1 + hh * k2q1, q2 + hh * k2q2, dq1 + hh * k2d1, dq2 + hh * k2d2
    a_1, a_2 = acceleration_elements(x1, x2, v1, v2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2)
    k3q1, k3q2, k3d1, k3d2 = v1, v2, a_1, a_2
    x1, x2, v1, v2 = q1 + h * k3q1, q2 + h * k3q2, dq1 + h * k3d1, dq2 + h * k3d2
    a_1, a_2 = acceleration_elements(x1, x2, v1, v2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2)
    s = h / 6.0
    return (
        q1 + s * (dq1 + 2.0 * (k2q1 + k3q1) + v1),
        q2 + s * (dq2 + 2.0 * (k2q2 + k3q2) + v2),
        dq1 + s * (k1d1 + 2.0 * (k2d1 + k3d1) + a_1),
        dq2 + s * (k1d2 + 2.0 * (k2d2 + k3d2) + a_2),
        v1,
        v2,
        a_1,
        a_2,
    )


def rk4_estimated_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h):
    """One RK4 step: the new state and its angle error estimate (:func:`rk4_error_elements`).

    The angle part of the embedded estimate needs only the step's own stages: the derivative
    of the angle at the new state is the new velocity.
    """
    k1d1, k1d2 = acceleration_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2)
    y = rk4_stages_elements(q1, q2, dq1, dq2, k1d1, k1d2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h)
    return y[0], y[1], y[2], y[3], h / 6.0 * max(abs(y[4] - y[2]), abs(y[5] - y[3]))


def rk4_step_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h):
    """One classical RK4 step of size ``h`` with the torque held constant (zero-order hold)."""
    k1d1, k1d2 = acceleration_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2)
    y = rk4_stages_elements(q1, q2, dq1, dq2, k1d1, k1d2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h)
    return y[0], y[1], y[2], y[3]


def rk4_error_elements(h, v1, v2, a_1, a_2, dq1, dq2, k1d1, k1d2):
    """The embedded error estimate of an RK4 step: ``(h/6) |k4 - f(y_new)|``, per kind.

    The third-order solution ``y + h (k1 + 2 k2 + 2 k3 + f(y_new)) / 6`` (its order conditions
    hold with ``c = (0, ½, ½, 1, 1)``) differs from RK4's by ``h (k4 - f(y_new)) / 6``, so that
    difference estimates the local error of the third-order companion, an upper estimate of
    RK4's own. ``f(y_new)`` is the derivative at the step's end, which the next step computes
    anyway as its first stage (first same as last): the estimate costs no evaluation of the
    model. Returns ``(angle error (rad), velocity error (rad/s))``, the larger joint of each.
    """
    s = h / 6.0
    return s * max(abs(v1 - dq1), abs(v2 - dq2)), s * max(abs(a_1 - k1d1), abs(a_2 - k1d2))


def rk4_substeps_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h, n):
    """``n`` RK4 steps of size ``h`` (:func:`rk4_step_elements`) with the torque held."""
    for _ in range(n):
        q1, q2, dq1, dq2 = rk4_step_elements(
            q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h
        )
    return q1, q2, dq1, dq2


STEP_ELEMENTS = (
    sincos,
    trig_elements,
    mass_matrix_elements,
    coriolis_elements,
    gravity_elements,
    mass_solve_elements,
    smooth_torque_elements,
    acceleration_elements,
    rk4_stages_elements,
    rk4_estimated_elements,
    rk4_step_elements,
    rk4_error_elements,
)
"""The formulas of one RK4 step, callees first: what the step kernel compiles (inlined)."""

PLANT_ELEMENTS = (
    _clamp,
    _adjugate_form,
    coulomb_mode_elements,
    held_acceleration_elements,
    constrained_acceleration_elements,
)
"""The stick-slip formulas, callees first: compiled for the kernel's full path."""

ELEMENT_FUNCTIONS = (
    *STEP_ELEMENTS,
    *PLANT_ELEMENTS,
    inverse_dynamics_elements,
    energy_elements,
    rk4_substeps_elements,
)
"""All the scalar formulas, callees first: what :func:`two_link_env._jit.jit_family` compiles."""


# ---------------------------------------------------------------------------------------------
# Public batch API.
# ---------------------------------------------------------------------------------------------


BASE_PARAMETER_NAMES: Final = ("a1", "a2", "a3", "a4", "a5")
"""Names of :func:`base_parameters`, in order."""


def base_parameters(params: ArmParams) -> tuple[float, float, float, float, float]:
    """The five base parameters ``(a1, ..., a5)`` in which ``M``, ``c`` and ``G`` are linear.

    ``a1 = m1 lc1² + I1 + m2 l1²``, ``a2 = m2 lc2² + I2``, ``a3 = m2 l1 lc2``,
    ``a4 = (m1 lc1 + m2 l1) g``, ``a5 = m2 lc2 g`` (units kg·m² for ``a1..a3``, N·m for ``a4``,
    ``a5``). For a point mass at the tip of link 1 (``lc1 = l1``, ``I1 = 0``) ``a1`` and ``a4``
    are computed as ``(m1 + m2) l1²`` and ``(m1 + m2) g l1``, the factored forms of the same
    numbers with fewer roundings.

    Raises:
        TypeError: If ``params`` is not an :class:`~two_link_env.params.ArmParams`.
    """
    if not isinstance(params, ArmParams):
        raise TypeError(f"params must be ArmParams, got {type(params).__name__}")
    m1, m2, l1, g = params.m1, params.m2, params.l1, params.g
    lc1, lc2 = params.com1, params.com2
    if lc1 == l1 and params.I1 == 0.0:
        a1 = (m1 + m2) * l1 * l1
        a4 = (m1 + m2) * g * l1
    else:
        a1 = m1 * lc1 * lc1 + params.I1 + m2 * l1 * l1
        a4 = (m1 * lc1 + m2 * l1) * g
    a2 = m2 * lc2 * lc2 + params.I2
    a3 = m2 * l1 * lc2
    a5 = m2 * g * lc2
    return a1, a2, a3, a4, a5


def _shaped(x: ArrayLike, n: int, name: str) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise ValueError(f"{name} must have shape (..., {n}), got {arr.shape}")
    return arr


def mass_matrix(q: ArrayLike, params: ArmParams) -> FloatArray:
    """Inertia matrix ``M(q)``, shape ``(..., 2, 2)``, symmetric positive definite.

    Args:
        q: Joint angles (rad), shape ``(..., 2)``.
        params: Arm parameters.
    """
    q = _shaped(q, 2, "q")
    a1, a2, a3, _, _ = base_parameters(params)
    m11, m12, m22 = mass_matrix_elements(np.cos(q[..., 1]), a1, a2, a3)
    m22 = np.broadcast_to(m22, m11.shape)
    return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)


def solve_mass_matrix(q: ArrayLike, rhs: ArrayLike, params: ArmParams) -> FloatArray:
    """``M(q)⁻¹ rhs`` by the closed-form 2×2 inverse, shape ``(..., 2)``.

    Args:
        q: Joint angles (rad), shape ``(..., 2)``.
        rhs: Right-hand side (e.g. torques, N·m), shape ``(..., 2)``.
        params: Arm parameters.
    """
    q, rhs = _shaped(q, 2, "q"), _shaped(rhs, 2, "rhs")
    a1, a2, a3, _, _ = base_parameters(params)
    m11, m12, m22 = mass_matrix_elements(np.cos(q[..., 1]), a1, a2, a3)
    x1, x2 = mass_solve_elements(m11, m12, m22, rhs[..., 0], rhs[..., 1])
    return np.stack(np.broadcast_arrays(x1, x2), -1)


def coriolis(q: ArrayLike, dq: ArrayLike, params: ArmParams) -> FloatArray:
    """Coriolis and centrifugal torques ``c(q, q̇)`` (N·m), shape ``(..., 2)``."""
    q, dq = _shaped(q, 2, "q"), _shaped(dq, 2, "dq")
    a3 = base_parameters(params)[2]
    c1, c2 = coriolis_elements(np.sin(q[..., 1]), dq[..., 0], dq[..., 1], a3)
    return np.stack(np.broadcast_arrays(c1, c2), -1)


def coriolis_matrix(q: ArrayLike, dq: ArrayLike, params: ArmParams) -> FloatArray:
    """Christoffel-form ``C(q, q̇)``: ``c = C q̇`` and ``Ṁ - 2C`` skew-symmetric, ``(..., 2, 2)``."""
    q, dq = _shaped(q, 2, "q"), _shaped(dq, 2, "dq")
    h = base_parameters(params)[2] * np.sin(q[..., 1])
    dq1, dq2 = dq[..., 0], dq[..., 1]
    row1 = np.stack([-h * dq2, -h * (dq1 + dq2)], -1)
    row2 = np.stack([h * dq1, np.zeros_like(h * dq1)], -1)
    return np.stack([row1, row2], -2)


def gravity(q: ArrayLike, params: ArmParams) -> FloatArray:
    """Gravity torques ``G(q)`` (N·m), shape ``(..., 2)``."""
    q = _shaped(q, 2, "q")
    _, _, _, a4, a5 = base_parameters(params)
    s1, _, _, s12 = trig_elements(q[..., 0], q[..., 1])
    return np.stack(np.broadcast_arrays(*gravity_elements(s1, s12, a4, a5)), -1)


def friction_torque(dq: ArrayLike, params: ArmParams) -> FloatArray:
    """Friction torque of moving joints ``-b q̇ - c sign(q̇)`` (N·m), shape ``(..., 2)``.

    Viscous plus Coulomb friction; a joint at rest (``q̇ = 0``) gets 0 here: there the Coulomb
    torque is whatever holds the joint, up to ``±c`` (see :func:`joint_accelerations`).
    """
    dq = _shaped(dq, 2, "dq")
    base_parameters(params)  # validates params
    return -np.asarray(params.friction) * dq - np.asarray(params.coulomb) * np.sign(dq)


def joint_accelerations(x: ArrayLike, tau: ArrayLike, params: ArmParams) -> FloatArray:
    """Joint accelerations ``q̈`` with viscous and Coulomb friction, shape ``(..., 2)``.

    A moving joint feels ``-c sign(q̇)``. A joint at rest (``q̇`` exactly 0) sticks while the
    friction torque that keeps it at rest lies within ``±c``, and otherwise breaks away with
    ``∓c``: the friction torques of the joints at rest are the minimizer of
    ``½ (r + f)ᵀ M⁻¹ (r + f)`` over ``|f_j| <= c_j`` (Gauss's principle with the friction
    bounds; its optimality conditions are Coulomb's law at the acceleration level), where ``r``
    is every other torque. The step kernel decides stick and slip with the same function at the
    start of every substep.

    Args:
        x: State (rad, rad/s), shape ``(..., 4)``.
        tau: Total joint torque including any disturbance (N·m), shape ``(..., 2)``.
        params: Arm parameters (friction included).
    """
    x, tau = _shaped(x, 4, "x"), _shaped(tau, 2, "tau")
    a1, a2, a3, a4, a5 = base_parameters(params)
    b1, b2 = params.friction
    cf1, cf2 = params.coulomb
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    s1, s2, cos2, s12 = trig_elements(q1, q2)
    m11, m12, m22 = mass_matrix_elements(cos2, a1, a2, a3)
    r1, r2 = smooth_torque_elements(
        q1, q2, dq1, dq2, tau[..., 0], tau[..., 1], a3, a4, a5, b1, b2, s1, s2, s12
    )
    if cf1 == 0.0 and cf2 == 0.0:
        acc = mass_solve_elements(m11, m12, m22, r1, r2)
    else:
        shape = np.broadcast_shapes(r1.shape, m11.shape, dq1.shape)
        f = np.vectorize(coulomb_mode_elements, otypes=[float] * 4)(
            np.broadcast_to(m11, shape), np.broadcast_to(m12, shape), m22, r1, r2,
            np.broadcast_to(dq1, shape), np.broadcast_to(dq2, shape), cf1, cf2,
        )  # fmt: skip
        acc = constrained_acceleration_elements(m11, m12, m22, r1 + f[0], r2 + f[1], f[2], f[3])
    return np.stack(np.broadcast_arrays(*acc), -1)


def forward_dynamics(x: ArrayLike, tau: ArrayLike, params: ArmParams) -> FloatArray:
    """State derivative ``ẋ = (q̇, q̈)`` for ``x = (q1, q2, q̇1, q̇2)``, shape ``(..., 4)``.

    ``q̈`` is :func:`joint_accelerations` (viscous and Coulomb friction, stiction at rest).

    Args:
        x: State (rad, rad/s), shape ``(..., 4)``.
        tau: Total joint torque including any disturbance (N·m), shape ``(..., 2)``.
        params: Arm parameters (friction included).
    """
    x, tau = _shaped(x, 4, "x"), _shaped(tau, 2, "tau")
    acc = joint_accelerations(x, tau, params)
    shape = np.broadcast_shapes(x.shape[:-1], tau.shape[:-1])
    out = np.empty((*shape, 4))
    out[..., 0], out[..., 1] = x[..., 2], x[..., 3]
    out[..., 2:] = acc
    return out


def inverse_dynamics(q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, params: ArmParams) -> FloatArray:
    """Torque ``τ = M q̈ + c + G + b q̇ + c_f sign(q̇)`` that produces ``ddq`` (N·m), ``(..., 2)``.

    The Coulomb term is that of moving joints (0 for a joint at rest, see
    :func:`friction_torque`).
    """
    q, dq, ddq = _shaped(q, 2, "q"), _shaped(dq, 2, "dq"), _shaped(ddq, 2, "ddq")
    a1, a2, a3, a4, a5 = base_parameters(params)
    b1, b2 = params.friction
    tau1, tau2 = inverse_dynamics_elements(
        q[..., 0], q[..., 1], dq[..., 0], dq[..., 1], ddq[..., 0], ddq[..., 1],
        a1, a2, a3, a4, a5, b1, b2,
    )  # fmt: skip
    shape = np.broadcast_shapes(q.shape, dq.shape, ddq.shape)
    out = np.empty(shape)
    out[..., 0], out[..., 1] = tau1, tau2
    if params.coulomb != (0.0, 0.0):
        out += np.asarray(params.coulomb) * np.sign(dq)
    return out


def energy(x: ArrayLike, params: ArmParams) -> tuple[FloatArray, FloatArray]:
    """Kinetic and potential energy (J) of state ``x``, each of shape ``x.shape[:-1]``."""
    x = _shaped(x, 4, "x")
    ke, pe = energy_elements(x[..., 0], x[..., 1], x[..., 2], x[..., 3], *base_parameters(params))
    return np.asarray(ke), np.asarray(pe)


def total_energy(x: ArrayLike, params: ArmParams) -> FloatArray:
    """``KE + PE`` (J); conserved by the continuous dynamics with ``τ = 0`` and no friction."""
    ke, pe = energy(x, params)
    return ke + pe


def rk4_step(
    x: ArrayLike, tau: ArrayLike, dt: float, params: ArmParams, substeps: int = 1
) -> FloatArray:
    """Advance the state by ``dt`` with ``substeps`` RK4 steps, torque held (zero-order hold).

    This is the integrator the environment uses (same formulas, compiled there) for an arm
    without Coulomb friction, actuator dynamics or joint stops.

    Args:
        x: State, shape ``(..., 4)``.
        tau: Torque held over the interval (N·m), shape ``(..., 2)``.
        dt: Interval (s), > 0.
        params: Arm parameters (Coulomb friction must be zero: the env's stick-slip model
            needs its kernel).
        substeps: Number of equal RK4 steps, >= 1.

    Raises:
        ValueError: For ``dt <= 0``, ``substeps < 1``, a wrong shape, or Coulomb friction.
    """
    dt = _positive("dt", dt)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    x, tau = _shaped(x, 4, "x"), _shaped(tau, 2, "tau")
    a1, a2, a3, a4, a5 = base_parameters(params)
    if params.coulomb != (0.0, 0.0):
        raise ValueError(
            "rk4_step integrates the smooth dynamics; with Coulomb friction step the env "
            f"(its kernel has the stick-slip model), got coulomb={params.coulomb}"
        )
    b1, b2 = params.friction
    q1, q2, dq1, dq2 = rk4_substeps_elements(
        x[..., 0], x[..., 1], x[..., 2], x[..., 3], tau[..., 0], tau[..., 1],
        a1, a2, a3, a4, a5, b1, b2, dt / substeps, int(substeps),
    )  # fmt: skip
    return np.stack(np.broadcast_arrays(q1, q2, dq1, dq2), -1)


# ---------------------------------------------------------------------------------------------
# Linearization: analytic Jacobians of the continuous dynamics and of the RK4 step.
# ---------------------------------------------------------------------------------------------
#
# A Jacobian row is a 6-tuple of partial derivatives with respect to ``z = (q1, q2, q̇1, q̇2,
# τ1, τ2)``; the step's Jacobian is four such rows, one per state component. The values (``q̈``,
# the next state) come out of the same arithmetic as :func:`acceleration_elements` and
# :func:`rk4_step_elements`, to the bit.


def _solve_scaled(m11, m12, m22, r1, r2, inv_det):
    """``M⁻¹ r`` with ``inv_det = 1 / det M`` given: :func:`mass_solve_elements`'s arithmetic."""
    return (m22 * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det


def acceleration_jacobian_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2):
    """``(q̈1, q̈2, row1, row2)``: the accelerations and their partial derivatives.

    ``row_i = ∂q̈_i/∂(q1, q2, q̇1, q̇2, τ1, τ2)`` of ``q̈ = M⁻¹ r``, ``r = τ - c - G - b q̇``
    (no Coulomb friction): differentiating ``M q̈ = r`` gives ``∂q̈/∂z = M⁻¹ (∂r/∂z - (∂M/∂z) q̈)``,
    where only ``q2`` moves ``M`` (``∂M11/∂q2 = -2h``, ``∂M12/∂q2 = -h``, ``h = a3 sin q2``).
    ``q̈`` equals :func:`acceleration_elements`'s to the bit.
    """
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    s12 = s1 * c2 + c1 * s2
    c12 = c1 * c2 - s1 * s2
    m11, m12, m22 = mass_matrix_elements(c2, a1, a2, a3)
    r1, r2 = smooth_torque_elements(q1, q2, dq1, dq2, tau1, tau2, a3, a4, a5, b1, b2, s1, s2, s12)
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    ddq1, ddq2 = _solve_scaled(m11, m12, m22, r1, r2, inv_det)
    h = a3 * s2
    g12 = a5 * c12
    # columns of ∂r/∂z - (∂M/∂z) q̈
    j1q1, j2q1 = _solve_scaled(m11, m12, m22, a4 * c1 + g12, g12, inv_det)
    j1q2, j2q2 = _solve_scaled(
        m11, m12, m22,
        a3 * c2 * (2.0 * dq1 * dq2 + dq2 * dq2) + g12 + h * (2.0 * ddq1 + ddq2),
        g12 - a3 * c2 * dq1 * dq1 + h * ddq1,
        inv_det,
    )  # fmt: skip
    j1v1, j2v1 = _solve_scaled(m11, m12, m22, 2.0 * h * dq2 - b1, -2.0 * h * dq1, inv_det)
    j1v2, j2v2 = _solve_scaled(m11, m12, m22, 2.0 * h * (dq1 + dq2), -b2, inv_det)
    n11, n12, n22 = m22 * inv_det, -m12 * inv_det, m11 * inv_det  # M⁻¹: the τ columns
    return (
        ddq1,
        ddq2,
        (j1q1, j1q2, j1v1, j1v2, n11, n12),
        (j2q1, j2q2, j2v1, j2v2, n12, n22),
    )


def _row_combination(j, p0, p1, p2, p3):
    """``Σ_m j[m] p_m + (0, 0, 0, 0, j[4], j[5])``: a row of a Jacobian chained with rows ``p``.

    ``j`` is a row with respect to ``(x, τ)`` and ``p_m`` the rows of ``∂x/∂z`` (the torque
    passes through unchanged).
    """
    j0, j1, j2, j3 = j[0], j[1], j[2], j[3]
    return (
        j0 * p0[0] + j1 * p1[0] + j2 * p2[0] + j3 * p3[0],
        j0 * p0[1] + j1 * p1[1] + j2 * p2[1] + j3 * p3[1],
        j0 * p0[2] + j1 * p1[2] + j2 * p2[2] + j3 * p3[2],
        j0 * p0[3] + j1 * p1[3] + j2 * p2[3] + j3 * p3[3],
        j0 * p0[4] + j1 * p1[4] + j2 * p2[4] + j3 * p3[4] + j[4],
        j0 * p0[5] + j1 * p1[5] + j2 * p2[5] + j3 * p3[5] + j[5],
    )


def _row_axpy(e, c, d):
    """``e + c d`` for rows ``e``, ``d`` and a number ``c``."""
    return (
        e[0] + c * d[0], e[1] + c * d[1], e[2] + c * d[2],
        e[3] + c * d[3], e[4] + c * d[4], e[5] + c * d[5],
    )  # fmt: skip


def _row_rk4(e, s, d1, d2, d3, d4):
    """``e + s (d1 + 2 (d2 + d3) + d4)``: the RK4 update of a row, in the value's order."""
    return (
        e[0] + s * (d1[0] + 2.0 * (d2[0] + d3[0]) + d4[0]),
        e[1] + s * (d1[1] + 2.0 * (d2[1] + d3[1]) + d4[1]),
        e[2] + s * (d1[2] + 2.0 * (d2[2] + d3[2]) + d4[2]),
        e[3] + s * (d1[3] + 2.0 * (d2[3] + d3[3]) + d4[3]),
        e[4] + s * (d1[4] + 2.0 * (d2[4] + d3[4]) + d4[4]),
        e[5] + s * (d1[5] + 2.0 * (d2[5] + d3[5]) + d4[5]),
    )


_E0: Final = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_E1: Final = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
_E2: Final = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
_E3: Final = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def rk4_step_jacobian_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h):
    """One RK4 step (:func:`rk4_step_elements`, same bits) and its Jacobian.

    Returns ``(q1', q2', q̇1', q̇2', rows)`` with ``rows[i] = ∂x'_i/∂(q1, q2, q̇1, q̇2, τ1, τ2)``:
    forward-mode differentiation through the four stages. Stage ``k`` is evaluated at
    ``p_k = x + c_k h k_{k-1}``, so ``∂p_k/∂z = [I 0] + c_k h ∂k_{k-1}/∂z``; the velocity rows
    of ``∂k_k/∂z`` are those of ``∂p_k/∂z`` and the acceleration rows are
    :func:`acceleration_jacobian_elements`'s rows chained with ``∂p_k/∂z``.
    """
    hh = 0.5 * h
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2
    )
    k1q1, k1q2, k1d1, k1d2 = dq1, dq2, a_1, a_2
    d1 = (_E2, _E3, _row_combination(j1, _E0, _E1, _E2, _E3),
          _row_combination(j2, _E0, _E1, _E2, _E3))  # fmt: skip
    x1, x2, v1, v2 = q1 + hh * k1q1, q2 + hh * k1q2, dq1 + hh * k1d1, dq2 + hh * k1d2
    p = (_row_axpy(_E0, hh, d1[0]), _row_axpy(_E1, hh, d1[1]),
         _row_axpy(_E2, hh, d1[2]), _row_axpy(_E3, hh, d1[3]))  # fmt: skip
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        x1, x2, v1, v2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2
    )
    k2q1, k2q2, k2d1, k2d2 = v1, v2, a_1, a_2
    d2 = (p[2], p[3], _row_combination(j1, p[0], p[1], p[2], p[3]),
          _row_combination(j2, p[0], p[1], p[2], p[3]))  # fmt: skip
    x1, x2, v1, v2 = q1 + hh * k2q1, q2 + hh * k2q2, dq1 + hh * k2d1, dq2 + hh * k2d2
    p = (_row_axpy(_E0, hh, d2[0]), _row_axpy(_E1, hh, d2[1]),
         _row_axpy(_E2, hh, d2[2]), _row_axpy(_E3, hh, d2[3]))  # fmt: skip
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        x1, x2, v1, v2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2
    )
    k3q1, k3q2, k3d1, k3d2 = v1, v2, a_1, a_2
    d3 = (p[2], p[3], _row_combination(j1, p[0], p[1], p[2], p[3]),
          _row_combination(j2, p[0], p[1], p[2], p[3]))  # fmt: skip
    x1, x2, v1, v2 = q1 + h * k3q1, q2 + h * k3q2, dq1 + h * k3d1, dq2 + h * k3d2
    p = (_row_axpy(_E0, h, d3[0]), _row_axpy(_E1, h, d3[1]),
         _row_axpy(_E2, h, d3[2]), _row_axpy(_E3, h, d3[3]))  # fmt: skip
    a_1, a_2, j1, j2 = acceleration_jacobian_elements(
        x1, x2, v1, v2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2
    )
    d4 = (p[2], p[3], _row_combination(j1, p[0], p[1], p[2], p[3]),
          _row_combination(j2, p[0], p[1], p[2], p[3]))  # fmt: skip
    s = h / 6.0
    rows = (
        _row_rk4(_E0, s, d1[0], d2[0], d3[0], d4[0]),
        _row_rk4(_E1, s, d1[1], d2[1], d3[1], d4[1]),
        _row_rk4(_E2, s, d1[2], d2[2], d3[2], d4[2]),
        _row_rk4(_E3, s, d1[3], d2[3], d3[3], d4[3]),
    )
    return (
        q1 + s * (k1q1 + 2.0 * (k2q1 + k3q1) + v1),
        q2 + s * (k1q2 + 2.0 * (k2q2 + k3q2) + v2),
        dq1 + s * (k1d1 + 2.0 * (k2d1 + k3d1) + a_1),
        dq2 + s * (k1d2 + 2.0 * (k2d2 + k3d2) + a_2),
        rows,
    )


def rk4_substeps_jacobian_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h, n):
    """``n`` RK4 steps (:func:`rk4_substeps_elements`, same bits) and their Jacobian.

    The chain rule over the substeps with the torque held: ``∂x_n/∂z = J_n [∂x_{n-1}/∂z; 0 I]``.
    ``n >= 1``. Returns ``(q1, q2, q̇1, q̇2, rows)`` as :func:`rk4_step_jacobian_elements`.
    """
    q1, q2, dq1, dq2, rows = rk4_step_jacobian_elements(
        q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h
    )
    for _ in range(n - 1):
        q1, q2, dq1, dq2, j = rk4_step_jacobian_elements(
            q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, h
        )
        p0, p1, p2, p3 = rows
        rows = (
            _row_combination(j[0], p0, p1, p2, p3),
            _row_combination(j[1], p0, p1, p2, p3),
            _row_combination(j[2], p0, p1, p2, p3),
            _row_combination(j[3], p0, p1, p2, p3),
        )
    return q1, q2, dq1, dq2, rows


LINEARIZE_ELEMENTS = (
    _solve_scaled,
    acceleration_jacobian_elements,
    _row_combination,
    _row_axpy,
    _row_rk4,
    rk4_step_jacobian_elements,
    rk4_substeps_jacobian_elements,
)
"""The Jacobian formulas, callees first; they call :data:`STEP_ELEMENTS`, so compile them
after those (``jit_family(*STEP_ELEMENTS, *LINEARIZE_ELEMENTS)``)."""


def _rows_to_matrices(rows, shape: tuple[int, ...]) -> tuple[FloatArray, FloatArray]:
    """``(A, B)`` of shapes ``(*shape, n, 4)``, ``(*shape, n, 2)`` from ``n`` Jacobian rows."""
    jac = np.empty((*shape, len(rows), 6))
    for i, row in enumerate(rows):
        for k in range(6):
            jac[..., i, k] = row[k]
    return jac[..., :4].copy(), jac[..., 4:].copy()


def linearize(
    q: ArrayLike, dq: ArrayLike, tau: ArrayLike, params: ArmParams
) -> tuple[FloatArray, FloatArray]:
    """Jacobians ``(A, B) = (∂f/∂x, ∂f/∂τ)`` of the continuous dynamics ``ẋ = f(x, τ)``.

    The state is ``x = (q1, q2, q̇1, q̇2)``, so ``A = [[0, I], [∂q̈/∂q, ∂q̈/∂q̇]]`` and
    ``B = [[0], [M⁻¹]]``, evaluated analytically (see :func:`acceleration_jacobian_elements`)
    for rigid links and viscous friction.

    Coulomb friction is nonsmooth. Here it is the torque ``-c sign(q̇)`` of a *moving* joint,
    constant in ``x`` and ``τ``: it shifts the point at which ``A`` is evaluated (through ``q̈``
    in ``∂M/∂q q̈``) and adds nothing to the derivatives, which is exact wherever ``q̇_j ≠ 0``.
    A joint exactly at rest (``q̇_j = 0``) gets no Coulomb torque here (``sign 0 = 0``); its
    stick-slip set (see :func:`joint_accelerations`) has no derivative and is not linearized.

    Args:
        q: Joint angles (rad), shape ``(..., 2)``.
        dq: Joint velocities (rad/s), shape ``(..., 2)``.
        tau: Joint torque (N·m), shape ``(..., 2)``.
        params: Arm parameters.

    Returns:
        ``A`` of shape ``(..., 4, 4)`` and ``B`` of shape ``(..., 4, 2)`` (the broadcast batch
        shape of the three inputs).

    Raises:
        ValueError: For a wrong shape.
        TypeError: If ``params`` is not :class:`~two_link_env.params.ArmParams`.
    """
    q, dq, tau = _shaped(q, 2, "q"), _shaped(dq, 2, "dq"), _shaped(tau, 2, "tau")
    a1, a2, a3, a4, a5 = base_parameters(params)
    b1, b2 = params.friction
    cf1, cf2 = params.coulomb
    shape = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], tau.shape[:-1])
    dq1, dq2 = dq[..., 0], dq[..., 1]
    tau1 = tau[..., 0] - cf1 * np.sign(dq1) if cf1 != 0.0 else tau[..., 0]
    tau2 = tau[..., 1] - cf2 * np.sign(dq2) if cf2 != 0.0 else tau[..., 1]
    _, _, row1, row2 = acceleration_jacobian_elements(
        q[..., 0], q[..., 1], dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2
    )
    return _rows_to_matrices((_E2, _E3, row1, row2), shape)


def linearize_step(
    x: ArrayLike, tau: ArrayLike, dt: float, params: ArmParams, substeps: int = 1
) -> tuple[FloatArray, FloatArray]:
    """Jacobians ``(A_d, B_d)`` of the discrete step :func:`rk4_step` with respect to ``(x, τ)``.

    ``x_{k+1} = F(x_k, τ_k)`` is ``substeps`` RK4 steps of ``dt / substeps`` with the torque held
    (the env's zero-order hold); its Jacobians are exact derivatives of that arithmetic (forward
    mode through every stage, :func:`rk4_substeps_jacobian_elements`), not of the continuous
    flow. Ready for discrete LQR, iLQR or MPC.

    Args:
        x: State (rad, rad/s), shape ``(..., 4)``.
        tau: Torque held over the interval (N·m), shape ``(..., 2)``.
        dt: Interval (s), > 0.
        params: Arm parameters (no Coulomb friction, as :func:`rk4_step`).
        substeps: Number of equal RK4 steps, >= 1.

    Returns:
        ``A_d`` ``(..., 4, 4)`` and ``B_d`` ``(..., 4, 2)``.

    Raises:
        ValueError: For ``dt <= 0``, ``substeps < 1``, a wrong shape, or Coulomb friction.
    """
    dt = _positive("dt", dt)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    x, tau = _shaped(x, 4, "x"), _shaped(tau, 2, "tau")
    a1, a2, a3, a4, a5 = base_parameters(params)
    if params.coulomb != (0.0, 0.0):
        raise ValueError(
            "linearize_step differentiates the smooth RK4 step; with Coulomb friction use "
            f"linearize (the sliding model), got coulomb={params.coulomb}"
        )
    b1, b2 = params.friction
    shape = np.broadcast_shapes(x.shape[:-1], tau.shape[:-1])
    *_, rows = rk4_substeps_jacobian_elements(
        x[..., 0], x[..., 1], x[..., 2], x[..., 3], tau[..., 0], tau[..., 1],
        a1, a2, a3, a4, a5, b1, b2, dt / substeps, int(substeps),
    )  # fmt: skip
    return _rows_to_matrices(rows, shape)
