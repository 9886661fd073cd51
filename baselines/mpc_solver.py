r"""Batched control-limited iLQR for the arm's MPC problem, compiled by Numba.

One call of :func:`solve_arms` solves the MPC problem of every arm of a batch (one row each),
arm after arm, each from its own warm start, with a fixed iteration budget:

.. code-block:: text

    min  Σ_{k<N} h [ e_kᵀ W_q e_k + ė_kᵀ W_v ė_k + (u_k - ur_k)ᵀ R (u_k - ur_k) ]
         + w_T (e_Nᵀ W_q e_N + ė_Nᵀ W_v ė_N)
    s.t. x_0 = x0,   x_{k+1} = F(x_k, u_k + d),   lo <= u_k <= hi

``F`` is one interval of the prediction model (:mod:`baselines.mpc_model`): ``rk4_steps`` RK4
steps of ``h / rk4_steps`` of the nominal arm, whose state is ``(q, q̇)``, or ``(q, q̇, τ)``
with the joint torques of a lagged actuator, the input then being the command (every function
here takes the state's size from its arrays; the cost weights only ``q`` and ``q̇``); ``d`` is a
torque the model adds at the joints (a disturbance estimate, and the Coulomb friction of the
moving joints, see :func:`~baselines.mpc_model.model_torque`).

**The iteration** (Li & Todorov 2004; control limits as Tassa, Mansard & Todorov 2014): roll the
plan out, linearize each interval, run the Riccati backward pass with the Gauss–Newton
Hessian (the cost is quadratic, so only the dynamics' second derivatives are dropped), solve
each stage's box-constrained QP for the feedforward step exactly (:func:`box_qp`; a 2-D box
QP's minimum is the unconstrained one or lies on one of four edges), give the clamped inputs no
feedback, then a forward pass with the feedback ``u = clamp(ū + α k + K (x - x̄))`` for
``α = 1, ½, ¼, ...`` until the cost decreases. Where an input of the plan sits on a bound and the
feedback pushes it against the bound, the clamp cuts the linear prediction and no ``α`` may
help; the same line search then runs without the feedback (``u = clamp(ū + α k)``). It stops
when the predicted decrease is below ``tol · (1 + J)`` (converged) or after the budget.

**Bit-for-bit batching.** Every arm runs the same scalar code on its own rows and the scratch
of one arm never meets another's, so a batch gives each arm exactly the actions it gets alone.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from baselines.mpc_model import (
    MODEL_FUNCTIONS,
    NU,
    NX_ACTUATED,
    actuated_state_size,
    interval_linearized,
    interval_next,
    model_torque,
    state_size,
)
from two_link_env import dynamics
from two_link_env._jit import jit_family
from two_link_env.actuators import actuator_torque_elements, lagged_torque_elements
from two_link_env.dynamics import (
    inverse_dynamics_elements,
    rk4_substeps_elements,
    rk4_substeps_jacobian_elements,
)

STATUS_CONVERGED: Final = 0
"""The predicted decrease fell below the tolerance within the budget."""
STATUS_BUDGET: Final = 1
"""The budget ended with steps accepted, not yet converged (the usual real-time case)."""
STATUS_FALLBACK: Final = 2
"""No usable plan: a non-finite rollout, or no step accepted and not converged."""


def reference_plan(ref, t0, d, model, h, xr, ur):
    """The reference states ``xr`` (N+1, nx) and inputs ``ur`` (N, 2) of a plan.

    ``ref = (qd1, qd2, q̇d1, q̇d2, q̈d1, q̈d2)`` at the measurement; node ``k`` is at
    ``t0 + k h`` and the reference is extrapolated with ``q̈d`` held (exact for a set point).
    ``ur_k`` is the nominal inverse dynamics on it (viscous and Coulomb friction included)
    minus ``d``: the input that holds the model on the reference, so tracking costs no effort.
    With a lagged actuator ``ur_k`` is also the joint torque that the command ``ur_k`` holds,
    and the reference of the torque states (which the cost does not weight).
    """
    n = ur.shape[0]
    nx = state_size()
    fixed = ref[2] == 0.0 and ref[3] == 0.0 and ref[4] == 0.0 and ref[5] == 0.0
    for k in range(n + 1):
        if fixed and k > 0:  # a set point: every node is the first (the same arithmetic)
            for j in range(nx):
                xr[k, j] = xr[0, j]
            if k < n:
                ur[k, 0], ur[k, 1] = ur[0, 0], ur[0, 1]
            continue
        t = t0 + k * h
        for j in range(2):
            xr[k, j] = ref[j] + ref[2 + j] * t + 0.5 * ref[4 + j] * t * t
            xr[k, 2 + j] = ref[2 + j] + ref[4 + j] * t
        if k < n:
            tau1, tau2 = inverse_dynamics_elements(
                xr[k, 0], xr[k, 1], xr[k, 2], xr[k, 3], ref[4], ref[5],
                model[0], model[1], model[2], model[3], model[4], model[5], model[6],
            )  # fmt: skip
            ur[k, 0] = tau1 + model[7] * np.sign(xr[k, 2]) - d[0]
            ur[k, 1] = tau2 + model[8] * np.sign(xr[k, 3]) - d[1]
        if nx == NX_ACTUATED:
            last = k if k < n else n - 1
            xr[k, 4], xr[k, 5] = ur[last, 0], ur[last, 1]


def stage_cost(x, xr, w, scale):
    """``scale · Σ_j w_j (x_j - xr_j)²`` over the state's entries."""
    total = 0.0
    for j in range(state_size()):
        e = x[j] - xr[j]
        total += w[j] * e * e
    return scale * total


def input_cost(u, ur, r, h):
    """``h Σ_j r_j (u_j - ur_j)²``."""
    total = 0.0
    for j in range(NU):
        e = u[j] - ur[j]
        total += r[j] * e * e
    return h * total


def rollout_linearized(x0, us, d, model, h, n, xr, ur, w, r, wt, xs, a, b):
    """Simulate the plan ``us`` from ``x0`` into ``xs`` (N+1, nx) and return its cost.

    Each interval is linearized on the way (``a``, ``b``: the Jacobians of
    :func:`interval_linearized`, whose states are :func:`interval_next`'s to the bit).
    """
    steps = us.shape[0]
    for j in range(state_size()):
        xs[0, j] = x0[j]
    cost = 0.0
    for k in range(steps):
        cost += stage_cost(xs[k], xr[k], w, h) + input_cost(us[k], ur[k], r, h)
        interval_linearized(xs[k], us[k], d, model, h / n, n, xs[k + 1], a[k], b[k])
    return cost + stage_cost(xs[steps], xr[steps], w, wt)


def box_qp(h11, h12, h22, g1, g2, lo1, hi1, lo2, hi2):
    """Minimize ``½ sᵀ H s + gᵀ s`` over ``lo <= s <= hi`` (``H`` positive definite, 2-D).

    Returns ``(s1, s2, free1, free2)``: the minimizer and, per coordinate, 1.0 where it is not
    held at a bound. The unconstrained minimizer if it lies in the box; else the best of the
    four edges (one coordinate at a bound, the other at its clamped optimum), which holds the
    minimum of a convex function over a box whose interior does not.
    """
    det = h11 * h22 - h12 * h12
    s1 = (h12 * g2 - h22 * g1) / det
    s2 = (h12 * g1 - h11 * g2) / det
    if lo1 <= s1 <= hi1 and lo2 <= s2 <= hi2:
        return s1, s2, 1.0, 1.0
    best = np.inf
    b1, b2, f1, f2 = 0.0, 0.0, 0.0, 0.0
    for e in range(4):
        if e < 2:
            c1 = lo1 if e == 0 else hi1
            free = -(g2 + h12 * c1) / h22
            c2 = min(max(free, lo2), hi2)
            e1, e2 = 0.0, 1.0 if c2 == free else 0.0
        else:
            c2 = lo2 if e == 2 else hi2
            free = -(g1 + h12 * c2) / h11
            c1 = min(max(free, lo1), hi1)
            e1, e2 = 1.0 if c1 == free else 0.0, 0.0
        value = 0.5 * (h11 * c1 * c1 + 2.0 * h12 * c1 * c2 + h22 * c2 * c2) + g1 * c1 + g2 * c2
        if value < best:
            best, b1, b2, f1, f2 = value, c1, c2, e1, e2
    return b1, b2, f1, f2


def backward_pass(xs, us, xr, ur, a, b, w, r, wt, h, lo, hi, kff, kfb, vx, vxx, va, vb, qux,
                  tmp):  # fmt: skip
    """Riccati recursion over the linearized plan; fills ``kff`` (N, 2) and ``kfb`` (N, 2, nx).

    Returns the predicted change of the cost for a full step, split as ``(dv1, dv2)``: a step
    ``α`` is predicted to change the cost by ``α dv1 + α² dv2`` (negative: a decrease).
    ``vx``, ``vxx``, ``va``, ``vb``, ``qux``, ``tmp`` are scratch (nx,), (nx, nx), (nx, nx),
    (nx, 2), (2, nx), (nx,), ``nx`` the state's size.
    """
    nx = state_size()
    steps = us.shape[0]
    for i in range(nx):
        vx[i] = 2.0 * wt * w[i] * (xs[steps, i] - xr[steps, i])
        for j in range(nx):
            vxx[i, j] = 2.0 * wt * w[i] if i == j else 0.0
    dv1 = 0.0
    dv2 = 0.0
    for k in range(steps - 1, -1, -1):
        ak, bk = a[k], b[k]
        for i in range(nx):
            for j in range(nx):
                s = 0.0
                for m in range(nx):
                    s += vxx[i, m] * ak[m, j]
                va[i, j] = s
            for j in range(NU):
                s = 0.0
                for m in range(nx):
                    s += vxx[i, m] * bk[m, j]
                vb[i, j] = s
        # Q_u, Q_uu, Q_ux
        qu0 = 2.0 * h * r[0] * (us[k, 0] - ur[k, 0])
        qu1 = 2.0 * h * r[1] * (us[k, 1] - ur[k, 1])
        for m in range(nx):
            qu0 += bk[m, 0] * vx[m]
            qu1 += bk[m, 1] * vx[m]
        q00 = 2.0 * h * r[0]
        q01 = 0.0
        q11 = 2.0 * h * r[1]
        for m in range(nx):
            q00 += bk[m, 0] * vb[m, 0]
            q01 += bk[m, 0] * vb[m, 1]
            q11 += bk[m, 1] * vb[m, 1]
        qux0, qux1 = qux[0], qux[1]
        for j in range(nx):
            s0 = 0.0
            s1 = 0.0
            for m in range(nx):
                s0 += bk[m, 0] * va[m, j]
                s1 += bk[m, 1] * va[m, j]
            qux0[j], qux1[j] = s0, s1
        s1_, s2_, free1, free2 = box_qp(
            q00, q01, q11, qu0, qu1,
            lo[0] - us[k, 0], hi[0] - us[k, 0], lo[1] - us[k, 1], hi[1] - us[k, 1],
        )  # fmt: skip
        kff[k, 0], kff[k, 1] = s1_, s2_
        if free1 != 0.0 and free2 != 0.0:
            det = q00 * q11 - q01 * q01
            for j in range(nx):
                kfb[k, 0, j] = (q01 * qux1[j] - q11 * qux0[j]) / det
                kfb[k, 1, j] = (q01 * qux0[j] - q00 * qux1[j]) / det
        else:
            for j in range(nx):
                kfb[k, 0, j] = -qux0[j] / q00 if free1 != 0.0 else 0.0
                kfb[k, 1, j] = -qux1[j] / q11 if free2 != 0.0 else 0.0
        dv1 += s1_ * qu0 + s2_ * qu1
        dv2 += 0.5 * (q00 * s1_ * s1_ + 2.0 * q01 * s1_ * s2_ + q11 * s2_ * s2_)
        # V_x = Q_x + Kᵀ Q_uu k + Kᵀ Q_u + Q_uxᵀ k;  V_xx = Q_xx + Kᵀ Q_uu K + Kᵀ Q_ux + Q_uxᵀ K
        quk0 = q00 * s1_ + q01 * s2_
        quk1 = q01 * s1_ + q11 * s2_
        for j in range(nx):
            s = 2.0 * h * w[j] * (xs[k, j] - xr[k, j])
            for m in range(nx):
                s += ak[m, j] * vx[m]
            k0, k1 = kfb[k, 0, j], kfb[k, 1, j]
            s += k0 * (quk0 + qu0) + k1 * (quk1 + qu1) + qux0[j] * s1_ + qux1[j] * s2_
            tmp[j] = s
        for i in range(nx):
            vx[i] = tmp[i]
        for i in range(nx):
            ki0, ki1 = kfb[k, 0, i], kfb[k, 1, i]
            for j in range(i, nx):
                kj0, kj1 = kfb[k, 0, j], kfb[k, 1, j]
                s = 2.0 * h * w[i] if i == j else 0.0
                for m in range(nx):
                    s += ak[m, i] * va[m, j]
                s += ki0 * (q00 * kj0 + q01 * kj1) + ki1 * (q01 * kj0 + q11 * kj1)
                s += ki0 * qux0[j] + ki1 * qux1[j] + qux0[i] * kj0 + qux1[i] * kj1
                vxx[i, j] = s  # V_xx is no longer needed: va, vb hold its products
                vxx[j, i] = s
    return dv1, dv2


def forward_pass(x0, xs, us, kff, kfb, alpha, d, model, h, n, xr, ur, w, r, wt, lo, hi,
                 new_xs, new_us):  # fmt: skip
    """Roll out ``u = clamp(ū + α k + K (x - x̄))`` into ``new_xs``, ``new_us``; return its cost."""
    nx = state_size()
    steps = us.shape[0]
    for j in range(nx):
        new_xs[0, j] = x0[j]
    cost = 0.0
    for k in range(steps):
        for i in range(NU):
            u = us[k, i] + alpha * kff[k, i]
            for j in range(nx):
                u += kfb[k, i, j] * (new_xs[k, j] - xs[k, j])
            new_us[k, i] = min(max(u, lo[i]), hi[i])
        cost += stage_cost(new_xs[k], xr[k], w, h) + input_cost(new_us[k], ur[k], r, h)
        interval_next(new_xs[k], new_us[k], d, model, h / n, n, new_xs[k + 1])
    return cost + stage_cost(new_xs[steps], xr[steps], w, wt)


def ilqr(x0, us, d, model, h, n, xr, ur, w, r, wt, lo, hi, iterations, line_search, tol, work):
    """Improve the plan ``us`` (N, 2) in place by at most ``iterations`` iLQR iterations.

    Returns ``(status, iterations_run, cost)`` (:data:`STATUS_CONVERGED`, :data:`STATUS_BUDGET`
    or :data:`STATUS_FALLBACK`). On a fallback ``us`` holds the plan it was given.
    """
    xs, new_xs, new_us, a, b, kff, kfb, vx, vxx, va, vb, qux, tmp = work
    cost = rollout_linearized(x0, us, d, model, h, n, xr, ur, w, r, wt, xs, a, b)
    if not np.isfinite(cost):
        return STATUS_FALLBACK, 0, cost
    steps = us.shape[0]
    accepted = False
    for it in range(iterations):
        if it > 0:  # the first linearization came with the rollout
            for k in range(steps):
                interval_linearized(xs[k], us[k], d, model, h / n, n, new_xs[k + 1], a[k], b[k])
        dv1, dv2 = backward_pass(xs, us, xr, ur, a, b, w, r, wt, h, lo, hi, kff, kfb, vx, vxx,
                                 va, vb, qux, tmp)  # fmt: skip
        if not (np.isfinite(dv1) and np.isfinite(dv2)):
            return (STATUS_BUDGET if accepted else STATUS_FALLBACK), it, cost
        if -(dv1 + dv2) <= tol * (1.0 + abs(cost)):
            return STATUS_CONVERGED, it, cost
        step_taken = False
        for feedback in range(2):  # with the feedback; then, if no step helped, without it
            if feedback == 1:
                kfb[:] = 0.0
            alpha = 1.0
            for _ in range(line_search + 1):
                new_cost = forward_pass(x0, xs, us, kff, kfb, alpha, d, model, h, n, xr, ur, w,
                                        r, wt, lo, hi, new_xs, new_us)  # fmt: skip
                if np.isfinite(new_cost) and new_cost < cost:
                    step_taken = True
                    break
                alpha *= 0.5
            if step_taken:
                break
        if not step_taken:
            return (STATUS_BUDGET if accepted else STATUS_FALLBACK), it + 1, cost
        accepted = True
        cost = new_cost
        for k in range(steps + 1):
            for j in range(state_size()):
                xs[k, j] = new_xs[k, j]
            if k < steps:
                us[k, 0], us[k, 1] = new_us[k, 0], new_us[k, 1]
    return STATUS_BUDGET, iterations, cost


def make_work(steps):
    """Scratch arrays of one arm's solve (reused arm after arm)."""
    nx = state_size()
    return (
        np.empty((steps + 1, nx)), np.empty((steps + 1, nx)), np.empty((steps, NU)),
        np.empty((steps, nx, nx)), np.empty((steps, nx, NU)), np.empty((steps, NU)),
        np.empty((steps, NU, nx)), np.empty(nx), np.empty((nx, nx)), np.empty((nx, nx)),
        np.empty((nx, NU)), np.empty((NU, nx)), np.empty(nx),
    )  # fmt: skip


def shift_plan(us, shift, out):
    """``out_k = us(k + shift)`` by linear interpolation, the last input held past the end."""
    steps = us.shape[0]
    for k in range(steps):
        s = k + shift
        j = int(np.floor(s))
        if j >= steps - 1:
            out[k, 0], out[k, 1] = us[steps - 1, 0], us[steps - 1, 1]
        else:
            f = s - j
            out[k, 0] = us[j, 0] + (us[j + 1, 0] - us[j, 0]) * f
            out[k, 1] = us[j, 1] + (us[j + 1, 1] - us[j, 1]) * f


def solve_arms(x0s, refs, t0, dists, plans, has_plan, model, h, n, w, r, wt, lo, hi, shift,
               iterations, cold_iterations, line_search, tol, tau, status, iters):  # fmt: skip
    """Solve the MPC problem of every arm; write the first input of each plan into ``tau``.

    Args:
        x0s: Initial states (A, nx): the measured ``(q, q̇)``, predicted through a delay, with
            the joint torques where the model has a lagged actuator.
        refs: References ``(qd, q̇d, q̈d)`` at the measurement (A, 6).
        t0: Time from the measurement to the plan's first node (s): the transport delay.
        dists: Torques ``d`` the model adds to the input (A, 2).
        plans: Each arm's plan (A, N, 2): the previous one on entry (used where ``has_plan``),
            the new one on return.
        has_plan: 1.0 where ``plans`` holds a previous plan (A,); set to 1.0 on return.
        model: The nominal model row (:data:`~baselines.mpc_model.MODEL_SIZE`).
        h: The interval (s).
        n: RK4 steps per interval.
        w: State weights ``(W_q, W_v)``, zero for the torques (nx,).
        r: Input weights (2,).
        wt: Terminal weight.
        lo: Lower input bounds (2,).
        hi: Upper input bounds (2,).
        shift: Intervals elapsed since the previous plan (``dt / h``).
        iterations: Iteration budget from a previous plan.
        cold_iterations: Iteration budget without one.
        line_search: Step halvings tried per iteration.
        tol: Relative convergence tolerance on the predicted decrease.
        tau: Out: the inputs to apply (A, 2).
        status: Out: each arm's status (A,).
        iters: Out: each arm's iterations (A,).
    """
    arms = x0s.shape[0]
    steps = plans.shape[1]
    work = make_work(steps)
    xr = np.empty((steps + 1, state_size()))
    ur = np.empty((steps, NU))
    us = np.empty((steps, NU))
    warm = np.empty((steps, NU))
    for i in range(arms):
        reference_plan(refs[i], t0, dists[i], model, h, xr, ur)
        if has_plan[i] != 0.0:
            shift_plan(plans[i], shift, warm)
            budget = iterations
        else:  # cold start: the reference's holding torque, clipped
            for k in range(steps):
                for j in range(NU):
                    warm[k, j] = min(max(ur[k, j], lo[j]), hi[j])
            budget = cold_iterations
        for k in range(steps):
            us[k, 0], us[k, 1] = warm[k, 0], warm[k, 1]
        code, used, _ = ilqr(x0s[i], us, dists[i], model, h, n, xr, ur, w, r, wt, lo, hi,
                             budget, line_search, tol, work)  # fmt: skip
        status[i], iters[i] = code, used
        for k in range(steps):
            plans[i, k, 0], plans[i, k, 1] = us[k, 0], us[k, 1]
        has_plan[i] = 1.0
        t1, t2 = us[0, 0], us[0, 1]
        if not (np.isfinite(t1) and np.isfinite(t2)):
            t1, t2 = 0.0, 0.0
        tau[i, 0], tau[i, 1] = t1, t2


def predict_through_delay(x0s, pending, dists, model, dt, n, out):
    """The states ``out`` (A, nx) the commands already sent will have brought the arms to.

    ``pending`` (A, k, 2) holds each arm's ``k`` commands sent but not yet applied, oldest
    first; each is applied over one control period ``dt`` (``n`` RK4 steps of the model with
    ``d`` added, as in :func:`~baselines.mpc_model.interval_next`, which reads its state before
    writing) from ``x0s``: the measured states, with the joint torques where the model has them.
    """
    for i in range(x0s.shape[0]):
        for j in range(state_size()):
            out[i, j] = x0s[i, j]
        for c in range(pending.shape[1]):
            interval_next(out[i], pending[i, c], dists[i], model, dt / n, n, out[i])


def update_disturbances(memory, start, x, model, dt, n, gain):
    """The input-disturbance observer of offset-free MPC, for every arm (rows of ``memory``).

    ``memory[i, start:]`` holds ``(has_previous, d1, d2, u_prev (2), x_prev (nx))``, ``x`` the
    new states (A, nx) (only their velocities are read). Where there is a previous step: predict
    the velocity over it, ``v̂ = F_dt(x_prev, u_prev + d)`` (``n`` RK4 steps of ``dt / n`` with
    the model's Coulomb torque, as in :func:`~baselines.mpc_model.interval_next`), and move
    ``d`` by ``gain · B_v⁻¹ (v - v̂)`` with ``B_v = ∂v̂/∂d``, the velocity block of the step's
    Jacobian with respect to a torque held over it (exact for the ideal actuator, where ``d``
    and ``u`` enter alike; with a lag, taken with the joint torques held at the step's start,
    the observer's gain, while ``v̂`` is the lagged model's). A non-finite correction leaves
    ``d`` as it is.
    """
    nx = state_size()
    prev = np.empty(nx)
    pred = np.empty(nx)
    dist = np.empty(NU)
    for i in range(x.shape[0]):
        if memory[i, start] == 0.0:
            continue
        o = start + 5
        d1, d2 = memory[i, start + 1], memory[i, start + 2]
        u1, u2 = memory[i, start + 3], memory[i, start + 4]
        for j in range(nx):
            prev[j] = memory[i, o + j]
        held1, held2 = (prev[4], prev[5]) if nx == NX_ACTUATED else (u1, u2)
        t1, t2 = model_torque(held1, held2, prev[2], prev[3], d1, d2, model[7], model[8])
        _, _, v1, v2, rows = rk4_substeps_jacobian_elements(
            prev[0], prev[1], prev[2], prev[3], t1, t2,
            model[0], model[1], model[2], model[3], model[4], model[5], model[6], dt / n, n,
        )  # fmt: skip
        if nx == NX_ACTUATED:
            dist[0], dist[1] = d1, d2
            interval_next(prev, memory[i, start + 3 : start + 5], dist, model, dt / n, n, pred)
            v1, v2 = pred[2], pred[3]
        b11, b12, b21, b22 = rows[2][4], rows[2][5], rows[3][4], rows[3][5]
        e1, e2 = x[i, 2] - v1, x[i, 3] - v2
        det = b11 * b22 - b12 * b21
        c1 = (b22 * e1 - b12 * e2) / det
        c2 = (b11 * e2 - b21 * e1) / det
        if np.isfinite(c1) and np.isfinite(c2):
            memory[i, start + 1] = d1 + gain * c1
            memory[i, start + 2] = d2 + gain * c2


SOLVER_FUNCTIONS: Final = (
    reference_plan,
    stage_cost,
    input_cost,
    rollout_linearized,
    box_qp,
    backward_pass,
    forward_pass,
    ilqr,
    make_work,
    shift_plan,
    solve_arms,
    predict_through_delay,
    update_disturbances,
)
"""The solver, callees first (compiled after :data:`~baselines.mpc_model.MODEL_FUNCTIONS`,
over the arm's and the actuator's element functions)."""

_elements = jit_family(
    *dynamics.STEP_ELEMENTS,
    rk4_substeps_elements,
    inverse_dynamics_elements,
    *dynamics.LINEARIZE_ELEMENTS,
    lagged_torque_elements,
    actuator_torque_elements,
)
SOLVER: Final = jit_family(*MODEL_FUNCTIONS, *SOLVER_FUNCTIONS, over=vars(_elements))
"""The model and the solver compiled for the ideal actuator (interpreted without Numba): a
namespace of the functions by name (``SOLVER.solve_arms``, ...)."""
ACTUATED_SOLVER: Final = jit_family(
    *MODEL_FUNCTIONS, *SOLVER_FUNCTIONS, over=vars(_elements),
    replace={"state_size": actuated_state_size},
)  # fmt: skip
""":data:`SOLVER` for the lagged actuator: the state ``(q, q̇, τ)``."""
