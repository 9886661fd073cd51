"""Tasks: where an episode starts and which reference ``qd(t)`` the arm must follow.

A task is sampled at reset into a start state and a *reference table*, one row per joint::

    [q_start, q_goal, move_time, amplitude, frequency, phase]

giving ``qd(t) = q_start + (q_goal - q_start) s(t / move_time) + amplitude sin(2π f t + phase)``
with the minimum-jerk blend ``s(u) = 10u³ - 15u⁴ + 6u⁵`` (clipped to ``0 <= u <= 1``;
``move_time = 0`` is a set-point step, ``s = 1``). ``dqd`` and ``ddqd`` are its exact
derivatives. Angles are **unwrapped**: the thesis move is exactly π on each joint, which has no
defined direction once wrapped.

Per-joint fields accept numbers or distributions
(:class:`~two_link_env.params.UniformAbsolute`), so random start and target ranges are the same
task with sampled fields.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import numpy as np

from two_link_env.params import (
    PerJointDist,
    UniformAbsolute,
    Validated,
    _finite,
    check_range,
    ranged_pair,
    sample_pair,
)

THESIS_Q0: Final = (-0.5 * math.pi, 0.5 * math.pi)
"""Thesis start pose (rad): link 1 horizontal, link 2 pointing up."""
THESIS_QD: Final = (0.5 * math.pi, -0.5 * math.pi)
"""Thesis target pose (rad): exactly π away on each joint."""

REFERENCE_COLUMNS: Final = ("q_start", "q_goal", "move_time", "amplitude", "frequency", "phase")

MAX_ANGLE: Final = 1e6
"""Largest ``|angle|`` (rad) accepted for starts, targets and references (about 160 000 turns).

Angles are unwrapped; the step kernel's sin/cos are exact to 2.3e-16 up to 1e8 rad, and no
motion of an episode gets near either bound."""


MAX_SPEED: Final = 1e6
"""Largest ``|joint speed|`` (rad/s) accepted anywhere: start velocities, the divergence
threshold ``max_speed`` and the velocity noise (about 160 000 turns per second; the thesis's
moves stay below 10 rad/s). Every speed, reference and error the observation can hold then stays
many orders of magnitude inside float32."""

MAX_REFERENCE_FREQUENCY: Final = 1e3
"""Highest frequency (Hz) of a tracking reference: far above any bandwidth the arm can follow,
and low enough that ``ddqd = amplitude (2π f)²`` (at most 4e13 rad/s² at ``MAX_ANGLE``) fits a
float32 observation with room to spare."""

MIN_MOVE_TIME: Final = 1e-3
"""Shortest minimum-jerk move (s) other than 0 (a step): its peak reference acceleration grows as
``1 / move_time²`` (5.8 Δq / move_time²), so shorter moves would overflow the observation; a
move shorter than a millisecond is a step for any control period."""


def check_angle(name: str, value: float) -> float:
    """``value`` as a float, if finite and within ``±MAX_ANGLE``.

    Raises:
        ValueError: Otherwise, naming ``name`` and the allowed range.
    """
    return check_range(name, value, -MAX_ANGLE, MAX_ANGLE, "rad")


def _angle_pair(name: str, value: PerJointDist) -> tuple:
    """:func:`sampled_pair` of angles: numbers and distribution bounds within ``±MAX_ANGLE``."""
    return ranged_pair(name, value, -MAX_ANGLE, MAX_ANGLE, "rad")


def check_move_time(value: float) -> float:
    """``move_time`` as a float: 0 (a step) or a finite duration ``>= MIN_MOVE_TIME`` seconds.

    Raises:
        TypeError: If it is not a real number.
        ValueError: Otherwise, with the allowed range.
    """
    value = _finite("move_time", value)
    if value != 0.0 and value < MIN_MOVE_TIME:
        raise ValueError(
            f"move_time must be 0 (a step) or >= {MIN_MOVE_TIME:g} s (shorter moves overflow the "
            f"reference acceleration), got {value:g}"
        )
    return value


@dataclass(frozen=True, slots=True)
class SetpointTask:
    """Move from ``q0`` to the fixed target ``qd`` (the thesis's task by default).

    Attributes:
        q0: Initial joint angles (rad), per joint a number or a distribution, within
            ``±MAX_ANGLE`` (1e6 rad).
        qd: Target joint angles (rad), per joint a number or a distribution, within ``±MAX_ANGLE``.
        dq0: Initial joint velocities (rad/s), within ``±MAX_SPEED`` (1e6 rad/s).
        move_time: Duration (s) of a minimum-jerk reference from ``q0`` to ``qd``; 0 (the
            thesis) makes the reference a step to ``qd`` at ``t = 0``; otherwise at least
            ``MIN_MOVE_TIME`` (1 ms).
    """

    q0: Validated[PerJointDist] = THESIS_Q0
    qd: Validated[PerJointDist] = THESIS_QD
    dq0: Validated[PerJointDist] = (0.0, 0.0)
    move_time: float = 0.0

    def __post_init__(self) -> None:
        for name in ("q0", "qd"):
            object.__setattr__(self, name, _angle_pair(name, getattr(self, name)))
        object.__setattr__(
            self, "dq0", ranged_pair("dq0", self.dq0, -MAX_SPEED, MAX_SPEED, "rad/s")
        )
        object.__setattr__(self, "move_time", check_move_time(self.move_time))

    def sample(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Draw ``(x0, reference table)``; draws in the order q0, qd, dq0 (joint 1 first)."""
        q0 = sample_pair(self.q0, rng)
        qd = sample_pair(self.qd, rng)
        dq0 = sample_pair(self.dq0, rng)
        ref = np.array([[q0[j], qd[j], self.move_time, 0.0, 0.0, 0.0] for j in range(2)])
        return np.array([*q0, *dq0], dtype=float), ref


def random_targets(
    low: float = -math.pi, high: float = math.pi, move_time: float = 0.0
) -> SetpointTask:
    """A set-point task with start and target drawn uniformly from ``[low, high]`` on each joint."""
    u = UniformAbsolute(low, high)
    return SetpointTask(q0=(u, u), qd=(u, u), dq0=(0.0, 0.0), move_time=move_time)


@dataclass(frozen=True, slots=True)
class TrackingTask:
    """Track ``qd(t) = center + amplitude sin(2π frequency t + phase)`` on each joint.

    The arm starts at rest at ``qd(0) + start_offset``.

    Every field is per joint, a number or a distribution (checked by its bounds).

    Attributes:
        center: Per-joint mean angle (rad), within ``±MAX_ANGLE`` (1e6 rad).
        amplitude: Per-joint amplitude (rad), within ``±MAX_ANGLE``.
        frequency: Per-joint frequency (Hz), in ``[0, MAX_REFERENCE_FREQUENCY]`` (1 kHz).
        phase: Per-joint phase (rad), within ``±MAX_ANGLE``.
        start_offset: Per-joint initial error ``q(0) - qd(0)`` (rad), within ``±MAX_ANGLE``.
    """

    center: Validated[PerJointDist] = (0.0, 0.0)
    amplitude: Validated[PerJointDist] = (0.25 * math.pi, 0.25 * math.pi)
    frequency: Validated[PerJointDist] = (0.2, 0.3)
    phase: Validated[PerJointDist] = (0.0, 0.0)
    start_offset: Validated[PerJointDist] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("center", "amplitude", "phase", "start_offset"):
            object.__setattr__(self, name, _angle_pair(name, getattr(self, name)))
        frequency = ranged_pair("frequency", self.frequency, 0.0, MAX_REFERENCE_FREQUENCY, "Hz")
        object.__setattr__(self, "frequency", frequency)

    def sample(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Draw ``(x0, reference table)``; draws in field order, joint 1 first."""
        c = sample_pair(self.center, rng)
        a = sample_pair(self.amplitude, rng)
        f = sample_pair(self.frequency, rng)
        p = sample_pair(self.phase, rng)
        off = sample_pair(self.start_offset, rng)
        ref = np.array([[c[j], c[j], 0.0, a[j], f[j], p[j]] for j in range(2)])
        q0 = [c[j] + a[j] * math.sin(p[j]) + off[j] for j in range(2)]
        dq0 = [0.0, 0.0]
        return np.array([*q0, *dq0], dtype=float), ref


Task = SetpointTask | TrackingTask

TASKS: Final[dict[str, Callable[[], SetpointTask | TrackingTask]]] = {
    "thesis": SetpointTask,
    "random": random_targets,
    "tracking": TrackingTask,
}
"""Task names accepted by the env's ``task`` keyword (see :mod:`two_link_env.config_data`)."""


def reference_setpoint_elements(q_start, q_goal, move_time, t):
    """``(qd, dqd, ddqd)`` of one joint's set-point part (step or minimum-jerk) at time ``t``.

    The scalar kernel formula, branch-free (selects only), so that the kernel evaluates it for
    a block of arms at once.
    """
    delta = q_goal - q_start
    moving = (move_time > 0.0) & (t < move_time)
    m = move_time if moving else 1.0  # no division by 0 on the discarded side
    u = max(t, 0.0) / m
    u2 = u * u
    s = u2 * u * (10.0 - 15.0 * u + 6.0 * u2)
    ds = 30.0 * u2 * (1.0 - 2.0 * u + u2) / m
    dds = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (m * m)
    s = s if moving else 1.0
    ds = ds if moving else 0.0
    dds = dds if moving else 0.0
    return q_start + delta * s, delta * ds, delta * dds


def reference_sinusoid_elements(qd, dqd, ddqd, amplitude, frequency, phase, t):
    """Add a sinusoid ``amplitude sin(2π frequency t + phase)`` to ``(qd, dqd, ddqd)``."""
    w = 2.0 * np.pi * frequency
    arg = w * t + phase
    sn = np.sin(arg)
    return qd + amplitude * sn, dqd + amplitude * w * np.cos(arg), ddqd - amplitude * w * w * sn


def reference_elements(q_start, q_goal, move_time, amplitude, frequency, phase, t):
    """``(qd, dqd, ddqd)`` of one joint at time ``t`` from its reference-table row.

    The scalar kernel formula (the arguments are the :data:`REFERENCE_COLUMNS`); a set point
    needs no trigonometry.
    """
    qd, dqd, ddqd = reference_setpoint_elements(q_start, q_goal, move_time, t)
    if amplitude != 0.0:
        qd, dqd, ddqd = reference_sinusoid_elements(qd, dqd, ddqd, amplitude, frequency, phase, t)
    return qd, dqd, ddqd


def reference(ref: np.ndarray, t: float) -> np.ndarray:
    """Evaluate a reference table at ``t``: ``(qd1, qd2, dqd1, dqd2, ddqd1, ddqd2)``."""
    ref = np.asarray(ref, dtype=float).reshape(2, 6)
    (qd1, dqd1, ddqd1), (qd2, dqd2, ddqd2) = (
        reference_elements(q_start, q_goal, move_time, amplitude, frequency, phase, float(t))
        for q_start, q_goal, move_time, amplitude, frequency, phase in ref
    )
    return np.array([qd1, qd2, dqd1, dqd2, ddqd1, ddqd2])
