"""Frozen, validated parameter objects: the arm, and how its parameters are randomized.

Everything here is plain data. Randomness never lives in these objects: sampling takes an explicit
:class:`numpy.random.Generator`, so every draw traces back to the seed the caller recorded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Final, cast

import numpy as np

G_EARTH: Final = 9.8
"""Gravitational acceleration used by the thesis (m/s²)."""


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _positive(name: str, value: Any) -> float:
    value = _finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value}")
    return value


def _non_negative(name: str, value: Any) -> float:
    value = _finite(name, value)
    if value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value}")
    return value


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (Python or NumPy, not ``bool``)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def as_items(value: Any) -> tuple[Any, ...] | None:
    """The elements of a list-like ``value``, or ``None`` if it is not one.

    List-like means any :class:`collections.abc.Sequence` except strings and bytes (tuples,
    lists, OmegaConf's ``ListConfig``), or a one-dimensional NumPy array. A ``ListConfig`` is read
    through ``OmegaConf.to_object``: OmegaConf stores the dataclass objects in a list (what Hydra's
    ``instantiate`` builds from ``[{_target_: ...}, ...]``) as structured configs, and that gives
    the objects back.
    """
    if isinstance(value, np.ndarray):
        return tuple(value.tolist()) if value.ndim == 1 else None
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes, bytearray)):
        return None
    if type(value).__module__.startswith("omegaconf."):
        from omegaconf import OmegaConf  # only reached with an OmegaConf value

        return tuple(cast(Sequence, OmegaConf.to_object(value)))  # a ListConfig gives a list
    return tuple(value)


def range_text(low: float, high: float, unit: str = "") -> str:
    """The allowed range ``[low, high]`` as error messages state it (``>= 0 s``, ``±1e+06 rad``)."""
    u = f" {unit}" if unit else ""
    if high == math.inf:
        return f">= {low:g}{u}"
    if low == -high:
        return f"within ±{high:g}{u}"
    return f"within [{low:g}, {high:g}]{u}"


def check_range(name: str, value: Any, low: float, high: float, unit: str = "") -> float:
    """``value`` as a float, if it is a finite real number with ``low <= value <= high``.

    Raises:
        TypeError: If ``value`` is not a real number.
        ValueError: If it is not finite or outside the range (named, with the range and unit).
    """
    value = _finite(name, value)
    if not low <= value <= high:
        raise ValueError(f"{name} must be {range_text(low, high, unit)}, got {value:g}")
    return value


def pair(name: str, value: Any, check=_finite) -> tuple[float, float]:
    """Return ``value`` as a validated per-joint pair; a scalar is used for both joints.

    Args:
        name: Parameter name used in error messages.
        value: A number or a sequence of two numbers (any list-like, see :func:`as_items`).
        check: Validator applied to each element (``name[i]`` is reported on failure).

    Raises:
        TypeError: If ``value`` is neither a number nor a sequence.
        ValueError: If ``value`` is a sequence whose length is not 2, or an element fails
            ``check``.
    """
    if is_number(value):
        value = (value, value)
    items = as_items(value)
    if items is None:
        raise TypeError(
            f"{name} must be a number or a pair (joint 1, joint 2), got {type(value).__name__}"
        )
    if len(items) != 2:
        raise ValueError(f"{name} must be a number or a pair (joint 1, joint 2), got {value!r}")
    return (check(f"{name}[0]", items[0]), check(f"{name}[1]", items[1]))


@dataclass(frozen=True, slots=True)
class ArmParams:
    """Physical parameters of the planar two-link arm (point masses at the link ends).

    The defaults are the thesis's Tables 3.1/4.1. Make variants with :func:`dataclasses.replace`.

    Attributes:
        m1: Mass at the end of link 1 (kg), > 0.
        m2: Mass at the end of link 2 (kg), > 0.
        l1: Length of link 1 (m), > 0.
        l2: Length of link 2 (m), > 0.
        g: Gravitational acceleration (m/s²), >= 0.
        friction: Viscous joint friction coefficients ``(b1, b2)`` (N·m·s/rad), >= 0; the joint
            torque ``-b * dq`` opposes the motion. The thesis has none.
    """

    m1: float = 1.0
    m2: float = 1.0
    l1: float = 1.0
    l2: float = 1.0
    g: float = G_EARTH
    friction: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        object.__setattr__(self, "g", _non_negative("g", self.g))
        object.__setattr__(self, "friction", pair("friction", self.friction, _non_negative))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | ArmParams) -> ArmParams:
        """Build from a mapping, rejecting unknown keys (the inverse of :meth:`to_dict`).

        Raises:
            TypeError: If ``data`` is neither an ``ArmParams`` nor a mapping, or a value has the
                wrong type.
            ValueError: For unknown keys (the allowed ones are listed) or invalid values.
        """
        if isinstance(data, ArmParams):
            return data
        if not isinstance(data, Mapping):
            raise TypeError(f"params must be an ArmParams or a mapping, got {type(data).__name__}")
        allowed = [f.name for f in fields(cls)]
        unknown = sorted((k for k in data if k not in allowed), key=str)
        if unknown:
            raise ValueError(f"unknown ArmParams key(s) {unknown}; allowed: {allowed}")
        return cls(**{str(k): v for k, v in data.items()})

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (JSON/YAML friendly)."""
        return {
            "m1": self.m1,
            "m2": self.m2,
            "l1": self.l1,
            "l2": self.l2,
            "g": self.g,
            "friction": list(self.friction),
        }


@dataclass(frozen=True, slots=True)
class UniformAbsolute:
    """A value drawn uniformly from ``[low, high]`` in the parameter's own unit."""

    low: float
    high: float

    def __post_init__(self) -> None:
        low = _finite("low", self.low)
        high = _finite("high", self.high)
        if low > high:
            raise ValueError(f"UniformAbsolute needs low <= high, got low={low}, high={high}")
        if not math.isfinite(high - low):
            raise ValueError(
                f"UniformAbsolute needs a finite width high - low, got low={low}, high={high}"
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def sample(self, rng: np.random.Generator, nominal: float) -> float:
        """Draw one value (``nominal`` is ignored: the range is absolute)."""
        del nominal
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True, slots=True)
class UniformScale:
    """A value ``nominal * u`` with ``u`` drawn uniformly from ``[low, high]`` (multiplicative)."""

    low: float
    high: float

    def __post_init__(self) -> None:
        low = _non_negative("low", self.low)
        high = _non_negative("high", self.high)
        if low > high:
            raise ValueError(f"UniformScale needs low <= high, got low={low}, high={high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def sample(self, rng: np.random.Generator, nominal: float) -> float:
        """Draw one value as a multiple of ``nominal``."""
        return float(nominal * rng.uniform(self.low, self.high))


Distribution = UniformAbsolute | UniformScale
"""A sampled scalar: absolute range or scale of the nominal value."""

PerJointDist = float | Distribution | tuple[float | Distribution, float | Distribution]
"""A per-joint value: one number/distribution for both joints, or a pair."""


def sample_value(
    value: float | Distribution, rng: np.random.Generator, nominal: float = 1.0
) -> float:
    """Return ``value`` if it is a number, else one draw from the distribution."""
    if isinstance(value, (UniformAbsolute, UniformScale)):
        return value.sample(rng, nominal)
    return float(value)


def check_distribution(name: str, value: Any, allow_number: bool = True) -> Any:
    """Validate that ``value`` is ``None``, a number (if allowed) or a distribution.

    Raises:
        TypeError: For any other type (the message names ``name`` and the allowed types).
        ValueError: For a non-finite number.
    """
    if value is None or isinstance(value, (UniformAbsolute, UniformScale)):
        return value
    if allow_number and is_number(value):
        return _finite(name, value)
    if allow_number:
        raise TypeError(
            f"{name} must be a real number or a distribution (UniformScale, UniformAbsolute), "
            f"got {type(value).__name__}"
        )
    raise TypeError(
        f"{name} must be None, UniformScale or UniformAbsolute, got {type(value).__name__}"
    )


@dataclass(frozen=True, slots=True)
class ParamRandomization:
    """Which plant parameters are resampled at every reset, and from what.

    Each field is ``None`` (keep the nominal value), a number (fixed value) or a
    :class:`UniformScale` / :class:`UniformAbsolute`. ``friction`` applies to both joints with
    independent draws. Draws happen in the order ``m1, m2, l1, l2, friction[0], friction[1]``,
    one per field that is a distribution, from the env's ``np_random``.

    Example: the thesis's heavy payload is ``ParamRandomization(m1=10.0, m2=10.0)``; masses
    within ±20 % are ``ParamRandomization(m1=UniformScale(0.8, 1.2), m2=UniformScale(0.8, 1.2))``.
    """

    m1: float | Distribution | None = None
    m2: float | Distribution | None = None
    l1: float | Distribution | None = None
    l2: float | Distribution | None = None
    friction: float | Distribution | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            spec = check_distribution(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, spec)
            low = spec if isinstance(spec, float) else getattr(spec, "low", None)
            if low is None:
                continue
            if f.name == "friction" and low < 0:
                raise ValueError(f"friction must be >= 0 (N·m·s/rad), got low {low}")
            if f.name != "friction" and low <= 0:
                raise ValueError(f"{f.name} must be > 0, got {spec!r}")

    def sample(self, rng: np.random.Generator, nominal: ArmParams) -> ArmParams:
        """Draw one plant from ``nominal`` and this specification."""
        values: dict[str, Any] = {}
        for name in ("m1", "m2", "l1", "l2"):
            spec = getattr(self, name)
            if spec is not None:
                values[name] = sample_value(spec, rng, getattr(nominal, name))
        if self.friction is not None:
            values["friction"] = tuple(
                sample_value(self.friction, rng, nominal.friction[j]) for j in range(2)
            )
        if not values:
            return nominal
        from dataclasses import replace

        return replace(nominal, **values)


def sampled_pair(name: str, value: Any) -> tuple[float | Distribution, float | Distribution]:
    """Validate a per-joint value whose elements are numbers or distributions.

    A single number or distribution applies to both joints (independent draws for a distribution).
    """
    if isinstance(value, (UniformAbsolute, UniformScale)) or is_number(value):
        value = (value, value)
    items = as_items(value)
    if items is None or len(items) != 2:
        raise ValueError(
            f"{name} must be a number, a distribution, or a pair of them (joint 1, joint 2); "
            f"got {value!r}"
        )
    return tuple(check_distribution(f"{name}[{j}]", v) for j, v in enumerate(items))  # type: ignore[return-value]


def ranged_pair(
    name: str, value: Any, low: float, high: float, unit: str = ""
) -> tuple[float | Distribution, float | Distribution]:
    """:func:`sampled_pair` whose every possible value lies in ``[low, high]``.

    Numbers are checked as they are, distributions by their bounds (a :class:`UniformScale` is
    relative to 1 wherever a per-joint value is sampled), so that a draw can never leave the range.

    Raises:
        TypeError, ValueError: As :func:`check_range`, naming ``name[joint]``.
    """
    pair_ = sampled_pair(name, value)
    for j, v in enumerate(pair_):
        for bound in (v.low, v.high) if isinstance(v, (UniformAbsolute, UniformScale)) else (v,):
            check_range(f"{name}[{j}]", bound, low, high, unit)
    return pair_


def sample_pair(value: tuple, rng: np.random.Generator, nominal: tuple = (1.0, 1.0)) -> tuple:
    """Draw both joints of a :func:`sampled_pair` (joint 1 first)."""
    return (sample_value(value[0], rng, nominal[0]), sample_value(value[1], rng, nominal[1]))
