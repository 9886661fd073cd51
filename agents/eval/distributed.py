"""Evaluation on Ray: jobs cut into shards of episodes, run as Ray tasks, merged in a fixed order.

A shard is a list of episode blocks ``(scenario, lo, hi)`` of one job (one policy), at most
``shard_episodes`` episodes in all: a large scenario is cut into blocks, and the small cells of a
sweep that the engine batches together are packed into one shard (:func:`plan_shards`). Each
shard is one Ray task (one CPU, one torch thread) that rebuilds the policy from its spec (a
name, or a :class:`~agents.eval.policies.NamedPolicy`) and runs the batched engine on its blocks
(:func:`agents.eval.engine.evaluate_blocks`). Episode ``i`` of a scenario is reset with
``seed + i`` wherever it runs, so the blocks, merged in shard order
(:func:`agents.eval.results.merge_results`), give the local backend's result bit for bit.

Faults: a task whose worker dies is run again by Ray (``max_retries``); it recomputes the same
episodes from the same seeds, and its result is stored under its shard id once, so nothing is
counted twice. Ctrl-C on the driver cancels every task still pending on a cluster it joined; on
a local instance it started, the tasks end with the instance (see :class:`RayBackend`).

Only :mod:`agents.eval.backends` imports this module, when ``--backend ray`` is asked for.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import threading
from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any, Final

import ray

from agents.eval.engine import MAX_BLOCK, TrajectoryMode, evaluate_blocks, group_key
from agents.eval.jobs import BackendUnavailableError, EvalJob, WorkerFailedError
from agents.eval.policies import NamedPolicy, portable_name
from agents.eval.results import EvalResult, merge_results
from agents.policy.threads import one_thread
from agents.processes import owned_processes

MAX_RETRIES: Final = 3
"""How often Ray reruns a task whose worker process died."""

SHARDS_PER_WORKER: Final = 4
"""The automatic shard size aims at this many shards per CPU of the cluster (load balance)."""

FORCE_AFTER_S: Final = 1.0
"""A cancelled task still running this long after its interrupt is killed."""

WORKER_NICENESS: Final = "RAY_worker_niceness"
"""Ray's setting of its workers' niceness (default 15), set to 0 for a local instance we start."""

Block = tuple[int, int, int]
"""``(scenario index, lo, hi)``: episodes ``[lo, hi)`` of one of a job's scenarios."""


@dataclass(frozen=True)
class Shard:
    """One Ray task's work: episode blocks of one job.

    Attributes:
        id: Position in the plan (results are merged in this order).
        job: Index of the job.
        blocks: The blocks, in the job's scenario and episode order.
    """

    id: int
    job: int
    blocks: tuple[Block, ...]

    @property
    def episodes(self) -> int:
        """Episodes of the shard."""
        return sum(hi - lo for _, lo, hi in self.blocks)


def auto_shard_episodes(total: int, workers: int) -> int:
    """Episodes per shard: about :data:`SHARDS_PER_WORKER` shards per worker, at most a block.

    Raises:
        ValueError: If ``total`` or ``workers`` is below 1.
    """
    if total < 1:
        raise ValueError(f"total must be >= 1, got {total}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return max(1, min(MAX_BLOCK, math.ceil(total / (SHARDS_PER_WORKER * workers))))


def plan_shards(jobs: Sequence[EvalJob], shard_episodes: int) -> list[Shard]:
    """Cut ``jobs`` into shards of at most ``shard_episodes`` episodes, in a fixed order.

    Scenarios that the engine batches together (:func:`agents.eval.engine.group_key`: the
    cells of a sweep at one disturbance amplitude) are packed into the same shards, so a shard
    steps as many arms at once as the local run does; a group larger than a shard is cut into
    blocks. A shard never mixes jobs or groups.

    Raises:
        TypeError: If ``shard_episodes`` is not an int.
        ValueError: If ``shard_episodes`` is below 1.
    """
    if isinstance(shard_episodes, bool) or not isinstance(shard_episodes, int):
        raise TypeError(f"shard_episodes must be an int >= 1, got {shard_episodes!r}")
    if shard_episodes < 1:
        raise ValueError(f"shard_episodes must be an int >= 1, got {shard_episodes}")
    shards: list[Shard] = []
    for j, job in enumerate(jobs):
        groups: dict[Any, list[int]] = {}
        for s, scenario in enumerate(job.scenarios):
            key = group_key(scenario)
            groups.setdefault(("alone", s) if key is None else key, []).append(s)
        for members in groups.values():
            current: list[Block] = []
            size = 0
            for s in members:
                episodes = job.scenarios[s].episodes
                lo = 0
                while lo < episodes:
                    hi = min(lo + shard_episodes - size, episodes)
                    current.append((s, lo, hi))
                    size += hi - lo
                    lo = hi
                    if size == shard_episodes:
                        shards.append(Shard(len(shards), j, tuple(current)))
                        current, size = [], 0
            if current:
                shards.append(Shard(len(shards), j, tuple(current)))
    return shards


def portable_policy(policy: Any) -> str | NamedPolicy:
    """The policy spec as sent to workers: a name or a NamedPolicy.

    ``agent:PATH`` and a plug-in file's path are made absolute
    (:func:`agents.eval.policies.portable_name`): a worker imports a plug-in by its name.

    Raises:
        TypeError: For a policy object or a bare factory (build it in the worker instead: wrap
            the factory in a :class:`NamedPolicy`).
    """
    if isinstance(policy, str):
        return portable_name(policy)
    if isinstance(policy, NamedPolicy):
        return policy
    raise TypeError(
        "policy must be a name or a NamedPolicy to run on Ray (workers rebuild it from that), "
        f"got {type(policy).__name__}"
    )


def _one_thread() -> None:
    """A task holds one CPU: torch (a loaded agent) and BLAS use one thread."""
    one_thread()
    os.environ.setdefault("OMP_NUM_THREADS", "1")


@ray.remote(num_cpus=1, max_retries=MAX_RETRIES)
def run_shard(
    shard_id: int,
    policy: str | NamedPolicy,
    blocks: list[tuple[Any, int, int]],
    trajectories: TrajectoryMode,
    metric_options: dict[str, float],
    max_block: int | None,
) -> tuple[int, list[EvalResult]]:
    """Evaluate one shard's blocks ``(scenario, lo, hi)`` in a Ray worker."""
    _one_thread()
    results = evaluate_blocks(
        policy,
        blocks,
        metric_options=metric_options,
        trajectories=trajectories,
        max_block=max_block,
    )
    return shard_id, results


def gather(
    refs: dict[Any, int],
    on_done: Callable[[int, Any], None],
    *,
    cancel_force: bool = True,
    grace_s: float = 0.0,
) -> None:
    """Wait for Ray tasks; ``on_done(key, value)`` as each finishes (first finished first).

    Args:
        refs: ``{object_ref: key}``.
        on_done: Called once per task with its key and its value.
        cancel_force: How pending tasks are cancelled on Ctrl-C or an error. Either way Ray
            first raises ``KeyboardInterrupt`` inside them (a training task then saves a
            checkpoint); ``True`` then kills the workers of those still running
            :data:`FORCE_AFTER_S` later. (Killing at once races the replies of tasks that are
            just finishing, which makes Ray's core abort.)
        grace_s: After cancelling, wait up to this long for the cancelled tasks to end.

    Raises:
        Exception: The first task error, unwrapped from Ray's ``RayTaskError`` (the remaining
            tasks are cancelled first).
        WorkerFailedError: If a task's worker (or its node) died on every try.
        KeyboardInterrupt: On Ctrl-C (the remaining tasks are cancelled first).
    """
    with contextlib.closing(completed(refs, cancel_force=cancel_force, grace_s=grace_s)) as done:
        for key, value in done:
            on_done(key, value)


def completed(
    refs: dict[Any, Any],
    *,
    cancel_pending: bool = True,
    cancel_force: bool = True,
    grace_s: float = 0.0,
) -> Generator[tuple[Any, Any], None, None]:
    """``(key, value)`` of each Ray task of ``refs`` (``{object_ref: key}``) as it finishes.

    Closing the iterator early, an error or Ctrl-C cancels the tasks still pending (see
    :func:`gather` for the arguments and the errors), unless ``cancel_pending`` is ``False``:
    then they are left to end with the Ray instance.
    """
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    value = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    cause = exc.cause
                    if isinstance(cause, Exception):
                        raise cause from None
                    raise
                except ray.exceptions.RayError as exc:  # the worker or its node died
                    lines = str(exc).strip().splitlines()
                    raise WorkerFailedError(
                        f"a Ray worker died running task {refs[ref]} and its {MAX_RETRIES} "
                        f"retries ({type(exc).__name__}: {lines[0] if lines else 'no message'})"
                    ) from None
                yield refs[ref], value
    except BaseException:
        if cancel_pending:
            cancel(pending, force=cancel_force, grace_s=grace_s)
        raise


def cancel(refs: Sequence[Any], *, force: bool = True, grace_s: float = 0.0) -> None:
    """Cancel the Ray tasks ``refs``: ``KeyboardInterrupt`` in each, then kill the stragglers.

    Args:
        refs: The tasks' object refs.
        force: Kill the workers of the tasks still running after the wait (at least
            :data:`FORCE_AFTER_S`).
        grace_s: Wait up to this long for the interrupted tasks to end.
    """
    if not refs:
        return
    # only those not finished yet: cancelling one whose reply is arriving is Ray's race
    _, refs = ray.wait(list(refs), num_returns=len(refs), timeout=0)
    for ref in refs:
        ray.cancel(ref, force=False)
    wait_s = max(grace_s, FORCE_AFTER_S if force else 0.0)
    if not refs or wait_s <= 0:
        return
    _, running = ray.wait(list(refs), num_returns=len(refs), timeout=wait_s)
    if force:
        for ref in running:
            ray.cancel(ref, force=True)


class RayBackend:
    """Runs evaluation jobs as Ray tasks, one per shard (see the module docstring).

    Args:
        shard_episodes: Episodes per shard (default: :func:`auto_shard_episodes` from the
            total and the cluster's CPUs).
        cancel_pending: Cancel the shards still pending when a run stops early (an error,
            Ctrl-C, SIGTERM, an iterator closed). ``False`` leaves them to end with the Ray
            instance: right for an instance that this process started and shuts down next
            (:func:`ray_session`), since cancelling many short tasks races the replies of
            those just finishing, and on that race Ray's core aborts the driver ("Tried to
            complete task that was not pending").
    """

    name = "ray"

    def __init__(self, shard_episodes: int | None = None, *, cancel_pending: bool = True) -> None:
        if shard_episodes is not None and (
            isinstance(shard_episodes, bool) or not isinstance(shard_episodes, int)
        ):
            raise TypeError(f"shard_episodes must be an int >= 1, got {shard_episodes!r}")
        if shard_episodes is not None and shard_episodes < 1:
            raise ValueError(f"shard_episodes must be an int >= 1, got {shard_episodes}")
        self.shard_episodes = shard_episodes
        self.cancel_pending = cancel_pending

    def plan(self, jobs: Sequence[EvalJob]) -> list[Shard]:
        """The shards ``jobs`` are cut into."""
        total = sum(job.episodes() for job in jobs)
        size = self.shard_episodes
        if size is None:
            workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
            size = auto_shard_episodes(max(total, 1), workers)
        return plan_shards(jobs, size)

    def run(
        self, jobs: Sequence[EvalJob], on_progress: Callable[[int], None] | None = None
    ) -> list[list[EvalResult]]:
        """Run ``jobs`` as shards on Ray; the results equal the local backend's."""
        with contextlib.closing(self.iter_run(jobs, on_progress)) as stream:
            return list(stream)

    def iter_run(
        self, jobs: Sequence[EvalJob], on_progress: Callable[[int], None] | None = None
    ) -> Generator[list[EvalResult], None, None]:
        """Each job's results, in job order, once its shards and every earlier job's are done.

        Closing the iterator early cancels the shards still pending.
        """
        specs = [portable_policy(job.policy) for job in jobs]
        shards = self.plan(jobs)
        refs = {}
        for shard in shards:
            job = jobs[shard.job]
            blocks = [(job.scenarios[s], lo, hi) for s, lo, hi in shard.blocks]
            ref = run_shard.remote(
                shard.id,
                specs[shard.job],
                blocks,
                job.trajectories,
                dict(job.metric_options),
                job.max_block,
            )
            refs[ref] = shard.id
        done: dict[int, list[EvalResult]] = {}
        seen: set[int] = set()
        missing = [0] * len(jobs)
        for shard in shards:
            missing[shard.job] += 1
        following = 0  # the next job to hand out
        with contextlib.closing(completed(refs, cancel_pending=self.cancel_pending)) as finished:
            for shard_id, (returned_id, results) in finished:
                if returned_id != shard_id or len(results) != len(shards[shard_id].blocks):
                    raise RuntimeError(
                        f"shard {shard_id} returned the result of shard {returned_id}"
                    )
                if shard_id in seen:  # a shard is counted once, however often it ran
                    continue
                seen.add(shard_id)
                done[shard_id] = results
                missing[shards[shard_id].job] -= 1
                if on_progress is not None:
                    on_progress(shards[shard_id].episodes)
                while following < len(jobs) and missing[following] == 0:
                    yield self._merge(following, jobs[following], shards, done)
                    for shard in shards:  # what a job merged is not kept
                        if shard.job == following:
                            done.pop(shard.id, None)
                    following += 1
        while following < len(jobs):  # jobs without shards (no episodes)
            yield self._merge(following, jobs[following], shards, done)
            following += 1

    @staticmethod
    def _merge(
        j: int, job: EvalJob, shards: Sequence[Shard], done: dict[int, list[EvalResult]]
    ) -> list[EvalResult]:
        parts: list[list[EvalResult]] = [[] for _ in job.scenarios]
        for shard in shards:  # shard order is scenario and episode order within a job
            if shard.job != j:
                continue
            for (s, _, _), result in zip(shard.blocks, done[shard.id], strict=True):
                parts[s].append(result)
        merged = [merge_results(p, sc) for p, sc in zip(parts, job.scenarios, strict=True)]
        if isinstance(job.policy, str):  # the name as given (paths not made absolute)
            merged = [replace(r, policy=job.policy) for r in merged]
        return merged


@contextlib.contextmanager
def ray_session(address: str | None = None) -> Iterator[bool]:
    """Connect to Ray for the duration of the block (a Ray already initialized is reused).

    ``address=None`` lets ``ray.init`` read ``RAY_ADDRESS`` and otherwise start a local
    instance with this machine's CPUs, whose workers run at normal priority (see
    :data:`WORKER_NICENESS`); ``"auto"``, ``HOST:PORT`` and ``ray://...`` join a running
    cluster. A Ray instance started here is shut down at the end, also after Ctrl-C or SIGTERM
    (the SIGTERM handler in place before ``ray.init`` is kept), and each of its processes ends
    with this process even if that is killed outright (:func:`agents.processes.owned_processes`).

    Yields:
        Whether the block started the Ray instance (a local one, shut down at its end).

    Raises:
        BackendUnavailableError: If the cluster cannot be reached.
    """
    if ray.is_initialized():
        yield False
        return
    kwargs: dict[str, Any] = {"logging_level": logging.WARNING}
    owner = contextlib.ExitStack()
    started = address is None and not os.environ.get("RAY_ADDRESS")
    if address is not None:
        kwargs["address"] = address
    elif started:
        # A new local instance: its workers do this command's work, so they run at its
        # priority (Ray's default niceness of 15 lets any other process of the machine starve
        # them); RAY_worker_niceness set by the user wins.
        os.environ.setdefault(WORKER_NICENESS, "0")
        # and its processes, every one, end with this command however it ends
        owner.enter_context(owned_processes())
    with owner:
        yield from _connected(kwargs, address, started)


def _connected(kwargs: dict[str, Any], address: str | None, started: bool) -> Iterator[bool]:
    sigterm = signal.getsignal(signal.SIGTERM)
    try:
        ray.init(**kwargs)
    except (ConnectionError, ValueError, RuntimeError) as exc:
        where = address or os.environ.get("RAY_ADDRESS") or "a new local instance"
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BackendUnavailableError(f"cannot start or join Ray ({where}): {message}") from None
    finally:
        # ray.init sets a SIGTERM handler that exits at once; the one in place before (the
        # command line's, which stops the run like Ctrl-C and removes its output) stays
        if sigterm is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, sigterm)
    try:
        yield started
    finally:
        ray.shutdown()


__all__ = [
    "FORCE_AFTER_S",
    "MAX_RETRIES",
    "RayBackend",
    "Shard",
    "auto_shard_episodes",
    "cancel",
    "completed",
    "gather",
    "plan_shards",
    "portable_policy",
    "ray_session",
    "run_shard",
]
