"""``dynamics.linearize`` and ``linearize_step`` against finite differences and Pinocchio.

The Pinocchio model is built from the arm's physical description (``tests/reference_models.py``);
``computeABADerivatives`` differentiates its articulated-body algorithm, an independent
computation of ``∂q̈/∂(q, q̇, τ)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.reference_models import import_pinocchio, pinocchio_friction_torque, pinocchio_model
from two_link_env import dynamics as dyn
from two_link_env._jit import jit_family
from two_link_env.params import ArmParams

RNG = np.random.default_rng(2024)


def random_params(rng: np.random.Generator, coulomb: bool = False) -> ArmParams:
    """An arm with centre-of-mass offsets, link inertias and viscous friction."""
    l1, l2 = rng.uniform(0.3, 2.0, 2)
    return ArmParams(
        m1=rng.uniform(0.3, 10.0), m2=rng.uniform(0.3, 10.0), l1=l1, l2=l2,
        g=rng.uniform(0.0, 15.0), friction=tuple(rng.uniform(0.0, 2.0, 2)),
        coulomb=tuple(rng.uniform(0.0, 3.0, 2)) if coulomb else (0.0, 0.0),
        lc1=rng.uniform(0.1, 1.0) * l1, lc2=rng.uniform(0.1, 1.0) * l2,
        I1=rng.uniform(0.0, 2.0), I2=rng.uniform(0.0, 2.0),
    )  # fmt: skip


def random_points(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x = np.concatenate([rng.uniform(-7.0, 7.0, (n, 2)), rng.normal(0.0, 4.0, (n, 2))], axis=1)
    return x, rng.uniform(-150.0, 150.0, (n, 2))


PARAMS = [ArmParams(), *(random_params(np.random.default_rng(s)) for s in range(6))]


def central_difference(f, x, u, eps):
    """``(∂f/∂x, ∂f/∂u)`` of a batch function by central differences, step ``eps`` per entry."""
    ax = [(f(x + eps * e, u) - f(x - eps * e, u)) / (2 * eps) for e in np.eye(x.shape[-1])]
    bu = [(f(x, u + eps * e) - f(x, u - eps * e)) / (2 * eps) for e in np.eye(u.shape[-1])]
    return np.stack(ax, -1), np.stack(bu, -1)


@pytest.mark.parametrize("p", PARAMS)
def test_linearize_matches_central_differences(p):
    x, u = random_points(300, RNG)
    a, b = dyn.linearize(x[:, :2], x[:, 2:], u, p)
    fd_a, fd_b = central_difference(lambda x, u: dyn.forward_dynamics(x, u, p), x, u, 1e-6)
    scale = np.abs(fd_a).max(axis=(-1, -2), keepdims=True) + 1.0
    np.testing.assert_allclose(a / scale, fd_a / scale, rtol=0, atol=1e-7)
    np.testing.assert_allclose(b, fd_b, rtol=0, atol=1e-7 * (1 + np.abs(fd_b).max()))
    np.testing.assert_array_equal(a[:, :2], np.broadcast_to(np.eye(4)[2:], (300, 2, 4)))
    np.testing.assert_array_equal(b[:, :2], 0.0)


@pytest.mark.parametrize("seed", range(8))
def test_linearize_matches_pinocchio_aba_derivatives(seed):
    """``A``'s acceleration rows are Pinocchio's ``∂q̈/∂q``, ``∂q̈/∂v`` (the viscous term through
    ``∂q̈/∂τ``), ``B``'s are its ``M⁻¹``, on random arms with offsets, inertias and friction."""
    pin = import_pinocchio()
    rng = np.random.default_rng(100 + seed)
    p = random_params(rng)
    model, data = pinocchio_model(p)
    x, u = random_points(60, rng)
    a, b = dyn.linearize(x[:, :2], x[:, 2:], u, p)
    for i in range(x.shape[0]):
        q, v = x[i, :2], x[i, 2:]
        ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(
            model, data, q, v, u[i] + pinocchio_friction_torque(v, p)
        )
        expected_dv = ddq_dv - ddq_dtau @ np.diag(p.friction)
        expected = np.concatenate([ddq_dq, expected_dv], axis=1)
        scale = np.abs(expected).max() + 1.0
        np.testing.assert_allclose(a[i, 2:] / scale, expected / scale, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b[i, 2:], ddq_dtau, rtol=1e-11, atol=1e-13)


def test_linearize_with_coulomb_friction_treats_it_as_the_moving_joints_torque():
    """Away from ``q̇ = 0`` the Coulomb torque is constant: ``A``, ``B`` equal Pinocchio's at
    ``τ - c sign(q̇)`` and central differences of the smooth model at that torque."""
    pin = import_pinocchio()
    rng = np.random.default_rng(7)
    p = random_params(rng, coulomb=True)
    model, data = pinocchio_model(p)
    x, u = random_points(40, rng)
    x[:, 2:] += np.sign(x[:, 2:]) * 0.1  # no joint near rest
    a, b = dyn.linearize(x[:, :2], x[:, 2:], u, p)
    for i in range(x.shape[0]):
        q, v = x[i, :2], x[i, 2:]
        ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(
            model, data, q, v, u[i] + pinocchio_friction_torque(v, p)
        )
        expected = np.concatenate([ddq_dq, ddq_dv - ddq_dtau @ np.diag(p.friction)], axis=1)
        scale = np.abs(expected).max() + 1.0
        np.testing.assert_allclose(a[i, 2:] / scale, expected / scale, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b[i, 2:], ddq_dtau, rtol=1e-11, atol=1e-13)
    # joint 1 at rest gets no Coulomb torque; joint 2, moving, its -c2 sign(q̇2): the smooth
    # model's Jacobian at that torque
    x[:, 2] = 0.0
    smooth = ArmParams(**{**p.to_dict(), "coulomb": (0.0, 0.0)})
    moving = np.stack([np.zeros(len(x)), p.coulomb[1] * np.sign(x[:, 3])], -1)
    got = dyn.linearize(x[:, :2], x[:, 2:], u, p)
    expected = dyn.linearize(x[:, :2], x[:, 2:], u - moving, smooth)
    np.testing.assert_array_equal(got[0], expected[0])
    np.testing.assert_array_equal(got[1], expected[1])


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("p", PARAMS[:4])
def test_linearize_step_matches_central_differences_of_rk4_step(p, substeps):
    x, u = random_points(200, RNG)
    dt = 0.02
    a, b = dyn.linearize_step(x, u, dt, p, substeps)
    fd_a, fd_b = central_difference(lambda x, u: dyn.rk4_step(x, u, dt, p, substeps), x, u, 1e-6)
    np.testing.assert_allclose(a, fd_a, rtol=0, atol=2e-8 * (1 + np.abs(fd_a).max()))
    np.testing.assert_allclose(b, fd_b, rtol=0, atol=2e-8 * (1 + np.abs(fd_b).max()))


def test_linearize_step_tends_to_the_continuous_jacobian():
    """``(A_d - I)/dt → A`` and ``B_d/dt → B`` as ``dt → 0`` (first order in ``dt``)."""
    p = PARAMS[3]
    x, u = random_points(50, RNG)
    a, b = dyn.linearize(x[:, :2], x[:, 2:], u, p)
    errors = []
    for dt in (1e-3, 1e-4):
        ad, bd = dyn.linearize_step(x, u, dt, p)
        errors.append(max(np.abs((ad - np.eye(4)) / dt - a).max(), np.abs(bd / dt - b).max()))
    assert errors[1] < 0.2 * errors[0]
    assert errors[1] < 1e-2 * (1 + np.abs(a).max())


def test_jacobian_elements_give_the_step_and_accelerations_to_the_bit():
    p = PARAMS[2]
    x, u = random_points(500, RNG)
    a1, a2, a3, a4, a5 = dyn.base_parameters(p)
    b1, b2 = p.friction
    args = (x[:, 0], x[:, 1], x[:, 2], x[:, 3], u[:, 0], u[:, 1], a1, a2, a3, a4, a5, b1, b2)
    ddq1, ddq2, _, _ = dyn.acceleration_jacobian_elements(*args)
    np.testing.assert_array_equal(np.stack([ddq1, ddq2], -1), dyn.joint_accelerations(x, u, p))
    *x_next, _ = dyn.rk4_substeps_jacobian_elements(*args, 0.01, 2)
    np.testing.assert_array_equal(np.stack(x_next, -1), dyn.rk4_step(x, u, 0.02, p, 2))


def test_compiled_jacobian_elements_equal_the_numpy_ones():
    fam = jit_family(*dyn.STEP_ELEMENTS, *dyn.LINEARIZE_ELEMENTS)
    p = PARAMS[4]
    x, u = random_points(20, RNG)
    consts = (*dyn.base_parameters(p), *p.friction)
    for xi, ui in zip(x, u, strict=True):
        args = (*xi, *ui, *consts, 0.005, 3)
        compiled = fam.rk4_substeps_jacobian_elements(*args)
        expected = dyn.rk4_substeps_jacobian_elements(*args)
        np.testing.assert_allclose(np.array(compiled[:4]), np.array(expected[:4]), rtol=1e-14)
        np.testing.assert_allclose(np.array(compiled[4]), np.array(expected[4]), rtol=1e-12,
                                   atol=1e-14)  # fmt: skip


def test_batch_shapes_broadcast_and_one_point_is_unbatched():
    p = PARAMS[1]
    a, b = dyn.linearize(np.zeros(2), np.zeros((3, 2)), np.zeros((5, 1, 2)), p)
    assert a.shape == (5, 3, 4, 4)
    assert b.shape == (5, 3, 4, 2)
    a1, b1 = dyn.linearize([0.1, 0.2], [0.3, 0.4], [1.0, 2.0], p)
    assert a1.shape == (4, 4)
    assert b1.shape == (4, 2)
    ad, bd = dyn.linearize_step(np.zeros(4), np.zeros((7, 2)), 0.01, p)
    assert ad.shape == (7, 4, 4)
    assert bd.shape == (7, 4, 2)


def test_bad_input_raises_with_the_parameter_named():
    p = ArmParams()
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 2\)"):
        dyn.linearize(np.zeros(3), np.zeros(2), np.zeros(2), p)
    with pytest.raises(ValueError, match=r"tau must have shape \(\.\.\., 2\)"):
        dyn.linearize_step(np.zeros(4), np.zeros(3), 0.01, p)
    with pytest.raises(ValueError, match="dt must be > 0"):
        dyn.linearize_step(np.zeros(4), np.zeros(2), 0.0, p)
    with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
        dyn.linearize_step(np.zeros(4), np.zeros(2), 0.01, p, 0)
    with pytest.raises(ValueError, match="with Coulomb friction use linearize"):
        dyn.linearize_step(np.zeros(4), np.zeros(2), 0.01, ArmParams(coulomb=(1.0, 0.0)))
    with pytest.raises(TypeError, match="params must be ArmParams"):
        dyn.linearize(np.zeros(2), np.zeros(2), np.zeros(2), {"m1": 1.0})
