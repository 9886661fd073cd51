"""The config codec: object -> plain data -> YAML -> object is the identity; bad data names its key.

Property tests (hypothesis, derandomized and bounded) over random valid configurations: tasks,
parameter randomization, disturbances, plant parameters, limits and reward weights.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from two_link_env import (
    ArmParams,
    BandLimitedNoise,
    EnvConfig,
    Impulse,
    ParamRandomization,
    SetpointTask,
    Sinusoid,
    Step,
    TrackingTask,
    UniformAbsolute,
    UniformScale,
)
from two_link_env import config_data as cd
from two_link_env.actuators import Actuator
from two_link_env.disturbances import Disturbance
from two_link_env.joint_limits import JointLimits
from two_link_env.params import Distribution
from two_link_env.sensors import Sensor
from two_link_env.simulation import ENV_KEYS
from two_link_env.tasks import MAX_ANGLE, Task

BOUNDED = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

# --------------------------------------------------------------------------- strategies


def reals(low: float | None = None, high: float | None = None) -> st.SearchStrategy[float]:
    """Finite floats in [low, high] (whole float range by default; subnormals included)."""
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def ranges(cls: type, low: float | None, high: float | None) -> st.SearchStrategy[Any]:
    return st.tuples(reals(low, high), reals(low, high)).map(lambda b: cls(min(b), max(b)))


def distributions(low: float | None = None, high: float | None = None) -> st.SearchStrategy:
    scale_low = 0.0 if low is None else max(low, 0.0)
    return st.one_of(ranges(UniformAbsolute, low, high), ranges(UniformScale, scale_low, high))


def per_joint(low: float = -1e6, high: float = 1e6) -> st.SearchStrategy:
    one = st.one_of(reals(low, high), distributions(low, high))
    return st.one_of(one, st.tuples(one, one))


angles = per_joint(-MAX_ANGLE, MAX_ANGLE)
positive = reals(1e-6, 1e6)
non_negative = reals(0.0, 1e6)

# within the env's ranges: moves of 0 (a step) or >= 1 ms, references up to 1 kHz
move_times = st.one_of(st.just(0.0), reals(1e-3, 1e6))
frequencies = per_joint(0.0, 1e3)
setpoint_tasks = st.builds(
    SetpointTask, q0=angles, qd=angles, dq0=per_joint(), move_time=move_times
)
tracking_tasks = st.builds(
    TrackingTask,
    center=angles,
    amplitude=angles,
    frequency=frequencies,
    phase=per_joint(),
    start_offset=angles,
)
tasks = st.one_of(setpoint_tasks, tracking_tasks)

disturbances = st.one_of(
    st.builds(Sinusoid, amplitude=per_joint(), frequency=frequencies, phase=per_joint()),
    st.builds(Step, amplitude=per_joint(), time=per_joint(0.0, 1e3)),
    st.builds(Impulse, amplitude=per_joint(), time=per_joint(0.0, 1e3), duration=positive),
    st.builds(
        BandLimitedNoise,
        std=per_joint(0.0, 1e3),
        cutoff=positive,
        n_components=st.integers(1, 64),
    ),
)


@st.composite
def arm_params(draw: st.DrawFn) -> ArmParams:
    """Point masses or rigid links: ``lc`` a fraction of ``l`` (or unset), inertias >= 0."""
    l1, l2 = draw(positive), draw(positive)
    fraction = st.one_of(st.none(), reals(0.01, 1.0))
    f1, f2 = draw(fraction), draw(fraction)
    return ArmParams(
        m1=draw(positive),
        m2=draw(positive),
        l1=l1,
        l2=l2,
        g=draw(non_negative),
        friction=draw(st.tuples(non_negative, non_negative)),
        coulomb=draw(st.tuples(non_negative, non_negative)),
        lc1=None if f1 is None else min(f1 * l1, l1),
        lc2=None if f2 is None else min(f2 * l2, l2),
        I1=draw(non_negative),
        I2=draw(non_negative),
    )


plant_values = st.one_of(st.none(), positive, distributions(1e-6, 1e6))

actuators = st.builds(
    Actuator,
    delay=st.integers(0, 100),
    time_constant=st.one_of(
        st.just(0.0), reals(1e-6, 10.0), st.tuples(reals(1e-6, 10.0), st.just(0.0)),
        ranges(UniformAbsolute, 1e-6, 10.0),
    ),
    rate_limit=st.one_of(st.none(), reals(1e-3, 1e12), ranges(UniformAbsolute, 1e-3, 1e6)),
)  # fmt: skip
sensors = st.one_of(
    st.builds(Sensor, encoder_counts=st.one_of(st.none(), st.integers(2, 2**40)),
              delay=st.integers(0, 100)),
    st.builds(Sensor, encoder_counts=st.one_of(st.none(), st.integers(2, 2**40)),
              velocity=st.just("difference"), velocity_filter=reals(0.0, 10.0),
              delay=st.integers(0, 100)),
)  # fmt: skip
bounds = st.tuples(reals(-1e7, -4e6), reals(4e6, 1e7))  # wide: every start of a task fits
joint_limits = st.one_of(
    st.none(),
    st.builds(
        JointLimits,
        bounds=st.tuples(st.one_of(st.none(), bounds), st.one_of(st.none(), bounds)),
        margin=reals(0.0, 1.0), stop_time_constant=reals(1e-5, 1.0), terminate=st.booleans(),
        penalty=reals(0.0, 1e6),
    ),
)  # fmt: skip


@st.composite
def env_configs(draw: st.DrawFn) -> EnvConfig:
    params = draw(arm_params())
    friction = [st.none(), non_negative, ranges(UniformAbsolute, 0.0, 1e3)]
    if 0.0 not in params.friction:  # a scale of a zero friction is refused
        friction.append(ranges(UniformScale, 0.0, 10.0))
    randomization = draw(
        st.none()
        | st.builds(
            ParamRandomization,
            m1=plant_values,
            m2=plant_values,
            l1=plant_values,
            l2=plant_values,
            friction=st.one_of(*friction),
            coulomb=st.one_of(st.none(), non_negative, ranges(UniformAbsolute, 0.0, 1e3)),
            I1=st.one_of(st.none(), non_negative, ranges(UniformAbsolute, 0.0, 1e3)),
            I2=st.one_of(st.none(), non_negative, ranges(UniformAbsolute, 0.0, 1e3)),
        )
    )
    sensor = draw(sensors)
    noise = draw(st.tuples(non_negative, non_negative))
    if sensor.velocity == "difference":  # the velocity noise belongs to a measured velocity
        noise = (noise[0], 0.0)
    return EnvConfig(
        dt=draw(reals(1e-5, 1.0)),
        substeps=draw(st.integers(1, 16)),
        params=params,
        max_torque=draw(st.tuples(positive, positive)),
        task=draw(tasks),
        randomization=randomization,
        disturbances=tuple(draw(st.lists(disturbances, max_size=3))),
        observation_noise=noise,
        reward_tracking_weight=draw(non_negative),
        reward_velocity_weight=draw(non_negative),
        reward_control_weight=draw(non_negative),
        divergence_penalty=draw(non_negative),
        max_speed=draw(positive),
        actuator=draw(actuators),
        sensor=sensor,
        joint_limits=draw(joint_limits),
    )


# --------------------------------------------------------------------------- valid data


@pytest.mark.slow
@BOUNDED
@given(env_configs())
def test_config_to_yaml_and_back_is_the_identity(config: EnvConfig) -> None:
    data = config.to_dict()
    assert list(data) == list(ENV_KEYS)
    text = yaml.safe_dump(data, sort_keys=False)  # plain data only: safe_dump refuses objects
    again = EnvConfig.from_dict(yaml.safe_load(text))
    assert again == config
    assert again.to_dict() == data


@pytest.mark.slow
@settings(BOUNDED, max_examples=60)
@given(env_configs())
def test_config_from_omegaconf_data_is_the_same_config(config: EnvConfig) -> None:
    node = OmegaConf.create(config.to_dict())
    assert EnvConfig.from_dict(node) == config
    assert EnvConfig(**{ENV_KEYS[k]: node[k] for k in node}) == config  # field by field


@BOUNDED
@given(st.one_of(tasks, disturbances, arm_params(), distributions()))
def test_every_config_value_round_trips_on_its_own(value: Any) -> None:
    data = yaml.safe_load(yaml.safe_dump(cd.to_data(value)))
    kind = next(k for k in (Task, ArmParams, Distribution, Disturbance) if isinstance(value, k))
    assert cd.from_data(kind, data) == value


def test_shapes_of_the_plain_data() -> None:
    config = EnvConfig(
        task=SetpointTask(q0=UniformAbsolute(-1.0, 1.0), qd=(0.5, -0.5)),
        randomization=ParamRandomization(m1=UniformScale(0.5, 2.0), friction=0.1),
        disturbances=(Sinusoid(amplitude=UniformAbsolute(0.0, 3.0)), Step(time=2.0)),
    )
    data = config.to_dict()
    assert data["task"] == {
        "kind": "setpoint",
        "q0": [{"uniform_absolute": [-1.0, 1.0]}, {"uniform_absolute": [-1.0, 1.0]}],
        "qd": [0.5, -0.5],
        "dq0": [0.0, 0.0],
        "move_time": 0.0,
    }
    assert data["randomization"] == {
        "m1": {"uniform_scale": [0.5, 2.0]},
        "m2": None,
        "l1": None,
        "l2": None,
        "friction": 0.1,
        "coulomb": None,
        "lc1": None,
        "lc2": None,
        "I1": None,
        "I2": None,
    }
    assert data["disturbance"][0]["kind"] == "sinusoid"
    assert data["disturbance"][1] == {"kind": "step", "amplitude": [1.0, 1.0], "time": [2.0, 2.0]}
    assert data["params"] == ArmParams().to_dict()


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"task": "random"}, EnvConfig(task="random")),
        ({"task": {"kind": "random", "low": -1.0, "high": 1.0}}, None),
        (
            {"disturbance": {"kind": "noise", "std": 0.5}},
            EnvConfig(disturbances=BandLimitedNoise(0.5)),
        ),
        ({"disturbance": None}, EnvConfig()),
        ({"max_torque": 50}, EnvConfig(max_torque=(50.0, 50.0))),
        ({"params": {"m2": 5}}, EnvConfig(params=ArmParams(m2=5.0))),
    ],
)
def test_shorthands_read_as_their_objects(data: dict, expected: EnvConfig | None) -> None:
    config = EnvConfig.from_dict(data)
    if expected is None:
        u = UniformAbsolute(-1.0, 1.0)
        expected = EnvConfig(task=SetpointTask(q0=(u, u), qd=(u, u)))
    assert config == expected


# --------------------------------------------------------------------------- invalid data

BAD_VALUES = ("twelve", True, [1.0, 2.0, 3.0], {"uniform_gauss": [0.0, 1.0]})
"""Replacements that no field accepts."""
UNKNOWN_KEYS = ("colour", "mass", "m3", "freq", "Kp")
"""Keys that no mapping of the format has."""


def _paths(data: Any, path: tuple = ()) -> tuple[list[tuple], list[tuple]]:
    """(paths of leaves, paths of mappings) of a plain-data tree."""
    leaves: list[tuple] = []
    mappings: list[tuple] = []
    if isinstance(data, Mapping):
        mappings.append(path)
        children = data.items()
    elif isinstance(data, list) and data:
        children = enumerate(data)
    else:
        return [path], []
    for key, child in children:
        sub_leaves, sub_mappings = _paths(child, (*path, key))
        leaves += sub_leaves
        mappings += sub_mappings
    return leaves, mappings


def _at(data: Any, path: tuple) -> Any:
    for key in path:
        data = data[key]
    return data


def _named_keys(path: tuple) -> list[str]:
    """The outermost and the innermost mapping key on ``path``."""
    keys = [k for k in path if isinstance(k, str)]
    return [keys[0], keys[-1]] if keys else []


@pytest.mark.slow
@settings(BOUNDED, max_examples=300)
@given(env_configs(), st.data())
def test_invalid_data_raises_naming_the_key(config: EnvConfig, data: st.DataObject) -> None:
    tree = copy.deepcopy(config.to_dict())
    leaves, mappings = _paths(tree)
    if data.draw(st.booleans(), label="unknown key"):
        path = data.draw(st.sampled_from(mappings), label="mapping")
        node = _at(tree, path)
        key = data.draw(st.sampled_from([k for k in UNKNOWN_KEYS if k not in node]), label="key")
        node[key] = 1.0
        expected = [*_named_keys(path), key]
    else:
        path = data.draw(st.sampled_from(leaves), label="leaf")
        original = _at(tree, path)
        # A flag accepts True: a bad value for a bool leaf is anything but a bool.
        choices = [
            b for b in BAD_VALUES if not (isinstance(original, bool) and isinstance(b, bool))
        ]
        bad = data.draw(st.sampled_from(choices), label="value")
        _at(tree, path[:-1])[path[-1]] = copy.deepcopy(bad)
        expected = _named_keys(path)
    with pytest.raises((ValueError, TypeError)) as err:
        EnvConfig.from_dict(tree)
    for key in expected:
        assert key in str(err.value), (key, str(err.value))


@pytest.mark.parametrize(
    ("data", "exc", "match"),
    [
        ({"dt": -1.0}, ValueError, r"^dt must be within \[1e-06, 1\] s, got -1$"),
        ({"params": {"m1": 0.0}}, ValueError, r"^params: m1 must be > 0, got 0\.0$"),
        ({"max_torque": [1.0, -1.0]}, ValueError, r"max_torque\[1\] must be > 0"),
        ({"max_torque": [1.0]}, ValueError, r"^max_torque: expected a pair \(joint 1, joint 2\)"),
        ({"task": {"q0": [0.0, 0.0]}}, ValueError, r"^task: needs kind"),
        ({"task": {"kind": "sepoint"}}, ValueError, r"task: unknown kind 'sepoint' \(did you mean"),
        (
            {"task": {"kind": "random", "width": 2}},
            ValueError,
            r"^task: unknown random_targets key\(s\) \['width'\]; allowed: \['high', 'kind'",
        ),
        (
            {"task": {"kind": "tracking", "center": [0.0, 2e6]}},
            ValueError,
            r"^task: center\[1\] must be within ±1e\+06 rad, got 2e\+06$",
        ),
        (
            {"task": {"kind": "setpoint", "q0": [{"uniform_absolute": ["a", 1]}, 0.0]}},
            TypeError,
            r"^task\.q0\[0\]\.uniform_absolute\[0\]: expected a number, got the string 'a'$",
        ),
        (
            {"randomization": {"m2": {"uniform_scale": [2.0, 1.0]}}},
            ValueError,
            r"randomization\.m2\.uniform_scale: UniformScale needs low <= high",
        ),
        (
            {"randomization": {"m2": {"uniform_scale": [1.0]}}},
            ValueError,
            r"randomization\.m2\.uniform_scale: needs \[low, high\]",
        ),
        (
            {"randomization": {"m1": {"uniform_scal": [1.0, 2.0]}}},
            ValueError,
            r"randomization\.m1: unknown key\(s\) \['uniform_scal'\] \(did you mean 'uniform_s",
        ),
        ({"randomization": [1.0]}, TypeError, "^randomization: expected a mapping, got a list$"),
        ({"disturbance": [{"kind": "step", "time": -1.0}]}, ValueError, r"disturbance\[0\]: time"),
        ({"disturbance": [{"amplitude": 1.0}]}, ValueError, r"^disturbance\[0\]: needs kind"),
        (
            {"disturbance": [{"kind": "step"}, {"kind": "gust"}]},
            ValueError,
            r"^disturbance\[1\]: unknown kind 'gust'; expected one of \['sinusoid', 'step'",
        ),
        ({"disturbance": [3.0]}, TypeError, r"^disturbance\[0\]: expected a mapping, got 3\.0$"),
        ({"disturbance": {"kind": "impulse", "duration": 0}}, ValueError, "duration must be > 0"),
        ({"disturbance": 3.0}, TypeError, "^disturbance: expected null, a disturbance"),
        ({"disturbance": "wind"}, TypeError, "^disturbance: expected null, .* got 'wind'$"),
        ({"substeps": 2.5}, TypeError, r"^substeps: expected an int in \[1, 1000\] or 'auto'"),
        ({"divergence_penalty": math.inf}, ValueError, "divergence_penalty: expected a finite"),
        ({"colour": "red"}, ValueError, r"^unknown env key\(s\) \['colour'\]; allowed: \['actua"),
        ({"max_torq": 5.0}, ValueError, r"\['max_torq'\] \(did you mean 'max_torque'\?\)"),
        ({3: 1.0, "dt": 0.1}, ValueError, r"unknown env key\(s\) \[3\]"),
    ],
)  # fmt: skip
def test_invalid_data_messages(data: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match) as err:
        EnvConfig.from_dict(data)
    assert "\n" not in str(err.value)
    if exc is ValueError:  # a wrong value, not a wrong type
        assert not isinstance(err.value, TypeError)


def test_from_dict_refuses_what_is_not_a_mapping() -> None:
    with pytest.raises(TypeError, match="env settings must be a mapping"):
        EnvConfig.from_dict([("dt", 0.1)])  # type: ignore[arg-type]


def test_to_data_refuses_objects_without_a_plain_form() -> None:
    with pytest.raises(TypeError, match="no plain-data form for object"):
        cd.to_data(object())
    assert cd.to_data(math.pi) == math.pi


# --------------------------------------------------------------------------- the forms


def test_every_config_class_has_a_form_with_its_fields() -> None:
    """A field added to a config class (or the env) is a key of its plain-data form too."""
    from dataclasses import fields
    from typing import get_args

    from two_link_env.sensors import VELOCITY_MODES
    from two_link_env.simulation import EnvSection
    from two_link_env.tasks import TASKS

    forms = [cd.ArmParamsData, cd.ParamRandomizationData, cd.SetpointTaskData, cd.TrackingTaskData,
             cd.SinusoidData, cd.StepData, cd.ImpulseData, cd.BandLimitedNoiseData, cd.ActuatorData,
             cd.SensorData, cd.JointLimitsData]  # fmt: skip
    for form in forms:
        assert set(form.model_fields) - {"kind"} == {f.name for f in fields(form.target)}, form
    assert list(EnvSection.model_fields) == [f.name for f in fields(EnvConfig)]
    assert set(get_args(cd.TaskName)) == set(TASKS)
    assert get_args(cd.SensorData.model_fields["velocity"].annotation) == VELOCITY_MODES


def test_numpy_values_and_objects_mix_with_plain_data() -> None:
    config = EnvConfig.from_dict(
        {
            "dt": np.float32(0.015625),
            "substeps": np.int64(3),
            "max_torque": np.array([50.0, 40.0]),
            "task": {"kind": "setpoint", "q0": (UniformAbsolute(-1.0, 1.0), np.float64(0.5))},
            "disturbance": [Step(), {"kind": "noise", "std": [0.5, 0.0], "n_components": 4.0}],
            "params": ArmParams(m2=2.0),
        }
    )
    assert config == EnvConfig(
        dt=0.015625,
        substeps=3,
        max_torque=(50.0, 40.0),
        task=SetpointTask(q0=(UniformAbsolute(-1.0, 1.0), 0.5)),
        disturbances=(Step(), BandLimitedNoise(std=(0.5, 0.0), n_components=4)),
        params=ArmParams(m2=2.0),
    )
    assert type(config.substeps) is int
    with pytest.raises(TypeError, match=r"^dt: expected a number, got (np\.)?True_?$"):
        EnvConfig(dt=np.bool_(True))  # type: ignore[arg-type]


def test_from_data_reads_each_kind_and_names_the_path() -> None:
    assert cd.from_data(ArmParams, {"m2": 5}) == ArmParams(m2=5.0)
    assert cd.from_data(ArmParams, ArmParams(m1=2.0)) == ArmParams(m1=2.0)
    assert cd.from_data(Task, "random") == SetpointTask(
        q0=(UniformAbsolute(-math.pi, math.pi),) * 2, qd=(UniformAbsolute(-math.pi, math.pi),) * 2
    )
    with pytest.raises(cd.EnvDataError, match=r"^nominal: unknown ArmParams key\(s\) \['mass'\]"):
        cd.from_data(ArmParams, {"mass": 3.0}, "nominal")
