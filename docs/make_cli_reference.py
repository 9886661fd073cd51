"""Regenerate docs/cli.md from the live parser: ``python docs/make_cli_reference.py``.

``tests/test_docs_cli.py`` fails when docs/cli.md and ``--help`` disagree.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADER = """# `two-link-arm` command-line reference

The programs' own `--help`, one block per subcommand (regenerate with
`python docs/make_cli_reference.py`; `tests/test_docs_cli.py` keeps it in sync).
"""


def subcommand_help() -> dict[str, str]:
    """``--help`` text of the program and of every subcommand, at 100 columns."""
    os.environ["COLUMNS"] = "100"
    sys.path.insert(0, str(ROOT))
    from agents.cli.app import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # argparse has no public accessor
    return {"two-link-arm": parser.format_help()} | {
        name: sub.format_help() for name, sub in commands.items()
    }


def render() -> str:
    """The whole of docs/cli.md."""
    parts = [HEADER]
    for name, text in subcommand_help().items():
        title = "two-link-arm --help" if name == "two-link-arm" else f"two-link-arm {name} --help"
        parts.append(f"## `{title}`\n\n<!-- cli-help: {name} -->\n```text\n{text.rstrip()}\n```\n")
    return "\n".join(parts)


if __name__ == "__main__":
    (ROOT / "docs" / "cli.md").write_text(render(), encoding="utf-8")
