"""The thesis's claims about its controllers, checked on our env.

Every tolerance is stated with its reason. Where a claim does not hold on our env, the test pins
what does happen (and the closing note of issue 4 reports it); gains are never tuned to pass.
Metrics are computed by the small helpers below (not two_link_env.metrics, on purpose: these
tests must not move when the metrics module does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest

import baselines
import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from baselines import DiscreteTimeWarning, design_switching_gains
from two_link_env import ArmParams, Sinusoid
from two_link_env.dynamics import forward_dynamics

HEAVY = {"params": ArmParams(m1=10.0, m2=10.0)}
"""The thesis's parametric variation: both plant masses 10 kg (the models stay at 1 kg)."""

BAND = 0.02
"""Absolute tolerance on the final joint error (rad), from the issue."""


@dataclass
class Run:
    dt: float
    e: np.ndarray  # (T+1, 2) error q - qd, e[0] the initial error
    tau: np.ndarray  # (T, 2) applied torque
    dq: np.ndarray  # (T+1, 2)
    terminated: bool

    @property
    def t(self) -> np.ndarray:
        return np.arange(len(self.e)) * self.dt

    def settling_time(self, fraction: float = 0.02) -> np.ndarray:
        """First time after which |e| stays within ``fraction`` of |e(0)| (inf: never)."""
        out = np.empty(2)
        for j in range(2):
            outside = np.flatnonzero(np.abs(self.e[:, j]) > fraction * abs(self.e[0, j]))
            if outside.size == 0:
                out[j] = 0.0
            elif outside[-1] == len(self.e) - 1:
                out[j] = math.inf
            else:
                out[j] = self.t[outside[-1] + 1]
        return out

    def iae(self) -> np.ndarray:
        return np.abs(self.e[1:]).sum(axis=0) * self.dt

    def overshoot(self) -> np.ndarray:
        """Largest excursion past the target, against the initial error's direction (rad)."""
        return np.maximum((-self.e * np.sign(self.e[0])).max(axis=0), 0.0)

    def torque_variation(self) -> np.ndarray:
        """Total variation of the applied torque per second (N·m/s)."""
        return np.abs(np.diff(self.tau, axis=0)).sum(axis=0) / (len(self.tau) * self.dt)

    def final_error(self, seconds: float) -> np.ndarray:
        """max |e| over the last ``seconds`` of the run (rad)."""
        n = round(seconds / self.dt)
        return np.abs(self.e[-n:]).max(axis=0)


def rollout(policy, env, seconds: float = 10.0, options=None) -> Run:
    obs, _ = env.reset(seed=0, options=options)
    policy.reset()
    e, dq, tau = [obs[14:16].copy()], [obs[6:8].copy()], []
    terminated = False
    for _ in range(round(seconds / env.unwrapped.dt)):
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        e.append(obs[14:16].copy())
        dq.append(obs[6:8].copy())
        tau.append(info["tau"])
        if terminated or truncated:
            break
    return Run(env.unwrapped.dt, np.array(e, float), np.array(tau), np.array(dq, float), terminated)


def make_env(dt: float = 0.01, seconds: float = 10.0, **kwargs):
    return gym.make("TwoLinkArm-v0", dt=dt, max_episode_steps=round(seconds / dt), **kwargs)


class _Runs(dict):
    """The nominal move of each controller, rolled out when first asked for."""

    def __missing__(self, name):
        env = make_env()
        self[name] = rollout(baselines.make(name, env), env)
        return self[name]


@pytest.fixture(scope="module")
def nominal_runs():
    return _Runs()


def _names():  # mpc-ipopt solves a program per step: its 10 s move is in the slow set
    return [
        pytest.param(n, marks=pytest.mark.slow) if n == "mpc-ipopt" else n
        for n in baselines.available()
    ]


# -- nominal move ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", _names())
def test_nominal_move_every_controller_reaches_and_stays(nominal_runs, name):
    """Thesis move (π per joint), 10 s: within 0.02 rad of the target and staying there."""
    run = nominal_runs[name]
    assert not run.terminated
    t_in = np.array([run.t[np.flatnonzero(np.abs(run.e[:, j]) > BAND)[-1] + 1] for j in range(2)])
    assert np.all(t_in < 9.0), t_in  # inside the band for (at least) the last second
    assert np.all(run.final_error(1.0) < BAND)


def _smc_settling_time_continuous(e0: float, lam: float, k: float, band: float) -> float:
    """2 % settling time of ``s = ė + λe``, ``ṡ = -K sign(s)`` from rest (exact model).

    Reaching phase ``t <= t_r = |λ e0| / K``: ``e = e0 - σ(K t/λ - K/λ² (1 - e^{-λt}))`` with
    ``σ = sign(e0)``; then ``e = e(t_r) e^{-λ (t - t_r)}``.
    """
    sigma = math.copysign(1.0, e0)
    t_r = abs(lam * e0) / k
    e_r = e0 - sigma * (k * t_r / lam - k / lam**2 * (1.0 - math.exp(-lam * t_r)))
    return t_r + math.log(abs(e_r) / band) / lam


def test_smc_settles_faster_than_pid_without_overshoot(nominal_runs):
    """SMC reaches the 2 % band before the thesis PID; the PID overshoots, SMC does not.

    The thesis says SMC brings joint 1 to the target "in about 1.5 s". With its own gains
    (λ = 4, K = 10) and the consistent law, the continuous-time answer is 1.83 s (joint 2 with
    K = 4: 3.49 s); the sampled loop matches it within 0.05 s (5 control periods). So the
    "1.5 s" does not hold for these gains; the test pins the 1.83 s.
    """
    pid = nominal_runs["pid"]
    e0 = pid.e[0]
    for name in ("smc", "smc-bl"):
        smc = nominal_runs[name]
        assert np.all(smc.settling_time() < pid.settling_time()), name
        # "no overshoot": nothing past the target beyond the 2 % band (sign chatters ~2 mrad).
        assert np.all(smc.overshoot() < 0.02 * np.abs(e0)), (name, smc.overshoot())
        expected = [
            _smc_settling_time_continuous(e0[j], 4.0, k, 0.02 * abs(e0[j]))
            for j, k in enumerate((10.0, 4.0))
        ]
        np.testing.assert_allclose(smc.settling_time(), expected, atol=0.05)
    assert expected[0] == pytest.approx(1.83, abs=0.01)  # not the thesis's ~1.5 s
    # The PID overshoots by far more than its 2 % band (measured: 1.08 and 0.76 rad).
    assert np.all(pid.overshoot() > 0.3), pid.overshoot()


def test_ctc_is_critically_damped_without_overshoot(nominal_runs):
    """Exact model: ë + 8ė + 16e = 0, whose 2 % settling time from rest is 1.458 s."""
    ctc = nominal_runs["ctc"]
    assert np.all(ctc.overshoot() < 1e-3)
    # (1 + ωt) e^{-ωt} = 0.02 at ω t = 5.834, t = 1.458 s; sampling delays it by < 2 periods.
    np.testing.assert_allclose(ctc.settling_time(), 1.458, atol=0.02)


# -- boundary layer: chattering gone, tracking alike -----------------------------------------


def test_boundary_layer_at_default_dt_keeps_tracking_and_removes_chattering(nominal_runs):
    """Factory smc-bl (Φ = 2 K dt) vs smc (sign) at dt = 0.01: IAE within 2 %, TV ÷ 100+."""
    smc, bl = nominal_runs["smc"], nominal_runs["smc-bl"]
    np.testing.assert_allclose(bl.iae(), smc.iae(), rtol=0.02)
    assert np.all(bl.torque_variation() * 100 < smc.torque_variation())


@pytest.mark.slow
def test_thesis_boundary_layer_works_only_where_the_discrete_condition_holds():
    """Thesis Φ = 0.01: at dt = 0.01 (K dt/Φ = 10) it chatters exactly like sign; at
    dt = 0.0005 (K dt/Φ = 0.5, the condition holds) it tracks like sign (IAE within 2 %) with
    a torque total variation more than 1000 times smaller. 5 s covers both settling times."""
    env = make_env(seconds=5.0)
    with pytest.warns(DiscreteTimeWarning):
        thin = baselines.make("smc-bl", env, phi=0.01)
    sign = rollout(baselines.make("smc", env), env, 5.0)
    thin_run = rollout(thin, env, 5.0)
    np.testing.assert_allclose(thin_run.torque_variation(), sign.torque_variation(), rtol=0.05)

    fast = make_env(dt=0.0005, seconds=5.0)
    sign = rollout(baselines.make("smc", fast), fast, 5.0)
    layer = rollout(baselines.make("smc-bl", fast, phi=0.01), fast, 5.0)
    np.testing.assert_allclose(layer.iae(), sign.iae(), rtol=0.02)
    assert np.all(layer.torque_variation() * 1000 < sign.torque_variation())


@pytest.mark.parametrize("ratio", [0.5, 0.9, 1.5, 1.9, 2.5])
def test_sampled_loop_inside_the_layer_follows_the_derivation(ratio):
    """Start on the target with s(0) = Φ/2 inside the layer; the derivation in baselines.smc
    predicts s_{k+1}/s_k = 1 - r (1 + λ dt/2) - λ² dt²/2 for r = K dt/Φ (e(0) = 0 so ė = s).
    Monotone for r < 1, alternating but decaying for 1 < r < 2, thrown out of the layer (lasting
    chattering) for r > 2."""
    dt, lam, k = 0.01, 4.0, np.array([10.0, 4.0])
    phi = k * dt / ratio
    env = make_env(seconds=3.0)
    if ratio > 1.0:
        with pytest.warns(DiscreteTimeWarning):
            policy = baselines.make("smc-bl", env, phi=tuple(phi))
    else:
        policy = baselines.make("smc-bl", env, phi=tuple(phi))
    target = (math.pi / 2, -math.pi / 2)
    obs, _ = env.reset(seed=0, options={"q0": target, "dq0": tuple(phi / 2)})
    s = []
    for _ in range(300):
        s.append(policy.sliding_variable(obs))
        obs, *_ = env.step(policy.predict(obs)[0])
    s = np.array(s)
    predicted = 1.0 - ratio * (1.0 + lam * dt / 2) - (lam * dt) ** 2 / 2
    # Two steps, where s is still far above the float32 resolution of the observation.
    np.testing.assert_allclose(s[1:3] / s[0:2], predicted, atol=0.01)
    late = np.abs(s[-100:]).max(axis=0)
    if ratio < 2.0:
        assert np.all(late < 1e-3 * phi)  # settled: no chattering left
    else:
        assert np.all(late > phi)  # limit cycle outside the layer


# -- heavy payload: plant 10 kg, model 1 kg --------------------------------------------------


@pytest.fixture(scope="module")
def design():
    """Masses anywhere in 1..10 times the model's (one common factor, a payload), default
    speed bound 4π rad/s (on the surface ė = -λe, so a π move with λ = 4 needs it)."""
    return design_switching_gains(ArmParams(), mass_factor=(1.0, 10.0), common_mass_factor=True)


def test_design_helper_exact_scaling_case(design):
    """One common factor a: M = a M̂, so Δ = M⁻¹M̂ - I = (1/a - 1) I exactly, D = 0.9 I."""
    np.testing.assert_allclose(design.input_gain_error, [[0.9, 0.0], [0.0, 0.9]], atol=1e-9)
    k = np.array(design.gains.k)
    np.testing.assert_allclose(k, (np.array(design.drift_bound) + 1.0) / 0.1, rtol=1e-9)
    assert np.all(k > 10 * np.array([10.0, 4.0]))  # far above the thesis's K


def test_design_helper_sliding_condition_at_random_states(design):
    """s_i ṡ_i <= -η_i |s_i| for random plants, poses and speeds inside the design region.

    The bounds are sampled on a grid, so random points may exceed them slightly; the check
    allows 10 % of η for that (η = 1 rad/s², against gains of several thousand)."""
    rng = np.random.default_rng(0)
    n = 4000
    policy = baselines.SlidingModeController(
        dt=0.01, max_torque=1e9, nominal=ArmParams(), gains=design.gains, switching="sign"
    )
    a = rng.uniform(1.0, 10.0, n)
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    dq = rng.uniform(-4 * np.pi, 4 * np.pi, (n, 2))
    qd = rng.uniform(-np.pi, np.pi, (n, 2))
    obs = np.zeros((n, 16))
    obs[:, 0:2], obs[:, 2:4], obs[:, 4:6], obs[:, 6:8] = np.cos(q), np.sin(q), q, dq
    obs[:, 8:10], obs[:, 14:16] = qd, q - qd  # set point: dqd = ddqd = 0
    tau = policy.torque(obs)
    ddq = np.array(
        [
            forward_dynamics(np.r_[q[i], dq[i]], tau[i], ArmParams(m1=a[i], m2=a[i]))[2:]
            for i in range(n)
        ]
    )
    s = dq + 4.0 * (q - qd)
    sdot = ddq + 4.0 * dq
    assert np.all(s * sdot <= -0.9 * np.abs(s) + 1e-9)


def test_design_helper_rejects_what_no_constant_gain_can_handle():
    # A plant up to 2.5 times lighter than the model: 1 + Δ_ii can reach 0 and below.
    with pytest.raises(ValueError, match="no constant switching gain"):
        design_switching_gains(ArmParams(), mass_factor=(0.4, 1.0), common_mass_factor=True)
    with pytest.raises(ValueError, match="mass_factor must be"):
        design_switching_gains(ArmParams(), mass_factor=(2.0, 1.0))
    with pytest.raises(ValueError, match="grid must be an int >= 4"):
        design_switching_gains(ArmParams(), grid=2)
    # Independent masses in 1..10: the coupling error alone (D21 = 1.8) makes K2 enormous.
    loose = design_switching_gains(ArmParams(), mass_factor=(1.0, 10.0), grid=12)
    assert loose.input_gain_error[1][0] > 1.0
    assert loose.gains.k[1] > 1e5


def test_heavy_plant_thesis_gains_fail():
    """10 kg plant, 1 kg model, limits out of the way (1e4 N·m; at the default 200 N·m the arm
    can barely hold itself: |G1| reaches 196 N·m at the start and the target). Measured at
    dt = 0.01: final |e| of (4.8, 2.0) rad for both SMCs, (2.3, 6.8) for the PID."""
    env = make_env(max_torque=1.0e4)
    for name in ("pid", "smc", "smc-bl"):
        run = rollout(baselines.make(name, env), env, options=HEAVY)
        assert np.max(run.final_error(2.0)) > 1.0, name


@pytest.mark.slow
def test_heavy_plant_designed_gains_succeed_where_sampling_allows(design):
    """The designed gains (several thousand rad/s²) with φ = sign: within 0.02 rad and staying
    at dt = 0.001. At the default dt = 0.01 the sampled sign law's ripple (about the effective
    gain times dt², and the torque hits 1e4 N·m) breaks the band: pinned, not tuned away
    (measured final errors 0.22 and 0.40 rad). The thesis gains fail at dt = 0.001 too."""
    fast = make_env(dt=0.001, max_torque=1.0e4)
    run = rollout(baselines.make("smc", fast, gains=design.gains), fast, options=HEAVY)
    assert np.all(run.final_error(3.0) < BAND), run.final_error(3.0)
    thesis = rollout(baselines.make("smc", fast), fast, 5.0, options=HEAVY)
    assert np.max(thesis.final_error(1.0)) > 1.0

    slow = make_env(max_torque=1.0e4)
    run = rollout(baselines.make("smc", slow, gains=design.gains), slow, options=HEAVY)
    assert np.max(run.final_error(3.0)) > BAND  # the claim fails at dt = 0.01


def test_heavy_plant_updated_model_thesis_gains_succeed():
    """The other reading of the thesis: the controller's model updated to 10 kg. Then the
    thesis gains work unchanged (the law is exact again)."""
    env = make_env(max_torque=1.0e4)
    for name in ("smc", "smc-bl", "ctc"):
        run = rollout(baselines.make(name, env, nominal=HEAVY["params"]), env, options=HEAVY)
        assert np.all(run.final_error(2.0) < BAND), name


# -- sinusoidal disturbance ------------------------------------------------------------------


def _disturbed(dt: float, **smc_bl) -> dict[str, np.ndarray]:
    env = make_env(dt=dt, disturbance=Sinusoid(amplitude=2.0, frequency=1.0))
    policies = {
        "pid": baselines.make("pid", env),
        "smc": baselines.make("smc", env),
        "smc-bl": baselines.make("smc-bl", env, **smc_bl),
    }
    return {name: rollout(policy, env).final_error(2.0) for name, policy in policies.items()}


def test_sinusoidal_disturbance_default_dt():
    """2 N·m, 1 Hz on both joints; steady-state max |e| over the last 2 s (two periods).

    Measured: PID (0.0010, 0.038), smc (0.012, 0.0031), smc-bl (1e-5, 0.0054) rad. smc-bl beats
    the PID on both joints; sign SMC beats it on joint 2 only: at dt = 0.01 its chattering
    leaves a 0.012 rad ripple on joint 1, twelve times the PID's error. (Joint 1 feels almost no
    disturbance at the target pose: M⁻¹ (2, 2) has a zero first entry at q2 = -π/2.)
    """
    err = _disturbed(0.01)
    assert np.all(err["smc-bl"] < err["pid"])
    assert err["smc"][1] < 0.2 * err["pid"][1]
    assert err["smc"][0] > err["pid"][0]  # the claim fails on joint 1 for sign at dt = 0.01
    assert err["pid"][1] > BAND  # the PID leaves the 0.02 band under this disturbance


@pytest.mark.slow
def test_sinusoidal_disturbance_where_the_layer_condition_holds():
    """At dt = 0.001, where the thesis's own Φ = 0.01 satisfies K dt/Φ <= 1 (r = 1, 0.4), both
    SMCs (smc-bl with the thesis Φ) beat the PID on joint 2 by more than an order of magnitude.
    Joint 1 barely feels the disturbance at the target pose: every controller stays within
    2 mrad there, and sign SMC's ripple is as large as the PID's error (measured 0.90 vs
    0.93 mrad; joint 2: PID 0.037, smc 3.0e-4, smc-bl 6.7e-4 rad)."""
    err = _disturbed(0.001, phi=0.01)
    for name in ("smc", "smc-bl"):
        assert err[name][1] * 10 < err["pid"][1], (name, err)
        assert err[name][0] < 2e-3, (name, err)
    assert err["pid"][0] < 2e-3
    assert err["smc-bl"][0] < err["pid"][0]
