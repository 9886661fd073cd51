"""Every bad input gets a ValueError/TypeError naming it, and no setting overflows the observation.

Regression tests for the env side of issue 16: seeds, actions of the wrong kind, settings that
used to make observations ±inf, scenario values that used to fail only when the env was built, and
rejected calls that used to change the env.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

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
from two_link_env.kernel import MAX_STATE_ANGLE
from two_link_env.scenarios import ScenarioError, load_scenario
from two_link_env.vector import TwoLinkArmVectorEnv


def run(env: TwoLinkArmEnv, steps: int, seed: int = 0, action=(1.0, 1.0)) -> dict:
    """Step ``env`` with a constant action; collect observations, rewards and divergence flags."""
    obs, _ = env.reset(seed=seed)
    observations, rewards, diverged = [obs], [], []
    for _ in range(steps):
        obs, reward, terminated, _, info = env.step(np.asarray(action, dtype=np.float32))
        observations.append(obs)
        rewards.append(reward)
        diverged.append(terminated)
        assert bool(info["diverged"]) == terminated
    return {"obs": np.array(observations), "reward": np.array(rewards), "diverged": diverged}


# --------------------------------------------------------------------------- seeds


@pytest.mark.parametrize(
    ("seed", "error"),
    [(-1, ValueError), ("7", TypeError), (1.5, TypeError), (True, TypeError), ([3], TypeError)],
)
def test_bad_seeds_of_the_single_env_name_the_seed(seed, error) -> None:
    env = TwoLinkArmEnv()
    with pytest.raises(error, match=r"seed must be None or an int >= 0"):
        env.reset(seed=seed)


@pytest.mark.parametrize(
    ("seed", "error"),
    [
        (-1, ValueError),
        ("7", TypeError),
        (1.5, TypeError),
        (True, TypeError),
        ([0, -2], ValueError),
        ([0, "1"], TypeError),
        ([False, 1], TypeError),
    ],
)
def test_bad_seeds_of_the_vector_env_name_the_seed(seed, error) -> None:
    envs = TwoLinkArmVectorEnv(2)
    with pytest.raises(error, match=r"seed(\[\d\])? must be None or an int >= 0"):
        envs.reset(seed=seed)


def test_numpy_integer_seeds_are_seeds() -> None:
    a, b = TwoLinkArmEnv(task="random"), TwoLinkArmEnv(task="random")
    np.testing.assert_array_equal(a.reset(seed=np.int64(3))[0], b.reset(seed=3)[0])
    envs = TwoLinkArmVectorEnv(2, task="random")
    assert envs.reset(seed=np.uint32(3))[0][0].tolist() == b.reset(seed=3)[0].tolist()


# --------------------------------------------------------------------------- actions

BAD_KINDS = [
    np.array(["0.5", "0.5"]),
    np.array([b"0.5", b"0.5"]),
    np.array([0.5 + 0j, 0.5]),
    np.array([0.5, 0.5], dtype=object),
    np.array([True, False]),
]


@pytest.mark.parametrize("action", BAD_KINDS, ids=lambda a: str(a.dtype))
def test_actions_of_the_wrong_kind_are_type_errors_naming_the_dtype(action) -> None:
    env = TwoLinkArmEnv()
    env.reset(seed=0)
    with pytest.raises(TypeError, match=rf"action must be a numeric array .*dtype {action.dtype}"):
        env.step(action)
    envs = TwoLinkArmVectorEnv(3)
    envs.reset(seed=0)
    with pytest.raises(TypeError, match=rf"actions must be a numeric array .*dtype {action.dtype}"):
        envs.step(np.stack([action] * 3))


@pytest.mark.parametrize("action", [["0.5", "0.5"], [0.5, 1j], [[0.5], [0.5, 0.5]]])
def test_sequences_that_numpy_would_convert_are_refused(action) -> None:
    env = TwoLinkArmEnv()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action must be a numeric array"):
        env.step(action)


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.int8, np.uint8, np.int64])
def test_real_dtypes_step_like_float64(dtype) -> None:
    env, ref = TwoLinkArmEnv(), TwoLinkArmEnv()
    env.reset(seed=0)
    ref.reset(seed=0)
    a = np.array([1, 0], dtype=dtype)
    np.testing.assert_array_equal(env.step(a)[0], ref.step(a.astype(np.float64))[0])
    envs, vref = TwoLinkArmVectorEnv(2), TwoLinkArmVectorEnv(2)
    envs.reset(seed=0)
    vref.reset(seed=0)
    np.testing.assert_array_equal(
        envs.step(np.stack([a, a]))[0], vref.step(np.stack([a, a]).astype(np.float64))[0]
    )


@pytest.mark.skipif(np.finfo(np.longdouble).max <= 1e308, reason="long double is double here")
def test_long_double_actions_beyond_float64_are_not_finite() -> None:
    big = np.array([np.finfo(np.longdouble).max, 0.0], dtype=np.longdouble)
    envs = TwoLinkArmVectorEnv(1)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be finite"):
        envs.step(big[None])


# --------------------------------------------------------------------------- numeric ranges


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (
            lambda: {"max_speed": 1e300, "params": ArmParams(m1=0.01, m2=0.01), "dt": 0.1},
            ValueError,
            r"max_speed must be > 0 and <= 1e\+06 rad/s, got 1e\+300",
        ),
        (
            lambda: {"observation_noise": 1e300},
            ValueError,
            r"observation_noise\[0\] must be within \[0, ",
        ),
        (lambda: {"observation_noise": (0.0, 1e7)}, ValueError, r"observation_noise\[1\] .* rad/s"),
        (
            lambda: {"task": TrackingTask(frequency=1e20)},
            ValueError,
            r"frequency\[0\] must be within \[0, 1000\] Hz",
        ),
        (
            lambda: {"task": SetpointTask(move_time=1e-300)},
            ValueError,
            r"move_time must be 0 .* 0\.001 s",
        ),
        (
            lambda: {"task": SetpointTask(dq0=(0.0, 1e300))},
            ValueError,
            r"dq0\[1\] must be within ±1e\+06",
        ),
        (
            lambda: {"task": TrackingTask(phase=1e300)},
            ValueError,
            r"phase\[0\] must be within ±1e\+06 rad",
        ),
        (lambda: {"dt": 5e-324}, ValueError, r"dt must be within \[1e-06, 1\] s"),
        (lambda: {"dt": 1e300}, ValueError, r"dt must be within \[1e-06, 1\] s"),
        (lambda: {"substeps": 10**19}, ValueError, r"substeps must be an int in \[1, 1000\]"),
        (
            lambda: {"reward_velocity_weight": 1e300},
            ValueError,
            r"reward_velocity_weight .* \[0, 1e\+06\]",
        ),
        (
            lambda: {"divergence_penalty": math.inf},
            ValueError,
            "divergence_penalty: expected a finite number, got inf",
        ),
        (
            lambda: {
                "params": ArmParams(m1=10.0),
                "randomization": ParamRandomization(m1=UniformScale(0.5, 1e308)),
            },
            ValueError,
            r"randomization\.m1 = UniformScale\(0\.5, 1e\+308\) of the nominal 10",
        ),
    ],
)
def test_settings_that_overflowed_the_observation_are_refused(make, error, match) -> None:
    with pytest.raises(error, match=match):
        TwoLinkArmEnv(**make())
    with pytest.raises(error, match=match):
        TwoLinkArmVectorEnv(2, **make())


@pytest.mark.parametrize(
    "make",
    [
        lambda: Sinusoid(frequency=-1.0),
        lambda: Sinusoid(frequency=UniformAbsolute(-1.0, 1.0)),
        lambda: TrackingTask(frequency=(0.2, UniformAbsolute(-0.1, 0.3))),
        lambda: Step(time=UniformAbsolute(-1.0, 1.0)),
        lambda: Impulse(time=UniformAbsolute(-0.5, 0.5)),
        lambda: BandLimitedNoise(std=UniformAbsolute(-1.0, 1.0)),
        lambda: UniformAbsolute(-1e308, 1e308),
    ],
)
def test_values_that_could_only_fail_when_sampled_are_refused_at_construction(make) -> None:
    """These used to pass construction and raise at some reset (or draw inf)."""
    with pytest.raises(ValueError, match=r"must be >= 0|must be within \[0, |finite width"):
        make()


def test_reset_option_speeds_are_bounded() -> None:
    env = TwoLinkArmEnv()
    with pytest.raises(ValueError, match=r"options\['dq0'\]\[0\] must be within ±1e\+06 rad/s"):
        env.reset(seed=0, options={"dq0": (1e300, 0.0)})


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_speed": 1e6, "params": ArmParams(m1=0.01, m2=0.01, l1=0.1, l2=0.1), "dt": 0.1},
        {"max_speed": 1e6, "params": ArmParams(m1=1e-6, m2=1e-6), "dt": 1.0, "max_torque": 1e6},
        {"observation_noise": (1e6, 1e6)},
        {"task": TrackingTask(amplitude=1e6, center=1e6, frequency=1e3, phase=1e6)},
        {"task": SetpointTask(q0=(-1e6, 1e6), qd=(1e6, -1e6), dq0=(1e6, -1e6), move_time=1e-3)},
        {
            "reward_tracking_weight": 1e6,
            "reward_velocity_weight": 1e6,
            "reward_control_weight": 1e6,
            "divergence_penalty": 1e6,
            "task": TrackingTask(amplitude=1e6, frequency=1e3),
        },
        {"disturbance": Sinusoid(amplitude=1e300, frequency=1e300), "dt": 1.0},
        {"params": ArmParams(m1=1e-300, m2=1e300, l1=1e300, l2=1e-300, friction=1e300)},
    ],
)
def test_settings_at_their_limits_keep_observations_and_rewards_finite(kwargs) -> None:
    result = run(TwoLinkArmEnv(**kwargs), steps=300)
    assert np.isfinite(result["obs"]).all()
    assert np.abs(result["obs"]).max() < 1e20  # far inside float32 (3.4e38)
    assert np.isfinite(result["reward"]).all()


def test_an_arm_spinning_past_the_angle_limit_diverges_with_finite_observations() -> None:
    """A straight arm without gravity spins freely at 9e5 rad/s: 9e5 rad per 1 s step."""
    env = TwoLinkArmEnv(max_speed=1e6, dt=1.0, params=ArmParams(g=0.0))
    env.reset(seed=0, options={"q0": (0.0, 0.0), "dq0": (9e5, 0.0)})
    steps = 0
    for steps in range(1, 201):  # noqa: B007  (the count is checked below)
        obs, _, terminated, _, info = env.step(np.zeros(2))
        assert np.isfinite(obs).all()
        if terminated:
            break
    assert steps == 112  # 111 steps reach 0.999e8 rad, the 112th would pass MAX_STATE_ANGLE
    assert info["diverged"]
    assert abs(info["q"][0]) <= MAX_STATE_ANGLE


# --------------------------------------------------------------------------- scenarios


@pytest.mark.parametrize(
    ("env_section", "where"),
    [
        ("disturbance: [{kind: sinusoid, frequency: -1.0}]", r"\.disturbance\[0\]: frequency"),
        ("disturbance: {kind: sinusoid, frequency: {uniform_absolute: [-1, 1]}}", "frequency"),
        ("task: {kind: tracking, frequency: [-0.5, 0.3]}", r"\.task: frequency\[0\]"),
        ("task: {kind: setpoint, move_time: 1.0e-300}", r"\.task: move_time"),
        ("max_speed: 1.0e+300", ": max_speed must be"),
    ],
)
def test_scenario_values_the_env_rejects_are_rejected_when_loaded(
    tmp_path, env_section: str, where: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\nenv:\n{textwrap.indent(env_section, '  ')}\n")
    with pytest.raises(ScenarioError, match=rf"bad\.yaml: env.*{where}"):
        load_scenario(path)


# --------------------------------------------------------------------------- rejected calls


def _twins(**kwargs):
    kw = {
        "task": "random",
        "observation_noise": (0.01, 0.02),
        "randomization": ParamRandomization(m2=UniformScale(0.5, 2.0)),
        **kwargs,
    }
    return TwoLinkArmEnv(**kw), TwoLinkArmEnv(**kw)


def _assert_same_future(env: TwoLinkArmEnv, twin: TwoLinkArmEnv, steps: int = 20) -> None:
    rng = np.random.default_rng(0)
    for _ in range(steps):
        a = rng.uniform(-1, 1, 2)
        o1, r1, t1, _, i1 = env.step(a)
        o2, r2, t2, _, i2 = twin.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, t1) == (r2, t2)
        np.testing.assert_array_equal(i1["q"], i2["q"])
    np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])


@pytest.mark.parametrize(
    "bad_call",
    [
        lambda e: e.step(np.array(["0.5", "0.5"])),
        lambda e: e.step(np.array([np.nan, 0.0])),
        lambda e: e.step(np.zeros(3)),
        lambda e: e.reset(seed=-1),
        lambda e: e.reset(seed="3"),
        lambda e: e.reset(seed=4, options={"dq0": (1e300, 0.0)}),
        lambda e: e.reset(seed=4, options={"params": {"m1": -1.0}}),
        lambda e: e.reset(seed=4, options={"params": {"coulomb": [1.0, 0.0]}}),  # frictionless env
    ],
)
def test_a_rejected_call_leaves_the_single_env_as_it_was(bad_call) -> None:
    env, twin = _twins()
    env.reset(seed=1)
    twin.reset(seed=1)
    for _ in range(5):
        env.step(np.full(2, 0.3))
        twin.step(np.full(2, 0.3))
    with pytest.raises((TypeError, ValueError)):
        bad_call(env)
    _assert_same_future(env, twin)


@pytest.mark.parametrize(
    "bad_call",
    [
        lambda e: e.step(np.full((3, 2), "0.5")),
        lambda e: e.step(np.array([[0.0, 0.0], [np.inf, 0.0], [0.0, 0.0]])),
        lambda e: e.reset(seed=-1),
        lambda e: e.reset(seed=[0, 1, "2"]),
        lambda e: e.reset(options={"qd": [["0.5", "0.1"]] * 3}),
        lambda e: e.reset(options={"dq0": (1e300, 0.0)}),
        lambda e: e.reset(seed=5, options={"params": [{"m1": 1.0}, {"m1": 2.0}, {"m1": -1.0}]}),
        lambda e: e.reset(seed=5, options={"params": [{}, {"coulomb": [0.0, 2.0]}, {}]}),
    ],
)
def test_a_rejected_call_leaves_the_vector_env_as_it_was(bad_call) -> None:
    kw = {"task": "random", "observation_noise": 0.01, "max_episode_steps": 7}
    envs, twin = TwoLinkArmVectorEnv(3, **kw), TwoLinkArmVectorEnv(3, **kw)
    envs.reset(seed=1)
    twin.reset(seed=1)
    for _ in range(9):  # past an autoreset
        envs.step(np.full((3, 2), 0.3))
        twin.step(np.full((3, 2), 0.3))
    with pytest.raises((TypeError, ValueError)):
        bad_call(envs)
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, (3, 2))
        r1, r2 = envs.step(a), twin.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(envs.reset()[0], twin.reset()[0])


def test_a_rejected_first_reset_draws_no_base_seed() -> None:
    envs = TwoLinkArmVectorEnv(2)
    with pytest.raises(ValueError, match=r"options\['qd'\]"):
        envs.reset(options={"qd": (np.nan, 0.0)})
    assert envs.base_seed is None
    assert envs.np_random_seed == (None, None)
