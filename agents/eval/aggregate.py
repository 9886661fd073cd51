"""Aggregate comparisons across policies: probability of improvement, performance profiles.

Both follow Agarwal et al., "Deep RL at the edge of the statistical precipice" (NeurIPS 2021):

* **Probability of improvement** of policy X over policy Y on a scenario: the probability that
  X's IAE on a random episode is lower than Y's on a random episode,
  ``P(X < Y) + P(X = Y) / 2``, the Mann-Whitney U statistic divided by ``n·m``
  (:func:`scipy.stats.mannwhitneyu`), with a 95 % percentile-bootstrap interval that resamples
  both policies' episodes (:func:`scipy.stats.bootstrap`, seeded). 0.5 means no difference.
* **Performance profile** of a policy: for each threshold ``τ``, the fraction of its episodes
  (pooled over scenarios) whose IAE, divided by the reference policy's IAE **on the same
  episode** (same seed, plant, start and disturbance), is at most ``τ``. A curve further up and
  to the left is better; ``τ = 1`` reads "as good as the reference or better".

Lower IAE is better throughout. Episodes are compared only within a scenario, where every
policy met the same seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.eval.figures import LINE_STYLES
from agents.eval.results import Results
from agents.eval.stats import (
    BOOTSTRAP_BATCH,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    CONFIDENCE,
    Estimate,
)
from agents.eval.summary import episode_score
from agents.eval.tables import estimate

PROFILE_THRESHOLDS: Final = np.geomspace(0.1, 10.0, 81)
"""Thresholds ``τ`` of the performance profile (normalized IAE), log-spaced."""


def _u_fraction(x: NDArray[np.float64], y: NDArray[np.float64], axis: int = -1) -> Any:
    from scipy.stats import mannwhitneyu  # scipy.stats takes a second to import

    # U counts pairs with x > y (ties: 1/2); X improves on Y when its IAE is lower
    u = mannwhitneyu(x, y, axis=axis, method="asymptotic").statistic
    return 1.0 - u / (x.shape[axis] * y.shape[axis])


def probability_of_improvement(x: ArrayLike, y: ArrayLike) -> Estimate:
    """``P(IAE_X < IAE_Y)`` over random episodes, with its 95 % bootstrap interval."""
    from scipy.stats import bootstrap as scipy_bootstrap

    a = np.asarray(x, dtype=np.float64)
    b = np.asarray(y, dtype=np.float64)
    if a.size == 0 or b.size == 0:
        raise ValueError("both policies need at least one episode")
    value = float(_u_fraction(a, b))
    if a.size < 2 or b.size < 2:
        return Estimate(value, math.nan, math.nan)
    res = scipy_bootstrap(
        (a, b),
        _u_fraction,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        batch=BOOTSTRAP_BATCH,
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    ci = res.confidence_interval
    return Estimate(value, float(ci.low), float(ci.high))


def best_classical(results: Results, scenario: str, classical: Sequence[str]) -> str | None:
    """The classical policy with the highest success rate on ``scenario`` (ties: lower mean IAE)."""
    scored = [
        (r.success_rate(), -float(np.mean(episode_score(r, "iae"))), p)
        for (p, s), r in results.items()
        if s == scenario and p in classical
    ]
    return max(scored)[2] if scored else None


def improvement_table(
    results: Results, agents: Sequence[str], classical: Sequence[str]
) -> tuple[list[str], list[list[str]], list[dict[str, Any]]]:
    """Per scenario and agent: P(agent's IAE < the best classical controller's IAE).

    Returns:
        ``(header, rows, records)``: a table for the terminal/Markdown and the plain data.
    """
    header = ["scenario", "agent", "best classical", "P(agent IAE < classical IAE) [95% CI]"]
    rows, records = [], []
    for scenario in dict.fromkeys(s for _, s in results):
        best = best_classical(results, scenario, classical)
        if best is None:
            continue
        for agent in agents:
            if (agent, scenario) not in results:
                continue
            est = probability_of_improvement(
                episode_score(results[(agent, scenario)], "iae"),
                episode_score(results[(best, scenario)], "iae"),
            )
            rows.append([scenario, agent, best, estimate(est.to_dict())])
            records.append(
                {"scenario": scenario, "agent": agent, "classical": best, **est.to_dict()}
            )
    return header, rows, records


def normalized_iae(results: Results, policy: str, reference: str) -> NDArray[np.float64]:
    """IAE of ``policy`` divided by ``reference``'s on the same episode, over every scenario."""
    ratios = []
    for (p, scenario), r in results.items():
        ref = results.get((reference, scenario))
        if p != policy or ref is None:
            continue
        if not np.array_equal(r.seeds, ref.seeds):
            raise ValueError(f"{policy} and {reference} ran different seeds on {scenario}")
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios.append(episode_score(r, "iae") / episode_score(ref, "iae"))
    return np.concatenate(ratios) if ratios else np.zeros(0)


def performance_profile(
    ratios: NDArray[np.float64], thresholds: NDArray[np.float64] = PROFILE_THRESHOLDS
) -> NDArray[np.float64]:
    """Fraction of ``ratios`` at most each threshold."""
    if ratios.size == 0:
        return np.full(thresholds.size, math.nan)
    return np.mean(ratios[None, :] <= thresholds[:, None], axis=1)


def plot_performance_profiles(
    results: Results, policies: Sequence[str], reference: str, path: Any
) -> Any:
    """Performance profiles of ``policies`` (IAE normalized by ``reference``'s), one figure."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.5, 4.8), layout="constrained")
    ax = fig.subplots()
    for i, policy in enumerate(policies):
        ratios = normalized_iae(results, policy, reference)
        if ratios.size == 0:
            continue
        ax.plot(
            PROFILE_THRESHOLDS,
            performance_profile(ratios),
            color=f"C{i % 10}",
            ls=LINE_STYLES[i % len(LINE_STYLES)],
            lw=1.5,
            label=f"{policy} ({ratios.size} ep.)",
        )
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel(f"τ: IAE / IAE of {reference} on the same episode")
    ax.set_ylabel("fraction of episodes with normalized IAE ≤ τ")
    ax.set_title(f"Performance profiles over every scenario (reference: {reference})")
    ax.grid(True, which="both", lw=0.3)
    fig.legend(loc="outside right upper", fontsize="small")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path
