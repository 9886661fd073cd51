"""The ``two-link-arm`` command line, a thin front over :mod:`agents.eval` and :mod:`agents.rl`."""

from __future__ import annotations

from agents.cli.app import main

__all__ = ["main"]
