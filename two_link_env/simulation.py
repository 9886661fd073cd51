"""Configuration, episode sampling and the packed batch of arms shared by every env.

The single env is a batch of one; the vector env is a batch of ``N`` with one generator per arm.
Both sample episodes with :func:`sample_episode` and step with the same compiled kernel, so arm
``i`` of a vector env seeded ``s`` follows the single env seeded ``s + i`` exactly.
"""

from __future__ import annotations

import functools
import math
import numbers
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, ClassVar, Final, TypedDict, cast

import numpy as np
from numpy.typing import NDArray
from pydantic import PlainValidator, WithJsonSchema

from two_link_env import _jit, dynamics, kernel
from two_link_env.actuators import Actuator
from two_link_env.config_data import (
    ActuatorForm,
    ClassData,
    DisturbanceData,
    DisturbancesForm,
    EnvDataError,
    EnvDataTypeError,
    JointLimitsForm,
    Num,
    ParamsForm,
    RandomizationForm,
    SensorForm,
    TaskForm,
    from_data,
    number_or_pair,
    optional,
    plain,
    to_data,
)
from two_link_env.cpu_load import FreeCpus
from two_link_env.disturbances import Disturbance, sample_terms
from two_link_env.integrator import AUTO_MIN_SUBSTEPS
from two_link_env.joint_limits import JointLimits
from two_link_env.observation import OBS_DIM
from two_link_env.params import (
    ArmParams,
    Distribution,
    ParamRandomization,
    UniformAbsolute,
    UniformScale,
    Validated,
    _positive,
    check_range,
    pair,
)
from two_link_env.schema import NoneIsEmpty, SchemaRange, did_you_mean, fail, validate
from two_link_env.schema.errors import WRONG_TYPE
from two_link_env.sensors import Sensor
from two_link_env.tasks import (
    MAX_ANGLE,
    MAX_SPEED,
    SetpointTask,
    Task,
    TrackingTask,
    check_angle,
)

NOISE_BLOCK: Final = 128
"""Measurement noise is drawn in blocks of this many control steps per arm."""

RESET_OPTION_KEYS: Final = ("q0", "dq0", "qd", "params")


class EnvKwargs(TypedDict, total=False):
    """The configuration keywords of both envs (:data:`ENV_KEYS`), with the values they accept.

    Every one is optional (its default is :class:`EnvConfig`'s); ``gym.make(id, **kwargs)`` and
    ``gym.make_vec`` pass them through, and both envs build their :class:`EnvConfig` from them.
    """

    dt: float
    substeps: int | str
    params: ArmParams | Mapping[str, Any] | None
    max_torque: float | Sequence[float]
    task: str | Task | Mapping[str, Any]
    randomization: ParamRandomization | Mapping[str, Any] | None
    disturbance: DisturbanceData | Sequence[DisturbanceData] | None
    observation_noise: float | Sequence[float]
    reward_tracking_weight: float
    reward_velocity_weight: float
    reward_control_weight: float
    divergence_penalty: float
    max_speed: float
    actuator: Actuator | Mapping[str, Any] | None
    sensor: Sensor | Mapping[str, Any] | None
    joint_limits: JointLimits | Sequence[Any] | Mapping[str, Any] | None


PARALLEL_BLOCKS: Final = 64
"""With more than one thread the arms are split into this many blocks, taken by idle threads."""
PARALLEL_MIN_ARMS: Final = 1024
"""Smaller batches always run the serial kernel (starting threads would cost more)."""

DT_RANGE: Final = (1e-6, 1.0)
"""Allowed control period ``dt`` (s): from a microsecond (``k * dt`` and the render rate stay
representable) to a second (slower than any control loop of an arm)."""
MAX_SUBSTEPS: Final = 1000
"""Most RK4 steps per control period (``dt / substeps`` is then at least 1 ns)."""
AUTO: Final = "auto"
"""``substeps="auto"``: the number of substeps is chosen per arm and period from the embedded
error estimate (:func:`~two_link_env.integrator.adaptive_period_elements`)."""
WARN_ANGLE_ERROR: Final = 1e-4
"""A fixed-substep run warns once (:class:`IntegrationWarning`) when a substep's embedded angle
error estimate passes this (rad). The built-in controllers and agents stay below 3e-5 rad on the
built-in scenarios; the chaotic swing of a heavy arm passes it, and so do random actions at the
full torque limit, which spin the arm at up to 100 rad/s."""


class IntegrationWarning(UserWarning):
    """The fixed RK4 step is too coarse for the motion: the error estimate passed its bound."""


MAX_REWARD_WEIGHT: Final = 1e6
"""Largest reward weight and divergence penalty: with the speed and reference bounds every reward
term stays finite in float64 (larger weights only rescale the reward)."""
NOISE_RANGE: Final = (MAX_ANGLE, MAX_SPEED)
"""Largest measurement-noise standard deviation on ``(q, dq)`` (rad, rad/s)."""


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """Validate a reset seed: ``None`` or an int ``>= 0`` (Python or NumPy; not a bool).

    The one seed check of the single and the vector env (whose lists check every entry).

    Raises:
        TypeError: If ``seed`` is neither ``None`` nor an integer (``"7"``, ``1.5``, ``True``).
        ValueError: If it is negative.
    """
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name} must be None or an int >= 0, got {type(seed).__name__} {seed!r}")
    if seed < 0:
        raise ValueError(f"{name} must be None or an int >= 0, got {seed}")
    return int(seed)


@dataclass(frozen=True, slots=True)
class EnvConfig:
    """Every setting of a TwoLinkArm env, validated (documented on ``TwoLinkArmEnv``).

    Each field takes a config object or its plain data (:mod:`two_link_env.config_data`):
    ``task={"kind": "setpoint", "qd": [1.0, -1.0]}``,
    ``randomization={"m1": {"uniform_scale": [0.5, 2.0]}}``, a disturbance mapping or a list of
    them, ``params={"m2": 5.0}``, pairs as any sequence. :meth:`to_dict` writes the plain data
    with the env's keyword names, :meth:`from_dict` reads it back.
    """

    dt: float = 0.01
    substeps: int | str = 2
    params: ArmParams = field(default_factory=ArmParams)
    max_torque: tuple[float, float] = (200.0, 200.0)
    task: Validated[Task] = field(default_factory=SetpointTask)
    randomization: ParamRandomization | None = None
    disturbances: Validated[tuple[Disturbance, ...]] = ()
    observation_noise: tuple[float, float] = (0.0, 0.0)
    reward_tracking_weight: float = 1.0
    reward_velocity_weight: float = 0.01
    reward_control_weight: float = 0.01
    divergence_penalty: float = 100.0
    max_speed: float = 100.0
    actuator: Actuator = field(default_factory=Actuator)
    sensor: Sensor = field(default_factory=Sensor)
    joint_limits: JointLimits | None = None

    def __post_init__(self) -> None:
        section = _read_section({key: getattr(self, attr) for key, attr in ENV_KEYS.items()})
        for attr in ENV_KEYS.values():
            object.__setattr__(self, attr, getattr(section, attr))
        object.__setattr__(self, "dt", check_range("dt", self.dt, *DT_RANGE, "s"))
        if self.substeps != AUTO and not 1 <= cast(int, self.substeps) <= MAX_SUBSTEPS:
            raise ValueError(
                f"substeps must be an int in [1, {MAX_SUBSTEPS}] or 'auto', got {self.substeps}"
            )
        object.__setattr__(self, "max_torque", pair("max_torque", self.max_torque, _positive))
        if isinstance(getattr(self.randomization, "friction", None), UniformScale) and (
            0.0 in self.params.friction
        ):
            raise ValueError(
                "randomization.friction is a UniformScale of a zero nominal friction, which is "
                "always 0; use UniformAbsolute(low, high) (N·m·s/rad)"
            )
        _check_scaled_ranges(self.randomization, self.params)
        noise = pair("observation_noise", self.observation_noise)
        for j, (std, unit) in enumerate(zip(noise, ("rad", "rad/s"), strict=True)):
            check_range(f"observation_noise[{j}]", std, 0.0, NOISE_RANGE[j], unit)
        object.__setattr__(self, "observation_noise", noise)
        for name in (
            "reward_tracking_weight",
            "reward_velocity_weight",
            "reward_control_weight",
            "divergence_penalty",
        ):
            value = check_range(name, getattr(self, name), 0.0, MAX_REWARD_WEIGHT)
            object.__setattr__(self, name, value)
        max_speed = _positive("max_speed", self.max_speed)
        if max_speed > MAX_SPEED:
            raise ValueError(f"max_speed must be > 0 and <= {MAX_SPEED:g} rad/s, got {max_speed:g}")
        object.__setattr__(self, "max_speed", max_speed)
        if self.sensor.velocity == "difference" and self.observation_noise[1] != 0.0:
            raise ValueError(
                "observation_noise[1] is the noise of a measured velocity; with "
                "sensor.velocity='difference' the velocity comes from the measured angle (set "
                f"observation_noise[1] to 0), got {self.observation_noise[1]:g} rad/s"
            )
        if self.joint_limits is not None:
            _check_starts_within(self.task, self.joint_limits)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (YAML/JSON) keyed by the env's keywords: ``gym.make(id, **config.to_dict())``.

        Every key of :data:`ENV_KEYS` is written; :meth:`from_dict` reads it back exactly.
        """
        return {key: to_data(getattr(self, attr)) for key, attr in ENV_KEYS.items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EnvConfig:
        """Build from a mapping of env keywords (:data:`ENV_KEYS`; missing ones take defaults).

        Values are config objects or their plain data, as for the constructor.

        Raises:
            TypeError: If ``data`` is not a mapping, or a value has the wrong type
                (:class:`~two_link_env.config_data.EnvDataTypeError`).
            ValueError: For an unknown key (the allowed ones are listed, with the closest) or an
                invalid value; the message starts with the path of the value.
        """
        if not isinstance(data, Mapping):
            raise TypeError(f"env settings must be a mapping, got {type(data).__name__}")
        return _read_section(data).build()

    @classmethod
    def from_kwargs(cls, owner: str, kwargs: Mapping[str, Any]) -> EnvConfig:
        """The configuration an env constructor's keywords (:class:`EnvKwargs`) describe.

        Raises:
            TypeError: For a keyword that is not one of :data:`ENV_KEYS`, in Python's own words
                (``got an unexpected keyword argument 'x'``, which clients such as torchrl
                read), with the allowed ones; or a value of the wrong type.
            ValueError: For an invalid value (named).
        """
        for key in kwargs:
            if key not in ENV_KEYS:
                hint = did_you_mean(key, list(ENV_KEYS))
                raise TypeError(
                    f"{owner}() got an unexpected keyword argument {key!r}{hint}; allowed: "
                    f"{[*ENV_KEYS, 'render_mode']}"
                )
        return cls.from_dict(kwargs)

    @property
    def has_coulomb(self) -> bool:
        """Whether an arm can have Coulomb friction (nominal or drawn)."""
        r = self.randomization
        return self.params.coulomb != (0.0, 0.0) or (r is not None and r.coulomb is not None)

    @property
    def full_plant(self) -> bool:
        """Whether arms take the kernel's full path (anything beyond the smooth, ideal arm)."""
        return (
            self.substeps == AUTO
            or self.has_coulomb
            or not self.actuator.is_ideal
            or not self.sensor.is_ideal
            or self.joint_limits is not None
        )

    @property
    def n_terms(self) -> int:
        """Number of disturbance-term rows per arm (fixed by the configuration)."""
        return int(sample_terms(self.disturbances, np.random.default_rng(0)).shape[0])

    @property
    def has_noise(self) -> bool:
        """Whether measurement noise is enabled."""
        return self.observation_noise != (0.0, 0.0)

    def constants(self) -> NDArray[np.float64]:
        """The kernel's ``constants`` (:data:`~two_link_env.kernel.CONSTANTS`)."""
        limits = self.joint_limits
        lo1, hi1, lo2, hi2 = (
            (-np.inf, np.inf, -np.inf, np.inf) if limits is None else limits.limits()
        )
        values = {
            "tracking_weight": self.reward_tracking_weight,
            "velocity_weight": self.reward_velocity_weight,
            "control_weight": self.reward_control_weight,
            "divergence_penalty": self.divergence_penalty,
            "limit_penalty": 0.0 if limits is None else limits.penalty,
            "full": float(self.full_plant),
            "coulomb": float(self.has_coulomb),
            "ideal_sensor": float(self.sensor.is_ideal),
            "auto_substeps": float(self.substeps == AUTO),
            "delay": float(self.actuator.delay),
            "sensor_delay": float(self.sensor.delay),
            "resolution": self.sensor.resolution,
            "difference_velocity": float(self.sensor.velocity == "difference"),
            "filter_gain": self.sensor.filter_gain(self.dt),
            "lo1": lo1,
            "hi1": hi1,
            "lo2": lo2,
            "hi2": hi2,
            "stop_omega": 0.0 if limits is None else 1.0 / limits.stop_time_constant,
            "terminate_on_limit": float(limits is not None and limits.terminate),
            "warn_angle_error": np.inf if self.substeps == AUTO else WARN_ANGLE_ERROR,
        }
        return np.array([values[name] for name in kernel.CONSTANTS])

    @property
    def fixed_substeps(self) -> int:
        """The kernel's ``substeps`` argument (for ``"auto"``: the count an episode starts with)."""
        return AUTO_MIN_SUBSTEPS if self.substeps == AUTO else int(self.substeps)


def _substeps(value: Any) -> int | str:
    if value == AUTO:
        return AUTO
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    raise fail(f"expected an int in [1, {MAX_SUBSTEPS}] or {AUTO!r}, got {value!r}", WRONG_TYPE)


Substeps = Annotated[
    int | str,
    PlainValidator(_substeps),
    WithJsonSchema(
        {"anyOf": [{"type": "integer", "minimum": 1, "maximum": MAX_SUBSTEPS}, {"const": AUTO}]}
    ),
]
"""RK4 steps per control period, or ``"auto"``."""

RewardWeight = Annotated[Num, SchemaRange(0.0, MAX_REWARD_WEIGHT)]


class EnvSection(ClassData):
    """The env's keywords as plain data (every key optional; its default is :class:`EnvConfig`'s).

    The keywords of ``gym.make("TwoLinkArm-v0", **kwargs)``, the ``env`` section of a scenario
    file and an experiment config's ``env_kwargs``: each takes a config object or its plain data
    (:mod:`two_link_env.config_data`). :class:`EnvConfig` checks the ranges and the relations
    between the settings when it is built.
    """

    target: ClassVar = EnvConfig
    keys_of: ClassVar[str] = "env"
    dt: Annotated[Num, SchemaRange(*DT_RANGE)] = optional()
    substeps: Substeps = optional()
    params: Annotated[ParamsForm, NoneIsEmpty] = optional()
    max_torque: Annotated[float | tuple[float, float], number_or_pair(0.0, low_open=True)] = (
        optional()
    )
    task: TaskForm = optional()
    randomization: RandomizationForm = optional()
    disturbances: DisturbancesForm = optional(alias="disturbance")
    observation_noise: Annotated[
        float | tuple[float, float], number_or_pair(0.0, min(NOISE_RANGE))
    ] = optional()
    reward_tracking_weight: RewardWeight = optional()
    reward_velocity_weight: RewardWeight = optional()
    reward_control_weight: RewardWeight = optional()
    divergence_penalty: RewardWeight = optional()
    max_speed: Annotated[Num, SchemaRange(0.0, MAX_SPEED, low_open=True)] = optional()
    actuator: ActuatorForm = optional()
    sensor: SensorForm = optional()
    joint_limits: JointLimitsForm = optional()


ENV_KEYS: Final = {field.alias or name: name for name, field in EnvSection.model_fields.items()}
"""The env's configuration keywords (the keys of :meth:`EnvConfig.to_dict`) -> field names."""


def _read_section(data: Mapping[str, Any]) -> EnvSection:
    """``data`` (env keywords, objects or plain data) read as an :class:`EnvSection`."""
    return validate(EnvSection, plain(data), None, error=EnvDataError, type_error=EnvDataTypeError)


def _bounds(value: float | Distribution) -> tuple[float, float]:
    if isinstance(value, (UniformAbsolute, UniformScale)):
        return value.low, value.high
    return value, value


def _joint(value: Any, j: int) -> float | Distribution:
    """Joint ``j``'s entry of a task field (a pair once the task is validated)."""
    return cast(tuple, value)[j]


def _check_starts_within(task: Task, limits: JointLimits) -> None:
    """Refuse a task whose start angles can leave the joint limits.

    A set point starts in ``q0``'s range; a tracking task within ``amplitude`` of its centre
    plus the start offset.

    Raises:
        ValueError: Naming the task's field, the joint, the range and the limits.
    """
    for j, bound in enumerate(limits.bounds):
        if bound is None:
            continue
        if isinstance(task, SetpointTask):
            name = f"task.q0[{j}]"
            low, high = _bounds(_joint(task.q0, j))
        else:
            name = f"task (center, amplitude, start_offset)[{j}]"
            c_lo, c_hi = _bounds(_joint(task.center, j))
            amp = max(abs(a) for a in _bounds(_joint(task.amplitude, j)))
            o_lo, o_hi = _bounds(_joint(task.start_offset, j))
            low, high = c_lo - amp + o_lo, c_hi + amp + o_hi
        if low < bound[0] or high > bound[1]:
            raise ValueError(
                f"{name} starts within [{low:g}, {high:g}] rad, which leaves joint_limits[{j}] = "
                f"({bound[0]:g}, {bound[1]:g}) rad; every start must lie inside the limits"
            )


def _check_scaled_ranges(randomization: ParamRandomization | None, params: ArmParams) -> None:
    """Refuse a :class:`UniformScale` whose draws times the nominal value leave the floats.

    ``m1 = UniformScale(0.5, 1e300)`` of a 10 kg nominal would draw ``inf`` (or, at the other
    end, 0) at some reset; the product must be a positive (friction: non-negative) finite number
    at both bounds.
    """
    if randomization is None:
        return
    for name in ("m1", "m2", "l1", "l2", "friction"):
        spec = getattr(randomization, name)
        if not isinstance(spec, UniformScale):
            continue
        nominals = params.friction if name == "friction" else (getattr(params, name),)
        for nominal in nominals:
            low, high = spec.low * nominal, spec.high * nominal
            if not np.isfinite(high) or (name != "friction" and low <= 0.0):
                raise ValueError(
                    f"randomization.{name} = UniformScale({spec.low:g}, {spec.high:g}) of the "
                    f"nominal {nominal:g} draws values in [{low:g}, {high:g}]; both bounds must be "
                    "finite and (masses, lengths) > 0"
                )


@dataclass(frozen=True, slots=True)
class Episode:
    """Everything drawn at a reset: the plant, the start state, the reference and disturbances."""

    params: ArmParams
    x0: NDArray[np.float64]
    ref: NDArray[np.float64]
    terms: NDArray[np.float64]
    noise_seed: int | None
    actuator: tuple[float, float, float, float] = (0.0, 0.0, np.inf, np.inf)
    """The episode's motor time constants and rate limits ``(T1, T2, R1, R2)``."""


def _option_pair(options: dict, key: str) -> tuple[float, float]:
    value = np.asarray(options[key], dtype=object)
    if value.shape != (2,):
        raise ValueError(
            f"reset option {key!r} must be a pair (joint 1, joint 2), got {options[key]!r}"
        )
    return pair(f"options[{key!r}]", tuple(value), _check_speed if key == "dq0" else check_angle)


def _check_speed(name: str, value: Any) -> float:
    return check_range(name, value, -MAX_SPEED, MAX_SPEED, "rad/s")


def parse_options(
    options: dict[str, Any] | None, config: EnvConfig | None = None
) -> dict[str, Any]:
    """Validate ``reset`` options; return them with pairs and params converted.

    Angles (``q0``, ``qd``) must lie within ``±MAX_ANGLE`` (1e6 rad), the start velocity
    ``dq0`` within ``±MAX_SPEED`` (1e6 rad/s); with ``config``'s joint limits, ``q0`` inside
    them. A ``params`` with Coulomb friction needs a ``config`` that has it (its arms take the
    kernel's full path, which simulates it; the frictionless fast path does not).

    Raises:
        TypeError: If ``options`` is not a dict, a value is not a real number or ``params`` has
            the wrong type.
        ValueError: For unknown keys, wrong shapes, non-finite or out-of-range values.
    """
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(set(options) - set(RESET_OPTION_KEYS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(RESET_OPTION_KEYS)}")
    parsed: dict[str, Any] = {}
    for key in ("q0", "dq0", "qd"):
        if key in options:
            parsed[key] = _option_pair(options, key)
    if "params" in options:
        parsed["params"] = from_data(ArmParams, options["params"], "options['params']")
        if config is not None and parsed["params"].coulomb != (0.0, 0.0) and not config.has_coulomb:
            raise ValueError(
                "options['params'] has Coulomb friction "
                f"{list(parsed['params'].coulomb)} N·m, which an env configured without it "
                "does not simulate; configure the env with Coulomb friction (params or "
                "randomization 'coulomb')"
            )
    if config is not None and config.joint_limits is not None and "q0" in parsed:
        config.joint_limits.check_inside("options['q0']", parsed["q0"])
    return parsed


def sample_episode(
    config: EnvConfig, rng: np.random.Generator, options: dict[str, Any] | None = None
) -> Episode:
    """Draw one episode from ``config`` with ``rng``; ``options`` override parts of it exactly.

    Draw order: plant parameters (unless ``options["params"]``), task, disturbances, noise seed,
    actuator. ``options["qd"]`` sets the target (a set-point task) or the centre (a tracking
    task); ``options["q0"]`` sets the start angles (and the start of a minimum-jerk reference).
    """
    opts = parse_options(options, config)
    if "params" in opts:
        plant = opts["params"]
    elif config.randomization is not None:
        plant = config.randomization.sample(rng, config.params)
    else:
        plant = config.params
    x0, ref = config.task.sample(rng)
    if "qd" in opts and isinstance(config.task, TrackingTask):
        x0[:2] += np.asarray(opts["qd"]) - ref[:, 1]  # start at the moved reference
    if "q0" in opts:
        x0[:2] = opts["q0"]
        if isinstance(config.task, SetpointTask):
            ref[:, 0] = opts["q0"]
    if "dq0" in opts:
        x0[2:] = opts["dq0"]
    if "qd" in opts:
        ref[:, 1] = opts["qd"]
        if isinstance(config.task, TrackingTask):
            ref[:, 0] = opts["qd"]
    terms = sample_terms(config.disturbances, rng)
    noise_seed = int(rng.integers(2**63)) if config.has_noise else None
    return Episode(plant, x0, ref, terms, noise_seed, config.actuator.sample(rng))


def plant_row(episode: Episode, config: EnvConfig) -> tuple[float, ...]:
    """An arm's row of the kernel's ``plant`` array at the start of ``episode``.

    The parameters (:data:`~two_link_env.kernel.PLANT_COLUMNS`; the motor lag's factor per half
    substep ``e^(-h/2T)``), then the plant's state at rest: zero joint torque, no sensor
    history, and the substeps an adaptive run starts with.
    """
    p = episode.params
    state = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(config.fixed_substeps))
    half_substep = 0.5 * config.dt / config.fixed_substeps
    lag_factors = tuple(math.exp(-half_substep / lag) if lag > 0.0 else 0.0
                        for lag in episode.actuator[:2])  # fmt: skip
    return (
        *dynamics.base_parameters(p), *p.friction, *config.max_torque, *p.coulomb,
        *episode.actuator, *lag_factors, *state,
    )  # fmt: skip


def episode_is_fixed(config: EnvConfig) -> bool:
    """Whether :func:`sample_episode` draws nothing from its generator for ``config``.

    Then every episode without reset options is the same, and a reset can copy it instead of
    sampling (the generator's stream is untouched either way, so seeding semantics are kept).
    """
    if config.has_noise:
        return False
    rng = np.random.Generator(np.random.PCG64(0))
    before = rng.bit_generator.state
    sample_episode(config, rng)
    return rng.bit_generator.state == before


class ArmBatch:
    """Packed state of ``n`` arms and the calls into the compiled kernel.

    Attributes are NumPy arrays with one row per arm (see :mod:`two_link_env.kernel` for the
    layout); :attr:`obs` and :attr:`out` are overwritten by every call, or replaced by fresh
    arrays with :meth:`fresh_outputs` (so that results handed out earlier stay valid).

    Args:
        config: The env configuration shared by all arms.
        n: Number of arms, >= 1.
        num_threads: Most threads of the compiled step (Numba ``prange``) for batches of at
            least :data:`PARALLEL_MIN_ARMS` arms; ``"auto"``: Numba's thread count. 1 (the
            default) runs the serial kernel. With more, each step runs on one thread per CPU
            that other processes leave free (:class:`~two_link_env.cpu_load.FreeCpus`, measured
            every 0.2 s; one thread until the first measurement), at most this many. Results
            are bit-identical for any choice.
        free_cpus: The measurement whose :meth:`~two_link_env.cpu_load.FreeCpus.threads` sizes
            each step (default: one of its own); batches may share one.
    """

    def __init__(
        self,
        config: EnvConfig,
        n: int,
        num_threads: int | str = 1,
        free_cpus: FreeCpus | None = None,
    ) -> None:
        self.config = config
        self.n = n
        self.num_threads = num_threads
        if _numba_threads_available():
            limit = _jit._numba.config.NUMBA_NUM_THREADS
            self._threads = limit if num_threads == "auto" else min(int(num_threads), limit)
        else:
            self._threads = 1
        self._free_cpus = (
            (free_cpus or FreeCpus()) if self._threads > 1 and n >= PARALLEL_MIN_ARMS else None
        )
        self._threads_now = 1
        n_terms = config.n_terms
        self.x = np.zeros((n, 4))
        self.k = np.zeros(n, dtype=np.int64)
        self.plant = np.zeros((n, len(kernel.PLANT_COLUMNS)))
        slots = max(config.actuator.delay, config.sensor.delay + 1, 1)
        self.history = np.zeros((n, slots if config.full_plant else 1, 6))
        self.terms = np.zeros((n, n_terms, 6))
        self.ref = np.zeros((n, 2, 6))
        self.noise = np.zeros((n, 4))
        self.diverged = np.zeros(n, dtype=bool)
        self.action = np.zeros((n, 2))
        self._obs = np.zeros((n, OBS_DIM), dtype=np.float32)
        self._out = np.zeros((n, len(kernel.OUT_COLUMNS)))
        self._constants = config.constants()
        self._all = np.ones(n, dtype=bool)
        self._all8 = self._all.view(np.uint8)
        self._pack()
        self.params: list[ArmParams] = [config.params] * n
        self._noise_std = np.array(
            [config.observation_noise[0]] * 2 + [config.observation_noise[1]] * 2
        )
        self._noise_rngs: list[np.random.Generator | None] = [None] * n
        self._noise_blocks = np.zeros((n, NOISE_BLOCK, 4)) if config.has_noise else None
        self._template: Episode | None = (
            sample_episode(config, np.random.default_rng(0)) if episode_is_fixed(config) else None
        )
        self._template_plant = (
            None if self._template is None else np.array(plant_row(self._template, config))
        )

    @property
    def fixed_episode(self) -> Episode | None:
        """The one episode of a configuration without randomness (see :func:`episode_is_fixed`)."""
        return self._template

    def _pack(self) -> None:
        """The kernel's arguments, packed once (the arrays are updated in place).

        Boolean arrays go in as ``uint8`` views: Numba's dispatcher types those faster. The
        serial step of every arm is bound with them (a call without building the argument tuple).
        """
        c = self.config
        self._args = (
            self.x, self.k, self.action, self.plant, self.history, self.terms, self.ref,
            self.noise, c.dt, c.fixed_substeps, self._constants, c.max_speed, self._obs,
            self._out, self.diverged.view(np.uint8),
        )  # fmt: skip
        self._step_all = functools.partial(kernel.step_arms_compiled, *self._args, self._all8)

    @property
    def obs(self) -> NDArray[np.float32]:
        """Observations of all arms, ``(n, OBS_DIM)`` float32."""
        return self._obs

    @obs.setter
    def obs(self, value: NDArray[np.float32]) -> None:
        self._obs = value
        self._pack()

    @property
    def out(self) -> NDArray[np.float64]:
        """Reward terms, torques and reference of all arms, ``(n, len(OUT_COLUMNS))``."""
        return self._out

    @out.setter
    def out(self, value: NDArray[np.float64]) -> None:
        self._out = value
        self._pack()

    def fresh_outputs(self) -> None:
        """Point :attr:`obs` and :attr:`out` at new arrays (their contents are undefined)."""
        self._obs = np.empty_like(self._obs)
        self._out = np.empty_like(self._out)
        self._pack()

    def load(self, i: int, episode: Episode) -> None:
        """Start arm ``i`` on ``episode`` (clock to 0) and compute its first observation."""
        self.load_rows(np.array([i], dtype=np.int64), [episode])

    def load_rows(self, rows: NDArray[np.int64], episodes: list[Episode] | None) -> None:
        """Start arms ``rows`` on ``episodes`` (one each; ``None``: the fixed episode).

        Writes all packed arrays of those arms at once and computes their first observations
        with one kernel call.
        """
        rows = np.asarray(rows, dtype=np.int64)
        if rows.size == 0:
            return
        if episodes is None:
            ep, plant = self._template, self._template_plant
            if ep is None or plant is None:
                raise ValueError("this configuration has random episodes; pass them explicitly")
            p = ep.params
            for i in rows.tolist():
                self.params[i] = p
            self.plant[rows] = plant
            self.x[rows] = ep.x0
            self.ref[rows] = ep.ref
            self.terms[rows] = ep.terms
        else:
            if len(episodes) != rows.size:
                raise ValueError(f"need one episode per row, got {len(episodes)} for {rows.size}")
            for i, ep in zip(rows.tolist(), episodes, strict=True):
                self.params[i] = ep.params
            self.plant[rows] = [plant_row(e, self.config) for e in episodes]
            self.x[rows] = [e.x0 for e in episodes]
            self.ref[rows] = [e.ref for e in episodes]
            if self.terms.shape[1]:
                self.terms[rows] = [e.terms for e in episodes]
            if self._noise_blocks is not None:
                for i, ep in zip(rows.tolist(), episodes, strict=True):
                    self._noise_rngs[i] = np.random.default_rng(ep.noise_seed)
                    self._refill_noise(i)
                self.noise[rows] = self._noise_blocks[rows, 0]
        self.k[rows] = 0
        self.diverged[rows] = False
        self.history[rows] = 0.0
        self.out[rows] = 0.0
        kernel.observe_arms_compiled(
            self.x, self.k, self.ref, self.noise, self.config.dt, self.plant, self.history,
            self._constants, rows, self.obs, self.out,
        )  # fmt: skip

    def _refill_noise(self, i: int) -> None:
        rng, blocks = self._noise_rngs[i], self._noise_blocks
        if rng is None or blocks is None:
            raise RuntimeError(f"arm {i} has no observation noise before its first reset")
        blocks[i] = rng.standard_normal((NOISE_BLOCK, 4)) * self._noise_std

    def step(self, active: NDArray[np.bool_] | None = None) -> None:
        """Step the arms (all, or those with ``active[i]``) with :attr:`action`.

        Actions are normalized; any finite values are accepted (clipped inside). Inactive arms
        keep their state, clock, observation and outputs.

        Raises:
            ValueError: If an action of a stepped arm is NaN or infinite (no arm is stepped).
        """
        if self._noise_blocks is not None:
            if active is None:
                active = self._all
            if not np.isfinite(self.action[active]).all():
                raise ValueError(
                    f"action must be finite (no NaN or inf); got {self.action.tolist()}"
                )
            idx = (self.k + 1) % NOISE_BLOCK
            for i in np.flatnonzero((idx == 0) & active):
                self._refill_noise(int(i))
            self.noise[active] = self._noise_blocks[active, idx[active]]
        if self._free_cpus is not None:
            self._threads_now = self._free_cpus.threads(self._threads)
        if self._threads_now != 1:
            code = self._step_parallel(self._all8 if active is None else active.view(np.uint8))
        elif active is None:
            code = self._step_all()
        else:
            code = kernel.step_arms_compiled(*self._args, active.view(np.uint8))
        if code == 0:
            return
        if code == kernel.ERR_NONFINITE_ACTION:
            raise ValueError(f"action must be finite (no NaN or inf); got {self.action.tolist()}")
        if code == kernel.STEP_INACCURATE:
            self._warn_inaccurate()

    def _warn_inaccurate(self) -> None:
        """Warn once per batch that the fixed step is too coarse (then stop looking)."""
        worst = float(self.out[:, kernel.OUT.error_angle].max())
        self._constants[kernel.CONST.warn_angle_error] = np.inf
        warnings.warn(
            f"the RK4 step dt/substeps = {self.config.dt / self.config.fixed_substeps:g} s is too "
            f"coarse for this motion: a substep's error estimate reached {worst:.2g} rad "
            f"(bound {WARN_ANGLE_ERROR:g} rad); raise substeps or use substeps='auto'",
            IntegrationWarning,
            stacklevel=4,
        )

    def _step_parallel(self, active: NDArray[np.uint8]) -> int:
        nb = _jit._numba
        previous = nb.get_num_threads()
        nb.set_num_threads(self._threads_now)
        chunk = nb.set_parallel_chunksize(1)  # blocks are handed out dynamically
        try:
            return kernel.step_arms_parallel_compiled(*self._args, active, PARALLEL_BLOCKS)
        finally:
            nb.set_parallel_chunksize(chunk)
            nb.set_num_threads(previous)

    def terminated(self) -> NDArray[np.bool_]:
        """Which arms' episodes ended in the last step: divergence, or a stop with ``terminate``."""
        if self._constants[kernel.CONST.terminate_on_limit] == 0.0:
            return self.diverged.copy()
        return self.diverged | (self.out[:, kernel.OUT_CONTACT] != 0.0).any(axis=1)

    @property
    def threads_in_use(self) -> int:
        """Threads the last step ran on (1: the serial kernel)."""
        return self._threads_now

    @property
    def time(self) -> NDArray[np.float64]:
        """Simulated time of each arm (s)."""
        # NumPy's stubs type int64 * float as floating[Any]; it is float64.
        return cast(NDArray[np.float64], self.k * self.config.dt)


def _numba_threads_available() -> bool:
    return _jit.HAVE_NUMBA and not _jit._numba.config.DISABLE_JIT
