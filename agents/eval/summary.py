"""Per-episode scores and the aggregates every table shows, with their intervals.

An episode is scored as a whole (both joints):

* **success**: both joints end within the success tolerance and stay there over the tail of the
  episode, and the episode did not diverge; the rate gets a 95 % Wilson interval;
* **IAE**: the integral of ``|e|`` summed over both joints (rad·s);
* **settling time**: the later of the two joints' times to stay within the absolute band
  (0.01 rad by default; ``inf`` if a joint never settles), s;
* **torque variation**: the total variation of the torque per second, summed over both joints
  (N·m/s), the chattering measure.

Each score gets its mean and median with 95 % bootstrap intervals (:mod:`agents.eval.stats`).
The per-joint view (mean, spread, min and max of every metric per joint) is in
:func:`per_joint` and is labelled per joint wherever it is shown.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Final, Protocol

import numpy as np
from numpy.typing import NDArray

from agents.eval.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CONFIDENCE, bootstrap, wilson
from two_link_env.metrics import METRIC_NAMES


class Scored(Protocol):
    """What the aggregates read of a result (:class:`agents.eval.results.EvalResult` has it)."""

    @property
    def policy(self) -> str:
        """The policy's name."""

    @property
    def scenario(self) -> Any:
        """The scenario as run (its ``name`` is shown)."""

    @property
    def episodes(self) -> int:
        """Number of episodes."""

    @property
    def seeds(self) -> NDArray[np.int64]:
        """Reset seed of each episode."""

    @property
    def diverged(self) -> NDArray[np.bool_]:
        """Whether each episode ended by divergence."""

    @property
    def metrics(self) -> dict[str, NDArray[Any]]:
        """``{name: (n_episodes, 2)}``."""

    @property
    def fallbacks(self) -> NDArray[np.int64]:
        """Control steps of each episode on which the policy fell back."""

    @property
    def max_torque(self) -> tuple[float, float]:
        """The torque limit the policy acted under."""

    @property
    def metric_options(self) -> dict[str, float]:
        """The options the metrics were computed with."""

    def success(self) -> NDArray[np.bool_]:
        """Per episode: both joints reached the target and stayed there."""


EPISODE_SCORES: Final[dict[str, Callable[[Any], NDArray[np.float64]]]] = {
    "iae": lambda r: np.sum(r.metrics["iae"], axis=1),
    "settling_time": lambda r: np.max(r.metrics["settling_time_abs"], axis=1),
    "torque_variation": lambda r: np.sum(r.metrics["torque_variation"], axis=1),
}
"""Episode scores (both joints) that the tables aggregate."""

SCORE_UNITS: Final = {"iae": "rad·s", "settling_time": "s", "torque_variation": "N·m/s"}

SCORE_TITLES: Final = {
    "iae": "IAE, both joints (rad·s)",
    "settling_time": "settling time to 0.01 rad, later joint (s)",
    "torque_variation": "torque variation, both joints (N·m/s)",
}


def episode_score(result: Scored, name: str) -> NDArray[np.float64]:
    """Per-episode values of the score ``name`` (one of :data:`EPISODE_SCORES`)."""
    if name not in EPISODE_SCORES:
        raise ValueError(f"unknown score {name!r}; known: {list(EPISODE_SCORES)}")
    return EPISODE_SCORES[name](result)


def summarize(result: Scored) -> dict[str, Any]:
    """The aggregate view of one policy on one scenario (plain data, JSON-ready).

    Returns:
        ``policy``, ``scenario``, ``episodes``, ``diverged``, ``fallbacks`` (control steps on
        which the policy fell back, summed over the episodes), ``max_torque`` (the limit the policy
        acted under), ``peak_torque`` (largest ``|τ|`` over episodes and joints), ``success``
        (rate with its Wilson interval and the count), and for each episode score its
        ``mean`` and ``median`` with bootstrap intervals, plus the ``per_joint`` view and how the
        intervals were made (``intervals``).
    """
    n = result.episodes
    k = int(np.sum(result.success()))
    scores = {}
    for name in EPISODE_SCORES:
        values = episode_score(result, name)
        scores[name] = {
            "unit": SCORE_UNITS[name],
            "mean": bootstrap(values, "mean").to_dict(),
            "median": bootstrap(values, "median").to_dict(),
        }
    return {
        "policy": result.policy,
        "scenario": result.scenario.name,
        "episodes": n,
        "first_seed": int(result.seeds[0]),
        "diverged": int(np.sum(result.diverged)),
        "fallbacks": int(np.sum(result.fallbacks)),
        "max_torque": list(result.max_torque),
        "peak_torque": float(np.max(result.metrics["peak_torque"])),
        "success": {"count": k, **wilson(k, n).to_dict()},
        "scores": scores,
        "per_joint": per_joint(result),
        "metric_options": dict(result.metric_options),
        "intervals": interval_settings(),
    }


def interval_settings() -> dict[str, Any]:
    """How the intervals are computed (for run cards and summaries)."""
    return {
        "confidence": CONFIDENCE,
        "success": "Wilson score interval",
        "scores": "percentile bootstrap over episodes (scipy.stats.bootstrap)",
        "bootstrap_resamples": BOOTSTRAP_RESAMPLES,
        "bootstrap_seed": BOOTSTRAP_SEED,
    }


def per_joint(result: Scored) -> list[dict[str, dict[str, float]]]:
    """Per joint, every metric's mean, standard deviation, min and max over the episodes.

    Booleans (``settled_*``, ``success``) are the fraction of episodes where they hold for that
    joint. A mean involving a run that never settled is ``inf``.
    """
    joints = []
    for j in range(2):
        stats = {}
        for name in METRIC_NAMES:
            values = result.metrics[name][:, j].astype(np.float64)
            with np.errstate(invalid="ignore"):
                std = float(np.std(values)) if np.all(np.isfinite(values)) else math.nan
            stats[name] = {
                "mean": float(np.mean(values)),
                "std": std,
                "min": float(np.min(values)),
                "max": float(np.max(values)),
            }
        joints.append(stats)
    return joints
