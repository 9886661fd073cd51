"""The policy runtime: a trained agent as a NumPy policy, below evaluation and training.

:func:`load` reads an agent folder (``agent.json``, ``policy.npz``) into a :class:`TrainedAgent`
with the ``predict``/``reset`` interface of the classical controllers; the NumPy network
(:mod:`agents.policy.network`), the feature transform (:mod:`agents.policy.features`), the
``agent.json`` format (:mod:`agents.policy.agent_file`), the activations
(:mod:`agents.policy.activations`) and the shipped agents (:mod:`agents.policy.shipped`) live
here, for :mod:`agents.eval` and :mod:`agents.rl` alike. Acting imports neither torch nor
stable-baselines3; only :mod:`agents.policy.sb3` (reading a folder without ``policy.npz``,
copying a policy out of a model) does.
"""

from __future__ import annotations

from agents.policy.agent import PPOAgent, TrainedAgent, load
from agents.policy.shipped import SHIPPED_AGENTS, shipped_agent_path

__all__ = ["SHIPPED_AGENTS", "PPOAgent", "TrainedAgent", "load", "shipped_agent_path"]
