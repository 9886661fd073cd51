"""The files of an agent folder (written by ``two-link-arm train``, read by :func:`load`)."""

from __future__ import annotations

from pathlib import Path
from typing import Final

from agents.policy.network import NETWORK_FILE

MODEL_FILE: Final = "model.zip"
"""The stable-baselines3 model (weights and optimizer state; a pickle underneath)."""
VECNORMALIZE_FILE: Final = "vecnormalize.pkl"
"""The ``VecNormalize`` statistics the policy was trained with (a pickle)."""
AGENT_FILE: Final = "agent.json"
"""What the policy expects (:class:`agents.policy.agent_file.AgentFile`)."""
CONFIG_FILE: Final = "config.yml"
"""The resolved experiment config the agent was trained from."""


def agent_files(path: Path) -> tuple[Path, Path, Path, Path]:
    """``(model.zip, vecnormalize.pkl, agent.json, policy.npz)`` of a folder or a model file."""
    if path.is_dir():
        folder, model = path, path / MODEL_FILE
    else:
        folder, model = path.parent, path
    return model, folder / VECNORMALIZE_FILE, folder / AGENT_FILE, folder / NETWORK_FILE


__all__ = ["AGENT_FILE", "CONFIG_FILE", "MODEL_FILE", "NETWORK_FILE", "VECNORMALIZE_FILE"]
