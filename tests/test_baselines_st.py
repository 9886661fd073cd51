"""The super-twisting sliding-mode controller: law, gains, integrator, claims (issues 14, 22).

Scenario runs use the native vector env and the project's metrics. A claim that does not hold is
pinned as not holding (with the measured numbers), never tuned away.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from baselines.supertwisting import (
    DISCRETIZATIONS,
    SUPER_TWISTING_GAINS,
    SuperTwistingController,
    SuperTwistingGains,
)
from two_link_env import metrics
from two_link_env.dynamics import inverse_dynamics
from two_link_env.params import ArmParams
from two_link_env.scenarios import get_scenario


def run_scenario(name, policy_name, *, dt=None, duration=None):
    """One episode of a scenario on the vector env: (joint metrics, s per step, torques)."""
    scenario = get_scenario(name).with_overrides(dt=dt)
    steps = scenario.steps() if duration is None else round(duration / scenario.config.dt)
    venv = gym.make_vec(
        "TwoLinkArm-v0", num_envs=1, vectorization_mode="vector_entry_point",
        max_episode_steps=steps, **scenario.env_kwargs(),
    )  # fmt: skip
    policy = baselines.make(policy_name, venv, nominal=scenario.nominal)
    obs, _ = venv.reset(seed=scenario.seed)
    errors, torques, sliding = [obs[0, 14:16].copy()], [], []
    lam = np.array(policy.gains.lam)
    for k in range(steps):
        sliding.append(obs[0, 6:8] - obs[0, 10:12] + lam * obs[0, 14:16])
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        obs, _, _, _, info = venv.step(action)
        errors.append(obs[0, 14:16].copy())
        torques.append(info["tau"][0].copy())
    venv.close()
    e, tau = np.array(errors, dtype=np.float64), np.array(torques)
    tau_held = np.concatenate([tau, tau[-1:]])
    t = np.arange(steps + 1) * scenario.config.dt
    joints = metrics.episode_metrics(t, e, tau_held, max_torque=scenario.config.max_torque)
    return joints, np.array(sliding, dtype=np.float64), tau


def joint(joints, key):
    return np.array([joints[0][key], joints[1][key]])


@pytest.fixture(scope="module")
def runs():
    return {
        (scenario, name): run_scenario(scenario, name)[0]
        for scenario in ("thesis-nominal", "thesis-disturbance")
        for name in ("smc", "smc-bl", "smc-st", "smc-st-implicit")
    }


# -- gains and law -----------------------------------------------------------------------------


def test_gains_follow_levants_rule_unless_given():
    assert SUPER_TWISTING_GAINS.resolved_k1 == pytest.approx((7.5, 7.5))
    assert SUPER_TWISTING_GAINS.resolved_k2 == pytest.approx((27.5, 27.5))
    gains = SuperTwistingGains(perturbation_rate=(4.0, 100.0))
    assert gains.resolved_k1 == pytest.approx((3.0, 15.0))
    assert gains.resolved_k2 == pytest.approx((4.4, 110.0))
    explicit = SuperTwistingGains(k1=2.0, k2=(3.0, 4.0))
    assert (explicit.resolved_k1, explicit.resolved_k2) == ((2.0, 2.0), (3.0, 4.0))
    policy = baselines.make("smc-st", gym.make("TwoLinkArm-v0"), perturbation_rate=16.0)
    assert policy.k1 == pytest.approx((6.0, 6.0))
    assert policy.k2 == pytest.approx((17.6, 17.6))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lam": 0.0}, r"lam\[0\] must be > 0"),
        ({"perturbation_rate": -1.0}, r"perturbation_rate\[0\] must be > 0"),
        ({"perturbation_rate": (1.0, math.nan)}, r"perturbation_rate\[1\] must be finite"),
        ({"k1": -2.0}, r"k1\[0\] must be > 0"),
        ({"k2": (1.0, math.inf)}, r"k2\[1\] must be finite"),
        ({"discretization": "tustin"}, r"discretization must be one of \('explicit', 'implicit'\)"),
    ],
)
def test_gains_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SuperTwistingGains(**kwargs)
    with pytest.raises(ValueError, match=match):
        baselines.make("smc-st", gym.make("TwoLinkArm-v0"), **kwargs)


def test_law_and_integrator_step():
    """τ = inverse dynamics of q̈d - λė - k1 |s|^½ sign(s) + v, then v ← v - dt k2 sign(s)."""
    nominal = ArmParams(m2=0.6)
    policy = SuperTwistingController(dt=0.02, max_torque=1e4, nominal=nominal)
    rng = np.random.default_rng(0)
    obs = np.zeros((5, 16))
    obs[:, 4:14] = rng.uniform(-2, 2, (5, 10))
    obs[:, 14:16] = obs[:, 4:6] - obs[:, 8:10]
    q, dq, dqd, ddqd, e = obs[:, 4:6], obs[:, 6:8], obs[:, 10:12], obs[:, 12:14], obs[:, 14:16]
    s = dq - dqd + 4.0 * e
    v = np.array([[0.3, -0.2]] * 5)
    u = -7.5 * np.sqrt(np.abs(s)) * np.sign(s) + v
    tau = policy.torque(obs, state=v)
    expected = inverse_dynamics(q, dq, ddqd - 4.0 * (dq - dqd) + u, nominal)
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    _, state = policy.predict(obs, state=v)
    np.testing.assert_allclose(state, v - 0.02 * 27.5 * np.sign(s))
    with pytest.raises(TypeError, match="gains must be SuperTwistingGains"):
        SuperTwistingController(dt=0.01, max_torque=1.0, nominal=nominal, gains=object())


def test_reset_and_episode_start_clear_the_integrator():
    env = gym.make("TwoLinkArm-v0", task="random")
    obs = np.array([env.reset(seed=i)[0] for i in range(3)])
    policy = baselines.make("smc-st", env)
    fresh, _ = policy.predict(obs)
    for _ in range(20):
        _, state = policy.predict(obs)
    assert np.abs(state).max() > 1.0
    again, _ = policy.predict(obs, episode_start=np.array([True, False, False]))
    np.testing.assert_array_equal(again[0], fresh[0])
    assert not np.allclose(again[1], fresh[1])
    policy.reset()
    np.testing.assert_array_equal(policy.predict(obs)[0], fresh)


# -- the claims at dt = 0.01 -----------------------------------------------------------


def test_torque_variation_against_smc_bl_on_nominal(runs):
    """Claim: torque variation within 2× that of smc-bl. Holds on joint 2 (measured 8.2 vs
    5.4 N·m/s, 1.5×); does NOT hold on joint 1 (65.9 vs 16.0 N·m/s, 4.1×). Once converged
    the sampled super-twisting keeps a period-2 oscillation in which v changes by k2 dt and
    the torque by about 0.55 N·m every step (55 N·m/s), while smc-bl's torque settles to a
    constant. Sign smc is 6561 N·m/s: super-twisting is 100 times smoother than it."""
    st = joint(runs["thesis-nominal", "smc-st"], "torque_variation")
    bl = joint(runs["thesis-nominal", "smc-bl"], "torque_variation")
    sign = joint(runs["thesis-nominal", "smc"], "torque_variation")
    assert st[1] <= 2.0 * bl[1], (st, bl)
    assert st[0] > 2.0 * bl[0], (st, bl)  # the claim fails on joint 1
    assert np.all(st * 50 < sign)


def test_iae_against_smc_on_nominal(runs):
    """Claim: IAE within 10 % of smc's. One-sided it holds; it is not "alike": super-twisting
    is much faster (measured 1.45, 1.45 vs 2.75, 5.65 rad·s) because its reaching law
    ``-k1 |s|^½ sign(s) + v`` is far stronger than smc's ``K = (10, 4)`` at the start
    (|s(0)| = 4π)."""
    ratio = joint(runs["thesis-nominal", "smc-st"], "iae") / joint(
        runs["thesis-nominal", "smc"], "iae"
    )
    assert np.all(ratio <= 1.10), ratio
    assert np.all(ratio < 0.6), ratio  # "within 10 %" two-sided does not hold


def test_tail_error_against_smc_bl_under_the_disturbance(runs):
    """Claim: smaller tail error than smc-bl on thesis-disturbance (mean |e| over the last
    second). Joint 2, which the disturbance drives at the target pose: 30 times smaller
    (measured 1.1e-4 vs 3.4e-3 rad). Joint 1 feels almost none of it there (M⁻¹ (1, 1)ᵀ has a
    zero first entry): both stay under 1e-5 rad, and super-twisting's own sampling residual
    (7.0e-6) is not smaller than smc-bl's (5.8e-6): the claim does not hold on joint 1, at a
    level 2000 times under the 0.02 rad band."""
    st = joint(runs["thesis-disturbance", "smc-st"], "steady_state_error")
    bl = joint(runs["thesis-disturbance", "smc-bl"], "steady_state_error")
    assert st[1] * 10 < bl[1], (st, bl)
    assert np.all(np.maximum(st, bl)[0] < 1e-5), (st, bl)
    assert st[0] >= bl[0]  # joint 1: not smaller


def test_sampled_sliding_variable_is_second_order_in_dt():
    """The docstring's claim: once converged, max |s| scales like dt² (halving dt divides it by
    4; measured log2 ratios 2.00-2.06), while the torque's total variation per second stays
    about the same (within 25 %). thesis-disturbance, 6 s runs, tail = the last 2 s."""
    tails, variation = [], []
    for dt in (0.02, 0.01, 0.005):
        _, s, tau = run_scenario("thesis-disturbance", "smc-st", dt=dt, duration=6.0)
        n = round(2.0 / dt)
        tails.append(np.abs(s[-n:]).max(axis=0))
        variation.append(np.abs(np.diff(tau[-n:], axis=0)).sum(axis=0) / 2.0)
    orders = np.log2(np.array(tails[:-1]) / np.array(tails[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), orders
    variation = np.array(variation)
    assert np.all(variation.max(axis=0) < 1.25 * variation.min(axis=0)), variation


# -- the implicit (backward-Euler) discretization ----------------------------------------------


def implicit_policy(dt=0.01, **gains):
    gains = SuperTwistingGains(discretization="implicit", **gains)
    return SuperTwistingController(dt=dt, max_torque=1e4, nominal=ArmParams(), gains=gains)


def test_explicit_is_the_default_and_the_implicit_law_has_its_own_name():
    assert DISCRETIZATIONS == ("explicit", "implicit")
    assert SUPER_TWISTING_GAINS.discretization == "explicit"
    env = gym.make("TwoLinkArm-v0")
    assert baselines.make("smc-st", env).gains.discretization == "explicit"
    implicit = baselines.make("smc-st-implicit", env)
    assert implicit.gains == SuperTwistingGains(discretization="implicit")
    assert baselines.make("smc-st", env, discretization="implicit").gains == implicit.gains


def _implicit_residual(x, z, dt, k1, k2):
    """x + dt k1 |x|^½ sign(x) + dt² k2 sign(x) - z: the implicit equation off the zero set."""
    sign = math.copysign(1.0, x)
    return x + dt * k1 * math.sqrt(abs(x)) * sign + dt * dt * k2 * sign - z


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.1])
def test_implicit_step_solves_the_set_valued_equation_exactly(dt):
    """s̄ + dt k1 |s̄|^½ sign(s̄) + dt² k2 Sgn(s̄) ∋ s + dt v, with v' = v - dt k2 ξ, ξ ∈ Sgn(s̄),
    u = (s̄ - s) / dt; and s̄ is the root that an outside solver (SciPy's brentq) finds."""
    from scipy.optimize import brentq

    policy = implicit_policy(dt, k1=(7.5, 2.0), k2=(27.5, 300.0))
    k1, k2 = np.array(policy.k1), np.array(policy.k2)
    rng = np.random.default_rng(5)
    # the first 200 rows land in the zero set |s + dt v| <= dt² k2, the others outside it
    inside = rng.uniform(-1, 1, (200, 2))
    outside = rng.choice([-1, 1], (200, 2)) * np.exp(rng.uniform(1e-9, 12, (200, 2)))
    z = np.concatenate([inside, outside]) * dt * dt * k2
    v = rng.normal(scale=5.0, size=z.shape)
    s = z - dt * v
    s_bar, u, v_next = policy.implicit_step(s, v)
    zero = s_bar == 0.0
    assert zero[:200].all()
    assert not zero[200:].any()
    xi = (v - v_next) / (dt * k2)
    # on the zero set: ξ in [-1, 1] solves dt² k2 ξ = z
    np.testing.assert_allclose((dt * dt * k2 * xi)[zero], z[zero], rtol=1e-9)
    assert np.all(np.abs(xi[zero]) <= 1.0 + 1e-12)
    # off it: ξ = sign(s̄) = sign(z), the equation holds to rounding, and it is brentq's root
    np.testing.assert_allclose(xi[~zero], np.sign(s_bar[~zero]), rtol=1e-9)
    np.testing.assert_array_equal(np.sign(s_bar[~zero]), np.sign(z[~zero]))
    lhs = s_bar + dt * k1 * np.sqrt(np.abs(s_bar)) * np.sign(s_bar) + dt * dt * k2 * np.sign(s_bar)
    np.testing.assert_allclose(lhs[~zero], z[~zero], rtol=1e-12)
    for i, j in zip(*np.nonzero(~zero[200:220]), strict=True):
        zi = z[200 + i, j]
        args = (zi, dt, k1[j], k2[j])
        root = brentq(_implicit_residual, -abs(zi), abs(zi), args=args, xtol=1e-300, rtol=1e-15)
        assert s_bar[200 + i, j] == pytest.approx(root, rel=1e-12)
    np.testing.assert_allclose(s + dt * u, s_bar, rtol=1e-9, atol=1e-12 * np.abs(s).max())
    np.testing.assert_allclose(u, -k1 * np.sqrt(np.abs(s_bar)) * np.sign(s_bar) + v_next)


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.1])
def test_unperturbed_implicit_loop_reaches_the_origin_exactly_in_finite_time(dt):
    """The discrete loop without perturbation, (s, v) -> (s̄, v'): from far away and from close
    by it reaches (0, 0) exactly after finitely many steps and stays there (Brogliato et al.
    2020), after about the continuous law's reaching time whatever dt (measured 1.25-1.3 s,
    0.01-0.1 s, 2.0 s and 12.4-12.6 s for the four starts). Explicit Euler on the same loop,
    s' = s + dt u, never rests."""
    policy = implicit_policy(dt)
    starts = np.array([[4 * np.pi, -3.0], [-1e-3, 0.0], [0.0, 40.0], [-25.0, -250.0]])  # (s, v)
    s = np.repeat(starts[:, :1], 2, axis=1)
    v = np.repeat(starts[:, 1:], 2, axis=1)
    es, ev = s.copy(), v.copy()
    steps = round(30.0 / dt)
    last_off = np.zeros(s.shape, dtype=int)  # the last step at which (s, v) != (0, 0)
    explicit_tail = []
    for k in range(1, steps + 1):
        s, _, v = policy.implicit_step(s, v)
        last_off[(s != 0.0) | (v != 0.0)] = k
        sign = np.sign(es)
        es, ev = es + dt * (-7.5 * np.sqrt(np.abs(es)) * sign + ev), ev - dt * 27.5 * sign
        if k > steps - 100:
            explicit_tail.append(es)
    np.testing.assert_array_equal(s, 0.0)
    np.testing.assert_array_equal(v, 0.0)
    assert np.all(last_off * dt < 15.0), last_off * dt  # at the origin for the last 15 s at least
    flips = np.sum(np.diff(np.sign(explicit_tail), axis=0) != 0, axis=0)
    assert np.all(np.array(explicit_tail) != 0.0)
    assert np.all(flips >= 30), flips  # the explicit loop keeps switching over its last 100 steps


def test_implicit_law_and_memory_on_the_arm():
    """τ = inverse dynamics of q̈d - λė + u with u and v' from the implicit step on s."""
    nominal = ArmParams(m2=0.6)
    gains = SuperTwistingGains(discretization="implicit")
    policy = SuperTwistingController(dt=0.02, max_torque=1e4, nominal=nominal, gains=gains)
    rng = np.random.default_rng(0)
    obs = np.zeros((5, 16))
    obs[:, 4:14] = rng.uniform(-2, 2, (5, 10))
    obs[:, 14:16] = obs[:, 4:6] - obs[:, 8:10]
    q, dq, dqd, ddqd, e = obs[:, 4:6], obs[:, 6:8], obs[:, 10:12], obs[:, 12:14], obs[:, 14:16]
    s = dq - dqd + 4.0 * e
    v = np.array([[0.3, -0.2]] * 5)
    _, u, v_next = policy.implicit_step(s, v)
    expected = inverse_dynamics(q, dq, ddqd - 4.0 * (dq - dqd) + u, nominal)
    np.testing.assert_allclose(policy.torque(obs, state=v), expected, rtol=1e-12)
    _, state = policy.predict(obs, state=v)
    np.testing.assert_array_equal(state, v_next)


def test_implicit_law_removes_the_numerical_chattering_on_nominal(runs):
    """thesis-nominal, joint-1 torque variation against smc-bl's: explicit 4.1× (65.9 vs 16.0
    N·m/s), implicit 1.06× (17.0); joint 2: 1.52× and 1.60× (8.25 and 8.70 vs 5.43). The claim
    "within 2× of smc-bl's" holds on both joints for the implicit law. Tracking is unchanged
    (IAE within 1 %: 1.458, 1.448 vs 1.450, 1.446 rad·s), and the tail error drops from 7.4e-6
    to 2e-10 rad: the exact model leaves almost nothing for s to absorb."""
    implicit = runs["thesis-nominal", "smc-st-implicit"]
    explicit = runs["thesis-nominal", "smc-st"]
    bl = joint(runs["thesis-nominal", "smc-bl"], "torque_variation")
    ratio = joint(implicit, "torque_variation") / bl
    assert np.all(ratio <= 2.0), ratio
    assert ratio[0] < 0.3 * joint(explicit, "torque_variation")[0] / bl[0]
    np.testing.assert_allclose(joint(implicit, "iae"), joint(explicit, "iae"), rtol=0.01)
    assert np.all(joint(implicit, "tail_error") < 1e-3 * joint(explicit, "tail_error"))


def test_implicit_residual_is_dt_times_the_perturbation():
    """thesis-disturbance: at the target ṡ2 is perturbed by ρ2 = 2 sin(2πt) rad/s² (M⁻¹(1, 1)ᵀ
    = (0, 1)); the implicit law holds s2 at dt·ρ2 of the last period, so the tail max |s2| is
    2 dt (first order: halving dt halves it), where the explicit one is second order. Its torque
    then varies only as much as the disturbance it cancels, 4 · 2 N·m · 1 Hz = 8 N·m/s (measured
    8.1-8.4; explicit 29-32 on joint 2, 79-85 on joint 1)."""
    tails, variation = [], []
    for dt in (0.02, 0.01, 0.005):
        _, s, tau = run_scenario("thesis-disturbance", "smc-st-implicit", dt=dt, duration=6.0)
        n = round(2.0 / dt)
        tails.append(np.abs(s[-n:, 1]).max())
        variation.append(np.abs(np.diff(tau[-n:], axis=0)).sum(axis=0) / 2.0)
        assert tails[-1] == pytest.approx(2.0 * dt, rel=0.01), (dt, tails[-1])
    orders = np.log2(np.array(tails[:-1]) / np.array(tails[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.05), orders
    np.testing.assert_allclose(np.array(variation), 8.0, rtol=0.06)
