"""The batched step: one compiled loop over arms that every env (single or vector) calls.

Packed per-arm arrays (rows = arms):

* ``x`` (N, 4) float64: true state ``(q1, q2, dq1, dq2)``; ``k`` (N,) int64: step counter,
  ``t = k * dt``.
* ``plant`` (N, 9): the base parameters ``a1 .. a5``
  (:func:`~two_link_env.dynamics.base_parameters`), ``b1, b2, max_torque1, max_torque2``
  (:data:`PLANT_COLUMNS`).
* ``terms`` (N, T, 6): disturbance terms (:mod:`two_link_env.disturbances`).
* ``ref`` (N, 2, 6): reference table (:mod:`two_link_env.tasks`).
* ``noise`` (N, 4): measurement noise added to ``(q, dq)`` for this observation.
* ``weights`` (4,): tracking, velocity, control weights and the divergence penalty.

Outputs (written in place): ``obs`` (N, OBS_DIM) float32, ``out`` (N, :data:`OUT_COLUMNS`)
float64 with the reward, its terms, the applied and disturbance torques, the reference, the
post-step true state and the time (columns by name: :data:`OUT`, and slices such as
:data:`OUT_Q`), and
``diverged`` (N,) bool.

Speed: arms are stepped :data:`BLOCK` at a time. Their states, torques and plants are gathered
into the columns of a small scratch array, and the disturbance terms, the RK4 loop and the end of
the step run over those columns with the arm index innermost, so the compiler turns them into
SIMD code (AVX2 here: four arms per instruction); a short scalar pass stores the results.
That needs the physics inlined and free of library calls, hence the polynomial
:func:`~two_link_env.trig.sincos_poly` compiled in place of libm's ``sin``/``cos`` wherever the
kernel calls ``sincos`` (the model, the disturbance terms, the observation's cos/sin features),
and no per-arm array views (each would cost a reference count). The NumPy functions keep libm,
so :func:`~two_link_env.dynamics.rk4_step` and
:func:`~two_link_env.disturbances.disturbance_torque` differ from the kernel in the last bits;
a sinusoidal reference (:func:`~two_link_env.tasks.reference_elements`) uses libm in both.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np

from two_link_env import _jit, dynamics
from two_link_env._jit import jit_family
from two_link_env.actions import action_to_torque_elements
from two_link_env.disturbances import disturbance_term_elements
from two_link_env.dynamics import rk4_step_elements
from two_link_env.observation import observation_elements
from two_link_env.tasks import (
    reference_elements,
    reference_setpoint_elements,
    reference_sinusoid_elements,
)
from two_link_env.trig import sincos, sincos_poly

PLANT_COLUMNS: Final = ("a1", "a2", "a3", "a4", "a5", "b1", "b2", "max_torque1", "max_torque2")


class OutColumns(NamedTuple):
    """Index of every ``out`` column by name; the fields, in order, are the columns."""

    reward: int
    reward_tracking: int
    reward_velocity: int
    reward_control: int
    reward_divergence: int
    tau1: int
    tau2: int
    tau_dist1: int
    tau_dist2: int
    qd1: int
    qd2: int
    dqd1: int
    dqd2: int
    ddqd1: int
    ddqd2: int
    q1: int
    q2: int
    dq1: int
    dq2: int
    t: int


OUT_COLUMNS: Final = OutColumns._fields
"""Columns of the ``out`` array."""

OUT: Final = OutColumns(*range(len(OUT_COLUMNS)))
"""Index of every ``out`` column by name (``out[i, OUT.q1]``): the only place the layout is
written down; the compiled code reads it as constants, the envs through the slices below."""


def _pair(first: int) -> slice:
    return slice(first, first + 2)


OUT_REWARD: Final = slice(OUT.reward, OUT.reward_divergence + 1)
"""The reward and its four terms."""
OUT_TAU: Final = _pair(OUT.tau1)
OUT_TAU_DIST: Final = _pair(OUT.tau_dist1)
OUT_QD: Final = _pair(OUT.qd1)
OUT_DQD: Final = _pair(OUT.dqd1)
OUT_DDQD: Final = _pair(OUT.ddqd1)
OUT_REF: Final = slice(OUT.qd1, OUT.ddqd2 + 1)
"""The reference ``qd1, qd2, dqd1, dqd2, ddqd1, ddqd2``."""
OUT_Q: Final = _pair(OUT.q1)
OUT_DQ: Final = _pair(OUT.dq1)
OUT_STATE: Final = slice(OUT.q1, OUT.dq2 + 1)
"""The post-step true state ``q1, q2, dq1, dq2``."""
OUT_TIME: Final = OUT.t

ERR_NONFINITE_ACTION: Final = -1

MAX_STATE_ANGLE: Final = 1e8
"""An arm whose angle leaves ``±MAX_STATE_ANGLE`` rad counts as diverged, like a non-finite state
or ``|dq| > max_speed``: together these bound every state the kernel keeps (starts lie within
1e6 rad; the compiled sin/cos is exact to about 1e8 rad), so the observation stays finite."""

BLOCK: Final = 128
"""Arms stepped together in the SIMD passes (their scratch, 50 KB, stays in the L1/L2 cache)."""

W_X_OLD: Final = 24
W_NOISE: Final = 28
W_T1: Final = 32
W_REF: Final = 33
W_QD: Final = 39
W_TRIG: Final = 45
W_BAD: Final = 49
SCRATCH_ROWS: Final = 50
"""Rows of a block's scratch: the state (0-3: before, then after the step), total torque (4-5),
plant (6-12), applied and disturbance torques (13-16), time (17), one disturbance-table row
(18-23), then from ``W_X_OLD``: the state before the step (4), the measurement noise (4), the
time after the step (1), each joint's set-point row ``q_start, q_goal, move_time`` (6), the
reference ``qd1, qd2, dqd1, dqd2, ddqd1, ddqd2`` (6), ``sin, cos`` of both measured angles (4)
and the divergence flag (1)."""

prange = _jit._numba.prange if _jit.HAVE_NUMBA else range


def rk4_block(w, n, h, substeps):
    """``substeps`` RK4 steps of size ``h`` of columns ``0 <= j < n`` of the scratch, in place.

    Rows of ``w``: state (0-3), total torque (4-5), plant (6-12). The loop over arms is
    innermost and branch-free, so the compiler runs it as SIMD; every lane does exactly the
    scalar arithmetic of :func:`~two_link_env.dynamics.rk4_step_elements`.
    """
    for _ in range(substeps):
        for j in range(n):
            w[0, j], w[1, j], w[2, j], w[3, j] = rk4_step_elements(
                w[0, j], w[1, j], w[2, j], w[3, j], w[4, j], w[5, j],
                w[6, j], w[7, j], w[8, j], w[9, j], w[10, j], w[11, j], w[12, j], h,
            )  # fmt: skip


def add_term_block(w, n):
    """Add the disturbance term gathered in rows 18-23 of ``w`` to rows 15-16 (``d1``, ``d2``).

    Row 17 is each arm's time. Branch-free over the arms, so it vectorizes like
    :func:`rk4_block`.
    """
    for j in range(n):
        v1, v2 = disturbance_term_elements(
            w[18, j], w[19, j], w[20, j], w[21, j], w[22, j], w[23, j], w[17, j]
        )
        w[15, j] += v1
        w[16, j] += v2


def store_arm(i, obs, out, t, q1, q2, dq1, dq2, qd1, qd2, dqd1, dqd2, ddqd1, ddqd2, sin1, cos1,
              sin2, cos2, n1, n2, n3, n4):  # fmt: skip
    """Write arm ``i``'s reference, true state and time into ``out`` and its observation.

    ``sin1 .. cos2`` are those of the measured angles ``q + n``; ``n1 .. n4`` is the noise.
    """
    out[i, OUT.qd1], out[i, OUT.qd2] = qd1, qd2
    out[i, OUT.dqd1], out[i, OUT.dqd2] = dqd1, dqd2
    out[i, OUT.ddqd1], out[i, OUT.ddqd2] = ddqd1, ddqd2
    out[i, OUT.q1], out[i, OUT.q2], out[i, OUT.dq1], out[i, OUT.dq2] = q1, q2, dq1, dq2
    out[i, OUT.t] = t
    observation_elements(
        obs, i, sin1, cos1, sin2, cos2, q1 + n1, q2 + n2, dq1 + n3, dq2 + n4,
        qd1, qd2, dqd1, dqd2, ddqd1, ddqd2,
    )  # fmt: skip


def observe_arm(i, x, k, ref, noise, dt, obs, out):
    """Write arm ``i``'s reference, state and time (``out``) and its observation (``obs``).

    The reset path; a step computes the same values a block at a time (:func:`step_block`).
    """
    t = k[i] * dt
    qd1, dqd1, ddqd1 = reference_elements(
        ref[i, 0, 0], ref[i, 0, 1], ref[i, 0, 2], ref[i, 0, 3], ref[i, 0, 4], ref[i, 0, 5], t
    )
    qd2, dqd2, ddqd2 = reference_elements(
        ref[i, 1, 0], ref[i, 1, 1], ref[i, 1, 2], ref[i, 1, 3], ref[i, 1, 4], ref[i, 1, 5], t
    )
    s1, c1 = sincos(x[i, 0] + noise[i, 0])
    s2, c2 = sincos(x[i, 1] + noise[i, 1])
    store_arm(
        i, obs, out, t, x[i, 0], x[i, 1], x[i, 2], x[i, 3], qd1, qd2, dqd1, dqd2, ddqd1, ddqd2,
        s1, c1, s2, c2, noise[i, 0], noise[i, 1], noise[i, 2], noise[i, 3],
    )  # fmt: skip


def observe_arms(x, k, ref, noise, dt, rows, obs, out):
    """Write the observation and reference of arms ``rows`` without stepping (used at reset)."""
    for n in range(rows.shape[0]):
        observe_arm(rows[n], x, k, ref, noise, dt, obs, out)


def finish_block(w, n, max_speed):
    """The branch-free part of a step's end for ``n`` arms of the scratch (vectorizes).

    Keeps the old state where the new one is non-finite, faster than ``max_speed`` or beyond
    ``±MAX_STATE_ANGLE`` (and flags it in row ``W_BAD``), then computes each arm's set-point
    reference at the new time and the sin/cos of its measured angles. Sinusoidal references are
    added per arm afterwards.
    """
    for j in range(n):
        q1, q2, dq1, dq2 = w[0, j], w[1, j], w[2, j], w[3, j]
        ok = (
            np.isfinite(q1) & np.isfinite(q2) & np.isfinite(dq1) & np.isfinite(dq2)
            & (abs(dq1) <= max_speed) & (abs(dq2) <= max_speed)
            & (abs(q1) <= MAX_STATE_ANGLE) & (abs(q2) <= MAX_STATE_ANGLE)
        )  # fmt: skip
        w[0, j] = q1 if ok else w[W_X_OLD, j]
        w[1, j] = q2 if ok else w[W_X_OLD + 1, j]
        w[2, j] = dq1 if ok else w[W_X_OLD + 2, j]
        w[3, j] = dq2 if ok else w[W_X_OLD + 3, j]
        w[W_BAD, j] = 0.0 if ok else 1.0
    for c in range(2):  # the loops are kept small: few rows per loop, so that each vectorizes
        r = W_REF + 3 * c
        for j in range(n):
            w[W_QD + c, j], w[W_QD + 2 + c, j], w[W_QD + 4 + c, j] = reference_setpoint_elements(
                w[r, j], w[r + 1, j], w[r + 2, j], w[W_T1, j]
            )
        for j in range(n):
            w[W_TRIG + 2 * c, j], w[W_TRIG + 2 * c + 1, j] = sincos(w[c, j] + w[W_NOISE + c, j])


def step_block(lo, hi, x, k, action, active, plant, terms, ref, noise, dt, substeps, weights,
               max_speed, obs, out, diverged, w):  # fmt: skip
    """Advance arms ``lo <= i < hi`` (at most :data:`BLOCK`) with ``active[i]``; ``w``: scratch.

    Gather each arm's state, torques, plant, reference row and noise into the columns of ``w``
    (the disturbance term by term for all arms, so that it vectorizes too); integrate them all
    in :func:`rk4_block`; check and observe them all in :func:`finish_block`; then, per active
    arm, add a sinusoidal reference, compute the reward and store. Inactive arms go through the
    branch-free passes too, but nothing of theirs is written.
    """
    n = hi - lo
    for j in range(n):
        i = lo + j
        for c in range(4):
            w[c, j] = x[i, c]
            w[W_X_OLD + c, j] = x[i, c]
            w[W_NOISE + c, j] = noise[i, c]
        for c in range(7):
            w[6 + c, j] = plant[i, c]
        w[13, j] = action_to_torque_elements(action[i, 0], plant[i, 7])
        w[14, j] = action_to_torque_elements(action[i, 1], plant[i, 8])
        w[15, j], w[16, j] = 0.0, 0.0
        w[17, j] = k[i] * dt
        w[W_T1, j] = (k[i] + 1) * dt
        for c in range(3):
            w[W_REF + c, j] = ref[i, 0, c]
            w[W_REF + 3 + c, j] = ref[i, 1, c]
    for r in range(terms.shape[1]):  # row by row, in the order disturbance_elements adds them
        for j in range(n):
            for c in range(6):
                w[18 + c, j] = terms[lo + j, r, c]
        add_term_block(w, n)
    for j in range(n):
        w[4, j], w[5, j] = w[13, j] + w[15, j], w[14, j] + w[16, j]
    rk4_block(w, n, dt / substeps, substeps)
    finish_block(w, n, max_speed)
    for j in range(n):
        i = lo + j
        if not active[i]:
            continue
        q1, q2, dq1, dq2 = w[0, j], w[1, j], w[2, j], w[3, j]
        bad = w[W_BAD, j] != 0.0
        diverged[i] = bad
        x[i, 0], x[i, 1], x[i, 2], x[i, 3] = q1, q2, dq1, dq2
        k[i] += 1
        t = w[W_T1, j]
        qd1, qd2 = w[W_QD, j], w[W_QD + 1, j]
        dqd1, dqd2 = w[W_QD + 2, j], w[W_QD + 3, j]
        ddqd1, ddqd2 = w[W_QD + 4, j], w[W_QD + 5, j]
        if ref[i, 0, 3] != 0.0:
            qd1, dqd1, ddqd1 = reference_sinusoid_elements(
                qd1, dqd1, ddqd1, ref[i, 0, 3], ref[i, 0, 4], ref[i, 0, 5], t
            )
        if ref[i, 1, 3] != 0.0:
            qd2, dqd2, ddqd2 = reference_sinusoid_elements(
                qd2, dqd2, ddqd2, ref[i, 1, 3], ref[i, 1, 4], ref[i, 1, 5], t
            )
        e1, e2 = q1 - qd1, q2 - qd2
        de1, de2 = dq1 - dqd1, dq2 - dqd2
        tau1, tau2 = w[13, j], w[14, j]
        a1, a2 = tau1 / plant[i, 7], tau2 / plant[i, 8]
        r_track = -weights[0] * np.sqrt(e1 * e1 + e2 * e2)
        r_vel = -weights[1] * (de1 * de1 + de2 * de2)
        r_ctrl = -weights[2] * (a1 * a1 + a2 * a2)
        r_div = -weights[3] if bad else 0.0
        out[i, OUT.reward] = r_track + r_vel + r_ctrl + r_div
        out[i, OUT.reward_tracking], out[i, OUT.reward_velocity] = r_track, r_vel
        out[i, OUT.reward_control], out[i, OUT.reward_divergence] = r_ctrl, r_div
        out[i, OUT.tau1], out[i, OUT.tau2] = tau1, tau2
        out[i, OUT.tau_dist1], out[i, OUT.tau_dist2] = w[15, j], w[16, j]
        store_arm(
            i, obs, out, t, q1, q2, dq1, dq2, qd1, qd2, dqd1, dqd2, ddqd1, ddqd2,
            w[W_TRIG, j], w[W_TRIG + 1, j], w[W_TRIG + 2, j], w[W_TRIG + 3, j],
            w[W_NOISE, j], w[W_NOISE + 1, j], w[W_NOISE + 2, j], w[W_NOISE + 3, j],
        )  # fmt: skip


def step_range(lo, hi, x, k, action, active, plant, terms, ref, noise, dt, substeps, weights,
               max_speed, obs, out, diverged):  # fmt: skip
    """Advance arms ``lo <= i < hi`` with ``active[i]`` by one control period (no checks).

    Per arm: clip the action and scale it to N·m; evaluate the disturbance at the start of the
    period; integrate ``substeps`` RK4 steps with both torques held; on a non-finite or absurd
    result (``|dq| > max_speed`` or ``|q| > MAX_STATE_ANGLE``) keep the previous state and flag
    ``diverged``; then compute the
    observation, and the reward on the post-step state. Inactive arms are left untouched. The
    arms go through :func:`step_block` :data:`BLOCK` at a time; no arm's result depends on the
    block it is in.
    """
    w = np.empty((SCRATCH_ROWS, min(BLOCK, hi - lo)))
    for b in range(lo, hi, BLOCK):
        step_block(b, min(b + BLOCK, hi), x, k, action, active, plant, terms, ref, noise, dt,
                   substeps, weights, max_speed, obs, out, diverged, w)  # fmt: skip


def actions_finite(action, active):
    """Whether the actions of every active arm are finite (NaN/inf are refused, not clipped)."""
    for i in range(action.shape[0]):
        if active[i] and not (np.isfinite(action[i, 0]) and np.isfinite(action[i, 1])):
            return False
    return True


def step_arms(x, k, action, plant, terms, ref, noise, dt, substeps, weights, max_speed,
              obs, out, diverged, active):  # fmt: skip
    """Advance every arm with ``active[i]`` by one control period; 0, or -1 on a bad action.

    Returns -1 (and steps no arm) if the action of an active arm is not finite. See
    :func:`step_range` for what a step does.
    """
    if not actions_finite(action, active):
        return ERR_NONFINITE_ACTION
    step_range(0, x.shape[0], x, k, action, active, plant, terms, ref, noise, dt, substeps,
               weights, max_speed, obs, out, diverged)  # fmt: skip
    return 0


def step_arms_parallel(x, k, action, plant, terms, ref, noise, dt, substeps, weights,
                       max_speed, obs, out, diverged, active, n_chunks):  # fmt: skip
    """:func:`step_arms` with the arms split into ``n_chunks`` blocks run on Numba's threads.

    Arms are independent, so every arm's result is bit-identical to the serial kernel's.
    """
    if not actions_finite(action, active):
        return ERR_NONFINITE_ACTION
    n = x.shape[0]
    for c in prange(n_chunks):
        lo, hi = c * n // n_chunks, (c + 1) * n // n_chunks
        step_range(lo, hi, x, k, action, active, plant, terms, ref, noise, dt, substeps,
                   weights, max_speed, obs, out, diverged)  # fmt: skip
    return 0


_elements = jit_family(
    *dynamics.STEP_ELEMENTS,
    action_to_torque_elements,
    disturbance_term_elements,
    reference_setpoint_elements,
    replace={"sincos": sincos_poly},
    inline=True,
)
"""What the SIMD loops call, inlined into them; ``sincos`` is the vectorizable polynomial."""
_scalar = jit_family(
    reference_sinusoid_elements, reference_elements, observation_elements, over=vars(_elements)
)
"""The per-arm formulas of the scalar pass (not inlined: inlining costs compile time only)."""
_compiled = jit_family(
    rk4_block,
    add_term_block,
    finish_block,
    store_arm,
    observe_arm,
    observe_arms,
    actions_finite,
    step_block,
    step_range,
    step_arms,
    over={**vars(_elements), **vars(_scalar)},
)
observe_arms_compiled = _compiled.observe_arms
step_arms_compiled = _compiled.step_arms
step_arms_parallel_compiled = jit_family(
    step_arms_parallel, over={**vars(_elements), **vars(_scalar), **vars(_compiled)}, parallel=True
).step_arms_parallel
"""Without Numba, the rebuilt function interpreted (``prange`` is then ``range``)."""
