"""What an evaluation returns: per-episode metrics, the kept trajectories, and their merging.

An :class:`EvalResult` holds the episodes of one policy on one scenario (the engine's
:func:`~agents.eval.engine.evaluate` returns one), a :class:`Trajectory` one episode sampled
once per control period, and :func:`merge_results` joins the results of consecutive episode
blocks of a scenario (the Ray shards) into the one the whole scenario gives.

**Trajectory convention.** Row ``k`` holds the true state and the reference at ``t_k = k dt``
and the torque applied (and the disturbance acting) over ``[t_k, t_k + dt)``; an episode of
``n`` steps has ``n`` rows, the last at ``t = (n - 1) dt``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from agents.eval.summary import summarize
from two_link_env.metrics import METRIC_NAMES
from two_link_env.params import ArmParams
from two_link_env.scenarios import Scenario

TRAJECTORY_COLUMNS: Final = (
    "episode", "t", "q1", "q2", "dq1", "dq2", "qd1", "qd2", "tau1", "tau2", "tau_dist1",
    "tau_dist2",
)  # fmt: skip
"""Columns of a trajectory file, in order (-, s, rad, rad/s, rad, N·m, N·m)."""

EPISODE_COLUMNS: Final = ("episode", "seed", "joint", "diverged", "steps", "return", "fallbacks")
"""Per-episode columns that precede the metrics in a metrics table."""

BOOLEAN_METRICS: Final = ("settled_rel", "settled_abs", "success")
"""Metrics that hold or not per episode and joint (a table shows them as a count)."""


@dataclass(frozen=True)
class Trajectory:
    """One episode, sampled once per control period (see the module docstring).

    Attributes:
        t: Times (s), shape ``(n,)``.
        q: Joint angles (rad), ``(n, 2)``.
        dq: Joint velocities (rad/s), ``(n, 2)``.
        qd: Reference angles (rad), ``(n, 2)``.
        tau: Applied torques (N·m), ``(n, 2)``.
        tau_dist: Disturbance torques (N·m), ``(n, 2)``.
        seed: The reset seed.
        params: The episode's true plant (for analysis; no controller reads it).
        episode_return: Sum of the env's rewards.
        diverged: Whether the env reported divergence (the episode then ended early).
        policy_state: With ``record_state=True``: the policy's memory after each step's
            ``predict`` (``(n, memory_size)``, e.g. an adaptive controller's estimates; see the
            policy's docs), else ``None``.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    qd: NDArray[np.float64]
    tau: NDArray[np.float64]
    tau_dist: NDArray[np.float64]
    seed: int
    params: ArmParams
    episode_return: float
    diverged: bool
    policy_state: NDArray[np.float64] | None = None

    @property
    def error(self) -> NDArray[np.float64]:
        """Tracking error ``q - qd`` (rad), ``(n, 2)``."""
        return self.q - self.qd

    def table(self, episode: int) -> NDArray[np.float64]:
        """The trajectory as an ``(n, 12)`` array in :data:`TRAJECTORY_COLUMNS` order."""
        index = np.full(self.t.size, float(episode))
        return np.column_stack([index, self.t, self.q, self.dq, self.qd, self.tau, self.tau_dist])


@dataclass(frozen=True)
class EvalResult:
    """Episodes of one policy on one scenario: per-episode metrics and the kept trajectories.

    Attributes:
        policy: The policy's name (or its type name for an object).
        scenario: The scenario as run (after any ``episodes``/``seed``/``dt`` override).
        seeds: Reset seed of each episode, ``(n_episodes,)``.
        steps: Control steps each episode ran (fewer than the scenario's if it diverged).
        returns: Undiscounted env return of each episode.
        diverged: Whether each episode ended by divergence.
        metrics: ``{name: (n_episodes, 2)}`` for every name of
            :data:`~two_link_env.metrics.METRIC_NAMES` (joint 1 in column 0). A diverged
            episode never counts as a success.
        fallbacks: Control steps of each episode on which the policy fell back (an MPC whose
            solver had no usable plan, see :func:`agents.eval.engine.policy_fallbacks`); 0 for
            every policy without a fallback.
        max_torque: The torque limit the policy acted under (N·m).
        metric_options: The options the metrics were computed with (bands, tail, ...).
        trajectories: The kept episodes, by episode index (see ``trajectories=`` of
            :func:`evaluate`).
    """

    policy: str
    scenario: Scenario
    seeds: NDArray[np.int64]
    steps: NDArray[np.int64]
    returns: NDArray[np.float64]
    diverged: NDArray[np.bool_]
    metrics: dict[str, NDArray[Any]]
    fallbacks: NDArray[np.int64]
    max_torque: tuple[float, float]
    metric_options: dict[str, float] = field(default_factory=dict)
    trajectories: dict[int, Trajectory] = field(default_factory=dict)

    @property
    def episodes(self) -> int:
        """Number of episodes."""
        return int(self.seeds.size)

    def metric(self, name: str, joint: int | None = None) -> NDArray[Any]:
        """Per-episode values of ``name``: ``(n_episodes, 2)``, or one joint's (1 or 2)."""
        if name not in self.metrics:
            raise KeyError(f"unknown metric {name!r}; known: {list(self.metrics)}")
        values = self.metrics[name]
        if joint is None:
            return values
        if joint not in (1, 2):
            raise ValueError(f"joint must be 1 or 2, got {joint!r}")
        return values[:, joint - 1]

    def success(self) -> NDArray[np.bool_]:
        """Per episode: both joints reached the target and stayed there (and no divergence)."""
        return np.all(self.metrics["success"], axis=1)

    def success_rate(self) -> float:
        """Fraction of successful episodes (both joints)."""
        return float(np.mean(self.success()))

    def mean(self, metric: str, joint: int) -> float:
        """Mean of ``metric`` over the episodes for ``joint`` (1 or 2)."""
        return float(np.mean(self.metric(metric, joint).astype(np.float64)))

    def trajectory(self, episode: int = 0) -> Trajectory:
        """The kept trajectory of ``episode`` (raises ``KeyError`` naming the kept ones)."""
        if episode not in self.trajectories:
            raise KeyError(
                f"episode {episode} of {self.policy!r} on {self.scenario.name!r} was not kept; "
                f"kept: {sorted(self.trajectories)} (evaluate with trajectories='all')"
            )
        return self.trajectories[episode]

    def header(self) -> list[str]:
        """Column names of :meth:`rows`."""
        return [*EPISODE_COLUMNS, *METRIC_NAMES]

    def rows(self) -> list[list[Any]]:
        """One row per episode and joint (joints numbered 1 and 2), in :meth:`header` order."""
        columns = [self.metrics[name] for name in METRIC_NAMES]
        out = []
        for i in range(self.episodes):
            head = [i, int(self.seeds[i])]
            tail = [
                bool(self.diverged[i]),
                int(self.steps[i]),
                float(self.returns[i]),
                int(self.fallbacks[i]),
            ]
            for j in range(2):
                out.append([*head, j + 1, *tail, *(c[i, j].item() for c in columns)])
        return out

    def summary(self) -> dict[str, Any]:
        """The aggregate view with intervals (:func:`agents.eval.summary.summarize`; cached)."""
        cached = self.__dict__.get("_summary")
        if cached is None or cached["policy"] != self.policy:
            cached = summarize(self)
            self.__dict__["_summary"] = cached
        return cached

    def with_trajectories(self, trajectories: dict[int, Trajectory]) -> EvalResult:
        """The same result keeping only ``trajectories`` (and its cached :meth:`summary`)."""
        new = replace(self, trajectories=trajectories)
        if "_summary" in self.__dict__:
            new.__dict__["_summary"] = self.__dict__["_summary"]
        return new

    def relabel(self, name: str) -> EvalResult:
        """The same result under another policy name (reports, tables)."""
        return replace(self, policy=name)


def merge_results(parts: Sequence[EvalResult], scenario: Scenario) -> EvalResult:
    """One result from the results of consecutive episode blocks of ``scenario``.

    Args:
        parts: Results of :func:`agents.eval.engine.evaluate_blocks` whose blocks cover
            ``[0, scenario.episodes)`` in order, all of one policy with the same metric options.
        scenario: The whole scenario (the merged result's ``scenario``).

    Returns:
        The result :func:`evaluate` gives on ``scenario``: the per-episode arrays concatenated
        in episode order, the kept trajectories of every block.

    Raises:
        ValueError: If ``parts`` is empty, their seeds do not follow each other from the
            scenario's first seed to its last, or they differ in policy, torque limit or
            metric options.
    """
    if not parts:
        raise ValueError("parts must hold at least one result")
    seeds = np.concatenate([p.seeds for p in parts])
    if not np.array_equal(seeds, np.asarray(scenario.seeds(), dtype=np.int64)):
        raise ValueError(
            f"parts must cover the episodes of {scenario.name!r} in order (seeds "
            f"{scenario.seed}..{scenario.seed + scenario.episodes - 1}), got "
            f"{seeds.size} episodes"
        )
    first = parts[0]
    for p in parts[1:]:
        if (p.policy, p.max_torque, p.metric_options) != (
            first.policy,
            first.max_torque,
            first.metric_options,
        ):
            raise ValueError(
                "parts must come from one policy with one torque limit and the same metric "
                f"options; got {first.policy!r} and {p.policy!r}"
            )
    trajectories: dict[int, Trajectory] = {}
    for p in parts:
        trajectories.update(p.trajectories)
    return EvalResult(
        first.policy,
        scenario,
        seeds,
        np.concatenate([p.steps for p in parts]),
        np.concatenate([p.returns for p in parts]),
        np.concatenate([p.diverged for p in parts]),
        {name: np.concatenate([p.metrics[name] for p in parts]) for name in first.metrics},
        np.concatenate([p.fallbacks for p in parts]),
        first.max_torque,
        dict(first.metric_options),
        dict(sorted(trajectories.items())),
    )


Results = dict[tuple[str, str], EvalResult]
"""Results keyed ``(policy, scenario)`` (a comparison)."""

__all__ = [
    "BOOLEAN_METRICS",
    "EPISODE_COLUMNS",
    "TRAJECTORY_COLUMNS",
    "EvalResult",
    "Results",
    "Trajectory",
    "merge_results",
]
