"""``two-link-arm export-policy DIR --trust-pickle``: give an old agent folder its policy.npz.

Agent folders written before ``policy.npz`` existed hold the agent only in stable-baselines3's
``model.zip`` and ``vecnormalize.pkl``, which are pickles: reading them runs whatever code they
name. Every other command reads an agent from ``agent.json`` and ``policy.npz`` only, as data;
this one reads the pickles (with stable-baselines3 and torch, the RL extra), once, for a folder
the user vouches for with ``--trust-pickle``, and writes the folder's ``policy.npz``
(:func:`agents.policy.sb3.export_network`).
"""

from __future__ import annotations

import argparse
import textwrap
from pathlib import Path
from typing import Any

from agents.cli.errors import UsageError
from agents.cli.parser import PROG, add_command, say
from agents.policy.folder import AGENT_FILE, MODEL_FILE
from agents.policy.network import NETWORK_FILE


def add_parser(subparsers: Any) -> None:
    """Register ``export-policy``."""
    p = add_command(
        subparsers,
        "export-policy",
        help="write policy.npz into an agent folder that lacks it (reads its pickles)",
        description=textwrap.fill(
            "Write DIR/policy.npz, the agent's network and observation normalization as plain "
            "arrays, from DIR's model.zip and vecnormalize.pkl (stable-baselines3 pickles, read "
            "with the RL extra). Reading a pickle runs whatever code it names, so the command "
            "asks for --trust-pickle: export only folders you trust. Every other command then "
            "reads the agent as data, from agent.json and policy.npz alone.",
            width=79,
        ),
        epilog=f"example:\n  {PROG} export-policy runs/old-ppo --trust-pickle",
    )
    p.add_argument("folder", type=Path, metavar="DIR", help=f"agent folder (or its {MODEL_FILE})")
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="read the folder's pickles (required: they run code when read)",
    )
    p.add_argument("--force", action="store_true", help=f"replace an existing {NETWORK_FILE}")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``export-policy``."""
    folder = args.folder.parent if args.folder.name == MODEL_FILE else args.folder
    if not folder.is_dir():
        raise UsageError(f"DIR {str(args.folder)!r} is not an agent folder")
    if not (folder / AGENT_FILE).is_file() or not (folder / MODEL_FILE).is_file():
        raise UsageError(
            f"{str(folder)!r} is not an agent folder (it needs {AGENT_FILE} and {MODEL_FILE})"
        )
    if (folder / NETWORK_FILE).exists() and not args.force:
        raise UsageError(
            f"{str(folder / NETWORK_FILE)!r} exists; the agent is read from it already (pass "
            "--force to write it again from the pickles)"
        )
    if not args.trust_pickle:
        raise UsageError(
            f"export-policy reads {str(folder / MODEL_FILE)!r} and vecnormalize.pkl, pickles "
            "that run any code they hold; pass --trust-pickle if you trust the folder"
        )
    try:
        from agents.policy.sb3 import export_network  # stable-baselines3 and torch
    except ModuleNotFoundError as exc:
        raise UsageError(
            f"export-policy needs the RL extra ({exc.name} is missing): "
            "pip install 'two-link-arm[rl]'"
        ) from None
    path = export_network(folder)
    say(args, f"wrote {path}")
    return 0


__all__ = ["add_parser", "run"]
