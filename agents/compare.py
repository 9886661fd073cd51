"""Compare policies side by side: common random numbers, a tidy table, Markdown and figures.

Every policy runs every scenario on the scenario's seeds, so within a scenario all policies meet
identical plants, start states and disturbances. Results are keyed ``(policy, scenario)``.

Figures use Matplotlib's object API (:class:`matplotlib.figure.Figure`), never ``pyplot``, so no
global backend state is touched; Matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents.evaluation import EPISODE_COLUMNS, EvalResult, PolicySpec, evaluate
from two_link_env.metrics import METRIC_NAMES, METRIC_UNITS
from two_link_env.scenarios import Scenario

Results = dict[tuple[str, str], EvalResult]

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
"""Metrics shown in the printed and Markdown tables (all are in the CSV)."""

SHORT_NAMES: Final = {
    "settling_time_rel": "settle 2% (s)",
    "settling_time_abs": "settle abs (s)",
    "iae": "IAE",
    "ise": "ISE",
    "itae": "ITAE",
    "rms": "RMS (rad)",
    "overshoot": "overshoot (%)",
    "steady_state_error": "ss err (rad)",
    "peak_torque": "peak |τ| (N·m)",
    "control_energy": "∫τ² dt",
    "torque_variation": "TV(τ)/s",
    "hf_power_share": "HF power",
    "saturation_fraction": "saturated",
    "success": "success",
}
"""Column titles of the tables."""

BOOLEAN_METRICS: Final = ("settled_rel", "settled_abs", "success")


def tidy_header() -> list[str]:
    """Columns of :func:`tidy_rows`: policy, scenario, the per-episode columns and every metric."""
    return ["policy", "scenario", *EPISODE_COLUMNS, *METRIC_NAMES]


def tidy_rows(results: Results) -> list[list[Any]]:
    """One row per policy, scenario, episode and joint (long format)."""
    rows = []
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
    on_episode: Callable[[], None] | None = None,
    metric_options: dict[str, float] | None = None,
) -> Results:
    """Evaluate every policy on every scenario with the same seeds (scenario-major order)."""
    results: Results = {}
    for scenario in scenarios:
        for policy in policies:
            r = evaluate(
                policy, scenario, episodes, seed, dt=dt, on_episode=on_episode,
                metric_options=metric_options,
            )  # fmt: skip
            results[(r.policy, scenario.name)] = r
    return results


def total_episodes(n_policies: int, scenarios: Sequence[Scenario], episodes: int | None) -> int:
    """How many episodes :func:`run_compare` will run (for a progress bar)."""
    return n_policies * sum(s.episodes if episodes is None else episodes for s in scenarios)


def format_stat(metric: str, stats: dict[str, float], episodes: int) -> str:
    """``mean ± std``; a fraction for a boolean metric; ``never`` for a run that never settled."""
    mean = stats["mean"]
    if metric in BOOLEAN_METRICS:
        return f"{round(mean * episodes)}/{episodes}"
    if math.isinf(mean):
        return "never" if metric.startswith("settling") else "inf"
    if math.isnan(mean):
        return "n/a" if metric.startswith("settling") else "nan"
    text = _number(mean)
    std = stats["std"]
    if episodes > 1 and math.isfinite(std):
        text += f" ± {_number(std)}"
    return text


def _number(x: float) -> str:
    if x == 0:
        return "0"
    if abs(x) >= 1e4 or abs(x) < 1e-3:
        return f"{x:.2e}"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.3g}"


def summary_table(
    results: Results, metrics: Sequence[str] = KEY_METRICS
) -> tuple[list[str], list[list[str]]]:
    """Rows ``scenario, policy, joint, metric...`` with ``mean ± std`` over the episodes."""
    header = ["scenario", "policy", "joint", *(SHORT_NAMES.get(m, m) for m in metrics)]
    rows = []
    for (policy, scenario), result in results.items():
        summary = result.summary()
        for j, stats in enumerate(summary["joints"]):
            cells = [format_stat(m, stats[m], summary["episodes"]) for m in metrics]
            rows.append([scenario, policy, str(j + 1), *cells])
    return header, rows


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table."""

    def line(cells: Sequence[Any]) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    lines = [line(header), "|" + "|".join("---" for _ in header) + "|", *map(line, rows)]
    return "\n".join(lines) + "\n"


def text_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table with aligned columns, for the terminal."""
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]

    def line(cells: Sequence[Any]) -> str:
        return "  ".join(str(c).ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    sep = "  ".join("-" * w for w in widths)
    return "\n".join([line(header), sep, *(line(r) for r in rows)]) + "\n"


def metric_legend(metrics: Sequence[str] = KEY_METRICS) -> str:
    """One Markdown line per metric: column title and unit."""
    return "".join(f"- {SHORT_NAMES.get(m, m)}: `{m}` [{METRIC_UNITS[m]}]\n" for m in metrics)


# --------------------------------------------------------------------------- figures

PANELS: Final = ("angle", "error", "torque")


def plot_overlay(
    results: Sequence[EvalResult],
    path: str | Path,
    *,
    title: str,
    episode: int = 0,
    panels: Sequence[str] = PANELS,
    t_max: float | None = None,
) -> Path:
    """Per joint, the angle (with the reference), the error and the torque of every result.

    Args:
        results: Results to overlay (one line per result), e.g. all policies on one scenario.
        path: Where to save the figure (PNG).
        title: Figure title.
        episode: Which episode of each result to draw.
        panels: Rows of the figure, any of ``"angle"``, ``"error"``, ``"torque"``.
        t_max: Draw only ``t <= t_max`` (s).

    Returns:
        ``path``.
    """
    from matplotlib.figure import Figure

    units = {"angle": "q (rad)", "error": "e = q - qd (rad)", "torque": "τ (N·m)"}
    fig = Figure(figsize=(11, 2.6 * len(panels) + 0.6), layout="constrained")
    axes = fig.subplots(len(panels), 2, sharex=True, squeeze=False)
    # smoother torques on top: a chattering law would otherwise hide every other line
    variation = [
        float(np.sum(np.abs(np.diff(r.trajectories[episode].tau, axis=0)))) for r in results
    ]
    zorder = {id(r): 2.0 + 1.0 / (1.0 + v) for r, v in zip(results, variation, strict=True)}
    for r in results:
        tr = r.trajectories[episode]
        keep = slice(None) if t_max is None else tr.t <= t_max
        t = tr.t[keep]
        for j in range(2):
            for row, panel in enumerate(panels):
                ax = axes[row, j]
                y = {"angle": tr.q, "error": tr.error, "torque": tr.tau}[panel][keep, j]
                ax.plot(t, y, lw=1.0, label=r.policy, zorder=zorder[id(r)])
                if panel == "angle" and r is results[0]:
                    ax.plot(t, tr.qd[keep, j], "k--", lw=0.8, label="reference")
    for j in range(2):
        axes[0, j].set_title(f"joint {j + 1}")
        axes[-1, j].set_xlabel("t (s)")
        for row, panel in enumerate(panels):
            axes[row, j].set_ylabel(units[panel])
            axes[row, j].grid(True, lw=0.3)
    axes[0, 1].legend(loc="best", fontsize="small")
    fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def plot_scenarios(results: Results, folder: str | Path) -> list[Path]:
    """One overlay figure per scenario (first episode of every policy), ``<scenario>.png``."""
    by_scenario: dict[str, list[EvalResult]] = {}
    for (_, scenario), r in results.items():
        by_scenario.setdefault(scenario, []).append(r)
    paths = []
    for scenario, rs in by_scenario.items():
        seed = rs[0].seeds[0]
        paths.append(
            plot_overlay(
                rs, Path(folder) / f"{scenario}.png", title=f"{scenario} (episode seed {seed})"
            )
        )
    return paths


def peak_torques(results: Results) -> dict[str, dict[str, float]]:
    """Largest ``|τ|`` over all episodes and joints, per scenario and policy (N·m)."""
    out: dict[str, dict[str, float]] = {}
    for (policy, scenario), r in results.items():
        peak = max(float(np.max(np.abs(tr.tau))) for tr in r.trajectories)
        out.setdefault(scenario, {})[policy] = peak
    return out
