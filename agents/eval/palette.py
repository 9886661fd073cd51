"""Families of policies and one colour per policy, shared by every figure and table.

Policies are grouped by the idea they rest on (:data:`FAMILIES`; trained agents and plug-ins
make families of their own), and each policy gets a shade of its family's hue, so a policy has
the same colour in every figure of a comparison and its relatives look alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

from agents.eval.policies import policy_kind

FAMILIES: Final = (
    ("PID", ("pid", "pid-torque")),
    ("sliding mode", ("smc", "smc-bl", "smc-tanh", "smc-st", "smc-st-implicit")),
    ("computed torque, adaptive", ("ctc", "adaptive")),
    ("MPC", ("mpc", "mpc-of", "mpc-ipopt")),
)
"""The built-in controllers by family, in the order figures and tables show them."""

LEARNED: Final = "trained agents"
PLUGINS: Final = "plug-ins"
OTHER: Final = "other controllers"

SHADES: Final = {
    "PID": ("#8c510a", "#d39b4a", "#5a3206"),
    "sliding mode": ("#08306b", "#4a90d9", "#5fa3d6", "#6a3d9a", "#9a78c4"),
    "computed torque, adaptive": ("#00692f", "#5cc26f", "#7cc47a"),
    "MPC": ("#b2182b", "#f4734e", "#f0876b"),
    LEARNED: ("#222222", "#d6338a", "#8c8c8c", "#e6ab02"),
    PLUGINS: ("#b8860b", "#018571", "#45ad9f", "#c49a3c"),
    OTHER: ("#7f7f7f", "#bcbd22", "#17becf", "#9467bd"),
}
"""Colours of each family, darkest first; a family with more members cycles them."""


def family(name: str) -> str:
    """The family of policy ``name`` (a built-in's, or trained agents, plug-ins, others)."""
    for title, members in FAMILIES:
        if name in members:
            return title
    kind = policy_kind(name)
    return {"agent": LEARNED, "plug-in": PLUGINS}.get(kind, OTHER)


def by_family(policies: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``policies`` grouped by family, families in figure order, members in the given order."""
    order = [title for title, _ in FAMILIES] + [OTHER, PLUGINS, LEARNED]
    groups: dict[str, list[str]] = {}
    for name in policies:
        groups.setdefault(family(name), []).append(name)
    return [(title, groups[title]) for title in order if title in groups]


def colours(policies: Sequence[str]) -> dict[str, str]:
    """One colour per policy: the shades of its family, in the order of ``policies``."""
    out: dict[str, str] = {}
    for title, members in by_family(policies):
        shades = SHADES[title]
        for i, name in enumerate(members):
            out[name] = shades[i % len(shades)]
    return out


__all__ = ["FAMILIES", "LEARNED", "OTHER", "PLUGINS", "by_family", "colours", "family"]
