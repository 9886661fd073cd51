"""The batched step: one compiled loop over arms that every env (single or vector) calls.

Packed per-arm arrays (rows = arms):

* ``x`` (N, 4) float64: true state ``(q1, q2, dq1, dq2)``; ``k`` (N,) int64: step counter,
  ``t = k * dt``.
* ``plant`` (N, 9): ``m1, m2, l1, l2, g, b1, b2, max_torque1, max_torque2``
  (:data:`PLANT_COLUMNS`).
* ``terms`` (N, T, 6): disturbance terms (:mod:`two_link_env.disturbances`).
* ``ref`` (N, 2, 6): reference table (:mod:`two_link_env.tasks`).
* ``noise`` (N, 4): measurement noise added to ``(q, dq)`` for this observation.
* ``weights`` (4,): tracking, velocity, control weights and the divergence penalty.

Outputs (written in place): ``obs`` (N, OBS_DIM) float32, ``out`` (N, :data:`OUT_COLUMNS`)
float64 with the reward, its terms, the applied and disturbance torques, the reference, the
post-step true state and the time, and
``diverged`` (N,) bool.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np

from two_link_env import _jit, dynamics
from two_link_env._jit import jit_family
from two_link_env.actions import action_to_torque_elements
from two_link_env.disturbances import disturbance_elements
from two_link_env.dynamics import rk4_substeps_elements
from two_link_env.observation import observation_elements
from two_link_env.tasks import reference_elements

PLANT_COLUMNS: Final = ("m1", "m2", "l1", "l2", "g", "b1", "b2", "max_torque1", "max_torque2")

OUT_COLUMNS: Final = (
    "reward", "reward_tracking", "reward_velocity", "reward_control", "reward_divergence",
    "tau1", "tau2", "tau_dist1", "tau_dist2",
    "qd1", "qd2", "dqd1", "dqd2", "ddqd1", "ddqd2",
    "q1", "q2", "dq1", "dq2",
    "t",
)  # fmt: skip
"""Columns of the ``out`` array."""

OUT_REWARD: Final = slice(0, 5)
OUT_TAU: Final = slice(5, 7)
OUT_TAU_DIST: Final = slice(7, 9)
OUT_REF: Final = slice(9, 15)
OUT_STATE: Final = slice(15, 19)
OUT_TIME: Final = 19

ERR_NONFINITE_ACTION: Final = -1

prange = _jit._numba.prange if _jit.HAVE_NUMBA else range


def compile_with(func: Any, compiled: dict[str, Any], **options: Any) -> Any:
    """Compile ``func`` with Numba ``options`` (``parallel=True``) over the ``compiled`` family.

    Without Numba, ``func`` itself (``prange`` is then ``range``).
    """
    if not _jit.HAVE_NUMBA:  # pragma: no cover
        return func
    callees = [d.py_func for d in compiled.values() if hasattr(d, "py_func")]
    return _jit.compile_over(func, compiled, _jit.family_digest([func, *callees]), **options)


def observe_arms(x, k, ref, noise, dt, rows, obs, out):
    """Write the observation and reference of arms ``rows`` without stepping (used at reset)."""
    for n in range(rows.shape[0]):
        i = rows[n]
        o = out[i]
        r = o[9:15]
        reference_elements(ref[i], k[i] * dt, r)
        for c in range(4):
            o[15 + c] = x[i, c]
        o[19] = k[i] * dt
        observation_elements(
            obs[i], x[i, 0] + noise[i, 0], x[i, 1] + noise[i, 1],
            x[i, 2] + noise[i, 2], x[i, 3] + noise[i, 3], r,
        )  # fmt: skip


def step_range(lo, hi, x, k, action, active, plant, terms, ref, noise, dt, substeps, weights,
               max_speed, obs, out, diverged):  # fmt: skip
    """Advance arms ``lo <= i < hi`` with ``active[i]`` by one control period (no checks).

    Per arm: clip the action and scale it to N·m; evaluate the disturbance at the start of the
    period; integrate ``substeps`` RK4 steps with both torques held; on a non-finite or absurd
    result (``|dq| > max_speed``) keep the previous state and flag ``diverged``; then compute the
    observation, and the reward on the post-step state. Inactive arms are left untouched.
    """
    h = dt / substeps
    for i in range(lo, hi):
        if not active[i]:
            continue
        tau1 = action_to_torque_elements(action[i, 0], plant[i, 7])
        tau2 = action_to_torque_elements(action[i, 1], plant[i, 8])
        a1, a2 = tau1 / plant[i, 7], tau2 / plant[i, 8]
        d1, d2 = disturbance_elements(terms[i], k[i] * dt)
        q1, q2, dq1, dq2 = rk4_substeps_elements(
            x[i, 0], x[i, 1], x[i, 2], x[i, 3], tau1 + d1, tau2 + d2,
            plant[i, 0], plant[i, 1], plant[i, 2], plant[i, 3], plant[i, 4], plant[i, 5],
            plant[i, 6], h, substeps,
        )  # fmt: skip
        bad = not (
            np.isfinite(q1) and np.isfinite(q2) and np.isfinite(dq1) and np.isfinite(dq2)
            and abs(dq1) <= max_speed and abs(dq2) <= max_speed
        )  # fmt: skip
        diverged[i] = bad
        if not bad:
            x[i, 0], x[i, 1], x[i, 2], x[i, 3] = q1, q2, dq1, dq2
        k[i] += 1
        o = out[i]
        r = o[9:15]
        reference_elements(ref[i], k[i] * dt, r)
        q1, q2, dq1, dq2 = x[i, 0], x[i, 1], x[i, 2], x[i, 3]
        e1, e2 = q1 - r[0], q2 - r[1]
        de1, de2 = dq1 - r[2], dq2 - r[3]
        r_track = -weights[0] * np.sqrt(e1 * e1 + e2 * e2)
        r_vel = -weights[1] * (de1 * de1 + de2 * de2)
        r_ctrl = -weights[2] * (a1 * a1 + a2 * a2)
        r_div = -weights[3] if bad else 0.0
        o[0] = r_track + r_vel + r_ctrl + r_div
        o[1], o[2], o[3], o[4] = r_track, r_vel, r_ctrl, r_div
        o[5], o[6], o[7], o[8] = tau1, tau2, d1, d2
        o[15], o[16], o[17], o[18] = q1, q2, dq1, dq2
        o[19] = k[i] * dt
        observation_elements(
            obs[i], q1 + noise[i, 0], q2 + noise[i, 1], dq1 + noise[i, 2], dq2 + noise[i, 3], r
        )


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


_compiled = jit_family(
    *dynamics.ELEMENT_FUNCTIONS,
    action_to_torque_elements,
    disturbance_elements,
    reference_elements,
    observation_elements,
    observe_arms,
    actions_finite,
    step_range,
    step_arms,
)
observe_arms_compiled = _compiled.observe_arms
step_arms_compiled = _compiled.step_arms
step_arms_parallel_compiled = compile_with(step_arms_parallel, vars(_compiled), parallel=True)
