"""How many threads torch may use: one environment variable, read where torch is started."""

from __future__ import annotations

import os
from typing import Final

THREADS_VARIABLE: Final = "TWO_LINK_ARM_TORCH_THREADS"
"""Environment variable: torch threads used by loaded agents and training (the CLI sets 1; a
Ray task or a pool worker sets 1 for itself)."""


def torch_threads(default: int | None = None) -> int | None:
    """The thread count :data:`THREADS_VARIABLE` asks for, or ``default`` if it is not set."""
    value = os.environ.get(THREADS_VARIABLE)
    return int(value) if value else default


def one_thread() -> None:
    """Ask for one torch thread in this process (a Ray task, a worker: it holds one CPU)."""
    os.environ[THREADS_VARIABLE] = "1"


__all__ = ["THREADS_VARIABLE", "one_thread", "torch_threads"]
