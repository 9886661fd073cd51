"""Figures of evaluation results: overlaid trajectories per scenario, sweep heatmaps.

Figures use Matplotlib's object API (:class:`matplotlib.figure.Figure`), never ``pyplot``, so no
global backend state is touched; Matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents.eval.results import EvalResult

PANELS: Final = ("angle", "error", "torque")
LINE_STYLES: Final = ("-", "--", "-.", ":")
"""Cycled with the colours, so that curves that coincide stay distinguishable."""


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
        results: Results to overlay (one line per result), e.g. all policies on one scenario;
            each must have kept the trajectory of ``episode``.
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
    # fixed margins (no constrained layout: it measures every tick label, seconds per figure)
    fig = Figure(figsize=(12.5, 2.6 * len(panels) + 0.8))
    axes = fig.subplots(len(panels), 2, sharex=True, squeeze=False)
    fig.subplots_adjust(
        left=0.07,
        right=0.83,
        bottom=0.9 / fig.get_figheight(),
        top=1 - 0.75 / fig.get_figheight(),
        wspace=0.22,
        hspace=0.12,
    )
    trajs = [r.trajectory(episode) for r in results]
    # smoother torques on top: a chattering law would otherwise hide every other line
    variation = [float(np.sum(np.abs(np.diff(tr.tau, axis=0)))) for tr in trajs]
    order = np.argsort(variation)[::-1]
    for rank, index in enumerate(order):
        r, tr = results[index], trajs[index]
        keep = slice(None) if t_max is None else tr.t <= t_max
        t = tr.t[keep]
        style = {
            "color": f"C{index % 10}",
            "ls": LINE_STYLES[index % len(LINE_STYLES)],
            "lw": 1.2,
            "zorder": 2.0 + rank,
            "alpha": 0.6 if rank == 0 and len(results) > 1 and variation[index] > 0 else 1.0,
        }
        for j in range(2):
            for row, panel in enumerate(panels):
                ax = axes[row, j]
                y = {"angle": tr.q, "error": tr.error, "torque": tr.tau}[panel][keep, j]
                ax.plot(t, y, label=r.policy if (row, j) == (0, 0) else None, **style)
    first = trajs[0]
    keep = slice(None) if t_max is None else first.t <= t_max
    if "angle" in panels:
        row = list(panels).index("angle")
        for j in range(2):
            label = "reference" if j == 0 else None
            axes[row, j].plot(first.t[keep], first.qd[keep, j], "k:", lw=0.9, label=label, zorder=1)
    for j in range(2):
        axes[0, j].set_title(f"joint {j + 1}")
        axes[-1, j].set_xlabel("t (s)")
        for row, panel in enumerate(panels):
            axes[row, j].set_ylabel(units[panel])
            axes[row, j].grid(True, lw=0.3)
    handles: list[Any] = []
    labels: list[str] = []
    for ax in axes[:, 0]:  # the policies' lines (first row) and the reference (angle row)
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    position = {r.policy: i for i, r in enumerate(results)}
    legend = sorted(
        zip(labels, handles, strict=True), key=lambda x: position.get(x[0], len(position))
    )
    fig.legend(
        [h for _, h in legend],
        [lab for lab, _ in legend],
        loc="upper left",
        bbox_to_anchor=(0.84, 1 - 0.75 / fig.get_figheight()),
        fontsize="small",
        frameon=False,
    )
    fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def plot_scenarios(results: dict[tuple[str, str], EvalResult], folder: str | Path) -> list[Path]:
    """One overlay figure per scenario (first episode of every policy), ``<scenario>.png``."""
    by_scenario: dict[str, list[EvalResult]] = {}
    for (_, scenario), r in results.items():
        if 0 in r.trajectories:
            by_scenario.setdefault(scenario, []).append(r)
    paths = []
    for scenario, rs in by_scenario.items():
        seed = int(rs[0].seeds[0])
        paths.append(
            plot_overlay(
                rs, Path(folder) / f"{scenario}.png", title=f"{scenario} (episode seed {seed})"
            )
        )
    return paths


def plot_heatmap(
    grid: tuple[Sequence[float], Sequence[float], Any],
    path: Path,
    *,
    title: str,
    label: str,
    limits: tuple[float, float] | None = None,
) -> Path:
    """Heatmap of per-cell values over the sweep grid, one panel per joint (annotated).

    Args:
        grid: ``(mass_scales, amplitudes, values)`` with ``values`` of shape
            ``(2, len(mass_scales), len(amplitudes))`` (joint 1 first).
        path: Where to save the PNG.
        title: Figure title.
        label: Colour-bar label (quantity and unit).
        limits: Colour scale ``(vmin, vmax)``; pass the same for every policy so that panels
            can be compared (default: this figure's finite range).

    Returns:
        ``path``.
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    cmap = colormaps["viridis"].with_extremes(bad="0.85")  # grey: never settled / undefined
    scales, amps, values = grid
    vmin, vmax = limits if limits is not None else finite_range(values)
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    axes = fig.subplots(1, 2, squeeze=False)[0]
    for j, ax in enumerate(axes):
        shown = np.ma.masked_invalid(values[j])
        image = ax.imshow(shown, origin="lower", aspect="auto", cmap=cmap, vmin=vmin, vmax=vmax)
        ax.set_xticks(range(len(amps)), [f"{a:g}" for a in amps])
        ax.set_yticks(range(len(scales)), [f"{m:g}" for m in scales])
        ax.set_xlabel("disturbance amplitude (N·m)")
        ax.set_ylabel("plant mass scale (× nominal)")
        ax.set_title(f"joint {j + 1}")
        if len(scales) * len(amps) <= 64:
            for i in range(len(scales)):
                for k in range(len(amps)):
                    v = values[j][i, k]
                    text = "never" if math.isinf(v) else "n/a" if math.isnan(v) else f"{v:.3g}"
                    color = "w" if math.isfinite(v) else "k"
                    ax.text(k, i, text, ha="center", va="center", fontsize=7, color=color)
    fig.colorbar(image, ax=list(axes), label=label)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def finite_range(values: Any) -> tuple[float, float]:
    """``(min, max)`` of the finite entries (``(0, 1)`` if there are none)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)
