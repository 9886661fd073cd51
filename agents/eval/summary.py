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
Two more measures of how the torque moves are summarized by their mean and median over the
episodes, without intervals (:data:`SMOOTHNESS_SCORES`): the **high-frequency power share**
(the share of the torque's power above the cut-off, 10 Hz by default; mean of the two joints)
and the **CAPS smoothness** ``Sm`` of Mysore et al. (ICRA 2021; summed over both joints, N·m):
:func:`two_link_env.metrics.spectral_smoothness`.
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

SMOOTHNESS_SCORES: Final[dict[str, Callable[[Any], NDArray[np.float64]]]] = {
    "hf_power_share": lambda r: np.mean(r.metrics["hf_power_share"], axis=1),
    "spectral_smoothness": lambda r: np.sum(r.metrics["spectral_smoothness"], axis=1),
}
"""Episode measures of the torque's smoothness summarized without intervals (mean, median)."""

SCORE_UNITS: Final = {
    "iae": "rad·s",
    "settling_time": "s",
    "torque_variation": "N·m/s",
    "hf_power_share": "-",
    "spectral_smoothness": "N·m",
}

SCORE_TITLES: Final = {
    "iae": "IAE, both joints (rad·s)",
    "settling_time": "settling time to 0.01 rad, later joint (s)",
    "torque_variation": "torque variation TV(τ)/s, both joints (N·m/s)",
    "hf_power_share": "share of the torque's power above 10 Hz, mean of the joints",
    "spectral_smoothness": "CAPS smoothness Sm of the torque spectrum, both joints (N·m)",
}


def episode_score(result: Scored, name: str) -> NDArray[np.float64]:
    """Per-episode values of the score ``name`` (in EPISODE_SCORES or SMOOTHNESS_SCORES)."""
    if name in EPISODE_SCORES:
        return EPISODE_SCORES[name](result)
    if name in SMOOTHNESS_SCORES:
        return SMOOTHNESS_SCORES[name](result)
    raise ValueError(f"unknown score {name!r}; known: {[*EPISODE_SCORES, *SMOOTHNESS_SCORES]}")


def summarize(result: Scored) -> dict[str, Any]:
    """The aggregate view of one policy on one scenario (plain data, JSON-ready).

    Returns:
        ``policy``, ``scenario``, ``episodes``, ``diverged``, ``fallbacks`` (control steps on
        which the policy fell back, summed over the episodes), ``max_torque`` (the limit the policy
        acted under), ``peak_torque`` (largest ``|τ|`` over episodes and joints), ``success``
        (rate with its Wilson interval and the count), and for each episode score its
        ``mean`` and ``median`` with bootstrap intervals, the ``smoothness`` measures' mean and
        median, plus the ``per_joint`` view and how the intervals were made (``intervals``).
    """
    running = RunningSummary(result.policy, result.scenario.name)
    running.add(result)
    return running.finish()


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
    joint. A mean involving a run that never settled is ``inf`` (and its deviation ``nan``).
    The statistics are combined from consecutive chunks of :data:`STATS_CHUNK` episodes
    (:class:`JointStats`), so that a summary built block by block is the same, bit for bit.
    """
    stats = JointStats()
    stats.add(result.metrics)
    return stats.finish()


STATS_CHUNK: Final = 4096
"""Episodes whose statistics :class:`JointStats` computes at once, before combining them."""


class JointStats:
    """Every metric's mean, deviation, min and max per joint, from blocks of episodes in order.

    The values are gathered into chunks of :data:`STATS_CHUNK` consecutive episodes whatever
    the blocks they came in; each chunk's sum, sum of squared deviations, min and max are
    computed on the chunk at once and combined in order (Chan, Golub & LeVeque's pairwise
    update), so the result depends on the episodes only, not on how they were handed in.
    """

    def __init__(self) -> None:
        self._pending: list[dict[str, NDArray[Any]]] = []  # blocks not yet folded, in order
        self._offset = 0  # episodes of the first pending block already folded
        self._held = 0
        self._n = 0
        shape = (len(METRIC_NAMES), 2)
        self._sum = np.zeros(shape)
        self._m2 = np.zeros(shape)
        self._min = np.full(shape, np.inf)
        self._max = np.full(shape, -np.inf)
        self._finite = np.ones(shape, dtype=bool)

    def add(self, metrics: dict[str, NDArray[Any]]) -> None:
        """The next episodes' ``{metric: (episodes, 2)}``."""
        self._pending.append(metrics)
        self._held += len(metrics[METRIC_NAMES[0]])
        while self._held >= STATS_CHUNK:
            self._fold(STATS_CHUNK)

    def finish(self) -> list[dict[str, dict[str, float]]]:
        """The statistics of every episode added (call once)."""
        if self._held:
            self._fold(self._held)
        if self._n == 0:
            raise ValueError("no episodes were added")
        with np.errstate(invalid="ignore"):
            mean = self._sum / self._n
            std = np.where(self._finite, np.sqrt(self._m2 / self._n), np.nan)
        return [
            {
                name: {
                    "mean": float(mean[k, j]),
                    # math.nan itself, as a summary built at once has it (equal to itself)
                    "std": float(std[k, j]) if self._finite[k, j] else math.nan,
                    "min": float(self._min[k, j]),
                    "max": float(self._max[k, j]),
                }
                for k, name in enumerate(METRIC_NAMES)
            }
            for j in range(2)
        ]

    def _fold(self, size: int) -> None:
        """Take the next ``size`` held episodes as one chunk."""
        chunk = np.empty((len(METRIC_NAMES), 2, size))
        filled = 0
        while filled < size:
            block = self._pending[0]
            rows = len(block[METRIC_NAMES[0]])
            take = min(size - filled, rows - self._offset)
            for k, name in enumerate(METRIC_NAMES):
                part = block[name][self._offset : self._offset + take]
                chunk[k, :, filled : filled + take] = np.asarray(part, dtype=np.float64).T
            filled += take
            self._offset += take
            if self._offset == rows:
                self._pending.pop(0)
                self._offset = 0
        self._held -= size
        with np.errstate(invalid="ignore", over="ignore"):
            total = np.sum(chunk, axis=2)
            mean = total / size
            m2 = np.sum((chunk - mean[..., None]) ** 2, axis=2)
            n = self._n
            delta = mean - (self._sum / n if n else 0.0)
            self._m2 = self._m2 + m2 + (delta**2 * (n * size / (n + size)) if n else 0.0)
        self._sum = self._sum + total
        self._min = np.minimum(self._min, np.min(chunk, axis=2))
        self._max = np.maximum(self._max, np.max(chunk, axis=2))
        self._finite &= np.all(np.isfinite(chunk), axis=2)
        self._n += size


class RunningSummary:
    """:func:`summarize` of a run handed in block by block, in episode order.

    An evaluation of any size can so be summarized while its blocks are written and dropped:
    what is kept is the three episode scores (8 bytes an episode each, for the bootstrap) and
    the running :class:`JointStats`. ``finish()`` returns exactly what :func:`summarize` returns
    for the whole run.

    Args:
        policy: The policy's name.
        scenario: The scenario's name.
    """

    def __init__(self, policy: str, scenario: str) -> None:
        self.policy = policy
        self.scenario = scenario
        self._episodes = 0
        self._first_seed: int | None = None
        self._successes = 0
        self._diverged = 0
        self._fallbacks = 0
        self._peak = -np.inf
        self._max_torque: list[float] = []
        self._options: dict[str, float] = {}
        self._scores: dict[str, list[NDArray[np.float64]]] = {
            n: [] for n in (*EPISODE_SCORES, *SMOOTHNESS_SCORES)
        }
        self._joints = JointStats()

    def add(self, block: Scored) -> None:
        """The next episodes of the run (a result of consecutive episodes)."""
        if self._first_seed is None:
            self._first_seed = int(block.seeds[0])
            self._max_torque = list(block.max_torque)
            self._options = dict(block.metric_options)
        self._episodes += block.episodes
        self._successes += int(np.sum(block.success()))
        self._diverged += int(np.sum(block.diverged))
        self._fallbacks += int(np.sum(block.fallbacks))
        self._peak = float(np.max([self._peak, np.max(block.metrics["peak_torque"])]))
        for name, values in self._scores.items():
            values.append(episode_score(block, name))
        self._joints.add(block.metrics)

    def finish(self) -> dict[str, Any]:
        """The summary of every episode added (see :func:`summarize`; call once)."""
        n, k = self._episodes, self._successes
        scores = {}
        for name in EPISODE_SCORES:
            values = np.concatenate(self._scores.pop(name))
            scores[name] = {
                "unit": SCORE_UNITS[name],
                "mean": bootstrap(values, "mean").to_dict(),
                "median": bootstrap(values, "median").to_dict(),
            }
            del values
        smoothness = {}
        for name in SMOOTHNESS_SCORES:
            values = np.concatenate(self._scores.pop(name))
            smoothness[name] = {
                "unit": SCORE_UNITS[name],
                "mean": float(np.mean(values)),
                "median": float(np.median(values)),
            }
        return {
            "policy": self.policy,
            "scenario": self.scenario,
            "episodes": n,
            "first_seed": self._first_seed,
            "diverged": self._diverged,
            "fallbacks": self._fallbacks,
            "max_torque": self._max_torque,
            "peak_torque": self._peak,
            "success": {"count": k, **wilson(k, n).to_dict()},
            "scores": scores,
            "smoothness": smoothness,
            "per_joint": self._joints.finish(),
            "metric_options": self._options,
            "intervals": interval_settings(),
        }
