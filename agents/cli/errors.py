"""The one place where errors become the command line's one-line messages and exit statuses.

Every check of the user's input in this project raises ``ValueError`` or ``TypeError`` (or one
of the errors below) with a message that names the setting; :func:`guarded` prints it as
``two-link-arm SUBCOMMAND: error: ...`` and returns 2. A worker process that died (of the
local pool, or of Ray after its retries) returns 1, also as one line. An interrupt returns 130
for Ctrl-C and 143 for SIGTERM (:func:`agents.processes.sigterm_as_interrupt` turns it into an
interrupt), after the same cleanup. ``TWO_LINK_ARM_DEBUG=1`` shows the traceback of an error
instead.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any, Final

from agents.eval.jobs import BackendUnavailableError, WorkerFailedError
from agents.eval.policy_errors import UnknownPolicyError
from agents.io import OutputExistsError
from agents.processes import Terminated, sigterm_received
from two_link_env.scenarios import ScenarioError

EXIT_FAILED: Final = 1
"""A worker process died during the work (not the user's input)."""
EXIT_USAGE: Final = 2
EXIT_INTERRUPTED: Final = 130
"""Ctrl-C (SIGINT): 128 + 2."""
EXIT_TERMINATED: Final = 143
"""SIGTERM: 128 + 15."""

DEBUG_VARIABLE: Final = "TWO_LINK_ARM_DEBUG"
"""Set to 1 to get the traceback of an error that the CLI would print as one line."""


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""


def fail(prog: str, message: Any) -> int:
    """Print ``prog: error: message`` on one line to stderr; returns the exit status 2."""
    text = " ".join(str(message).split()) or type(message).__name__
    print(f"{prog}: error: {text}", file=sys.stderr)
    return EXIT_USAGE


def _terminated(prog: str) -> int:
    print(f"{prog}: terminated (SIGTERM); no output was written", file=sys.stderr)
    return EXIT_TERMINATED


def guarded(prog: str, action: Callable[[], int]) -> int:
    """Run ``action`` and return its exit status, or that of the error or interrupt it raised.

    Exit status 2 for every error in the user's input, whatever stage finds it (arguments,
    files, settings refused by the env, the controllers or the trainer), printed as one line;
    1 when a worker process died; 130 when interrupted by Ctrl-C and 143 by SIGTERM, with no
    output left behind.
    """
    try:
        return int(action())
    except KeyboardInterrupt as exc:
        if isinstance(exc, Terminated) or sigterm_received():
            return _terminated(prog)
        print(f"{prog}: interrupted; no output was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except WorkerFailedError as exc:
        if sigterm_received():  # a worker stopped by the same SIGTERM (Ray's may abort)
            return _terminated(prog)
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(f"{prog}: failed: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_FAILED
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


__all__ = [
    "DEBUG_VARIABLE",
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "UsageError",
    "fail",
    "guarded",
]
