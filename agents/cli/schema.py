"""``two-link-arm schema KIND``: the JSON Schema of a file format, for editors.

An editor with a JSON Schema plugin (VS Code's YAML extension, for one) then checks an
experiment config, a search space, an ``agent.json``, a scenario file or the env's settings as
they are typed::

    two-link-arm schema experiment --out experiment.schema.json
    # in the YAML file:  # yaml-language-server: $schema=experiment.schema.json

The schemas are generated from the models that read the files (:mod:`two_link_env.schema`), so
they say what the loaders accept; the loaders' messages add what a schema cannot (the closest
valid key, the checks that relate several settings).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from pydantic import BaseModel

from agents.cli.errors import UsageError
from agents.cli.parser import PROG, add_command
from agents.io import atomic_write_text
from agents.policy.agent_file import AgentFile
from agents.rl.config import ExperimentFile
from agents.rl.search_space import SearchSpaceFile
from agents.schema import json_schema
from two_link_env.scenarios import ScenarioFile
from two_link_env.simulation import EnvSection


@dataclass(frozen=True)
class FileKind:
    """A file format: its model, and the title and description of its schema."""

    model: type[BaseModel]
    title: str
    description: str


KINDS: Final = {
    "experiment": FileKind(
        ExperimentFile,
        "two-link-arm experiment config",
        "A PPO, SAC or TD3 experiment on TwoLinkArm-v0, read by `two-link-arm train --config` "
        "(agents/configs/ppo_two_link_arm.yaml is one). env_kwargs and a mixture group's "
        "env_kwargs are the env's keywords (`two-link-arm schema env`), checked by the env when "
        "the config is resolved.",
    ),
    "search-space": FileKind(
        SearchSpaceFile,
        "two-link-arm search space",
        "The settings `two-link-arm tune --space` searches and their distributions "
        "(agents/configs/search_spaces/ppo.yaml is one).",
    ),
    "agent": FileKind(
        AgentFile,
        "two-link-arm agent.json",
        "What a trained policy expects: written by `two-link-arm train` into every agent "
        "folder, read by agents.load.",
    ),
    "scenario": FileKind(
        ScenarioFile,
        "two-link-arm scenario file",
        "A named evaluation setting, read by every command that takes --scenario "
        "(agents/configs/scenarios/*.yaml are examples): the env's settings, the controllers' "
        "model of the arm, the episode length, the number of episodes and the base seed.",
    ),
    "env": FileKind(
        EnvSection,
        "two-link-arm env settings",
        "The env's keywords as plain data: gym.make('TwoLinkArm-v0', **settings), the env "
        "section of a scenario file, an experiment config's env_kwargs. Every key may be left "
        "out (its default applies).",
    ),
}
"""The file kinds, by the name ``schema`` takes."""


def schema_of(kind: str) -> dict[str, Any]:
    """The JSON Schema of the file kind ``kind`` (one of :data:`KINDS`)."""
    k = KINDS[kind]
    return json_schema(k.model, k.title, k.description)


def add_parser(subparsers: Any) -> None:
    """Register ``schema``."""
    p = add_command(
        subparsers,
        "schema",
        help="the JSON Schema of a file format (for editors)",
        description="Write the JSON Schema (draft 2020-12) of a file format: an experiment "
        "config (train --config), a search space (tune --space), an agent.json, a scenario "
        "file (--scenario) or the env's settings (a scenario's env section, env_kwargs). "
        "Editors with a JSON Schema plugin then check the file as it is typed.",
        epilog=f"example:\n  {PROG} schema experiment --out experiment.schema.json",
    )
    p.add_argument("kind", choices=list(KINDS), help="the file format")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the schema file to write (default: print it)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``schema``."""
    text = json.dumps(schema_of(args.kind), indent=2, ensure_ascii=False) + "\n"
    if args.out is None:
        print(text, end="")
        return 0
    if args.out.exists() and (args.out.is_dir() or not args.force):
        raise UsageError(
            f"--out {str(args.out)!r} exists; pass --force to replace it or choose another file"
            if not args.out.is_dir()
            else f"--out {str(args.out)!r} is a folder; name the schema file"
        )
    atomic_write_text(args.out, text)
    return 0


__all__ = ["KINDS", "FileKind", "schema_of"]
