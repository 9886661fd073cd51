"""The batched MPC (``mpc``, iLQR) and offset-free MPC (``mpc-of``) against the IPOPT reference.

The reference ``mpc-ipopt`` solves the same problem to IPOPT's tolerance on every step (5-14 ms
per arm and step), so the comparisons with it run short episodes; the longer ones are marked
slow. Costs are evaluated here by an independent rollout of the plan with
``two_link_env.dynamics.rk4_step``, not by the solver's own code.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from agents.eval.engine import evaluate
from agents.eval.policies import NamedPolicy
from baselines.mpc import MEMORY_FIELDS, ModelPredictiveController, MPCGains
from baselines.mpc_offset_free import OffsetFreeMPC, OffsetFreeMPCGains
from two_link_env import metrics
from two_link_env.actions import torque_to_action
from two_link_env.disturbances import Step
from two_link_env.dynamics import inverse_dynamics, rk4_step
from two_link_env.observation import OBS_DIM
from two_link_env.params import ArmParams
from two_link_env.scenarios import get_scenario

LIMIT = 200.0


def observation(q, dq, qd, dqd=(0.0, 0.0), ddqd=(0.0, 0.0)) -> np.ndarray:
    """The float32 observation of a state and a reference (the env's layout)."""
    q, dq, qd = np.asarray(q, float), np.asarray(dq, float), np.asarray(qd, float)
    row = [*np.cos(q), *np.sin(q), *q, *dq, *qd, *dqd, *ddqd, *(q - qd)]
    return np.array(row, dtype=np.float32)


def plan_cost(policy, obs, plan) -> float:
    """The MPC cost of ``plan`` from the state and reference in ``obs`` (independent rollout)."""
    g = policy.gains
    o = obs.astype(np.float64)
    x = o[4:8].copy()
    qd, dqd, ddqd = o[8:10], o[10:12], o[12:14]
    h = g.horizon / g.intervals
    wq, wv, r = np.array(g.position_weight), np.array(g.velocity_weight), np.array(g.torque_weight)

    def tracking(x, t):
        e = x[:2] - (qd + dqd * t + 0.5 * ddqd * t * t)
        de = x[2:] - (dqd + ddqd * t)
        return float(wq @ (e * e) + wv @ (de * de))

    cost = 0.0
    for k, u in enumerate(plan):
        t = k * h
        ref = inverse_dynamics(qd + dqd * t + 0.5 * ddqd * t * t, dqd + ddqd * t, ddqd,
                               policy.nominal)  # fmt: skip
        cost += h * (tracking(x, t) + float(r @ ((u - ref) ** 2)))
        x = rk4_step(x, u, h, policy.nominal, g.rk4_steps)
    return cost + g.terminal_weight * tracking(x, g.intervals * h)


def sampled_observations(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        q = rng.uniform(-math.pi, math.pi, 2)
        rows.append(observation(q, rng.normal(0.0, 1.5, 2), q + rng.uniform(-2.5, 2.5, 2)))
    return np.array(rows)


def run_scenario(name, policy_name, *, episodes, duration, **overrides):
    """Episodes of a scenario on the vector env: per-episode joint metrics, torques, policy."""
    scenario = get_scenario(name)
    steps = round(duration / scenario.config.dt)
    venv = gym.make_vec(
        "TwoLinkArm-v0", num_envs=episodes, vectorization_mode="vector_entry_point",
        max_episode_steps=steps, **scenario.env_kwargs(),
    )  # fmt: skip
    policy = baselines.make(policy_name, venv, nominal=scenario.nominal, **overrides)
    obs, _ = venv.reset(seed=scenario.seed)
    errors, torques, commands = [obs[:, 14:16].copy()], [], []
    for k in range(steps):
        tau = policy.torque(obs, episode_start=np.full(episodes, k == 0))  # advances the memory
        commands.append(tau)
        obs, _, _, _, info = venv.step(torque_to_action(tau, LIMIT))
        errors.append(obs[:, 14:16].copy())
        torques.append(info["tau"].copy())
    venv.close()
    e, tau = np.array(errors), np.array(torques)
    tau = np.concatenate([tau, tau[-1:]])
    t = np.arange(steps + 1) * scenario.config.dt
    per_episode = [
        metrics.episode_metrics(t, e[:, i], tau[:, i], max_torque=LIMIT) for i in range(episodes)
    ]
    iae = np.array([[m[j]["iae"] for j in range(2)] for m in per_episode])
    return iae, np.array(commands), policy


# -- settings and bad input --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (MPCGains, {"horizon": -0.3}, "horizon must be > 0"),
        (MPCGains, {"intervals": 0}, "intervals must be an int >= 1"),
        (MPCGains, {"rk4_steps": 2.0}, "rk4_steps must be an int >= 1"),
        (MPCGains, {"position_weight": (1.0, -1.0)}, r"position_weight\[1\] must be >= 0"),
        (MPCGains, {"velocity_weight": float("nan")}, r"velocity_weight\[0\] must be finite"),
        (MPCGains, {"torque_weight": 0.0}, r"torque_weight\[0\] must be > 0"),
        (MPCGains, {"terminal_weight": -1.0}, r"terminal_weight\[0\] must be >= 0"),
        (MPCGains, {"iterations": 0}, "iterations must be an int >= 1"),
        (MPCGains, {"cold_iterations": True}, "cold_iterations must be an int >= 1"),
        (MPCGains, {"line_search": -1}, "line_search must be an int >= 0"),
        (MPCGains, {"tol": 0.0}, "tol must be > 0"),
        (OffsetFreeMPCGains, {"observer_time_constant": 0.0}, "observer_time_constant must be > 0"),
        (OffsetFreeMPCGains, {"iterations": 1.5}, "iterations must be an int >= 1"),
    ],
)
def test_settings_are_validated_with_the_key_and_range(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_bad_controller_arguments_raise():
    env = gym.make("TwoLinkArm-v0", dt=0.02)
    with pytest.raises(ValueError, match=r"horizon must be at least one control period dt=0.02"):
        baselines.make("mpc", env, horizon=0.01, intervals=1)
    with pytest.raises(ValueError, match=r"unknown override\(s\) \['max_iter'\]"):
        baselines.make("mpc", env, max_iter=3)
    with pytest.raises(TypeError, match="gains must be MPCGains"):
        ModelPredictiveController(dt=0.01, max_torque=1.0, nominal=ArmParams(), gains=object())
    with pytest.raises(TypeError, match="gains must be OffsetFreeMPCGains"):
        OffsetFreeMPC(dt=0.01, max_torque=1.0, nominal=ArmParams(), gains=MPCGains())
    policy = baselines.make("mpc", env)
    with pytest.raises(ValueError, match="state must have shape"):
        policy.solver_counts(np.zeros(3))


# -- against the reference -----------------------------------------------------------------------


def test_converged_cost_is_within_1_percent_of_ipopt_on_sampled_states():
    """Cold-started and run to convergence, the iLQR plan costs what IPOPT's optimum costs
    (within 1 %; measured 1e-8 relative), both costed by the same independent rollout."""
    pytest.importorskip("casadi")
    env = gym.make("TwoLinkArm-v0", max_torque=LIMIT)
    fast = baselines.make("mpc", env, cold_iterations=200)
    reference = baselines.make("mpc-ipopt", env, tol=1e-10, max_iter=500)
    n = fast.gains.intervals
    start = len(baselines.mpc_ipopt.MEMORY_FIELDS) + 4 * (n + 1)
    for obs in sampled_observations(8, seed=3):
        fast.reset()
        reference.reset()
        _, state = fast.predict(obs)
        _, ref_state = reference.predict(obs)
        assert fast.solver_counts(state)["fallbacks"] == 0
        ours = plan_cost(fast, obs, fast.plan(state))
        theirs = plan_cost(reference, obs, ref_state[start:].reshape(n, 2))
        assert abs(ours / theirs - 1.0) <= 0.01, (ours, theirs)


@pytest.mark.parametrize(("scenario", "episodes"), [("random-targets", 2), ("random-masses", 2)])
def test_closed_loop_iae_within_2_percent_of_ipopt_on_short_episodes(scenario, episodes):
    """1.5 s of sampled episodes (the transients): per-episode summed IAE within 2 % of the
    reference's (measured within 0.3 %, random-masses with its model error included)."""
    pytest.importorskip("casadi")
    ours, *_ = run_scenario(scenario, "mpc", episodes=episodes, duration=1.5)
    theirs, *_ = run_scenario(scenario, "mpc-ipopt", episodes=episodes, duration=1.5)
    np.testing.assert_allclose(ours.sum(axis=1), theirs.sum(axis=1), rtol=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["random-targets", "random-masses", "random-disturbance",
                                      "tracking"])  # fmt: skip
def test_closed_loop_iae_within_2_percent_of_ipopt(scenario):
    """Four sampled episodes of 4 s per random scenario: per-episode IAE within 2 %."""
    pytest.importorskip("casadi")
    ours, *_ = run_scenario(scenario, "mpc", episodes=4, duration=4.0)
    theirs, *_ = run_scenario(scenario, "mpc-ipopt", episodes=4, duration=4.0)
    np.testing.assert_allclose(ours.sum(axis=1), theirs.sum(axis=1), rtol=0.02)


# -- limits, batching, determinism -----------------------------------------------------------------


@pytest.mark.parametrize("name", ["mpc", "mpc-of"])
def test_torque_limits_are_never_exceeded(name):
    """Every commanded torque and every stored plan entry lies within ±200 N·m, and the limits
    bind (random set points start at the torque limit)."""
    _, commands, policy = run_scenario("random-targets", name, episodes=40, duration=1.0)
    assert np.all(np.abs(commands) <= LIMIT)
    assert np.all(np.abs(policy.plan()) <= LIMIT)
    assert np.mean(np.abs(commands) == LIMIT) > 0.05


@pytest.mark.parametrize("scenario_name", ["random-disturbance", "hardware-random"])
@pytest.mark.parametrize("name", ["mpc", "mpc-of"])
def test_batched_and_one_arm_runs_give_the_same_actions_bit_for_bit(name, scenario_name):
    scenario = get_scenario(scenario_name)
    steps, episodes = 120, 5
    kwargs = scenario.env_kwargs()
    venv = gym.make_vec("TwoLinkArm-v0", num_envs=episodes,
                        vectorization_mode="vector_entry_point", **kwargs)  # fmt: skip
    batch = baselines.make(name, venv, nominal=scenario.nominal)
    obs, _ = venv.reset(seed=11)
    observations, actions = [], []
    for k in range(steps):
        action, _ = batch.predict(obs, episode_start=np.full(episodes, k == 0))
        observations.append(obs)
        actions.append(action)
        obs, *_ = venv.step(action)
    observations, actions = np.array(observations), np.array(actions)
    for i in range(episodes):
        single = baselines.make(name, venv, nominal=scenario.nominal)
        for k in range(steps):
            action, _ = single.predict(observations[k, i], episode_start=k == 0)
            np.testing.assert_array_equal(action, actions[k, i], err_msg=f"arm {i} step {k}")


def test_reset_and_episode_start_clear_plan_and_counts():
    env = gym.make("TwoLinkArm-v0", max_torque=LIMIT)
    obs, _ = env.reset(seed=0)
    policy = baselines.make("mpc", env)
    fresh, _ = policy.predict(obs)
    for _ in range(3):
        _, state = policy.predict(obs)
    assert policy.solver_counts(state)["solves"] == 4
    again, state = policy.predict(obs, episode_start=True)
    np.testing.assert_array_equal(again, fresh)
    assert policy.solver_counts(state)["solves"] == 1
    assert policy.solver_counts(state)["iterations"] >= 1
    assert state.shape == (len(MEMORY_FIELDS) + 2 * policy.gains.intervals,)


def test_evaluate_policy_of_sb3_runs_mpc_at_ordinary_episode_counts():
    """20 full episodes (1000 steps each) of random set points through SB3's evaluate_policy,
    one arm per call; its first two returns are those of a plain loop over the same episodes
    (evaluate_policy resets the env without a seed, continuing the generator seeded here)."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make("TwoLinkArm-v0", task="random", max_torque=LIMIT))
    policy = baselines.make("mpc", env)
    env.reset(seed=5)
    returns, lengths = evaluate_policy(policy, env, n_eval_episodes=20, return_episode_rewards=True)
    assert lengths == [1000] * 20
    assert np.all(np.isfinite(returns))
    plain = gym.make("TwoLinkArm-v0", task="random", max_torque=LIMIT)
    plain.reset(seed=5)
    for expected in returns[:2]:
        obs, _ = plain.reset()
        policy.reset()
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = plain.step(policy.predict(obs)[0])
            total += reward
            done = terminated or truncated
        assert total == pytest.approx(expected, rel=1e-6)


# -- fallback -------------------------------------------------------------------------------------


def test_a_diverging_prediction_falls_back_with_a_finite_torque_and_is_counted():
    """An arm whose prediction overflows (3e38 rad/s, near float32's largest) falls back to its warm
    start's torque (the previous plan's, or the clipped holding torque), within the limits;
    the other arms of the batch are untouched."""
    env = gym.make("TwoLinkArm-v0", max_torque=LIMIT)
    policy = baselines.make("mpc", env)
    good = observation((0.3, -0.2), (0.0, 0.0), (0.5, 0.1))
    wild = observation((0.3, -0.2), (3e38, 0.0), (0.5, 0.1))
    tau = policy.torque(np.stack([good, wild]), episode_start=True)
    counts = policy.solver_counts()
    assert counts["fallbacks"].tolist() == [0.0, 1.0]
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= LIMIT)
    hold = np.clip(inverse_dynamics(wild[8:10], wild[10:12], wild[12:14], ArmParams()), -200, 200)
    np.testing.assert_allclose(tau[1], hold, rtol=1e-6)
    alone = baselines.make("mpc", env).torque(good, episode_start=True)
    np.testing.assert_array_equal(tau[0], alone)
    nan = observation((np.nan, 0.0), (0.0, 0.0), (0.5, 0.1))
    tau = policy.torque(np.stack([good, nan]))
    assert np.all(np.isfinite(tau))
    assert policy.solver_counts()["fallbacks"].tolist() == [0.0, 2.0]


def test_fallbacks_are_counted_per_episode_by_the_engine():
    """A nominal model whose prediction overflows (g = 1e300) falls back on every step: the
    engine's result counts each episode's fallbacks up to the step the episode ended (the
    clipped holding torque is bang-bang and spins some arms past the env's speed limit), 0 for a
    controller without a solver."""
    scenario = dataclasses.replace(get_scenario("random-targets"), duration=0.2, episodes=3)
    broken = NamedPolicy(
        "mpc (diverging model)",
        lambda env, nominal: baselines.make("mpc", env, nominal=ArmParams(g=1e300)),
    )
    result = evaluate(broken, scenario, trajectories="none")
    assert result.fallbacks.tolist() == result.steps.tolist()
    assert result.steps.max() == 20
    assert result.diverged.any()  # episodes that ended early count up to their end
    assert all(math.isfinite(v) for v in result.returns)
    column = result.header().index("fallbacks")
    assert [row[column] for row in result.rows()] == np.repeat(result.steps, 2).tolist()
    assert result.summary()["fallbacks"] == result.steps.sum()
    assert evaluate("mpc", scenario, trajectories="none").fallbacks.tolist() == [0, 0, 0]
    assert evaluate("ctc", scenario, trajectories="none").fallbacks.tolist() == [0, 0, 0]


# -- offset-free MPC -----------------------------------------------------------------------------


def settle(name, *, seconds=8.0, **env_kwargs):
    """The final tracking error and its largest value over the last second (rad)."""
    env = gym.make("TwoLinkArm-v0", max_torque=LIMIT, **env_kwargs)
    policy = baselines.make(name, env, nominal=ArmParams())
    obs, _ = env.reset(seed=0)
    errors = []
    for _ in range(round(seconds / env.unwrapped.dt)):
        action, _ = policy.predict(obs)
        obs, *_ = env.step(action)
        errors.append(obs[14:16].astype(np.float64))
    tail = np.abs(np.array(errors[-100:])).max(axis=0)
    return tail, policy


@pytest.mark.parametrize(
    "plant",
    [
        pytest.param({"disturbance": Step(amplitude=(5.0, -3.0), time=1.0)}, id="step-disturbance"),
        pytest.param({"params": ArmParams(m2=2.0)}, id="2x-payload"),
    ],
)
def test_offset_free_mpc_removes_the_offset_that_mpc_keeps(plant):
    """Thesis move, model at the nominal 1 kg arm, 8 s: under a constant torque switched on at
    1 s or a payload twice the model's, mpc settles off the target (> 1 mrad on some joint;
    measured 5-18 mrad) while mpc-of's error over the last second stays under 1e-5 rad."""
    mpc_tail, _ = settle("mpc", **plant)
    of_tail, policy = settle("mpc-of", **plant)
    assert mpc_tail.max() > 1e-3, mpc_tail
    assert of_tail.max() < 1e-5, of_tail
    if "disturbance" in plant:  # the estimate converges to the disturbance itself
        np.testing.assert_allclose(policy.disturbance_estimate()[0], (5.0, -3.0), atol=1e-3)


def test_offset_free_mpc_on_the_exact_model_tracks_like_mpc():
    """With no disturbance and the exact model the estimate stays near zero and the closed loop
    is mpc's to within 1 % of IAE."""
    plain, *_ = run_scenario("random-targets", "mpc", episodes=4, duration=2.0)
    free, _, policy = run_scenario("random-targets", "mpc-of", episodes=4, duration=2.0)
    np.testing.assert_allclose(free.sum(axis=1), plain.sum(axis=1), rtol=0.01)
    assert np.abs(policy.disturbance_estimate()).max() < 0.5


def test_observation_layout_is_the_envs():
    env = gym.make("TwoLinkArm-v0")
    obs, _ = env.reset(seed=1)
    rebuilt = observation(obs[4:6], obs[6:8], obs[8:10], obs[10:12], obs[12:14])
    assert rebuilt.shape == (OBS_DIM,)
    np.testing.assert_allclose(rebuilt, obs, atol=1e-6)


# -- transport delay -----------------------------------------------------------------------------


class DelayedActions(gym.Wrapper):
    """Applies each action ``k`` steps after it is given (zero torque for the first ``k``)."""

    def __init__(self, env, k):
        super().__init__(env)
        self.k = k
        self.queue: list[np.ndarray] = []

    def reset(self, **kwargs):
        self.queue = [np.zeros(2, dtype=np.float32)] * self.k
        return self.env.reset(**kwargs)

    def step(self, action):
        self.queue.append(np.asarray(action, dtype=np.float32))
        return self.env.step(self.queue.pop(0))


def delayed_iae(k, delay, episodes=4, steps=300):
    """Summed IAE (rad·s) of mpc on random set points behind a k-step action delay, per episode."""
    out = []
    for seed in range(episodes):
        env = DelayedActions(gym.make("TwoLinkArm-v0", task="random", max_torque=LIMIT), k)
        policy = baselines.make("mpc", env.unwrapped, actuator={"delay": delay})
        obs, _ = env.reset(seed=seed)
        errors = [obs[14:16]]
        for _ in range(steps):
            obs, *_ = env.step(policy.predict(obs)[0])
            errors.append(obs[14:16])
        out.append(np.abs(np.array(errors, dtype=np.float64)).sum() * env.unwrapped.dt)
    return np.array(out)


def test_a_known_transport_delay_is_planned_through():
    """Behind a 50 ms (5-step) delay, mpc told the delay stays within 1.5x its undelayed IAE
    (measured 1.18-1.36x; the first 5 steps get no torque at all), while mpc unaware of it
    loses more than a factor 2 (measured 4.1-6.5x)."""
    plain = delayed_iae(0, 0)
    known = delayed_iae(5, 5)
    unaware = delayed_iae(5, 0)
    assert np.all(known <= 1.5 * plain), known / plain
    assert np.all(unaware >= 2.0 * plain), unaware / plain


def test_the_commands_in_flight_are_kept_in_the_memory_oldest_first():
    env = gym.make("TwoLinkArm-v0", max_torque=LIMIT)
    obs, _ = env.reset(seed=0)
    policy = baselines.make("mpc", env, actuator={"delay": 2})
    sent = [policy.torque(obs) for _ in range(3)]
    memory = policy._memory[0]
    start = len(MEMORY_FIELDS) + 2 * policy.gains.intervals
    assert memory.size == start + 4
    np.testing.assert_array_equal(memory[start:].reshape(2, 2), sent[1:])
    with pytest.raises(ValueError, match=r"actuator.delay must be an int in \[0, 100\]"):
        baselines.make("mpc", env, actuator={"delay": -1})
    with pytest.raises(TypeError, match=r"actuator\.delay: expected an integer, got 1\.5"):
        baselines.make("mpc-of", env, actuator={"delay": 1.5})


def test_offset_free_mpc_behind_a_known_delay_still_removes_the_offset():
    """The observer compares with the command that reached the joints, not the one just sent."""
    step = Step(amplitude=(5.0, -3.0), time=1.0)
    env = DelayedActions(gym.make("TwoLinkArm-v0", max_torque=LIMIT, disturbance=step), 3)
    policy = baselines.make("mpc-of", env.unwrapped, actuator={"delay": 3})
    obs, _ = env.reset(seed=0)
    errors = []
    for _ in range(800):
        obs, *_ = env.step(policy.predict(obs)[0])
        errors.append(obs[14:16])
    assert np.abs(np.array(errors[-100:])).max() < 1e-5
    np.testing.assert_allclose(policy.disturbance_estimate()[0], (5.0, -3.0), atol=1e-3)


# -- the benchmark ---------------------------------------------------------------------------------


def test_quick_mpc_benchmark_writes_json_and_table(tmp_path):
    pytest.importorskip("casadi")
    from benchmarks.mpc_solve_time import main

    assert main(["--quick", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "mpc_solve_time.json").read_text())
    policies = {r["policy"] for r in result["rows"]}
    assert policies == {"mpc", "mpc-of", "mpc-ipopt"}
    for row in result["rows"]:
        t = row["us_per_arm_step"]
        assert 0 < t["min"] <= t["median"] <= t["max"]
        assert row["fallbacks"] == 0
    table = (tmp_path / "mpc_solve_time.md").read_text()
    assert "| `mpc` | `random-targets` |" in table
    assert not list(tmp_path.glob(".*"))  # atomic writes leave no temporary files


def test_mpc_benchmark_refuses_bad_input_with_one_line(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "benchmarks.mpc_solve_time", "--repeats", "0", "--out",
         str(tmp_path)],
        cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1
    assert "--repeats" in res.stderr
