"""Every process has an owner: workers die with their command, SIGTERM acts like Ctrl-C.

Three pieces, used by the command line and the local worker pool
(:mod:`agents.eval.backends`):

* :func:`sigterm_as_interrupt` turns SIGTERM into :class:`Terminated`, a
  :class:`KeyboardInterrupt`, for the length of a block: whatever cleans up after Ctrl-C
  (the staging folder, the output lock, the worker pool, a Ray instance, a training
  checkpoint) then runs after SIGTERM too, and the command exits with status 143 instead of
  130 (:mod:`agents.cli.errors`);
* :func:`die_with_parent`, called first thing in a worker process, ends the worker the moment
  its parent process ends, however it ended (SIGKILL included): on Linux the kernel sends the
  worker SIGKILL (``prctl(PR_SET_PDEATHSIG)``); elsewhere a thread waits on the
  :mod:`multiprocessing` sentinel of the parent (a pipe or a process handle that becomes ready
  when the parent is gone) and ends the worker then;
* :func:`stop_processes` ends worker processes and waits until they are gone;
* :func:`owned_processes` tags every process started within a block (an environment variable
  they inherit, down to their own children) and starts a small reaper process that, once this
  process has ended or left the block, however it ended, kills every process still carrying
  the tag, and every process it saw descend from this one during the block (Linux, where
  ``/proc`` shows each process's environment and parent). A local Ray instance is started
  within it (:func:`agents.eval.distributed.ray_session`): Ray ties its own daemons to the
  driver, but its helper processes (the dashboard and runtime-env agents) can take many
  seconds to notice that the driver is gone, and they overwrite the environment that
  ``/proc`` shows with their process title, tag included: the reaper knows them as
  descendants. (Elsewhere Ray's own reaper ends its process group when the driver dies.)

Run as ``python -m agents.processes TAG``, this module is that reaper.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import multiprocessing
import multiprocessing.connection
import os
import secrets
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from typing import Any, Final

PR_SET_PDEATHSIG: Final = 1
"""``prctl`` option: the signal the kernel sends this process when its parent thread ends."""

STOP_GRACE_S: Final = 1.0
"""How long :func:`stop_processes` waits after SIGTERM before it sends SIGKILL."""

OWNER_VARIABLE: Final = "TWO_LINK_ARM_OWNER"
"""The environment variable that tags the processes of an :func:`owned_processes` block."""

WATCH_PERIOD_S: Final = 0.25
"""How often the reaper of :func:`owned_processes` records the owner's descendants (less often
where reading ``/proc`` would take more than 2 % of a core)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: raised in the main thread, as Ctrl-C raises ``KeyboardInterrupt``."""


class SigtermHandler:
    """The SIGTERM handler of :func:`sigterm_as_interrupt`; it records what it received.

    The first SIGTERM raises :class:`Terminated`; later ones (while the cleanup it started
    runs) are recorded and otherwise ignored, so a second SIGTERM cannot cut the cleanup short.

    Attributes:
        received: How many SIGTERMs arrived.
    """

    def __init__(self) -> None:
        self.received = 0

    @property
    def terminated(self) -> bool:
        """Whether a SIGTERM arrived."""
        return self.received > 0

    def __call__(self, signum: int, frame: Any) -> None:
        """Raise :class:`Terminated` on the first SIGTERM."""
        self.received += 1
        if self.received == 1:
            raise Terminated


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[SigtermHandler]:
    """Within the block, SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``).

    Nested blocks share the outer handler, so the outermost caller learns of every SIGTERM.
    Outside the main thread (where handlers cannot be set) the block runs as it is and the
    handler yielded never records anything.

    Yields:
        The handler; its :attr:`~SigtermHandler.terminated` says whether SIGTERM arrived.
    """
    current = signal.getsignal(signal.SIGTERM)
    if isinstance(current, SigtermHandler):
        yield current
        return
    handler = SigtermHandler()
    if threading.current_thread() is not threading.main_thread() or current is None:
        yield handler  # None: a handler set outside Python, left alone
        return
    signal.signal(signal.SIGTERM, handler)
    try:
        yield handler
    finally:
        signal.signal(signal.SIGTERM, current)


def sigterm_received() -> bool:
    """Whether the SIGTERM handler of an enclosing :func:`sigterm_as_interrupt` block has fired.

    A library may catch the :class:`Terminated` it raised and raise a plain
    ``KeyboardInterrupt`` instead (Ray's ``ray.wait`` does); this tells the two apart.
    """
    handler = signal.getsignal(signal.SIGTERM)
    return isinstance(handler, SigtermHandler) and handler.terminated


def _set_parent_death_signal(signum: int) -> bool:
    """``prctl(PR_SET_PDEATHSIG, signum)`` through the C library; ``False`` where unavailable."""
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        return bool(libc.prctl(PR_SET_PDEATHSIG, signum, 0, 0, 0) == 0)
    except (OSError, AttributeError):
        return False


def _watch_parent(sentinel: Any) -> None:
    multiprocessing.connection.wait([sentinel])
    os._exit(1)


def die_with_parent(parent_pid: int) -> str:
    """End this process as soon as its parent ``parent_pid`` ends, however it ends.

    Call it first thing in a worker process. On Linux the kernel kills the worker with
    SIGKILL when its parent ends (``PR_SET_PDEATHSIG``); elsewhere a daemon thread waits on
    the parent's :mod:`multiprocessing` sentinel and ends the worker when it becomes ready.
    If the parent has already gone by the time of the call, the worker ends at once.

    Args:
        parent_pid: The PID of the process that started this one (``os.getpid()`` in the
            parent).

    Returns:
        ``"pdeathsig"`` or ``"sentinel"``: how this process watches its parent.

    Raises:
        RuntimeError: Where neither works (not a :mod:`multiprocessing` child on a system
            without ``PR_SET_PDEATHSIG``).
    """
    if _set_parent_death_signal(signal.SIGKILL):
        if os.getppid() != parent_pid:  # the parent ended before the signal was set
            os._exit(1)
        return "pdeathsig"
    parent = multiprocessing.parent_process()
    sentinel = getattr(parent, "sentinel", None)
    if sentinel is None:
        raise RuntimeError(
            "cannot watch the parent process: no PR_SET_PDEATHSIG here and this process was "
            "not started by multiprocessing"
        )
    threading.Thread(target=_watch_parent, args=(sentinel,), daemon=True).start()
    return "sentinel"


def start_worker(parent_pid: int) -> None:
    """A worker process's first act: die with ``parent_pid``, leave Ctrl-C to the parent.

    A pool's ``initializer``. It imports nothing heavy, so that it runs within a fraction of
    a second of the worker's start, before the worker imports what its work needs.
    """
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def stop_processes(
    processes: Iterable[multiprocessing.process.BaseProcess], grace_s: float = STOP_GRACE_S
) -> None:
    """End ``processes`` and wait until each is gone: SIGTERM, then SIGKILL after ``grace_s``."""
    procs = [p for p in processes if p.is_alive()]
    for p in procs:
        with contextlib.suppress(OSError, ValueError):
            p.terminate()
    deadline = time.monotonic() + grace_s
    for p in procs:
        p.join(max(deadline - time.monotonic(), 0.0))
    for p in procs:
        if p.is_alive():
            with contextlib.suppress(OSError, ValueError):
                p.kill()
            p.join()


def tagged_processes(tag: str) -> list[int]:
    """PIDs of the live processes whose environment holds ``OWNER_VARIABLE=tag`` (not this one).

    Read from ``/proc`` (Linux); elsewhere the list is empty.
    """
    entry = f"{OWNER_VARIABLE}={tag}".encode()
    me = os.getpid()
    found: list[int] = []
    if not os.path.isdir("/proc/self"):
        return found
    for name in os.listdir("/proc"):
        if not name.isdigit() or int(name) == me:
            continue
        try:
            with open(f"/proc/{name}/environ", "rb") as fh:
                environ = fh.read().split(b"\0")
            with open(f"/proc/{name}/stat", "rb") as fh:
                state = fh.read().rpartition(b")")[2].split()[0]
        except (OSError, IndexError):
            continue  # gone meanwhile, or not ours to read
        if entry in environ and state not in (b"Z", b"X"):
            found.append(int(name))
    return found


def process_table() -> dict[int, tuple[int, int]]:
    """``{pid: (parent pid, start time)}`` of the live processes, from ``/proc`` (Linux).

    The start time is in clock ticks since boot: with the PID, it names one process even after
    the PID has been reused. Elsewhere the table is empty.
    """
    table: dict[int, tuple[int, int]] = {}
    if not os.path.isdir("/proc/self"):
        return table
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as fh:
                fields = fh.read().rpartition(b")")[2].split()
            if fields[0] not in (b"Z", b"X"):
                table[int(name)] = (int(fields[1]), int(fields[19]))
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
    return table


def descendants(roots: Iterable[int], table: dict[int, tuple[int, int]]) -> set[int]:
    """The PIDs of ``table`` below any of ``roots`` in the process tree (children, theirs, ...)."""
    children: dict[int, list[int]] = {}
    for pid, (parent, _) in table.items():
        children.setdefault(parent, []).append(pid)
    found: set[int] = set()
    todo = [child for root in roots for child in children.get(root, ())]
    while todo:
        pid = todo.pop()
        if pid not in found:
            found.add(pid)
            todo.extend(children.get(pid, ()))
    return found


def kill_tagged(tag: str, rounds: int = 20, known: dict[int, int] | None = None) -> int:
    """SIGKILL every process tagged ``tag`` until none is left; returns how many were killed.

    Args:
        tag: The value of :data:`OWNER_VARIABLE` to look for.
        rounds: At most this many looks at ``/proc``, 20 ms apart.
        known: ``{pid: start time}`` of more processes to end (as :func:`process_table`
            gives them), with every descendant of theirs; a PID whose start time differs is
            another process by now and is left alone.
    """
    killed = 0
    quiet = 0
    for _ in range(rounds):
        pids = set(tagged_processes(tag))
        if known:
            table = process_table()
            alive = {pid for pid, start in known.items() if table.get(pid, (0, -1))[1] == start}
            pids |= alive | descendants(alive, table)
            pids.discard(os.getpid())
        if not pids:
            quiet += 1
            if quiet == 2:  # none twice in a row: nothing was starting meanwhile
                break
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
                killed += 1
        time.sleep(0.02)
    return killed


@contextlib.contextmanager
def owned_processes() -> Iterator[str]:
    """Every process started in the block dies by the time this process has left it or ended.

    The block's processes (and theirs) inherit :data:`OWNER_VARIABLE` with a tag of this
    block. A reaper process waits for this process to end the block (or to die, SIGKILL
    included: it reads the end of a pipe that only this process holds), recording meanwhile
    every process that descends from this one and started in the block (every
    :data:`WATCH_PERIOD_S`: a process may hide its tag, and an orphan its ancestry, but not
    both from the reaper); then it kills every process still tagged or recorded, with their
    descendants (:func:`kill_tagged`), and exits.

    Yields:
        The tag.
    """
    tag = f"{os.getpid()}-{secrets.token_hex(8)}"
    path = os.pathsep.join(p for p in sys.path if p)
    reaper = subprocess.Popen(
        [sys.executable, "-m", "agents.processes", tag],
        stdin=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": path},
    )
    previous = os.environ.get(OWNER_VARIABLE)
    os.environ[OWNER_VARIABLE] = tag
    try:
        yield tag
    finally:
        if previous is None:
            os.environ.pop(OWNER_VARIABLE, None)
        else:
            os.environ[OWNER_VARIABLE] = previous
        if reaper.stdin is not None:
            reaper.stdin.close()
        reaper.wait()


def _reap(tag: str) -> None:
    """The reaper of :func:`owned_processes`.

    Until stdin ends (the owner closed the pipe or died), it records every process that
    descends from the owner (its parent) and started after the reaper did, every
    :data:`WATCH_PERIOD_S`; then it kills those still alive, their descendants and every
    process tagged ``tag``.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):  # a signal to the whole group: finish the job
        signal.signal(sig, signal.SIG_IGN)
    if not os.path.isdir("/proc/self"):
        # no process table to watch (and Windows cannot select on a pipe): wait for the
        # owner to end, then kill the tagged
        sys.stdin.buffer.read()
        kill_tagged(tag)
        return
    owner, me = os.getppid(), os.getpid()
    born = process_table().get(me, (0, 0))[1]
    seen: dict[int, int] = {}
    stdin = sys.stdin.fileno()
    while True:
        start = time.perf_counter()
        table = process_table()
        for pid in descendants([owner], table) - {me}:
            if table[pid][1] >= born:  # not what the owner ran before the block
                seen[pid] = table[pid][1]
        # on a machine of many processes a look takes longer: at most 2 % of a core
        period = max(WATCH_PERIOD_S, 50 * (time.perf_counter() - start))
        ready, _, _ = select.select([stdin], [], [], period)
        if ready and not os.read(stdin, 4096):
            break
    kill_tagged(tag, known=seen)


__all__ = [
    "OWNER_VARIABLE",
    "STOP_GRACE_S",
    "WATCH_PERIOD_S",
    "SigtermHandler",
    "Terminated",
    "descendants",
    "die_with_parent",
    "kill_tagged",
    "owned_processes",
    "process_table",
    "sigterm_as_interrupt",
    "sigterm_received",
    "start_worker",
    "stop_processes",
    "tagged_processes",
]

if __name__ == "__main__":
    _reap(sys.argv[1])
