"""The joint actuators: transport delay, first-order motor lag, torque-rate limit, torque limit.

A command ``u`` (N·m, the normalized action times ``max_torque``) reaches the joint through

1. a **transport delay** of ``delay`` whole control periods: the actuator acts at step ``k`` on
   the command of step ``k - delay`` (zero torque is commanded before the first one arrives);
2. a **first-order lag** ``T τ̇ = u - τ`` (the motor's electrical and current-loop dynamics),
3. limited in **rate**, ``|τ̇| <= R``, so that together ``τ̇ = clip((u - τ) / T, -R, R)``;
4. then the **torque limit** ``|τ| <= max_torque``.

The joint torque ``τ(t)`` is the exact solution of that equation with ``u`` held over the control
period (:func:`actuator_torque_elements`): a ramp at ``±R`` while ``|u - τ| > R T``, then the
exponential approach ``u - (u - τ) e^(-t/T)``. The integrator evaluates it at every RK4 stage, so
the plant sees the torque as it moves within a period. ``T = 0`` is no lag, ``R = None``
no rate limit; with both off and no delay the joint torque is the command, held over the period
(the ideal actuator, the default).

Every value is plain data; ``time_constant`` and ``rate_limit`` are per joint and may be drawn
per episode (a :class:`~two_link_env.params.UniformAbsolute` or
:class:`~two_link_env.params.UniformScale`, the latter relative to 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from two_link_env.params import PerJointDist, Validated, ranged_pair, sample_pair

MAX_DELAY: Final = 100
"""Longest transport delay (control periods), one second at the default ``dt``."""
MAX_TIME_CONSTANT: Final = 10.0
"""Longest motor time constant (s)."""
MIN_TIME_CONSTANT: Final = 1e-6
"""Shortest non-zero motor time constant (s); 0 means no lag."""
MAX_RATE_LIMIT: Final = 1e12
"""Largest finite torque-rate limit (N·m/s)."""


def check_steps(name: str, value: Any, high: int) -> int:
    """``value`` as an int in ``[0, high]`` (Python or NumPy integer, not a bool).

    Raises:
        TypeError: If it is not an integer.
        ValueError: If it is outside the range (named, with the range).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int in [0, {high}] (control steps), got {value!r}")
    if not 0 <= value <= high:
        raise ValueError(f"{name} must be an int in [0, {high}] (control steps), got {value}")
    return int(value)


@dataclass(frozen=True, slots=True)
class Actuator:
    """How a commanded torque reaches the joint (see the module docstring).

    Attributes:
        delay: Transport delay in control periods, an int in ``[0, 100]``.
        time_constant: Motor lag ``T`` per joint (s): 0 (no lag) or in ``[1e-6, 10]``.
        rate_limit: Torque-rate limit ``R`` per joint (N·m/s), > 0; ``None`` for none.

    Raises:
        TypeError, ValueError: For a value of the wrong type or outside its range (named).
    """

    delay: int = 0
    time_constant: Validated[PerJointDist] = 0.0
    rate_limit: Validated[PerJointDist | None] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay", check_steps("actuator.delay", self.delay, MAX_DELAY))
        lag = ranged_pair("actuator.time_constant", self.time_constant, 0.0, MAX_TIME_CONSTANT, "s")
        for j, value in enumerate(lag):
            low = value if isinstance(value, float) else value.low
            if 0.0 < low < MIN_TIME_CONSTANT:
                raise ValueError(
                    f"actuator.time_constant[{j}] must be 0 (no lag) or within "
                    f"[{MIN_TIME_CONSTANT:g}, {MAX_TIME_CONSTANT:g}] s, got {low:g}"
                )
            high = value if isinstance(value, float) else value.high
            if low == 0.0 and high > 0.0:
                raise ValueError(
                    f"actuator.time_constant[{j}] is drawn from [0, {high:g}] s; a drawn lag must "
                    f"be >= {MIN_TIME_CONSTANT:g} s (0 is fixed: no lag)"
                )
        object.__setattr__(self, "time_constant", lag)
        if self.rate_limit is not None:
            rate = ranged_pair("actuator.rate_limit", self.rate_limit, 0.0, MAX_RATE_LIMIT, "N·m/s")
            for j, value in enumerate(rate):
                low = value if isinstance(value, float) else value.low
                if low <= 0.0:
                    raise ValueError(
                        f"actuator.rate_limit[{j}] must be > 0 N·m/s (None: no limit), got {low:g}"
                    )
            object.__setattr__(self, "rate_limit", rate)

    @property
    def is_ideal(self) -> bool:
        """Whether the command reaches the joint at once and exactly (no delay, lag or limit)."""
        return self.delay == 0 and self.time_constant == (0.0, 0.0) and self.rate_limit is None

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float, float]:
        """Draw ``(T1, T2, R1, R2)`` for one episode (``R = inf`` without a rate limit).

        Draw order: ``time_constant`` joint 1 then 2, then ``rate_limit`` (only for fields that
        are distributions).
        """
        t1, t2 = sample_pair(self.time_constant, rng)
        if self.rate_limit is None:
            return t1, t2, math.inf, math.inf
        r1, r2 = sample_pair(self.rate_limit, rng)
        return t1, t2, r1, r2


def actuator_torque_elements(tau0, u, time_constant, rate_limit, t):
    """Joint torque ``t`` seconds after ``tau0`` under the held command ``u``.

    The exact solution of ``τ̇ = clip((u - τ) / T, -R, R)``, ``τ(0) = tau0``
    (:func:`lagged_torque_elements` with ``e^(-t/T)``).
    """
    decay = np.exp(-t / time_constant) if time_constant > 0.0 else 0.0
    return lagged_torque_elements(tau0, u, time_constant, rate_limit, t, decay)


def lagged_torque_elements(tau0, u, time_constant, rate_limit, t, decay):
    """:func:`actuator_torque_elements` given ``decay = e^(-t/T)`` (the kernel keeps it).

    With ``d = u - tau0`` and ``|d| > R T`` a ramp ``tau0 + sign(d) R t`` until
    ``|u - τ| = R T`` (at ``t_s = (|d| - R T) / R``), then ``u - sign(d) R T e^(-(t - t_s)/T)``;
    with ``|d| <= R T`` the exponential ``u - d e^(-t/T)`` from the start. ``T = 0`` (no lag)
    is the ramp ``tau0 + clip(d, -R t, R t)``, and with ``R = inf`` as well the command itself.
    """
    d = u - tau0
    s = 1.0 if d >= 0.0 else -1.0
    ad = abs(d)
    if time_constant == 0.0:
        if rate_limit == np.inf:
            return u
        return tau0 + s * min(ad, rate_limit * t)
    band = rate_limit * time_constant  # inf without a rate limit
    if ad <= band:
        return u - d * decay
    t_switch = (ad - band) / rate_limit
    if t <= t_switch:
        return tau0 + s * rate_limit * t
    return u - s * band * np.exp(-(t - t_switch) / time_constant)


def lag_select_elements(tau0, u, time_constant, rate_limit, t, decay, after):
    """:func:`lagged_torque_elements`, branch-free, with the ramp's end as a state.

    ``decay = e^(-t/T)``; ``after = e^(-(t - t_s)/T)`` once past the ramp's end ``t_s``, and 0
    before its first value is known. Returns ``(torque, need)``: ``need`` is 1.0 when ``t`` is
    the first time past ``t_s``, where ``after`` must be evaluated (``exp``) and the torque
    recomputed with it; the kernel does that per arm, and every other value here for many arms
    at once.
    """
    d = u - tau0
    s = 1.0 if d >= 0.0 else -1.0
    ad = abs(d)
    band = rate_limit * time_constant
    ramp = tau0 + s * min(ad, rate_limit * t)
    t_switch = (ad - band) / rate_limit
    ramping = (time_constant > 0.0) & (ad > band)
    past = ramping & (t > t_switch)
    lagged = (
        u - s * band * after if past else (tau0 + s * rate_limit * t if ramping else u - d * decay)
    )
    tau = (u if rate_limit == np.inf else ramp) if time_constant == 0.0 else lagged
    return tau, (1.0 if past & (after == 0.0) else 0.0)


__all__ = [
    "MAX_DELAY",
    "Actuator",
    "actuator_torque_elements",
    "check_steps",
    "lag_select_elements",
    "lagged_torque_elements",
]
