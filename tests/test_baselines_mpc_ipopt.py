"""The reference MPC (``mpc-ipopt``): its CasADi model, constraints, warm start, failures, claims.

IPOPT solves one optimal control problem per arm and step (a few ms each), so the claim tests run
a few 4 s episodes: every controller compared here settles within 2.1 s on these scenarios
(measured), so the 3 s runs hold the whole transient and a settled tail. The full scenarios
(10 episodes of 10 s) are marked slow.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from baselines.mpc_ipopt import (
    INSTALL_HINT,
    MEMORY_FIELDS,
    IpoptMPC,
    IpoptMPCGains,
    casadi_forward_dynamics,
    casadi_inverse_dynamics,
)
from two_link_env import metrics
from two_link_env.dynamics import forward_dynamics, inverse_dynamics
from two_link_env.params import ArmParams
from two_link_env.scenarios import get_scenario

ca = pytest.importorskip("casadi")

LIMIT = 200.0
"""The torque limit (N·m) of the MPC claims."""


def run_scenario(name, policy_name, *, episodes, duration, **env_overrides):
    """Episodes of a scenario on the vector env: (joint metrics per episode, policy)."""
    scenario = get_scenario(name)
    steps = round(duration / scenario.config.dt)
    kwargs = {**scenario.env_kwargs(), **env_overrides}
    venv = gym.make_vec(
        "TwoLinkArm-v0", num_envs=episodes, vectorization_mode="vector_entry_point",
        max_episode_steps=steps, **kwargs,
    )  # fmt: skip
    policy = baselines.make(policy_name, venv, nominal=scenario.nominal)
    obs, _ = venv.reset(seed=scenario.seed)
    errors, torques, state = [obs[:, 14:16].copy()], [], None
    for k in range(steps):
        action, state = policy.predict(obs, state=state, episode_start=np.full(episodes, k == 0))
        obs, _, _, _, info = venv.step(action)
        errors.append(obs[:, 14:16].copy())
        torques.append(info["tau"].copy())
    venv.close()
    e, tau = np.array(errors), np.array(torques)
    tau = np.concatenate([tau, tau[-1:]])
    t = np.arange(steps + 1) * scenario.config.dt
    per_episode = [
        metrics.episode_metrics(t, e[:, i], tau[:, i], max_torque=kwargs["max_torque"])
        for i in range(episodes)
    ]
    return per_episode, policy, state


def joint(per_episode, key):
    return np.array([[m[j][key] for j in range(2)] for m in per_episode])


# -- the CasADi model --------------------------------------------------------------------------


def test_casadi_model_equals_the_env_dynamics_on_random_states():
    rng = np.random.default_rng(0)
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    q, dq, ddq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), ca.SX.sym("ddq", 2)
    for _ in range(4):
        p = ArmParams(
            m1=rng.uniform(0.3, 10), m2=rng.uniform(0.3, 10), l1=rng.uniform(0.3, 2),
            l2=rng.uniform(0.3, 2), friction=tuple(rng.uniform(0, 1, 2)),
        )  # fmt: skip
        f = ca.Function("f", [x, u], [casadi_forward_dynamics(x, u, p)])
        inv = ca.Function("inv", [q, dq, ddq], [casadi_inverse_dynamics(q, dq, ddq, p)])
        xs = np.concatenate([rng.uniform(-7, 7, (200, 2)), rng.uniform(-5, 5, (200, 2))], 1)
        taus = rng.uniform(-100, 100, (200, 2))
        got = np.array(f.map(200)(xs.T, taus.T)).T
        np.testing.assert_allclose(got, forward_dynamics(xs, taus, p), rtol=1e-11, atol=1e-9)
        acc = rng.uniform(-20, 20, (200, 2))
        got = np.array(inv.map(200)(xs[:, :2].T, xs[:, 2:].T, acc.T)).T
        expected = inverse_dynamics(xs[:, :2], xs[:, 2:], acc, p)
        np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-9)


# -- settings and bad input --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"horizon": 0.0}, "horizon must be > 0"),
        ({"horizon": float("nan")}, "horizon must be finite"),
        ({"intervals": 0}, "intervals must be an int >= 1"),
        ({"rk4_steps": 1.5}, "rk4_steps must be an int >= 1"),
        ({"position_weight": -1.0}, r"position_weight\[0\] must be >= 0"),
        ({"velocity_weight": (1.0, float("inf"))}, r"velocity_weight\[1\] must be finite"),
        ({"torque_weight": 0.0}, r"torque_weight\[0\] must be > 0"),
        ({"terminal_weight": -0.1}, r"terminal_weight\[0\] must be >= 0"),
        ({"max_iter": 0}, "max_iter must be an int >= 1"),
        ({"tol": -1e-6}, "tol must be > 0"),
    ],
)
def test_settings_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        IpoptMPCGains(**kwargs)


def test_horizon_shorter_than_one_period_is_rejected():
    env = gym.make("TwoLinkArm-v0", dt=0.02)
    with pytest.raises(ValueError, match=r"horizon must be at least one control period dt=0.02"):
        baselines.make("mpc-ipopt", env, horizon=0.01, intervals=1)
    with pytest.raises(TypeError, match="gains must be IpoptMPCGains"):
        IpoptMPC(dt=0.01, max_torque=1.0, nominal=ArmParams(), gains=object())


def test_missing_casadi_is_a_one_line_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)  # makes `import casadi` fail
    env = gym.make("TwoLinkArm-v0")
    with pytest.raises(ImportError, match=r'pip install "two-link-arm\[mpc\]"') as info:
        baselines.make("mpc-ipopt", env)
    assert "\n" not in str(info.value)
    assert str(info.value) == INSTALL_HINT


@pytest.mark.slow
def test_importing_baselines_does_not_import_casadi():
    code = "import sys, baselines; sys.exit(1 if 'casadi' in sys.modules else 0)"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[1])


# -- plan, memory, failures --------------------------------------------------------------------


def _start_observation():
    env = gym.make("TwoLinkArm-v0", max_torque=LIMIT)
    obs, _ = env.reset(seed=0)
    return env, obs


def test_plan_respects_the_hard_torque_limit_and_is_stored():
    env, obs = _start_observation()
    policy = baselines.make("mpc-ipopt", env)
    tau, state = policy.torque(obs), policy._memory[0]
    n = policy.gains.intervals
    plan = state[len(MEMORY_FIELDS) + 4 * (n + 1) :].reshape(n, 2)
    assert np.all(np.abs(plan) <= LIMIT)
    assert np.abs(plan).max() > 0.99 * LIMIT  # the thesis move saturates: the bound is active
    np.testing.assert_allclose(tau, plan[0])
    assert policy.solver_counts()["solves"].tolist() == [1.0]
    assert policy.solver_counts()["failures"].tolist() == [0.0]


def test_solver_failure_falls_back_to_the_previous_plan_and_is_counted():
    """A solver that cannot converge (1 iteration, tol 1e-14) fails every step; the arm then
    follows the last good plan at the current time and counts the failures; nothing raises."""
    env, obs = _start_observation()
    good = baselines.make("mpc-ipopt", env)
    _, state = good.predict(obs)
    n, h = good.gains.intervals, good.interval
    plan = state[len(MEMORY_FIELDS) + 4 * (n + 1) :].reshape(n, 2)
    failing = baselines.make("mpc-ipopt", env, max_iter=1, tol=1e-14)
    env.step(good.predict(obs, state=state)[0])  # any next observation
    for age in (1, 2, 3, 4):
        obs, *_ = env.step(np.zeros(2, dtype=np.float32))
        tau = failing.torque(obs, state=state)
        state = failing._memory[0]
        k = int(age * env.unwrapped.dt / h + 1e-9)
        np.testing.assert_allclose(tau, plan[k], err_msg=f"age {age}")
        assert failing.solver_counts(state)["failures"] == age
    cold = baselines.make("mpc-ipopt", env, max_iter=1, tol=1e-14)
    np.testing.assert_array_equal(cold.torque(obs), 0.0)  # no plan yet: zero torque
    assert cold.solver_counts()["failures"].tolist() == [1.0]


def test_reset_and_episode_start_clear_plan_and_counts():
    env, obs = _start_observation()
    policy = baselines.make("mpc-ipopt", env)
    fresh, _ = policy.predict(obs)
    for _ in range(3):
        _, state = policy.predict(obs)
    assert policy.solver_counts(state)["solves"] == 4
    again, state = policy.predict(obs, episode_start=True)
    np.testing.assert_allclose(again, fresh, atol=1e-6)  # cold start again
    assert policy.solver_counts(state)["solves"] == 1
    policy.reset()
    assert policy.solve_times == []
    with pytest.raises(ValueError, match="state must have shape"):
        policy.solver_counts(np.zeros(3))


# -- the claims ------------------------------------------------------------------------


@pytest.mark.slow
def test_thesis_nominal_under_200_nm_succeeds_with_less_iae_than_ctc():
    """thesis-nominal with 200 N·m limits, 3 s: MPC succeeds with no solver failure and its IAE
    is below ctc's on both joints (measured 0.58, 0.35 vs 1.55, 1.54 rad·s)."""
    mpc, policy, state = run_scenario(
        "thesis-nominal", "mpc-ipopt", episodes=1, duration=3.0, max_torque=LIMIT
    )
    ctc, _, _ = run_scenario("thesis-nominal", "ctc", episodes=1, duration=3.0, max_torque=LIMIT)
    assert joint(mpc, "success").all()
    assert np.all(joint(mpc, "peak_torque") <= LIMIT)
    assert policy.solver_counts(state)["failures"].tolist() == [0.0]
    assert np.all(joint(mpc, "iae") <= joint(ctc, "iae")), (joint(mpc, "iae"), joint(ctc, "iae"))


@pytest.mark.slow
def test_random_targets_succeed_with_no_more_iae_than_ctc_per_episode():
    """random-targets (200 N·m), episodes 0 and 1, 3 s: every episode succeeds and each episode's
    IAE (both joints) is at most ctc's. Joint by joint it does not always hold: in episode 1
    joint 2 barely moves (ctc 0.007 rad·s) and MPC, which moves joint 1 at the torque limit,
    disturbs it more (0.012 rad·s)."""
    mpc, policy, state = run_scenario("random-targets", "mpc-ipopt", episodes=2, duration=3.0)
    ctc, _, _ = run_scenario("random-targets", "ctc", episodes=2, duration=3.0)
    assert joint(mpc, "success").all()
    assert np.all(policy.solver_counts(state)["failures"] == 0)
    mpc_iae, ctc_iae = joint(mpc, "iae"), joint(ctc, "iae")
    assert np.all(mpc_iae.sum(axis=1) <= ctc_iae.sum(axis=1)), (mpc_iae, ctc_iae)
    assert mpc_iae[1, 1] > ctc_iae[1, 1]  # not joint by joint


@pytest.mark.slow
def test_random_targets_full_scenario():
    """Four whole episodes of 10 s: success, no failure, per-episode IAE at most ctc's.

    (IPOPT takes 5-14 ms a step; the batched ``mpc`` is checked against it on more episodes.)
    """
    mpc, policy, state = run_scenario("random-targets", "mpc-ipopt", episodes=4, duration=10.0)
    ctc, _, _ = run_scenario("random-targets", "ctc", episodes=4, duration=10.0)
    assert joint(mpc, "success").all()
    assert np.all(policy.solver_counts(state)["failures"] == 0)
    assert np.all(joint(mpc, "iae").sum(axis=1) <= joint(ctc, "iae").sum(axis=1))
