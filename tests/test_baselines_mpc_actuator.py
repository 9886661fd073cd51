"""The MPCs' model of the actuator: transport delay, motor lag and rate limit.

The model's lag is the env's own formula; what is checked here is everything around it: its
derivative against finite differences, the interval's Jacobian against finite differences of
the interval, the controller's record of the joint torques and its prediction through delay and
lag against the env's plant (a separate implementation, the step kernel), what the factory tells
the controller on each scenario, and what knowing the actuator is worth on ``hardware``.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from baselines.mpc_model import (
    MODEL_SIZE,
    NX_ACTUATED,
    lag_elements,
    model_actuator,
    model_row,
)
from baselines.mpc_solver import ACTUATED_SOLVER
from two_link_env.actuators import Actuator, actuator_torque_elements
from two_link_env.disturbances import Step
from two_link_env.params import ArmParams, UniformAbsolute, UniformScale
from two_link_env.scenarios import HARDWARE_PARAMS, get_scenario

LIMIT = 200.0
LAG = Actuator(delay=1, time_constant=0.02, rate_limit=5000.0)
"""The ``hardware`` actuator."""


# -- the lag's derivative and the interval's Jacobian -------------------------------------------


@pytest.mark.parametrize(
    ("tau0", "u", "lag", "rate", "t"),
    [
        pytest.param(10.0, 50.0, 0.02, 5000.0, 0.013, id="exponential"),
        pytest.param(-30.0, 80.0, 0.01, math.inf, 0.004, id="no-rate-limit"),
        pytest.param(0.0, 200.0, 0.02, 5000.0, 0.005, id="on-the-ramp"),
        pytest.param(0.0, -200.0, 0.02, 5000.0, 0.03, id="after-the-ramp"),
        pytest.param(0.0, 200.0, 0.0, 5000.0, 0.01, id="ramp-without-lag"),
        pytest.param(0.0, 20.0, 0.0, 5000.0, 0.01, id="command-reached-without-lag"),
    ],
)
def test_the_lags_derivative_matches_finite_differences(tau0, u, lag, rate, t):
    """``g = ∂τ/∂τ0`` and ``1 - g = ∂τ/∂u`` in every regime of the rate-limited lag, and the
    torque is the env's formula's to the bit."""
    tau, g = lag_elements(tau0, u, lag, rate, t)
    assert tau == actuator_torque_elements(tau0, u, lag, rate, t)
    eps = 1e-4

    def value(a, b):
        return actuator_torque_elements(a, b, lag, rate, t)

    d_tau0 = (value(tau0 + eps, u) - value(tau0 - eps, u)) / (2 * eps)
    d_u = (value(tau0, u + eps) - value(tau0, u - eps)) / (2 * eps)
    assert g == pytest.approx(d_tau0, abs=1e-7)
    assert 1.0 - g == pytest.approx(d_u, abs=1e-7)


def actuated_cases():
    """States ``(q, q̇, τ)``, commands and actuators covering the lag's regimes."""
    rng = np.random.default_rng(7)
    cases = []
    for lag, rate, spread in [(0.02, 5000.0, 40.0), (0.02, 5000.0, 300.0), (0.01, math.inf, 150.0),
                              (0.0, 3000.0, 150.0)]:  # fmt: skip
        for _ in range(3):
            q, dq, tau = rng.uniform(-2, 2, 2), rng.normal(0, 2, 2), rng.uniform(-50, 50, 2)
            x = np.concatenate([q, dq, tau])
            u = np.clip(x[4:6] + rng.uniform(-spread, spread, 2), -LIMIT, LIMIT)
            cases.append((x, u, (lag, rate)))
    return cases


@pytest.mark.parametrize("n", [1, 2])
def test_the_lagged_intervals_jacobian_matches_finite_differences(n):
    """∂F/∂(q, q̇, τ) and ∂F/∂u of one 20 ms interval, against central differences of the
    interval itself (relative 1e-5); the linearized interval's state is the plain one's to the
    bit."""
    h = 0.02 / n
    for x, u, (lag, rate) in actuated_cases():
        actuator = Actuator(time_constant=lag, rate_limit=None if math.isinf(rate) else rate)
        model = model_row(ArmParams(friction=(0.1, 0.2), coulomb=(1.0, 0.5)), actuator)
        d = np.array([0.3, -0.7])
        out, plain = np.empty(6), np.empty(6)
        a, b = np.empty((6, 6)), np.empty((6, 2))
        ACTUATED_SOLVER.interval_linearized(x, u, d, model, h, n, out, a, b)
        ACTUATED_SOLVER.interval_next(x, u, d, model, h, n, plain)
        np.testing.assert_array_equal(out, plain)

        def interval(z, d=d, model=model):
            y = np.empty(6)
            ACTUATED_SOLVER.interval_next(z[:6].copy(), z[6:].copy(), d, model, h, n, y)
            return y

        z = np.concatenate([x, u])
        numeric = np.empty((6, 8))
        for k in range(8):
            step = 1e-6 * max(1.0, abs(z[k]))
            up, down = z.copy(), z.copy()
            up[k] += step
            down[k] -= step
            numeric[:, k] = (interval(up) - interval(down)) / (2 * step)
        analytic = np.concatenate([a, b], axis=1)
        scale = np.abs(numeric).max(axis=1, keepdims=True) + 1e-12
        np.testing.assert_allclose(analytic / scale, numeric / scale, atol=1e-5)


# -- the record of the joint torques and the prediction, against the plant ------------------------


@pytest.mark.parametrize("name", ["mpc", "mpc-of"])
def test_the_joint_torque_record_is_the_envs_joint_torque(name):
    """On ``hardware`` (delay, 20 ms lag, 5000 N·m/s limit, Coulomb friction, encoders), the
    controller's record of the joint torques equals the env's ``info["tau"]`` at every step of
    3 s to rounding (1e-9 N·m; the env advances e^(-t/T) by half substeps), with the rate limit
    binding."""
    env = gym.make("TwoLinkArm-v0", **get_scenario("hardware").env_kwargs())
    policy = baselines.make(name, env)
    obs, _ = env.reset(seed=3)
    rates = []
    for _ in range(300):
        command = policy.torque(obs)
        obs, _, _, _, info = env.step(command / LIMIT)  # float64: the env applies this command
        np.testing.assert_allclose(policy.joint_torque_estimate()[0], info["tau"], atol=1e-9)
        rates.append(info["tau"].copy())
    assert np.abs(np.diff(np.array(rates), axis=0)).max() / 0.01 == pytest.approx(5000.0)


def test_the_prediction_through_delay_and_lag_is_the_plants():
    """From a measured state, the joint torques and the three commands in flight (random
    commands at up to the limit, so the rate limit binds), the model integrated at the env's
    substep (5 ms) predicts the arm (nominal, no friction) three periods ahead as the env's
    plant moves it, to 1e-9 (N·m, rad, rad/s). (The MPC predicts with its own interval's RK4
    step, 10 ms per period here, which is 2e-4 rad/s off under these commands.)"""
    actuator = Actuator(delay=3, time_constant=0.02, rate_limit=3000.0)
    env = gym.make("TwoLinkArm-v0", actuator=actuator, max_torque=LIMIT, task="random")
    policy = baselines.make("mpc", env)
    model = model_row(ArmParams(), policy.actuator)
    rng = np.random.default_rng(0)
    env.reset(seed=1)
    commands = rng.uniform(-LIMIT, LIMIT, (80, 2))
    states, torques = [], []
    _, info = env.reset(seed=1)
    states.append(np.concatenate([info["q"], info["dq"]]))
    torques.append(np.zeros(2))
    for c in commands:
        _, _, _, _, info = env.step(c / LIMIT)
        states.append(np.concatenate([info["q"], info["dq"]]))
        torques.append(info["tau"].copy())
    for k in range(10, 70, 7):  # at step k the commands of k-3 .. k-1 are in flight
        x0 = np.concatenate([states[k], torques[k]])[None]
        pending = commands[k - 3 : k][None]
        out = np.empty((1, NX_ACTUATED))
        ACTUATED_SOLVER.predict_through_delay(x0, pending, np.zeros((1, 2)), model, 0.01, 2, out)
        np.testing.assert_allclose(out[0, 4:], torques[k + 3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(out[0, :4], states[k + 3], rtol=0, atol=1e-9)


# -- what the controller knows ---------------------------------------------------------------------


def test_the_factory_gives_the_mpcs_the_envs_actuator_and_keeps_the_model_their_own():
    """``hardware``: the configured actuator. ``hardware-random`` (lag U(10, 40) ms, rate limit
    U(2500, 10 000) N·m/s): the ranges' geometric centres, 20 ms and 5000 N·m/s, and the
    hardware arm's masses and friction, whatever an episode draws. ``actuator=`` overrides."""
    for scenario in ("hardware", "hardware-random"):
        env = gym.make("TwoLinkArm-v0", **get_scenario(scenario).env_kwargs())
        for name in ("mpc", "mpc-of"):
            policy = baselines.make(name, env)
            assert policy.actuator == LAG
            assert policy.lagged
            expected = model_row(HARDWARE_PARAMS, LAG)
            for seed in range(3):
                obs, info = env.reset(seed=seed)
                policy.predict(obs)
                assert info["params_m1"] != 1.0 or scenario == "hardware"
                np.testing.assert_array_equal(policy._model, expected)
    env = gym.make("TwoLinkArm-v0", **get_scenario("hardware").env_kwargs())
    ideal = baselines.make("mpc", env, actuator=None)
    assert not ideal.lagged
    assert ideal.delay == 0
    custom = baselines.make("mpc-of", env, actuator={"delay": 2, "time_constant": [0.01, 0.03]})
    assert custom.actuator == Actuator(delay=2, time_constant=(0.01, 0.03))
    assert custom.lagged
    assert custom.actuator.rate_limit is None
    plain = baselines.make("mpc", gym.make("TwoLinkArm-v0"))
    assert not plain.lagged
    assert plain.delay == 0
    assert plain._model.size == MODEL_SIZE


def test_drawn_settings_are_modelled_by_their_geometric_centre():
    drawn = Actuator(
        delay=2,
        time_constant=(UniformAbsolute(0.01, 0.04), 0.05),
        rate_limit=UniformScale(100.0, 400.0),
    )
    assert model_actuator(drawn) == Actuator(
        delay=2, time_constant=(0.02, 0.05), rate_limit=(200.0, 200.0)
    )
    assert model_actuator(Actuator()) == Actuator()
    with pytest.raises(TypeError, match="actuator must be an Actuator, got dict"):
        model_actuator({"delay": 1})


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ({"delay": -1}, ValueError, r"actuator.delay must be an int in \[0, 100\]"),
        (
            {"time_constant": 0.0, "lag": 1},
            ValueError,
            r"actuator: unknown Actuator key\(s\) \[.lag.\]",
        ),
        ({"rate_limit": 0.0}, ValueError, r"actuator.rate_limit\[0\] must be > 0"),
        (3, TypeError, "actuator"),
    ],
)
def test_a_bad_actuator_option_names_the_key(value, error, match):
    env = gym.make("TwoLinkArm-v0")
    with pytest.raises(error, match=match):
        baselines.make("mpc", env, actuator=value)


# -- what knowing it is worth ----------------------------------------------------------------------


def hardware_iae(name, actuator, episodes=8, seconds=3.0):
    """Per-episode IAE (rad·s, both joints, true state) on ``hardware``'s first episodes."""
    scenario = get_scenario("hardware")
    steps = round(seconds / scenario.config.dt)
    venv = gym.make_vec(
        "TwoLinkArm-v0", num_envs=episodes, vectorization_mode="vector_entry_point",
        max_episode_steps=steps, **scenario.env_kwargs(),
    )  # fmt: skip
    policy = baselines.make(name, venv, nominal=scenario.nominal, actuator=actuator)
    obs, _ = venv.reset(seed=scenario.seed)
    total = np.zeros(episodes)
    for k in range(steps):
        action, _ = policy.predict(obs, episode_start=np.full(episodes, k == 0))
        obs, _, _, _, info = venv.step(action)
        total += np.abs(info["q"] - info["qd"]).sum(axis=1) * scenario.config.dt
    venv.close()
    return total


@pytest.mark.parametrize("name", ["mpc", "mpc-of"])
def test_knowing_the_lag_tracks_hardware_better_than_knowing_the_delay_alone(name):
    """3 s of eight ``hardware`` episodes: told the whole actuator the MPC's summed IAE is below
    its IAE when told the delay alone (measured 0.83x for mpc, 0.70x for mpc-of), which is below
    its IAE when told nothing (0.30x, 0.26x); per episode within 5 % or better."""
    known = hardware_iae(name, "env")
    delay_only = hardware_iae(name, {"delay": 1})
    unaware = hardware_iae(name, None)
    assert known.sum() < delay_only.sum() < unaware.sum(), (known, delay_only, unaware)
    assert np.all(known <= 1.05 * delay_only), known / delay_only
    assert np.all(known <= unaware), known / unaware


def test_offset_free_mpc_behind_delay_and_lag_removes_a_step_disturbance():
    """Delay, 20 ms lag and rate limit (ideal sensor, no Coulomb friction): a (5, -3) N·m step
    switched on at 1 s is removed (error below 1e-5 rad over the last second of 8 s) and the
    estimate converges to it."""
    env = gym.make(
        "TwoLinkArm-v0", actuator=LAG, max_torque=LIMIT,
        disturbance=Step(amplitude=(5.0, -3.0), time=1.0),
    )  # fmt: skip
    policy = baselines.make("mpc-of", env)
    obs, _ = env.reset(seed=0)
    errors = []
    for _ in range(800):
        obs, *_ = env.step(policy.predict(obs)[0])
        errors.append(obs[14:16].astype(np.float64))
    assert np.abs(np.array(errors[-100:])).max() < 1e-5
    np.testing.assert_allclose(policy.disturbance_estimate()[0], (5.0, -3.0), atol=1e-3)
