"""The arm built in outside libraries, for tests that check our dynamics against them.

:func:`pinocchio_model` builds the two-link arm of an :class:`~two_link_env.params.ArmParams` in
Pinocchio from its physical description alone (joints, link lengths, masses, centres of mass,
inertias, gravity), not from our formulas: revolute joints about ``-z`` (so that a positive angle
turns the link from the upward ``+y`` towards ``+x``, the project's convention of angles from the
upward vertical), link ``i`` along ``+y`` of its joint frame with its mass at ``lc_i`` and the
inertia ``I_i`` about its centre (about ``z``), joint 2 at ``l1`` along link 1, gravity ``-g y``.
Friction is not part of a Pinocchio model; :func:`pinocchio_friction_torque` is the torque the
tests add to ``τ``.

The Pinocchio tests need the ``verify`` extra (``pip install "two-link-arm[verify]"``); without
it :func:`import_pinocchio` raises a one-line ``ImportError`` saying so, so that a missing
library fails the test run instead of skipping the check.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from two_link_env.params import ArmParams

VERIFY_HINT = 'the Pinocchio checks need the verify extra: pip install "two-link-arm[verify]"'


def import_pinocchio() -> Any:
    """``import pinocchio``, or a one-line ``ImportError`` naming the extra to install."""
    try:
        import pinocchio
    except ImportError:
        raise ImportError(VERIFY_HINT) from None
    return pinocchio


def pinocchio_model(params: ArmParams) -> tuple[Any, Any]:
    """``(model, data)`` of the planar two-link arm in Pinocchio (see the module docstring)."""
    pin = import_pinocchio()
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -params.g, 0.0])
    axis = np.array([0.0, 0.0, -1.0])
    parent = 0
    links = ((params.m1, params.l1, params.com1, params.I1),
             (params.m2, params.l2, params.com2, params.I2))  # fmt: skip
    offset = np.zeros(3)
    for i, (mass, length, com, inertia) in enumerate(links):
        placement = pin.SE3(np.eye(3), offset)
        joint = model.addJoint(
            parent, pin.JointModelRevoluteUnaligned(axis), placement, f"j{i + 1}"
        )
        # rotational inertia about the centre: I about z; the out-of-plane axes never turn
        rotational = np.diag([inertia, inertia, inertia])
        body = pin.Inertia(mass, np.array([0.0, com, 0.0]), rotational)
        model.appendBodyToJoint(joint, body, pin.SE3.Identity())
        parent, offset = joint, np.array([0.0, length, 0.0])
    return model, model.createData()


def pinocchio_friction_torque(dq: np.ndarray, params: ArmParams) -> np.ndarray:
    """Viscous and moving-joint Coulomb friction ``-b q̇ - c sign(q̇)`` (N·m), added to ``τ``."""
    return -np.asarray(params.friction) * dq - np.asarray(params.coulomb) * np.sign(dq)
