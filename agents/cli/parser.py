"""The one argument parser and help formatter of every ``two-link-arm`` command.

An argument argparse refuses is reported on one line, with where to get help, and the command
exits with status 2, as for every other user error (:mod:`agents.cli.errors`).
"""

from __future__ import annotations

import argparse
from typing import Any, Final, NoReturn

from agents.cli.errors import EXIT_USAGE

PROG: Final = "two-link-arm"


class Parser(argparse.ArgumentParser):
    """``argparse`` that reports errors on one line (plus where to get help), exit status 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG sub: error: message (see --help)`` and exit 2."""
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the examples' line breaks; shows a default only where it says something.

    An option's default is appended as ``(default: X)`` unless its help already says it, or it
    is ``None`` (the help says what happens then) or ``False`` (a flag).
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default in (None, False, argparse.SUPPRESS)
            or not action.option_strings
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list) else default
        return f"{text} (default: {shown})"


def add_command(subparsers: Any, name: str, **kwargs: Any) -> Parser:
    """A subcommand's parser, with the one :class:`Formatter`."""
    parser: Parser = subparsers.add_parser(name, formatter_class=Formatter, **kwargs)
    return parser


def say(args: argparse.Namespace, text: str) -> None:
    """Print ``text`` unless ``-q``."""
    if not getattr(args, "quiet", False):
        print(text, end="" if text.endswith("\n") else "\n")


__all__ = ["PROG", "Formatter", "Parser", "add_command", "say"]
