"""Figures of evaluation results: trajectories per scenario, sweep heatmaps.

A comparison's trajectories are small multiples (:func:`plot_small_multiples`): one pair of
panels per policy (its error and its torque on both joints), the policies in rows by family,
every panel on the same axes, each policy in its colour of :mod:`agents.eval.palette`; no
trace can hide another. :func:`plot_overlay` overlays a few policies in one set of panels (the
thesis report's figures).

Figures use Matplotlib's object API (:class:`matplotlib.figure.Figure`), never ``pyplot``, so no
global backend state is touched; Matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from agents.eval.palette import by_family, colours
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
    fig = overlay_figure(results, title=title, episode=episode, panels=panels, t_max=t_max)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def overlay_figure(
    results: Sequence[EvalResult],
    *,
    title: str,
    episode: int = 0,
    panels: Sequence[str] = PANELS,
    t_max: float | None = None,
) -> Any:
    """The :class:`~matplotlib.figure.Figure` that :func:`plot_overlay` saves."""
    from matplotlib.figure import Figure

    units = {"angle": "q (rad)", "error": "e = q - qd (rad)", "torque": "τ (N·m)"}
    # fixed margins (no constrained layout: it measures every tick label, seconds per figure);
    # the legend gets the width its longest label needs, so that no label is cut
    legend_w = legend_width([r.policy for r in results] + ["reference"])
    width = 10.4 + legend_w
    fig = Figure(figsize=(width, 2.6 * len(panels) + 0.8))
    axes = fig.subplots(len(panels), 2, sharex=True, squeeze=False)
    fig.subplots_adjust(
        left=0.85 / width,
        right=1 - (legend_w + 0.15) / width,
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
        bbox_to_anchor=(1 - legend_w / width, 1 - 0.75 / fig.get_figheight()),
        fontsize="small",
        frameon=False,
    )
    fig.suptitle(title)
    return fig


def legend_width(labels: Sequence[str], fontsize: float = 8.0) -> float:
    """Inches a legend of ``labels`` needs beside its handles (an estimate that errs wide)."""
    longest = max((len(label) for label in labels), default=0)
    return 0.75 + longest * fontsize * 0.62 / 72


SUCCESS_BAND: Final = 0.02
"""The success tolerance (rad): shaded in the error panels, where their scale turns logarithmic."""

ERROR_TICKS: Final = (-1.0, -0.1, 0.0, 0.1, 1.0)
"""Ticks of the error panels (rad), those inside the shared range."""

MAX_COLUMNS: Final = 5
"""Most policies side by side in one row of :func:`plot_small_multiples`."""


def plot_small_multiples(
    results: Sequence[EvalResult],
    path: str | Path,
    *,
    title: str,
    colour: dict[str, str] | None = None,
    episode: int = 0,
) -> Path:
    """Per policy, the error and the torque of both joints in panels of their own.

    The policies run in rows by family (:func:`agents.eval.palette.by_family`), at most
    :data:`MAX_COLUMNS` to a row. Every error panel shares one y-axis, every torque panel
    another, and all share the time axis; joint 1 is drawn solid, joint 2 dashed, in the
    policy's colour. Each panel pair is titled with the policy and the episode's IAE and torque
    variation (both joints).

    Args:
        results: One result per policy, each with the trajectory of ``episode`` kept.
        path: Where to save the figure (PNG).
        title: Figure title.
        colour: Colour of each policy (default: :func:`agents.eval.palette.colours`).
        episode: Which episode to draw.

    Returns:
        ``path``.
    """
    names = [r.policy for r in results]
    grid = TrajectoryGrid(names, colour or colours(names))
    return grid.save(results, path, title=title, episode=episode)


class TrajectoryGrid:
    """The figure of :func:`plot_small_multiples` for a fixed set of policies, drawn many times.

    The panels are made once; :meth:`save` sets each scenario's curves, limits, ticks and titles
    and writes the PNG (making the axes of 26 panels costs more than drawing them).

    Args:
        names: The policies, one panel pair each.
        colour: Each policy's colour.
    """

    def __init__(self, names: Sequence[str], colour: dict[str, str]) -> None:
        """See the class docstring."""
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.ticker import NullLocator

        self.names = list(names)
        self.rows = pack_families(by_family(self.names), MAX_COLUMNS)
        ncols = max(len(row) for row in self.rows)
        width, height = 1.0 + ncols * 2.75, 1.2 + len(self.rows) * 2.2
        fig = Figure(figsize=(width, height))
        outer = fig.add_gridspec(
            len(self.rows),
            ncols,
            left=0.75 / width,
            right=1 - 0.2 / width,
            bottom=0.5 / height,
            top=1 - 1.05 / height,
            wspace=0.08,
            hspace=0.55,
        )
        self.cells: dict[str, dict[str, Any]] = {}
        for i, row in enumerate(self.rows):
            for k, (family, name) in enumerate(row):
                inner = outer[i, k].subgridspec(2, 1, hspace=0.06)
                e, tau = fig.add_subplot(inner[0]), fig.add_subplot(inner[1])
                c = colour.get(name, "0.3")
                e.set_yscale("symlog", linthresh=SUCCESS_BAND, linscale=0.6)
                e.axhspan(-SUCCESS_BAND, SUCCESS_BAND, color="0.9", lw=0, zorder=0)
                cell = {
                    "e": e,
                    "tau": tau,
                    "left": k == 0,
                    "bottom": not any(k < len(r) for r in self.rows[i + 1 :]),
                    "lines": {
                        key: [
                            ax.plot([], [], color=c, ls=ls, lw=lw)[0]
                            for ls in ("-", "--")  # joint 1, joint 2
                        ]
                        for key, ax, lw in (("e", e, 1.0), ("tau", tau, 0.8))
                    },
                    "grid": {key: [] for key in ("e", "tau")},
                    # titles at a fixed height: an automatic one measures every tick label
                    "title": e.set_title("", fontsize=7.5, color=c, pad=3, y=1.0),
                }
                for ax in (e, tau):
                    ax.tick_params(labelsize=6.5, pad=1.5, length=2)
                    ax.yaxis.set_minor_locator(NullLocator())
                    ax.set_xticks([])
                    ax.set_yticks([])
                if k == 0:
                    e.set_ylabel("e (rad)", fontsize=7)
                    tau.set_ylabel("τ (N·m)", fontsize=7)
                if cell["bottom"]:
                    tau.set_xlabel("t (s)", fontsize=7)
                if family:
                    e.annotate(
                        family,
                        (0.0, 1.0),
                        xycoords="axes fraction",
                        xytext=(0, 25),
                        textcoords="offset points",
                        fontsize=7.5,
                        color="0.35",
                        fontstyle="italic",
                    )
                self.cells[name] = cell
        fig.legend(
            handles=[
                Line2D([], [], color="0.2", ls="-", lw=1.0, label="joint 1"),
                Line2D([], [], color="0.2", ls="--", lw=1.0, label="joint 2"),
            ],
            loc="upper right",
            bbox_to_anchor=(1 - 0.2 / width, 1 - 0.12 / height),
            ncols=2,
            fontsize=8,
            frameon=False,
        )
        self.title = fig.suptitle("", x=0.75 / width, y=1 - 0.12 / height, ha="left", fontsize=11)
        fig.text(
            0.75 / width,
            1 - 0.5 / height,
            "per policy: the tracking error e = q - qd (top; linear within the shaded ±0.02 rad "
            "success band, logarithmic beyond) and the applied torque (bottom); every panel on "
            "the same axes",
            fontsize=8,
            color="0.3",
        )
        self.fig = fig

    def save(
        self, results: Sequence[EvalResult], path: str | Path, *, title: str, episode: int = 0
    ) -> Path:
        """Draw ``results`` (one per policy of the grid, in any order) and write ``path``."""
        from matplotlib.ticker import FuncFormatter, MaxNLocator

        by_name = {r.policy: r for r in results}
        if sorted(by_name) != sorted(self.names):
            raise ValueError(f"the grid draws {self.names}, got {sorted(by_name)}")
        trajectories = {name: r.trajectory(episode) for name, r in by_name.items()}
        # the shared axes are set by hand: ticks and their labels only on the outer panels, the
        # grid of the inner ones as plain lines (Matplotlib's ticks cost most of a figure)
        t_max = max(float(tr.t[-1]) for tr in trajectories.values())
        limits = {
            "e": _span(np.concatenate([tr.error.ravel() for tr in trajectories.values()])),
            "tau": _span(np.concatenate([tr.tau.ravel() for tr in trajectories.values()])),
        }
        y_ticks = {
            "e": [v for v in ERROR_TICKS if _inside(v, limits["e"])],
            "tau": [
                v for v in MaxNLocator(3).tick_values(*limits["tau"]) if _inside(v, limits["tau"])
            ],
        }
        x_ticks = [v for v in MaxNLocator(3).tick_values(0.0, t_max) if 0.0 <= v <= t_max]
        plain = FuncFormatter(lambda v, _: f"{v:g}")
        for name, cell in self.cells.items():
            result, tr = by_name[name], trajectories[name]
            for key, values in (("e", tr.error), ("tau", tr.tau)):
                ax = cell[key]
                for j, line in enumerate(cell["lines"][key]):
                    line.set_data(tr.t, values[:, j])
                ax.set_xlim(0.0, t_max)
                ax.set_ylim(*limits[key])
                for old in cell["grid"][key]:
                    old.remove()
                cell["grid"][key] = [
                    ax.hlines(y_ticks[key], 0.0, t_max, colors="0.85", lw=0.4, zorder=0),
                    ax.vlines(x_ticks, *limits[key], colors="0.85", lw=0.4, zorder=0),
                ]
                if cell["left"]:
                    ax.set_yticks(y_ticks[key])
                    ax.yaxis.set_major_formatter(plain)
                if key == "tau" and cell["bottom"]:
                    ax.set_xticks(x_ticks)
            iae = float(np.sum(result.metrics["iae"][episode]))
            tv = float(np.sum(result.metrics["torque_variation"][episode]))
            cell["title"].set_text(f"{name}\nIAE {iae:.3g} rad·s · TV {tv:.3g} N·m/s")
        self.title.set_text(title)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.fig.savefig(path, dpi=90)
        return path


def _inside(v: float, limits: tuple[float, float]) -> bool:
    return limits[0] <= v <= limits[1]


def _span(values: NDArray[np.float64]) -> tuple[float, float]:
    """Axis limits around the finite ``values``, 5 % margins (symmetric when there is no range)."""
    v = values[np.isfinite(values)]
    lo, hi = (float(v.min()), float(v.max())) if v.size else (-1.0, 1.0)
    if hi - lo < 1e-12:
        lo, hi = lo - 1.0, hi + 1.0
    margin = 0.05 * (hi - lo)
    return lo - margin, hi + margin


def pack_families(
    families: Sequence[tuple[str, Sequence[str]]], columns: int
) -> list[list[tuple[str, str]]]:
    """Rows of at most ``columns`` cells, each family's members side by side (first fit).

    A family is placed in the first row with room for all its members, a family larger than a
    row fills rows of its own. Each cell is ``(family, policy)``, the family named in its first
    member's cell only.

    Returns:
        The rows, in order.
    """
    rows: list[list[tuple[str, str]]] = []
    for family, members in families:
        chunks = [list(members[lo : lo + columns]) for lo in range(0, len(members), columns)]
        for n, chunk in enumerate(chunks):
            cells = [(family if (n == 0 and k == 0) else "", p) for k, p in enumerate(chunk)]
            row = next((r for r in rows if len(r) + len(cells) <= columns), None)
            if row is None:
                rows.append(cells)
            else:
                row.extend(cells)
    return rows


def plot_scenarios(
    results: dict[tuple[str, str], EvalResult],
    folder: str | Path,
    colour: dict[str, str] | None = None,
) -> list[Path]:
    """One small-multiples figure per scenario (first episode of every policy), ``<scenario>.png``.

    ``colour`` gives each policy's colour (default: :func:`agents.eval.palette.colours` of the
    policies in ``results``, the same in every figure).
    """
    colour = colour or colours(list(dict.fromkeys(p for p, _ in results)))
    by_scenario: dict[str, list[EvalResult]] = {}
    for (_, scenario), r in results.items():
        if 0 in r.trajectories:
            by_scenario.setdefault(scenario, []).append(r)
    paths = []
    grids: dict[tuple[str, ...], TrajectoryGrid] = {}
    for scenario, rs in by_scenario.items():
        names = tuple(r.policy for r in rs)
        grid = grids.get(names) or grids.setdefault(names, TrajectoryGrid(names, colour))
        seed = int(rs[0].seeds[0])
        paths.append(
            grid.save(
                rs, Path(folder) / f"{scenario}.png", title=f"{scenario}: episode seed {seed}"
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
                    color = label_colour(image.cmap(image.norm(v))) if math.isfinite(v) else "k"
                    ax.text(k, i, text, ha="center", va="center", fontsize=8, color=color)
    fig.colorbar(image, ax=list(axes), label=label)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def label_colour(rgba: Sequence[float]) -> str:
    """Black on a light cell, white on a dark one (relative luminance of the sRGB colour)."""
    r, g, b = (float(c) for c in rgba[:3])
    luminance = 0.2126 * r + 0.7152 * g + 0.0722 * b
    return "k" if luminance > 0.45 else "w"


def finite_range(values: Any) -> tuple[float, float]:
    """``(min, max)`` of the finite entries (``(0, 1)`` if there are none)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)
