"""Result files: atomic writes, output folders and run cards.

Every file is written to a temporary file in the same folder and renamed into place
(:func:`os.replace` is atomic on POSIX and Windows), so an interrupted run never leaves a
half-written CSV that looks complete. A command's whole output folder is built the same way: in a
hidden staging folder next to ``--out``, renamed into place when the command finishes
(:class:`OutputDir`).

Two commands never write into the same ``--out`` at once: each holds a lock on
``.<name>.lock`` beside it while it works (:func:`output_lock`, an ``flock`` through ``filelock``:
the kernel holds it, so it cannot be taken twice, and it is gone when its holder's process is,
however it ended).

A run card (``run_card.json``) records what is needed to redo a run: the command line, every
setting, the seeds, the package version, the git commit (if any) and the library versions.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any, Final

import numpy as np
from filelock import FileLock, Timeout

import two_link_env

RUN_CARD: Final = "run_card.json"
"""File name of the run card; its presence marks a folder as a two-link-arm output."""

LIBRARIES: Final = (
    "numpy",
    "gymnasium",
    "numba",
    "matplotlib",
    "pyyaml",
    "tqdm",
    "stable-baselines3",
    "torch",
)
"""Distributions whose versions go into every run card (those installed)."""


class OutputExistsError(FileExistsError):
    """``--out`` names a non-empty folder and ``--force`` was not given (or it is not ours)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def make_public(path: str | Path) -> None:
    """Give a file or folder made by ``tempfile`` (mode 0600/0700) the usual umask-based mode."""
    path = Path(path)
    os.chmod(path, (0o777 if path.is_dir() else 0o666) & ~_umask())


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) and SIGTERM until the block ends, then deliver them.

    For writes that must finish once started: an interrupt that lands inside a library's writer
    can come out as another error (torch's zip writer then reports a corrupt stream instead of
    the ``KeyboardInterrupt``), which the code that saves a checkpoint on Ctrl-C never sees. A
    signal that arrives inside the block goes, after it, to the handler that was in place, and
    acts then as it would have when it came. Ray's task cancellation raises its interrupt through
    the SIGINT handler and is held the same way. Outside the main thread (where signal handlers
    cannot be set) the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        held.append(signum)

    previous = {
        sig: signal.signal(sig, hold)
        for sig in (signal.SIGINT, signal.SIGTERM)
        if signal.getsignal(sig) is not None  # None: set outside Python, left alone
    }
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    for signum in dict.fromkeys(held):
        handler = previous[signal.Signals(signum)]
        if callable(handler):  # a Python handler: Ctrl-C's raises KeyboardInterrupt
            handler(signum, None)
        elif handler == signal.SIG_DFL:  # the default action, e.g. SIGTERM's exit
            signal.raise_signal(signum)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        make_public(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_safe(value: Any) -> Any:
    """Replace non-finite floats by ``None`` (strict JSON has no NaN/inf) and convert NumPy."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if hasattr(value, "tolist"):  # NumPy scalars and arrays
        return _json_safe(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as strict JSON (non-finite numbers become ``null``), atomically."""
    text = json.dumps(_json_safe(data), indent=2, sort_keys=False, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def atomic_write_csv(
    path: str | Path, header: Sequence[str], rows: Iterable[Sequence[Any]]
) -> Path:
    """Write a CSV with ``header`` and ``rows`` atomically (floats with full precision)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_csv_cell(v) for v in row])
    return atomic_write_text(path, buf.getvalue())


def _csv_cell(value: Any) -> Any:
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, float | np.floating):
        return repr(float(value))  # shortest exact round trip; np.float64's repr is not
    if isinstance(value, np.integer):
        return int(value)
    return value


def _is_ours(path: Path) -> bool:
    return (path / RUN_CARD).is_file()


class OutputDir:
    """An output folder built in a staging folder and renamed into place on :meth:`commit`.

    An existing non-empty folder is refused unless ``force`` is true **and** it holds a
    ``run_card.json`` (a previous two-link-arm output); anything else is never deleted.

    Args:
        path: The final folder (``--out``).
        force: Replace a previous two-link-arm output in ``path``.

    Raises:
        OutputExistsError: If ``path`` is a non-empty folder that may not be replaced, or a file.
    """

    def __init__(self, path: str | Path, force: bool = False) -> None:
        """Check ``path`` and create the staging folder beside it."""
        self.path = Path(path)
        if Path.cwd().resolve().is_relative_to(self.path.resolve()):
            raise OutputExistsError(
                f"--out {str(self.path)!r} is the current folder or one above it; choose a new "
                "folder (e.g. runs/NAME)"
            )
        if self.path.exists() and not self.path.is_dir():
            raise OutputExistsError(f"--out {str(self.path)!r} is a file, not a folder")
        if self.path.is_dir() and any(self.path.iterdir()):
            if not force:
                raise OutputExistsError(
                    f"--out {str(self.path)!r} exists and is not empty; pass --force to replace it "
                    "or choose another folder"
                )
            if not _is_ours(self.path):
                raise OutputExistsError(
                    f"--out {str(self.path)!r} is not empty and has no {RUN_CARD}; refusing to "
                    "replace a folder that two-link-arm did not write, even with --force"
                )
        self.force = force
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = contextlib.ExitStack()
        self._lock.enter_context(output_lock(self.path))
        try:
            self.staging = Path(
                tempfile.mkdtemp(prefix=f".{self.path.name}.partial-", dir=self.path.parent)
            )
            make_public(self.staging)
        except BaseException:
            self._lock.close()
            raise

    def __truediv__(self, name: str) -> Path:
        """A path inside the staging folder."""
        return self.staging / name

    def commit(self) -> Path:
        """Move the staging folder into place (replacing a previous output) and return it.

        Raises:
            OutputExistsError: If ``--out`` was filled by someone else while this run worked
                (and ``force`` was not given).
        """
        if (
            self.path.is_dir()
            and any(self.path.iterdir())
            and not (self.force and _is_ours(self.path))
        ):
            raise OutputExistsError(
                f"--out {str(self.path)!r} was written by another process while this run worked; "
                "nothing was replaced (pass --force to replace it)"
            )
        old = None
        if self.path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.old-", dir=self.path.parent))
            os.replace(self.path, old / "out")
        try:
            os.replace(self.staging, self.path)
        except BaseException:
            if old is not None:  # put the previous output back
                os.replace(old / "out", self.path)
                shutil.rmtree(old, ignore_errors=True)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.path

    def discard(self) -> None:
        """Remove the staging folder (after an error or an interrupt)."""
        shutil.rmtree(self.staging, ignore_errors=True)

    def __enter__(self) -> OutputDir:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        try:
            if exc_type is None:
                try:
                    self.commit()
                except BaseException:
                    self.discard()
                    raise
            else:
                self.discard()
        finally:
            self._lock.close()


def _lock_path(path: Path) -> Path:
    return path.parent / f".{path.name}.lock"


@contextlib.contextmanager
def output_lock(path: str | Path) -> Iterator[Path]:
    """Hold the lock of the output folder ``path`` (``.<name>.lock`` beside it) for the block.

    The lock is an ``flock`` on that file (``filelock``): one process at a time holds it, and the
    kernel releases it when its holder's process ends, so a lock left by a killed run is free
    and no two runs can both take it over. The holder's PID is written into the file for the
    message of the run that is refused; the file is removed, while still held, at the end.

    Yields:
        The lock file's path.

    Raises:
        OutputExistsError: If another process holds the lock (its PID named).
    """
    path = Path(path)
    lock_path = _lock_path(path)
    lock = FileLock(lock_path, timeout=0)
    try:
        lock.acquire()
    except Timeout:
        try:
            pid = int(lock_path.read_text(encoding="utf-8").strip() or "0")
        except (OSError, ValueError):
            pid = 0
        holder = f" (pid {pid})" if pid > 0 else ""
        raise OutputExistsError(
            f"--out {str(path)!r} is being written by another two-link-arm run{holder}; wait "
            "for it to finish or choose another folder"
        ) from None
    try:
        lock_path.write_text(f"{os.getpid()}\n", encoding="utf-8")
        yield lock_path
    finally:
        # Removed while held: a process that opened the file before this finds it unlinked
        # once it gets the lock, and takes a new one (filelock checks); then it is released.
        lock_path.unlink(missing_ok=True)
        lock.release()


def git_commit(path: str | Path | None = None) -> dict[str, Any] | None:
    """The git commit of the source tree holding this package (``None`` outside a git tree).

    Returns:
        ``{"commit": sha, "dirty": bool}`` or ``None``.
    """
    where = Path(path) if path is not None else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5
        )
        if sha.returncode != 0:
            return None
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha.stdout.strip(), "dirty": bool(status.stdout.strip())}


def library_versions() -> dict[str, str]:
    """Installed versions of :data:`LIBRARIES` (missing ones are left out)."""
    out = {}
    for name in LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def package_version() -> str:
    """The installed two-link-arm version (``0.0.0+unknown`` from a bare source tree)."""
    return two_link_env.__version__


def run_card(command: str, settings: dict[str, Any], **extra: Any) -> dict[str, Any]:
    """Everything needed to redo a run.

    Args:
        command: Subcommand name (``evaluate``, ``compare``, ...).
        settings: Every setting of the run (scenarios as data, policies, seeds, dt, ...).
        **extra: More top-level entries (wall time, file list, ...).
    """
    return {
        "tool": "two-link-arm",
        "command": command,
        "argv": list(sys.argv),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "package_version": package_version(),
        "git": git_commit(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "libraries": library_versions(),
        "settings": settings,
        **extra,
    }
