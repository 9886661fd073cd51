"""Root pytest configuration: the environment of the notebooks executed by nbmake.

``python -m pytest`` runs ``notebooks/*.ipynb`` with nbmake (``--nbmake`` in ``addopts``), each
in a fresh Jupyter kernel: a subprocess whose working directory is ``notebooks/`` and whose
environment is this process's. While a notebook item runs (and only then), this sets

* ``TWO_LINK_ARM_QUICK=1``, unless it is already set: the notebooks' small CI settings
  (``TWO_LINK_ARM_QUICK=0 python -m pytest notebooks/`` runs them at full settings);
* the repository root first on ``PYTHONPATH``, so the kernel imports this checkout even where
  it is not pip-installed;
* one BLAS/torch thread and pygame's quiet, window-less drivers;
* ``PYTHONWARNINGS=error`` (except ``PendingDeprecationWarning``, which ipykernel itself emits
  at shutdown), so that a warning raised by a notebook's code fails it, as pytest's
  ``filterwarnings = ["error"]`` does for the tests.

The previous values are restored afterwards, so the tests in ``tests/`` never see them.

It also gives the test process Python's own Ctrl-C handler where it started with SIGINT
ignored (as a shell does for a command it runs in the background), so that the commands the
tests start and stop with SIGINT receive it as they would from a terminal: an ignored signal is
inherited by a child, a handled one is reset to the default.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent


def pytest_configure(config: pytest.Config) -> None:
    """Ctrl-C handled, not ignored, in this process and so in every process it starts."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def notebook_environment(environ: dict[str, str]) -> dict[str, str]:
    """The variables to set for a notebook kernel, given the current environment."""
    path = environ.get("PYTHONPATH", "")
    return {
        "TWO_LINK_ARM_QUICK": environ.get("TWO_LINK_ARM_QUICK", "1"),
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), path) if p),
        "OMP_NUM_THREADS": environ.get("OMP_NUM_THREADS", "1"),
        "SDL_VIDEODRIVER": environ.get("SDL_VIDEODRIVER", "dummy"),
        "SDL_AUDIODRIVER": environ.get("SDL_AUDIODRIVER", "dummy"),
        "PYGAME_HIDE_SUPPORT_PROMPT": "1",
        "PYTHONWARNINGS": environ.get("PYTHONWARNINGS", "error,ignore::PendingDeprecationWarning"),
    }


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Iterator[None]:
    """Run a notebook item with :func:`notebook_environment` set; other items unchanged."""
    if item.path.suffix != ".ipynb":
        return (yield)
    changes = notebook_environment(dict(os.environ))
    saved = {key: os.environ.get(key) for key in changes}
    os.environ.update(changes)
    try:
        return (yield)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark the notebooks ``slow``: ``python -m pytest -m "not slow"`` is the fast local loop."""
    for item in items:
        if item.path.suffix == ".ipynb":
            item.add_marker(pytest.mark.slow)
