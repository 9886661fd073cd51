"""The plain-data form of every configuration value: what YAML, JSON and Hydra configs hold.

:class:`~two_link_env.simulation.EnvConfig` reads each of its fields in this form, so the env's
keywords (``gym.make("TwoLinkArm-v0", **kwargs)``), ``EnvConfig`` itself and
:meth:`EnvConfig.from_dict <two_link_env.simulation.EnvConfig.from_dict>` accept the same
values: a config object, or its plain data from any :class:`~collections.abc.Mapping` and
:class:`~collections.abc.Sequence` (``dict``/``list``/``tuple``, OmegaConf's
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
``{uniform_absolute: [low, high]}`` (in the value's own unit).

Each form is a pydantic model (:mod:`two_link_env.schema`), and a value is read in two steps.
The model reads the form: the keys of every mapping (an unknown one is refused with the closest
valid one), the ``kind`` of a task or disturbance, the sampled values, the pairs, and numbers as
numbers (not strings or booleans). The config class then checks the values as it is built
(ranges, relations between fields), as it does for Python callers. Either way the message starts
with the path of the value and says what is allowed (``task.q0[0]: expected a number ...``,
``task: center[1] must be within ±1e+06 rad, got 2e+06``); an input of the wrong type raises
:class:`EnvDataTypeError` (a ``TypeError``), anything else :class:`EnvDataError` (a
``ValueError``). The JSON Schema of the forms (``two-link-arm schema env``) states the ranges
too. :func:`from_data` reads one value, :func:`to_data` writes one.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import MISSING, fields, is_dataclass
from typing import Annotated, Any, ClassVar, Final, Literal, TypeAlias, get_args

from pydantic import BeforeValidator, ConfigDict, Field, Tag, TypeAdapter, model_validator

from two_link_env.actuators import MAX_DELAY, MAX_RATE_LIMIT, MAX_TIME_CONSTANT, Actuator
from two_link_env.disturbances import BandLimitedNoise, Disturbance, Impulse, Sinusoid, Step
from two_link_env.joint_limits import (
    MAX_PENALTY,
    MAX_STOP_TIME_CONSTANT,
    MIN_STOP_TIME_CONSTANT,
    JointLimits,
)
from two_link_env.params import (
    ArmParams,
    Distribution,
    ParamRandomization,
    PerJointDist,
    UniformAbsolute,
    UniformScale,
    as_items,
    is_number,
)
from two_link_env.schema import (
    Built,
    Flag,
    Integer,
    NoneIsEmpty,
    ReadAs,
    Real,
    SchemaError,
    SchemaRange,
    StrictModel,
    chosen_by,
    fail,
    validate,
)
from two_link_env.sensors import (
    MAX_ENCODER_COUNTS,
    MAX_FILTER,
    MAX_SENSOR_DELAY,
    MIN_ENCODER_COUNTS,
    Sensor,
)
from two_link_env.tasks import (
    MAX_ANGLE,
    MAX_REFERENCE_FREQUENCY,
    MAX_SPEED,
    TASKS,
    SetpointTask,
    Task,
    TrackingTask,
    random_targets,
)


class EnvDataError(SchemaError):
    """Plain data of the env's configuration that does not follow its form or range.

    The message starts with the path of the value (``disturbance[1].kind``) and says what is
    allowed.
    """


class EnvDataTypeError(EnvDataError, TypeError):
    """An :class:`EnvDataError` about the type of an input: a ``TypeError`` as well.

    A string for a number, a list for a mapping: Python's convention makes that a type error.
    """


DisturbanceData: TypeAlias = Disturbance | Mapping[str, Any]
"""One disturbance as an object or as its mapping."""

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
    if isinstance(value, (tuple, list)):
        return [to_data(v) for v in value]
    if type(value) in _KIND_OF:
        return {"kind": _KIND_OF[type(value)], **_fields_to_data(value)}
    if isinstance(value, (ParamRandomization, Actuator, Sensor, JointLimits)):
        return _fields_to_data(value)
    if hasattr(value, "to_dict"):
        return value.to_dict()
    raise TypeError(f"no plain-data form for {type(value).__name__}: {value!r}")


def _fields_to_data(obj: Any) -> dict[str, Any]:
    return {f.name: to_data(getattr(obj, f.name)) for f in fields(obj)}


# --------------------------------------------------------------------------- numbers and pairs


def optional(**field: Any) -> Any:
    """A key that may be left out: the config class's own default then applies.

    The JSON Schema shows that default (:class:`ClassData`); ``field`` goes to pydantic's
    ``Field`` (an ``alias``).
    """
    return Field(None, **field)


Num = Annotated[float, Real()]
"""A finite number (NumPy's too; not a string or a boolean)."""
NonNegativeNum = Annotated[Num, SchemaRange(0.0)]
PositiveNum = Annotated[Num, SchemaRange(0.0, low_open=True)]


def _pair_of(what: str) -> BeforeValidator:
    """A list of two as a tuple; a list of another length fails with ``{what}, got [...]``."""

    def check(value: Any) -> Any:
        if not isinstance(value, list | tuple):
            return value  # the tuple's own error: expected a list
        if len(value) != 2:
            raise fail(f"{what}, got {list(value)!r}")
        return tuple(value)

    return BeforeValidator(check)


_PAIR: Final = "expected a pair (joint 1, joint 2)"
_SAMPLED: Final = (
    "a sampled value ({uniform_scale: [low, high]} or {uniform_absolute: [low, high]})"
)

Bounds = Annotated[tuple[Num, Num], _pair_of("needs [low, high]")]
"""The ``[low, high]`` of a sampled value."""


def _one_key(schema: dict[str, Any]) -> None:
    """The JSON Schema of a mapping with one key of those listed."""
    schema.update(minProperties=1, maxProperties=1)
    for prop in schema["properties"].values():
        prop.pop("default", None)


class SampledData(StrictModel):
    """A value drawn at every reset from ``[low, high]``.

    ``{uniform_scale: [low, high]}`` is a multiple of the nominal value,
    ``{uniform_absolute: [low, high]}`` a value in the parameter's own unit.
    """

    model_config = ConfigDict(json_schema_extra=_one_key)

    uniform_scale: Annotated[UniformScale, Built(Bounds, lambda b: UniformScale(*b))] = optional()
    uniform_absolute: Annotated[UniformAbsolute, Built(Bounds, lambda b: UniformAbsolute(*b))] = (
        optional()
    )

    @model_validator(mode="after")
    def _one_kind(self) -> SampledData:
        if len(self.model_fields_set) != 1:
            got = "both" if self.model_fields_set else "an empty mapping"
            raise fail(
                "a sampled value is one of {uniform_scale: [low, high]} or "
                f"{{uniform_absolute: [low, high]}}, got {got}"
            )
        return self

    def value(self) -> Distribution:
        """The distribution."""
        if "uniform_scale" in self.model_fields_set:
            return self.uniform_scale
        return self.uniform_absolute


Sampled = Annotated[Distribution, Built(SampledData, SampledData.value)]
"""A sampled value (or a ``UniformScale``/``UniformAbsolute``, taken as it is)."""


def _number_or_sampled(value: Any) -> str | None:
    if isinstance(value, Mapping | UniformScale | UniformAbsolute):
        return "sampled"
    return "number" if is_number(value) else None


def _number_sampled_or_pair(value: Any) -> str | None:
    return "pair" if isinstance(value, list | tuple) else _number_or_sampled(value)


def _number_or_pair(value: Any) -> str | None:
    if isinstance(value, list | tuple):
        return "pair"
    return "number" if is_number(value) else None


def _two(item: Any) -> Any:
    """``tuple[item, item]``, a pair of a type built at run time."""
    pair: Any = tuple
    return pair[item, item]


def _ranged(low: float | None, high: float | None, low_open: bool) -> Any:
    return Annotated[Num, SchemaRange(low, high, low_open=low_open)]


def _one_value(low: float | None, high: float | None, low_open: bool) -> Any:
    return Annotated[
        Annotated[_ranged(low, high, low_open), Tag("number")] | Annotated[Sampled, Tag("sampled")],
        chosen_by(_number_or_sampled, f"a number or {_SAMPLED}"),
    ]


def one_value(low: float | None = None, high: float | None = None, *, low_open: bool = False):
    """The form of a number or a sampled value (the number within ``[low, high]`` in the schema).

    Bounds (``low_open``: ``low`` excluded) are the JSON Schema's; the config class checks them.
    """
    return ReadAs(_one_value(low, high, low_open))


def per_joint(low: float | None = None, high: float | None = None, *, low_open: bool = False):
    """The form of a per-joint value: a number or a sampled value for both joints, or a pair.

    Bounds (``low_open``: ``low`` excluded) are the JSON Schema's; the config class checks them.
    """
    one = _one_value(low, high, low_open)
    return ReadAs(
        Annotated[
            Annotated[_ranged(low, high, low_open), Tag("number")]
            | Annotated[Sampled, Tag("sampled")]
            | Annotated[_two(one), _pair_of(_PAIR), Tag("pair")],
            chosen_by(_number_sampled_or_pair, f"a number, {_SAMPLED} or a pair of them"),
        ]
    )


def number_or_pair(low: float | None = None, high: float | None = None, *, low_open: bool = False):
    """The form of a per-joint number: one for both joints, or a pair (joint 1, joint 2)."""
    number = _ranged(low, high, low_open)
    return ReadAs(
        Annotated[
            Annotated[number, Tag("number")]
            | Annotated[_two(number), _pair_of(_PAIR), Tag("pair")],
            chosen_by(_number_or_pair, "a number or a pair of numbers (joint 1, joint 2)"),
        ]
    )


# --------------------------------------------------------------------------- config classes


def defaults_of(target: Callable[..., Any]) -> dict[str, Any]:
    """The defaults of a config class's fields (or a function's arguments), by name."""
    if is_dataclass(target):
        return {
            f.name: f.default_factory() if callable(f.default_factory) else f.default
            for f in fields(target)
            if callable(f.default_factory) or f.default is not MISSING
        }
    parameters = inspect.signature(target).parameters.values()
    return {p.name: p.default for p in parameters if p.default is not inspect.Parameter.empty}


def _show_defaults(schema: dict[str, Any], model: type[ClassData]) -> None:
    """The JSON Schema's default of each key: the config class's own, as plain data."""
    defaults = defaults_of(model.target)
    for name, spec in model.model_fields.items():
        key = spec.alias or name
        if name in defaults and key in schema["properties"]:
            schema["properties"][key]["default"] = to_data(defaults[name])


class ClassData(StrictModel):
    """The plain data of a config class: its fields by name.

    Each key may be left out (:func:`optional`) unless the class has no default for it; an
    unknown key is refused naming the class (or :attr:`keys_of`).
    """

    model_config = ConfigDict(json_schema_extra=_show_defaults)

    target: ClassVar[Callable[..., Any]]
    """The config class (or function) the data is passed to."""

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        if "keys_of" not in cls.__dict__:
            cls.keys_of = cls.target.__name__

    def build(self) -> Any:
        """The config object: ``target`` called with the keys given (``kind`` left out)."""
        given = {name: getattr(self, name) for name in self.model_fields_set if name != "kind"}
        return type(self).target(**given)


def _build(data: ClassData) -> Any:
    return data.build()


class ArmParamsData(ClassData):
    """The arm's physical parameters (:class:`~two_link_env.params.ArmParams`)."""

    target: ClassVar = ArmParams
    m1: PositiveNum = optional()
    m2: PositiveNum = optional()
    l1: PositiveNum = optional()
    l2: PositiveNum = optional()
    g: NonNegativeNum = optional()
    friction: Annotated[float | tuple[float, float], number_or_pair(0.0)] = optional()
    coulomb: Annotated[float | tuple[float, float], number_or_pair(0.0)] = optional()
    lc1: NonNegativeNum | None = optional()
    lc2: NonNegativeNum | None = optional()
    I1: NonNegativeNum = optional()
    I2: NonNegativeNum = optional()


ParamsForm = Annotated[ArmParams, Built(ArmParamsData, _build)]
"""The arm's parameters: an ``ArmParams``, or the mapping of its fields."""

PlantValue = Annotated[float | Distribution, one_value(0.0)]
PositivePlantValue = Annotated[float | Distribution, one_value(0.0, low_open=True)]


class ParamRandomizationData(ClassData):
    """Which plant parameters are drawn at every reset, and from what.

    As :class:`~two_link_env.params.ParamRandomization`: ``null`` keeps the nominal value, a
    number fixes it, a sampled value draws it.
    """

    target: ClassVar = ParamRandomization
    m1: PositivePlantValue | None = optional()
    m2: PositivePlantValue | None = optional()
    l1: PositivePlantValue | None = optional()
    l2: PositivePlantValue | None = optional()
    friction: PlantValue | None = optional()
    coulomb: PlantValue | None = optional()
    lc1: PlantValue | None = optional()
    lc2: PlantValue | None = optional()
    I1: PlantValue | None = optional()
    I2: PlantValue | None = optional()


RandomizationForm = Annotated[ParamRandomization, Built(ParamRandomizationData, _build)] | None
"""``null`` (no randomization), a ``ParamRandomization`` or the mapping of its fields."""

Angle = Annotated[PerJointDist, per_joint(-MAX_ANGLE, MAX_ANGLE)]
"""A per-joint angle (rad)."""


class SetpointTaskData(ClassData):
    """``kind: setpoint``: move from ``q0`` to the target ``qd`` (a ``SetpointTask``)."""

    target: ClassVar = SetpointTask
    kind: Literal["setpoint"]
    q0: Angle = optional()
    qd: Angle = optional()
    dq0: Annotated[PerJointDist, per_joint(-MAX_SPEED, MAX_SPEED)] = optional()
    move_time: NonNegativeNum = optional()


class TrackingTaskData(ClassData):
    """``kind: tracking``: follow ``center + amplitude sin(2π f t + phase)`` (``TrackingTask``)."""

    target: ClassVar = TrackingTask
    kind: Literal["tracking"]
    center: Angle = optional()
    amplitude: Angle = optional()
    frequency: Annotated[PerJointDist, per_joint(0.0, MAX_REFERENCE_FREQUENCY)] = optional()
    phase: Angle = optional()
    start_offset: Angle = optional()


class RandomTaskData(ClassData):
    """``kind: random``: start and target uniform in ``[low, high]`` (``random_targets``)."""

    target: ClassVar = random_targets
    kind: Literal["random"]
    low: Annotated[Num, SchemaRange(-MAX_ANGLE, MAX_ANGLE)] = optional()
    high: Annotated[Num, SchemaRange(-MAX_ANGLE, MAX_ANGLE)] = optional()
    move_time: NonNegativeNum = optional()


TaskName = Literal["thesis", "random", "tracking"]
"""The names of :data:`~two_link_env.tasks.TASKS`."""


def _task_form(value: Any) -> str | None:
    if isinstance(value, str):
        return "name"
    return "mapping" if isinstance(value, Mapping) else None


def _task(data: str | ClassData) -> Task:
    return TASKS[data]() if isinstance(data, str) else data.build()


TaskForm = Annotated[
    Task,
    Built(
        Annotated[
            Annotated[TaskName, Tag("name")]
            | Annotated[
                SetpointTaskData | TrackingTaskData | RandomTaskData,
                Field(discriminator="kind"),
                Tag("mapping"),
            ],
            chosen_by(
                _task_form,
                "a task name ('thesis', 'random' or 'tracking'), a mapping with kind (setpoint, "
                "tracking or random) or a SetpointTask/TrackingTask",
            ),
        ],
        _task,
    ),
]
"""A task: its name, a ``SetpointTask``/``TrackingTask``, or a mapping with its ``kind``."""

Torque = Annotated[PerJointDist, per_joint()]
"""A per-joint torque (N·m)."""
Onset = Annotated[PerJointDist, per_joint(0.0)]
"""A per-joint time (s), >= 0."""


class SinusoidData(ClassData):
    """``kind: sinusoid``: ``amplitude sin(2π frequency t + phase)`` (a ``Sinusoid``)."""

    target: ClassVar = Sinusoid
    kind: Literal["sinusoid"]
    amplitude: Torque = optional()
    frequency: Annotated[PerJointDist, per_joint(0.0)] = optional()
    phase: Annotated[PerJointDist, per_joint()] = optional()


class StepData(ClassData):
    """``kind: step``: a constant torque from ``time`` on (a ``Step``)."""

    target: ClassVar = Step
    kind: Literal["step"]
    amplitude: Torque = optional()
    time: Onset = optional()


class ImpulseData(ClassData):
    """``kind: impulse``: a pulse from ``time`` for ``duration`` seconds (an ``Impulse``)."""

    target: ClassVar = Impulse
    kind: Literal["impulse"]
    amplitude: Torque = optional()
    time: Onset = optional()
    duration: PositiveNum = optional()


class BandLimitedNoiseData(ClassData):
    """``kind: noise``: zero-mean noise below ``cutoff`` Hz (a ``BandLimitedNoise``)."""

    target: ClassVar = BandLimitedNoise
    kind: Literal["noise"]
    std: Annotated[PerJointDist, per_joint(0.0)] = optional()
    cutoff: PositiveNum = optional()
    n_components: Annotated[int, Integer(), SchemaRange(1)] = optional()


OneDisturbance = Annotated[
    Disturbance,
    Built(
        Annotated[
            SinusoidData | StepData | ImpulseData | BandLimitedNoiseData,
            Field(discriminator="kind"),
        ],
        _build,
    ),
]
"""One disturbance: an object, or a mapping with its ``kind``."""


def _disturbances_form(value: Any) -> str | None:
    if value is None:
        return "none"
    if isinstance(value, list | tuple):
        return "many"
    return (
        "one" if isinstance(value, Mapping | Sinusoid | Step | Impulse | BandLimitedNoise) else None
    )


def _disturbance_tuple(value: Any) -> tuple[Disturbance, ...]:
    if value is None:
        return ()
    return tuple(value) if isinstance(value, list) else (value,)


DisturbancesForm = Annotated[
    tuple[Disturbance, ...],
    Built(
        Annotated[
            Annotated[None, Tag("none")]
            | Annotated[OneDisturbance, Tag("one")]
            | Annotated[list[OneDisturbance], Tag("many")],
            chosen_by(
                _disturbances_form,
                "null, a disturbance (a mapping with kind: sinusoid, step, impulse or noise) or "
                "a list of them",
            ),
        ],
        _disturbance_tuple,
    ),
]
"""The disturbances (summed): ``null``, one, or a list of them."""


class ActuatorData(ClassData):
    """The joint actuators: delay, motor lag, rate limit (an ``Actuator``)."""

    target: ClassVar = Actuator
    delay: Annotated[int, Integer(), SchemaRange(0, MAX_DELAY)] = optional()
    time_constant: Annotated[PerJointDist, per_joint(0.0, MAX_TIME_CONSTANT)] = optional()
    rate_limit: Annotated[PerJointDist, per_joint(0.0, MAX_RATE_LIMIT, low_open=True)] | None = (
        optional()
    )


ActuatorForm = Annotated[Actuator, Built(ActuatorData, _build), NoneIsEmpty]
"""``null`` (the ideal actuator), an ``Actuator`` or the mapping of its fields."""


class SensorData(ClassData):
    """The joint sensors: encoder, velocity estimate, delay (a ``Sensor``)."""

    target: ClassVar = Sensor
    encoder_counts: (
        Annotated[int, Integer(), SchemaRange(MIN_ENCODER_COUNTS, MAX_ENCODER_COUNTS)] | None
    ) = optional()
    velocity: Literal["measured", "difference"] = optional()
    velocity_filter: Annotated[Num, SchemaRange(0.0, MAX_FILTER)] = optional()
    delay: Annotated[int, Integer(), SchemaRange(0, MAX_SENSOR_DELAY)] = optional()


SensorForm = Annotated[Sensor, Built(SensorData, _build), NoneIsEmpty]
"""``null`` (the ideal sensor), a ``Sensor`` or the mapping of its fields."""

JointBounds = Annotated[
    tuple[
        Annotated[tuple[Num, Num], _pair_of("expected (low, high) in rad or null (no limit)")]
        | None,
        Annotated[tuple[Num, Num], _pair_of("expected (low, high) in rad or null (no limit)")]
        | None,
    ],
    _pair_of("expected ((lo1, hi1), (lo2, hi2)) in rad (null for a free joint)"),
]
"""``((lo1, hi1), (lo2, hi2))`` in rad, ``null`` in place of a free joint's pair."""


class JointLimitsData(ClassData):
    """The stops of both joints (:class:`~two_link_env.joint_limits.JointLimits`)."""

    target: ClassVar = JointLimits
    bounds: JointBounds
    margin: NonNegativeNum = optional()
    stop_time_constant: Annotated[
        Num, SchemaRange(MIN_STOP_TIME_CONSTANT, MAX_STOP_TIME_CONSTANT)
    ] = optional()
    terminate: Flag = optional()
    penalty: Annotated[Num, SchemaRange(0.0, MAX_PENALTY)] = optional()


def _joint_limits_form(value: Any) -> str | None:
    if isinstance(value, Mapping):
        return "mapping"
    return "pairs" if isinstance(value, list | tuple) else None


def _joint_limits(data: Any) -> JointLimits:
    return JointLimits(bounds=data) if isinstance(data, tuple) else data.build()


JointLimitsForm = (
    Annotated[
        JointLimits,
        Built(
            Annotated[
                Annotated[JointLimitsData, Tag("mapping")] | Annotated[JointBounds, Tag("pairs")],
                chosen_by(
                    _joint_limits_form,
                    "null, ((lo1, hi1), (lo2, hi2)) in rad or a mapping with bounds",
                ),
            ],
            _joint_limits,
        ),
    ]
    | None
)
"""``null`` (no stops), a ``JointLimits``, the mapping of its fields, or the bounds alone."""

# --------------------------------------------------------------------------- reading and writing

_KIND_MODELS: Final = (
    SetpointTaskData,
    TrackingTaskData,
    SinusoidData,
    StepData,
    ImpulseData,
    BandLimitedNoiseData,
)
_KIND_OF: Final[dict[Any, str]] = {
    model.target: get_args(model.model_fields["kind"].annotation)[0] for model in _KIND_MODELS
}
"""The ``kind`` a task or disturbance object is written with."""

_FORMS: Final[dict[Any, TypeAdapter[Any]]] = {
    ArmParams: TypeAdapter(ParamsForm),
    ParamRandomization: TypeAdapter(RandomizationForm),
    Task: TypeAdapter(TaskForm),
    Disturbance: TypeAdapter(OneDisturbance),
    Distribution: TypeAdapter(Sampled),
    Actuator: TypeAdapter(ActuatorForm),
    Sensor: TypeAdapter(SensorForm),
    JointLimits: TypeAdapter(JointLimitsForm),
}


def plain(value: Any) -> Any:
    """``value`` with plain containers: mappings as dicts, list-likes as lists, all the way down.

    List-likes are those of :func:`~two_link_env.params.as_items` (tuples, OmegaConf's
    ``ListConfig``, one-dimensional NumPy arrays); an OmegaConf ``DictConfig`` is read through
    ``OmegaConf.to_object``. Config objects, numbers and strings are left as they are.
    """
    if isinstance(value, Mapping):
        if type(value).__module__.startswith("omegaconf."):
            from omegaconf import OmegaConf  # only reached with an OmegaConf value

            value = OmegaConf.to_object(value)
            if not isinstance(value, Mapping):  # a structured config: its object
                return value
        return {key: plain(item) for key, item in value.items()}
    items = as_items(value)
    return value if items is None else [plain(item) for item in items]


def from_data(kind: Any, data: Any, where: str = "") -> Any:
    """The config value of ``kind`` read from its plain data (the inverse of :func:`to_data`).

    Args:
        kind: What ``data`` describes: ``ArmParams``, ``ParamRandomization``, ``Task`` (a set
            point or tracking task), ``Disturbance`` (one), ``Distribution``, ``Actuator``,
            ``Sensor`` or ``JointLimits``. An object of that kind is returned as it is.
        data: Plain data, or the object.
        where: The path of ``data``, written before each key's path in the message.

    Raises:
        EnvDataTypeError: For an input of the wrong type (a ``TypeError``).
        EnvDataError: For an unknown key or kind, or an invalid value (a ``ValueError``).
    """
    return validate(
        _FORMS[kind],
        plain(data),
        None,
        prefix=where or None,
        error=EnvDataError,
        type_error=EnvDataTypeError,
    )


__all__ = [
    "ActuatorData",
    "ActuatorForm",
    "ArmParamsData",
    "BandLimitedNoiseData",
    "ClassData",
    "DisturbanceData",
    "DisturbancesForm",
    "EnvDataError",
    "EnvDataTypeError",
    "ImpulseData",
    "JointLimitsData",
    "JointLimitsForm",
    "Num",
    "OneDisturbance",
    "ParamRandomizationData",
    "ParamsForm",
    "RandomTaskData",
    "RandomizationForm",
    "Sampled",
    "SampledData",
    "SensorData",
    "SensorForm",
    "SetpointTaskData",
    "SinusoidData",
    "StepData",
    "TaskForm",
    "TaskName",
    "TrackingTaskData",
    "defaults_of",
    "from_data",
    "number_or_pair",
    "one_value",
    "optional",
    "per_joint",
    "plain",
    "to_data",
]
