"""Frozen, validated parameter objects: the arm, and how its parameters are randomized.

Everything here is plain data. Randomness never lives in these objects: sampling takes an explicit
:class:`numpy.random.Generator`, so every draw traces back to the seed the caller recorded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Annotated, Any, Final, TypeVar, cast

import numpy as np

G_EARTH: Final = 9.8
"""Gravitational acceleration used by the thesis (m/s²)."""

_T = TypeVar("_T")

if TYPE_CHECKING:
    Validated = Annotated[_T, "validated in __post_init__"]
else:

    class Validated:
        """The annotation of a config field that ``__post_init__`` validates: ``Validated[T]``.

        Type checkers read it as ``T``. At run time it is ``Any``: OmegaConf, which Hydra's
        ``instantiate`` puts every config object through, refuses unions of containers
        (``float | UniformScale | tuple[...]``) but stores an ``Any`` field as it is, and
        ``__post_init__`` checks the value whatever the annotation says.
        """

        def __class_getitem__(cls, item: Any) -> Any:
            return Any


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
    """Physical parameters of the planar two-link arm.

    By default each link is massless with a point mass at its far end (the thesis's Tables
    3.1/4.1). Rigid links set the centre of mass ``lc`` (from the joint, along the link) and the
    inertia ``I`` about it; ``lc = l`` and ``I = 0`` is the point mass. Make variants with
    :func:`dataclasses.replace`.

    Attributes:
        m1: Mass of link 1 (kg), > 0.
        m2: Mass of link 2 (kg), > 0.
        l1: Length of link 1 (m), > 0 (joint 1 to joint 2).
        l2: Length of link 2 (m), > 0 (joint 2 to the fingertip).
        g: Gravitational acceleration (m/s²), >= 0.
        friction: Viscous joint friction coefficients ``(b1, b2)`` (N·m·s/rad), >= 0; the joint
            torque ``-b * dq`` opposes the motion. The thesis has none.
        coulomb: Coulomb (dry) joint friction ``(c1, c2)`` (N·m), >= 0: a moving joint feels
            ``-c sign(dq)``; a joint at rest stays at rest while the torque needed to hold it
            stays within ``±c`` (stiction, breakaway at ``c``). See the README's model section
            for the stick-slip model.
        lc1: Distance from joint 1 to link 1's centre of mass (m), in ``[0, l1]``; ``None``
            (default) is ``l1``, the point mass at the tip, also when ``l1`` is changed or
            randomized.
        lc2: Distance from joint 2 to link 2's centre of mass (m), in ``[0, l2]``; ``None`` is
            ``l2``.
        I1: Inertia of link 1 about its centre of mass (kg·m²), >= 0.
        I2: Inertia of link 2 about its centre of mass (kg·m²), >= 0.

    Raises:
        TypeError, ValueError: For a value of the wrong type or outside its range, or a mass
            distribution whose inertia matrix is singular (link 2 with ``lc2 = 0`` and
            ``I2 = 0``, or link 1 with ``lc1 = 0``, ``I1 = 0`` and ``I2 = 0``).
    """

    m1: float = 1.0
    m2: float = 1.0
    l1: float = 1.0
    l2: float = 1.0
    g: float = G_EARTH
    friction: tuple[float, float] = (0.0, 0.0)
    coulomb: tuple[float, float] = (0.0, 0.0)
    lc1: float | None = None
    lc2: float | None = None
    I1: float = 0.0
    I2: float = 0.0

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        object.__setattr__(self, "g", _non_negative("g", self.g))
        object.__setattr__(self, "friction", pair("friction", self.friction, _non_negative))
        object.__setattr__(self, "coulomb", pair("coulomb", self.coulomb, _non_negative))
        for name, length in (("lc1", self.l1), ("lc2", self.l2)):
            value = getattr(self, name)
            if value is not None:
                lc = check_range(name, value, 0.0, length, "m")
                object.__setattr__(self, name, lc)
        for name in ("I1", "I2"):
            object.__setattr__(self, name, _non_negative(name, getattr(self, name)))
        if self.m2 * self.com2 * self.com2 + self.I2 <= 0.0:
            raise ValueError(
                "link 2 has no inertia about joint 2 (lc2 = 0 and I2 = 0): its inertia matrix is "
                "singular; give it lc2 > 0 or I2 > 0"
            )
        if self.m1 * self.com1 * self.com1 + self.I1 <= 0.0 and self.I2 <= 0.0:
            raise ValueError(
                "link 1 has no inertia of its own (lc1 = 0 and I1 = 0) and link 2 none about its "
                "centre (I2 = 0): the inertia matrix is singular with the arm stretched; give "
                "lc1 > 0, I1 > 0 or I2 > 0"
            )

    @property
    def com1(self) -> float:
        """Distance from joint 1 to link 1's centre of mass (m): ``lc1``, or ``l1`` if unset."""
        return self.l1 if self.lc1 is None else self.lc1

    @property
    def com2(self) -> float:
        """Distance from joint 2 to link 2's centre of mass (m): ``lc2``, or ``l2`` if unset."""
        return self.l2 if self.lc2 is None else self.lc2

    @property
    def is_point_mass(self) -> bool:
        """Whether both links are point masses at their tips (``lc = l``, ``I = 0``)."""
        return self.com1 == self.l1 and self.com2 == self.l2 and self.I1 == 0.0 and self.I2 == 0.0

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
        """Plain-Python dictionary (JSON/YAML friendly); pairs as lists, unset ``lc`` as None."""
        return {
            f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in fields(self)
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


PER_JOINT_FIELDS: Final = ("friction", "coulomb")
"""Fields of :class:`ArmParams` that hold a per-joint pair (the others are scalars)."""


@dataclass(frozen=True, slots=True)
class ParamRandomization:
    """Which plant parameters are resampled at every reset, and from what.

    Each field is ``None`` (keep the nominal value), a number (fixed value) or a
    :class:`UniformScale` / :class:`UniformAbsolute`. ``friction`` and ``coulomb`` apply to both
    joints with independent draws. Draws happen in the order ``m1, m2, l1, l2, friction[0],
    friction[1], coulomb[0], coulomb[1], lc1, lc2, I1, I2``, one per field that is a
    distribution, from the env's ``np_random``. A ``UniformScale`` of ``lc1``/``lc2`` scales the
    nominal centre of mass (``l`` when unset); an unset ``lc`` follows a randomized ``l``.

    Example: the thesis's heavy payload is ``ParamRandomization(m1=10.0, m2=10.0)``; masses
    within ±20 % are ``ParamRandomization(m1=UniformScale(0.8, 1.2), m2=UniformScale(0.8, 1.2))``.
    """

    m1: Validated[float | Distribution | None] = None
    m2: Validated[float | Distribution | None] = None
    l1: Validated[float | Distribution | None] = None
    l2: Validated[float | Distribution | None] = None
    friction: Validated[float | Distribution | None] = None
    coulomb: Validated[float | Distribution | None] = None
    lc1: Validated[float | Distribution | None] = None
    lc2: Validated[float | Distribution | None] = None
    I1: Validated[float | Distribution | None] = None
    I2: Validated[float | Distribution | None] = None

    def __post_init__(self) -> None:
        for f in fields(self):
            spec = check_distribution(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, spec)
            low = spec if isinstance(spec, float) else getattr(spec, "low", None)
            if low is None:
                continue
            if f.name in ("m1", "m2", "l1", "l2"):
                if low <= 0:
                    raise ValueError(f"{f.name} must be > 0, got {spec!r}")
            elif low < 0:
                unit = _UNITS[f.name]
                raise ValueError(f"{f.name} must be >= 0 ({unit}), got low {low}")

    def sample(self, rng: np.random.Generator, nominal: ArmParams) -> ArmParams:
        """Draw one plant from ``nominal`` and this specification."""
        values: dict[str, Any] = {}
        for name in ("m1", "m2", "l1", "l2"):
            spec = getattr(self, name)
            if spec is not None:
                values[name] = sample_value(spec, rng, getattr(nominal, name))
        for name in PER_JOINT_FIELDS:
            spec = getattr(self, name)
            if spec is not None:
                base = getattr(nominal, name)
                values[name] = tuple(sample_value(spec, rng, base[j]) for j in range(2))
        for name, base in (("lc1", nominal.com1), ("lc2", nominal.com2), ("I1", nominal.I1),
                           ("I2", nominal.I2)):  # fmt: skip
            spec = getattr(self, name)
            if spec is not None:
                values[name] = sample_value(spec, rng, base)
        if not values:
            return nominal
        return replace(nominal, **values)


_UNITS: Final = {
    "friction": "N·m·s/rad",
    "coulomb": "N·m",
    "lc1": "m",
    "lc2": "m",
    "I1": "kg·m²",
    "I2": "kg·m²",
}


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
    return tuple(check_distribution(f"{name}[{j}]", v) for j, v in enumerate(items))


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


def sample_pair(
    value: PerJointDist, rng: np.random.Generator, nominal: tuple[float, float] = (1.0, 1.0)
) -> tuple[float, float]:
    """Draw both joints of a :func:`sampled_pair` (joint 1 first).

    ``value`` is a dataclass field that its ``__post_init__`` has made a pair; the field's type
    is the wider one its constructor accepts.

    Raises:
        TypeError: If ``value`` is not a pair.
    """
    if not isinstance(value, tuple):
        raise TypeError(f"expected a (joint 1, joint 2) pair, got {value!r}")
    return (sample_value(value[0], rng, nominal[0]), sample_value(value[1], rng, nominal[1]))
