"""``two-link-arm list``: the policies and scenarios of this install."""

from __future__ import annotations

import argparse
from typing import Any

import baselines
from agents.cli.parser import PROG, add_command
from agents.eval import plugins
from agents.eval import policies as policy_names
from agents.policy.shipped import SHIPPED_AGENTS, shipped_agent_path
from two_link_env.scenarios import BUILTIN_SCENARIOS


def add_parser(subparsers: Any) -> None:
    """Register ``list``."""
    p = add_command(
        subparsers,
        "list",
        help="list policies and scenarios",
        description="The policies (baselines, shipped agents, plug-ins of installed packages "
        f"through the '{plugins.ENTRY_POINT_GROUP}' entry points) and the scenarios.",
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``list``."""
    del args
    rows = list(baselines.describe().items())
    for name, what in SHIPPED_AGENTS.items():
        rows.append((name, what + ("" if shipped_agent_path(name) is not None else " (absent)")))
    eps = plugins.entry_points()
    for name in policy_names.entry_point_names():
        ep = eps[name]
        source = f" ({ep.dist.name})" if ep.dist is not None else ""
        rows.append((name, f"plug-in {ep.value}{source}"))
    rows += [
        ("agent:PATH", f"a trained agent (PPO, SAC, TD3) saved by `{PROG} train`"),
        ("ppo:PATH", "the same as agent:PATH"),
        ("MODULE:ATTR", "a plug-in: a class with predict/reset, or a factory(env, nominal)"),
        ("FILE.py:ATTR", "a plug-in from a Python file"),
    ]
    width = max(len(name) for name, _ in rows)
    print("policies:")
    for name, text in rows:
        print(f"  {name:{width}s}  {text}")
    print("scenarios:")
    width = max(len(name) for name in BUILTIN_SCENARIOS)
    for name, s in BUILTIN_SCENARIOS.items():
        print(f"  {name:{width}s}  {s.description}")
    print(f"  {'PATH.yaml':{width}s}  a scenario file (see the environment guide's scenario files)")
    return 0
