"""One control period of the full plant, per arm: actuator, stick-slip friction, stops, RK4.

The kernel's fast path integrates the smooth model with the torque held
(:func:`~two_link_env.dynamics.rk4_stages_elements`). An arm with a dynamic actuator, Coulomb
friction, joint stops or ``substeps="auto"`` goes through :func:`control_period_elements`
instead, which

* evaluates the **actuator** torque at every RK4 stage time
  (:func:`~two_link_env.actuators.actuator_torque_elements`, the exact rate-limited lag);
* decides **stick or slip** of every joint at the start of every substep
  (:func:`~two_link_env.dynamics.coulomb_mode_elements`): a stuck joint is held
  (``q̈_j = 0``, velocity and angle exactly constant), a slipping one feels ``-c`` against its
  motion, fixed over the substep;
* locates **velocity reversals** of slipping joints inside a substep (the Coulomb torque would
  otherwise push the joint backwards and add energy): the substep is integrated to the
  reversal time (one secant refinement of the linear estimate), the joint's velocity is removed
  there by the impulse of least kinetic energy (an inelastic projection, never adding energy),
  the modes are decided again and the rest of the substep is integrated. This is the *switch
  model* of stick-slip friction (Leine, van Campen, de Kraker and van den Steen, *Stick-slip
  vibrations induced by alternate friction models*, Nonlinear Dynamics 16, 1998; after Karnopp,
  1985) with event location;
* adds the **stop** torques of the joint limits (:mod:`two_link_env.joint_limits`);
* keeps the **embedded error estimate** of every substep (first same as last,
  :func:`~two_link_env.dynamics.rk4_error_elements`) and, with ``substeps="auto"``, doubles the
  number of substeps of a period until the estimate meets the tolerance (halving it again for
  the next period when the estimate is far below).

With no friction, an ideal actuator and stops out of reach it computes exactly the fast path's
numbers (``tests/test_plant.py`` checks it bit for bit).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from two_link_env.actuators import actuator_torque_elements, lagged_torque_elements
from two_link_env.dynamics import (
    coulomb_mode_elements,
    held_acceleration_elements,
    mass_matrix_elements,
    rk4_error_elements,
    smooth_torque_elements,
    trig_elements,
)
from two_link_env.joint_limits import stop_torque_elements
from two_link_env.sensors import quantize_elements

MAX_EVENTS: Final = 4
"""Velocity reversals located per substep (both joints, and again after a re-decision)."""
AUTO_MIN_SUBSTEPS: Final = 2
"""``substeps="auto"`` uses at least two substeps (the error estimate needs a second one)."""
AUTO_MAX_SUBSTEPS: Final = 1024
"""Most substeps ``substeps="auto"`` takes per control period."""
AUTO_ANGLE_TOLERANCE: Final = 1e-9
"""``substeps="auto"``: largest estimated angle error per substep (rad)."""
AUTO_VELOCITY_TOLERANCE: Final = 1e-7
"""``substeps="auto"``: largest estimated velocity error per substep (rad/s)."""


def plant_acceleration_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2,
                                stuck1, stuck2, lo1, hi1, lo2, hi2, omega):  # fmt: skip
    """``(q̈1, q̈2, contact1, contact2)`` of the full plant at one state.

    ``tau`` is every applied torque (actuator, disturbance, the Coulomb torque of slipping
    joints); the stops' torques are added from the state, with each joint's effective inertia
    ``det M / M_oo``; stuck joints are held (:func:`constrained_acceleration_elements`).
    ``contact_j`` is 1.0 when joint ``j`` is past a limit.
    """
    s1, s2, cos2, s12 = trig_elements(q1, q2)
    m11, m12, m22 = mass_matrix_elements(cos2, a1, a2, a3)
    r1, r2 = smooth_torque_elements(q1, q2, dq1, dq2, tau1, tau2, a3, a4, a5, b1, b2, s1, s2, s12)
    det = m11 * m22 - m12 * m12
    inv_m11 = 1.0 / m11
    inv_m22 = 1.0 / m22
    r1 += stop_torque_elements(q1, dq1, lo1, hi1, det * inv_m22, omega)
    r2 += stop_torque_elements(q2, dq2, lo2, hi2, det * inv_m11, omega)
    contact1 = 1.0 if (q1 > hi1) | (q1 < lo1) else 0.0
    contact2 = 1.0 if (q2 > hi2) | (q2 < lo2) else 0.0
    acc1, acc2 = held_acceleration_elements(m11, m12, m22, r1, r2, stuck1, stuck2, inv_m11, inv_m22)
    return acc1, acc2, contact1, contact2


def plant_modes_elements(q1, q2, dq1, dq2, tau1, tau2, a1, a2, a3, a4, a5, b1, b2, cf1, cf2,
                         lo1, hi1, lo2, hi2, omega):  # fmt: skip
    """Coulomb torques and stick flags ``(f1, f2, stuck1, stuck2)`` at one state.

    :func:`~two_link_env.dynamics.coulomb_mode_elements` with every other torque (actuator,
    disturbance, gravity, Coulomb-free friction, stops) on the right-hand side.
    """
    s1, s2, cos2, s12 = trig_elements(q1, q2)
    m11, m12, m22 = mass_matrix_elements(cos2, a1, a2, a3)
    r1, r2 = smooth_torque_elements(q1, q2, dq1, dq2, tau1, tau2, a3, a4, a5, b1, b2, s1, s2, s12)
    det = m11 * m22 - m12 * m12
    r1 += stop_torque_elements(q1, dq1, lo1, hi1, det / m22, omega)
    r2 += stop_torque_elements(q2, dq2, lo2, hi2, det / m11, omega)
    return coulomb_mode_elements(m11, m12, m22, r1, r2, dq1, dq2, cf1, cf2)


def plant_rk4_elements(q1, q2, dq1, dq2, k1d1, k1d2, ts1, ts2, tm1, tm2, te1, te2,
                       a1, a2, a3, a4, a5, b1, b2, stuck1, stuck2, lo1, hi1, lo2, hi2, omega,
                       h):  # fmt: skip
    """One RK4 step of size ``h`` of the full plant from the first stage's ``q̈`` (``k1d``).

    The torques are given at the step's start, middle and end (``ts``, ``tm``, ``te``), the
    modes are held. Returns the new state, the fourth stage's slope ``(v1, v2, q̈1, q̈2)`` for
    the error estimate, and whether a stage touched each joint's stop.
    """
    hh = 0.5 * h
    x1, x2, v1, v2 = q1 + hh * dq1, q2 + hh * dq2, dq1 + hh * k1d1, dq2 + hh * k1d2
    acc1, acc2, c21, c22 = plant_acceleration_elements(
        x1, x2, v1, v2, tm1, tm2, a1, a2, a3, a4, a5, b1, b2, stuck1, stuck2,
        lo1, hi1, lo2, hi2, omega,
    )  # fmt: skip
    k2q1, k2q2, k2d1, k2d2 = v1, v2, acc1, acc2
    x1, x2, v1, v2 = q1 + hh * k2q1, q2 + hh * k2q2, dq1 + hh * k2d1, dq2 + hh * k2d2
    acc1, acc2, c31, c32 = plant_acceleration_elements(
        x1, x2, v1, v2, tm1, tm2, a1, a2, a3, a4, a5, b1, b2, stuck1, stuck2,
        lo1, hi1, lo2, hi2, omega,
    )  # fmt: skip
    k3q1, k3q2, k3d1, k3d2 = v1, v2, acc1, acc2
    x1, x2, v1, v2 = q1 + h * k3q1, q2 + h * k3q2, dq1 + h * k3d1, dq2 + h * k3d2
    acc1, acc2, c41, c42 = plant_acceleration_elements(
        x1, x2, v1, v2, te1, te2, a1, a2, a3, a4, a5, b1, b2, stuck1, stuck2,
        lo1, hi1, lo2, hi2, omega,
    )  # fmt: skip
    s = h / 6.0
    return (
        q1 + s * (dq1 + 2.0 * (k2q1 + k3q1) + v1),
        q2 + s * (dq2 + 2.0 * (k2q2 + k3q2) + v2),
        dq1 + s * (k1d1 + 2.0 * (k2d1 + k3d1) + acc1),
        dq2 + s * (k1d2 + 2.0 * (k2d2 + k3d2) + acc2),
        v1,
        v2,
        acc1,
        acc2,
        max(c21, max(c31, c41)),
        max(c22, max(c32, c42)),
    )


def reversed_elements(stuck, f, dq):
    """Whether a slipping joint's velocity now points along its Coulomb torque: it reversed."""
    return (stuck == 0.0) & (f != 0.0) & (dq * f > 0.0)


def joint_torque_elements(tau0, u, time_constant, rate_limit, max_torque, dist, t):
    """The torque on a joint at time ``t`` of the period: actuator (limited) plus disturbance."""
    tau = actuator_torque_elements(tau0, u, time_constant, rate_limit, t)
    return min(max(tau, -max_torque), max_torque) + dist


def decayed_torque_elements(tau0, u, time_constant, rate_limit, max_torque, dist, t, decay):
    """:func:`joint_torque_elements` given ``decay = e^(-t/T)``."""
    tau = lagged_torque_elements(tau0, u, time_constant, rate_limit, t, decay)
    return min(max(tau, -max_torque), max_torque) + dist


def measure_elements(q, dq, n_q, n_v, last_q, last_v, resolution, difference, gain, dt):
    """One joint's measurement ``(angle, velocity)`` after a step (:mod:`two_link_env.sensors`).

    The angle is ``q + n_q`` on the encoder's grid; the velocity ``dq + n_v`` (measured) or the
    difference of the angle to ``last_q`` over ``dt``, filtered with ``gain`` from ``last_v``.
    Branch-free.
    """
    m = quantize_elements(q + n_q, resolution)
    raw = (m - last_q) / dt
    filtered = raw if gain == 1.0 else last_v + gain * (raw - last_v)
    return m, (filtered if difference else dq + n_v)


def substep_elements(q1, q2, dq1, dq2, t, h, p, act, lim):
    """Integrate the full plant from time ``t`` (of the period) over ``h``, reversals located.

    ``p`` is ``(a1, a2, a3, a4, a5, b1, b2, cf1, cf2)``, ``act`` the actuator's
    ``(tau0_1, tau0_2, u1, u2, T1, T2, R1, R2, max_torque1, max_torque2, dist1, dist2)`` and
    ``lim`` ``(lo1, hi1, lo2, hi2, omega)``.

    Returns the new state, the step's error estimate ``(angle, velocity)`` (0 for a substep
    with an event: the estimate is of a smooth step), its contact flags (per joint) and the
    number of reversals located.
    """
    a1, a2, a3, a4, a5, b1, b2, cf1, cf2 = p
    lo1, hi1, lo2, hi2, omega = lim
    t_end = t + h
    err_q = 0.0
    err_v = 0.0
    contact1 = 0.0
    contact2 = 0.0
    events = 0
    while True:
        step = h if events == 0 else t_end - t  # the whole substep first: h itself
        ts1 = joint_torque_elements(act[0], act[2], act[4], act[6], act[8], act[10], t)
        ts2 = joint_torque_elements(act[1], act[3], act[5], act[7], act[9], act[11], t)
        f1, f2, stuck1, stuck2 = plant_modes_elements(
            q1, q2, dq1, dq2, ts1, ts2, a1, a2, a3, a4, a5, b1, b2, cf1, cf2,
            lo1, hi1, lo2, hi2, omega,
        )  # fmt: skip
        y0 = (q1, q2, dq1, dq2)
        theta = 1.0
        lo_theta = 0.0
        event_joint = -1
        for attempt in range(3):  # the whole step, then the reversal estimate and its refinement
            tt = t + theta * step
            hh = theta * step
            tm = t + 0.5 * hh
            tm1 = joint_torque_elements(act[0], act[2], act[4], act[6], act[8], act[10], tm)
            tm2 = joint_torque_elements(act[1], act[3], act[5], act[7], act[9], act[11], tm)
            te1 = joint_torque_elements(act[0], act[2], act[4], act[6], act[8], act[10], tt)
            te2 = joint_torque_elements(act[1], act[3], act[5], act[7], act[9], act[11], tt)
            k1 = plant_acceleration_elements(
                y0[0], y0[1], y0[2], y0[3], ts1 + f1, ts2 + f2, a1, a2, a3, a4, a5, b1, b2,
                stuck1, stuck2, lo1, hi1, lo2, hi2, omega,
            )  # fmt: skip
            y = plant_rk4_elements(
                y0[0], y0[1], y0[2], y0[3], k1[0], k1[1], ts1 + f1, ts2 + f2, tm1 + f1,
                tm2 + f2, te1 + f1, te2 + f2, a1, a2, a3, a4, a5, b1, b2, stuck1, stuck2,
                lo1, hi1, lo2, hi2, omega, hh,
            )  # fmt: skip
            if attempt == 0:
                rev1 = reversed_elements(stuck1, f1, y[2])
                rev2 = reversed_elements(stuck2, f2, y[3])
                if not (rev1 | rev2) or events >= MAX_EVENTS:
                    break
                th1 = y0[2] / (y0[2] - y[2]) if rev1 and y0[2] != 0.0 else 2.0
                th2 = y0[3] / (y0[3] - y[3]) if rev2 and y0[3] != 0.0 else 2.0
                if th1 > 1.0 and th2 > 1.0:  # broke away and reversed at once: stop it here
                    event_joint = 0 if rev1 else 1
                    break
                event_joint = 0 if th1 <= th2 else 1
                v_end = y[2 + event_joint]
                theta = min(th1, th2)
            else:
                v0 = y0[2 + event_joint]
                v = y[2 + event_joint]
                if attempt == 2 or v == 0.0:
                    break
                if v * v0 > 0.0:  # not yet reversed: between theta and 1
                    lo_theta = theta
                    theta = theta + (1.0 - theta) * v / (v - v_end)
                else:  # past the reversal: between lo_theta and theta
                    theta = lo_theta + (theta - lo_theta) * v0 / (v0 - v)
        q1, q2, dq1, dq2 = y[0], y[1], y[2], y[3]
        contact1 = max(contact1, max(k1[2], y[8]))
        contact2 = max(contact2, max(k1[3], y[9]))
        if event_joint < 0:
            if events == 0:  # the derivative at the end, with the same modes (see rk4_error)
                k1n = plant_acceleration_elements(
                    q1, q2, dq1, dq2, te1 + f1, te2 + f2, a1, a2, a3, a4, a5, b1, b2,
                    stuck1, stuck2, lo1, hi1, lo2, hi2, omega,
                )  # fmt: skip
                err_q, err_v = rk4_error_elements(
                    hh, y[4], y[5], y[6], y[7], dq1, dq2, k1n[0], k1n[1]
                )
            break
        # remove the reversing joint's velocity by the impulse of least kinetic energy
        _, _, cos2, _ = trig_elements(q1, q2)
        m11, m12, m22 = mass_matrix_elements(cos2, a1, a2, a3)
        if event_joint == 0:
            dq2 = dq2 + m12 / m22 * dq1
            dq1 = 0.0
        else:
            dq1 = dq1 + m12 / m11 * dq2
            dq2 = 0.0
        events += 1
        t = t + theta * step
        if t >= t_end:
            break
    return q1, q2, dq1, dq2, err_q, err_v, contact1, contact2, events


def control_period_elements(q1, q2, dq1, dq2, dt, n, p, act, lim):
    """``n`` substeps of :func:`substep_elements` over the control period ``dt``.

    Returns the new state, the largest error estimates ``(angle, velocity)`` of its substeps,
    the contact flags per joint and the joint torques at the period's end (the actuator state
    to keep).
    """
    h = dt / n
    err_q = 0.0
    err_v = 0.0
    contact1 = 0.0
    contact2 = 0.0
    for s in range(n):
        q1, q2, dq1, dq2, eq, ev, c1, c2, _ = substep_elements(
            q1, q2, dq1, dq2, s * h, h, p, act, lim
        )
        err_q = max(err_q, eq)
        err_v = max(err_v, ev)
        contact1 = max(contact1, c1)
        contact2 = max(contact2, c2)
    tau1 = joint_torque_elements(act[0], act[2], act[4], act[6], act[8], 0.0, dt)
    tau2 = joint_torque_elements(act[1], act[3], act[5], act[7], act[9], 0.0, dt)
    return q1, q2, dq1, dq2, err_q, err_v, contact1, contact2, tau1, tau2


def adaptive_period_elements(q1, q2, dq1, dq2, dt, n, p, act, lim):
    """:func:`control_period_elements` with ``n`` doubled until the error estimate is met.

    Starts from ``n`` substeps (the previous period's choice); returns the accepted result, the
    substeps it took, and the count to start the next period with (halved when the estimate
    was below 1/32 of the tolerance: the estimate scales as ``h⁴``).
    """
    while True:
        y = control_period_elements(q1, q2, dq1, dq2, dt, n, p, act, lim)
        ratio = max(y[4] / AUTO_ANGLE_TOLERANCE, y[5] / AUTO_VELOCITY_TOLERANCE)
        if ratio <= 1.0 or n >= AUTO_MAX_SUBSTEPS or not np.isfinite(ratio):
            break
        n = min(2 * n, AUTO_MAX_SUBSTEPS)
    following = n // 2 if ratio < 1.0 / 32.0 and n > AUTO_MIN_SUBSTEPS else n
    return y, n, max(following, AUTO_MIN_SUBSTEPS)


STAGE_ELEMENTS = (
    quantize_elements,
    stop_torque_elements,
    plant_acceleration_elements,
    plant_modes_elements,
    plant_rk4_elements,
    reversed_elements,
    measure_elements,
)
"""The full plant's branch-free formulas, callees first: what its loops over arms inline."""

PERIOD_ELEMENTS = (
    lagged_torque_elements,
    actuator_torque_elements,
    joint_torque_elements,
    decayed_torque_elements,
    substep_elements,
    control_period_elements,
    adaptive_period_elements,
)
"""The full plant's per-arm integration (actuator, reversals, adaptive substeps), callees
first, compiled over :data:`STAGE_ELEMENTS`."""
