"""External joint-torque disturbances: sinusoid, step, impulse, band-limited noise.

Every disturbance is a frozen dataclass whose per-joint fields are numbers or distributions
(:class:`~two_link_env.params.UniformAbsolute`, :class:`~two_link_env.params.UniformScale`, the
latter relative to 1). At each reset the env turns the configured disturbances into a table of
*terms* with an explicit :class:`numpy.random.Generator`, one row per joint and component::

    [joint, amplitude (N·m), frequency (Hz), phase (rad), t_start (s), t_end (s)]

each contributing ``amplitude * sin(2π f t + phase)`` while ``t_start <= t < t_end``. A constant
is a term with ``f = 0`` and ``phase = π/2``, so a step and a rectangular impulse are windows of a
constant; band-limited noise is a sum of sinusoids with random frequencies below the cut-off and
random phases. The sum of the terms is sampled at the start of each control period and held over
it, like the action (zero-order hold); it is reported as ``info["tau_dist"]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from two_link_env.params import (
    PerJointDist,
    Validated,
    _finite,
    _positive,
    ranged_pair,
    sample_pair,
    sampled_pair,
)
from two_link_env.trig import sincos

TERM_COLUMNS: Final = ("joint", "amplitude", "frequency", "phase", "t_start", "t_end")
"""Columns of a disturbance-term table."""

_INF: Final = math.inf
_HALF_PI: Final = 0.5 * math.pi

PerJoint = PerJointDist


def _non_negative_pair(name: str, value: PerJoint, unit: str) -> tuple:
    """A per-joint value that is ``>= 0`` whatever is drawn (distribution bounds included)."""
    return ranged_pair(name, value, 0.0, math.inf, unit)


def _rows(joint_values: list[tuple[float, float, float, float, float]]) -> np.ndarray:
    return np.array(
        [(j, a, f, p, t0, t1) for j, (a, f, p, t0, t1) in enumerate(joint_values)], dtype=float
    ).reshape(-1, 6)


@dataclass(frozen=True, slots=True)
class Sinusoid:
    """``amplitude * sin(2π frequency t + phase)`` on each joint, for all ``t >= 0``.

    Attributes:
        amplitude: Per-joint amplitude (N·m).
        frequency: Per-joint frequency (Hz), >= 0 (a distribution's lower bound too).
        phase: Per-joint phase (rad); e.g. ``UniformAbsolute(0, 2*np.pi)`` for a random phase.
    """

    amplitude: Validated[PerJoint] = 2.0
    frequency: Validated[PerJoint] = 1.0
    phase: Validated[PerJoint] = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "phase"):
            object.__setattr__(self, name, sampled_pair(name, getattr(self, name)))
        object.__setattr__(self, "frequency", _non_negative_pair("frequency", self.frequency, "Hz"))

    def terms(self, rng: np.random.Generator) -> np.ndarray:
        """Sample the per-joint values and return the term table (2 rows)."""
        a = sample_pair(self.amplitude, rng)
        f = sample_pair(self.frequency, rng)
        p = sample_pair(self.phase, rng)
        return _rows([(a[j], f[j], p[j], 0.0, _INF) for j in range(2)])


@dataclass(frozen=True, slots=True)
class Step:
    """A constant torque ``amplitude`` switched on at ``time`` and held.

    Attributes:
        amplitude: Per-joint torque (N·m).
        time: Onset (s), >= 0; per joint, number or distribution (lower bound >= 0).
    """

    amplitude: Validated[PerJoint] = 1.0
    time: Validated[PerJoint] = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", sampled_pair("amplitude", self.amplitude))
        object.__setattr__(self, "time", _non_negative_pair("time", self.time, "s"))

    def terms(self, rng: np.random.Generator) -> np.ndarray:
        """Sample and return the term table (2 rows)."""
        a = sample_pair(self.amplitude, rng)
        t0 = sample_pair(self.time, rng)
        return _rows([(a[j], 0.0, _HALF_PI, t0[j], _INF) for j in range(2)])


@dataclass(frozen=True, slots=True)
class Impulse:
    """A rectangular pulse of ``amplitude`` from ``time`` for ``duration`` seconds.

    With the zero-order hold the pulse acts on every control period that starts inside
    ``[time, time + duration)``; the default duration is one period at the default ``dt``.

    Attributes:
        amplitude: Per-joint torque (N·m).
        time: Start (s), >= 0, per joint (a distribution's lower bound too).
        duration: Width (s), > 0.
    """

    amplitude: Validated[PerJoint] = 20.0
    time: Validated[PerJoint] = 1.0
    duration: float = 0.01

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", sampled_pair("amplitude", self.amplitude))
        object.__setattr__(self, "time", _non_negative_pair("time", self.time, "s"))
        object.__setattr__(self, "duration", _positive("duration", self.duration))

    def terms(self, rng: np.random.Generator) -> np.ndarray:
        """Sample and return the term table (2 rows)."""
        a = sample_pair(self.amplitude, rng)
        t0 = sample_pair(self.time, rng)
        return _rows([(a[j], 0.0, _HALF_PI, t0[j], t0[j] + self.duration) for j in range(2)])


@dataclass(frozen=True, slots=True)
class BandLimitedNoise:
    """Zero-mean noise with all its power below ``cutoff``: a random sum of sinusoids.

    Each joint gets ``n_components`` sinusoids with frequencies uniform in ``(0, cutoff]``, phases
    uniform in ``[0, 2π)`` and equal amplitudes ``std * sqrt(2 / n_components)``, so the
    time-averaged standard deviation is exactly ``std`` and the value is close to Gaussian for
    many components. All draws happen at reset, so the realization is fixed by the seed.

    Attributes:
        std: Per-joint standard deviation (N·m), >= 0; number or distribution (lower bound
            >= 0).
        cutoff: Highest frequency (Hz), > 0.
        n_components: Sinusoids per joint, >= 1.
    """

    std: Validated[PerJoint] = 1.0
    cutoff: float = 5.0
    n_components: int = 16

    def __post_init__(self) -> None:
        object.__setattr__(self, "std", _non_negative_pair("std", self.std, "N·m"))
        object.__setattr__(self, "cutoff", _positive("cutoff", self.cutoff))
        if isinstance(self.n_components, bool) or not isinstance(
            self.n_components, (int, np.integer)
        ):
            raise TypeError(f"n_components must be an int >= 1, got {self.n_components!r}")
        object.__setattr__(self, "n_components", int(self.n_components))
        if self.n_components < 1:
            raise ValueError(f"n_components must be >= 1, got {self.n_components}")

    def terms(self, rng: np.random.Generator) -> np.ndarray:
        """Sample and return the term table (``2 * n_components`` rows)."""
        std = sample_pair(self.std, rng)
        n = self.n_components
        freqs = self.cutoff * (1.0 - rng.random((2, n)))  # in (0, cutoff]
        phases = 2.0 * math.pi * rng.random((2, n))
        rows = np.empty((2 * n, 6))
        for j in range(2):
            block = rows[j * n : (j + 1) * n]
            block[:, 0] = j
            block[:, 1] = std[j] * math.sqrt(2.0 / n)
            block[:, 2] = freqs[j]
            block[:, 3] = phases[j]
            block[:, 4] = 0.0
            block[:, 5] = _INF
        return rows


Disturbance = Sinusoid | Step | Impulse | BandLimitedNoise
"""Any single disturbance; the env takes one or a sequence of them (their sum).

Their plain-data form (``{"kind": "sinusoid", ...}``) is read and written by
:mod:`two_link_env.config_data`."""


def sample_terms(disturbances: tuple[Disturbance, ...], rng: np.random.Generator) -> np.ndarray:
    """Concatenate the term tables of ``disturbances`` (in order), shape ``(n_terms, 6)``."""
    if not disturbances:
        return np.zeros((0, 6))
    return np.concatenate([d.terms(rng) for d in disturbances], axis=0)


WINDOW_TOLERANCE: Final = 1e-9
"""Seconds by which window edges are moved earlier, so that ``k * dt`` rounding below an edge
(``0.2 + 0.01`` vs ``21 * 0.01``) neither drops nor adds a control period."""


def disturbance_term_elements(joint, amplitude, frequency, phase, t_start, t_end, t):
    """Torque ``(v1, v2)`` (N·m) of one term-table row at time ``t``: one of them is 0.

    The scalar kernel formula, branch-free (the kernel evaluates a term for many arms at once).
    A term acts while ``t_start <= t < t_end``, both edges less :data:`WINDOW_TOLERANCE`.
    """
    on = (t_start - WINDOW_TOLERANCE <= t) & (t < t_end - WINDOW_TOLERANCE)
    v = amplitude * sincos(2.0 * np.pi * frequency * t + phase)[0]
    v = v if on else 0.0
    joint1 = joint == 0.0
    return (v if joint1 else 0.0), (0.0 if joint1 else v)


def disturbance_elements(terms, t):
    """Sum of the rows of a ``(T, 6)`` term table at time ``t`` per joint: ``(d1, d2)`` in N·m.

    Rows are added in table order, as the kernel does (a block of arms at a time).
    """
    d1 = 0.0
    d2 = 0.0
    for r in range(terms.shape[0]):
        v1, v2 = disturbance_term_elements(
            terms[r, 0], terms[r, 1], terms[r, 2], terms[r, 3], terms[r, 4], terms[r, 5], t
        )
        d1 += v1
        d2 += v2
    return d1, d2


def disturbance_torque(terms: np.ndarray, t: float) -> np.ndarray:
    """Disturbance torque (N·m) of a term table at time ``t``, shape ``(2,)``."""
    terms = np.asarray(terms, dtype=float).reshape(-1, 6)
    return np.array(disturbance_elements(terms, float(_finite("t", t))))
