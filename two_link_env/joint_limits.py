"""Joint limits: mechanical stops as stiff, critically damped spring–dampers.

Past a limit the joint feels the stop torque (:func:`stop_torque_elements`)

    τ_stop = -m_eff (ω² δ + 2 ω δ̇),  ω = 1 / stop_time_constant,

pushing outward only (a stop never pulls), where ``δ`` is the penetration and
``m_eff = 1 / (M⁻¹)_jj`` the joint's effective inertia: the penetration then obeys a critically
damped second-order system with time constant ``stop_time_constant``, whatever the arm's
configuration and mass. This is how MuJoCo makes its joint limits soft (``solref = (timeconst,
dampratio)``, default ``(0.02, 1)``); the default here is stiffer, 0.01 s, which keeps the
penetration near ``v T / e`` (0.04 rad at 10 rad/s) while the contact stays resolved by the
default 5 ms RK4 substep (``ω h = 0.5``).

Why a spring–damper and not an inelastic stop: the integrator is fixed-step RK4 on a smooth
right-hand side, batched over thousands of arms; an impact needs per-arm event location and a
velocity jump, whereas the spring–damper keeps the right-hand side continuous in position (its
damping starts with the contact) and dissipative, and ``substeps="auto"`` resolves the contact
to its error tolerance.

Constraint metrics count what matters to a robot: the time spent past a soft margin inside the
limit, the peak violation past the limit, and the number of contacts (hits)
(:func:`two_link_env.metrics.constraint_metrics`). ``terminate=True`` ends an episode on the
first contact (for RL), with ``penalty`` taken off that step's reward.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

from two_link_env.params import Validated, _finite, as_items, check_range

Bound = tuple[float, float] | None
"""One joint's ``(low, high)`` limits (rad), or ``None`` for a joint without stops."""

MAX_STOP_TIME_CONSTANT: Final = 1.0
MIN_STOP_TIME_CONSTANT: Final = 1e-5
MAX_PENALTY: Final = 1e6


def _bound(j: int, value: Any) -> Bound:
    if value is None:
        return None
    items = as_items(value)
    if items is None or len(items) != 2:
        raise ValueError(
            f"joint_limits[{j}] must be (low, high) in rad or None (no limit), got {value!r}"
        )
    low = _finite(f"joint_limits[{j}][0]", items[0])
    high = _finite(f"joint_limits[{j}][1]", items[1])
    if not low < high:
        raise ValueError(f"joint_limits[{j}] needs low < high (rad), got ({low:g}, {high:g})")
    return (low, high)


@dataclass(frozen=True, slots=True)
class JointLimits:
    """The stops of both joints (see the module docstring).

    ``JointLimits(((lo1, hi1), (lo2, hi2)))`` or, in plain data, just the pair of pairs.

    Attributes:
        bounds: ``((lo1, hi1), (lo2, hi2))`` in rad, each ``low < high``; ``None`` in place of a
            pair leaves that joint free.
        margin: Soft margin inside each limit (rad), >= 0: time past it is a constraint metric.
        stop_time_constant: Time constant of the critically damped stop (s), in ``[1e-5, 1]``.
        terminate: End the episode at the first contact with a stop.
        penalty: Reward lost on the step that ends an episode at a stop, in ``[0, 1e6]``.

    Raises:
        TypeError, ValueError: For a value of the wrong type or outside its range (named).
    """

    bounds: Validated[tuple[Bound, Bound]]
    margin: float = 0.1
    stop_time_constant: float = 0.01
    terminate: bool = False
    penalty: float = 100.0

    def __post_init__(self) -> None:
        items = as_items(self.bounds)
        if items is None or len(items) != 2:
            raise ValueError(
                "joint_limits must be ((lo1, hi1), (lo2, hi2)) in rad (None for a free joint), "
                f"got {self.bounds!r}"
            )
        object.__setattr__(self, "bounds", (_bound(0, items[0]), _bound(1, items[1])))
        margin = _finite("joint_limits.margin", self.margin)
        if margin < 0.0:
            raise ValueError(f"joint_limits.margin must be >= 0 rad, got {margin:g}")
        object.__setattr__(self, "margin", margin)
        tc = check_range(
            "joint_limits.stop_time_constant", self.stop_time_constant,
            MIN_STOP_TIME_CONSTANT, MAX_STOP_TIME_CONSTANT, "s",
        )  # fmt: skip
        object.__setattr__(self, "stop_time_constant", tc)
        if not isinstance(self.terminate, bool):
            raise TypeError(f"joint_limits.terminate must be a bool, got {self.terminate!r}")
        penalty = check_range("joint_limits.penalty", self.penalty, 0.0, MAX_PENALTY)
        object.__setattr__(self, "penalty", penalty)

    def limits(self) -> tuple[float, float, float, float]:
        """``(lo1, hi1, lo2, hi2)`` with ``∓inf`` for a free joint."""
        out: list[float] = []
        for b in self.bounds:
            out.extend((-math.inf, math.inf) if b is None else b)
        return (out[0], out[1], out[2], out[3])

    def check_inside(self, name: str, q: Sequence[float]) -> None:
        """Refuse angles ``q`` (one per joint) outside the limits.

        Raises:
            ValueError: Naming ``name``, the joint and its limits.
        """
        for j, b in enumerate(self.bounds):
            if b is not None and not b[0] <= q[j] <= b[1]:
                raise ValueError(
                    f"{name}[{j}] = {q[j]:g} rad is outside joint_limits[{j}] = "
                    f"({b[0]:g}, {b[1]:g}) rad"
                )


def stop_torque_elements(q, dq, low, high, m_eff, omega):
    """The stop torque on one joint (N·m): outward only, zero between the limits."""
    k = m_eff * omega * omega
    c = 2.0 * m_eff * omega
    over = q - high
    under = low - q
    push_down = min(0.0, -(k * over + c * dq)) if over > 0.0 else 0.0
    push_up = max(0.0, k * under - c * dq) if under > 0.0 else 0.0
    return push_down + push_up


__all__ = ["JointLimits", "stop_torque_elements"]
