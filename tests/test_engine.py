"""The batched engine equals a plain sequential loop over gym.make, bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import two_link_env  # noqa: F401
from agents.eval import evaluate
from agents.eval.engine import TRAJECTORY_CHOICES, evaluate_many
from agents.eval.policies import make_policy
from agents.eval.sweep import cell_scenario, run_sweep, sweep_cells
from two_link_env.constraints import constraint_metrics
from two_link_env.metrics import METRIC_NAMES, episode_metrics
from two_link_env.scenarios import BUILTIN_SCENARIOS, get_scenario

EPISODES = 3


def sequential(policy_name: str, scenario, episodes: int):
    """The reference: one gym.make env, episodes one after another (seed + i), one row at a time."""
    env = gym.make("TwoLinkArm-v0", max_episode_steps=scenario.steps(), **scenario.env_kwargs())
    policy = make_policy(policy_name, env, scenario.nominal)
    limit = tuple(getattr(policy, "max_torque", None) or env.unwrapped.config.max_torque)
    out = []
    for i in range(episodes):
        obs, info = env.reset(seed=scenario.seed + i)
        policy.reset()
        rows = {k: [] for k in ("t", "q", "dq", "qd", "tau", "tau_dist", "q_after", "contact")}
        total, diverged, state = 0.0, False, None
        for k in range(scenario.steps()):
            for key in ("t", "q", "dq", "qd"):
                rows[key].append(info[key])
            action, state = policy.predict(obs, state=state, episode_start=k == 0)
            obs, reward, terminated, truncated, info = env.step(action)
            rows["tau"].append(info["tau"])
            rows["tau_dist"].append(info["tau_dist"])
            rows["q_after"].append(info["q"])
            rows["contact"].append(info["contact"])
            total += reward
            if terminated or truncated:
                diverged = bool(info["diverged"])
                break
        arr = {k: np.array(v, dtype=float) for k, v in rows.items()}
        metrics = episode_metrics(arr["t"], arr["q"] - arr["qd"], arr["tau"], max_torque=limit)
        limits = env.unwrapped.config.joint_limits
        constraints = constraint_metrics(
            arr["q_after"], arr["contact"] != 0.0, scenario.config.dt,
            None if limits is None else limits.bounds, 0.0 if limits is None else limits.margin,
        )  # fmt: skip
        for j, m in enumerate(metrics):
            m.update({name: float(values[j]) for name, values in constraints.items()})
        if diverged:
            for m in metrics:
                m["success"] = False
        out.append((arr, total, diverged, metrics))
    env.close()
    return out


def policies():
    import baselines

    names = [n for n in baselines.available() if n != "mpc-ipopt"]  # mpc-ipopt: its own slow test
    return [*names, "ppo"]


@pytest.mark.parametrize(
    "scenario_name",
    [pytest.param(n, marks=pytest.mark.slow) for n in BUILTIN_SCENARIOS],  # CI runs them all
)
def test_batched_equals_sequential_for_every_policy(scenario_name):
    scenario = get_scenario(scenario_name).with_overrides(episodes=EPISODES)
    for name in policies():
        ref = sequential(name, scenario, EPISODES)
        # blocks of 2 arms: the last block is a remainder, so block boundaries are crossed too
        result = evaluate(name, scenario, trajectories="all", max_block=2)
        assert result.episodes == EPISODES
        for i, (arr, total, diverged, metrics) in enumerate(ref):
            tr = result.trajectory(i)
            for key in ("t", "q", "dq", "qd", "tau", "tau_dist"):
                np.testing.assert_array_equal(getattr(tr, key), arr[key], err_msg=f"{name} {key}")
            assert tr.episode_return == total == result.returns[i]
            assert tr.diverged == diverged == bool(result.diverged[i])
            assert result.steps[i] == len(arr["t"])
            for j in range(2):
                for metric in METRIC_NAMES:
                    got, want = result.metrics[metric][i, j], metrics[j][metric]
                    assert got == want or (np.isnan(got) and np.isnan(want)), (name, metric, j)


@pytest.mark.slow
def test_block_size_and_trajectory_choice_do_not_change_numbers():
    scenario = get_scenario("random-masses").with_overrides(episodes=37)
    a = evaluate("smc-bl", scenario, trajectories="none")
    b = evaluate("smc-bl", scenario, trajectories="all", max_block=5)
    assert a.trajectories == {}
    assert sorted(b.trajectories) == list(range(37))
    c = evaluate("smc-bl", scenario)
    assert sorted(c.trajectories) == list(range(10))
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name])
    np.testing.assert_array_equal(a.returns, b.returns)
    with pytest.raises(ValueError, match="trajectories must be one of"):
        evaluate("smc-bl", scenario, trajectories="some")
    assert TRAJECTORY_CHOICES == ("none", "first", "all")


def test_diverging_episodes_are_masked_and_fail():
    # a tiny speed limit makes most random-target episodes diverge early
    from dataclasses import replace

    base = get_scenario("random-targets")
    scenario = replace(base, config=replace(base.config, max_speed=0.5)).with_overrides(episodes=6)
    result = evaluate("ctc", scenario, trajectories="all", max_block=4)
    ref = sequential("ctc", scenario, 6)
    assert result.diverged.any()
    for i, (arr, _total, diverged, _m) in enumerate(ref):
        assert bool(result.diverged[i]) == diverged
        assert result.steps[i] == len(arr["t"])
        np.testing.assert_array_equal(result.trajectory(i).tau, arr["tau"])
    assert not result.success()[result.diverged].any()


def test_sweep_cells_batched_together_equal_one_by_one():
    base = get_scenario("thesis-nominal").with_overrides(episodes=2, dt=0.05)
    cells = sweep_cells(base, [0.5, 2.0], [0.0, 3.0])
    together = evaluate_many("smc-bl", [c for _, _, c in cells], trajectories="all")
    for (_m, _a, cell), r in zip(cells, together, strict=True):
        alone = evaluate("smc-bl", cell, trajectories="all")
        for name in METRIC_NAMES:
            np.testing.assert_array_equal(r.metrics[name], alone.metrics[name])
        np.testing.assert_array_equal(r.trajectory(1).q, alone.trajectory(1).q)
        assert r.trajectory(0).params == cell.config.params
    results = run_sweep(["pid"], base, [0.5, 2.0], [0.0, 3.0])
    assert sorted(results) == [("pid", m, a) for m in (0.5, 2.0) for a in (0.0, 3.0)]


def test_cells_with_unmodelled_coulomb_friction_batched_together_equal_one_by_one():
    """Coulomb friction takes the kernel's full path: cells that add it run in their own vector
    env, each arm with its own friction, and equal the cell run alone (the frictionless cells
    too)."""
    base = get_scenario("random-targets").with_overrides(episodes=3, dt=0.05)
    cells = [cell_scenario(base, m, 0.0, 1.0, coulomb=c) for m, c in
             [(1.0, 0.0), (2.0, 0.0), (1.0, 1.0), (1.0, 3.0)]]  # fmt: skip
    together = evaluate_many("ctc", cells, trajectories="all")
    for cell, r in zip(cells, together, strict=True):
        alone = evaluate("ctc", cell, trajectories="all")
        for name in METRIC_NAMES:
            np.testing.assert_array_equal(r.metrics[name], alone.metrics[name])
        np.testing.assert_array_equal(r.trajectory(2).q, alone.trajectory(2).q)
    iae = [r.metric("iae").sum() for r in together]
    assert iae[3] > iae[2] > iae[0]  # the friction is felt, more of it more


def test_ppo_actions_do_not_depend_on_the_batch():
    import agents
    from two_link_env.vector import TwoLinkArmVectorEnv

    agent = agents.load(agents.shipped_agent_path())
    venv = TwoLinkArmVectorEnv(700, task="random")
    obs, _ = venv.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, *_ = venv.step(rng.uniform(-1, 1, (700, 2)).astype(np.float32))
    batch, _ = agent.predict(obs)
    rows = np.stack([agent.predict(o)[0] for o in obs[::7]])
    np.testing.assert_array_equal(batch[::7], rows)
    np.testing.assert_array_equal(agent.predict(obs[5:300])[0], batch[5:300])


@pytest.mark.slow
def test_summary_has_intervals():
    result = evaluate("pid", get_scenario("random-masses").with_overrides(episodes=40))
    s = result.summary()
    assert s["episodes"] == 40
    k = int(result.success().sum())
    assert s["success"]["count"] == k
    assert 0 <= s["success"]["low"] <= k / 40 <= s["success"]["high"] <= 1
    for name in ("iae", "settling_time", "torque_variation"):
        for stat in ("mean", "median"):
            e = s["scores"][name][stat]
            assert e["low"] <= e["value"] <= e["high"], (name, stat, e)
    iae = np.sum(result.metrics["iae"], axis=1)
    assert s["scores"]["iae"]["mean"]["value"] == pytest.approx(float(np.mean(iae)), rel=1e-12)
    assert s["intervals"]["bootstrap_seed"] == 0
    assert (
        result.summary()
        == evaluate("pid", get_scenario("random-masses").with_overrides(episodes=40)).summary()
    )  # seeded: the same numbers give the same intervals
