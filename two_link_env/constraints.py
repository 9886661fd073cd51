"""Constraint metrics of the joint limits, per joint and episode, as robots count them.

With joint limits ``(low, high)`` and a soft ``margin`` inside them
(:mod:`two_link_env.joint_limits`), per joint and episode, on the true angle at the end of every
control step:

* ``limit_time`` (s): time past the soft margin, ``q > high - margin`` or ``q < low + margin``
  (``dt`` per step), the time spent too close to a stop;
* ``limit_violation`` (rad): the peak penetration past the limit, ``max(q - high, low - q, 0)``;
* ``limit_hits``: the number of contacts with a stop, a contact being a step in which the joint
  touched it (the kernel checks every RK4 stage) after one in which it did not.

A joint without limits scores 0 on all three, as does every joint of an env without them.
:func:`constraint_metrics` computes them for one trajectory, :class:`ConstraintTally` while a
batch of episodes runs (the evaluation engine); both give the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

CONSTRAINT_METRIC_NAMES: Final = ("limit_time", "limit_violation", "limit_hits")
"""Keys of :func:`constraint_metrics`, in table order."""

CONSTRAINT_METRIC_UNITS: Final = {"limit_time": "s", "limit_violation": "rad", "limit_hits": "-"}
"""Unit of each constraint metric."""

Bounds = Sequence[tuple[float, float] | None]


def _limits(bounds: Bounds | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    low = np.full(2, -math.inf)
    high = np.full(2, math.inf)
    for j, b in enumerate(bounds or (None, None)):
        if b is not None:
            low[j], high[j] = b
    return low, high


def constraint_metrics(
    q: ArrayLike, contact: ArrayLike, dt: float, bounds: Bounds | None, margin: float = 0.0
) -> dict[str, NDArray[np.float64]]:
    """The constraint metrics of one episode, per joint.

    Args:
        q: True joint angles at the end of each step (rad), shape ``(n, 2)``.
        contact: Whether each joint touched its stop in each step, shape ``(n, 2)``.
        dt: Control period (s).
        bounds: ``((lo1, hi1), (lo2, hi2))`` with ``None`` for a free joint; ``None``: no limits.
        margin: Soft margin inside the limits (rad), >= 0.

    Returns:
        ``{name: (2,) float64}`` for every name of :data:`CONSTRAINT_METRIC_NAMES`.

    Raises:
        ValueError: For arrays that are not ``(n, 2)`` or do not match.
    """
    q = np.asarray(q, dtype=np.float64)
    contact = np.asarray(contact, dtype=bool)
    if q.ndim != 2 or q.shape[1] != 2 or contact.shape != q.shape:
        raise ValueError(
            f"q and contact must both have shape (n, 2), got {q.shape}, {contact.shape}"
        )
    tally = ConstraintTally(1, dt, bounds, margin)
    for k in range(q.shape[0]):
        tally.add(q[k][None], contact[k][None])
    return {name: values[0] for name, values in tally.result().items()}


class ConstraintTally:
    """The constraint metrics of ``n`` episodes, accumulated step by step.

    Args:
        n: Number of episodes (arms).
        dt: Control period (s).
        bounds: The joint limits, as for :func:`constraint_metrics`.
        margin: Soft margin (rad).
    """

    def __init__(self, n: int, dt: float, bounds: Bounds | None, margin: float = 0.0) -> None:
        self._low, self._high = _limits(bounds)
        self._soft_low, self._soft_high = self._low + margin, self._high - margin
        self._dt = dt
        self._time = np.zeros((n, 2))
        self._violation = np.zeros((n, 2))
        self._hits = np.zeros((n, 2))
        self._touching = np.zeros((n, 2), dtype=bool)

    def add(
        self,
        q: NDArray[np.float64],
        contact: NDArray[np.bool_],
        live: NDArray[np.bool_] | None = None,
    ) -> None:
        """Count one step of every arm (those with ``live`` true; default all)."""
        past = (q > self._soft_high) | (q < self._soft_low)
        violation = np.maximum(np.maximum(q - self._high, self._low - q), 0.0)
        onset = contact & ~self._touching
        if live is not None:
            keep = live[:, None]
            past &= keep
            violation = np.where(keep, violation, 0.0)
            onset &= keep
            contact = np.where(keep, contact, self._touching)
        self._time += self._dt * past
        np.maximum(self._violation, violation, out=self._violation)
        self._hits += onset
        self._touching = contact

    def result(self) -> dict[str, NDArray[np.float64]]:
        """``{name: (n, 2)}`` for every name of :data:`CONSTRAINT_METRIC_NAMES`."""
        return {
            "limit_time": self._time.copy(),
            "limit_violation": self._violation.copy(),
            "limit_hits": self._hits.copy(),
        }


__all__ = [
    "CONSTRAINT_METRIC_NAMES",
    "CONSTRAINT_METRIC_UNITS",
    "ConstraintTally",
    "constraint_metrics",
]
