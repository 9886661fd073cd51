"""The configured arm as MJCF (MuJoCo) and URDF (Pinocchio, ROS), for model-based users.

Both files describe the same arm in a z-up world: the arm moves in the vertical x-z plane, both
joints turn about +y, and each link points along its local +z, so that a joint angle of 0 is
the link pointing straight up and a positive angle tips it towards +x, exactly the env's
convention (angles from the upward vertical, ``q2`` relative to link 1). Gravity is -z.

* :func:`to_urdf` writes the links' masses, centres of mass and inertias, the joints' viscous
  damping and Coulomb friction (``<dynamics damping friction>``), their limits (radians) and
  effort limits (the torque limits). URDF has no gravity: set Pinocchio's ``model.gravity`` to
  ``(0, 0, -g)`` (the thesis's ``g`` is 9.8, Pinocchio's default 9.81).
* :func:`to_mjcf` writes the same bodies, ``gravity="0 0 -g"``, the RK4 integrator at the
  env's substep ``dt / substeps``, joint damping, Coulomb friction as MuJoCo's
  ``frictionloss`` (a soft constraint, not the env's stick-slip switch), the joint limits as
  soft limits with ``solref = (stop_time_constant, 1)``, and one torque actuator per joint with
  the torque limit as its control range; a motor lag becomes MuJoCo's first-order ``filter``
  actuator dynamics. MuJoCo refuses bodies without rotational inertia, so a point mass gets
  :data:`MJCF_MIN_INERTIA` about its centre (about 1e-12 of the arm's inertia at the defaults).

Not representable in either format, and left out: the transport delay, the torque-rate limit,
the sensor model and the disturbances. The env's stop model and MuJoCo's soft limits differ in
detail; with no friction, no stops and an ideal actuator, MuJoCo's RK4 follows the env to
rounding (``tests/test_export.py``).
"""

from __future__ import annotations

from typing import Final
from xml.sax.saxutils import quoteattr

from two_link_env.params import ArmParams
from two_link_env.simulation import AUTO, EnvConfig

MJCF_MIN_INERTIA: Final = 1e-12
"""Rotational inertia (kg·m²) an MJCF body gets at least: MuJoCo needs every moving body's to be
positive."""

_DEFAULT_CONFIG: Final = EnvConfig()


def _config(arm: ArmParams | EnvConfig) -> EnvConfig:
    if isinstance(arm, EnvConfig):
        return arm
    if isinstance(arm, ArmParams):
        return EnvConfig(params=arm)
    raise TypeError(f"arm must be ArmParams or EnvConfig, got {type(arm).__name__}")


def _num(x: float) -> str:
    return repr(float(x))


def _fixed_lag(config: EnvConfig) -> tuple[float, float]:
    lag = config.actuator.time_constant
    values = tuple(lag) if isinstance(lag, tuple) else (lag, lag)
    first, second = values
    if not (isinstance(first, float) and isinstance(second, float)):
        raise ValueError(
            "actuator.time_constant is drawn per episode; export one episode's plant (a fixed "
            f"value), got {lag!r}"
        )
    return first, second


def to_urdf(arm: ArmParams | EnvConfig, name: str = "two_link_arm") -> str:
    """URDF of the arm (see the module docstring for the frame and what is written).

    Args:
        arm: The arm's parameters, or a whole env configuration (then its torque limits and
            joint limits are written too).
        name: The robot's name.

    Returns:
        The URDF document as a string.
    """
    config = _config(arm)
    p = config.params
    limits = config.joint_limits.bounds if config.joint_limits is not None else (None, None)
    links = [
        ("link1", p.m1, p.com1, p.I1, p.l1),
        ("link2", p.m2, p.com2, p.I2, p.l2),
    ]
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(name)}>", '  <link name="base"/>']
    parent, offset = "base", 0.0
    for j, (link, mass, com, inertia, length) in enumerate(links):
        bound = limits[j]
        kind = "continuous" if bound is None else "revolute"
        limit = f'effort="{_num(config.max_torque[j])}" velocity="{_num(config.max_speed)}"'
        if bound is not None:
            limit = f'lower="{_num(bound[0])}" upper="{_num(bound[1])}" ' + limit
        lines += [
            f'  <joint name="joint{j + 1}" type="{kind}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{link}"/>',
            f'    <origin xyz="0 0 {_num(offset)}" rpy="0 0 0"/>',
            '    <axis xyz="0 1 0"/>',
            f"    <limit {limit}/>",
            f'    <dynamics damping="{_num(p.friction[j])}" friction="{_num(p.coulomb[j])}"/>',
            "  </joint>",
            f'  <link name="{link}">',
            "    <inertial>",
            f'      <origin xyz="0 0 {_num(com)}" rpy="0 0 0"/>',
            f'      <mass value="{_num(mass)}"/>',
            f'      <inertia ixx="{_num(inertia)}" ixy="0" ixz="0" iyy="{_num(inertia)}" iyz="0"'
            f' izz="{_num(inertia)}"/>',
            "    </inertial>",
            "    <visual>",
            f'      <origin xyz="0 0 {_num(length / 2)}" rpy="0 0 0"/>',
            f'      <geometry><cylinder radius="0.02" length="{_num(length)}"/></geometry>',
            "    </visual>",
            "  </link>",
        ]
        parent, offset = link, length
    lines += [
        '  <joint name="tip_joint" type="fixed">',
        '    <parent link="link2"/>',
        '    <child link="tip"/>',
        f'    <origin xyz="0 0 {_num(p.l2)}" rpy="0 0 0"/>',
        "  </joint>",
        '  <link name="tip"/>',
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def to_mjcf(arm: ArmParams | EnvConfig, name: str = "two_link_arm") -> str:
    """MJCF of the arm for MuJoCo (see the module docstring for the frame and what is written).

    Args:
        arm: The arm's parameters, or a whole env configuration (then its control period,
            substeps, torque limits, joint limits and motor lag are written too).
        name: The model's name.

    Returns:
        The MJCF document as a string.

    Raises:
        ValueError: If the configuration draws its motor lag per episode.
    """
    config = _config(arm)
    p = config.params
    substeps = 2 if config.substeps == AUTO else int(config.substeps)
    limits = config.joint_limits
    lag = _fixed_lag(config)
    lines = [
        f"<mujoco model={quoteattr(name)}>",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_num(config.dt / substeps)}" integrator="RK4" '
        f'gravity="0 0 {_num(-p.g)}">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <worldbody>",
    ]
    bodies = [
        ("link1", p.m1, p.com1, p.I1, p.l1, 0.0),
        ("link2", p.m2, p.com2, p.I2, p.l2, p.l1),
    ]
    for j, (link, mass, com, inertia, length, offset) in enumerate(bodies):
        indent = "    " + "  " * j
        joint = (
            f'name="joint{j + 1}" type="hinge" axis="0 1 0" damping="{_num(p.friction[j])}" '
            f'frictionloss="{_num(p.coulomb[j])}"'
        )
        bound = None if limits is None else limits.bounds[j]
        if limits is not None and bound is not None:
            joint += (
                f' range="{_num(bound[0])} {_num(bound[1])}" '
                f'solreflimit="{_num(limits.stop_time_constant)} 1"'
            )
        i = _num(max(inertia, MJCF_MIN_INERTIA))
        lines += [
            f'{indent}<body name="{link}" pos="0 0 {_num(offset)}">',
            f"{indent}  <joint {joint}/>",
            f'{indent}  <inertial pos="0 0 {_num(com)}" mass="{_num(mass)}" '
            f'diaginertia="{i} {i} {i}"/>',
            f'{indent}  <geom type="capsule" fromto="0 0 0 0 0 {_num(length)}" size="0.02"/>',
        ]
    lines += [
        f'      <site name="tip" pos="0 0 {_num(p.l2)}"/>',
        "      </body>",
        "    </body>",
        "  </worldbody>",
        "  <actuator>",
    ]
    for j in range(2):
        limit = _num(config.max_torque[j])
        if lag[j] > 0.0:
            lines.append(
                f'    <general name="tau{j + 1}" joint="joint{j + 1}" dyntype="filter" '
                f'dynprm="{_num(lag[j])}" gainprm="1" ctrlrange="-{limit} {limit}"/>'
            )
        else:
            lines.append(
                f'    <motor name="tau{j + 1}" joint="joint{j + 1}" gear="1" '
                f'ctrlrange="-{limit} {limit}"/>'
            )
    lines += ["  </actuator>", "</mujoco>"]
    return "\n".join(lines) + "\n"


__all__ = ["MJCF_MIN_INERTIA", "to_mjcf", "to_urdf"]
