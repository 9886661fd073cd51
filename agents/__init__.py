"""Learning agents for ``TwoLinkArm-v0``: PPO training, loading, evaluation and the CLI.

Importing :mod:`agents` is cheap: torch and stable-baselines3 are imported only when an agent
is loaded or trained. ``agents.load(path)`` returns a trained PPO agent with the same
``predict``/``reset`` interface as the classical baselines; ``agents.shipped_agent_path()``
is the agent shipped with the package (``None`` if this install has none).
"""

from __future__ import annotations

from typing import Any

__all__ = ["load", "shipped_agent_path", "train"]


def __getattr__(name: str) -> Any:
    """Lazy ``load``, ``shipped_agent_path`` (:mod:`agents.policy`), ``train``."""
    if name in ("load", "shipped_agent_path"):
        import agents.policy

        return getattr(agents.policy, name)
    if name == "train":
        from agents.rl.training import train

        return train
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
