"""Sweep a grid of plant mass scale × sinusoidal disturbance amplitude, same seeds in every cell.

Each cell is the base scenario with both plant masses multiplied by the cell's scale (the
controllers' nominal model stays the base scenario's) and a sinusoidal disturbance of the cell's
amplitude added on both joints, in phase. Every cell and every policy is reset with the same
seeds, so differences between cells are the effect of the grid variables alone. The cells of one
amplitude differ only in the plant, so the engine runs them together as arms of one vector env
(:func:`agents.eval.engine.evaluate_many`): each such batch of one policy is one job.

**Streaming.** :func:`iter_sweep` hands on each job's cells as the job finishes, in a fixed
order (policy, amplitude, mass scale); ``two-link-arm sweep`` writes their rows to
``sweep.csv`` at once (formatted a column at a time, :meth:`EvalResult.csv_lines
<agents.eval.results.EvalResult.csv_lines>`) and keeps only each cell's means
(:class:`CellMeans`) for the heatmaps. Its memory therefore holds one job's episodes (and the
jobs that finished before an earlier one), not the sweep's, whatever its size.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Protocol

import numpy as np

from agents.eval.backends import LocalBackend
from agents.eval.engine import PolicySpec, TrajectoryMode, group_key
from agents.eval.figures import finite_range, plot_heatmap
from agents.eval.jobs import Backend, EvalJob
from agents.eval.results import EPISODE_COLUMNS, EvalResult
from two_link_env.disturbances import Sinusoid
from two_link_env.metrics import METRIC_NAMES, METRIC_UNITS
from two_link_env.scenarios import Scenario

DEFAULT_MASS_SCALES: Final = (0.5, 1.0, 2.0, 5.0, 10.0)
DEFAULT_AMPLITUDES: Final = (0.0, 2.0, 5.0, 10.0)
DEFAULT_METRICS: Final = (
    "iae",
    "settling_time_rel",
    "peak_torque",
    "torque_variation",
    "spectral_smoothness",
)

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


def sweep_jobs(
    policies: Sequence[PolicySpec],
    cells: Sequence[tuple[float, float, Scenario]],
    trajectories: TrajectoryMode = "none",
) -> list[tuple[EvalJob, list[tuple[float, float]]]]:
    """One job per policy and batch of cells, with the ``(mass_scale, amplitude)`` of each cell.

    A batch is the cells the engine runs as arms of one vector env (:func:`group_key`: those of
    one disturbance amplitude), in mass-scale order; a cell that cannot share (its randomization
    is relative to its own plant) is a batch of its own. Jobs are policy-major, batches in the
    order of their first cell.
    """
    batches: dict[Any, list[tuple[float, float, Scenario]]] = {}
    for k, (m, a, scenario) in enumerate(cells):
        key = group_key(scenario)
        batches.setdefault(("alone", k) if key is None else key, []).append((m, a, scenario))
    return [
        (
            EvalJob(policy, tuple(c for _, _, c in batch), trajectories),
            [(m, a) for m, a, _ in batch],
        )
        for policy in policies
        for batch in batches.values()
    ]


def iter_sweep(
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
) -> Generator[tuple[tuple[str, float, float], EvalResult], None, None]:
    """``((policy, mass_scale, amplitude), result)`` of every cell, job by job as they finish.

    The order is fixed (:func:`sweep_jobs`: policy, then amplitude, then mass scale), whatever
    the backend; a job's results are handed on as soon as it and the jobs before it are done,
    so a caller that writes and drops them holds one job's episodes at a time, not the sweep's.
    Closing the iterator early stops the backend's work.
    """
    cells = sweep_cells(
        base, mass_scales, amplitudes, frequency, episodes=episodes, seed=seed, dt=dt
    )
    planned = sweep_jobs(policies, cells, trajectories)
    backend = backend or LocalBackend()
    stream = backend.iter_run([job for job, _ in planned], on_progress)
    with contextlib.closing(stream):
        for (_, keys), results in zip(planned, stream, strict=True):
            for (m, a), r in zip(keys, results, strict=True):
                yield (r.policy, m, a), r


def run_sweep(
    policies: Sequence[PolicySpec],
    base: Scenario,
    mass_scales: Sequence[float] = DEFAULT_MASS_SCALES,
    amplitudes: Sequence[float] = DEFAULT_AMPLITUDES,
    **options: Any,
) -> SweepResults:
    """Evaluate every policy in every cell; results keyed ``(policy, mass_scale, amplitude)``.

    Takes :func:`iter_sweep`'s keywords: ``backend`` runs the evaluations (default:
    :class:`~agents.eval.backends.LocalBackend`, in this process); every backend gives the
    same results.
    """
    return dict(iter_sweep(policies, base, mass_scales, amplitudes, **options))


def tidy_header() -> list[str]:
    """Columns of :func:`tidy_rows`."""
    return ["policy", *GRID_COLUMNS, *EPISODE_COLUMNS, *METRIC_NAMES]


def tidy_rows(results: SweepResults) -> list[list[Any]]:
    """One row per policy, cell, episode and joint."""
    rows: list[list[Any]] = []
    for (policy, m, a), r in results.items():
        rows.extend([policy, m, a, *row] for row in r.rows())
    return rows


@dataclass(frozen=True)
class CellMeans:
    """What the heatmaps and tables read of a cell: each metric's episode mean per joint.

    Attributes:
        means: ``{metric: (joint 1, joint 2)}``.
    """

    means: dict[str, tuple[float, float]]

    @classmethod
    def of(cls, result: EvalResult) -> CellMeans:
        """The means of every metric of ``result``."""
        return cls({m: (result.mean(m, 1), result.mean(m, 2)) for m in METRIC_NAMES})

    def mean(self, metric: str, joint: int) -> float:
        """The episode mean of ``metric`` for ``joint`` (1 or 2)."""
        return self.means[metric][joint - 1]


class HasMeans(Protocol):
    """A cell's result or its :class:`CellMeans`."""

    def mean(self, metric: str, joint: int) -> float:
        """The episode mean of ``metric`` for ``joint``."""
        ...


def grid(
    results: Mapping[tuple[str, float, float], HasMeans], policy: str, metric: str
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
    results: Mapping[tuple[str, float, float], HasMeans],
    policies: Sequence[str],
    metrics: Sequence[str],
    folder: Path,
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
