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
from agents.eval.palette import by_family, colours
from agents.eval.results import Results
from agents.eval.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    CONFIDENCE,
    Estimate,
    bootstrap_batch,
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
        batch=bootstrap_batch(a.size + b.size),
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


MIN_EPISODES: Final = 20
"""Fewest episodes on both sides for a probability of improvement to be reported."""


def improvement_table(
    results: Results,
    agents: Sequence[str],
    classical: Sequence[str],
    min_episodes: int = MIN_EPISODES,
) -> tuple[list[str], list[list[str]], list[dict[str, Any]]]:
    """Per scenario and policy: P(its IAE < the best classical controller's IAE).

    ``agents`` are the policies compared (trained agents and plug-ins), ``classical`` the
    controllers the best is chosen from. A scenario where either side has fewer than
    ``min_episodes`` episodes is left out: with one episode the probability is a bare 0 or 1.

    Returns:
        ``(header, rows, records)``: a table for the terminal/Markdown and the plain data.
    """
    header = ["scenario", "policy", "best classical", "P(policy IAE < classical IAE) [95% CI]"]
    rows, records = [], []
    for scenario in dict.fromkeys(s for _, s in results):
        best = best_classical(results, scenario, classical)
        if best is None or results[(best, scenario)].episodes < min_episodes:
            continue
        for agent in agents:
            if (agent, scenario) not in results:
                continue
            if results[(agent, scenario)].episodes < min_episodes:
                continue
            est = probability_of_improvement(
                episode_score(results[(agent, scenario)], "iae"),
                episode_score(results[(best, scenario)], "iae"),
            )
            rows.append([scenario, agent, best, estimate(est.to_dict())])
            records.append(
                {"scenario": scenario, "policy": agent, "classical": best, **est.to_dict()}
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
    results: Results,
    policies: Sequence[str],
    reference: str,
    path: Any,
    colour: dict[str, str] | None = None,
) -> Any:
    """Performance profiles of ``policies`` (IAE normalized by ``reference``'s), one figure.

    Small multiples: one panel per family (:func:`agents.eval.palette.by_family`), its members
    in their colours over every other policy's profile in light grey, all panels on the same
    axes.
    """
    from matplotlib.figure import Figure

    colour = colour or colours(list(policies))
    profiles = {}
    counts = {}
    for policy in policies:
        ratios = normalized_iae(results, policy, reference)
        if ratios.size:
            profiles[policy] = performance_profile(ratios)
            counts[policy] = ratios.size
    families = [(f, [m for m in members if m in profiles]) for f, members in by_family(policies)]
    families = [(f, m) for f, m in families if m]
    ncols = min(3, max(1, len(families)))
    nrows = math.ceil(len(families) / ncols) if families else 1
    width, height = 0.8 + 3.9 * ncols, 0.9 + 3.0 * nrows
    fig = Figure(figsize=(width, height))
    fig.subplots_adjust(
        left=0.7 / width,
        right=1 - 0.15 / width,
        bottom=0.6 / height,
        top=1 - 0.8 / height,
        wspace=0.08,
        hspace=0.3,
    )
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    for ax, (family, members) in zip(axes.flat, families, strict=False):
        for other, curve in profiles.items():
            if other not in members:
                ax.plot(PROFILE_THRESHOLDS, curve, color="0.82", lw=0.8, zorder=1)
        for i, policy in enumerate(members):
            # each later curve drawn thinner: one that coincides with an earlier one lies
            # inside it, and both stay visible
            ax.plot(
                PROFILE_THRESHOLDS,
                profiles[policy],
                color=colour.get(policy, "0.2"),
                ls=LINE_STYLES[i % len(LINE_STYLES)],
                lw=max(2.8 - 0.5 * i, 0.9),
                label=policy,
                zorder=2 + i,
            )
        ax.axvline(1.0, color="k", lw=0.8, ls=":")
        ax.set_title(family, fontsize=9)
        ax.legend(fontsize=7, loc="lower right", frameon=False)
        ax.grid(True, which="both", lw=0.3)
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(families) :]:
        ax.set_visible(False)
    for ax in axes[-1, :]:
        ax.set_xlabel(f"τ: IAE / IAE of {reference}, same episode", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("fraction of episodes ≤ τ", fontsize=8)
    n = max(counts.values(), default=0)
    fig.suptitle(
        f"Performance profiles over every scenario ({n} episodes per policy; reference "
        f"{reference}; grey: the other policies)",
        fontsize=10,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path
