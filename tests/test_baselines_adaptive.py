"""The Slotine–Li adaptive controller: regressors, skew-symmetry, composite adaptation, the
torque limit, claims (issues 14, 22).

Scenario runs use the native vector env (arm ``i`` reset with ``seed + i`` is episode ``i`` of the
scenario) and the project's metrics; a claim that does not hold is pinned as not holding.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from baselines.adaptive import (
    ADAPTIVE_GAINS,
    MEMORY_LAYOUT,
    PARAMETER_NAMES,
    AdaptiveController,
    AdaptiveGains,
    lagrangian_regressors,
    parameters,
    regressor,
)
from two_link_env import metrics
from two_link_env.dynamics import coriolis, coriolis_matrix, gravity, mass_matrix
from two_link_env.params import ArmParams
from two_link_env.plant_info import params_from_info
from two_link_env.scenarios import get_scenario


def run_scenario(
    name, policy_name="adaptive", *, episodes=None, duration=None, seed=None, scenario=None,
    **overrides,
):  # fmt: skip
    """Roll a scenario out on the vector env; returns (joint metrics per episode, states)."""
    scenario = get_scenario(name) if scenario is None else scenario
    if seed is not None:
        scenario = scenario.with_overrides(seed=seed)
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
    # the first step: no prediction term yet (the filters start) and no command beyond the limit
    policy = AdaptiveController(
        dt=0.01, max_torque=1e4, nominal=nominal, gains=AdaptiveGains(gamma=0.01)
    )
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
    np.testing.assert_array_equal(policy.estimates(state[:, :5]), policy.estimates(state))
    with pytest.raises(ValueError, match=r"state must have shape \(\.\.\., 34\) or \(\.\.\., 5\)"):
        policy.estimates(np.zeros(3))


def test_reset_and_episode_start_clear_the_adaptation():
    obs = _observations(3, seed=2)
    policy = baselines.make("adaptive", gym.make("TwoLinkArm-v0"))
    fresh, _ = policy.predict(obs)
    for _ in range(30):
        _, state = policy.predict(obs)
    assert np.abs(state[:, MEMORY_LAYOUT["estimate_offset"]]).max() > 0.1  # the estimates moved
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


# -- composite adaptation and the torque limit (issue 22) ---------------------------------------


def _kinetic(q, dq, p):
    return 0.5 * np.einsum("ni,nij,nj->n", dq, mass_matrix(q, p), dq)


def test_lagrangian_regressors_are_momentum_and_lagrange_terms():
    """Z a = M q̇ and Q a = G - ∂T/∂q = c + G - Ṁ q̇, with M, c, G from the dynamics module and
    ∂T/∂q, Ṁ by central differences of its mass matrix, on random arms and states."""
    rng = np.random.default_rng(7)
    q, dq, _, _ = random_states(300, seed=7)
    h = 1e-6
    for _ in range(4):
        p = random_params(rng)
        a = parameters(p)
        z, lq = lagrangian_regressors(q, dq)
        assert z.shape == lq.shape == (300, 2, 5)
        m = mass_matrix(q, p)
        np.testing.assert_allclose(z @ a, np.einsum("nij,nj->ni", m, dq), rtol=1e-12, atol=1e-9)
        dtdq = np.stack(
            [
                (_kinetic(q + h * u, dq, p) - _kinetic(q - h * u, dq, p)) / (2 * h)
                for u in np.eye(2)
            ],
            axis=-1,
        )
        np.testing.assert_allclose(lq @ a, gravity(q, p) - dtdq, rtol=1e-6, atol=1e-5)
        mdot_dq = np.einsum("nij,nj->ni", _mass_matrix_rate(q, dq, p), dq)
        expected = coriolis(q, dq, p) + gravity(q, p) - mdot_dq
        np.testing.assert_allclose(lq @ a, expected, rtol=1e-6, atol=1e-5)


def _plant_parameters(info, n):
    return np.array([parameters(params_from_info(info, arm=i)) for i in range(n)])


def _prediction_residual(dt, n=20, duration=3.0):
    """max |W a - τ_f| (N·m) with the *plant's* a on random-masses (model 1 kg, 200 N·m binding),
    the largest |τ_f|, and the number of arm-steps at the torque limit."""
    scenario = get_scenario("random-masses").with_overrides(dt=dt)
    steps = round(duration / dt)
    venv = gym.make_vec(
        "TwoLinkArm-v0", num_envs=n, vectorization_mode="vector_entry_point",
        max_episode_steps=steps, **scenario.env_kwargs(),
    )  # fmt: skip
    policy = baselines.make("adaptive", venv, nominal=scenario.nominal)
    obs, info = venv.reset(seed=scenario.seed)
    a = _plant_parameters(info, n)
    state, residual, largest, saturated = None, 0.0, 0.0, 0
    for k in range(steps):
        action, state = policy.predict(obs, state=state, episode_start=np.full(n, k == 0))
        obs, _, _, _, info = venv.step(action)
        saturated += int(np.any(np.abs(info["tau"]) >= 200.0 * (1 - 1e-9), axis=1).sum())
        w, torque_f = policy.filtered_regression(state, obs)
        residual = max(residual, np.abs(np.einsum("nij,nj->ni", w, a) - torque_f).max())
        largest = max(largest, np.abs(torque_f).max())
    venv.close()
    return residual, largest, saturated


def test_filtered_regression_predicts_the_applied_torque_to_second_order():
    """W a = τ_f for the plant's parameters, saturation included (τ_f filters the applied torque):
    measured max residuals 0.011, 0.0023, 0.00059 N·m at dt = 0.01, 0.005, 0.0025 s, against
    |τ_f| up to 33 N·m and 232-875 saturated arm-steps."""
    fine, largest, saturated = _prediction_residual(0.0025)
    coarse, _, _ = _prediction_residual(0.005)
    assert saturated > 100
    assert largest > 20.0
    assert coarse < 2e-4 * largest, coarse
    assert math.log2(coarse / fine) > 1.8, (coarse, fine)


def _started_state(policy, obs, steps=5):
    """A memory past the episode start (filters running), driven by ``obs``."""
    state = None
    for k in range(steps):
        _, state = policy.predict(obs + 0.01 * k, state=state)
    return state


def test_composite_step_follows_its_formula():
    """â' = Π(â - dt Γ (χ Yᵀ s + κ Wᵀ ε / (1 + tr(W Γ Wᵀ)))), ε = W â - τ_f, χ = 1 (no limit)."""
    policy = AdaptiveController(dt=0.01, max_torque=1e4, nominal=ArmParams(m1=1.4))
    obs = _observations(6, seed=4).astype(np.float64)
    state = _started_state(policy, obs)
    nxt = obs + 0.05
    w, torque_f = policy.filtered_regression(state, nxt)
    a_hat = policy.estimates(state)
    _, new = policy.predict(nxt, state=state)
    q, dq, e = nxt[:, 4:6], nxt[:, 6:8], nxt[:, 14:16]
    lam, gamma = np.array(policy.gains.lam), np.array(policy.gains.gamma)
    de = dq - nxt[:, 10:12]
    y = regressor(q, dq, nxt[:, 10:12] - lam * e, nxt[:, 12:14] - lam * de)
    eps = np.einsum("nij,nj->ni", w, a_hat) - torque_f
    norm = 1.0 + np.einsum("nij,jk,nik->n", w, gamma, w)
    grad = (
        np.einsum("nij,ni->nj", y, de + lam * e)
        + 10.0 * np.einsum("nij,ni->nj", w, eps) / norm[:, None]
    )
    expected = np.clip(a_hat - 0.01 * grad @ gamma.T, policy.bounds[:, 0], policy.bounds[:, 1])
    np.testing.assert_allclose(policy.estimates(new), expected, rtol=1e-12, atol=1e-12)
    assert np.abs(eps).max() > 0.1  # the prediction term does act here
    np.testing.assert_array_equal(new[:, MEMORY_LAYOUT["started"]], 1.0)


def test_tracking_term_is_frozen_while_a_command_is_beyond_the_limit():
    """Rows whose commanded torque exceeds the limit keep their estimate (prediction off);
    the others take the Euler step; with the freeze off, every row moves."""
    obs = _observations(8, seed=5).astype(np.float64)
    free = AdaptiveController(
        dt=0.01, max_torque=1e4, nominal=ArmParams(), gains=AdaptiveGains(prediction_rate=0.0)
    )
    tau = free.torque(obs)
    free.reset()
    limit = float(np.median(np.abs(tau).max(axis=1)))
    beyond = np.any(np.abs(tau) > limit, axis=1)
    assert 0 < beyond.sum() < 8
    frozen = AdaptiveController(
        dt=0.01, max_torque=limit, nominal=ArmParams(), gains=AdaptiveGains(prediction_rate=0.0)
    )
    _, state = frozen.predict(obs)
    _, reference = free.predict(obs)
    offset = MEMORY_LAYOUT["estimate_offset"]
    np.testing.assert_array_equal(state[beyond, offset], 0.0)
    np.testing.assert_array_equal(state[~beyond, offset], reference[~beyond, offset])
    gains = AdaptiveGains(prediction_rate=0.0, freeze_when_saturated=False)
    unfrozen = AdaptiveController(dt=0.01, max_torque=limit, nominal=ArmParams(), gains=gains)
    _, state = unfrozen.predict(obs)
    np.testing.assert_array_equal(state[:, offset], reference[:, offset])


def test_the_tracking_error_law_alone_is_reachable():
    """prediction_rate=0, freeze_when_saturated=False: 40 steps of â' = Π(â - dt Γ Yᵀ s) exactly
    (the law before issue 22), the filter columns untouched."""
    gains = AdaptiveGains(prediction_rate=0.0, freeze_when_saturated=False)
    policy = AdaptiveController(dt=0.01, max_torque=50.0, nominal=ArmParams(), gains=gains)
    obs = _observations(4, seed=6).astype(np.float64)
    lam, gamma = np.array(gains.lam), np.array(gains.gamma)
    a_hat, state = policy.nominal_parameters.copy(), None
    for k in range(40):
        x = obs + 0.02 * k
        _, state = policy.predict(x, state=state)
        q, dq, e = x[:, 4:6], x[:, 6:8], x[:, 14:16]
        de = dq - x[:, 10:12]
        y = regressor(q, dq, x[:, 10:12] - lam * e, x[:, 12:14] - lam * de)
        a_hat = a_hat - 0.01 * np.einsum("nij,ni->nj", y, de + lam * e) @ gamma.T
        a_hat = np.clip(a_hat, policy.bounds[:, 0], policy.bounds[:, 1])
    np.testing.assert_allclose(policy.estimates(state), a_hat, rtol=1e-12)
    np.testing.assert_array_equal(state[:, MEMORY_LAYOUT["estimate_offset"].stop :], 0.0)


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
        ({"prediction_rate": -1.0}, "prediction_rate must be >= 0"),
        ({"prediction_rate": float("nan")}, "prediction_rate must be finite"),
        ({"filter_bandwidth": 0.0}, "filter_bandwidth must be > 0"),
    ],
)
def test_gains_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AdaptiveGains(**kwargs)


def test_freeze_flag_and_the_prediction_step_are_validated():
    with pytest.raises(TypeError, match="freeze_when_saturated must be a bool, got str"):
        AdaptiveGains(freeze_when_saturated="yes")
    gains = AdaptiveGains(prediction_rate=200.0)  # fine at dt = 0.005, not at 0.01
    AdaptiveController(dt=0.005, max_torque=1.0, nominal=ArmParams(), gains=gains)
    with pytest.raises(ValueError, match=r"prediction_rate \* dt must be < 2 .* below 200 1/s"):
        AdaptiveController(dt=0.01, max_torque=1.0, nominal=ArmParams(), gains=gains)
    with pytest.raises(ValueError, match=r"prediction_rate \* dt must be < 2"):
        baselines.make("adaptive", gym.make("TwoLinkArm-v0"), prediction_rate=300.0)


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
    second (measured mean |e| 0.0024, 0.0024 rad; the tracking-error law alone: 0.0019,
    0.0095); pid, smc, smc-bl and ctc do not (> 1 rad)."""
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


def _success_rate(name, scenario=None, **overrides):
    """Success over episodes 9000-9499 with the project's engine (a diverged episode fails)."""
    from agents.eval.engine import evaluate

    def build(env, nominal):
        return baselines.make("adaptive", env, nominal=nominal, **overrides)

    scenario = get_scenario(name) if scenario is None else scenario
    return evaluate(build, scenario, episodes=500, seed=9000, trajectories="none").success().mean()


TRACKING_ERROR_LAW_ALONE = {"prediction_rate": 0.0, "freeze_when_saturated": False}
"""The update before issue 22: Slotine and Li's tracking-error term, also while saturated."""


def test_success_on_500_fresh_random_targets_and_random_masses_episodes():
    """Seeds 9000-9499, 200 N·m: random-targets (nominal arm) >= 95 % (measured 500/500; the
    tracking-error law alone: 400/500) and random-masses stays at 100 % (500/500)."""
    assert _success_rate("random-targets") >= 0.95
    assert _success_rate("random-masses") == 1.0


@pytest.mark.slow
def test_random_targets_failures_came_from_the_transient_not_mainly_the_limit():
    """The tracking-error law alone fails 100 of the 500 episodes (80.0 %); freezing it while
    saturated lifts that to 87.2 % only (4 episodes then diverge), and removing the torque limit
    makes it worse (75.4 %): the windup under saturation adds to the failures, the transient of
    ``Yᵀ s`` causes them. The prediction term alone (not frozen) gives 98.8 %."""
    assert _success_rate("random-targets", **TRACKING_ERROR_LAW_ALONE) <= 0.85
    assert 0.85 < _success_rate("random-targets", prediction_rate=0.0) < 0.95
    base = get_scenario("random-targets")
    unlimited = dataclasses.replace(
        base, config=dataclasses.replace(base.config, max_torque=(1e4, 1e4))
    )
    assert _success_rate("random-targets", scenario=unlimited, **TRACKING_ERROR_LAW_ALONE) <= 0.8
    assert _success_rate("random-targets", freeze_when_saturated=False) >= 0.95


def test_random_masses_success_rate_over_200_episodes():
    """Masses × U(0.5, 2), model 1 kg, 200 N·m limits: >= 95 % success (measured 200/200)."""
    per_episode, _, _ = run_scenario("random-masses", episodes=200)
    rate = joint(per_episode, "success").all(axis=1).mean()
    assert rate >= 0.95, rate


def test_nominal_iae_against_ctc():
    """thesis-nominal: IAE within 10 % of ctc's *or better* holds; "matches" in the two-sided
    sense does not: adaptive's IAE is 35-36 % below ctc's (measured 1.003, 0.986 vs 1.549,
    1.542 rad·s), because its default K_D makes the s-loop twice as fast as ctc's poles, at the
    price of a far larger peak torque (464 vs 120 N·m on joint 1)."""
    adaptive, _, _ = run_scenario("thesis-nominal")
    ctc, _, _ = run_scenario("thesis-nominal", "ctc")
    ratio = joint(adaptive, "iae") / joint(ctc, "iae")
    assert np.all(ratio <= 1.10), ratio
    assert np.all(ratio < 0.9), ratio  # the two-sided "within 10 %" does not hold
    assert np.all(joint(adaptive, "peak_torque") > 2 * joint(ctc, "peak_torque"))


@pytest.mark.slow
def test_estimates_stay_bounded_under_the_disturbance_for_60_s():
    """thesis-disturbance, 60 s: the tracking holds and every estimate stays within its bounds.

    The 2 N·m, 1 Hz disturbance is in neither the model nor the applied torque, so both terms
    of the update fit it with the parameters. The gravity estimates stay near the truth
    (measured 1.9 % low and 0.6 % high at the end) and never reach a bound. The inertia ones,
    which a motion near rest hardly excites, wander: ``(m1+m2) l1²`` reaches its lower bound
    (0.1 × nominal) and sits there for 22 % of the run after the first second, ``m2 l2²`` ends
    4.0 times too large and still drifts (measured +0.19 kg·m² over the last 30 s). The
    projection is what bounds them."""
    per_episode, policy, states = run_scenario("thesis-disturbance", duration=60.0)
    assert joint(per_episode, "success").all()
    a_hat = policy.estimates(np.array([s[0] for s in states]))
    low, high = policy.bounds[:, 0], policy.bounds[:, 1]
    assert np.all((a_hat >= low) & (a_hat <= high))
    at_bound = np.isclose(a_hat, low) | np.isclose(a_hat, high)
    assert not at_bound[:, 3:].any()  # the gravity estimates
    np.testing.assert_allclose(a_hat[-1, 3:], parameters(ArmParams())[3:], rtol=0.05)
    assert at_bound[100:, 0].mean() > 0.1  # the projection does act, on (m1+m2) l1²
    assert np.all(np.abs(a_hat).max(axis=0) < 0.5 * high)
    drift = a_hat[-1] - a_hat[3000]
    assert 0.05 < abs(drift[1]) < 1.0, drift
