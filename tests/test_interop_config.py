"""Configuration from the tools researchers use: OmegaConf/Hydra values, the project's own files,
and ``baselines.make`` on every kind of env a training script holds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.wrappers import RecordEpisodeStatistics
from gymnasium.wrappers.vector import RecordEpisodeStatistics as VectorRecordEpisodeStatistics
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import baselines
from agents.rl.sb3_vec import TwoLinkArmVecEnv
from baselines.factory import env_config
from two_link_env import (
    ENV_ID,
    Actuator,
    ArmParams,
    BandLimitedNoise,
    EnvConfig,
    Impulse,
    JointLimits,
    ParamRandomization,
    Sensor,
    SetpointTask,
    Sinusoid,
    Step,
    TrackingTask,
    UniformAbsolute,
    UniformScale,
)
from two_link_env.scenarios import BUILTIN_SCENARIOS
from two_link_env.vector import TwoLinkArmVectorEnv

AGENTS = Path(__file__).resolve().parents[1] / "agents"

DATA = {
    "dt": 0.02,
    "max_torque": [50.0, 40.0],
    "params": {"m2": 2.0, "friction": [0.1, 0.2]},
    "task": {"kind": "setpoint", "q0": [{"uniform_absolute": [-1.0, 1.0]}, 0.0], "qd": [0.5, -0.5]},
    "randomization": {"m1": {"uniform_scale": [0.5, 2]}, "friction": {"uniform_scale": [0.5, 2]}},
    "disturbance": {"kind": "sinusoid", "amplitude": {"uniform_absolute": [0, 3]}},
    "observation_noise": [0.001, 0.01],
}
"""Plain data for every kind of env keyword."""

EXPECTED = EnvConfig(
    dt=0.02,
    max_torque=(50.0, 40.0),
    params=ArmParams(m2=2.0, friction=(0.1, 0.2)),
    task=SetpointTask(q0=(UniformAbsolute(-1.0, 1.0), 0.0), qd=(0.5, -0.5)),
    randomization=ParamRandomization(m1=UniformScale(0.5, 2.0), friction=UniformScale(0.5, 2.0)),
    disturbances=(Sinusoid(amplitude=UniformAbsolute(0.0, 3.0)),),
    observation_noise=(0.001, 0.01),
)
"""``DATA`` as config objects."""


# --------------------------------------------------------------------------- OmegaConf in gym.make


def test_omegaconf_values_configure_gym_make_and_the_vector_env() -> None:
    node = OmegaConf.create(DATA)
    assert isinstance(node.task, DictConfig)
    assert isinstance(node.max_torque, ListConfig)
    env = gym.make(ENV_ID, **node)
    assert env.unwrapped.config == EXPECTED
    assert TwoLinkArmVectorEnv(2, **node).config == EXPECTED
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **node)
    assert envs.unwrapped.config == EXPECTED


def test_plain_data_and_objects_give_the_same_episodes() -> None:
    from_data = gym.make(ENV_ID, **DATA)
    from_objects = gym.make(ENV_ID, **{"disturbance": EXPECTED.disturbances, **_objects()})
    for seed in (0, 1):
        obs_data, info_data = from_data.reset(seed=seed)
        obs_objects, info_objects = from_objects.reset(seed=seed)
        np.testing.assert_array_equal(obs_data, obs_objects)
        assert info_data["params_m1"] == info_objects["params_m1"]
        action = np.array([0.3, -0.2], dtype=np.float32)
        np.testing.assert_array_equal(from_data.step(action)[0], from_objects.step(action)[0])


def _objects() -> dict:
    return {
        key: getattr(EXPECTED, key)
        for key in ("dt", "max_torque", "params", "task", "randomization", "observation_noise")
    }


def test_a_dictconfig_disturbance_is_one_disturbance_not_its_keys() -> None:
    node = OmegaConf.create({"kind": "step", "amplitude": [1.0, 0.0], "time": 0.5})
    env = gym.make(ENV_ID, disturbance=node)
    assert env.unwrapped.config.disturbances == (Step(amplitude=(1.0, 0.0), time=0.5),)
    many = OmegaConf.create([{"kind": "step"}, {"kind": "impulse", "amplitude": 5.0}])
    assert TwoLinkArmVectorEnv(1, disturbance=many).config.disturbances == (
        Step(),
        Impulse(amplitude=5.0),
    )


def test_a_list_of_disturbances_mixes_objects_and_data() -> None:
    env = gym.make(ENV_ID, disturbance=[Step(), {"kind": "noise", "std": [0.5, 0.0]}])
    assert env.unwrapped.config.disturbances == (Step(), BandLimitedNoise(std=(0.5, 0.0)))


def test_env_constructor_errors_name_the_key_in_the_data() -> None:
    with pytest.raises(ValueError, match=r"task: unknown key\(s\) \['speed'\] for SetpointTask"):
        gym.make(ENV_ID, task={"kind": "setpoint", "speed": 1.0})
    with pytest.raises(ValueError, match=r"disturbance\[1\]: unknown disturbance kind 'gust'"):
        TwoLinkArmVectorEnv(1, disturbance=OmegaConf.create([{"kind": "step"}, {"kind": "gust"}]))
    with pytest.raises(ValueError, match=r"randomization\.m1: a sampled value is one of"):
        gym.make(ENV_ID, randomization={"m1": {"normal": [1.0, 0.1]}})


# --------------------------------------------------------------------------- Hydra instantiate

U = {"_target_": "two_link_env.UniformAbsolute", "low": 0.0, "high": 6.0}
S = {"_target_": "two_link_env.UniformScale", "low": 0.5, "high": 2.0}

HYDRA_CASES = [
    (
        {"_target_": "two_link_env.SetpointTask", "q0": [0.1, 0.2], "qd": [1, -1], "dq0": [0, 0]},
        SetpointTask(q0=(0.1, 0.2), qd=(1.0, -1.0), dq0=(0.0, 0.0)),
    ),
    (
        {"_target_": "two_link_env.SetpointTask", "q0": [U, 0.0], "move_time": 0.5},
        SetpointTask(q0=(UniformAbsolute(0.0, 6.0), 0.0), move_time=0.5),
    ),
    (
        {"_target_": "two_link_env.TrackingTask", "center": [0.1, 0.2], "phase": [U, 0.5]},
        TrackingTask(center=(0.1, 0.2), phase=(UniformAbsolute(0.0, 6.0), 0.5)),
    ),
    (
        {"_target_": "two_link_env.Sinusoid", "amplitude": [1.0, 2.0], "phase": U},
        Sinusoid(amplitude=(1.0, 2.0), phase=UniformAbsolute(0.0, 6.0)),
    ),
    (
        {"_target_": "two_link_env.Step", "amplitude": [3, 0], "time": [0.5, 1]},
        Step((3, 0), (0.5, 1)),
    ),
    (
        {"_target_": "two_link_env.Impulse", "amplitude": [20, 10], "time": U, "duration": 0.02},
        Impulse((20.0, 10.0), UniformAbsolute(0.0, 6.0), 0.02),
    ),
    (
        {"_target_": "two_link_env.BandLimitedNoise", "std": [0.5, S], "n_components": 4},
        BandLimitedNoise(std=(0.5, UniformScale(0.5, 2.0)), n_components=4),
    ),
    (
        {"_target_": "two_link_env.ArmParams", "m1": 2, "friction": [0.1, 0.2]},
        ArmParams(2.0, friction=(0.1, 0.2)),
    ),
    (
        {"_target_": "two_link_env.ArmParams", "lc1": 0.4, "I1": 0.05, "coulomb": [1.0, 0.5]},
        ArmParams(lc1=0.4, I1=0.05, coulomb=(1.0, 0.5)),
    ),
    (
        {"_target_": "two_link_env.ParamRandomization", "m1": S, "friction": U, "coulomb": 0.2},
        ParamRandomization(
            m1=UniformScale(0.5, 2.0), friction=UniformAbsolute(0.0, 6.0), coulomb=0.2
        ),
    ),
    ({"_target_": "two_link_env.UniformScale", "low": 0.5, "high": 2}, UniformScale(0.5, 2.0)),
    (
        {"_target_": "two_link_env.UniformAbsolute", "low": -1, "high": 1},
        UniformAbsolute(-1.0, 1.0),
    ),
    (
        {
            "_target_": "two_link_env.Actuator",
            "delay": 1,
            "time_constant": [0.02, S],
            "rate_limit": 5000.0,
        },
        Actuator(delay=1, time_constant=(0.02, UniformScale(0.5, 2.0)), rate_limit=5000.0),
    ),
    (
        {
            "_target_": "two_link_env.Sensor",
            "encoder_counts": 4096,
            "velocity": "difference",
            "velocity_filter": 0.01,
        },
        Sensor(encoder_counts=4096, velocity="difference", velocity_filter=0.01),
    ),
    (
        {"_target_": "two_link_env.JointLimits", "bounds": [[-2.6, 2.6], None], "terminate": True},
        JointLimits(((-2.6, 2.6), None), terminate=True),
    ),
    (
        {
            "_target_": "two_link_env.EnvConfig",
            "dt": 0.02,
            "substeps": "auto",
            "params": {"_target_": "two_link_env.ArmParams", "m2": 2.0},
            "task": {"_target_": "two_link_env.TrackingTask", "frequency": [0.5, U]},
            "randomization": {"_target_": "two_link_env.ParamRandomization", "m1": S},
            "disturbances": [
                {"_target_": "two_link_env.Sinusoid", "phase": U},
                {"_target_": "two_link_env.Step", "amplitude": [5.0, 0.0]},
            ],
            "actuator": {"_target_": "two_link_env.Actuator", "delay": 2},
            "sensor": {"_target_": "two_link_env.Sensor", "encoder_counts": 1024},
            "joint_limits": {"_target_": "two_link_env.JointLimits", "bounds": [[-4, 4], None]},
        },
        EnvConfig(
            dt=0.02,
            substeps="auto",
            params=ArmParams(m2=2.0),
            task=TrackingTask(frequency=(0.5, UniformAbsolute(0.0, 6.0))),
            randomization=ParamRandomization(m1=UniformScale(0.5, 2.0)),
            disturbances=(Sinusoid(phase=UniformAbsolute(0.0, 6.0)), Step(amplitude=(5.0, 0.0))),
            actuator=Actuator(delay=2),
            sensor=Sensor(encoder_counts=1024),
            joint_limits=JointLimits(((-4.0, 4.0), None)),
        ),
    ),
]
"""Every config class a Hydra user instantiates, with nested ``_target_`` nodes for its fields."""


def _case_id(value: object) -> str:
    return value["_target_"].rsplit(".", 1)[1] if isinstance(value, dict) else ""


@pytest.mark.parametrize(("node", "expected"), HYDRA_CASES, ids=_case_id)
def test_hydra_instantiates_every_config_class_with_the_default_convert(
    node: dict, expected: object
) -> None:
    assert instantiate(OmegaConf.create(node)) == expected  # pairs arrive as ListConfig
    # In a list or a mapping without _target_ (convert "none"), Hydra stores the built object in
    # OmegaConf, which reads the class's field annotations: each must be representable there.
    many = instantiate(OmegaConf.create({"items": [node, node], "named": {"x": node}}))
    assert isinstance(many["items"], ListConfig)
    assert OmegaConf.to_object(many["items"]) == [expected, expected]
    assert OmegaConf.to_object(many["named"]) == {"x": expected}


def test_hydra_instantiates_the_env_with_a_list_of_disturbances() -> None:
    disturbances = [
        {"_target_": "two_link_env.Sinusoid", "amplitude": U},
        {"_target_": "two_link_env.Step", "amplitude": [5.0, 0.0], "time": 2.0},
        {"_target_": "two_link_env.BandLimitedNoise", "std": 0.5},
    ]
    expected = (
        Sinusoid(amplitude=UniformAbsolute(0.0, 6.0)),
        Step(amplitude=(5.0, 0.0), time=2.0),
        BandLimitedNoise(std=0.5),
    )
    env = instantiate(
        OmegaConf.create({"_target_": "gymnasium.make", "id": ENV_ID, "disturbance": disturbances})
    )
    assert env.unwrapped.config.disturbances == expected
    envs = instantiate(
        OmegaConf.create(
            {"_target_": "gymnasium.make_vec", "id": ENV_ID, "num_envs": 2,
             "vectorization_mode": "vector_entry_point", "disturbance": disturbances}
        )
    )  # fmt: skip
    assert envs.unwrapped.config.disturbances == expected
    obs, _ = env.reset(seed=4)
    np.testing.assert_array_equal(envs.reset(seed=4)[0][0], obs)


def test_hydra_instantiates_the_env_with_plain_data_and_objects() -> None:
    node = OmegaConf.create(
        {
            "_target_": "gymnasium.make",
            "id": ENV_ID,
            **{k: v for k, v in DATA.items() if k != "randomization"},
            "randomization": {
                "_target_": "two_link_env.ParamRandomization",
                "m1": {"_target_": "two_link_env.UniformScale", "low": 0.5, "high": 2.0},
                "friction": {"uniform_scale": [0.5, 2.0]},
            },
        }
    )
    # A config class takes objects (a nested _target_), not plain data, for its own fields.
    with pytest.raises(Exception, match="friction must be a real number or a distribution"):
        instantiate(node)
    node.randomization.friction = {"_target_": "two_link_env.UniformScale", "low": 0.5, "high": 2}
    assert instantiate(node).unwrapped.config == EXPECTED
    fields = {("disturbances" if k == "disturbance" else k): v for k, v in DATA.items()}
    assert instantiate({"_target_": "two_link_env.EnvConfig", **fields}) == EXPECTED


def test_validation_stays_strict_under_the_runtime_annotations() -> None:
    """The fields OmegaConf stores untyped are still checked by the classes themselves."""
    bad = [
        ({"_target_": "two_link_env.Sinusoid", "amplitude": ["a", 1]}, r"amplitude\[0\] must be a"),
        ({"_target_": "two_link_env.Sinusoid", "frequency": [1, -1]}, r"frequency\[1\] must be"),
        ({"_target_": "two_link_env.JointLimits", "bounds": [[1, 0], None]}, "needs low < high"),
        ({"_target_": "two_link_env.Actuator", "rate_limit": [0, 1]}, r"rate_limit\[0\] must be"),
        ({"_target_": "two_link_env.ParamRandomization", "m1": "heavy"}, "m1 must be a real"),
    ]
    for node, match in bad:
        with pytest.raises(InstantiationException, match=match):
            instantiate(OmegaConf.create(node))


# --------------------------------------------------------------------------- the project's files


def _restricted(data: Any, like: Any) -> Any:
    """``data`` with only the mapping keys that ``like`` has, recursively."""
    if isinstance(data, dict) and isinstance(like, dict):
        return {k: _restricted(data[k], like[k]) for k in like if k in data}
    return data


def _shipped_env_kwargs() -> list[dict]:
    config = yaml.safe_load((AGENTS / "shipped" / "ppo" / "config.yml").read_text())
    card = json.loads((AGENTS / "shipped" / "ppo" / "run_card.json").read_text())
    return [config[ENV_ID]["env_kwargs"], card["settings"][ENV_ID]["env_kwargs"]]


@pytest.mark.parametrize("kwargs", _shipped_env_kwargs(), ids=["config.yml", "run_card.json"])
def test_shipped_env_kwargs_make_the_env_and_round_trip(kwargs: dict) -> None:
    env = gym.make(ENV_ID, **kwargs)
    # written by an earlier to_dict: today's writes the same values plus the fields added since,
    # at their defaults
    assert _restricted(env.unwrapped.config.to_dict(), kwargs) == kwargs
    assert EnvConfig.from_dict(env.unwrapped.config.to_dict()) == env.unwrapped.config
    assert gym.make(ENV_ID, **OmegaConf.create(kwargs)).unwrapped.config == env.unwrapped.config
    u = UniformAbsolute(-math.pi, math.pi)
    assert env.unwrapped.config.task == SetpointTask(q0=(u, u), qd=(u, u))


@pytest.mark.parametrize("path", sorted((AGENTS / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_experiment_files_env_kwargs_make_the_env(path: Path) -> None:
    kwargs = yaml.safe_load(path.read_text())[ENV_ID]["env_kwargs"]
    config = gym.make(ENV_ID, **kwargs).unwrapped.config
    assert EnvConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict()))) == config
    assert config.divergence_penalty == kwargs["divergence_penalty"]


@pytest.mark.parametrize("name", sorted(BUILTIN_SCENARIOS))
def test_scenario_plain_data_makes_the_scenarios_env(name: str) -> None:
    scenario = BUILTIN_SCENARIOS[name]
    env_data = yaml.safe_load(yaml.safe_dump(scenario.to_dict()))["env"]
    assert gym.make(ENV_ID, **env_data).unwrapped.config == scenario.config
    assert gym.make(ENV_ID, **scenario.env_kwargs()).unwrapped.config == scenario.config


# --------------------------------------------------------------------------- baselines.make

CUSTOM = {"dt": 0.02, "max_torque": [50.0, 40.0], "params": {"m1": 2.0}}
CUSTOM_CONFIG = EnvConfig.from_dict(CUSTOM)


def _gym_env() -> gym.Env:
    return gym.make(ENV_ID, **CUSTOM)


ENVS = {
    "EnvConfig": lambda: CUSTOM_CONFIG,
    "plain data": lambda: dict(CUSTOM),
    "DictConfig": lambda: OmegaConf.create(CUSTOM),
    "gym.make": _gym_env,
    "wrapped env": lambda: RecordEpisodeStatistics(_gym_env()),
    "native vector env": lambda: gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **CUSTOM
    ),
    "wrapped vector env": lambda: VectorRecordEpisodeStatistics(TwoLinkArmVectorEnv(2, **CUSTOM)),
    "SyncVectorEnv": lambda: gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", **CUSTOM),
    "wrapped SyncVectorEnv": lambda: VectorRecordEpisodeStatistics(
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", **CUSTOM)
    ),
    "DummyVecEnv": lambda: DummyVecEnv([_gym_env, _gym_env]),
    "VecNormalize(DummyVecEnv)": lambda: VecNormalize(DummyVecEnv([_gym_env])),
    "TwoLinkArmVecEnv": lambda: TwoLinkArmVecEnv(2, seed=0, **CUSTOM),
    "VecNormalize(TwoLinkArmVecEnv)": lambda: VecNormalize(TwoLinkArmVecEnv(2, **CUSTOM)),
}


@pytest.mark.parametrize("kind", list(ENVS))
def test_baselines_make_takes_every_kind_of_env(kind: str) -> None:
    env = ENVS[kind]()
    assert env_config(env) == CUSTOM_CONFIG
    policy = baselines.make("smc-bl", env)
    assert policy.dt == 0.02
    assert policy.max_torque == (50.0, 40.0)
    assert policy.nominal == ArmParams(m1=2.0)


class _SubprocLike:
    """The public surface of SB3's SubprocVecEnv: sub-envs only through get_attr/env_method."""

    def get_attr(self, name: str, indices: object = None) -> list:
        if name != "config":
            raise AttributeError(name)
        return [CUSTOM_CONFIG] * (2 if indices is None else len(indices))

    def env_method(self, *args: object, **kwargs: object) -> list:
        raise NotImplementedError


def test_baselines_make_reads_an_sb3_vecenv_through_get_attr() -> None:
    assert env_config(_SubprocLike()) == CUSTOM_CONFIG


@pytest.mark.parametrize(
    "env",
    [3, "TwoLinkArm-v0", DummyVecEnv([lambda: gym.make("CartPole-v1")])],
    ids=["int", "str", "other VecEnv"],
)
def test_baselines_make_refuses_what_is_not_a_two_link_arm(env: object) -> None:
    with pytest.raises(TypeError, match="env must be a TwoLinkArm env or vector env"):
        baselines.make("pid", env)


def test_baselines_make_names_the_bad_key_of_plain_data() -> None:
    with pytest.raises(ValueError, match=r"unknown env key\(s\) \['max_torq'\]"):
        baselines.make("pid", {"max_torq": 5.0})
