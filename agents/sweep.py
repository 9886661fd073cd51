"""Sweep a grid of plant mass scale × sinusoidal disturbance amplitude, same seeds in every cell.

Each cell is the base scenario with both plant masses multiplied by the cell's scale (the
controllers' nominal model stays the base scenario's) and a sinusoidal disturbance of the cell's
amplitude added on both joints, in phase. Every cell and every policy is reset with the same
seeds, so differences between cells are the effect of the grid variables alone.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents.evaluation import EPISODE_COLUMNS, EvalResult, PolicySpec, evaluate
from two_link_env.disturbances import Sinusoid
from two_link_env.metrics import METRIC_NAMES, METRIC_UNITS
from two_link_env.scenarios import Scenario

DEFAULT_MASS_SCALES: Final = (0.5, 1.0, 2.0, 5.0, 10.0)
DEFAULT_AMPLITUDES: Final = (0.0, 2.0, 5.0, 10.0)
DEFAULT_METRICS: Final = ("iae", "settling_time_rel", "peak_torque", "torque_variation")

GRID_COLUMNS: Final = ("mass_scale", "amplitude")


def cell_scenario(
    base: Scenario, mass_scale: float, amplitude: float, frequency: float
) -> Scenario:
    """The base scenario with masses scaled and a sinusoid of ``amplitude`` N·m added."""
    if not (math.isfinite(mass_scale) and mass_scale > 0):
        raise ValueError(f"mass scale must be a finite number > 0, got {mass_scale}")
    if not (math.isfinite(amplitude) and amplitude >= 0):
        raise ValueError(f"disturbance amplitude must be a finite number >= 0, got {amplitude}")
    p = base.config.params
    params = dataclasses.replace(p, m1=p.m1 * mass_scale, m2=p.m2 * mass_scale)
    disturbances = base.config.disturbances
    if amplitude > 0:
        disturbances = (*disturbances, Sinusoid(amplitude=amplitude, frequency=frequency))
    config = dataclasses.replace(base.config, params=params, disturbances=disturbances)
    return dataclasses.replace(
        base,
        name=f"{base.name}[mass x{mass_scale:g}, dist {amplitude:g} N·m]",
        config=config,
        nominal=base.nominal,
    )


def run_sweep(
    policies: Sequence[PolicySpec],
    base: Scenario,
    mass_scales: Sequence[float] = DEFAULT_MASS_SCALES,
    amplitudes: Sequence[float] = DEFAULT_AMPLITUDES,
    *,
    frequency: float = 1.0,
    episodes: int | None = None,
    seed: int | None = None,
    dt: float | None = None,
    on_episode: Callable[[], None] | None = None,
) -> dict[tuple[str, float, float], EvalResult]:
    """Evaluate every policy in every cell; results keyed ``(policy, mass_scale, amplitude)``."""
    out = {}
    for m in mass_scales:
        for a in amplitudes:
            scenario = cell_scenario(base, float(m), float(a), frequency)
            for policy in policies:
                r = evaluate(policy, scenario, episodes, seed, dt=dt, on_episode=on_episode)
                out[(r.policy, float(m), float(a))] = r
    return out


def tidy_header() -> list[str]:
    """Columns of :func:`tidy_rows`."""
    return ["policy", *GRID_COLUMNS, *EPISODE_COLUMNS, *METRIC_NAMES]


def tidy_rows(results: dict[tuple[str, float, float], EvalResult]) -> list[list[Any]]:
    """One row per policy, cell, episode and joint."""
    rows = []
    for (policy, m, a), r in results.items():
        rows.extend([policy, m, a, *row] for row in r.rows())
    return rows


def grid(
    results: dict[tuple[str, float, float], EvalResult], policy: str, metric: str, joint: int
) -> tuple[list[float], list[float], np.ndarray]:
    """``(mass_scales, amplitudes, values)`` with the episode mean of ``metric`` per cell."""
    scales = sorted({m for (p, m, _) in results if p == policy})
    amps = sorted({a for (p, _, a) in results if p == policy})
    values = np.full((len(scales), len(amps)), np.nan)
    for i, m in enumerate(scales):
        for k, a in enumerate(amps):
            r = results.get((policy, m, a))
            if r is not None:
                values[i, k] = r.mean(metric, joint)
    return scales, amps, values


def plot_heatmap(
    results: dict[tuple[str, float, float], EvalResult], policy: str, metric: str, path: Path
) -> Path:
    """Heatmap of ``metric`` over the grid for ``policy``, one panel per joint (annotated)."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    cmap = colormaps["viridis"].with_extremes(bad="0.85")  # grey: never settled / undefined

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    axes = fig.subplots(1, 2, squeeze=False)[0]
    for j, ax in enumerate(axes):
        scales, amps, values = grid(results, policy, metric, j + 1)
        shown = np.ma.masked_invalid(values)
        image = ax.imshow(shown, origin="lower", aspect="auto", cmap=cmap)
        ax.set_xticks(range(len(amps)), [f"{a:g}" for a in amps])
        ax.set_yticks(range(len(scales)), [f"{m:g}" for m in scales])
        ax.set_xlabel("disturbance amplitude (N·m)")
        ax.set_ylabel("plant mass scale")
        ax.set_title(f"joint {j + 1}")
        for i in range(len(scales)):
            for k in range(len(amps)):
                v = values[i, k]
                text = "never" if math.isinf(v) else "n/a" if math.isnan(v) else f"{v:.3g}"
                color = "w" if math.isfinite(v) else "k"
                ax.text(k, i, text, ha="center", va="center", fontsize=7, color=color)
        fig.colorbar(image, ax=ax, label=f"{metric} [{METRIC_UNITS[metric]}]")
    fig.suptitle(f"{policy}: {metric} (episode mean)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path
