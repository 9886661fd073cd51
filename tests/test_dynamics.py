"""Physics checks that need no trust in anyone's algebra."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from two_link_env import dynamics as dyn
from two_link_env.config_data import from_data
from two_link_env.kinematics import elbow_position, tip_jacobian, tip_position
from two_link_env.params import ArmParams

THESIS_X0 = np.array([-math.pi / 2, math.pi / 2, 0.0, 0.0])
RNG = np.random.default_rng(12345)
PARAMS = [ArmParams(), ArmParams(m1=2.5, m2=0.7, l1=0.6, l2=1.3, g=9.81, friction=(0.0, 0.0))]


def random_states(n: int, rng: np.random.Generator = RNG) -> np.ndarray:
    x = rng.uniform(-2 * math.pi, 2 * math.pi, size=(n, 4))
    x[:, 2:] = rng.normal(scale=3.0, size=(n, 2))
    return x


@pytest.mark.parametrize("p", PARAMS)
def test_mass_matrix_symmetric_positive_definite(p: ArmParams) -> None:
    q = RNG.uniform(-10, 10, size=(2000, 2))
    m = dyn.mass_matrix(q, p)
    assert m.shape == (2000, 2, 2)
    np.testing.assert_array_equal(m, np.swapaxes(m, -1, -2))
    assert np.linalg.eigvalsh(m).min() > 0.0


def _symbolic_model():
    """Euler–Lagrange from KE and PE written from the kinematics only."""
    t = sp.symbols("t")
    m1, m2, l1, l2, g = sp.symbols("m1 m2 l1 l2 g", positive=True)
    q1, q2 = sp.Function("q1")(t), sp.Function("q2")(t)
    x1, y1 = l1 * sp.sin(q1), l1 * sp.cos(q1)
    x2, y2 = x1 + l2 * sp.sin(q1 + q2), y1 + l2 * sp.cos(q1 + q2)
    ke = (m1 * (x1.diff(t) ** 2 + y1.diff(t) ** 2) + m2 * (x2.diff(t) ** 2 + y2.diff(t) ** 2)) / 2
    pe = g * (m1 * y1 + m2 * y2)
    lag = ke - pe
    qs = [q1, q2]
    eqs = [sp.expand(lag.diff(qi.diff(t)).diff(t) - lag.diff(qi)) for qi in qs]
    a1, a2, v1, v2, p1, p2 = sp.symbols("a1 a2 v1 v2 p1 p2")
    subs = {
        q1.diff(t, 2): a1, q2.diff(t, 2): a2, q1.diff(t): v1, q2.diff(t): v2,
    }  # fmt: skip
    eqs = [e.subs(subs).subs({q1: p1, q2: p2}) for e in eqs]
    # tau = M a + c + G: split by the accelerations.
    mass = sp.Matrix([[sp.diff(e, a) for a in (a1, a2)] for e in eqs])
    rest = sp.Matrix([e.subs({a1: 0, a2: 0}) for e in eqs])
    grav = rest.subs({v1: 0, v2: 0})
    cor = sp.simplify(rest - grav)
    syms = (p1, p2, v1, v2, m1, m2, l1, l2, g)
    return (
        sp.lambdify(syms, mass, "numpy"),
        sp.lambdify(syms, cor, "numpy"),
        sp.lambdify(syms, grav, "numpy"),
    )


@pytest.mark.slow
def test_symbolic_rederivation_matches_closed_forms() -> None:
    mass_f, cor_f, grav_f = _symbolic_model()
    for p in PARAMS:
        for x in random_states(50):
            args = (*x, p.m1, p.m2, p.l1, p.l2, p.g)
            np.testing.assert_allclose(
                dyn.mass_matrix(x[:2], p), mass_f(*args), rtol=1e-12, atol=1e-12
            )
            np.testing.assert_allclose(
                dyn.coriolis(x[:2], x[2:], p), np.ravel(cor_f(*args)), rtol=1e-12, atol=1e-12
            )
            np.testing.assert_allclose(
                dyn.gravity(x[:2], p), np.ravel(grav_f(*args)), rtol=1e-12, atol=1e-12
            )


def test_thesis_joint2_coriolis_misprint_is_not_used() -> None:
    """Joint 2's term is +h q̇1² (Lagrangian), not the thesis's printed -h q̇1 q̇2."""
    p = ArmParams()
    q, dq = np.array([0.3, 0.8]), np.array([1.5, -0.4])
    h = p.m2 * p.l1 * p.l2 * math.sin(q[1])
    c = dyn.coriolis(q, dq, p)
    assert c[1] == pytest.approx(h * dq[0] ** 2, rel=1e-14)
    assert abs(c[1] - (-h * dq[0] * dq[1])) > 0.1


def test_mdot_minus_2c_is_skew_symmetric() -> None:
    p = PARAMS[1]
    x = random_states(500)
    q, dq = x[:, :2], x[:, 2:]
    eps = 1e-6
    mdot = (dyn.mass_matrix(q + eps * dq, p) - dyn.mass_matrix(q - eps * dq, p)) / (2 * eps)
    n = mdot - 2 * dyn.coriolis_matrix(q, dq, p)
    np.testing.assert_allclose(n, -np.swapaxes(n, -1, -2), atol=1e-7)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", dyn.coriolis_matrix(q, dq, p), dq),
        dyn.coriolis(q, dq, p),
        atol=1e-12,
    )


def test_gravity_closed_form_at_known_poses() -> None:
    p = ArmParams()
    np.testing.assert_allclose(dyn.gravity([0.0, 0.0], p), [0.0, 0.0], atol=1e-15)  # upright
    # Both links horizontal to the right: q1 = pi/2, q2 = 0.
    np.testing.assert_allclose(
        dyn.gravity([math.pi / 2, 0.0], p), [-(2 * 9.8 * 1 + 9.8 * 1), -9.8], rtol=1e-14
    )
    # Thesis start: link 1 horizontal left, link 2 up -> only link 1's moment.
    np.testing.assert_allclose(dyn.gravity(THESIS_X0[:2], p), [2 * 9.8, 0.0], atol=1e-13)


def test_batched_equals_unbatched() -> None:
    p = PARAMS[1]
    x = random_states(64).reshape(4, 16, 4)
    tau = RNG.normal(size=(4, 16, 2))
    batched = {
        "fd": dyn.forward_dynamics(x, tau, p),
        "rk4": dyn.rk4_step(x, tau, 0.01, p, 3),
        "m": dyn.mass_matrix(x[..., :2], p),
        "e": dyn.total_energy(x, p),
        "tip": tip_position(x[..., :2], p),
    }
    for i in range(4):
        for j in range(16):
            xi, ti = x[i, j], tau[i, j]
            np.testing.assert_array_equal(batched["fd"][i, j], dyn.forward_dynamics(xi, ti, p))
            np.testing.assert_array_equal(batched["rk4"][i, j], dyn.rk4_step(xi, ti, 0.01, p, 3))
            np.testing.assert_array_equal(batched["m"][i, j], dyn.mass_matrix(xi[:2], p))
            np.testing.assert_array_equal(batched["e"][i, j], dyn.total_energy(xi, p))
            np.testing.assert_array_equal(batched["tip"][i, j], tip_position(xi[:2], p))


def test_inverse_dynamics_round_trip() -> None:
    p = ArmParams(m1=1.3, m2=0.8, friction=(0.2, 0.05))
    x = random_states(300)
    ddq = RNG.normal(scale=5.0, size=(300, 2))
    tau = dyn.inverse_dynamics(x[:, :2], x[:, 2:], ddq, p)
    np.testing.assert_allclose(dyn.forward_dynamics(x, tau, p)[:, 2:], ddq, rtol=1e-10, atol=1e-10)


def _passive_energy_drift(dt: float, substeps: int, seconds: float = 10.0) -> float:
    p = ArmParams()
    x = THESIS_X0.copy()
    e0 = dyn.total_energy(x, p)
    drift = 0.0
    for _ in range(round(seconds / dt)):
        x = dyn.rk4_step(x, np.zeros(2), dt, p, substeps)
        drift = max(drift, abs(float(dyn.total_energy(x, p) - e0)))
    return drift


def test_energy_drift_at_defaults() -> None:
    """Passive swing (τ = 0, no friction) from the thesis start, 10 s at dt = 0.01, 2 substeps.

    Measured: 8.1e-5 J maximum |ΔE| (the arm's energy scale m g l is 9.8 J).
    """
    assert _passive_energy_drift(0.01, 2) < 1.0e-4


@pytest.mark.slow
def test_energy_drift_with_fine_substeps() -> None:
    """16 substeps (h = 0.625 ms): measured 1.7e-8 J."""
    assert _passive_energy_drift(0.01, 16) < 1.0e-7


def test_friction_dissipates_energy() -> None:
    p = ArmParams(friction=(0.3, 0.3))
    x = THESIS_X0.copy()
    energies = [float(dyn.total_energy(x, p))]
    for _ in range(300):
        x = dyn.rk4_step(x, np.zeros(2), 0.01, p, 4)
        energies.append(float(dyn.total_energy(x, p)))
    assert np.all(np.diff(energies) < 1e-9)
    assert energies[-1] < energies[0] - 1.0


def test_rk4_observed_order_is_four() -> None:
    p = ArmParams()
    x0 = np.array([0.4, -0.6, 0.5, 0.2])
    tau = np.array([3.0, -1.0])

    def solve(h: float) -> np.ndarray:
        return dyn.rk4_step(x0, tau, 0.4, p, round(0.4 / h))

    ref = solve(0.4 / 4096)
    errs = [np.abs(solve(h) - ref).max() for h in (0.04, 0.02, 0.01)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    np.testing.assert_allclose(orders, 4.0, atol=0.25)


@pytest.mark.parametrize(("substeps", "bound"), [(2, 1e-4), (16, 1e-8)])
def test_env_integration_matches_tight_adaptive_solver(substeps: int, bound: float) -> None:
    """A driven, damped 3 s swing: RK4 at dt = 0.01 vs DOP853 at rtol 1e-12, same held torques.

    Measured worst state error: 4.7e-5 at the default 2 substeps, 3.9e-9 with 16.
    """
    p = ArmParams(friction=(0.1, 0.1))
    dt, steps = 0.01, 300
    torques = np.stack(
        [8 * np.sin(np.arange(steps) * dt * 2.0), 3 * np.cos(np.arange(steps) * dt * 3.0)], 1
    )
    x = THESIS_X0.copy()
    y = THESIS_X0.copy()
    worst = 0.0
    for k in range(steps):
        x = dyn.rk4_step(x, torques[k], dt, p, substeps)
        sol = solve_ivp(
            lambda _t, s, tau=torques[k]: dyn.forward_dynamics(s, tau, p),
            (0.0, dt), y, method="DOP853", rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        y = sol.y[:, -1]
        worst = max(worst, float(np.abs(x - y).max()))
    assert worst < bound


def test_kinematics_consistent_with_potential_energy_and_jacobian() -> None:
    p = PARAMS[1]
    q = RNG.uniform(-3, 3, size=(100, 2))
    y1, y2 = elbow_position(q, p)[:, 1], tip_position(q, p)[:, 1]
    _, pe = dyn.energy(np.concatenate([q, np.zeros_like(q)], 1), p)
    np.testing.assert_allclose(pe, p.g * (p.m1 * y1 + p.m2 * y2), rtol=1e-13)
    eps = 1e-6
    for j in range(2):
        dqj = np.zeros(2)
        dqj[j] = eps
        num = (tip_position(q + dqj, p) - tip_position(q - dqj, p)) / (2 * eps)
        np.testing.assert_allclose(tip_jacobian(q, p)[..., j], num, atol=1e-8)


def test_compiled_kernel_matches_numpy_formulas() -> None:
    from two_link_env import kernel

    del kernel  # compiled on import of the family
    from two_link_env._jit import jit_family

    fam = jit_family(*dyn.ELEMENT_FUNCTIONS)
    p = PARAMS[1]
    for x in random_states(20):
        ours = fam.rk4_substeps_elements(*x, 1.0, -2.0, *dyn.base_parameters(p), 0.0, 0.0, 0.005, 2)
        ref = dyn.rk4_step(x, [1.0, -2.0], 0.01, p, 2)
        np.testing.assert_allclose(ours, ref, rtol=1e-13, atol=1e-13)


def test_jit_family_refuses_a_replacement_for_no_member() -> None:
    from two_link_env._jit import jit_family

    with pytest.raises(ValueError, match=r"replace names no function of the family: \['sincoss'\]"):
        jit_family(*dyn.STEP_ELEMENTS, replace={"sincoss": dyn.sincos})


def test_env_kernel_follows_numpy_rk4_step() -> None:
    """The env's kernel (SIMD, polynomial sincos) and ``rk4_step`` (libm) agree to rounding.

    A driven, damped 5 s swing over several turns of both joints. The two differ only in the
    last bit of some sin/cos values, and the swing is chaotic, so the difference grows from
    2e-16: measured worst 1.1e-12 (rad, rad/s).
    """
    import gymnasium as gym

    p = ArmParams(m1=1.3, m2=0.8, friction=(0.1, 0.05))
    env = gym.make("TwoLinkArm-v0", params=p, max_episode_steps=None)
    env.reset(seed=0)
    x = THESIS_X0.copy()
    actions = np.stack(
        [0.1 * np.sin(np.arange(500) * 0.02), 0.03 * np.cos(np.arange(500) * 0.05)], 1
    )
    worst, swept = 0.0, 0.0
    for a in actions.astype(np.float32):
        *_, info = env.step(a)
        x = dyn.rk4_step(x, a.astype(np.float64) * 200.0, 0.01, p, 2)
        worst = max(worst, float(np.abs(np.concatenate([info["q"], info["dq"]]) - x).max()))
        swept = max(swept, float(np.abs(x[:2] - THESIS_X0[:2]).max()))
    assert swept > 2 * math.pi
    assert worst < 1e-11


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"m1": 0.0}, "m1 must be > 0"),
        ({"m2": -1.0}, "m2 must be > 0"),
        ({"l1": 0.0}, "l1 must be > 0"),
        ({"l2": float("nan")}, "l2 must be finite"),
        ({"g": -9.8}, "g must be >= 0"),
        ({"friction": (0.1, -0.1)}, r"friction\[1\] must be >= 0"),
        ({"friction": (0.1, 0.2, 0.3)}, "friction must be a number or a pair"),
    ],
)
def test_bad_arm_params_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ArmParams(**kwargs)


def test_arm_params_type_errors_and_unknown_keys() -> None:
    with pytest.raises(TypeError, match="m1 must be a real number"):
        ArmParams(m1="heavy")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown ArmParams key"):
        from_data(ArmParams, {"mass": 3.0})
    assert from_data(ArmParams, ArmParams(m1=2.0).to_dict()) == ArmParams(m1=2.0)


def test_bad_shapes_and_integration_settings_raise() -> None:
    p = ArmParams()
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 2\)"):
        dyn.mass_matrix(np.zeros(3), p)
    with pytest.raises(ValueError, match="dt must be > 0"):
        dyn.rk4_step(np.zeros(4), np.zeros(2), 0.0, p)
    with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
        dyn.rk4_step(np.zeros(4), np.zeros(2), 0.01, p, 0)
    with pytest.raises(TypeError, match="params must be ArmParams"):
        dyn.gravity(np.zeros(2), {"m1": 1.0})  # type: ignore[arg-type]


def test_solve_mass_matrix_inverts_the_mass_matrix():
    from two_link_env.dynamics import mass_matrix, solve_mass_matrix

    rng = np.random.default_rng(7)
    q = rng.uniform(-10, 10, (500, 2))
    rhs = rng.normal(0, 100, (500, 2))
    params = ArmParams(m1=0.7, m2=3.0, l1=1.2, l2=0.4)
    x = solve_mass_matrix(q, rhs, params)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", mass_matrix(q, params), x), rhs, atol=1e-9)
    assert solve_mass_matrix(q[0], rhs[0], params).shape == (2,)
    with pytest.raises(ValueError, match=r"rhs must have shape \(\.\.\., 2\)"):
        solve_mass_matrix(q, rhs[:, :1], params)
