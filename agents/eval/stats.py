"""Interval estimates for the comparison tables: Wilson intervals and seeded bootstraps.

* A success rate gets the 95 % **Wilson score interval** (:func:`wilson`, through
  :meth:`scipy.stats.binomtest`'s ``proportion_ci``): it stays inside [0, 1] and is honest for
  0/n and n/n, where the normal approximation collapses to a point.
* A mean or median over episodes gets a 95 % **percentile bootstrap interval**
  (:func:`bootstrap`, through :func:`scipy.stats.bootstrap`), resampling episodes with a
  recorded seed (:data:`BOOTSTRAP_SEED`, :data:`BOOTSTRAP_RESAMPLES`), so the same results give
  the same interval.
* An interquartile mean over training seeds, each with its own episodes, gets a **two-level
  stratified bootstrap** (:func:`seed_episode_bootstrap`): the seeds resampled, then the
  episodes of each drawn seed, which ``scipy.stats.bootstrap`` (one level) does not do.

Settling times are ``inf`` for an episode that never settles. The statistic is then computed
with ``inf`` kept as a value above every finite one: a mean with any such episode is ``inf``
("never"), and a median is ``inf`` once half the (resampled) episodes never settle. Every
interval bound of ``inf`` means the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

CONFIDENCE: Final = 0.95
"""Confidence level of every interval."""
BOOTSTRAP_RESAMPLES: Final = 2000
"""Bootstrap resamples per interval."""
BOOTSTRAP_SEED: Final = 0
"""Seed of the bootstrap's generator (each interval starts from it)."""
BOOTSTRAP_BATCH: Final = 250
"""Resamples drawn at a time: memory stays at 250 x episodes values, whatever their number."""


@dataclass(frozen=True)
class Estimate:
    """A point estimate with a 95 % interval (``nan`` bounds: no interval, e.g. one episode).

    Attributes:
        value: The statistic on the data.
        low: Lower bound of the interval.
        high: Upper bound of the interval.
    """

    value: float
    low: float
    high: float

    def to_dict(self) -> dict[str, float]:
        """``{"value", "low", "high"}`` (plain floats)."""
        return {"value": self.value, "low": self.low, "high": self.high}


def wilson(successes: int, trials: int, confidence: float = CONFIDENCE) -> Estimate:
    """Success rate ``successes / trials`` with its Wilson score interval.

    Raises:
        ValueError: If ``trials < 1`` or ``successes`` is not in ``[0, trials]``.
    """
    from scipy.stats import binomtest  # scipy.stats takes a second to import

    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must be in [0, trials={trials}], got {successes}")
    ci = binomtest(int(successes), int(trials)).proportion_ci(
        confidence_level=confidence, method="wilson"
    )
    return Estimate(successes / trials, float(ci.low), float(ci.high))


def _median(x: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    return np.median(x, axis=axis)


def _mean(x: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    return np.mean(x, axis=axis)


def _iqm(x: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    from scipy.stats import trim_mean

    return trim_mean(x, 0.25, axis=axis)


_HUGE: Final = 1e150

STATISTICS: Final = {"mean": _mean, "median": _median, "iqm": _iqm}
"""Statistics :func:`bootstrap` knows."""


def iqm(x: ArrayLike) -> float:
    """Interquartile mean of a 1-D array: the mean of its middle 50 % (25 % trimmed each end)."""
    return float(_iqm(np.asarray(x, dtype=float)))


def seed_episode_bootstrap(
    per_seed: list[NDArray[np.float64]], statistic: str, rng: np.random.Generator
) -> tuple[float, float, float]:
    """IQM over seeds and its 95 % interval, resampling seeds and then each drawn seed's episodes.

    Args:
        per_seed: One array of per-episode values per training seed.
        statistic: ``"rate"`` (IQM of the per-seed means) or ``"pooled"`` (IQM of all episodes).
        rng: The generator of the resamples (:data:`BOOTSTRAP_RESAMPLES` of them).

    Returns:
        ``(value, low, high)``: the IQM and its percentile interval.
    """

    def stat(groups: list[NDArray[np.float64]]) -> float:
        if statistic == "rate":
            return iqm(np.array([g.mean() for g in groups]))
        return iqm(np.concatenate(groups))

    point = stat(per_seed)
    n = len(per_seed)
    draws = np.empty(BOOTSTRAP_RESAMPLES)
    for b in range(BOOTSTRAP_RESAMPLES):
        seeds = rng.integers(0, n, n)
        groups = [per_seed[k][rng.integers(0, per_seed[k].size, per_seed[k].size)] for k in seeds]
        draws[b] = stat(groups)
    lo, hi = np.percentile(draws, [2.5, 97.5])
    return point, float(lo), float(hi)


def bootstrap(
    values: ArrayLike,
    statistic: str = "mean",
    *,
    confidence: float = CONFIDENCE,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """``statistic`` of ``values`` with a seeded percentile-bootstrap interval over episodes.

    Args:
        values: One value per episode (``inf`` allowed: see the module docstring).
        statistic: ``"mean"``, ``"median"`` or ``"iqm"`` (the interquartile mean: the mean of
            the middle half, 25 % trimmed at each end).
        confidence: Confidence level.
        resamples: Number of bootstrap resamples.
        seed: Seed of the resampling generator.

    Returns:
        The estimate; with a single episode, or all episodes equal, the interval is the value
        itself; with no finite value the interval is ``inf``.

    Raises:
        ValueError: For an unknown statistic, no values, or NaN values.
    """
    from scipy.stats import bootstrap as scipy_bootstrap

    if statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {list(STATISTICS)}, got {statistic!r}")
    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError("values must hold at least one episode")
    if np.isnan(x).any():
        raise ValueError("values must not be NaN")
    func = STATISTICS[statistic]
    if np.any(x == -math.inf):
        raise ValueError("values must not be -inf")
    finite = np.isfinite(x)
    if not finite.all() and statistic == "mean":
        return Estimate(math.inf, math.inf, math.inf)  # and so is nearly every resample's
    # For the median, inf stands in as a huge value: a median (or an interpolated percentile)
    # that involves it exceeds every finite value and is mapped back to inf.
    top = float(np.max(np.abs(x[finite]))) if finite.any() else 0.0
    data = np.where(finite, x, _HUGE)

    def back(v: float) -> float:
        return math.inf if v > top and not finite.all() else float(v)

    value = back(float(func(data)))
    if x.size == 1 or np.all(data == data[0]):
        return Estimate(value, value, value)
    res = scipy_bootstrap(
        (data,),
        func,
        n_resamples=resamples,
        confidence_level=confidence,
        method="percentile",
        vectorized=True,
        batch=BOOTSTRAP_BATCH,
        rng=np.random.default_rng(seed),
    )
    ci = res.confidence_interval
    return Estimate(value, back(float(ci.low)), back(float(ci.high)))
