"""The plain-data form of every configuration value: what YAML, JSON and Hydra configs hold.

:class:`~two_link_env.simulation.EnvConfig` validates each of its fields with the ``*_from_data``
functions here, so the env's keywords (``gym.make("TwoLinkArm-v0", **kwargs)``), ``EnvConfig``
itself and :meth:`EnvConfig.from_dict <two_link_env.simulation.EnvConfig.from_dict>` accept
the same values: a config object, or its plain data from any :class:`~collections.abc.Mapping`
and :class:`~collections.abc.Sequence` (``dict``/``list``/``tuple``, OmegaConf's
``DictConfig``/``ListConfig``). :func:`to_data` writes the inverse, with lists for pairs::

    params: {m1: 1.0, m2: 5.0, l1: 1.0, l2: 1.0, g: 9.8, friction: [0.0, 0.0]}
    task:                                   # or "thesis", "random", "tracking"
      kind: setpoint                        # setpoint, tracking or random (random_targets)
      q0: [{uniform_absolute: [-3.14, 3.14]}, 0.0]
      qd: [1.57, -1.57]
    randomization: {m1: {uniform_scale: [0.5, 2.0]}, friction: 0.1}
    disturbance:                            # one mapping, or a list of them (summed)
      - {kind: sinusoid, amplitude: {uniform_absolute: [0.0, 3.0]}, frequency: 1.0}
      - {kind: step, amplitude: [5.0, 0.0], time: 2.0}

A sampled value is ``{uniform_scale: [low, high]}`` (a multiple of the nominal value) or
``{uniform_absolute: [low, high]}`` (in the value's own unit). Unknown keys and kinds are
errors: a ``ValueError`` or ``TypeError`` whose message starts with the path of the offending
value (``task.q0[0]: ...``) and lists what is allowed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any, Final, TypeAlias

from two_link_env.actuators import Actuator
from two_link_env.disturbances import BandLimitedNoise, Disturbance, Impulse, Sinusoid, Step
from two_link_env.joint_limits import JointLimits
from two_link_env.params import (
    ArmParams,
    Distribution,
    ParamRandomization,
    UniformAbsolute,
    UniformScale,
    as_items,
)
from two_link_env.sensors import Sensor
from two_link_env.tasks import TASKS, SetpointTask, Task, TrackingTask, random_targets

DISTRIBUTION_KINDS: Final[dict[str, type[Distribution]]] = {
    "uniform_scale": UniformScale,
    "uniform_absolute": UniformAbsolute,
}
"""Keys of a sampled value's mapping, ``{kind: [low, high]}``."""

DISTURBANCE_KINDS: Final[dict[str, type[Disturbance]]] = {
    "sinusoid": Sinusoid,
    "step": Step,
    "impulse": Impulse,
    "noise": BandLimitedNoise,
}
"""The ``kind`` of a disturbance's mapping (``{"kind": "sinusoid", ...}``)."""

TASK_KINDS: Final[dict[str, type[Task]]] = {"setpoint": SetpointTask, "tracking": TrackingTask}
"""The ``kind`` of a task's mapping; ``kind: random`` (:func:`random_targets`) is the third."""

RANDOM_TASK_KEYS: Final = ("low", "high", "move_time")
"""Keys of a ``kind: random`` task besides ``kind``."""

DisturbanceData: TypeAlias = Disturbance | Mapping[str, Any]
"""One disturbance as an object or as its mapping."""

_KIND_OF: Final[dict[type, str]] = {
    cls: kind for kind, cls in (*DISTURBANCE_KINDS.items(), *TASK_KINDS.items())
}


def located(where: str, exc: Exception) -> TypeError | ValueError:
    """``exc`` as a ``TypeError`` or ``ValueError`` whose message starts with ``where``."""
    cls = TypeError if isinstance(exc, TypeError) else ValueError
    return cls(f"{where}: {exc}" if where else str(exc))


def _join(where: str, key: Any) -> str:
    return f"{where}.{key}" if where else str(key)


# --------------------------------------------------------------------------- plain data out


def to_data(value: Any) -> Any:
    """The plain data of a config value: dicts, lists, numbers, strings and ``None``.

    Accepts :class:`~two_link_env.params.ArmParams`, the distributions, ``ParamRandomization``,
    the tasks, the disturbances, tuples and lists of them, and numbers; an object with a
    ``to_dict()`` method (``EnvConfig``) is written by it.

    Raises:
        TypeError: For a value with no plain-data form.
    """
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (UniformScale, UniformAbsolute)):
        kind = "uniform_scale" if isinstance(value, UniformScale) else "uniform_absolute"
        return {kind: [value.low, value.high]}
    if type(value) in _KIND_OF:
        return {"kind": _KIND_OF[type(value)], **_fields_to_data(value)}
    if isinstance(value, (ParamRandomization, Actuator, Sensor, JointLimits)):
        return _fields_to_data(value)
    if isinstance(value, (tuple, list)):
        return [to_data(v) for v in value]
    if hasattr(value, "to_dict"):
        return value.to_dict()
    raise TypeError(f"no plain-data form for {type(value).__name__}: {value!r}")


def _fields_to_data(obj: Any) -> dict[str, Any]:
    return {f.name: to_data(getattr(obj, f.name)) for f in fields(obj)}


# --------------------------------------------------------------------------- plain data in


def distribution_from_data(value: Any, where: str) -> Distribution:
    """A distribution from ``{uniform_scale: [low, high]}`` or ``{uniform_absolute: ...}``.

    A ``UniformScale``/``UniformAbsolute`` object is returned as it is.

    Raises:
        ValueError: For another mapping, or bounds that are not a valid ``[low, high]``.
        TypeError: For bounds that are not numbers.
    """
    if isinstance(value, (UniformScale, UniformAbsolute)):
        return value
    kind = next(iter(value)) if isinstance(value, Mapping) and len(value) == 1 else None
    if kind not in DISTRIBUTION_KINDS:
        raise ValueError(
            f"{where}: a sampled value is one of "
            f"{', '.join(f'{{{k}: [low, high]}}' for k in DISTRIBUTION_KINDS)}, got {value!r}"
        )
    bounds = as_items(value[kind])
    if bounds is None or len(bounds) != 2:
        raise ValueError(f"{where}.{kind}: needs [low, high], got {value[kind]!r}")
    try:
        return DISTRIBUTION_KINDS[kind](*bounds)
    except (TypeError, ValueError) as exc:
        raise located(f"{where}.{kind}", exc) from None


def value_from_data(value: Any, where: str) -> Any:
    """A field value of a task, disturbance or randomization: numbers stay as they are.

    A mapping becomes a distribution (:func:`distribution_from_data`) and a list-like becomes a
    tuple of such values; anything else is left to the field's own validation.
    """
    if isinstance(value, Mapping):
        return distribution_from_data(value, where)
    items = as_items(value)
    if items is not None:
        return tuple(value_from_data(v, f"{where}[{i}]") for i, v in enumerate(items))
    return value


def _fields_from_data(data: Mapping, cls: type, where: str, skip: tuple[str, ...] = ()) -> Any:
    """``cls(**data)``, unknown keys rejected, each value read by :func:`value_from_data`."""
    allowed = [f.name for f in fields(cls)]
    unknown = sorted((k for k in data if k not in allowed and k not in skip), key=str)
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {unknown} for {cls.__name__}; allowed: {[*skip, *allowed]}"
        )
    kwargs = {k: value_from_data(v, _join(where, k)) for k, v in data.items() if k not in skip}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise located(where, exc) from None


def params_from_data(value: Any, where: str = "params") -> ArmParams:
    """The arm's parameters from an ``ArmParams``, a mapping of its fields or ``None`` (defaults).

    Raises:
        TypeError: For another type, or a field of the wrong type.
        ValueError: For unknown keys or invalid values (the message starts with ``where``).
    """
    if value is None:
        return ArmParams()
    if isinstance(value, ArmParams):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(
            f"{where} must be an ArmParams or a mapping of its fields, got {type(value).__name__}"
        )
    try:
        return ArmParams.from_dict(value)
    except (TypeError, ValueError) as exc:
        raise located(where, exc) from None


def task_from_data(value: Any, where: str = "task") -> Task:
    """A task from its name, a task object or a mapping with a ``kind``.

    Names are :data:`~two_link_env.tasks.TASKS` (``"thesis"``, ``"random"``, ``"tracking"``);
    a mapping has ``kind: setpoint`` or ``kind: tracking`` and the task's fields, or
    ``kind: random`` and the arguments of :func:`~two_link_env.tasks.random_targets`.

    Raises:
        TypeError: For another type, or a field of the wrong type.
        ValueError: For an unknown name, kind or key, or an invalid value.
    """
    if isinstance(value, (SetpointTask, TrackingTask)):
        return value
    if isinstance(value, str):
        if value not in TASKS:
            raise ValueError(
                f"unknown {where} {value!r}; allowed: {sorted(TASKS)} or a task object"
            )
        return TASKS[value]()
    if not isinstance(value, Mapping):
        raise TypeError(
            f"{where} must be one of {sorted(TASKS)}, a SetpointTask/TrackingTask or a mapping "
            f"with 'kind' in {[*TASK_KINDS, 'random']}, got {type(value).__name__}"
        )
    kind = value.get("kind")
    if kind == "random":
        unknown = sorted((k for k in value if k not in ("kind", *RANDOM_TASK_KEYS)), key=str)
        if unknown:
            raise ValueError(
                f"{where}: unknown key(s) {unknown} for kind 'random'; "
                f"allowed: {['kind', *RANDOM_TASK_KEYS]}"
            )
        try:
            return random_targets(**{k: v for k, v in value.items() if k != "kind"})
        except (TypeError, ValueError) as exc:
            raise located(where, exc) from None
    if not isinstance(kind, str) or kind not in TASK_KINDS:
        raise ValueError(
            f"{_join(where, 'kind')} must be one of {[*TASK_KINDS, 'random']}, got {kind!r}"
        )
    return _fields_from_data(value, TASK_KINDS[kind], where, skip=("kind",))


def randomization_from_data(value: Any, where: str = "randomization") -> ParamRandomization | None:
    """``None``, a ``ParamRandomization``, or a mapping of its fields (numbers or sampled values).

    Raises:
        TypeError: For another type, or a field of the wrong type.
        ValueError: For unknown keys or invalid values.
    """
    if value is None or isinstance(value, ParamRandomization):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(
            f"{where} must be None or a ParamRandomization (or a mapping of its fields), got "
            f"{type(value).__name__}"
        )
    return _fields_from_data(value, ParamRandomization, where)


def disturbance_from_data(value: Any, where: str) -> Disturbance:
    """One disturbance from an object or a mapping ``{"kind": ..., **fields}``.

    Raises:
        TypeError: For another type, or a field of the wrong type.
        ValueError: For a missing or unknown kind, an unknown key or an invalid value.
    """
    if isinstance(value, (Sinusoid, Step, Impulse, BandLimitedNoise)):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(
            f"{where} must be a disturbance object or a mapping with 'kind' in "
            f"{list(DISTURBANCE_KINDS)}, got {type(value).__name__}"
        )
    kind = value.get("kind")
    if not isinstance(kind, str) or kind not in DISTURBANCE_KINDS:
        raise ValueError(
            f"{where}: unknown disturbance kind {kind!r}; allowed: {list(DISTURBANCE_KINDS)}"
        )
    return _fields_from_data(value, DISTURBANCE_KINDS[kind], where, skip=("kind",))


def disturbances_from_data(value: Any, where: str = "disturbance") -> tuple[Disturbance, ...]:
    """``None``, one disturbance (object or mapping) or a sequence of them, as a tuple.

    A mapping (an OmegaConf ``DictConfig`` too) is one disturbance, never a sequence of keys.

    Raises:
        TypeError: For another type, or a field of the wrong type.
        ValueError: For a string, a missing or unknown kind, an unknown key or an invalid value.
    """
    if value is None:
        return ()
    if isinstance(value, (Mapping, Sinusoid, Step, Impulse, BandLimitedNoise)):
        return (disturbance_from_data(value, where),)
    if isinstance(value, str):
        raise ValueError(
            f"{where} must be None, a disturbance (object or mapping) or a sequence of them; "
            f"got the string {value!r} (kinds: {list(DISTURBANCE_KINDS)})"
        )
    items = as_items(value)
    if items is None:
        raise TypeError(
            f"{where} must be None, a disturbance (object or mapping) or a sequence of them, "
            f"got {type(value).__name__}"
        )
    return tuple(disturbance_from_data(d, f"{where}[{i}]") for i, d in enumerate(items))


def _spec_from_data(value: Any, cls: type, where: str) -> Any:
    """``None`` (the default ``cls()``), a ``cls`` or a mapping of its fields."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(
            f"{where} must be None, a {cls.__name__} or a mapping of its fields, got "
            f"{type(value).__name__}"
        )
    return _fields_from_data(value, cls, where)


def actuator_from_data(value: Any, where: str = "actuator") -> Actuator:
    """``None`` (the ideal actuator), an :class:`~two_link_env.actuators.Actuator` or a mapping.

    Raises:
        TypeError, ValueError: For another type, an unknown key or an invalid value (the message
            starts with ``where``).
    """
    return _spec_from_data(value, Actuator, where)


def sensor_from_data(value: Any, where: str = "sensor") -> Sensor:
    """``None`` (the ideal sensor), a :class:`~two_link_env.sensors.Sensor` or a mapping.

    Raises:
        TypeError, ValueError: For another type, an unknown key or an invalid value.
    """
    return _spec_from_data(value, Sensor, where)


def joint_limits_from_data(value: Any, where: str = "joint_limits") -> JointLimits | None:
    """Joint limits from ``None`` (no stops), a ``JointLimits``, its mapping, or the bounds.

    The bounds alone are ``((lo1, hi1), (lo2, hi2))`` (rad); see
    :class:`~two_link_env.joint_limits.JointLimits`.

    Raises:
        TypeError, ValueError: For another type, an unknown key or an invalid value.
    """
    if value is None or isinstance(value, JointLimits):
        return value
    if isinstance(value, Mapping):
        return _fields_from_data(value, JointLimits, where)
    if as_items(value) is None:
        raise TypeError(
            f"{where} must be None, ((lo1, hi1), (lo2, hi2)) in rad, a JointLimits or a mapping "
            f"of its fields, got {type(value).__name__}"
        )
    try:
        return JointLimits(bounds=value_from_data(value, where))
    except (TypeError, ValueError) as exc:
        raise located("", exc) from None


__all__ = [
    "DISTRIBUTION_KINDS",
    "DISTURBANCE_KINDS",
    "TASK_KINDS",
    "DisturbanceData",
    "actuator_from_data",
    "distribution_from_data",
    "disturbance_from_data",
    "disturbances_from_data",
    "joint_limits_from_data",
    "params_from_data",
    "randomization_from_data",
    "sensor_from_data",
    "task_from_data",
    "to_data",
    "value_from_data",
]
