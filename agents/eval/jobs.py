"""An evaluation job, and the protocol of the backends that run jobs (local or on Ray).

Both backends take a list of :class:`EvalJob` and return each job's results; the Ray backend
(:mod:`agents.eval.distributed`) and the local one (:mod:`agents.eval.backends`) import these
from here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from agents.eval.engine import PolicySpec, TrajectoryMode
from agents.eval.results import EvalResult
from two_link_env.scenarios import Scenario


class BackendUnavailableError(RuntimeError):
    """A backend whose optional dependency is not installed (the message says how to add it)."""


@dataclass(frozen=True)
class EvalJob:
    """One policy evaluated on some scenarios (one :func:`~agents.eval.engine.evaluate_many` call).

    Attributes:
        policy: A policy name or a :class:`~agents.eval.policies.NamedPolicy` (the Ray backend
            sends the spec to its workers and builds the policy there; the local backend also
            takes policy objects).
        scenarios: The scenarios, as run (overrides applied).
        trajectories: Which trajectories the results keep (see
            :func:`~agents.eval.engine.evaluate_many`).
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


__all__ = ["Backend", "BackendUnavailableError", "EvalJob"]
