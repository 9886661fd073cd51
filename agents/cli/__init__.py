"""The ``two-link-arm`` command line, a thin front over :mod:`agents.eval` and :mod:`agents.rl`."""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """The console script: :func:`agents.cli.app.main`, imported on the call.

    Importing it here lets a Ctrl-C while the libraries load (NumPy, Numba, Matplotlib...)
    exit with status 130 quietly, like an interrupt later in the run.
    """
    try:
        from agents.cli.app import main as app_main
    except KeyboardInterrupt:
        print("two-link-arm: interrupted", file=sys.stderr)
        return 130
    return app_main(argv)


__all__ = ["main"]
