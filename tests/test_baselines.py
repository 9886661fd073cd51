"""The controllers' policy interface, factory, validation and state handling (issue 4)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from baselines import (
    PID,
    THESIS_SMC_GAINS,
    CTCGains,
    DiscreteTimeWarning,
    PIDGains,
    SlidingModeController,
    SMCGains,
    layer_ratio,
)
from two_link_env import ArmParams, EnvConfig, ParamRandomization, UniformScale
from two_link_env.actions import torque_to_action
from two_link_env.dynamics import mass_matrix
from two_link_env.observation import OBS_DIM

NAMES = baselines.available()
PARAMS = [  # mpc-ipopt solves a nonlinear program per step: its runs are in the slow set
    pytest.param(n, marks=pytest.mark.slow) if n == "mpc-ipopt" else n for n in NAMES
]


@pytest.fixture
def env():
    e = gym.make("TwoLinkArm-v0")
    yield e
    e.close()


def _observations(n: int, seed: int = 0) -> np.ndarray:
    """``n`` valid observations from random states of a random-target env."""
    env = gym.make("TwoLinkArm-v0", task="random")
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        obs, _ = env.reset(seed=seed + i, options={"dq0": tuple(rng.uniform(-2, 2, 2))})
        rows.append(obs)
    env.close()
    return np.array(rows)


# -- factory ---------------------------------------------------------------------------------


def test_available_names():
    assert {"pid", "pid-torque", "smc", "smc-bl", "ctc"} <= set(NAMES)
    assert sorted(NAMES) == NAMES
    assert set(baselines.describe()) == set(NAMES)


def test_unknown_name_lists_valid_names(env):
    with pytest.raises(ValueError, match="unknown controller 'lqr'") as info:
        baselines.make("lqr", env)
    for name in NAMES:
        assert repr(name) in str(info.value)


def test_unknown_override_names_allowed_keys(env):
    with pytest.raises(ValueError, match=r"unknown override\(s\) \['phi'\]") as info:
        baselines.make("pid", env, phi=0.1)
    assert "'kp'" in str(info.value)
    assert "'nominal'" in str(info.value)


def test_wrong_gains_type(env):
    with pytest.raises(TypeError, match="gains for 'smc' must be SMCGains"):
        baselines.make("smc", env, gains=PIDGains())
    with pytest.raises(TypeError, match="nominal must be ArmParams"):
        baselines.make("ctc", env, nominal=3.0)
    with pytest.raises(TypeError, match="env must be a TwoLinkArm env"):
        baselines.make("ctc", object())


def test_make_takes_dt_limit_and_nominal_from_config_not_plant():
    nominal = ArmParams(m1=2.0, m2=0.5)
    env = gym.make(
        "TwoLinkArm-v0",
        dt=0.02,
        max_torque=(50.0, 30.0),
        params=nominal,
        randomization=ParamRandomization(m1=UniformScale(2.0, 3.0)),
    )
    env.reset(seed=0)
    assert env.unwrapped.plant_params != nominal  # the episode's plant is randomized
    for name in NAMES:
        policy = baselines.make(name, env)
        assert policy.dt == 0.02
        assert policy.max_torque == (50.0, 30.0)
        assert policy.nominal == nominal
    # The EnvConfig itself is accepted too.
    assert baselines.make("pid", env.unwrapped.config).nominal == nominal


def test_overrides_by_keyword(env):
    heavy = ArmParams(m1=10.0, m2=10.0)
    assert baselines.make("smc", env, nominal=heavy).nominal == heavy
    assert baselines.make("smc", env, nominal=heavy.to_dict()).nominal == heavy
    pid = baselines.make("pid", env, kp=(20.0, 5.0), anti_windup=False)
    assert pid.gains.kp == (20.0, 5.0)
    assert pid.gains.kd == (7.0, 10.0)  # untouched fields keep the defaults
    assert pid.anti_windup is False
    base = PIDGains(kp=1.0, kd=2.0, ki=3.0)
    assert baselines.make("pid-torque", env, gains=base, ki=0.0).gains == dataclasses.replace(
        base, ki=(0.0, 0.0)
    )
    assert baselines.make("pid-torque", env).gravity_compensation is True
    assert baselines.make("pid", env).gravity_compensation is False
    ctc = baselines.make("ctc", env, gains=CTCGains(kp=9.0, kd=6.0))
    assert ctc.gains == CTCGains(kp=(9.0, 9.0), kd=(6.0, 6.0))
    assert baselines.make("smc", env).switching == "sign"
    assert baselines.make("smc-bl", env).switching == "sat"
    assert baselines.make("smc-tanh", env).switching == "tanh"


# -- gains -----------------------------------------------------------------------------------


def test_thesis_defaults():
    assert PIDGains() == PIDGains(kp=(15.0, 15.0), kd=(7.0, 10.0), ki=(10.0, 10.0))
    assert (SMCGains().lam, SMCGains().k) == ((4.0, 4.0), (10.0, 4.0))
    assert THESIS_SMC_GAINS.phi == (0.01, 0.01)


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (PIDGains, {"kp": -1.0}, r"kp\[0\] must be >= 0"),
        (PIDGains, {"kd": (1.0, float("nan"))}, r"kd\[1\] must be finite"),
        (PIDGains, {"tracking_time": 0.0}, r"tracking_time\[0\] must be > 0"),
        (PIDGains, {"ki": (1.0, 2.0, 3.0)}, "ki must be a number or a pair"),
        (SMCGains, {"lam": 0.0}, r"lam\[0\] must be > 0"),
        (SMCGains, {"k": (1.0, -4.0)}, r"k\[1\] must be > 0"),
        (SMCGains, {"phi": -0.1}, r"phi\[0\] must be > 0"),
        (CTCGains, {"kp": -2.0}, r"kp\[0\] must be >= 0"),
    ],
)
def test_gains_are_validated(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_gains_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PIDGains().kp = (1.0, 1.0)  # type: ignore[misc]
    with pytest.raises(TypeError, match=r"kp\[0\] must be a real number"):
        PIDGains(kp=("15", 1.0))


def test_controller_argument_validation():
    with pytest.raises(ValueError, match="dt must be > 0"):
        PID(dt=0.0, max_torque=10.0, nominal=ArmParams())
    with pytest.raises(ValueError, match=r"max_torque\[1\] must be > 0"):
        PID(dt=0.01, max_torque=(10.0, -1.0), nominal=ArmParams())
    with pytest.raises(TypeError, match="nominal must be ArmParams"):
        PID(dt=0.01, max_torque=10.0, nominal={"m1": 1.0})
    with pytest.raises(ValueError, match="switching must be one of"):
        SlidingModeController(dt=0.01, max_torque=10.0, nominal=ArmParams(), switching="relay")
    with pytest.raises(TypeError, match="anti_windup must be a bool"):
        PID(dt=0.01, max_torque=10.0, nominal=ArmParams(), anti_windup=1)


# -- the policy interface --------------------------------------------------------------------


@pytest.mark.parametrize("name", PARAMS)
def test_predict_shapes_dtype_bounds(env, name):
    policy = baselines.make(name, env)
    obs = _observations(5)
    action, state = policy.predict(obs[0])
    assert action.shape == (2,)
    assert action.dtype == np.float32
    batch_action, batch_state = policy.predict(obs, episode_start=np.ones(5, dtype=bool))
    assert batch_action.shape == (5, 2)
    assert batch_action.dtype == np.float32
    assert np.all(np.abs(batch_action) <= 1.0)
    if policy.memory_size:
        assert state.shape == (policy.memory_size,)
        assert batch_state.shape == (5, policy.memory_size)
    else:
        assert state is None
        assert batch_state is None
    with pytest.raises(ValueError, match=rf"observation must have shape \({OBS_DIM},\)"):
        policy.predict(np.zeros(15, dtype=np.float32))


@pytest.mark.parametrize("name", PARAMS)
def test_torque_is_what_predict_normalizes(env, name):
    obs = _observations(4, seed=3)
    a = baselines.make(name, env)
    b = baselines.make(name, env)
    for _ in range(3):  # a few steps, so that PID memory matters
        tau = a.torque(obs)
        action, _ = b.predict(obs)
        np.testing.assert_array_equal(torque_to_action(tau, env.unwrapped.max_torque), action)
        assert tau.dtype == np.float64


@pytest.mark.parametrize("name", PARAMS)
def test_batch_equals_single(env, name):
    obs = _observations(6, seed=1)
    batch = baselines.make(name, env)
    singles = [baselines.make(name, env) for _ in range(len(obs))]
    for step in range(4):
        rows = obs + 0.01 * step  # a slowly changing sequence, so memory accumulates
        rows = rows.astype(np.float32)
        batch_action, _ = batch.predict(rows)
        single_actions = np.array([p.predict(row)[0] for p, row in zip(singles, rows, strict=True)])
        np.testing.assert_allclose(batch_action, single_actions, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("name", ["pid", "pid-torque"])
def test_reset_and_episode_start_clear_the_integrator(env, name):
    obs = _observations(3, seed=2)
    policy = baselines.make(name, env)
    fresh, _ = policy.predict(obs)
    for _ in range(20):
        policy.predict(obs)
    wound, state = policy.predict(obs)
    assert np.abs(state).max() > 0.1
    assert not np.allclose(wound, fresh)
    # episode_start clears only the flagged rows.
    again, state = policy.predict(obs, episode_start=np.array([False, True, False]))
    np.testing.assert_array_equal(again[1], fresh[1])
    assert not np.allclose(again[0], fresh[0])
    # reset() clears every row.
    policy.reset()
    np.testing.assert_array_equal(policy.predict(obs)[0], fresh)


def test_state_passed_back_replaces_stored_memory(env):
    obs = _observations(2, seed=4)
    policy = baselines.make("pid", env)
    _, state1 = policy.predict(obs)
    action2, state2 = policy.predict(obs)
    other = baselines.make("pid", env)
    replayed, replayed_state = other.predict(obs, state=state1)
    np.testing.assert_array_equal(replayed, action2)
    np.testing.assert_array_equal(replayed_state, state2)
    with pytest.raises(ValueError, match=r"state must have shape \(2,\) or \(2, 2\)"):
        other.predict(obs, state=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="episode_start must be one bool or 2 bools"):
        other.predict(obs, episode_start=[True, False, True])


def test_batch_size_change_needs_reset(env):
    obs = _observations(3)
    policy = baselines.make("pid", env)
    policy.predict(obs)
    with pytest.raises(ValueError, match="batch size changed from 3 to 2 rows"):
        policy.predict(obs[:2])
    policy.predict(obs[:2], episode_start=True)  # explicit new episodes are fine
    policy.reset()
    policy.predict(obs[0])


def test_pid_derivative_on_measurement_no_setpoint_kick(env):
    """Changing qd (and so e) between two calls changes tau by M̂ Kp Δe only: no D kick."""
    pid = baselines.make("pid", env, ki=0.0)
    obs = _observations(1, seed=5)[0].astype(np.float64)
    moved = obs.copy()
    moved[8:10] += (0.3, -0.2)  # qd jumps
    moved[14:16] -= (0.3, -0.2)  # e = q - qd follows
    tau0 = pid.torque(obs)
    tau1 = pid.torque(moved)
    m = mass_matrix(obs[4:6], ArmParams())
    np.testing.assert_allclose(tau1 - tau0, m @ (np.array([15.0, 15.0]) * (0.3, -0.2)), atol=1e-4)


def test_anti_windup_only_acts_when_saturated():
    """Back-calculation: a no-op below the limit, less overshoot when the limit binds."""

    def run(policy, env):
        obs, _ = env.reset(seed=0)
        policy.reset()
        errors = []
        for _ in range(1000):
            action, _ = policy.predict(obs)
            obs, *_ = env.step(action)
            errors.append(obs[14:16].copy())
        return np.array(errors)

    loose = gym.make("TwoLinkArm-v0", max_torque=100.0)  # the thesis PID peaks at 94 N·m
    with_aw = run(baselines.make("pid", loose), loose)
    without = run(baselines.make("pid", loose, anti_windup=False), loose)
    np.testing.assert_array_equal(with_aw, without)

    tight = gym.make("TwoLinkArm-v0", max_torque=40.0)
    for name in ("pid", "pid-torque"):
        with_aw = run(baselines.make(name, tight), tight)
        without = run(baselines.make(name, tight, anti_windup=False), tight)
        overshoot_aw = np.maximum(with_aw[:, 0], 0).max()  # joint 1 starts at e = -π
        overshoot_none = np.maximum(without[:, 0], 0).max()
        assert overshoot_aw < 0.8 * overshoot_none, (name, overshoot_aw, overshoot_none)
        assert np.abs(with_aw[:, 0]).sum() < np.abs(without[:, 0]).sum()


# -- discrete-time boundary layer ------------------------------------------------------------


@pytest.mark.parametrize("dt", [0.002, 0.01, 0.05])
def test_factory_boundary_layer_satisfies_discrete_condition(dt):
    env = gym.make("TwoLinkArm-v0", dt=dt)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DiscreteTimeWarning)
        for name in ("smc-bl", "smc-tanh"):
            policy = baselines.make(name, env)
            ratio = layer_ratio(policy.gains.k, policy.gains.phi, dt)
            np.testing.assert_allclose(ratio, (baselines.BOUNDARY_LAYER_RATIO,) * 2)
            assert max(ratio) <= 1.0


def test_thesis_boundary_layer_warns_at_default_dt(env):
    with pytest.warns(DiscreteTimeWarning, match=r"K\*dt/phi = \(10, 4\) > 1"):
        policy = baselines.make("smc-bl", env, phi=0.01)
    assert policy.gains.phi == (0.01, 0.01)
    fine = gym.make("TwoLinkArm-v0", dt=0.0005)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DiscreteTimeWarning)
        baselines.make("smc-bl", fine, gains=THESIS_SMC_GAINS)
        baselines.make("smc", env, gains=THESIS_SMC_GAINS)  # sign has no layer: no warning
    assert issubclass(DiscreteTimeWarning, UserWarning)


def test_layer_helpers_validate():
    assert layer_ratio((10.0, 4.0), 0.01, 0.01) == pytest.approx((10.0, 4.0))
    assert baselines.discrete_boundary_layer((10.0, 4.0), 0.01) == pytest.approx((0.2, 0.08))
    with pytest.raises(ValueError, match="ratio must be in"):
        baselines.discrete_boundary_layer(10.0, 0.01, ratio=1.5)
    with pytest.raises(ValueError, match="dt must be > 0"):
        layer_ratio(10.0, 0.1, -0.01)


# -- SB3 and the observation-only contract ---------------------------------------------------


@pytest.mark.parametrize("name", PARAMS)
def test_evaluate_policy_accepts_each_controller(name):
    """SB3's evaluate_policy runs the controller as is and gets the return of a plain loop."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make("TwoLinkArm-v0", max_episode_steps=300))
    policy = baselines.make(name, env)
    mean, std = evaluate_policy(policy, env, n_eval_episodes=2, deterministic=True)

    policy.reset()
    obs, _ = env.reset(seed=0)  # the thesis task has no random draw: every episode is the same
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        total += reward
        done = terminated or truncated
    assert mean == pytest.approx(total, rel=1e-6)
    assert std == pytest.approx(0.0, abs=1e-6)


class ObservationOnly:
    """Exposes the observation and nothing else: no info, no config, no plant."""

    __slots__ = ("_env",)

    def __init__(self, env):
        self._env = env

    def reset(self, seed, options=None):
        obs, _ = self._env.reset(seed=seed, options=options)
        return obs

    def step(self, action):
        obs, _, terminated, truncated, _ = self._env.step(action)
        return obs, terminated or truncated


@pytest.mark.parametrize("name", PARAMS)
def test_policies_run_on_the_observation_alone(name):
    """Built from an EnvConfig alone; the actions equal those of a run with the full env."""
    config = EnvConfig(randomization=ParamRandomization(m2=UniformScale(0.5, 1.5)))
    policy = baselines.make(name, config)
    assert not any(isinstance(v, gym.Env) for v in vars(policy).values())

    def run(env_like, use_full_env):
        policy.reset()
        obs = env_like.reset(seed=7) if not use_full_env else env_like.reset(seed=7)[0]
        actions = []
        for _ in range(200):
            action, _ = policy.predict(obs)
            actions.append(action)
            if use_full_env:
                obs, *_ = env_like.step(action)
            else:
                obs, _ = env_like.step(action)
        return np.array(actions)

    kwargs = {"randomization": config.randomization, "max_episode_steps": 200}
    opaque = run(ObservationOnly(gym.make("TwoLinkArm-v0", **kwargs)), use_full_env=False)
    full = run(gym.make("TwoLinkArm-v0", **kwargs), use_full_env=True)
    np.testing.assert_array_equal(opaque, full)


@pytest.mark.slow
def test_baselines_import_no_ml_framework():
    code = (
        "import sys, baselines; "
        "heavy = ('torch', 'stable_baselines3', 'tensorflow', 'jax'); "
        "bad = [m for m in heavy if m in sys.modules]; "
        "sys.exit(1 if bad else 0)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[1])


def test_how_to_add_a_controller_example_works():
    """The worked example in baselines' module docstring, run as written."""
    import re

    text = baselines.__doc__
    blocks = re.findall(r"::\n\n((?: {7}.*\n|\n)+)", text)  # the numbered steps' code
    assert len(blocks) == 2  # the class, then its registration
    code = "\n".join(textwrap.dedent(block) for block in blocks)
    env = gym.make("TwoLinkArm-v0")
    namespace = {"env": env}
    try:
        exec(compile(code, "baselines.__doc__", "exec"), namespace)
        assert "pd-gravity" in baselines.available()
        with pytest.raises(ValueError, match="is taken"):
            exec(compile(code, "baselines.__doc__", "exec"), dict(namespace))
        policy = namespace["policy"]
        assert policy.gains.kp == (80.0, 30.0)
        obs, _ = env.reset(seed=0)
        for _ in range(1000):
            obs, *_ = env.step(policy.predict(obs)[0])
        assert np.abs(obs[14:16]).max() < 0.02
    finally:
        baselines.factory.REGISTRY.pop("pd-gravity", None)
    assert "pd-gravity" not in baselines.available()


def test_register_validates():
    with pytest.raises(TypeError, match="default_gains must be PIDGains"):
        baselines.register(
            "x", lambda *a: None, gains_type=PIDGains, default_gains=CTCGains(), summary="-"
        )
    with pytest.raises(ValueError, match="name must be a non-empty string"):
        baselines.register(
            "", lambda *a: None, gains_type=PIDGains, default_gains=PIDGains(), summary="-"
        )
    for cost in (0.0, -1.0, float("nan"), "6"):
        with pytest.raises(ValueError, match="step_cost must be a finite number > 0"):
            baselines.register("x", lambda env, nominal: None, step_cost=cost)
    assert "x" not in baselines.available()


def test_make_accepts_the_vector_env_and_drives_every_arm():
    venv = gym.make_vec("TwoLinkArm-v0", num_envs=3)
    policy = baselines.make("pid", venv)
    assert policy.dt == venv.unwrapped.config.dt
    obs, _ = venv.reset(seed=0)
    starts = np.ones(3, dtype=bool)
    state = None
    for _ in range(1000):
        action, state = policy.predict(obs, state=state, episode_start=starts)
        obs, _, terminated, truncated, _ = venv.step(action)
        starts = terminated | truncated
    assert state.shape == (3, 2)
    assert np.abs(obs[:, 14:16]).max() < 0.02
    venv.close()
