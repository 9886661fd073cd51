"""Named evaluation scenarios: the env settings, the controller's model and the seeds.

A :class:`Scenario` is plain, frozen data. It fixes

* the environment (an :class:`~two_link_env.simulation.EnvConfig`: plant, task, torque limits,
  disturbances, randomization, measurement noise, ``dt``),
* the **nominal model** handed to model-based controllers, which need not equal the plant
  (the thesis's 10 kg test is run under both readings: model left at 1 kg, model updated),
* the episode length, the number of episodes and the base seed: episode ``i`` is reset with
  ``seed + i``, so every policy evaluated on a scenario sees the same plants, start states and
  disturbances (common random numbers).

Built-in scenarios are listed in :data:`BUILTIN_SCENARIOS`; users add their own as YAML files
(see :func:`load_scenario` for the format, :class:`ScenarioFile` for its model and
``two-link-arm schema scenario`` for its JSON Schema). Unknown keys are errors that name the
file, the path to the key and the closest valid one.

The thesis has no torque limits; its scenarios use :data:`NON_BINDING_TORQUE` (1e4 N·m), far
above the peaks any of its controllers reach, so the limit never binds (the reports print each
peak). Loading YAML needs PyYAML, imported only when a file is read.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, ClassVar, Final

from pydantic import TypeAdapter

from two_link_env.actuators import Actuator
from two_link_env.config_data import ClassData, Num, ParamsForm, from_data, optional, plain
from two_link_env.disturbances import Sinusoid, Step
from two_link_env.joint_limits import JointLimits
from two_link_env.params import ArmParams, ParamRandomization, UniformAbsolute, UniformScale
from two_link_env.schema import (
    Built,
    Integer,
    Name,
    NoneIsEmpty,
    SchemaError,
    SchemaRange,
    did_you_mean,
    validate,
)
from two_link_env.sensors import Sensor
from two_link_env.simulation import ENV_KEYS, EnvConfig, EnvSection
from two_link_env.tasks import SetpointTask, TrackingTask, random_targets

NON_BINDING_TORQUE: Final = 1.0e4
"""Torque limit (N·m) of the thesis scenarios: the thesis has none, and this one never binds."""

THESIS_DURATION: Final = 10.0
"""Length of the thesis's simulations (s): 1000 control periods at the default ``dt``."""

MAX_STEPS: Final = 10_000_000
"""Longest episode a scenario may ask for (control steps), e.g. 1000 s at dt = 0.1 ms."""


class ScenarioError(SchemaError):
    """A scenario name, file or key is invalid; the message names the file and key."""


@dataclass(frozen=True, slots=True)
class Scenario:
    """One named evaluation setting.

    Attributes:
        name: Identifier used on the command line.
        description: One paragraph: what is tested, and what the thesis does (not) specify.
        config: The environment settings (plant, task, limits, disturbances, ``dt``, ...).
        nominal: The controllers' model of the plant (``None``: the env's ``params``).
        duration: Episode length (s); the number of steps is ``round(duration / dt)``.
        episodes: Number of episodes, >= 1.
        seed: Base seed; episode ``i`` is reset with ``seed + i``.
    """

    name: str
    description: str
    config: EnvConfig = field(default_factory=EnvConfig)
    nominal: ArmParams | None = None
    duration: float = THESIS_DURATION
    episodes: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"scenario name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(self.config).__name__}")
        if self.nominal is None:
            object.__setattr__(self, "nominal", self.config.params)
        elif isinstance(self.nominal, dict):
            object.__setattr__(self, "nominal", from_data(ArmParams, self.nominal, "nominal"))
        if not isinstance(self.nominal, ArmParams):
            raise TypeError(f"nominal must be ArmParams, got {type(self.nominal).__name__}")
        if isinstance(self.duration, bool) or not isinstance(self.duration, (int, float)):
            raise TypeError(f"duration must be a number of seconds > 0, got {self.duration!r}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ScenarioError(
                f"duration must be a finite number of seconds > 0, got {self.duration}"
            )
        object.__setattr__(self, "duration", float(self.duration))
        _check_int("episodes", self.episodes, 1)
        _check_int("seed", self.seed, 0)
        if self.steps() < 1:
            raise ScenarioError(
                f"duration {self.duration} s is shorter than one control period dt={self.config.dt}"
            )
        if self.steps() > MAX_STEPS:
            raise ScenarioError(
                f"duration {self.duration} s at dt={self.config.dt} s is {self.steps()} steps; "
                f"at most {MAX_STEPS} per episode"
            )

    def steps(self, dt: float | None = None) -> int:
        """Control steps per episode at ``dt`` (default: the scenario's own ``dt``)."""
        steps = self.duration / (self.config.dt if dt is None else dt)
        return round(steps) if steps < 10 * MAX_STEPS else 10 * MAX_STEPS

    def seeds(self) -> list[int]:
        """The reset seed of every episode: ``seed, seed + 1, ...``."""
        return [self.seed + i for i in range(self.episodes)]

    def with_overrides(
        self, *, episodes: int | None = None, seed: int | None = None, dt: float | None = None
    ) -> Scenario:
        """A copy with a different episode count, base seed or control period."""
        changes: dict[str, Any] = {}
        if episodes is not None:
            changes["episodes"] = episodes
        if seed is not None:
            changes["seed"] = seed
        if dt is not None:
            try:
                changes["config"] = dataclasses.replace(self.config, dt=dt)
            except ValueError as exc:  # an out-of-range dt: a scenario error like the others
                raise ScenarioError(str(exc)) from None
        return dataclasses.replace(self, **changes) if changes else self

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``gymnasium.make("TwoLinkArm-v0", **kwargs)``."""
        c = self.config
        kwargs = {key: getattr(c, attr) for key, attr in ENV_KEYS.items()}
        kwargs["disturbance"] = c.disturbances or None
        return kwargs

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON/YAML), accepted back by :func:`scenario_from_dict`."""
        return {
            "name": self.name,
            "description": self.description,
            "env": self.config.to_dict(),
            "nominal": (self.config.params if self.nominal is None else self.nominal).to_dict(),
            "duration": self.duration,
            "episodes": self.episodes,
            "seed": self.seed,
        }


def _check_int(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an int >= {minimum}, got {value!r}")
    if value < minimum:
        raise ScenarioError(f"{name} must be an int >= {minimum}, got {value}")


# --------------------------------------------------------------------------- scenario files


class ScenarioFile(ClassData):
    """A scenario file: a named env configuration, the controllers' model and the episodes.

    ``env`` holds the env's keywords in their plain-data form (:class:`EnvSection`), ``nominal``
    the controllers' :class:`~two_link_env.params.ArmParams` (``null``: the plant's own). Every
    key but ``name`` may be left out. :class:`Scenario` checks the ranges (and the env's
    :class:`EnvConfig` its own) when the file is read.
    """

    target: ClassVar = Scenario
    keys_of: ClassVar[str] = "scenario"
    name: Name
    description: str | None = ""
    config: Annotated[EnvConfig, Built(EnvSection, EnvSection.build), NoneIsEmpty] = optional(
        alias="env"
    )
    nominal: ParamsForm | None = None
    duration: Annotated[Num, SchemaRange(0.0, low_open=True)] = optional()
    episodes: Annotated[int, Integer(), SchemaRange(1)] = optional()
    seed: Annotated[int, Integer(), SchemaRange(0)] = optional()

    def build(self) -> Scenario:
        """The :class:`Scenario` of the keys given (the others take their defaults)."""
        given = {name: getattr(self, name) for name in self.model_fields_set}
        return Scenario(**{**given, "description": self.description or ""})


_SCENARIO: Final = TypeAdapter(Annotated[Scenario, Built(ScenarioFile, ScenarioFile.build)])


def scenario_from_dict(data: Any, source: str = "<scenario>") -> Scenario:
    """Build a :class:`Scenario` from plain data (the inverse of :meth:`Scenario.to_dict`).

    Raises:
        ScenarioError: For a missing ``name``, an unknown key or an invalid value; the message
            names ``source``, the path to the key and what is allowed.
    """
    return validate(_SCENARIO, plain(data), source, error=ScenarioError)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a YAML file.

    The file holds one mapping, a :class:`ScenarioFile`; ``env`` takes the env's keywords
    (:data:`~two_link_env.simulation.ENV_KEYS`) in their plain-data form
    (:mod:`two_link_env.config_data`): tasks and disturbances are mappings with a ``kind``, and
    a sampled value is ``{uniform_scale: [low, high]}`` or ``{uniform_absolute: [low, high]}``::

        name: heavy-noisy
        description: 5 kg payload, noisy joint encoders
        env:
          max_torque: [500.0, 500.0]
          params: {m2: 5.0}
          observation_noise: [0.001, 0.01]
          disturbance: [{kind: sinusoid, amplitude: 1.0, frequency: 0.5}]
          randomization: {m1: {uniform_scale: [0.8, 1.2]}}
        nominal: {m1: 1.0, m2: 1.0}
        episodes: 10
        seed: 7

    Raises:
        ScenarioError: If the file cannot be read or parsed, or a key is unknown or invalid; the
            message names the file (and the key).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"scenario file {str(path)!r} is not UTF-8 text (byte {exc.start}); save it as UTF-8"
        ) from None
    import yaml  # lazy: PyYAML is only needed for user scenario files

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ScenarioError(f"{path}: malformed YAML{at}") from None
    return scenario_from_dict(data, str(path))


# --------------------------------------------------------------------------- built-ins

_LIMITLESS = EnvConfig(max_torque=(NON_BINDING_TORQUE, NON_BINDING_TORQUE))

HARDWARE_PARAMS: Final = ArmParams(friction=(0.1, 0.1), coulomb=(1.0, 1.0))
"""The ``hardware`` arm: the nominal 1 kg, 1 m arm with viscous (0.1 N·m·s/rad) and Coulomb
(1 N·m) friction on both joints."""
HARDWARE_ACTUATOR: Final = Actuator(delay=1, time_constant=0.02, rate_limit=5000.0)
"""One control period of transport delay, a 20 ms motor lag, 5000 N·m/s torque-rate limit."""
HARDWARE_SENSOR: Final = Sensor(encoder_counts=4096, velocity="difference", velocity_filter=0.01)
"""4096-count encoders (1.5 mrad), velocity by the difference of the encoder angle through a
10 ms first-order filter."""
HARDWARE_RANDOMIZATION: Final = ParamRandomization(
    m1=UniformScale(0.5, 2.0),
    m2=UniformScale(0.5, 2.0),
    friction=UniformAbsolute(0.05, 0.2),
    coulomb=UniformAbsolute(0.5, 2.0),
    I1=UniformAbsolute(0.0, 0.1),
    I2=UniformAbsolute(0.0, 0.1),
)
"""``hardware-random``'s plant: masses x U(0.5, 2), viscous U(0.05, 0.2) N·m·s/rad and Coulomb
U(0.5, 2) N·m per joint, link inertias about their centres U(0, 0.1) kg·m²."""
HARDWARE_RANDOM_ACTUATOR: Final = Actuator(
    delay=1,
    time_constant=UniformAbsolute(0.01, 0.04),
    rate_limit=UniformAbsolute(2500.0, 10000.0),
)
"""``hardware-random``'s actuators: 1 period of delay, motor lag U(10, 40) ms and rate limit
U(2500, 10000) N·m/s per joint."""
LIMITS: Final = JointLimits(bounds=((-2.6, 2.6), (-2.0, 2.0)), margin=0.1)
"""``joint-limits``: stops at ±2.6 rad (joint 1) and ±2 rad (joint 2), 0.1 rad soft margin."""
_HEAVY = ArmParams(m1=10.0, m2=10.0)
THESIS_DISTURBANCE: Final = Sinusoid(amplitude=2.0, frequency=1.0, phase=0.0)
"""The disturbance of ``thesis-disturbance``: the thesis gives no numbers; these are ours."""

_NOTE_LIMITS = "No torque limit binds (1e4 N·m; the thesis has none)."

BUILTIN_SCENARIOS: Final[dict[str, Scenario]] = {
    s.name: s
    for s in (
        Scenario(
            "thesis-nominal",
            "Thesis Tables 3.1/4.1 arm (1 kg, 1 m), 10 s move from (-π/2, π/2) to (π/2, -π/2) "
            f"(Figs. 3.3-3.6, 4.4-4.15). Deterministic: one episode. {_NOTE_LIMITS}",
            _LIMITLESS,
        ),
        Scenario(
            "thesis-heavy",
            "Heavy payload, first reading: plant masses 10 kg each, controller model left at "
            f"1 kg (Figs. 4.16-4.19). {_NOTE_LIMITS}",
            dataclasses.replace(_LIMITLESS, params=_HEAVY),
            nominal=ArmParams(),
        ),
        Scenario(
            "thesis-heavy-known",
            "Heavy payload, second reading: plant masses 10 kg each and the controller model "
            f"updated to 10 kg (Figs. 4.16-4.19). {_NOTE_LIMITS}",
            dataclasses.replace(_LIMITLESS, params=_HEAVY),
            nominal=_HEAVY,
        ),
        Scenario(
            "thesis-disturbance",
            "Sinusoidal torque disturbance on both joints, in phase (Figs. 4.20-4.23). The thesis "
            "gives no amplitude or frequency; we use 2 N·m at 1 Hz, zero phase. "
            f"{_NOTE_LIMITS}",
            dataclasses.replace(_LIMITLESS, disturbances=(THESIS_DISTURBANCE,)),
        ),
        Scenario(
            "random-targets",
            "Start and target drawn uniformly in [-π, π] per joint, 1 kg arm, default 200 N·m "
            "limits (they may bind).",
            EnvConfig(task=random_targets()),
            episodes=200,
        ),
        Scenario(
            "random-masses",
            "Thesis move with both plant masses scaled by U(0.5, 2) per episode; the controller "
            "model stays at 1 kg. Default 200 N·m limits (they may bind).",
            EnvConfig(
                randomization=ParamRandomization(
                    m1=UniformScale(0.5, 2.0), m2=UniformScale(0.5, 2.0)
                )
            ),
            episodes=200,
        ),
        Scenario(
            "tracking",
            "Track qd = (π/4) sin(2π f t + φ) with f = (0.2, 0.3) Hz and φ ~ U(0, 2π) per joint, "
            "starting on the reference; 1 kg arm, default 200 N·m limits.",
            EnvConfig(task=TrackingTask(phase=UniformAbsolute(0.0, 2.0 * math.pi))),
            episodes=200,
        ),
        Scenario(
            "hardware",
            "Random set points as random-targets on a real arm: 1 kg, 1 m links with viscous "
            "(0.1 N·m·s/rad) and Coulomb (1 N·m, stiction) friction per joint; a transport delay "
            "of one control period, a 20 ms motor lag and a 5000 N·m/s torque-rate limit before "
            "the 200 N·m limit; 4096-count encoders and velocity by the encoder's difference "
            "through a 10 ms filter. Controllers see the sensor and model the arm with its "
            "friction; the MPCs also model the actuator (none models the sensor).",
            EnvConfig(
                params=HARDWARE_PARAMS,
                task=random_targets(),
                actuator=HARDWARE_ACTUATOR,
                sensor=HARDWARE_SENSOR,
            ),
            episodes=200,
        ),
        Scenario(
            "hardware-random",
            "hardware with its plant drawn per episode: both masses scaled by U(0.5, 2), link "
            "inertias about their centres U(0, 0.1) kg·m², viscous friction U(0.05, 0.2) "
            "N·m·s/rad and Coulomb friction U(0.5, 2) N·m per joint, motor lag U(10, 40) ms and "
            "rate limit U(2500, 10000) N·m/s per joint; delay and sensor as hardware. The "
            "controllers' model stays the hardware arm's (the MPCs' actuator: the ranges' "
            "geometric centres, hardware's 20 ms and 5000 N·m/s).",
            EnvConfig(
                params=HARDWARE_PARAMS,
                task=random_targets(),
                randomization=HARDWARE_RANDOMIZATION,
                actuator=HARDWARE_RANDOM_ACTUATOR,
                sensor=HARDWARE_SENSOR,
            ),
            episodes=200,
        ),
        Scenario(
            "joint-limits",
            "Stops at ±2.6 rad on joint 1 and ±2 rad on joint 2 (stiff, damped; 0.1 rad soft "
            "margin). Joint 1 starts in [1.6, 2.4] rad and is sent to [-2.4, -1.6] rad: the "
            "short way round (through ±π) crosses its stops, the allowed way is the long one "
            "through 0; joint 2 moves between random points in [-1, 1] rad. 1 kg arm, 200 N·m.",
            EnvConfig(
                task=SetpointTask(
                    q0=(UniformAbsolute(1.6, 2.4), UniformAbsolute(-1.0, 1.0)),
                    qd=(UniformAbsolute(-2.4, -1.6), UniformAbsolute(-1.0, 1.0)),
                ),
                joint_limits=LIMITS,
            ),
            episodes=200,
        ),
        Scenario(
            "random-disturbance",
            "Random set points as random-targets, 1 kg arm, default 200 N·m limits; per joint a "
            "sinusoidal torque of amplitude U(0, 2) N·m, frequency U(0.2, 2) Hz and phase "
            "U(0, 2π), plus a step of U(-2, 2) N·m switched on at a time U(0, 8) s (at least 1 s "
            "before the last second, over which success is judged).",
            EnvConfig(
                task=random_targets(),
                disturbances=(
                    Sinusoid(
                        amplitude=UniformAbsolute(0.0, 2.0),
                        frequency=UniformAbsolute(0.2, 2.0),
                        phase=UniformAbsolute(0.0, 2.0 * math.pi),
                    ),
                    Step(amplitude=UniformAbsolute(-2.0, 2.0), time=UniformAbsolute(0.0, 8.0)),
                ),
            ),
            episodes=200,
        ),
    )
}
"""The scenarios every install has, by name."""

THESIS_SCENARIOS: Final = (
    "thesis-nominal",
    "thesis-heavy",
    "thesis-heavy-known",
    "thesis-disturbance",
)
"""The thesis's experiments, in the order of its chapters."""


def available() -> list[str]:
    """Names of the built-in scenarios."""
    return list(BUILTIN_SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """A built-in scenario by name, or a user scenario from a ``.yaml``/``.yml`` path.

    Raises:
        ScenarioError: For an unknown name (the valid ones are listed) or a bad file.
    """
    if name in BUILTIN_SCENARIOS:
        return BUILTIN_SCENARIOS[name]
    if name.endswith((".yaml", ".yml")) or Path(name).is_file():
        return load_scenario(name)
    hint = did_you_mean(name, list(BUILTIN_SCENARIOS))
    raise ScenarioError(
        f"unknown scenario {name!r}{hint}; valid: {', '.join(BUILTIN_SCENARIOS)} "
        "or a path to a .yaml file"
    )


__all__ = [
    "BUILTIN_SCENARIOS",
    "ENV_KEYS",
    "NON_BINDING_TORQUE",
    "THESIS_SCENARIOS",
    "Scenario",
    "ScenarioError",
    "ScenarioFile",
    "available",
    "get_scenario",
    "load_scenario",
    "scenario_from_dict",
]
