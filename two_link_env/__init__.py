"""TwoLinkArm: a planar two-link arm as a Gymnasium environment (``TwoLinkArm-v0``).

Importing the package registers the environment and does nothing else::

    import gymnasium as gym
    import two_link_env  # noqa: F401

    env = gym.make("TwoLinkArm-v0")
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from gymnasium.envs.registration import register, registry

from two_link_env.actions import action_to_torque, torque_to_action
from two_link_env.actuators import Actuator
from two_link_env.disturbances import BandLimitedNoise, Impulse, Sinusoid, Step
from two_link_env.env import TwoLinkArmEnv
from two_link_env.joint_limits import JointLimits
from two_link_env.params import ArmParams, ParamRandomization, UniformAbsolute, UniformScale
from two_link_env.sensors import Sensor
from two_link_env.simulation import EnvConfig
from two_link_env.tasks import SetpointTask, TrackingTask, random_targets

try:
    __version__ = version("two-link-arm")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

ENV_ID = "TwoLinkArm-v0"
MAX_EPISODE_STEPS = 1000
"""10 s of simulated time at the default ``dt = 0.01`` s."""

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="two_link_env.env:TwoLinkArmEnv",
        vector_entry_point="two_link_env.vector:TwoLinkArmVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )

__all__ = [
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "Actuator",
    "ArmParams",
    "BandLimitedNoise",
    "EnvConfig",
    "Impulse",
    "JointLimits",
    "ParamRandomization",
    "Sensor",
    "SetpointTask",
    "Sinusoid",
    "Step",
    "TrackingTask",
    "TwoLinkArmEnv",
    "UniformAbsolute",
    "UniformScale",
    "action_to_torque",
    "random_targets",
    "torque_to_action",
]
