"""The agents shipped with the package, in ``agents/shipped/<name>/``."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import Final

from agents.policy.folder import MODEL_FILE

SHIPPED_AGENTS: Final = {
    "ppo": "the shipped PPO agent for set points (random targets, 1 kg arm)",
    "ppo-robust": "the shipped PPO agent for the whole job (set points, moving references, "
    "masses 0.5-2x, disturbances)",
    "ppo-smooth": "the shipped PPO agent for a real arm with smooth torques (the whole job on "
    "the hardware-random plant: friction, actuator delay, lag and rate limit, encoders; CAPS)",
    "sac-robust": "the shipped SAC agent, 1 M steps on ppo-robust's task mixture, for the "
    "comparison of algorithms (it fails most episodes)",
}
"""Names of the shipped agents and what each is for: ``ppo`` (set points of the nominal arm),
``ppo-robust`` (the task mixture: set points, moving references, randomized masses,
disturbances) and ``ppo-smooth`` (the same mixture on the randomized hardware plant, trained for
smooth torques)."""

DEFAULT_AGENT: Final = "ppo"
"""The shipped agent ``agents.shipped_agent_path()`` returns."""


def shipped_agent_path(name: str = DEFAULT_AGENT) -> Path | None:
    """Path of a shipped agent's ``model.zip`` (``agents/shipped/<name>/``, importlib.resources).

    Args:
        name: One of :data:`SHIPPED_AGENTS`.

    Returns:
        The path, or ``None`` if this install does not ship that agent.

    Raises:
        ValueError: If ``name`` is not a shipped agent's name.
    """
    if name not in SHIPPED_AGENTS:
        raise ValueError(f"unknown shipped agent {name!r}; shipped agents: {list(SHIPPED_AGENTS)}")
    path = Path(str(files("agents") / "shipped" / name / MODEL_FILE))
    return path if path.is_file() else None


__all__ = ["DEFAULT_AGENT", "SHIPPED_AGENTS", "shipped_agent_path"]
