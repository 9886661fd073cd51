"""The model against Pinocchio and MuJoCo, through the project's own URDF and MJCF exports.

Pinocchio's CRBA, RNEA and ABA and MuJoCo's mass matrix, bias forces and RK4 integrator
compute the rigid-body terms independently of ``two_link_env.dynamics``; both read the arm from
the files :mod:`two_link_env.export` writes, so these tests check the exports as well.
"""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import two_link_env  # noqa: F401
from two_link_env import dynamics as dyn
from two_link_env.export import MJCF_MIN_INERTIA, to_mjcf, to_urdf
from two_link_env.params import ArmParams
from two_link_env.simulation import EnvConfig

RNG = np.random.default_rng(2026)


def random_arms(n: int, rng: np.random.Generator = RNG) -> list[ArmParams]:
    """Rigid links with centre-of-mass offsets and inertias (and a point-mass arm first)."""
    arms = [ArmParams(m1=1.3, m2=0.7, l1=0.9, l2=1.2, friction=(0.2, 0.1))]
    for _ in range(n - 1):
        l1, l2 = rng.uniform(0.3, 1.5, 2)
        arms.append(
            ArmParams(
                m1=rng.uniform(0.3, 5.0), m2=rng.uniform(0.3, 5.0), l1=l1, l2=l2,
                lc1=rng.uniform(0.1, 1.0) * l1, lc2=rng.uniform(0.1, 1.0) * l2,
                I1=rng.uniform(0.0, 0.3), I2=rng.uniform(0.01, 0.3), g=9.8,
                friction=tuple(rng.uniform(0.0, 0.5, 2)),
            )
        )  # fmt: skip
    return arms


ARMS = random_arms(12)


def pinocchio_model(params: ArmParams) -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromXML(to_urdf(params))
    model.gravity.linear = np.array([0.0, 0.0, -params.g])
    return model, model.createData()


def pinocchio_q(q: np.ndarray) -> np.ndarray:
    """URDF 'continuous' joints are (cos, sin) in Pinocchio's configuration."""
    return np.array([math.cos(q[0]), math.sin(q[0]), math.cos(q[1]), math.sin(q[1])])


def states(n: int) -> np.ndarray:
    x = RNG.uniform(-2 * math.pi, 2 * math.pi, (n, 4))
    x[:, 2:] = RNG.normal(0.0, 3.0, (n, 2))
    return x


@pytest.mark.parametrize("params", ARMS, ids=lambda p: f"m1={p.m1:.2f}")
def test_rigid_body_terms_equal_pinocchios(params: ArmParams) -> None:
    model, data = pinocchio_model(params)
    assert (model.nq, model.nv) == (4, 2)
    b = np.asarray(params.friction)
    for x in states(200):
        q, v = x[:2], x[2:]
        qp = pinocchio_q(q)
        m = pin.crba(model, data, qp)
        m = np.triu(m) + np.triu(m, 1).T
        np.testing.assert_allclose(dyn.mass_matrix(q, params), m, rtol=1e-13, atol=1e-13)
        bias = pin.nonLinearEffects(model, data, qp, v)
        ours = dyn.coriolis(q, v, params) + dyn.gravity(q, params)
        np.testing.assert_allclose(ours, bias, rtol=1e-12, atol=1e-11)
        gravity = pin.computeGeneralizedGravity(model, data, qp)
        np.testing.assert_allclose(dyn.gravity(q, params), gravity, rtol=1e-13, atol=1e-12)
        tau = RNG.normal(0.0, 10.0, 2)
        ddq = pin.aba(model, data, qp, v, tau - b * v)  # Pinocchio's ABA has no damping
        np.testing.assert_allclose(dyn.joint_accelerations(x, tau, params), ddq, rtol=1e-10)
        a = RNG.normal(0.0, 5.0, 2)
        torque = pin.rnea(model, data, qp, v, a) + b * v
        np.testing.assert_allclose(dyn.inverse_dynamics(q, v, a, params), torque, rtol=1e-12,
                                   atol=1e-11)  # fmt: skip


def _mujoco(config: EnvConfig) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(to_mjcf(config))
    return model, mujoco.MjData(model)


@pytest.mark.parametrize("params", ARMS[:6], ids=lambda p: f"m1={p.m1:.2f}")
def test_mass_matrix_and_bias_forces_equal_mujocos(params: ArmParams) -> None:
    model, data = _mujoco(EnvConfig(params=params))
    floor = MJCF_MIN_INERTIA if params.I1 == 0.0 else 0.0  # the point mass MuJoCo refuses
    for x in states(100):
        data.qpos[:], data.qvel[:] = x[:2], x[2:]
        mujoco.mj_forward(model, data)
        m = np.zeros((2, 2))
        mujoco.mj_fullM(model, data, m)
        ours = dyn.mass_matrix(x[:2], params)
        np.testing.assert_allclose(ours, m, rtol=1e-12, atol=1e-12 + 3 * floor)
        bias = data.qfrc_bias + data.qfrc_passive * -1.0  # MuJoCo's passive force is -b q̇
        expected = dyn.coriolis(x[:2], x[2:], params) + dyn.gravity(x[:2], params)
        expected += np.asarray(params.friction) * x[2:]
        np.testing.assert_allclose(bias, expected, rtol=1e-11, atol=1e-10)


@pytest.mark.parametrize("params", [ARMS[1], ARMS[2]], ids=["rigid-a", "rigid-b"])
def test_trajectories_equal_mujocos_rk4(params: ArmParams) -> None:
    """5 s of held random torques: the env and MuJoCo's RK4 at the same substep."""
    config = EnvConfig(params=params, max_torque=(30.0, 15.0))
    model, data = _mujoco(config)
    env = gym.make("TwoLinkArm-v0", max_episode_steps=None, **config.to_dict())
    q0 = (0.4, -0.8)
    env.reset(seed=0, options={"q0": q0, "dq0": (0.0, 0.0)})
    data.qpos[:] = q0
    actions = RNG.uniform(-1.0, 1.0, (500, 2)).astype(np.float32)
    worst = 0.0
    for a in actions:
        *_, info = env.step(a)
        data.ctrl[:] = a.astype(np.float64) * np.asarray(config.max_torque)
        for _ in range(2):
            mujoco.mj_step(model, data)
        worst = max(worst, float(np.abs(info["q"] - data.qpos).max()))
    assert worst < 1e-9


def test_exports_carry_limits_friction_and_the_motor_lag() -> None:
    config = EnvConfig(
        params=ArmParams(friction=(0.1, 0.2), coulomb=(1.0, 0.5)),
        joint_limits=((-2.5, 2.5), None),
        task={"kind": "setpoint", "q0": [0.0, 0.0], "qd": [1.0, 1.0]},
        actuator={"time_constant": (0.02, 0.0)},
    )
    model, _ = _mujoco(config)
    np.testing.assert_allclose(model.jnt_range[0], [-2.5, 2.5])
    assert bool(model.jnt_limited[0])
    assert not bool(model.jnt_limited[1])
    np.testing.assert_allclose(model.dof_frictionloss, [1.0, 0.5])
    np.testing.assert_allclose(model.dof_damping, [0.1, 0.2])
    assert model.actuator_dyntype[0] == mujoco.mjtDyn.mjDYN_FILTER
    assert model.actuator_dynprm[0, 0] == pytest.approx(0.02)
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-200, 200], [-200, 200]])
    robot = pin.buildModelFromXML(to_urdf(config))
    np.testing.assert_allclose(robot.damping, [0.1, 0.2])
    np.testing.assert_allclose(robot.friction, [1.0, 0.5])
    np.testing.assert_allclose(robot.effortLimit, [200.0, 200.0])
    np.testing.assert_allclose(robot.lowerPositionLimit[:1], [-2.5])
    with pytest.raises(TypeError, match="arm must be ArmParams or EnvConfig"):
        to_mjcf({"m1": 1.0})  # type: ignore[arg-type]
