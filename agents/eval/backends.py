"""Where evaluations run: in this process (``local``, the default) or on Ray (``ray``).

A backend takes a list of :class:`~agents.eval.jobs.EvalJob` (one policy on some scenarios, as
one :func:`agents.eval.engine.evaluate_many` call) and returns each job's results. The local backend
runs the jobs in this process, or on a pool of worker processes of this machine (``workers``;
each job whole in one worker, with one thread); the Ray backend
(:mod:`agents.eval.distributed`, imported only when asked for) cuts them into shards of episodes
and runs the shards as Ray tasks. Both give the same numbers for the same seeds::

    from agents.eval.backends import open_backend
    from agents.eval.jobs import EvalJob

    with open_backend("ray", shard_episodes=200) as backend:
        [results] = backend.run([EvalJob("smc-bl", (scenario,))])

This module never imports Ray.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import pickle
import sys
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Final

import numba

import baselines
from agents.eval.engine import MAX_BLOCK, evaluate_many
from agents.eval.jobs import Backend, BackendUnavailableError, EvalJob, WorkerFailedError
from agents.eval.results import EvalResult
from agents.processes import start_worker, stop_processes
from two_link_env.cpu_load import idle_cpus

BACKENDS: Final = ("local", "ray")
"""Names accepted by :func:`open_backend` (``--backend``)."""
MAX_AUTO_WORKERS: Final = 8
"""Most worker processes ``workers="auto"`` starts (one per idle CPU up to this)."""
POOL_MIN_STEPS: Final = 20_000
"""Least work, in block steps (a scenario's steps per block of up to
:data:`~agents.eval.engine.MAX_BLOCK` arms), for which ``workers="auto"`` starts a pool; below it
the pool's start-up (about a second per worker) would cost more than it saves."""

RAY_INSTALL_HINT: Final = 'pip install "two-link-arm[ray]"'


def job_steps(job: EvalJob) -> int:
    """The work of ``job`` in block steps: each scenario's steps per block of arms it needs."""
    size = job.max_block or MAX_BLOCK
    return sum(sc.steps() * math.ceil(sc.episodes / size) for sc in job.scenarios)


def job_cost(job: EvalJob) -> float:
    """The time ``job`` is expected to take, in PID block steps.

    :func:`job_steps` times its policy's registered step cost (:func:`baselines.step_cost`: the
    batched MPCs cost about six times a PID; a policy that is no registered controller, one).
    """
    name = job.policy if isinstance(job.policy, str) else getattr(job.policy, "name", "")
    return job_steps(job) * baselines.step_cost(name)


def workers_can_start() -> bool:
    """Whether worker processes can start here.

    They import the main script again by its file, so a program read from standard input
    (``python - < file``) cannot have them.
    """
    main_file = getattr(sys.modules.get("__main__"), "__file__", None)
    return main_file is None or os.path.exists(main_file)


def auto_workers(jobs: Sequence[EvalJob]) -> int:
    """Worker processes for ``workers="auto"``.

    One per idle CPU (:func:`idle_cpus`; at most :data:`MAX_AUTO_WORKERS` and one per job): on
    a machine whose other work holds its cores, more processes than free cores only add their
    start-up. 1 (this process) for less than :data:`POOL_MIN_STEPS` of work.
    """
    if len(jobs) < 2 or sum(job_steps(j) for j in jobs) < POOL_MIN_STEPS:
        return 1
    if not workers_can_start():
        return 1
    return max(1, min(idle_cpus(), MAX_AUTO_WORKERS, len(jobs)))


def _run_job(job: EvalJob, on_progress: Callable[[int], None] | None = None) -> list[EvalResult]:
    return evaluate_many(
        job.policy,
        job.scenarios,
        metric_options=job.metric_options,
        trajectories=job.trajectories,
        max_block=job.max_block,
        on_progress=on_progress,
    )


def _indexed_job(item: tuple[int, EvalJob]) -> tuple[int, list[EvalResult]]:
    """One job in a pool worker (started by :func:`agents.processes.start_worker`), one thread."""
    numba.set_num_threads(1)
    index, job = item
    results = _run_job(job)
    for result in results:  # the bootstrap intervals, computed in the worker (and cached)
        result.summary()
    return index, results


class LocalBackend:
    """Every job on this machine: in this process, or on a pool of worker processes.

    Args:
        workers: Worker processes (``1``: every job in this process, one after another), or
            ``"auto"`` (:func:`auto_workers`: one per idle CPU when the work is large enough to pay
            for the pool's start-up). Each job runs whole in one worker, so the numbers do not
            depend on the number of workers.

    Raises:
        ValueError: If ``workers`` is neither ``"auto"`` nor an integer >= 1.
    """

    name = "local"

    def __init__(self, workers: int | str = 1) -> None:
        """See the class docstring."""
        if workers != "auto" and (
            not isinstance(workers, int) or isinstance(workers, bool) or workers < 1
        ):
            raise ValueError(f"workers must be 'auto' or an integer >= 1, got {workers!r}")
        self.workers = workers
        self.last_workers = 1
        """Worker processes the last :meth:`run` used (1: this process)."""

    def workers_for(self, jobs: Sequence[EvalJob]) -> int:
        """How many worker processes :meth:`run` uses for ``jobs`` (1: this process)."""
        if self.workers == "auto":
            return auto_workers(jobs)
        return max(1, min(int(self.workers), len(jobs)))

    def run(
        self,
        jobs: Sequence[EvalJob],
        on_progress: Callable[[int], None] | None = None,
        *,
        workers: int | None = None,
    ) -> list[list[EvalResult]]:
        """Run ``jobs`` with :func:`evaluate_many`, in job order.

        ``workers``, if given, is the count :meth:`workers_for` returned for these jobs (so that
        ``"auto"`` does not sample the CPUs a second time).

        Raises:
            TypeError: With more than one worker, if a job's policy cannot be sent to a worker
                (give it by name or as a :class:`~agents.eval.policies.NamedPolicy` of a
                module-level factory).
            RuntimeError: With more than one worker in a program read from standard input
                (:func:`workers_can_start`).
            WorkerFailedError: If a worker process died.
        """
        with contextlib.closing(self.iter_run(jobs, on_progress, workers=workers)) as stream:
            return list(stream)

    def iter_run(
        self,
        jobs: Sequence[EvalJob],
        on_progress: Callable[[int], None] | None = None,
        *,
        workers: int | None = None,
    ) -> Generator[list[EvalResult], None, None]:
        """Each job's results, in job order, as soon as it and every job before it are done.

        What :meth:`run` returns, one job at a time, so that a caller can write each job's
        results and drop them before the next arrive. Close the iterator (or run it to its
        end): closing it early stops the workers.
        """
        if workers is None:
            workers = self.workers_for(jobs)
        self.last_workers = workers
        if workers == 1:
            for job in jobs:
                yield _run_job(job, on_progress)
            return
        yield from self._run_pool(jobs, workers, on_progress)

    @staticmethod
    def _run_pool(
        jobs: Sequence[EvalJob], workers: int, on_progress: Callable[[int], None] | None
    ) -> Generator[list[EvalResult], None, None]:
        if not workers_can_start():
            raise RuntimeError(
                "worker processes cannot start from a program read from standard input (they "
                "import the main script by its file); run a file, or use workers=1"
            )

        for job in jobs:
            try:
                pickle.dumps(job.policy)
            except Exception as exc:
                raise TypeError(
                    f"workers > 1 sends each policy to a worker process, and policy "
                    f"{job.policy!r} cannot be sent ({type(exc).__name__}: {exc}); give it by "
                    "name or as a NamedPolicy of a module-level factory, or use workers=1"
                ) from None
        # the longest jobs first, so that no worker is left with a long one at the end
        order = sorted(range(len(jobs)), key=lambda i: -job_cost(jobs[i]))
        done: dict[int, list[EvalResult]] = {}
        following = 0  # the next job to hand out, in job order
        context = multiprocessing.get_context("spawn")
        before = set(multiprocessing.active_children())
        pool = ProcessPoolExecutor(
            workers, mp_context=context, initializer=start_worker, initargs=(os.getpid(),)
        )
        try:
            futures = [pool.submit(_indexed_job, (i, jobs[i])) for i in order]
            for future in as_completed(futures):
                index, result = future.result()
                done[index] = result
                if on_progress is not None:
                    on_progress(jobs[index].episodes())
                while following in done:
                    yield done.pop(following)
                    following += 1
        except BaseException as exc:
            # Ctrl-C, SIGTERM, a failed job or a caller that stopped reading: the other jobs'
            # results are not wanted, so the workers stop now instead of finishing (they ignore
            # Ctrl-C themselves), and this process waits until they are gone
            pool.shutdown(wait=False, cancel_futures=True)
            stop_processes(set(multiprocessing.active_children()) - before)
            if isinstance(exc, BrokenProcessPool):
                raise WorkerFailedError(
                    f"a worker process ended while evaluating ({exc}); nothing was written "
                    "(out of memory? run with --workers 1 to see the error in this process)"
                ) from None
            raise
        pool.shutdown()


def check_backend_name(name: str) -> None:
    """Raise ``ValueError`` naming ``backend`` unless ``name`` is one of :data:`BACKENDS`."""
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {name!r}")


def import_ray() -> Any:
    """The ``ray`` module, or :class:`BackendUnavailableError` saying how to install it."""
    try:
        import ray
    except ModuleNotFoundError as exc:
        if exc.name is None or exc.name.split(".")[0] != "ray":
            raise
        raise BackendUnavailableError(
            f"--backend ray needs Ray, which is not installed: {RAY_INSTALL_HINT}"
        ) from None
    return ray


@contextlib.contextmanager
def open_backend(
    name: str = "local",
    *,
    address: str | None = None,
    shard_episodes: int | None = None,
    workers: int | str | None = None,
) -> Iterator[Backend]:
    """The backend called ``name``, ready to run jobs; a Ray instance it started is stopped after.

    Args:
        name: ``"local"`` or ``"ray"``.
        address: With ``"ray"``: ``None`` joins the cluster in ``RAY_ADDRESS`` if that is set and
            otherwise starts a local Ray instance sized to this machine; ``"auto"`` joins a
            running cluster; ``HOST:PORT`` or ``ray://...`` joins that one.
        shard_episodes: With ``"ray"``: episodes per shard (default: chosen from the work and
            the cluster's CPUs).
        workers: With ``"local"``: worker processes of this machine, or ``"auto"`` (see
            :class:`LocalBackend`; default 1, this process).

    Raises:
        ValueError: For an unknown ``name``, ``address``/``shard_episodes`` with ``"local"``,
            ``workers`` with ``"ray"``, or a bad ``workers`` value.
        BackendUnavailableError: For ``"ray"`` without Ray installed.
    """
    check_backend_name(name)
    if name == "local":
        if address is not None:
            raise ValueError("address is only used with backend 'ray'")
        if shard_episodes is not None:
            raise ValueError("shard_episodes is only used with backend 'ray'")
        yield LocalBackend(1 if workers is None else workers)
        return
    if workers is not None:
        raise ValueError("workers is only used with backend 'local' (Ray schedules its own)")
    import_ray()
    from agents.eval import distributed  # imports Ray

    with distributed.ray_session(address) as started:
        # shards of an instance started here end with it (cancelling them races their replies)
        yield distributed.RayBackend(shard_episodes=shard_episodes, cancel_pending=not started)


__all__ = [
    "BACKENDS",
    "LocalBackend",
    "auto_workers",
    "check_backend_name",
    "idle_cpus",
    "import_ray",
    "job_steps",
    "open_backend",
    "workers_can_start",
]
