"""The one place where errors become the command line's one-line messages and exit statuses.

Every check of the user's input in this project raises ``ValueError`` or ``TypeError`` (or one
of the errors below) with a message that names the setting; :func:`guarded` prints it as
``two-link-arm SUBCOMMAND: error: ...`` and returns 2. An interrupt (Ctrl-C, SIGTERM) returns
130. ``TWO_LINK_ARM_DEBUG=1`` shows the traceback of an error instead.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any, Final

from agents.eval.jobs import BackendUnavailableError
from agents.eval.policies import UnknownPolicyError
from agents.io import OutputExistsError
from two_link_env.scenarios import ScenarioError

EXIT_USAGE: Final = 2
EXIT_INTERRUPTED: Final = 130

DEBUG_VARIABLE: Final = "TWO_LINK_ARM_DEBUG"
"""Set to 1 to get the traceback of an error that the CLI would print as one line."""


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""


def fail(prog: str, message: Any) -> int:
    """Print ``prog: error: message`` on one line to stderr; returns the exit status 2."""
    text = " ".join(str(message).split()) or type(message).__name__
    print(f"{prog}: error: {text}", file=sys.stderr)
    return EXIT_USAGE


def guarded(prog: str, action: Callable[[], int]) -> int:
    """Run ``action`` and return its exit status, or that of the error or interrupt it raised.

    Exit status 2 for every error in the user's input, whatever stage finds it (arguments,
    files, settings refused by the env, the controllers or the trainer), printed as one line;
    130 when interrupted, with no output left behind.
    """
    try:
        return int(action())
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no output was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (
        UsageError,
        ScenarioError,
        OutputExistsError,
        UnknownPolicyError,
        BackendUnavailableError,
    ) as exc:
        return fail(prog, exc)
    except (ValueError, TypeError, FileNotFoundError) as exc:
        if os.environ.get(DEBUG_VARIABLE):
            raise
        return fail(prog, exc)
    except OSError as exc:  # e.g. --out inside a file, or not writable
        if os.environ.get(DEBUG_VARIABLE):
            raise
        where = f" {exc.filename!r}" if exc.filename else ""
        return fail(prog, f"cannot write{where}: {exc.strerror or exc}")


__all__ = ["DEBUG_VARIABLE", "EXIT_INTERRUPTED", "EXIT_USAGE", "UsageError", "fail", "guarded"]
