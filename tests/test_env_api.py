"""The Gymnasium contract of TwoLinkArm-v0 and its bad-input errors."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

import two_link_env
from two_link_env import (
    ArmParams,
    BandLimitedNoise,
    Impulse,
    ParamRandomization,
    SetpointTask,
    Sinusoid,
    Step,
    TrackingTask,
    UniformAbsolute,
    UniformScale,
)
from two_link_env.env import TwoLinkArmEnv
from two_link_env.observation import OBS_DIM
from two_link_env.plant_info import PARAMS_INFO_KEYS, params_from_info

INFO_KEYS = {
    "t", "q", "dq", "qd", "dqd", "ddqd", "tau", "tau_cmd", "tau_dist",
    "reward_tracking", "reward_velocity", "reward_control", "reward_divergence", "reward_limit",
    "diverged", "contact",
    "params_m1", "params_m2", "params_l1", "params_l2", "params_g", "params_friction1",
    "params_friction2", "params_coulomb1", "params_coulomb2", "params_lc1", "params_lc2",
    "params_I1", "params_I2",
}  # fmt: skip

RANDOM_KWARGS = {
    "task": "random",
    "randomization": ParamRandomization(
        m1=UniformScale(0.5, 2.0), m2=UniformAbsolute(0.5, 3.0), friction=UniformAbsolute(0, 0.2)
    ),
    "disturbance": (
        Sinusoid(amplitude=1.0, frequency=0.5, phase=UniformAbsolute(0, 2 * math.pi)),
        BandLimitedNoise(std=0.5, cutoff=3.0),
    ),
    "observation_noise": (1e-3, 1e-2),
}


def rollout(env: gym.Env, seed: int, steps: int, action_seed: int = 0) -> dict[str, np.ndarray]:
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = {"obs": [obs], "rew": [], "q": [info["q"]], "dist": [], "tau": []}
    for _ in range(steps):
        obs, rew, term, _trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out["obs"].append(obs)
        out["rew"].append(rew)
        out["q"].append(info["q"])
        out["dist"].append(info["tau_dist"])
        out["tau"].append(info["tau"])
        assert not term
    return {k: np.array(v) for k, v in out.items()}


def test_gym_make_wraps_time_limit_of_ten_seconds() -> None:
    env = gym.make("TwoLinkArm-v0")
    assert env.spec is not None
    assert env.spec.max_episode_steps == 1000
    wrapper = env
    found = False
    while isinstance(wrapper, gym.Wrapper):
        found |= isinstance(wrapper, TimeLimit)
        wrapper = wrapper.env
    assert found
    assert isinstance(env.unwrapped, TwoLinkArmEnv)
    assert env.unwrapped.dt * env.spec.max_episode_steps == pytest.approx(10.0)
    env.reset(seed=0)
    for k in range(1000):
        _, _, term, trunc, _ = env.step(np.zeros(2, np.float32))
        assert not term
        assert trunc == (k == 999)


def test_module_prefix_form() -> None:
    env = gym.make("two_link_env:TwoLinkArm-v0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (OBS_DIM,)


@pytest.mark.parametrize("kwargs", [{}, RANDOM_KWARGS, {"task": "tracking"}])
def test_gymnasium_check_env_passes_with_warnings_as_errors(kwargs: dict) -> None:
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(TwoLinkArmEnv(**kwargs), skip_render_check=True)


def test_sb3_check_env_passes_with_warnings_as_errors() -> None:
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(TwoLinkArmEnv(**RANDOM_KWARGS), warn=True)


def test_spaces_and_dtypes() -> None:
    env = gym.make("TwoLinkArm-v0", **RANDOM_KWARGS)
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    obs, info = env.reset(seed=3)
    assert set(info) == INFO_KEYS
    for _ in range(200):
        assert obs.dtype == np.float32
        assert obs in env.observation_space
        obs, rew, term, trunc, info = env.step(env.action_space.sample())
        assert type(rew) is float
        assert type(term) is bool
        assert type(trunc) is bool
        assert set(info) == INFO_KEYS


def test_same_seed_bit_identical_different_seed_differs() -> None:
    a = rollout(gym.make("TwoLinkArm-v0", **RANDOM_KWARGS), seed=7, steps=300)
    b = rollout(gym.make("TwoLinkArm-v0", **RANDOM_KWARGS), seed=7, steps=300)
    c = rollout(gym.make("TwoLinkArm-v0", **RANDOM_KWARGS), seed=8, steps=300)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["obs"][0], c["obs"][0])
    assert not np.array_equal(a["dist"], c["dist"])


def test_reset_without_seed_continues_the_seeded_stream() -> None:
    env1, env2 = TwoLinkArmEnv(task="random"), TwoLinkArmEnv(task="random")
    env1.reset(seed=11)
    env2.reset(seed=11)
    for _ in range(3):
        o1, _ = env1.reset()
        o2, _ = env2.reset()
        np.testing.assert_array_equal(o1, o2)


def test_thesis_task_is_the_default() -> None:
    env = TwoLinkArmEnv()
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["q"], [-math.pi / 2, math.pi / 2])
    np.testing.assert_array_equal(info["qd"], [math.pi / 2, -math.pi / 2])
    np.testing.assert_allclose(obs[14:16], [-math.pi, math.pi], rtol=1e-7)


def test_reset_options_set_state_target_and_params_exactly() -> None:
    env = TwoLinkArmEnv(randomization=ParamRandomization(m1=UniformScale(0.5, 2.0)))
    heavy = ArmParams(m1=10.0, m2=10.0)
    _obs, info = env.reset(
        seed=0, options={"q0": (0.1, 0.2), "dq0": (0.3, -0.4), "qd": (1.0, -1.0), "params": heavy}
    )
    np.testing.assert_array_equal(info["q"], [0.1, 0.2])
    np.testing.assert_array_equal(info["dq"], [0.3, -0.4])
    np.testing.assert_array_equal(info["qd"], [1.0, -1.0])
    assert info["params_m1"] == 10.0
    assert env.plant_params == heavy
    _, info = env.reset(options={"params": params_from_info(info)})
    assert env.plant_params == heavy
    with pytest.raises(ValueError, match=r"options\['params'\] has Coulomb friction \[0.5, 0.2\]"):
        env.reset(options={"params": {"m2": 3.0, "coulomb": [0.5, 0.2]}})  # not simulated here
    rough = TwoLinkArmEnv(params=ArmParams(coulomb=(0.1, 0.1)))
    _, info = rough.reset(options={"params": {"m2": 3.0, "coulomb": [0.5, 0.2]}})
    assert (info["params_m2"], info["params_coulomb1"], info["params_coulomb2"]) == (3.0, 0.5, 0.2)


@pytest.mark.parametrize(
    "plant",
    [
        ArmParams(),
        ArmParams(m1=2.0, l2=0.7, g=0.0, friction=(0.1, 0.2), coulomb=(1.0, 0.5)),
        ArmParams(lc1=0.4, lc2=0.3, I1=0.05, I2=0.02),
    ],
)
def test_params_from_info_gives_the_episodes_plant_back(plant: ArmParams) -> None:
    env = TwoLinkArmEnv(params=plant)
    _, info = env.reset(seed=0)
    assert params_from_info(info) == plant
    info = env.step(np.zeros(2, np.float32))[4]
    assert params_from_info(info) == plant
    # the centre of mass in use is reported; at the link's end it is the point-mass default
    assert info["params_lc1"] == plant.com1
    assert params_from_info({**info, "params_lc1": np.float64(plant.l1)}).lc1 is None


def test_applied_torque_is_clipped_and_scaled() -> None:
    env = TwoLinkArmEnv(max_torque=(50.0, 20.0))
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([3.0, -0.5], np.float32))
    np.testing.assert_allclose(info["tau"], [50.0, -10.0])
    assert info["reward_control"] == pytest.approx(-0.01 * (1.0 + 0.25))


def test_reward_terms_sum_and_use_post_step_state() -> None:
    env = TwoLinkArmEnv(reward_tracking_weight=2.0, reward_velocity_weight=0.5)
    env.reset(seed=0)
    obs, rew, _, _, info = env.step(np.array([0.3, 0.1], np.float32))
    e = info["q"] - info["qd"]
    de = info["dq"] - info["dqd"]
    assert info["reward_tracking"] == pytest.approx(-2.0 * np.linalg.norm(e), rel=1e-12)
    assert info["reward_velocity"] == pytest.approx(-0.5 * float(de @ de), rel=1e-12)
    parts = ("reward_tracking", "reward_velocity", "reward_control", "reward_divergence")
    assert rew == pytest.approx(sum(info[k] for k in parts), rel=1e-12)
    np.testing.assert_allclose(obs[14:16], e, rtol=1e-6)


@pytest.mark.parametrize(
    "disturbance",
    [
        Sinusoid(amplitude=(2.0, 2.0), frequency=1.0),
        Step(amplitude=(1.0, -1.0), time=0.05),
        Impulse(amplitude=30.0, time=0.1, duration=0.02),
        BandLimitedNoise(std=1.0, cutoff=5.0),
    ],
)
def test_each_disturbance_kind_changes_the_trajectory_and_is_reported(disturbance) -> None:
    base = rollout(TwoLinkArmEnv(), seed=0, steps=100)
    dist = rollout(TwoLinkArmEnv(disturbance=disturbance), seed=0, steps=100)
    assert np.abs(dist["q"][-1] - base["q"][-1]).max() > 1e-4
    assert np.abs(dist["dist"]).max() > 0.1
    np.testing.assert_array_equal(base["dist"], 0.0)


def test_disturbance_values_follow_their_definitions() -> None:
    env = TwoLinkArmEnv(
        disturbance=(
            Sinusoid(amplitude=(2.0, 0.0), frequency=1.0),
            Step(amplitude=(0.0, 1.5), time=0.5),
            Impulse(amplitude=(10.0, 0.0), time=0.2, duration=0.03),
        )
    )
    env.reset(seed=0)
    for k in range(100):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        t = k * 0.01  # held from the start of the period
        expect1 = 2.0 * math.sin(2 * math.pi * t) + (10.0 if 0.2 <= t < 0.23 else 0.0)
        expect2 = 1.5 if t >= 0.5 else 0.0
        np.testing.assert_allclose(info["tau_dist"], [expect1, expect2], atol=1e-12)


def test_band_limited_noise_has_the_requested_std() -> None:
    env = TwoLinkArmEnv(disturbance=BandLimitedNoise(std=(0.5, 2.0), cutoff=5.0, n_components=64))
    stds = []
    for seed in range(5):
        env.reset(seed=seed)
        d = np.array([env.step(np.zeros(2, np.float32))[4]["tau_dist"] for _ in range(1000)])
        stds.append(d.std(0))
    np.testing.assert_allclose(np.mean(stds, 0), [0.5, 2.0], rtol=0.15)


def test_tracking_task_reference_and_derivatives() -> None:
    env = TwoLinkArmEnv(task=TrackingTask(amplitude=(0.5, 0.3), frequency=(0.5, 1.0)))
    env.reset(seed=0)
    qd, dqd = [], []
    for _ in range(200):
        info = env.step(np.zeros(2, np.float32))[4]
        qd.append(info["qd"])
        dqd.append(info["dqd"])
    t = 0.01 * np.arange(1, 201)
    np.testing.assert_allclose(np.array(qd)[:, 0], 0.5 * np.sin(np.pi * t), atol=1e-12)
    np.testing.assert_allclose(
        np.array(dqd)[:, 1], 0.3 * 2 * np.pi * np.cos(2 * np.pi * t), atol=1e-12
    )


def test_minimum_jerk_reference_is_smooth_and_arrives() -> None:
    from two_link_env.tasks import SetpointTask, reference

    task = SetpointTask(q0=(0.0, 0.0), qd=(1.0, -2.0), move_time=2.0)
    _, ref = task.sample(np.random.default_rng(0))
    ts = np.linspace(0, 3, 3001)
    r = np.array([reference(ref, t) for t in ts])
    np.testing.assert_allclose(r[-1, :2], [1.0, -2.0])
    np.testing.assert_allclose(r[0, :2], [0.0, 0.0])
    np.testing.assert_allclose(np.gradient(r[:, 0], ts), r[:, 2], atol=2e-3)
    np.testing.assert_allclose(np.gradient(r[:, 2], ts), r[:, 4], atol=2e-2)


def test_divergence_terminates_with_flag_and_finite_observation() -> None:
    env = TwoLinkArmEnv(max_speed=5.0, max_torque=500.0)
    env.reset(seed=0)
    for _ in range(200):
        obs, _rew, term, _, info = env.step(np.ones(2, np.float32))
        assert np.isfinite(obs).all()
        if term:
            break
    assert term
    assert info["diverged"]
    assert info["reward_divergence"] == -100.0
    assert np.abs(info["dq"]).max() <= 5.0


def test_rgb_array_render() -> None:
    env = gym.make("TwoLinkArm-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.5, -0.5], np.float32))
    frame = env.render()
    assert frame.shape == (500, 500, 3)
    assert frame.dtype == np.uint8
    assert frame.min() < 100  # the arm is drawn
    env.close()


def test_observation_noise_perturbs_measurements_only() -> None:
    clean = rollout(TwoLinkArmEnv(), seed=0, steps=50)
    noisy = rollout(TwoLinkArmEnv(observation_noise=(0.01, 0.1)), seed=0, steps=50)
    np.testing.assert_array_equal(clean["q"], noisy["q"])  # same actions, same true state
    diff = noisy["obs"][:, 4:6] - clean["obs"][:, 4:6]
    assert 0.005 < diff.std() < 0.02


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"dt": 0.0}, ValueError, r"dt must be within \[1e-06, 1\] s, got 0"),
        ({"dt": -0.01}, ValueError, r"dt must be within \[1e-06, 1\] s"),
        ({"substeps": 0}, ValueError, r"substeps must be an int in \[1, 1000\]"),
        ({"substeps": 1.5}, TypeError, r"substeps: expected an int in \[1, 1000\] or 'auto'"),
        ({"max_torque": (10.0, 0.0)}, ValueError, r"max_torque\[1\] must be > 0"),
        ({"params": {"m1": -1.0}}, ValueError, "params: m1 must be > 0"),
        (
            {"task": "juggle"},
            ValueError,
            r"task: expected one of \['thesis', 'random', 'tracking'\]",
        ),
        ({"task": 3}, TypeError, "task: expected a task name"),
        ({"disturbance": "wind"}, TypeError, "disturbance: expected null, a disturbance"),
        ({"disturbance": {"kind": "gust"}}, ValueError, "disturbance: unknown kind 'gust'"),
        ({"observation_noise": -0.1}, ValueError, r"observation_noise\[0\] must be within \[0, "),
        ({"render_mode": "ascii"}, ValueError, "render_mode must be None or one of"),
        ({"randomization": 5}, TypeError, "randomization: expected a mapping, got 5"),
        (
            {"reward_tracking_weight": -1.0},
            ValueError,
            r"reward_tracking_weight must be within \[0, 1e\+06\]",
        ),
    ],
)
def test_bad_constructor_arguments_raise(kwargs: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        TwoLinkArmEnv(**kwargs)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: UniformAbsolute(2.0, 1.0), "low <= high"),
        (lambda: UniformScale(1.5, 0.5), "low <= high"),
        (lambda: Impulse(duration=0.0), "duration must be > 0"),
        (lambda: BandLimitedNoise(n_components=0), "n_components must be >= 1"),
        (lambda: Sinusoid(amplitude=(1.0, 2.0, 3.0)), "amplitude must be a number"),
        (lambda: ParamRandomization(m1="x"), "m1 must be a real number"),
        (lambda: SetpointTask(qd=(0.0, -2e6)), r"qd\[1\] must be within ±1e\+06 rad"),
        (
            lambda: SetpointTask(q0=UniformAbsolute(-1e7, 0.0)),
            r"q0\[0\] must be within ±1e\+06 rad, got -1e\+07",
        ),
        (lambda: TrackingTask(center=(3e6, 0.0)), r"center\[0\] must be within ±1e\+06 rad"),
    ],
)
def test_bad_specs_raise(make, match: str) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        make()


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"q0": (0.0, 0.0, 0.0)}, "reset option 'q0' must be a pair"),
        ({"qd": (np.nan, 0.0)}, r"options\['qd'\]\[0\] must be finite"),
        ({"q0": (1e200, 0.0)}, r"options\['q0'\]\[0\] must be within ±1e\+06 rad, got 1e\+200"),
        ({"dq0": 1.0}, "reset option 'dq0' must be a pair"),
        ({"target": (0.0, 0.0)}, r"unknown reset option\(s\) \['target'\]"),
        ({"params": {"m3": 1.0}}, "unknown ArmParams key"),
    ],
)
def test_bad_reset_options_raise(options: dict, match: str) -> None:
    env = TwoLinkArmEnv()
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_bad_actions_raise_and_leave_state_untouched() -> None:
    env = TwoLinkArmEnv(observation_noise=0.01)
    _, _info0 = env.reset(seed=0)
    for bad in (np.array([np.nan, 0.0]), np.array([0.0, np.inf])):
        with pytest.raises(ValueError, match="action must be finite"):
            env.step(bad)
    with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(TypeError, match=r"action must be a numeric array of shape \(2,\)"):
        env.step(["left", "right"])
    with pytest.raises(TypeError, match=r"action must be a numeric array of shape \(2,\)"):
        env.step(np.array(["a", "b"]))
    env2 = TwoLinkArmEnv(observation_noise=0.01)
    env2.reset(seed=0)
    o1 = env.step(np.zeros(2))[0]
    o2 = env2.step(np.zeros(2))[0]
    np.testing.assert_array_equal(o1, o2)


def test_step_before_reset_raises() -> None:
    with pytest.raises(RuntimeError, match="reset"):
        TwoLinkArmEnv().step(np.zeros(2))


def test_env_package_exports() -> None:
    assert two_link_env.ENV_ID == "TwoLinkArm-v0"
    assert two_link_env.MAX_EPISODE_STEPS == 1000


def test_human_render_opens_a_window_on_a_dummy_display() -> None:
    env = gym.make("TwoLinkArm-v0", render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    env.step(np.zeros(2, np.float32))
    env.close()


def test_render_without_mode_warns() -> None:
    env = TwoLinkArmEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


@pytest.mark.parametrize("onset", [0.05, 0.14, 0.2, 0.23, 1.0, 3.37])
def test_impulse_lasts_exactly_its_duration_whatever_the_rounding(onset: float) -> None:
    env = TwoLinkArmEnv(disturbance=Impulse(amplitude=(20.0, 0.0), time=onset, duration=0.01))
    env.reset(seed=0)
    active = [env.step(np.zeros(2, np.float32))[4]["tau_dist"][0] != 0 for _ in range(400)]
    assert sum(active) == 1


def test_tracking_target_option_moves_the_start_with_the_reference() -> None:
    env = TwoLinkArmEnv(task=TrackingTask(center=0.0, amplitude=0.0))
    obs, info = env.reset(seed=0, options={"qd": (1.0, -1.0)})
    np.testing.assert_array_equal(info["q"], [1.0, -1.0])
    np.testing.assert_array_equal(obs[14:16], [0.0, 0.0])


def test_bad_reset_options_leave_the_generator_untouched() -> None:
    env, ref = TwoLinkArmEnv(task="random"), TwoLinkArmEnv(task="random")
    env.reset(seed=1)
    ref.reset(seed=1)
    with pytest.raises(ValueError, match="must be finite"):
        env.reset(seed=2, options={"q0": (np.nan, 0.0)})
    np.testing.assert_array_equal(env.reset()[0], ref.reset()[0])


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: BandLimitedNoise(std=-1.0), r"std\[0\] must be >= 0"),
        (lambda: Step(time=-5.0), r"time\[0\] must be >= 0"),
        (lambda: Impulse(time=(0.0, -1.0)), r"time\[1\] must be >= 0"),
        (lambda: ParamRandomization(m1=UniformScale(0.0, 1.0)), "m1 must be > 0"),
        (lambda: ParamRandomization(friction=-1.0), "friction must be >= 0"),
        (
            lambda: TwoLinkArmEnv(randomization=ParamRandomization(friction=UniformScale(0.5, 2))),
            "zero nominal friction",
        ),
    ],
)
def test_disturbance_and_randomization_ranges_are_checked(make, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def _assert_numpy_values(info: dict, path: str = "info") -> None:
    for key, value in info.items():
        if isinstance(value, dict):
            _assert_numpy_values(value, f"{path}/{key}")
        else:
            assert isinstance(value, (np.generic, np.ndarray)), (f"{path}/{key}", type(value))
            assert hasattr(value, "dtype"), f"{path}/{key}"


def test_info_values_are_numpy_values_with_a_dtype() -> None:
    """torchrl's default info reader (and other array clients) need a dtype on every value."""
    env = TwoLinkArmEnv(max_speed=1.0)  # diverges within a few steps
    _, info = env.reset(seed=0)
    _assert_numpy_values(info)
    assert {k: type(info[k]) for k in PARAMS_INFO_KEYS} == dict.fromkeys(
        PARAMS_INFO_KEYS, np.float64
    )
    plant = {k: info[k] for k in PARAMS_INFO_KEYS}
    diverged_seen = False
    for _ in range(10):
        _, reward, terminated, _, info = env.step(np.ones(2, np.float32))
        assert type(reward) is float  # SB3's checker wants Python types here
        assert type(terminated) is bool
        _assert_numpy_values(info)
        for key in ("t", "reward_tracking", "reward_velocity", "reward_control"):
            assert type(info[key]) is np.float64, key
        assert type(info["reward_divergence"]) is np.float64
        assert info["diverged"].dtype == np.bool_
        assert info["diverged"].shape == ()
        assert bool(info["diverged"]) is terminated
        assert info["reward_divergence"] == (-100.0 if terminated else 0.0)
        for key in ("q", "dq", "qd", "dqd", "ddqd", "tau", "tau_dist"):
            assert info[key].dtype == np.float64, key
            assert info[key].shape == (2,), key
        assert {k: info[k] for k in PARAMS_INFO_KEYS} == plant  # the episode's plant, each step
        diverged_seen |= terminated
    assert diverged_seen


def test_torchrl_automatic_info_reader_reads_reset_and_step() -> None:
    """torchrl's ``auto_register_info_dict`` takes every info key from reset and step."""
    import torch
    from torchrl.envs import GymEnv

    plant = ArmParams(m2=2.0, lc2=0.5, I2=0.1, coulomb=(0.3, 0.1))
    env = GymEnv("TwoLinkArm-v0", params=plant, max_speed=3.0).auto_register_info_dict()
    first = env.reset()
    rollout = env.rollout(100, policy=lambda td: td.set("action", torch.zeros(2)))  # it falls
    steps = rollout["next"]
    assert set(first.keys()) >= INFO_KEYS
    assert set(steps.keys()) >= INFO_KEYS
    assert params_from_info({k: first[k].numpy() for k in PARAMS_INFO_KEYS}) == plant
    n = rollout.shape[0]
    for key in PARAMS_INFO_KEYS:  # the same plant on every step
        assert (steps[key] == first[key]).all(), key
    assert steps["diverged"].tolist() == [False] * (n - 1) + [True]  # passed 3 rad/s
    assert 10 < n < 100
    torch.testing.assert_close(steps["t"], torch.arange(1, n + 1, dtype=torch.float64) * 0.01)
    assert steps["tau"].shape == (n, 2)


def test_out_columns_are_named_once_and_the_slices_match_the_names() -> None:
    from two_link_env import kernel

    assert kernel.OUT._fields == kernel.OUT_COLUMNS
    assert tuple(kernel.OUT) == tuple(range(len(kernel.OUT_COLUMNS)))
    for key in ("q", "dq", "qd", "dqd", "ddqd", "tau", "tau_dist"):
        columns = kernel.OUT_COLUMNS[getattr(kernel, f"OUT_{key.upper()}")]
        assert columns == (f"{key}1", f"{key}2"), key
    assert kernel.OUT_COLUMNS[kernel.OUT_STATE] == ("q1", "q2", "dq1", "dq2")
    assert kernel.OUT_COLUMNS[kernel.OUT_REWARD][0] == "reward"
