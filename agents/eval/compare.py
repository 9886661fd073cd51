"""Compare policies side by side: common random numbers, interval estimates, tidy tables.

Every policy runs every scenario on the scenario's seeds, so within a scenario all policies meet
identical plants, start states and disturbances. Results are keyed ``(policy, scenario)``. The
comparison table gives, per scenario and policy, the episodes, the success rate with its Wilson
interval, the mean (and median) IAE, settling time and torque variation with bootstrap
intervals, the peak torque and the torque limit the policy acted under
(:mod:`agents.eval.summary`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final

from agents.eval import tables
from agents.eval.aggregate import improvement_table
from agents.eval.backends import LocalBackend
from agents.eval.engine import PolicySpec, TrajectoryMode
from agents.eval.jobs import Backend, EvalJob
from agents.eval.policies import agent_path, is_classical
from agents.eval.results import BOOLEAN_METRICS, EPISODE_COLUMNS, Results
from agents.eval.summary import SCORE_TITLES, SCORE_UNITS
from agents.policy.agent_file import AgentFile, read_agent_file
from agents.policy.folder import AGENT_FILE
from two_link_env.metrics import METRIC_NAMES, METRIC_UNITS
from two_link_env.scenarios import Scenario

KEY_METRICS: Final = (
    "settling_time_rel",
    "iae",
    "rms",
    "overshoot",
    "steady_state_error",
    "peak_torque",
    "torque_variation",
    "hf_power_share",
    "success",
)
"""Metrics shown in the per-joint tables (all are in the CSV)."""

SHORT_NAMES: Final = {
    "settling_time_rel": "settle 2% (s)",
    "settling_time_abs": "settle abs (s)",
    "iae": "IAE",
    "ise": "ISE",
    "itae": "ITAE",
    "rms": "RMS (rad)",
    "overshoot": "overshoot (%)",
    "steady_state_error": "ss err (rad)",
    "tail_error": "tail max |e| (rad)",
    "peak_torque": "peak |τ| (N·m)",
    "control_energy": "∫τ² dt",
    "torque_variation": "TV(τ)/s",
    "hf_power_share": "HF power",
    "spectral_smoothness": "Sm (N·m)",
    "saturation_fraction": "saturated",
    "success": "success",
}
"""Column titles of the per-joint tables."""

COMPARISON_HEADER: Final = (
    "scenario",
    "policy",
    "episodes",
    "success (95% CI)",
    "IAE mean [95% CI]",
    "IAE median",
    "settle median (s)",
    "TV(τ)/s mean [95% CI]",
    "peak |τ| (N·m)",
    "limit (N·m)",
)
"""Columns of :func:`comparison_table`."""


def tidy_header() -> list[str]:
    """Columns of :func:`tidy_rows`: policy, scenario, the per-episode columns and every metric."""
    return ["policy", "scenario", *EPISODE_COLUMNS, *METRIC_NAMES]


def tidy_rows(results: Results) -> list[list[Any]]:
    """One row per policy, scenario, episode and joint (long format)."""
    rows: list[list[Any]] = []
    for (policy, scenario), result in results.items():
        rows.extend([policy, scenario, *row] for row in result.rows())
    return rows


def run_compare(
    policies: Sequence[PolicySpec],
    scenarios: Sequence[Scenario],
    *,
    episodes: int | None = None,
    seed: int | None = None,
    dt: float | None = None,
    on_progress: Callable[[int], None] | None = None,
    metric_options: dict[str, float] | None = None,
    trajectories: TrajectoryMode = "first",
    max_block: int | None = None,
    backend: Backend | None = None,
) -> Results:
    """Evaluate every policy on every scenario with the same seeds (scenario-major order).

    ``backend`` runs the evaluations (default: :class:`~agents.eval.backends.LocalBackend`, in
    this process); every backend gives the same results.
    """
    options = dict(metric_options or {})
    jobs = [
        EvalJob(
            policy,
            (s.with_overrides(episodes=episodes, seed=seed, dt=dt),),
            trajectories,
            options,
            max_block,
        )
        for s in scenarios
        for policy in policies
    ]
    results: Results = {}
    for job, (r,) in zip(jobs, (backend or LocalBackend()).run(jobs, on_progress), strict=True):
        results[(r.policy, job.scenarios[0].name)] = r
    return results


EQUAL_LIMIT: Final = 200.0
"""The torque limit (N·m per joint) of the equal-actuators reading: the agents' own."""


def equal_actuators(scenarios: Sequence[Scenario], limit: float = EQUAL_LIMIT) -> list[Scenario]:
    """Copies, under ``limit`` N·m per joint, of the scenarios whose limit is another one.

    The thesis scenarios give the controllers 1e4 N·m (the thesis has no limit), while the
    agents act under their own 200 N·m; these copies make every policy act under the same
    actuators. Named ``<scenario>@<limit>Nm``.
    """
    out = []
    for s in scenarios:
        if tuple(s.config.max_torque) != (limit, limit):
            config = dataclasses.replace(s.config, max_torque=(limit, limit))
            out.append(dataclasses.replace(s, name=f"{s.name}@{limit:g}Nm", config=config))
    return out


def total_episodes(n_policies: int, scenarios: Sequence[Scenario], episodes: int | None) -> int:
    """How many episodes :func:`run_compare` will run (for a progress bar)."""
    return n_policies * sum(s.episodes if episodes is None else episodes for s in scenarios)


def _limit(max_torque: Sequence[float]) -> str:
    a, b = max_torque
    return tables.number(a) if a == b else f"{tables.number(a)}, {tables.number(b)}"


def comparison_row(summary: dict[str, Any]) -> list[str]:
    """One row of :data:`COMPARISON_HEADER` from :meth:`EvalResult.summary`."""
    scores = summary["scores"]
    return [
        summary["scenario"],
        summary["policy"],
        str(summary["episodes"]),
        tables.success(summary),
        tables.estimate(scores["iae"]["mean"]),
        tables.number(scores["iae"]["median"]["value"]),
        tables.estimate(scores["settling_time"]["median"], never=True),
        tables.estimate(scores["torque_variation"]["mean"]),
        tables.number(summary["peak_torque"]),
        _limit(summary["max_torque"]),
    ]


def comparison_table(results: Results) -> tuple[list[str], list[list[str]]]:
    """The comparison table: one row per scenario and policy, with intervals."""
    return list(COMPARISON_HEADER), [comparison_row(r.summary()) for r in results.values()]


def policy_notes(results: Results) -> str:
    """What each policy observes, its torque limit and (for agents) its training budget."""
    lines = []
    for name in dict.fromkeys(p for p, _ in results):
        limits = sorted({tuple(r.max_torque) for (p, _), r in results.items() if p == name})
        limit = ", ".join(_limit(m) for m in limits)
        if is_classical(name):
            lines.append(
                f"- `{name}`: classical controller; observes the observation vector (angles, "
                "velocities, reference and its derivatives) and uses its own nominal model and dt; "
                f"acts under the scenario's torque limit ({limit} N·m)."
            )
        else:
            meta = _agent_meta(name)
            steps = None if meta is None else meta.num_timesteps
            budget = "" if steps is None else f", trained for {steps:,} steps"
            seed = "" if meta is None else f" (training seed {meta.seed})"
            lines.append(
                f"- `{name}`: learned agent{seed}; observes the observation vector only{budget}; "
                f"acts under its own torque limit ({limit} N·m) in every scenario."
            )
    return "\n".join(lines) + "\n"


def _agent_meta(name: str) -> AgentFile | None:
    """The ``agent.json`` of a learned agent's name, if it can be read (else ``None``)."""
    path = agent_path(name)
    if path is None:
        return None
    folder = path if path.is_dir() else path.parent
    try:
        return read_agent_file(folder / AGENT_FILE)
    except ValueError:
        return None


def comparison_legend() -> str:
    """What the comparison table's columns mean (Markdown)."""
    return (
        "- episodes: episodes per policy; every policy meets the same seeds, plants, starts and "
        "disturbances.\n"
        "- success: episodes that end within 0.02 rad on **both** joints and stay there over the "
        "last 10 % of the episode (and do not diverge), with the 95 % Wilson interval.\n"
        f"- IAE: {SCORE_TITLES['iae']}, mean with a 95 % bootstrap interval over episodes, and "
        "the median.\n"
        f"- settle: {SCORE_TITLES['settling_time']}, median with its 95 % bootstrap interval "
        "(never: the median episode does not settle).\n"
        f"- TV(τ)/s: {SCORE_TITLES['torque_variation']}, the chattering measure.\n"
        "- peak |τ|: largest applied torque over episodes and joints; limit: the torque limit "
        "the policy acted under.\n"
        "- A scenario of one episode (the thesis's fixed moves) has no interval.\n"
    )


def format_stat(metric: str, stats: dict[str, float], episodes: int) -> str:
    """``mean ± std`` of a per-joint metric; a fraction for a boolean; ``never`` if unsettled."""
    mean = stats["mean"]
    if metric in BOOLEAN_METRICS:
        return f"{round(mean * episodes)}/{episodes}"
    text = tables.number(mean)
    if text == "inf" and metric.startswith("settling"):
        return "never"
    std = stats["std"]
    if episodes > 1 and text not in ("inf", "n/a") and stats["std"] == stats["std"]:
        text += f" ± {tables.number(std)}"
    return text


def per_joint_table(
    results: Results, metrics: Sequence[str] = KEY_METRICS
) -> tuple[list[str], list[list[str]]]:
    """Per-joint rows ``scenario, policy, joint, metric...`` with ``mean ± std``."""
    header = ["scenario", "policy", "joint", *(SHORT_NAMES.get(m, m) for m in metrics)]
    rows = []
    for (policy, scenario), result in results.items():
        summary = result.summary()
        for j, stats in enumerate(summary["per_joint"]):
            cells = [format_stat(m, stats[m], summary["episodes"]) for m in metrics]
            rows.append([scenario, policy, str(j + 1), *cells])
    return header, rows


def metric_legend(metrics: Sequence[str] = KEY_METRICS) -> str:
    """One Markdown line per metric: column title and unit."""
    return "".join(f"- {SHORT_NAMES.get(m, m)}: `{m}` [{METRIC_UNITS[m]}]\n" for m in metrics)


def peak_torques(results: Results) -> dict[str, dict[str, float]]:
    """Largest ``|τ|`` over all episodes and joints, per scenario and policy (N·m)."""
    out: dict[str, dict[str, float]] = {}
    for (policy, scenario), r in results.items():
        out.setdefault(scenario, {})[policy] = float(r.metrics["peak_torque"].max())
    return out


PROFILE_REFERENCE: Final = "ctc"
"""The policy whose IAE the performance profile divides by (when it was compared)."""


@dataclass(frozen=True)
class Comparison:
    """The tables of a comparison and its ``summary.md``.

    Attributes:
        header: Columns of the comparison table (:data:`COMPARISON_HEADER`).
        rows: One row per scenario and policy.
        improvement_header: Columns of the probability-of-improvement table.
        improvement_rows: Its rows (none when no agent or no classical controller was compared).
        improvement: Its plain data (``summary.json``).
        markdown: ``summary.md``.
    """

    header: list[str]
    rows: list[list[str]]
    improvement_header: list[str]
    improvement_rows: list[list[str]]
    improvement: list[dict[str, Any]]
    markdown: str


def comparison(results: Results, policies: Sequence[str], *, profile: bool) -> Comparison:
    """The comparison of ``policies`` in ``results``: its tables and its Markdown report.

    Args:
        results: The evaluations, keyed ``(policy, scenario)``.
        policies: The compared policies, in order (learned agents are compared with the best
            classical controller of each scenario).
        profile: Whether the report shows the performance profile figure
            (``figures/performance_profile.png``, against :data:`PROFILE_REFERENCE`).
    """
    header, rows = comparison_table(results)
    jh, jrows = per_joint_table(results)
    agents = [n for n in policies if not is_classical(n)]
    classical = [n for n in policies if is_classical(n)]
    ih, irows, improvement = improvement_table(results, agents, classical)
    aggregates = ""
    if irows:
        aggregates = (
            "\n## Probability of improvement\n\nThe probability that an agent's IAE on a "
            "random episode is lower than the best classical controller's (highest success "
            "rate, then lowest mean IAE) on a random episode of the same scenario; 0.5 is no "
            "difference. 95 % bootstrap intervals.\n\n" + tables.markdown_table(ih, irows)
        )
    if profile:
        aggregates += (
            "\n## Performance profile\n\n![performance profile](figures/"
            f"performance_profile.png)\n\nEach policy's per-episode IAE divided by "
            f"`{PROFILE_REFERENCE}`'s IAE on the same episode, pooled over every scenario: the "
            "fraction of episodes at or below each ratio.\n"
        )
    markdown = (
        "# Comparison\n\nEvery policy meets the same seeds, plants, starts and disturbances "
        "on each scenario.\n\n"
        + tables.markdown_table(header, rows)
        + "\n"
        + comparison_legend()
        + "\n## Policies\n\n"
        + policy_notes(results)
        + aggregates
        + "\n## Per joint (mean ± std over the episodes)\n\n"
        + tables.markdown_table(jh, jrows)
        + "\n"
        + metric_legend()
    )
    return Comparison(header, rows, ih, irows, improvement, markdown)


__all__ = [
    "COMPARISON_HEADER",
    "KEY_METRICS",
    "PROFILE_REFERENCE",
    "SCORE_UNITS",
    "Comparison",
    "Results",
    "comparison",
    "comparison_legend",
    "comparison_table",
    "metric_legend",
    "per_joint_table",
    "run_compare",
    "tidy_header",
    "tidy_rows",
]
