"""Where evaluations run: in this process (``local``, the default) or on Ray (``ray``).

A backend takes a list of :class:`EvalJob` (one policy on some scenarios, as one
:func:`agents.eval.engine.evaluate_many` call) and returns each job's results. The local backend
runs the jobs one after another in this process; the Ray backend
(:mod:`agents.eval.distributed`, imported only when asked for) cuts them into shards of episodes
and runs the shards as Ray tasks. Both give the same numbers for the same seeds::

    from agents.eval.backends import EvalJob, open_backend

    with open_backend("ray", shard_episodes=200) as backend:
        [results] = backend.run([EvalJob("smc-bl", (scenario,))])

This module never imports Ray.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Final, Protocol

from agents.eval.engine import EvalResult, PolicySpec, TrajectoryMode, evaluate_many
from two_link_env.scenarios import Scenario

BACKENDS: Final = ("local", "ray")
"""Names accepted by :func:`open_backend` (``--backend``)."""

RAY_INSTALL_HINT: Final = 'pip install "two-link-arm[ray]"'


class BackendUnavailableError(RuntimeError):
    """A backend whose optional dependency is not installed (the message says how to add it)."""


@dataclass(frozen=True)
class EvalJob:
    """One policy evaluated on some scenarios (one :func:`evaluate_many` call).

    Attributes:
        policy: A policy name or a :class:`~agents.eval.policies.NamedPolicy` (the Ray backend
            sends the spec to its workers and builds the policy there; the local backend also
            takes policy objects).
        scenarios: The scenarios, as run (overrides applied).
        trajectories: Which trajectories the results keep (see :func:`evaluate_many`).
        metric_options: Keywords of the metrics.
        max_block: Largest number of arms stepped together.
    """

    policy: PolicySpec
    scenarios: tuple[Scenario, ...]
    trajectories: TrajectoryMode = "none"
    metric_options: dict[str, float] = field(default_factory=dict)
    max_block: int | None = None

    def episodes(self) -> int:
        """Episodes of the job (for progress bars)."""
        return int(sum(s.episodes for s in self.scenarios))


class Backend(Protocol):
    """Runs evaluation jobs; ``run`` returns one list of results per job, in job order."""

    name: str

    def run(
        self, jobs: Sequence[EvalJob], on_progress: Callable[[int], None] | None = None
    ) -> list[list[EvalResult]]:
        """Run ``jobs``; ``on_progress`` gets the number of episodes each finished piece held."""
        ...


class LocalBackend:
    """Every job in this process, one after another (the engine's own batching)."""

    name = "local"

    def run(
        self, jobs: Sequence[EvalJob], on_progress: Callable[[int], None] | None = None
    ) -> list[list[EvalResult]]:
        """Run ``jobs`` with :func:`evaluate_many`."""
        out = []
        for job in jobs:
            out.append(
                evaluate_many(
                    job.policy,
                    job.scenarios,
                    metric_options=job.metric_options,
                    trajectories=job.trajectories,
                    max_block=job.max_block,
                    on_progress=on_progress,
                )
            )
        return out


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
    name: str = "local", *, address: str | None = None, shard_episodes: int | None = None
) -> Iterator[Backend]:
    """The backend called ``name``, ready to run jobs; a Ray instance it started is stopped after.

    Args:
        name: ``"local"`` or ``"ray"``.
        address: With ``"ray"``: ``None`` joins the cluster in ``RAY_ADDRESS`` if that is set and
            otherwise starts a local Ray instance sized to this machine; ``"auto"`` joins a
            running cluster; ``HOST:PORT`` or ``ray://...`` joins that one.
        shard_episodes: With ``"ray"``: episodes per shard (default: chosen from the work and
            the cluster's CPUs).

    Raises:
        ValueError: For an unknown ``name``, or ``address``/``shard_episodes`` with ``"local"``.
        BackendUnavailableError: For ``"ray"`` without Ray installed.
    """
    check_backend_name(name)
    if name == "local":
        if address is not None:
            raise ValueError("address is only used with backend 'ray'")
        if shard_episodes is not None:
            raise ValueError("shard_episodes is only used with backend 'ray'")
        yield LocalBackend()
        return
    import_ray()
    from agents.eval import distributed

    with distributed.ray_session(address):
        yield distributed.RayBackend(shard_episodes=shard_episodes)


__all__ = [
    "BACKENDS",
    "Backend",
    "BackendUnavailableError",
    "EvalJob",
    "LocalBackend",
    "check_backend_name",
    "import_ray",
    "open_backend",
]
