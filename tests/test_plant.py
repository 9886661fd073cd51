"""The plant a control engineer recognizes: actuators, friction, sensors, stops, step accuracy.

Each model is checked against its closed form (or a tight adaptive solver), through the env.
"""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import two_link_env  # noqa: F401
from two_link_env import dynamics as dyn
from two_link_env.params import ArmParams
from two_link_env.simulation import IntegrationWarning

DT = 0.01


def make(**kwargs):
    return gym.make("TwoLinkArm-v0", max_episode_steps=None, **kwargs)


def run(env, actions, options=None, seed=0):
    """Step ``actions``; return the stacked observations and info arrays (reset first)."""
    obs, info = env.reset(seed=seed, options=options)
    rows = {"obs": [obs]}
    for key in ("q", "dq", "tau", "tau_cmd", "contact"):
        rows[key] = [info[key]]
    rows["terminated"] = [False]
    for a in actions:
        obs, _, terminated, _, info = env.step(np.asarray(a, np.float32))
        rows["obs"].append(obs)
        for key in ("q", "dq", "tau", "tau_cmd", "contact"):
            rows[key].append(info[key])
        rows["terminated"].append(terminated)
    return {k: np.array(v) for k, v in rows.items()}


# --------------------------------------------------------------------------- actuators


def test_transport_delay_shifts_the_joint_torque_by_exactly_k_steps() -> None:
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (60, 2))
    r = run(make(actuator={"delay": 3}), actions)
    tau, cmd = r["tau"][1:], r["tau_cmd"][1:]
    np.testing.assert_array_equal(tau[:3], 0.0)  # nothing has arrived yet
    np.testing.assert_array_equal(tau[3:], cmd[:-3])
    commanded = np.clip(actions, -1, 1).astype(np.float32).astype(np.float64) * 200.0
    np.testing.assert_array_equal(cmd, commanded)


def test_motor_lag_follows_the_exponential() -> None:
    T = 0.02
    action = np.array([0.6, -0.3], np.float32)
    u = action.astype(np.float64) * 200.0  # the command, from the float32 action
    r = run(make(actuator={"time_constant": T}, max_speed=1e6), [action] * 50)
    t = DT * np.arange(1, 51)[:, None]
    np.testing.assert_allclose(r["tau"][1:], u * (1.0 - np.exp(-t / T)), rtol=1e-12)


def test_rate_limit_bounds_the_torque_rate_and_ramps_exactly() -> None:
    r = run(make(actuator={"rate_limit": 5000.0}), [[1.0, -1.0]] * 10)
    np.testing.assert_allclose(r["tau"][1:, 0], np.minimum(200.0, 50.0 * np.arange(1, 11)))
    actions = np.random.default_rng(1).uniform(-1, 1, (200, 2))
    r = run(make(actuator={"rate_limit": (3000.0, 800.0)}), actions)
    rate = np.abs(np.diff(r["tau"], axis=0)) / DT
    assert (rate[:, 0] <= 3000.0 * (1 + 1e-12)).all()
    assert (rate[:, 1] <= 800.0 * (1 + 1e-12)).all()
    assert rate[:, 0].max() > 2999.0  # the limit binds


def test_rate_limited_lag_matches_its_ode() -> None:
    """Ramp then exponential: against DOP853 on τ' = clip((u - τ)/T, -R, R)."""
    T, R = 0.02, 4000.0
    commands = [0.75, -0.3, 0.1]
    actions = np.array([[c, 0.0] for c in commands for _ in range(8)], np.float32)
    r = run(make(actuator={"time_constant": T, "rate_limit": R}, max_speed=1e6), actions)
    tau = 0.0
    for k, a in enumerate(actions):
        u = float(a[0]) * 200.0
        sol = solve_ivp(
            lambda _t, y, u=u: [np.clip((u - y[0]) / T, -R, R)], (0, DT), [tau],
            method="DOP853", rtol=1e-12, atol=1e-12, max_step=1e-4,
        )  # fmt: skip
        tau = sol.y[0, -1]
        assert r["tau"][k + 1, 0] == pytest.approx(tau, abs=1e-7)


# --------------------------------------------------------------------------- Coulomb friction


def test_coulomb_friction_holds_the_arm_under_gravity_without_creep() -> None:
    """Horizontal arm: gravity needs 29.4 and 9.8 N·m to hold; friction gives 40 and 15."""
    env = make(params=ArmParams(coulomb=(40.0, 15.0)))
    r = run(env, [[0.0, 0.0]] * 300, options={"q0": (math.pi / 2, 0.0), "dq0": (0.0, 0.0)})
    np.testing.assert_array_equal(r["q"], np.tile([math.pi / 2, 0.0], (301, 1)))
    np.testing.assert_array_equal(r["dq"], 0.0)


def test_breakaway_happens_at_the_coulomb_level() -> None:
    params = ArmParams(g=0.0, coulomb=(5.0, 5.0))
    held = run(make(params=params), [[4.99 / 200.0, 0.0]] * 50, options={"q0": (0.3, 0.7)})
    np.testing.assert_array_equal(held["q"][-1], [0.3, 0.7])
    moved = run(make(params=params), [[5.5 / 200.0, 0.0]] * 50, options={"q0": (0.3, 0.7)})
    assert moved["q"][-1, 0] > 0.3 + 1e-3


def test_sliding_joint_stops_where_coulomb_friction_says_and_stays() -> None:
    """No gravity, joint 2 held by a large friction: joint 1 decelerates at c1 / M11."""
    c1, w0, q2 = 2.0, 3.0, 0.7
    params = ArmParams(g=0.0, coulomb=(c1, 1e3))
    m11 = dyn.mass_matrix([0.0, q2], params)[0, 0]
    t_stop = w0 * m11 / c1
    steps = int(t_stop / DT) + 40
    r = run(
        make(params=params, substeps=8), [[0.0, 0.0]] * steps,
        options={"q0": (0.0, q2), "dq0": (w0, 0.0)},
    )  # fmt: skip
    t = DT * np.arange(steps + 1)
    expected = np.where(t < t_stop, w0 * t - 0.5 * c1 / m11 * t**2, 0.5 * w0**2 * m11 / c1)
    np.testing.assert_allclose(r["q"][:, 0], expected, atol=1e-9)
    np.testing.assert_array_equal(r["q"][:, 1], q2)  # held throughout
    assert (r["dq"][t > t_stop + DT, 0] == 0.0).all()  # exactly at rest, no chattering


def test_coulomb_friction_never_adds_energy_and_the_arm_comes_to_rest() -> None:
    params = ArmParams(coulomb=(0.8, 0.4))
    env = make(params=params, substeps=32)
    r = run(env, [[0.0, 0.0]] * 4000, options={"q0": (2.0, -1.0), "dq0": (0.0, 0.0)})
    x = np.concatenate([r["q"], r["dq"]], 1)
    energy = dyn.total_energy(x, params)
    assert np.diff(energy).max() < 1e-9  # measured: 0 (RK4 at 32 substeps, 40 s)
    assert energy[-1] < energy[0] - 5.0
    np.testing.assert_array_equal(r["dq"][-100:], 0.0)  # stuck where gravity is held


# --------------------------------------------------------------------------- sensors


def test_encoder_steps_are_two_pi_over_counts() -> None:
    counts = 4096
    step = 2 * math.pi / counts
    r = run(make(sensor={"encoder_counts": counts}, task="random"), [[0.1, -0.05]] * 200)
    q_obs = r["obs"][:, 4:6].astype(np.float64)
    ticks = q_obs / step
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-3)  # float32 observation
    assert np.abs(q_obs - r["q"]).max() <= step / 2 + 1e-6
    assert np.abs(q_obs - r["q"]).max() > step / 4  # quantization is visible


def test_difference_velocity_is_the_filtered_difference_of_the_measured_angle() -> None:
    counts, tf = 2048, 0.03
    step = 2 * math.pi / counts
    kwargs = {"task": "random", "params": ArmParams(friction=(0.5, 0.5))}
    sensor = {"encoder_counts": counts, "velocity": "difference"}
    actions = [[0.2, -0.1]] * 100
    raw = run(make(sensor=sensor, **kwargs), actions, seed=4)
    filtered = run(make(sensor={**sensor, "velocity_filter": tf}, **kwargs), actions, seed=4)
    qm = np.round(raw["q"] / step) * step  # the encoder's angle, in float64
    diff = np.diff(qm, axis=0) / DT
    np.testing.assert_allclose(raw["obs"][1:, 6:8], diff, rtol=1e-6, atol=1e-3)
    np.testing.assert_array_equal(raw["obs"][0, 6:8], 0.0)  # no earlier sample
    gain = 1 - math.exp(-DT / tf)
    y = np.zeros(2)
    for k in range(len(diff)):
        y = y + gain * (diff[k] - y)
        np.testing.assert_allclose(filtered["obs"][k + 1, 6:8], y, rtol=1e-5, atol=1e-3)


def test_measurement_delay_shifts_the_observation_by_exactly_k_steps() -> None:
    kwargs = {"task": "random", "sensor": {"encoder_counts": 1024, "velocity": "difference"}}
    actions = np.random.default_rng(2).uniform(-0.2, 0.2, (80, 2))
    now = run(make(**kwargs), actions, seed=5)
    late = run(make(**{**kwargs, "sensor": {**kwargs["sensor"], "delay": 2}}), actions[:2], seed=5)
    np.testing.assert_array_equal(late["q"], now["q"][:3])  # same plant until the actions differ
    late = run(make(**{**kwargs, "sensor": {**kwargs["sensor"], "delay": 2}}), actions, seed=5)
    measured = slice(0, 8)  # cos/sin, q, dq: what the sensor reports
    np.testing.assert_array_equal(late["obs"][2:, measured], now["obs"][:-2, measured])
    np.testing.assert_array_equal(late["obs"][:2, measured], now["obs"][[0, 0], measured])
    np.testing.assert_array_equal(late["obs"][:, 8:14], now["obs"][:, 8:14])  # reference: now


# --------------------------------------------------------------------------- joint limits


AT_REST_UP = {"kind": "setpoint", "q0": [0.0, 0.0], "qd": [0.0, 0.0]}


def test_a_stop_holds_a_pushed_joint_near_its_limit() -> None:
    limits = {"bounds": [[-1.0, 1.0], None], "stop_time_constant": 0.01}
    damped = ArmParams(friction=(0.5, 2.0))  # joint 2 free, damped to rest
    r = run(make(joint_limits=limits, task=AT_REST_UP, params=damped), [[0.3, 0.0]] * 600)
    assert r["contact"][1:, 0].any()
    assert not r["contact"][:, 1].any()
    assert r["q"][:, 0].max() < 1.0 + 0.1
    assert abs(r["q"][-1, 0] - 1.0) < 0.01  # resting on it (measured: 4.5 mrad in)
    assert abs(r["dq"][-1, 0]) < 1e-3


def test_terminate_on_contact_ends_the_episode_with_the_penalty() -> None:
    limits = {"bounds": [[-1.0, 1.0], None], "terminate": True, "penalty": 7.0}
    env = make(joint_limits=limits, task=AT_REST_UP)
    env.reset(seed=0)
    steps = 0
    terminated = False
    while not terminated and steps < 300:
        _, _, terminated, _, info = env.step(np.array([0.5, 0.0], np.float32))
        steps += 1
    assert terminated
    assert info["contact"].tolist() == [True, False]
    assert info["reward_limit"] == -7.0
    assert steps > 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"joint_limits": [[1.0, -1.0], None]}, r"joint_limits\[0\] needs low < high"),
        ({"joint_limits": [[-1.0, 1.0]]}, r"joint_limits must be \(\(lo1, hi1\), \(lo2, hi2\)\)"),
        ({"joint_limits": [[-1.0, 1.0], None], "task": "random"}, r"task.q0\[0\] starts within"),
        ({"actuator": {"delay": -1}}, r"actuator.delay must be an int in \[0, 100\]"),
        ({"actuator": {"delay": 1.5}}, r"actuator.delay must be an int"),
        ({"actuator": {"time_constant": -0.1}}, r"actuator.time_constant\[0\] must be within"),
        ({"actuator": {"rate_limit": 0.0}}, r"actuator.rate_limit\[0\] must be > 0"),
        ({"actuator": {"lag": 0.1}}, r"actuator: unknown key\(s\) \['lag'\]"),
        ({"sensor": {"encoder_counts": 1}}, r"sensor.encoder_counts must be None or an int in \[2"),
        ({"sensor": {"velocity": "tacho"}}, r"sensor.velocity must be one of"),
        ({"sensor": {"velocity_filter": 0.01}}, r"needs velocity='difference'"),
        ({"sensor": {"delay": 101}}, r"sensor.delay must be an int in \[0, 100\]"),
        ({"params": {"I1": -1.0}}, r"I1 must be >= 0"),
        ({"params": {"lc1": 1.5}}, r"lc1 must be within \[0, 1\] m"),
        ({"params": {"lc2": 0.0}}, "link 2 has no inertia about joint 2"),
        ({"params": {"coulomb": (-1.0, 0.0)}}, r"coulomb\[0\] must be >= 0"),
        ({"substeps": "fast"}, r"substeps must be an int in \[1, 1000\] or 'auto'"),
    ],
)
def test_bad_plant_settings_are_refused_with_the_parameter_and_range(kwargs, match) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        make(**kwargs)


def test_a_reset_start_outside_the_limits_is_refused() -> None:
    env = make(joint_limits=[[-1.0, 1.0], [-2.0, 2.0]], task=AT_REST_UP)
    with pytest.raises(ValueError, match=r"options\['q0'\]\[1\] = 2.5 rad is outside"):
        env.reset(options={"q0": (0.0, 2.5)})


# --------------------------------------------------------------------------- step accuracy

HEAVY = ArmParams(m2=10.0, friction=(0.5, 0.2))
HEAVY_START = {"q0": (0.5, -0.3), "dq0": (1.0, -2.0)}


def _heavy_reference(seconds: float) -> np.ndarray:
    sol = solve_ivp(
        lambda _t, x: dyn.forward_dynamics(x, np.zeros(2), HEAVY),
        (0.0, seconds), [0.5, -0.3, 1.0, -2.0], method="DOP853", rtol=1e-12, atol=1e-12,
        t_eval=DT * np.arange(round(seconds / DT) + 1),
    )  # fmt: skip
    return sol.y[:2].T


def test_auto_substeps_keep_the_heavy_swing_within_a_milliradian() -> None:
    """Measured: 3.1e-5 rad after 5 s with 9.9 substeps per period on average (2: 6.06 rad)."""
    reference = _heavy_reference(5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", IntegrationWarning)
        r = run(make(params=HEAVY, substeps="auto"), [[0.0, 0.0]] * 500, options=HEAVY_START)
    assert np.abs(r["q"] - reference).max() < 1e-3


def test_a_coarse_fixed_step_warns_once() -> None:
    env = make(params=HEAVY)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        for _ in range(2):
            run(env, [[0.0, 0.0]] * 500, options=HEAVY_START)
    caught = [w for w in record if w.category is IntegrationWarning]
    assert len(caught) == 1
    assert "too coarse" in str(caught[0].message)


def test_the_full_path_with_neutral_features_is_the_fast_path_bit_for_bit() -> None:
    kwargs = {"task": "random", "randomization": {"m2": {"uniform_scale": [0.5, 2.0]}}}
    actions = np.random.default_rng(3).uniform(-0.3, 0.3, (300, 2))
    fast = run(make(**kwargs), actions, seed=9)
    full = run(make(joint_limits=[[-1e5, 1e5], [-1e5, 1e5]], **kwargs), actions, seed=9)
    assert make(joint_limits=[[-1e5, 1e5], None]).unwrapped.config.full_plant
    for key in ("obs", "q", "dq", "tau"):
        np.testing.assert_array_equal(fast[key], full[key])


def test_rigid_links_conserve_energy() -> None:
    params = ArmParams(m1=2.0, m2=1.5, lc1=0.4, lc2=0.6, I1=0.08, I2=0.05)
    r = run(make(params=params, substeps=16), [[0.0, 0.0]] * 500, options={"q0": (2.5, -1.0)})
    energy = dyn.total_energy(np.concatenate([r["q"], r["dq"]], 1), params)
    assert np.abs(energy - energy[0]).max() < 1e-6


def test_constraint_metrics_count_time_past_the_margin_peak_violation_and_hits() -> None:
    from two_link_env.constraints import constraint_metrics

    dt = 0.01
    q1 = np.array([0.0, 0.85, 0.95, 1.02, 0.99, 0.5, 1.05, 0.7])  # limit 1, margin 0.1
    q = np.stack([q1, np.zeros_like(q1)], 1)
    contact = np.stack([q1 > 1.0, np.zeros_like(q1, dtype=bool)], 1)
    m = constraint_metrics(q, contact, dt, ((-1.0, 1.0), None), margin=0.1)
    assert m["limit_time"][0] == pytest.approx(4 * dt)  # 0.95, 1.02, 0.99, 1.05
    assert m["limit_violation"][0] == pytest.approx(0.05)
    assert m["limit_hits"].tolist() == [2.0, 0.0]
    assert m["limit_time"][1] == 0.0  # a free joint scores 0
    none = constraint_metrics(q, np.zeros_like(contact), dt, None)  # no limits, no contacts
    assert all((v == 0.0).all() for v in none.values())


def test_joint_limits_scenario_reports_constraint_metrics() -> None:
    from agents.eval import evaluate
    from two_link_env.scenarios import get_scenario

    result = evaluate("pid", get_scenario("joint-limits").with_overrides(episodes=8))
    assert set(result.metrics) >= {"limit_time", "limit_violation", "limit_hits"}
    assert result.metric("limit_hits").sum() > 0  # the thesis PID runs into the stops
    free = evaluate("pid", get_scenario("random-targets").with_overrides(episodes=4))
    assert free.metric("limit_time").sum() == 0.0
