"""The ``two-link-arm`` command line, a thin front over :mod:`agents.eval` and :mod:`agents.rl`."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from agents.processes import sigterm_as_interrupt  # the standard library only


def main(argv: Sequence[str] | None = None) -> int:
    """The console script: :func:`agents.cli.app.main`, imported on the call.

    Importing it here lets a Ctrl-C (or SIGTERM) while the libraries load (NumPy, Numba,
    Matplotlib...) exit with status 130 (143) quietly, like an interrupt later in the run.
    """
    with sigterm_as_interrupt() as sigterm:
        try:
            from agents.cli.app import main as app_main
        except KeyboardInterrupt:
            stopped = "terminated (SIGTERM)" if sigterm.terminated else "interrupted"
            print(f"two-link-arm: {stopped}", file=sys.stderr)
            return 143 if sigterm.terminated else 130
        return app_main(argv)


__all__ = ["main"]
