"""Sweep a grid of plant mass scale × sinusoidal disturbance amplitude, same seeds in every cell.

Each cell is the base scenario with both plant masses multiplied by the cell's scale (the
controllers' nominal model stays the base scenario's) and a sinusoidal disturbance of the cell's
amplitude added on both joints, in phase. Every cell and every policy is reset with the same
seeds, so differences between cells are the effect of the grid variables alone. The cells of one
amplitude differ only in the plant, so the engine runs them together as arms of one vector env
(:func:`agents.eval.engine.evaluate_many`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents.eval.backends import LocalBackend
from agents.eval.engine import PolicySpec, TrajectoryMode
from agents.eval.figures import finite_range, plot_heatmap
from agents.eval.jobs import Backend, EvalJob
from agents.eval.results import EPISODE_COLUMNS, EvalResult
from two_link_env.disturbances import Sinusoid
from two_link_env.metrics import METRIC_NAMES, METRIC_UNITS
from two_link_env.scenarios import Scenario

DEFAULT_MASS_SCALES: Final = (0.5, 1.0, 2.0, 5.0, 10.0)
DEFAULT_AMPLITUDES: Final = (0.0, 2.0, 5.0, 10.0)
DEFAULT_METRICS: Final = ("iae", "settling_time_rel", "peak_torque", "torque_variation")

GRID_COLUMNS: Final = ("mass_scale", "amplitude")

METRIC_TITLES: Final = {
    "settling_time_rel": "2 % settling time",
    "settling_time_abs": "settling time (absolute band)",
    "settled_rel": "settled (2 % band)",
    "settled_abs": "settled (absolute band)",
    "iae": "IAE",
    "ise": "ISE",
    "itae": "ITAE",
    "rms": "RMS error",
    "overshoot": "overshoot",
    "steady_state_error": "steady-state error",
    "tail_error": "largest error over the tail",
    "peak_torque": "peak torque",
    "control_energy": "control energy",
    "torque_variation": "torque variation",
    "hf_power_share": "high-frequency torque power share",
    "spectral_smoothness": "frequency-weighted torque smoothness (CAPS Sm)",
    "saturation_fraction": "fraction of samples at the torque limit",
    "success": "success rate",
}
"""Human names of the metrics (figure titles)."""

SweepResults = dict[tuple[str, float, float], EvalResult]


def cell_scenario(
    base: Scenario,
    mass_scale: float,
    amplitude: float,
    frequency: float,
    *,
    coulomb: float = 0.0,
) -> Scenario:
    """The base scenario with masses scaled and a sinusoid of ``amplitude`` N·m added.

    ``coulomb`` (N·m, >= 0) is added to the plant's Coulomb friction on both joints: friction
    the controllers' model (the base scenario's nominal) does not have.
    """
    if not (math.isfinite(mass_scale) and mass_scale > 0):
        raise ValueError(f"mass scale must be a finite number > 0, got {mass_scale}")
    if not (math.isfinite(amplitude) and amplitude >= 0):
        raise ValueError(f"disturbance amplitude must be a finite number >= 0, got {amplitude}")
    if not (math.isfinite(coulomb) and coulomb >= 0):
        raise ValueError(f"Coulomb friction must be a finite number >= 0 N·m, got {coulomb}")
    p = base.config.params
    params = dataclasses.replace(p, m1=p.m1 * mass_scale, m2=p.m2 * mass_scale)
    name = f"mass x{mass_scale:g}, dist {amplitude:g} N·m"
    if coulomb > 0:
        params = dataclasses.replace(
            params, coulomb=(p.coulomb[0] + coulomb, p.coulomb[1] + coulomb)
        )
        name += f", coulomb +{coulomb:g} N·m"
    disturbances = base.config.disturbances
    if amplitude > 0:
        disturbances = (*disturbances, Sinusoid(amplitude=amplitude, frequency=frequency))
    config = dataclasses.replace(base.config, params=params, disturbances=disturbances)
    return dataclasses.replace(
        base, name=f"{base.name}[{name}]", config=config, nominal=base.nominal
    )


def sweep_cells(
    base: Scenario,
    mass_scales: Sequence[float],
    amplitudes: Sequence[float],
    frequency: float = 1.0,
    *,
    episodes: int | None = None,
    seed: int | None = None,
    dt: float | None = None,
) -> list[tuple[float, float, Scenario]]:
    """``(mass_scale, amplitude, scenario)`` of every cell, mass-major."""
    base = base.with_overrides(episodes=episodes, seed=seed, dt=dt)
    return [
        (float(m), float(a), cell_scenario(base, float(m), float(a), frequency))
        for m in mass_scales
        for a in amplitudes
    ]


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
    trajectories: TrajectoryMode = "none",
    on_progress: Callable[[int], None] | None = None,
    backend: Backend | None = None,
) -> SweepResults:
    """Evaluate every policy in every cell; results keyed ``(policy, mass_scale, amplitude)``.

    ``backend`` runs the evaluations (default: :class:`~agents.eval.backends.LocalBackend`, in
    this process); every backend gives the same results.
    """
    cells = sweep_cells(
        base, mass_scales, amplitudes, frequency, episodes=episodes, seed=seed, dt=dt
    )
    jobs = [EvalJob(policy, tuple(c for _, _, c in cells), trajectories) for policy in policies]
    out: SweepResults = {}
    for results in (backend or LocalBackend()).run(jobs, on_progress):
        for (m, a, _), r in zip(cells, results, strict=True):
            out[(r.policy, m, a)] = r
    return out


def tidy_header() -> list[str]:
    """Columns of :func:`tidy_rows`."""
    return ["policy", *GRID_COLUMNS, *EPISODE_COLUMNS, *METRIC_NAMES]


def tidy_rows(results: SweepResults) -> list[list[Any]]:
    """One row per policy, cell, episode and joint."""
    rows: list[list[Any]] = []
    for (policy, m, a), r in results.items():
        rows.extend([policy, m, a, *row] for row in r.rows())
    return rows


def grid(
    results: SweepResults, policy: str, metric: str
) -> tuple[list[float], list[float], np.ndarray]:
    """``(mass_scales, amplitudes, values)``: the episode mean of ``metric`` per joint and cell.

    ``values`` has shape ``(2, n_scales, n_amplitudes)``, joint 1 first.
    """
    scales = sorted({m for (p, m, _) in results if p == policy})
    amps = sorted({a for (p, _, a) in results if p == policy})
    values = np.full((2, len(scales), len(amps)), np.nan)
    for i, m in enumerate(scales):
        for k, a in enumerate(amps):
            r = results.get((policy, m, a))
            if r is not None:
                for j in range(2):
                    values[j, i, k] = r.mean(metric, j + 1)
    return scales, amps, values


def plot_heatmaps(
    results: SweepResults, policies: Sequence[str], metrics: Sequence[str], folder: Path
) -> list[Path]:
    """``<metric>__<policy>.png`` for every metric and policy, one colour scale per metric."""
    paths = []
    for metric in metrics:
        grids = {p: grid(results, p, metric) for p in policies}
        limits = finite_range(np.concatenate([g[2].ravel() for g in grids.values()]))
        title = METRIC_TITLES.get(metric, metric)
        unit = METRIC_UNITS[metric]
        for policy, g in grids.items():
            paths.append(
                plot_heatmap(
                    g,
                    folder / f"{metric}__{policy}.png",
                    title=f"{policy}: {title} (episode mean; colour scale shared by all policies)",
                    label=f"{title} ({unit})",
                    limits=limits,
                )
            )
    return paths
