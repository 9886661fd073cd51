"""``two-link-arm list``: the policies and scenarios of this install."""

from __future__ import annotations

import argparse
from typing import Any

import baselines
from agents.cli.parser import PROG, add_command
from agents.policy.shipped import SHIPPED_AGENTS, shipped_agent_path
from two_link_env.scenarios import BUILTIN_SCENARIOS


def add_parser(subparsers: Any) -> None:
    """Register ``list``."""
    p = add_command(subparsers, "list", help="list policies and scenarios")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``list``."""
    del args
    print("policies:")
    for name, text in baselines.describe().items():
        print(f"  {name:12s} {text}")
    for name, what in SHIPPED_AGENTS.items():
        here = shipped_agent_path(name) is not None
        print(f"  {name:12s} {what}" + ("" if here else " (absent)"))
    print(f"  {'ppo:PATH':12s} a trained agent saved by `{PROG} train`")
    print("scenarios:")
    for name, s in BUILTIN_SCENARIOS.items():
        print(f"  {name:20s} {s.description}")
    print("  PATH.yaml            a scenario file (see two_link_env.scenarios.load_scenario)")
    return 0
