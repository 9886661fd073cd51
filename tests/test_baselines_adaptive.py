"""The Slotine–Li adaptive controller: regressor, skew-symmetry, adaptation, claims (issue 14).

Scenario runs use the native vector env (arm ``i`` reset with ``seed + i`` is episode ``i`` of the
scenario) and the project's metrics; a claim that does not hold is pinned as not holding.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from baselines.adaptive import (
    ADAPTIVE_GAINS,
    PARAMETER_NAMES,
    AdaptiveController,
    AdaptiveGains,
    parameters,
    regressor,
)
from two_link_env import metrics
from two_link_env.dynamics import coriolis, coriolis_matrix, gravity, mass_matrix
from two_link_env.params import ArmParams
from two_link_env.scenarios import get_scenario


def run_scenario(name, policy_name="adaptive", *, episodes=None, duration=None, **overrides):
    """Roll a scenario out on the vector env; returns (joint metrics per episode, states)."""
    scenario = get_scenario(name)
    n = scenario.episodes if episodes is None else episodes
    steps = scenario.steps() if duration is None else round(duration / scenario.config.dt)
    venv = gym.make_vec(
        "TwoLinkArm-v0", num_envs=n, vectorization_mode="vector_entry_point",
        max_episode_steps=steps, **scenario.env_kwargs(),
    )  # fmt: skip
    policy = baselines.make(policy_name, venv, nominal=scenario.nominal, **overrides)
    obs, _ = venv.reset(seed=scenario.seed)
    errors, torques, states = [obs[:, 14:16].copy()], [], []
    state = None
    for k in range(steps):
        action, state = policy.predict(obs, state=state, episode_start=np.full(n, k == 0))
        obs, _, _, _, info = venv.step(action)
        errors.append(obs[:, 14:16].copy())
        torques.append(info["tau"].copy())
        states.append(None if state is None else state.copy())
    venv.close()
    e, tau = np.array(errors), np.array(torques)
    tau = np.concatenate([tau, tau[-1:]])  # the last torque is held one more period
    t = np.arange(steps + 1) * scenario.config.dt
    limits = scenario.config.max_torque
    per_episode = [
        metrics.episode_metrics(t, e[:, i], tau[:, i], max_torque=limits) for i in range(n)
    ]
    return per_episode, policy, states


def joint(per_episode, key):
    return np.array([[m[j][key] for j in range(2)] for m in per_episode])


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    dq, dqr, ddqr = (rng.uniform(-5.0, 5.0, (n, 2)) for _ in range(3))
    return q, dq, dqr, ddqr


def random_params(rng):
    return ArmParams(
        m1=rng.uniform(0.2, 12.0), m2=rng.uniform(0.2, 12.0),
        l1=rng.uniform(0.3, 2.0), l2=rng.uniform(0.3, 2.0), g=rng.uniform(0.0, 12.0),
    )  # fmt: skip


# -- the linear parametrization ----------------------------------------------------------------


def test_regressor_reproduces_the_dynamics_on_random_states():
    """Y(q, q̇, q̇r, q̈r) a = M q̈r + C q̇r + G, and with q̇r = q̇, q̈r = q̈: M q̈ + c + G."""
    rng = np.random.default_rng(1)
    q, dq, dqr, ddqr = random_states(500)
    for _ in range(5):
        p = random_params(rng)
        a = parameters(p)
        m, g_vec = mass_matrix(q, p), gravity(q, p)
        c_mat = coriolis_matrix(q, dq, p)
        expected = np.einsum("nij,nj->ni", m, ddqr) + np.einsum("nij,nj->ni", c_mat, dqr) + g_vec
        np.testing.assert_allclose(regressor(q, dq, dqr, ddqr) @ a, expected, rtol=1e-12, atol=1e-9)
        full = np.einsum("nij,nj->ni", m, ddqr) + coriolis(q, dq, p) + g_vec
        np.testing.assert_allclose(regressor(q, dq, dq, ddqr) @ a, full, rtol=1e-12, atol=1e-9)


def _coriolis_of_regressor(q, dq, a):
    """The C matrix that the regressor uses: Y(q, q̇, e_j, 0) a - Y(q, q̇, 0, 0) a, column j."""
    zero = np.zeros_like(q)
    base = regressor(q, dq, zero, zero) @ a
    cols = [regressor(q, dq, np.broadcast_to(unit, q.shape), zero) @ a - base for unit in np.eye(2)]
    return np.stack(cols, axis=-1)


def _mass_matrix_rate(q, dq, p, h=1e-6):
    return (mass_matrix(q + h * dq, p) - mass_matrix(q - h * dq, p)) / (2 * h)


def test_regressor_coriolis_matrix_is_christoffel_form():
    """The C inside Y gives c = C q̇ and Ṁ - 2C skew-symmetric (what V̇ = -sᵀ K_D s uses)."""
    p = ArmParams(m1=2.0, m2=0.7, l1=1.3, l2=0.8)
    q, dq, _, _ = random_states(300, seed=2)
    c_mat = _coriolis_of_regressor(q, dq, parameters(p))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", c_mat, dq), coriolis(q, dq, p), atol=1e-12)
    n = _mass_matrix_rate(q, dq, p) - 2.0 * c_mat
    np.testing.assert_allclose(n + np.swapaxes(n, -1, -2), 0.0, atol=1e-7)
    # The check can fail: another C' with C' q̇ = c (h q̇2 moved from C12 to C11) is not skew.
    h = p.m2 * p.l1 * p.l2 * np.sin(q[:, 1])
    other = np.zeros_like(c_mat)
    other[:, 0, 0], other[:, 0, 1], other[:, 1, 0] = -2 * h * dq[:, 1], -h * dq[:, 1], h * dq[:, 0]
    np.testing.assert_allclose(np.einsum("nij,nj->ni", other, dq), coriolis(q, dq, p), atol=1e-12)
    n_other = _mass_matrix_rate(q, dq, p) - 2.0 * other
    assert np.abs(n_other + np.swapaxes(n_other, -1, -2)).max() > 1.0


def test_parameters_of_the_thesis_arm():
    np.testing.assert_allclose(parameters(ArmParams()), [2.0, 1.0, 1.0, 19.6, 9.8])
    assert len(PARAMETER_NAMES) == 5
    with pytest.raises(TypeError, match="params must be ArmParams"):
        parameters({"m1": 1.0})


# -- the law, the memory and the estimates -----------------------------------------------------


def _observations(n, seed=0):
    env = gym.make("TwoLinkArm-v0", task="random")
    rng = np.random.default_rng(seed)
    rows = [
        env.reset(seed=seed + i, options={"dq0": tuple(rng.uniform(-2, 2, 2))})[0] for i in range(n)
    ]
    env.close()
    return np.array(rows)


def test_first_torque_is_the_nominal_slotine_li_law():
    nominal = ArmParams(m1=1.5, m2=0.8)
    policy = AdaptiveController(dt=0.01, max_torque=1e4, nominal=nominal)
    obs = _observations(4).astype(np.float64)
    q, dq, qd, dqd, ddqd = obs[:, 4:6], obs[:, 6:8], obs[:, 8:10], obs[:, 10:12], obs[:, 12:14]
    lam, kd = np.array(ADAPTIVE_GAINS.lam), np.array(ADAPTIVE_GAINS.kd)
    e, de = q - qd, dq - dqd
    s = de + lam * e
    m = mass_matrix(q, nominal)
    expected = (
        np.einsum("nij,nj->ni", m, ddqd - lam * de)
        + np.einsum("nij,nj->ni", coriolis_matrix(q, dq, nominal), dqd - lam * e)
        + gravity(q, nominal)
        - kd * s
    )
    np.testing.assert_allclose(policy.torque(obs), expected, rtol=1e-5, atol=1e-4)


def test_estimates_start_at_nominal_and_follow_the_update_law():
    nominal = ArmParams(m1=2.0)
    policy = baselines.make("adaptive", gym.make("TwoLinkArm-v0"), nominal=nominal, gamma=0.01)
    np.testing.assert_array_equal(policy.estimates(), parameters(nominal))
    obs = _observations(3, seed=1).astype(np.float64)
    _, state = policy.predict(obs)
    # One Euler step of â̇ = -Γ Yᵀ s from the nominal model (no bound is reached in one step).
    q, dq, e = obs[:, 4:6], obs[:, 6:8], obs[:, 14:16]
    lam = np.array(policy.gains.lam)
    de = dq - obs[:, 10:12]
    y = regressor(q, dq, obs[:, 10:12] - lam * e, obs[:, 12:14] - lam * de)
    ys = np.einsum("nij,ni->nj", y, de + lam * e)
    expected = parameters(nominal) - 0.01 * ys @ np.array(policy.gains.gamma).T
    np.testing.assert_allclose(policy.estimates(state), expected, rtol=1e-6)
    np.testing.assert_allclose(policy.estimates(), expected, rtol=1e-6)
    assert policy.estimates(state[0]).shape == (5,)
    with pytest.raises(ValueError, match=r"state must have shape \(\.\.\., 5\)"):
        policy.estimates(np.zeros(3))


def test_reset_and_episode_start_clear_the_adaptation():
    obs = _observations(3, seed=2)
    policy = baselines.make("adaptive", gym.make("TwoLinkArm-v0"))
    fresh, _ = policy.predict(obs)
    for _ in range(30):
        _, state = policy.predict(obs)
    assert np.abs(state).max() > 0.1  # the estimates moved
    again, state = policy.predict(obs, episode_start=np.array([False, True, False]))
    np.testing.assert_array_equal(again[1], fresh[1])
    assert not np.allclose(again[0], fresh[0])
    policy.reset()
    np.testing.assert_array_equal(policy.estimates(), policy.nominal_parameters)
    np.testing.assert_array_equal(policy.predict(obs)[0], fresh)


def test_projection_keeps_every_estimate_inside_its_bounds():
    """A huge Γ pushes the estimates far; every one ends clipped to its bound, none beyond."""
    policy = baselines.make("adaptive", gym.make("TwoLinkArm-v0"), gamma=1e6)
    obs = _observations(8, seed=3)
    for _ in range(5):
        _, state = policy.predict(obs)
    a_hat = policy.estimates(state)
    low, high = policy.bounds[:, 0], policy.bounds[:, 1]
    assert np.all((a_hat >= low) & (a_hat <= high))
    assert np.any(np.isclose(a_hat, low) | np.isclose(a_hat, high))
    np.testing.assert_allclose(policy.bounds, np.outer(parameters(ArmParams()), (0.1, 20.0)))


# -- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lam": -1.0}, r"lam\[0\] must be > 0"),
        ({"kd": (1.0, float("inf"))}, r"kd\[1\] must be finite"),
        ({"gamma": [[1, 2, 0, 0, 0], [0, 1, 0, 0, 0], *np.eye(5)[2:].tolist()]}, "not symmetric"),
        ({"gamma": (1.0, 1.0, -1.0, 1.0, 1.0)}, "gamma must be symmetric positive definite"),
        ({"gamma": 0.0}, "gamma must be symmetric positive definite"),
        ({"gamma": (1.0, float("nan"), 1.0, 1.0, 1.0)}, "gamma must be finite"),
        ({"gamma": (1.0, 2.0)}, "gamma must be a number, 5 numbers or a 5×5 matrix"),
        ({"bound_factors": (1.5, 3.0)}, "bound_factors must be"),
        ({"bound_factors": (-0.1, 3.0)}, r"bound_factors\[0\] must be >= 0"),
        ({"bounds": ((0.0, 1.0),) * 4}, "bounds must be 5"),
        ({"bounds": ((1.0, 0.0),) * 5}, r"bounds\[0\] must have low <= high"),
    ],
)
def test_gains_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AdaptiveGains(**kwargs)


def test_bounds_that_exclude_the_nominal_are_rejected():
    env = gym.make("TwoLinkArm-v0")
    bounds = ((0.0, 10.0), (0.0, 10.0), (0.0, 10.0), (0.0, 10.0), (0.0, 100.0))
    with pytest.raises(ValueError, match=r"bounds\[3\] .* excludes the nominal value 19.6"):
        baselines.make("adaptive", env, bounds=bounds)
    policy = baselines.make("adaptive", env, bounds=bounds, nominal=ArmParams(g=5.0))
    np.testing.assert_array_equal(policy.bounds, bounds)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ADAPTIVE_GAINS.kd = (1.0, 1.0)  # type: ignore[misc]
    with pytest.raises(TypeError, match="gains must be AdaptiveGains"):
        AdaptiveController(dt=0.01, max_torque=1.0, nominal=ArmParams(), gains=object())


# -- the claims ------------------------------------------------------------------------


def test_heavy_payload_reached_and_held_where_fixed_gains_fail():
    """thesis-heavy (plant 10 kg, model 1 kg): adaptive ends within 0.02 rad over the last
    second (measured mean |e| 0.0019, 0.0095 rad); pid, smc, smc-bl and ctc do not (> 1 rad)."""
    per_episode, policy, states = run_scenario("thesis-heavy")
    assert joint(per_episode, "success").all(), joint(per_episode, "steady_state_error")
    for name in ("pid", "smc", "smc-bl", "ctc"):
        fixed, _, _ = run_scenario("thesis-heavy", name)
        assert not joint(fixed, "success").any(), name
        assert joint(fixed, "steady_state_error").max() > 1.0, name
    # The gravity parameters are learned (within 10 %); the inertia ones need not be.
    a_hat = policy.estimates(states[-1][0])
    true = parameters(ArmParams(m1=10.0, m2=10.0))
    np.testing.assert_allclose(a_hat[3:], true[3:], rtol=0.1)


def test_random_masses_success_rate_over_200_episodes():
    """Masses × U(0.5, 2), model 1 kg, 200 N·m limits: >= 95 % success (measured 200/200)."""
    per_episode, _, _ = run_scenario("random-masses", episodes=200)
    rate = joint(per_episode, "success").all(axis=1).mean()
    assert rate >= 0.95, rate


def test_nominal_iae_against_ctc():
    """thesis-nominal: IAE within 10 % of ctc's *or better* holds; "matches" in the two-sided
    sense does not: adaptive's IAE is 31-35 % below ctc's (measured 1.07, 1.01 vs 1.55, 1.54
    rad·s), because its default K_D makes the s-loop twice as fast as ctc's poles, at the
    price of a far larger peak torque (463 vs 120 N·m on joint 1)."""
    adaptive, _, _ = run_scenario("thesis-nominal")
    ctc, _, _ = run_scenario("thesis-nominal", "ctc")
    ratio = joint(adaptive, "iae") / joint(ctc, "iae")
    assert np.all(ratio <= 1.10), ratio
    assert np.all(ratio < 0.9), ratio  # the two-sided "within 10 %" does not hold
    assert np.all(joint(adaptive, "peak_torque") > 2 * joint(ctc, "peak_torque"))


@pytest.mark.slow
def test_estimates_stay_bounded_under_the_disturbance_for_60_s():
    """thesis-disturbance, 60 s: the tracking holds and every estimate stays within its bounds.

    The projection acts in the first 0.12 s only (the start, where s = Λ e0 is large, pushes
    ``(m1+m2) l1²`` and ``m2 l1 l2`` down to their lower bounds; measured: 10 steps at a bound,
    the last at step 11); after that the estimates stay inside by themselves. They are not
    constant: ``m2 l2²`` drifts steadily (measured +0.41 kg·m² over the last 30 s, the classic
    drift of an unmodified gradient law under a disturbance); the projection is what bounds it
    over a longer run (at this rate it reaches its 20 kg·m² bound after roughly 20 minutes)."""
    per_episode, policy, states = run_scenario("thesis-disturbance", duration=60.0)
    assert joint(per_episode, "success").all()
    a_hat = policy.estimates(np.array([s[0] for s in states]))
    low, high = policy.bounds[:, 0], policy.bounds[:, 1]
    assert np.all((a_hat >= low) & (a_hat <= high))
    at_bound = (np.isclose(a_hat, low) | np.isclose(a_hat, high)).any(axis=1)
    assert at_bound[:12].any()  # the projection does act, at the start
    assert not at_bound[12:].any()
    assert np.all(np.abs(a_hat).max(axis=0) < 0.5 * high)
    drift = a_hat[-1] - a_hat[3000]
    assert 0.1 < drift[1] < 1.0, drift
