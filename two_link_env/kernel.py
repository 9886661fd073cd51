"""The batched step: one compiled loop over arms that every env (single or vector) calls.

Packed per-arm arrays (rows = arms):

* ``x`` (N, 4) float64: true state ``(q1, q2, dq1, dq2)``; ``k`` (N,) int64: step counter,
  ``t = k * dt``.
* ``plant`` (N, :data:`PLANT_COLUMNS`): the base parameters ``a1 .. a5``
  (:func:`~two_link_env.dynamics.base_parameters`), ``b1, b2, max_torque1, max_torque2``, the
  Coulomb levels, motor time constants and rate limits, then the arm's actuator and sensor
  state (joint torques, last measured angles, filtered velocities) and its substep count.
* ``history`` (N, L, 6): per arm, a ring of the last commands (columns 0-1, ``delay`` slots)
  and of the last measurements (columns 2-5, ``sensor delay + 1`` slots).
* ``terms`` (N, T, 6): disturbance terms (:mod:`two_link_env.disturbances`).
* ``ref`` (N, 2, 6): reference table (:mod:`two_link_env.tasks`).
* ``noise`` (N, 4): measurement noise added to ``(q, dq)`` for this observation.
* ``constants`` (:data:`CONSTANTS`): the reward weights, the divergence and limit penalties,
  and the configuration of the actuator, sensor, joint limits and integrator.

Outputs (written in place): ``obs`` (N, OBS_DIM) float32, ``out`` (N, :data:`OUT_COLUMNS`)
float64 with the reward, its terms, the applied and disturbance torques, the reference, the
post-step true state and the time (columns by name: :data:`OUT`, and slices such as
:data:`OUT_Q`), and
``diverged`` (N,) bool.

Two paths. An arm with the ideal actuator and sensor, no Coulomb friction, no joint limits and a
fixed number of substeps takes the **fast path**, the smooth model with the torque held
(:func:`rk4_block`); any other goes through :mod:`two_link_env.integrator`, one arm at a time
(the **full path**); the configuration decides for all arms at once (``constants[full]``).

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
from two_link_env.actuators import lag_select_elements
from two_link_env.disturbances import disturbance_term_elements
from two_link_env.dynamics import (
    rk4_estimated_elements,
)
from two_link_env.integrator import (
    PERIOD_ELEMENTS,
    STAGE_ELEMENTS,
    adaptive_period_elements,
    measure_elements,
    plant_acceleration_elements,
    plant_modes_elements,
    plant_rk4_elements,
    reversed_elements,
    substep_elements,
)
from two_link_env.observation import observation_elements
from two_link_env.sensors import quantize_elements
from two_link_env.tasks import (
    reference_elements,
    reference_setpoint_elements,
    reference_sinusoid_elements,
)
from two_link_env.trig import sincos, sincos_poly


class PlantColumns(NamedTuple):
    """Index of every ``plant`` column by name: the arm's parameters, then its plant state."""

    a1: int
    a2: int
    a3: int
    a4: int
    a5: int
    b1: int
    b2: int
    max_torque1: int
    max_torque2: int
    coulomb1: int
    coulomb2: int
    time_constant1: int
    time_constant2: int
    rate_limit1: int
    rate_limit2: int
    lag_factor1: int
    lag_factor2: int
    tau1: int
    tau2: int
    measured_q1: int
    measured_q2: int
    filtered_dq1: int
    filtered_dq2: int
    substeps: int


PLANT_COLUMNS: Final = PlantColumns._fields
PLANT: Final = PlantColumns(*range(len(PLANT_COLUMNS)))
"""Index of every ``plant`` column by name. Columns from ``tau1`` on are state: the actuator's
joint torques, the sensor's last measured angles and filtered velocities, and the number of
substeps ``substeps="auto"`` starts the next period with."""
PLANT_STATE: Final = slice(PLANT.tau1, PLANT.substeps + 1)


class ConstantColumns(NamedTuple):
    """Index of every entry of the kernel's ``constants`` by name."""

    tracking_weight: int
    velocity_weight: int
    control_weight: int
    divergence_penalty: int
    limit_penalty: int
    full: int
    coulomb: int
    ideal_sensor: int
    auto_substeps: int
    delay: int
    sensor_delay: int
    resolution: int
    difference_velocity: int
    filter_gain: int
    lo1: int
    hi1: int
    lo2: int
    hi2: int
    stop_omega: int
    terminate_on_limit: int
    warn_angle_error: int


CONSTANTS: Final = ConstantColumns._fields
CONST: Final = ConstantColumns(*range(len(CONSTANTS)))
"""Index of every ``constants`` entry: reward weights (tracking, velocity, control, the
divergence penalty, the limit penalty), whether the full path runs, whether an arm can have
Coulomb friction, whether the sensor is ideal, ``substeps="auto"``, the
actuator delay, the sensor's delay, encoder resolution, velocity mode and filter gain, the joint
limits and stop rate ``1/T``, whether a contact ends the episode, and the error estimate above
which a fixed-substep step reports :data:`STEP_INACCURATE`."""


class OutColumns(NamedTuple):
    """Index of every ``out`` column by name; the fields, in order, are the columns."""

    reward: int
    reward_tracking: int
    reward_velocity: int
    reward_control: int
    reward_divergence: int
    reward_limit: int
    tau1: int
    tau2: int
    tau_cmd1: int
    tau_cmd2: int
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
    contact1: int
    contact2: int
    error_angle: int
    substeps: int


OUT_COLUMNS: Final = OutColumns._fields
"""Columns of the ``out`` array."""

OUT: Final = OutColumns(*range(len(OUT_COLUMNS)))
"""Index of every ``out`` column by name (``out[i, OUT.q1]``): the only place the layout is
written down; the compiled code reads it as constants, the envs through the slices below.
``tau`` is the torque at the joint at the end of the step, ``tau_cmd`` the command issued in it;
``contact1``, ``contact2`` are 1 when that joint touched a stop during the step;
``error_angle`` is the largest embedded estimate of the angle error of the step's substeps
(rad; 0 for a substep with a friction event) and ``substeps`` the substeps it took."""


def _pair(first: int) -> slice:
    return slice(first, first + 2)


OUT_REWARD: Final = slice(OUT.reward, OUT.reward_limit + 1)
"""The reward and its five terms."""
OUT_TAU: Final = _pair(OUT.tau1)
OUT_TAU_CMD: Final = _pair(OUT.tau_cmd1)
OUT_CONTACT: Final = _pair(OUT.contact1)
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
"""Returned by a step that refused a NaN or infinite action (no arm was stepped)."""
STEP_INACCURATE: Final = 1
"""Returned by a fixed-substep step in which an arm's error estimate passed the warning bound."""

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
W_ERR: Final = 50
W_MEAS: Final = 52
W_TAU: Final = 56
W_CONTACT: Final = 58
W_NSUB: Final = 60
W_NEXT: Final = 61
W_U: Final = 62
W_CF: Final = 64
W_TS: Final = 66
W_TM: Final = 68
W_TE: Final = 70
W_F: Final = 72
W_STUCK: Final = 74
W_K1: Final = 76
W_SUB0: Final = 78
W_DECAY: Final = 82
W_E1: Final = 84
W_G: Final = 86
W_A0: Final = 92
W_AT: Final = 94
W_AR: Final = 96
W_MT: Final = 98
W_POST: Final = 100
W_NEED: Final = 102
SCRATCH_ROWS: Final = 104
"""Rows of a block's scratch: the state (0-3: before, then after the step), total torque (4-5),
plant (6-12), commanded and disturbance torques (13-16), time (17), one disturbance-table row
(18-23), then from ``W_X_OLD``: the state before the step (4), the measurement noise (4), the
time after the step (1), each joint's set-point row ``q_start, q_goal, move_time`` (6), the
reference ``qd1, qd2, dqd1, dqd2, ddqd1, ddqd2`` (6), ``sin, cos`` of both measured angles (4),
the divergence flag (1), the error estimates of angle and velocity (2), the measurement the
observation reports (4), the joint torques at the step's end (2), the contact flags (2), the
substeps taken (1) and those to start the next period with (1); then the full path's: the
delayed command (2), the Coulomb levels (2), the torques at a substep's start, middle and end
(6), the Coulomb torques and stick flags (4), the first stage's ``q̈`` (2), the state at the
substep's start (4), per joint the motor lag's ``e^(-t/T)`` and its factor per half
substep (4), the torques with the Coulomb torques added at the substep's start, middle and
end (6), and per joint the actuator's torque at the period's start, time constant, rate limit,
torque limit, ``e^(-(t - t_s)/T)`` past the ramp's end and whether it must be evaluated
(12)."""

prange = _jit._numba.prange if _jit.HAVE_NUMBA else range


def rk4_block(w, n, h, substeps):
    """``substeps`` RK4 steps of size ``h`` of columns ``0 <= j < n`` of the scratch, in place.

    Rows of ``w``: state (0-3), total torque (4-5), plant (6-12). The loop over arms is
    innermost and branch-free, so the compiler runs it as SIMD; every lane does exactly the
    scalar arithmetic of :func:`~two_link_env.dynamics.rk4_step_elements`, and keeps the largest
    angle error estimate of its substeps in row ``W_ERR``.
    """
    for j in range(n):
        w[W_ERR, j] = 0.0
    for _ in range(substeps):
        for j in range(n):
            w[0, j], w[1, j], w[2, j], w[3, j], err = rk4_estimated_elements(
                w[0, j], w[1, j], w[2, j], w[3, j], w[4, j], w[5, j],
                w[6, j], w[7, j], w[8, j], w[9, j], w[10, j], w[11, j], w[12, j], h,
            )  # fmt: skip
            w[W_ERR, j] = max(w[W_ERR, j], err)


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
              sin2, cos2, m1, m2, m3, m4):  # fmt: skip
    """Write arm ``i``'s reference, true state and time into ``out`` and its observation.

    ``m1 .. m4`` is the measurement the observation reports (angles, velocities) and
    ``sin1 .. cos2`` those of its angles.
    """
    out[i, OUT.qd1], out[i, OUT.qd2] = qd1, qd2
    out[i, OUT.dqd1], out[i, OUT.dqd2] = dqd1, dqd2
    out[i, OUT.ddqd1], out[i, OUT.ddqd2] = ddqd1, ddqd2
    out[i, OUT.q1], out[i, OUT.q2], out[i, OUT.dq1], out[i, OUT.dq2] = q1, q2, dq1, dq2
    out[i, OUT.t] = t
    observation_elements(
        obs, i, sin1, cos1, sin2, cos2, m1, m2, m3, m4,
        qd1, qd2, dqd1, dqd2, ddqd1, ddqd2,
    )  # fmt: skip


def sense_arm(i, k_new, q1, q2, dq1, dq2, n1, n2, n3, n4, dt, plant, history, c, first):
    """The measurement arm ``i``'s observation reports after its step ``k_new``.

    Measures ``q + n`` (rounded to the encoder grid) and the velocity (``dq + n`` or the
    filtered difference of the measured angle), updates the arm's sensor state, stores the
    measurement in its ring and returns the one of ``k_new - delay`` (the first one until
    then). ``first`` starts an episode: no earlier angle (velocity 0) and a ring of copies.
    """
    resolution = c[CONST.resolution]
    m1 = quantize_elements(q1 + n1, resolution)
    m2 = quantize_elements(q2 + n2, resolution)
    if c[CONST.difference_velocity] == 0.0:
        v1, v2 = dq1 + n3, dq2 + n4
    elif first:
        v1, v2 = 0.0, 0.0
    else:
        gain = c[CONST.filter_gain]
        raw1 = (m1 - plant[i, PLANT.measured_q1]) / dt
        raw2 = (m2 - plant[i, PLANT.measured_q2]) / dt
        old1, old2 = plant[i, PLANT.filtered_dq1], plant[i, PLANT.filtered_dq2]
        v1 = raw1 if gain == 1.0 else old1 + gain * (raw1 - old1)
        v2 = raw2 if gain == 1.0 else old2 + gain * (raw2 - old2)
    plant[i, PLANT.measured_q1], plant[i, PLANT.measured_q2] = m1, m2
    plant[i, PLANT.filtered_dq1], plant[i, PLANT.filtered_dq2] = v1, v2
    slots = int(c[CONST.sensor_delay]) + 1
    if slots == 1:
        return m1, m2, v1, v2
    if first:
        for r in range(slots):
            history[i, r, 2], history[i, r, 3] = m1, m2
            history[i, r, 4], history[i, r, 5] = v1, v2
        return m1, m2, v1, v2
    r = k_new % slots
    history[i, r, 2], history[i, r, 3], history[i, r, 4], history[i, r, 5] = m1, m2, v1, v2
    r = (k_new - slots + 1) % slots
    return history[i, r, 2], history[i, r, 3], history[i, r, 4], history[i, r, 5]


def observe_arm(i, x, k, ref, noise, dt, plant, history, c, obs, out):
    """Start arm ``i``'s sensor and write its reference, state, time and first observation.

    The reset path; a step computes the same values a block at a time (:func:`step_block`).
    """
    t = k[i] * dt
    qd1, dqd1, ddqd1 = reference_elements(
        ref[i, 0, 0], ref[i, 0, 1], ref[i, 0, 2], ref[i, 0, 3], ref[i, 0, 4], ref[i, 0, 5], t
    )
    qd2, dqd2, ddqd2 = reference_elements(
        ref[i, 1, 0], ref[i, 1, 1], ref[i, 1, 2], ref[i, 1, 3], ref[i, 1, 4], ref[i, 1, 5], t
    )
    m1, m2, m3, m4 = sense_arm(
        i, k[i], x[i, 0], x[i, 1], x[i, 2], x[i, 3], noise[i, 0], noise[i, 1], noise[i, 2],
        noise[i, 3], dt, plant, history, c, True,
    )  # fmt: skip
    s1, c1 = sincos(m1)
    s2, c2 = sincos(m2)
    store_arm(
        i, obs, out, t, x[i, 0], x[i, 1], x[i, 2], x[i, 3], qd1, qd2, dqd1, dqd2, ddqd1, ddqd2,
        s1, c1, s2, c2, m1, m2, m3, m4,
    )  # fmt: skip


def observe_arms(x, k, ref, noise, dt, plant, history, c, rows, obs, out):
    """Write the observation and reference of arms ``rows`` without stepping (used at reset)."""
    for n in range(rows.shape[0]):
        observe_arm(rows[n], x, k, ref, noise, dt, plant, history, c, obs, out)


def check_block(w, n, max_speed):
    """Keep the old state where the new one is non-finite or absurd (flag in row ``W_BAD``).

    Absurd: faster than ``max_speed`` or beyond ``±MAX_STATE_ANGLE``. Branch-free (vectorizes).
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


def reference_block(w, n):
    """Each arm's set-point reference at the new time (sinusoids are added per arm later)."""
    for c in range(2):  # the loops are kept small: few rows per loop, so that each vectorizes
        r = W_REF + 3 * c
        for j in range(n):
            w[W_QD + c, j], w[W_QD + 2 + c, j], w[W_QD + 4 + c, j] = reference_setpoint_elements(
                w[r, j], w[r + 1, j], w[r + 2, j], w[W_T1, j]
            )


def measure_block(w, n):
    """The ideal sensor: the state plus the noise, and the sin/cos of its angles (vectorizes)."""
    for c in range(4):
        for j in range(n):
            w[W_MEAS + c, j] = w[c, j] + w[W_NOISE + c, j]
    trig_block(w, n)


def trig_block(w, n):
    """``sin, cos`` of the measured angles (rows ``W_MEAS``) into rows ``W_TRIG``."""
    for c in range(2):
        for j in range(n):
            w[W_TRIG + 2 * c, j], w[W_TRIG + 2 * c + 1, j] = sincos(w[W_MEAS + c, j])


def gather_block(lo, n, x, k, action, plant, terms, ref, noise, dt, w):
    """Gather arms ``lo .. lo + n``: state, plant, commanded torque, disturbance, times, reference.

    The disturbance goes term by term for all arms, so that it vectorizes too.
    """
    for j in range(n):
        i = lo + j
        for c in range(4):
            w[c, j] = x[i, c]
            w[W_X_OLD + c, j] = x[i, c]
            w[W_NOISE + c, j] = noise[i, c]
        for c in range(7):
            w[6 + c, j] = plant[i, c]
        w[13, j] = action_to_torque_elements(action[i, 0], plant[i, PLANT.max_torque1])
        w[14, j] = action_to_torque_elements(action[i, 1], plant[i, PLANT.max_torque2])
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


def delay_block(lo, n, k, active, history, c, w):
    """The command each arm's actuator acts on (rows ``W_U``): the issued one ``delay`` ago."""
    delay = int(c[CONST.delay])
    for j in range(n):
        i = lo + j
        w[W_U, j], w[W_U + 1, j] = w[13, j], w[14, j]
        if delay > 0 and active[i]:
            r = k[i] % delay
            w[W_U, j], w[W_U + 1, j] = history[i, r, 0], history[i, r, 1]
            history[i, r, 0], history[i, r, 1] = w[13, j], w[14, j]


def actuator_args(i, j, plant, w):
    """``act`` of :func:`~two_link_env.integrator.substep_elements` for arm ``i`` (column ``j``)."""
    return (
        plant[i, PLANT.tau1], plant[i, PLANT.tau2], w[W_U, j], w[W_U + 1, j],
        plant[i, PLANT.time_constant1], plant[i, PLANT.time_constant2],
        plant[i, PLANT.rate_limit1], plant[i, PLANT.rate_limit2],
        plant[i, PLANT.max_torque1], plant[i, PLANT.max_torque2], w[15, j], w[16, j],
    )  # fmt: skip


def torque_block(w, n, row, t, advance):
    """Each arm's joint torques (actuator plus disturbance) at time ``t`` into rows ``row``.

    Branch-free over the arms (:func:`~two_link_env.actuators.lag_select_elements`): the motor
    lag's ``e^(-t/T)`` (rows ``W_DECAY``) and ``e^(-(t - t_s)/T)`` (``W_POST``) are advanced by
    the factor of a half substep when ``advance``; an arm whose rate-limited ramp ended since the
    last call gets its ``exp`` evaluated alone. The actuator's torques themselves (limited, no
    disturbance) are left in rows ``W_TAU``.
    """
    need_any = False
    for j in range(n):
        for c in range(2):
            e1 = w[W_E1 + c, j] if advance else 1.0
            w[W_DECAY + c, j] *= e1
            w[W_POST + c, j] *= e1
            tau, need = lag_select_elements(
                w[W_A0 + c, j], w[W_U + c, j], w[W_AT + c, j], w[W_AR + c, j], t,
                w[W_DECAY + c, j], w[W_POST + c, j],
            )  # fmt: skip
            w[W_NEED + c, j] = need
            limit = w[W_MT + c, j]
            w[W_TAU + c, j] = min(max(tau, -limit), limit)
            need_any |= need != 0.0
    if need_any:
        for j in range(n):
            for c in range(2):
                if w[W_NEED + c, j] == 0.0:
                    continue
                tau0, u, lag, rate = w[W_A0 + c, j], w[W_U + c, j], w[W_AT + c, j], w[W_AR + c, j]
                d = u - tau0
                band = rate * lag
                after = np.exp(-(t - (abs(d) - band) / rate) / lag)
                w[W_POST + c, j] = after
                tau = u - (1.0 if d >= 0.0 else -1.0) * band * after
                limit = w[W_MT + c, j]
                w[W_TAU + c, j] = min(max(tau, -limit), limit)
    for c in range(2):
        for j in range(n):
            w[row + c, j] = w[W_TAU + c, j] + w[15 + c, j]


def start_torques(lo, n, plant, w):
    """Gather each arm's actuator into the scratch and write its torques at the period's start.

    Rows ``W_TE`` (the torque a first substep starts with), with ``e^(-t/T) = 1`` and no ramp
    end passed yet.
    """
    for j in range(n):
        i = lo + j
        for c in range(2):
            w[W_A0 + c, j] = plant[i, PLANT.tau1 + c]
            w[W_AT + c, j] = plant[i, PLANT.time_constant1 + c]
            w[W_AR + c, j] = plant[i, PLANT.rate_limit1 + c]
            w[W_MT + c, j] = plant[i, PLANT.max_torque1 + c]
            w[W_E1 + c, j] = plant[i, PLANT.lag_factor1 + c]
            w[W_DECAY + c, j] = 1.0
            w[W_POST + c, j] = 0.0
    torque_block(w, n, W_TE, 0.0, False)


def modes_block(n, c, w):
    """Each arm's Coulomb torques and stick flags (rows ``W_F``, ``W_STUCK``) for a substep.

    The box problem of :func:`~two_link_env.dynamics.coulomb_mode_elements` only matters for
    a joint at rest; when no arm of the block has one, ``f = -c sign(q̇)`` and nothing sticks,
    which is what the problem gives for moving joints.
    """
    rest = False
    for j in range(n):
        rest |= (w[2, j] == 0.0) | (w[3, j] == 0.0)
    if not rest:
        for j in range(n):
            w[W_F, j] = -w[W_CF, j] if w[2, j] > 0.0 else w[W_CF, j]
            w[W_F + 1, j] = -w[W_CF + 1, j] if w[3, j] > 0.0 else w[W_CF + 1, j]
            w[W_STUCK, j], w[W_STUCK + 1, j] = 0.0, 0.0
        return
    for j in range(n):
        w[W_F, j], w[W_F + 1, j], w[W_STUCK, j], w[W_STUCK + 1, j] = plant_modes_elements(
            w[0, j], w[1, j], w[2, j], w[3, j], w[W_TS, j], w[W_TS + 1, j],
            w[6, j], w[7, j], w[8, j], w[9, j], w[10, j], w[11, j], w[12, j],
            w[W_CF, j], w[W_CF + 1, j], c[CONST.lo1], c[CONST.hi1], c[CONST.lo2], c[CONST.hi2],
            c[CONST.stop_omega],
        )  # fmt: skip


def first_stage_block(w, n, lo1, hi1, lo2, hi2, omega):
    """Each arm's ``q̈`` at the substep's start (rows ``W_K1``) and its contact flags.

    The torques are the rows ``W_G`` (with the Coulomb torques added).
    """
    for j in range(n):
        acc1, acc2, c1, c2 = plant_acceleration_elements(
            w[0, j], w[1, j], w[2, j], w[3, j], w[W_G, j], w[W_G + 1, j],
            w[6, j], w[7, j], w[8, j], w[9, j], w[10, j], w[11, j], w[12, j],
            w[W_STUCK, j], w[W_STUCK + 1, j], lo1, hi1, lo2, hi2, omega,
        )  # fmt: skip
        w[W_K1, j], w[W_K1 + 1, j] = acc1, acc2
        w[W_CONTACT, j] = max(w[W_CONTACT, j], c1)
        w[W_CONTACT + 1, j] = max(w[W_CONTACT + 1, j], c2)


def plant_rk4_block(w, n, lo1, hi1, lo2, hi2, omega, h):
    """One RK4 substep of the full plant for every arm, modes and torques held.

    The torques are the rows ``W_G``, the Coulomb torques already added: the compiler
    vectorizes this loop only when it reads them so (adding them here keeps it scalar).
    """
    for j in range(n):
        y = plant_rk4_elements(
            w[0, j], w[1, j], w[2, j], w[3, j], w[W_K1, j], w[W_K1 + 1, j],
            w[W_G, j], w[W_G + 1, j], w[W_G + 2, j], w[W_G + 3, j], w[W_G + 4, j],
            w[W_G + 5, j], w[6, j], w[7, j], w[8, j], w[9, j], w[10, j], w[11, j], w[12, j],
            w[W_STUCK, j], w[W_STUCK + 1, j], lo1, hi1, lo2, hi2, omega, h,
        )  # fmt: skip
        w[0, j], w[1, j], w[2, j], w[3, j] = y[0], y[1], y[2], y[3]
        w[W_ERR, j] = max(w[W_ERR, j], h / 6.0 * max(abs(y[4] - y[2]), abs(y[5] - y[3])))
        w[W_CONTACT, j] = max(w[W_CONTACT, j], y[8])
        w[W_CONTACT + 1, j] = max(w[W_CONTACT + 1, j], y[9])


def plant_block(lo, n, k, active, plant, c, dt, substeps, w):
    """The full path with fixed substeps, a substep at a time for all arms of the block.

    The modes, the first stage and the RK4 stages run as branch-free loops over the arms (SIMD),
    the actuator torques per arm; an arm whose slipping joint reversed in a substep does that
    substep again alone with :func:`~two_link_env.integrator.substep_elements`, which locates
    the reversal.
    """
    lo1, hi1, lo2, hi2 = c[CONST.lo1], c[CONST.hi1], c[CONST.lo2], c[CONST.hi2]
    omega = c[CONST.stop_omega]
    lim = (lo1, hi1, lo2, hi2, omega)
    coulomb = c[CONST.coulomb] != 0.0
    h = dt / substeps
    for j in range(n):
        i = lo + j
        w[W_CF, j], w[W_CF + 1, j] = plant[i, PLANT.coulomb1], plant[i, PLANT.coulomb2]
        w[W_ERR, j], w[W_ERR + 1, j] = 0.0, 0.0
        w[W_CONTACT, j], w[W_CONTACT + 1, j] = 0.0, 0.0
        w[W_F, j], w[W_F + 1, j] = 0.0, 0.0
        w[W_STUCK, j], w[W_STUCK + 1, j] = 0.0, 0.0
    start_torques(lo, n, plant, w)
    for s in range(substeps):
        t0 = s * h
        for r in range(2):
            for j in range(n):
                w[W_TS + r, j] = w[W_TE + r, j]  # this substep starts where the last one ended
        torque_block(w, n, W_TM, t0 + 0.5 * h, True)
        torque_block(w, n, W_TE, t0 + h, True)
        for r in range(4):
            for j in range(n):
                w[W_SUB0 + r, j] = w[r, j]
        if coulomb:
            modes_block(n, c, w)
        for r in range(2):  # the stages' torques, with the Coulomb torques
            for j in range(n):
                f = w[W_F + r, j]
                w[W_G + r, j] = w[W_TS + r, j] + f
                w[W_G + 2 + r, j] = w[W_TM + r, j] + f
                w[W_G + 4 + r, j] = w[W_TE + r, j] + f
        first_stage_block(w, n, lo1, hi1, lo2, hi2, omega)
        plant_rk4_block(w, n, lo1, hi1, lo2, hi2, omega, h)
        if coulomb:
            for j in range(n):
                i = lo + j
                rev = reversed_elements(w[W_STUCK, j], w[W_F, j], w[2, j]) | reversed_elements(
                    w[W_STUCK + 1, j], w[W_F + 1, j], w[3, j]
                )
                if not (rev and active[i]):
                    continue
                p = (w[6, j], w[7, j], w[8, j], w[9, j], w[10, j], w[11, j], w[12, j],
                     w[W_CF, j], w[W_CF + 1, j])  # fmt: skip
                y = substep_elements(
                    w[W_SUB0, j], w[W_SUB0 + 1, j], w[W_SUB0 + 2, j], w[W_SUB0 + 3, j], t0, h,
                    p, actuator_args(i, j, plant, w), lim,
                )  # fmt: skip
                w[0, j], w[1, j], w[2, j], w[3, j] = y[0], y[1], y[2], y[3]
                w[W_CONTACT, j] = max(w[W_CONTACT, j], y[6])
                w[W_CONTACT + 1, j] = max(w[W_CONTACT + 1, j], y[7])
    for j in range(n):  # the actuator's torques at the end stay in rows W_TAU
        w[W_NSUB, j], w[W_NEXT, j] = substeps, substeps


def advance_block(lo, n, k, active, plant, history, c, dt, substeps, w):
    """The full path's step of arms ``lo .. lo + n``.

    Pass the commands through the delay ring (:func:`delay_block`), then integrate the period:
    with fixed substeps in :func:`plant_block`; with ``substeps="auto"`` one arm at a time with
    :func:`~two_link_env.integrator.adaptive_period_elements`. Leaves the new state, the joint
    torques at the end, the error estimates, the contact flags and the substeps in the scratch.
    """
    delay_block(lo, n, k, active, history, c, w)
    if c[CONST.auto_substeps] == 0.0:
        plant_block(lo, n, k, active, plant, c, dt, substeps, w)
        return
    lim = (c[CONST.lo1], c[CONST.hi1], c[CONST.lo2], c[CONST.hi2], c[CONST.stop_omega])
    for j in range(n):
        i = lo + j
        if not active[i]:
            continue
        p = (w[6, j], w[7, j], w[8, j], w[9, j], w[10, j], w[11, j], w[12, j],
             plant[i, PLANT.coulomb1], plant[i, PLANT.coulomb2])  # fmt: skip
        y, used, following = adaptive_period_elements(
            w[0, j], w[1, j], w[2, j], w[3, j], dt, int(plant[i, PLANT.substeps]), p,
            actuator_args(i, j, plant, w), lim,
        )  # fmt: skip
        w[0, j], w[1, j], w[2, j], w[3, j] = y[0], y[1], y[2], y[3]
        w[W_ERR, j], w[W_ERR + 1, j] = y[4], y[5]
        w[W_CONTACT, j], w[W_CONTACT + 1, j] = y[6], y[7]
        w[W_TAU, j], w[W_TAU + 1, j] = y[8], y[9]
        w[W_NSUB, j], w[W_NEXT, j] = used, following


def sense_block(lo, n, k, active, plant, history, c, dt, w):
    """The full path's sensor: each active arm's reported measurement, then its sin/cos.

    The arms' sensor state is gathered into the scratch (rows ``W_TS`` hold it here, free
    after the integration), measured branch-free (:func:`~two_link_env.integrator.measure_elements`,
    vectorized) and scattered back for the active arms; a measurement delay then goes through each
    arm's ring, as :func:`sense_arm` does at a reset.
    """
    resolution = c[CONST.resolution]
    difference = c[CONST.difference_velocity] != 0.0
    gain = c[CONST.filter_gain]
    for j in range(n):
        i = lo + j
        w[W_TS, j], w[W_TS + 1, j] = plant[i, PLANT.measured_q1], plant[i, PLANT.measured_q2]
        w[W_TS + 2, j], w[W_TS + 3, j] = plant[i, PLANT.filtered_dq1], plant[i, PLANT.filtered_dq2]
    for j in range(n):
        m1, v1 = measure_elements(
            w[0, j], w[2, j], w[W_NOISE, j], w[W_NOISE + 2, j], w[W_TS, j], w[W_TS + 2, j],
            resolution, difference, gain, dt,
        )  # fmt: skip
        m2, v2 = measure_elements(
            w[1, j], w[3, j], w[W_NOISE + 1, j], w[W_NOISE + 3, j], w[W_TS + 1, j],
            w[W_TS + 3, j], resolution, difference, gain, dt,
        )  # fmt: skip
        w[W_MEAS, j], w[W_MEAS + 1, j], w[W_MEAS + 2, j], w[W_MEAS + 3, j] = m1, m2, v1, v2
    for j in range(n):
        i = lo + j
        if active[i]:
            plant[i, PLANT.measured_q1], plant[i, PLANT.measured_q2] = (
                w[W_MEAS, j],
                w[W_MEAS + 1, j],
            )
            plant[i, PLANT.filtered_dq1] = w[W_MEAS + 2, j]
            plant[i, PLANT.filtered_dq2] = w[W_MEAS + 3, j]
    slots = int(c[CONST.sensor_delay]) + 1
    if slots > 1:
        for j in range(n):
            i = lo + j
            if not active[i]:
                continue
            r = (k[i] + 1) % slots
            for col in range(4):
                history[i, r, 2 + col] = w[W_MEAS + col, j]
            r = (k[i] + 2) % slots  # the measurement of step k + 1 - delay
            for col in range(4):
                w[W_MEAS + col, j] = history[i, r, 2 + col]
    trig_block(w, n)


def step_block(lo, hi, x, k, action, active, plant, history, terms, ref, noise, dt, substeps,
               c, max_speed, obs, out, diverged, w):  # fmt: skip
    """Advance arms ``lo <= i < hi`` (at most :data:`BLOCK`) with ``active[i]``; ``w``: scratch.

    Gather each arm's state, torques, plant, reference row and noise into the columns of ``w``;
    integrate them all in :func:`rk4_block` (the fast path) or one by one in
    :func:`advance_block` (the full path); check them all in :func:`check_block`, compute the
    references, the measurements and their sin/cos; then, per active arm, add a sinusoidal
    reference, compute the reward and store. On the fast path inactive arms go through the
    branch-free passes too, but nothing of theirs is written.

    Returns whether a fixed-substep arm's angle error estimate passed the warning bound.
    """
    n = hi - lo
    full = c[CONST.full] != 0.0
    gather_block(lo, n, x, k, action, plant, terms, ref, noise, dt, w)
    if full:
        advance_block(lo, n, k, active, plant, history, c, dt, substeps, w)
    else:
        for j in range(n):
            w[4, j], w[5, j] = w[13, j] + w[15, j], w[14, j] + w[16, j]
        rk4_block(w, n, dt / substeps, substeps)
    check_block(w, n, max_speed)
    reference_block(w, n)
    if full and c[CONST.ideal_sensor] == 0.0:
        sense_block(lo, n, k, active, plant, history, c, dt, w)
    else:
        measure_block(w, n)
    warn = c[CONST.warn_angle_error]
    inaccurate = False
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
        cmd1, cmd2 = w[13, j], w[14, j]
        a1, a2 = cmd1 / plant[i, PLANT.max_torque1], cmd2 / plant[i, PLANT.max_torque2]
        if full:
            if not bad:
                plant[i, PLANT.tau1], plant[i, PLANT.tau2] = w[W_TAU, j], w[W_TAU + 1, j]
                plant[i, PLANT.substeps] = w[W_NEXT, j]
            tau1, tau2 = plant[i, PLANT.tau1], plant[i, PLANT.tau2]
            contact1, contact2 = w[W_CONTACT, j], w[W_CONTACT + 1, j]
            used = w[W_NSUB, j]
        else:
            tau1, tau2 = cmd1, cmd2
            contact1, contact2 = 0.0, 0.0
            used = substeps
        r_track = -c[CONST.tracking_weight] * np.sqrt(e1 * e1 + e2 * e2)
        r_vel = -c[CONST.velocity_weight] * (de1 * de1 + de2 * de2)
        r_ctrl = -c[CONST.control_weight] * (a1 * a1 + a2 * a2)
        r_div = -c[CONST.divergence_penalty] if bad else 0.0
        stop = ((contact1 != 0.0) | (contact2 != 0.0)) & (c[CONST.terminate_on_limit] != 0.0)
        r_lim = -c[CONST.limit_penalty] if stop else 0.0
        out[i, OUT.reward] = r_track + r_vel + r_ctrl + r_div + r_lim
        out[i, OUT.reward_tracking], out[i, OUT.reward_velocity] = r_track, r_vel
        out[i, OUT.reward_control], out[i, OUT.reward_divergence] = r_ctrl, r_div
        out[i, OUT.reward_limit] = r_lim
        out[i, OUT.tau1], out[i, OUT.tau2] = tau1, tau2
        out[i, OUT.tau_cmd1], out[i, OUT.tau_cmd2] = cmd1, cmd2
        out[i, OUT.tau_dist1], out[i, OUT.tau_dist2] = w[15, j], w[16, j]
        out[i, OUT.contact1], out[i, OUT.contact2] = contact1, contact2
        out[i, OUT.error_angle] = w[W_ERR, j]
        out[i, OUT.substeps] = used
        inaccurate |= w[W_ERR, j] > warn
        store_arm(
            i, obs, out, t, q1, q2, dq1, dq2, qd1, qd2, dqd1, dqd2, ddqd1, ddqd2,
            w[W_TRIG, j], w[W_TRIG + 1, j], w[W_TRIG + 2, j], w[W_TRIG + 3, j],
            w[W_MEAS, j], w[W_MEAS + 1, j], w[W_MEAS + 2, j], w[W_MEAS + 3, j],
        )  # fmt: skip
    return inaccurate


def step_range(lo, hi, x, k, action, active, plant, history, terms, ref, noise, dt, substeps,
               c, max_speed, obs, out, diverged):  # fmt: skip
    """Advance arms ``lo <= i < hi`` with ``active[i]`` by one control period (no checks).

    Per arm: clip the action and scale it to N·m; evaluate the disturbance at the start of the
    period; integrate (the fast path: ``substeps`` RK4 steps with both torques held; the full
    path: :mod:`two_link_env.integrator`); on a non-finite or absurd result
    (``|dq| > max_speed`` or ``|q| > MAX_STATE_ANGLE``) keep the previous state and flag
    ``diverged``; then compute the observation, and the reward on the post-step state.
    Inactive arms are left untouched. The arms go through :func:`step_block` :data:`BLOCK` at a
    time; no arm's result depends on the block it is in. Returns whether an arm's error
    estimate passed the warning bound.
    """
    w = np.empty((SCRATCH_ROWS, min(BLOCK, hi - lo)))
    inaccurate = False
    for b in range(lo, hi, BLOCK):
        inaccurate |= step_block(b, min(b + BLOCK, hi), x, k, action, active, plant, history,
                                 terms, ref, noise, dt, substeps, c, max_speed, obs, out,
                                 diverged, w)  # fmt: skip
    return inaccurate


def actions_finite(action, active):
    """Whether the actions of every active arm are finite (NaN/inf are refused, not clipped)."""
    for i in range(action.shape[0]):
        if active[i] and not (np.isfinite(action[i, 0]) and np.isfinite(action[i, 1])):
            return False
    return True


def step_arms(x, k, action, plant, history, terms, ref, noise, dt, substeps, c, max_speed,
              obs, out, diverged, active):  # fmt: skip
    """Advance every arm with ``active[i]`` by one control period.

    Returns 0; :data:`STEP_INACCURATE` if an arm's error estimate passed the warning bound;
    or :data:`ERR_NONFINITE_ACTION` (stepping no arm) if the action of an active arm is not
    finite. See :func:`step_range` for what a step does.
    """
    if not actions_finite(action, active):
        return ERR_NONFINITE_ACTION
    inaccurate = step_range(0, x.shape[0], x, k, action, active, plant, history, terms, ref,
                            noise, dt, substeps, c, max_speed, obs, out, diverged)  # fmt: skip
    return STEP_INACCURATE if inaccurate else 0


def step_arms_parallel(x, k, action, plant, history, terms, ref, noise, dt, substeps, c,
                       max_speed, obs, out, diverged, active, n_chunks):  # fmt: skip
    """:func:`step_arms` with the arms split into ``n_chunks`` blocks run on Numba's threads.

    Arms are independent, so every arm's result is bit-identical to the serial kernel's.
    """
    if not actions_finite(action, active):
        return ERR_NONFINITE_ACTION
    n = x.shape[0]
    flags = np.zeros(n_chunks, dtype=np.bool_)
    for ch in prange(n_chunks):
        lo, hi = ch * n // n_chunks, (ch + 1) * n // n_chunks
        flags[ch] = step_range(lo, hi, x, k, action, active, plant, history, terms, ref, noise,
                               dt, substeps, c, max_speed, obs, out, diverged)  # fmt: skip
    return STEP_INACCURATE if flags.any() else 0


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
_stages = jit_family(
    *dynamics.PLANT_ELEMENTS,
    *STAGE_ELEMENTS,
    lag_select_elements,
    over=vars(_elements),
    inline=True,
)
"""The full path's branch-free formulas, inlined into its loops over arms (which vectorize)."""
_plant = jit_family(*PERIOD_ELEMENTS, over={**vars(_elements), **vars(_stages)})
"""The full path's per-arm integration (:mod:`two_link_env.integrator`)."""
_compiled = jit_family(
    rk4_block,
    add_term_block,
    store_arm,
    sense_arm,
    observe_arm,
    observe_arms,
    check_block,
    reference_block,
    trig_block,
    measure_block,
    gather_block,
    delay_block,
    actuator_args,
    torque_block,
    start_torques,
    modes_block,
    first_stage_block,
    plant_rk4_block,
    plant_block,
    advance_block,
    sense_block,
    actions_finite,
    step_block,
    step_range,
    step_arms,
    over={**vars(_elements), **vars(_scalar), **vars(_stages), **vars(_plant)},
)
observe_arms_compiled = _compiled.observe_arms
step_arms_compiled = _compiled.step_arms
step_arms_parallel_compiled = jit_family(
    step_arms_parallel,
    over={**vars(_elements), **vars(_scalar), **vars(_stages), **vars(_plant), **vars(_compiled)},
    parallel=True,
).step_arms_parallel
"""Without Numba, the rebuilt function interpreted (``prange`` is then ``range``)."""
