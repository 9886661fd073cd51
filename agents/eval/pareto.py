"""Tracking error against torque variation: the Pareto front of a comparison, per scenario.

A policy is judged on two scores at once: how well it tracks (the episode's IAE, both joints,
rad·s) and how hard it moves its actuators (the torque's total variation per second, both
joints, N·m/s). Each policy is one point per scenario: the **median** over the scenario's
episodes of each score, with 95 % percentile-bootstrap intervals as whiskers (from
:meth:`~agents.eval.results.EvalResult.summary`). A point is **dominated** when another policy
is at least as good on both scores and better on one; the others form the **non-dominated
front**, the choices worth making: along it, less torque variation costs tracking error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from agents.eval.results import Results

X_SCORE: Final = "torque_variation"
Y_SCORE: Final = "iae"
X_LABEL: Final = "torque variation TV(τ)/s, both joints (N·m/s)"
Y_LABEL: Final = "IAE, both joints (rad·s)"
WEAK_SUCCESS: Final = 0.9
"""Points of policies that succeed on fewer episodes than this are drawn hollow."""


@dataclass(frozen=True)
class ParetoPoint:
    """One policy on one scenario: median torque variation and IAE with their intervals."""

    policy: str
    tv: float
    tv_low: float
    tv_high: float
    iae: float
    iae_low: float
    iae_high: float
    success: float
    episodes: int


def points(results: Results, scenario: str) -> list[ParetoPoint]:
    """The points of every policy that ran ``scenario``, in the results' order."""
    out = []
    for (policy, name), r in results.items():
        if name != scenario:
            continue
        summary = r.summary()
        tv = summary["scores"][X_SCORE]["median"]
        iae = summary["scores"][Y_SCORE]["median"]
        out.append(
            ParetoPoint(
                policy,
                tv["value"],
                tv["low"],
                tv["high"],
                iae["value"],
                iae["low"],
                iae["high"],
                summary["success"]["value"],
                summary["episodes"],
            )
        )
    return out


def front(pts: Sequence[ParetoPoint]) -> list[ParetoPoint]:
    """The non-dominated points (lower is better on both scores), by increasing variation.

    Points with a non-finite score are never on the front. Equal points are all on it.
    """
    finite = [p for p in pts if math.isfinite(p.tv) and math.isfinite(p.iae)]
    kept = [
        p
        for p in finite
        if not any(
            q.tv <= p.tv and q.iae <= p.iae and (q.tv < p.tv or q.iae < p.iae) for q in finite
        )
    ]
    return sorted(kept, key=lambda p: (p.tv, p.iae))


def fronts(results: Results) -> dict[str, list[str]]:
    """Per scenario, the policies on its front (by increasing torque variation)."""
    scenarios = dict.fromkeys(s for _, s in results)
    return {s: [p.policy for p in front(points(results, s))] for s in scenarios}


def _coincident_labels(pts: Sequence[ParetoPoint]) -> dict[str, str]:
    """One label per group of points that coincide (within 1 %), keyed by its first policy."""
    labels: dict[str, str] = {}
    taken: list[tuple[float, float, str]] = []
    for p in pts:
        for tv, iae, first in taken:
            if _close(p.tv, tv) and _close(p.iae, iae):
                labels[first] += f", {p.policy}"
                break
        else:
            taken.append((p.tv, p.iae, p.policy))
            labels[p.policy] = p.policy
    return labels


def _close(a: float, b: float) -> bool:
    return a == b or (a > 0 and b > 0 and abs(math.log(a / b)) < 0.01)


def draw(
    ax: Any,
    pts: Sequence[ParetoPoint],
    colours: Mapping[str, str],
    *,
    labels: bool = True,
    fontsize: float = 7.0,
) -> list[ParetoPoint]:
    """Draw ``pts`` on the log-log axes ``ax``: whiskers, points, the front; returns the front."""
    from matplotlib.collections import LineCollection

    shown = [p for p in pts if p.tv > 0 and p.iae > 0 and math.isfinite(p.tv * p.iae)]
    best = front(shown)
    if len(best) > 1:
        xs = [p.tv for p in best]
        ys = [p.iae for p in best]
        ax.step(xs, ys, where="post", color="0.35", lw=1.0, ls="--", zorder=1)
    on_front = {p.policy for p in best}
    # the whiskers of every point as one collection (an errorbar per point costs more)
    segments, segment_colours = [], []
    for p in shown:
        if p.episodes > 1:
            colour = colours.get(p.policy, "0.5")
            segments += [[(p.tv_low, p.iae), (p.tv_high, p.iae)]]
            segments += [[(p.tv, p.iae_low), (p.tv, p.iae_high)]]
            segment_colours += [colour, colour]
    if segments:
        ax.add_collection(LineCollection(segments, colors=segment_colours, lw=0.9, zorder=2))
    for weak in (False, True):
        group = [p for p in shown if (p.success < WEAK_SUCCESS) == weak]
        for marker, members in (
            ("D", [p for p in group if p.policy in on_front]),
            ("o", [p for p in group if p.policy not in on_front]),
        ):
            if not members:
                continue
            edge = [colours.get(p.policy, "0.5") for p in members]
            ax.scatter(
                [p.tv for p in members],
                [p.iae for p in members],
                marker=marker,
                s=36 if marker == "D" else 26,
                edgecolors=edge,
                facecolors="white" if weak else edge,
                linewidths=1.3,
                zorder=3,
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.margins(0.08)
    ax.grid(True, which="major", lw=0.3)
    log_ticks(ax, 10 if labels else 6)
    if labels:
        place_labels(ax, shown, colours, on_front, fontsize)
    return best


def log_ticks(ax: Any, most: int = 8) -> None:
    """Ticks at 1, 2 and 5 per decade on both log axes (1 per decade over a wide range).

    Written as plain numbers (``0.5``, ``200``), at most about ``most`` per axis.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    ax.autoscale_view()
    for axis, limits in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        lo, hi = sorted(limits)
        decades = math.log10(hi / lo) if lo > 0 and hi > lo else 1.0
        subs = (1.0, 2.0, 5.0) if 3 * decades <= most else (1.0,)
        axis.set_major_locator(LogLocator(base=10, subs=subs))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_locator(NullLocator())  # minor ticks cost a third of the figure


OFFSETS: Final = ((5, 3), (5, -11), (-5, 3), (-5, -11), (0, 9), (0, -17), (9, -4), (-9, -4))
"""Where a label may go, in points from its point (tried in order); negative x: left of it."""


def place_labels(
    ax: Any,
    pts: Sequence[ParetoPoint],
    colours: Mapping[str, str],
    on_front: set[str],
    fontsize: float,
) -> None:
    """Label every point (coinciding ones once), each where it overlaps no other label or point.

    Labels are placed greedily, front first, at the first of :data:`OFFSETS` whose box (an
    estimate from the text's length) stays inside the axes and meets no box placed before and
    no marker; a label with no free place takes the first offset.
    """
    ax.autoscale_view()
    to_px = ax.transData.transform
    scale = ax.figure.dpi / 72.0
    texts = _coincident_labels(pts)
    marks = [tuple(to_px((p.tv, p.iae))) for p in pts]
    boxes: list[tuple[float, float, float, float]] = []
    order = sorted(pts, key=lambda p: p.policy not in on_front)
    for p in order:
        text = texts.get(p.policy)
        if text is None:
            continue
        x, y = to_px((p.tv, p.iae))
        w, h = len(text) * fontsize * 0.58 * scale, fontsize * 1.15 * scale
        chosen = OFFSETS[0]
        for dx, dy in OFFSETS:
            x0 = x + dx * scale - (w if dx < 0 else (w / 2 if dx == 0 else 0.0))
            y0 = y + dy * scale
            box = (x0, y0, x0 + w, y0 + h)
            frame = ax.bbox
            outside = (
                box[0] < frame.x0 or box[2] > frame.x1 or box[1] < frame.y0 or box[3] > frame.y1
            )
            hits_box = outside or any(_overlap(box, b) for b in boxes)
            hits_mark = any(
                box[0] - 4 <= mx <= box[2] + 4 and box[1] - 4 <= my <= box[3] + 4
                for mx, my in marks
            )
            if not hits_box and not hits_mark:
                chosen = (dx, dy)
                boxes.append(box)
                break
        else:
            dx, dy = chosen
            x0 = x + dx * scale
            boxes.append((x0, y + dy * scale, x0 + w, y + dy * scale + h))
        dx, dy = chosen
        ax.annotate(
            text,
            (p.tv, p.iae),
            xytext=(dx, dy),
            textcoords="offset points",
            ha="right" if dx < 0 else ("center" if dx == 0 else "left"),
            va="bottom",
            fontsize=fontsize,
            color=colours.get(p.policy, "0.3"),
            fontweight="bold" if p.policy in on_front else "normal",
        )


def _overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def plot_pareto(
    results: Results, scenario: str, path: str | Path, colours: Mapping[str, str]
) -> Path:
    """The Pareto figure of one scenario (PNG): every policy labelled, the front drawn."""
    from matplotlib.figure import Figure

    pts = points(results, scenario)
    fig = Figure(figsize=(7.5, 5.2))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.11, top=0.86)
    ax = fig.add_subplot()
    best = draw(ax, pts, colours)
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(Y_LABEL)
    n = max((p.episodes for p in pts), default=0)
    fig.suptitle(f"{scenario}: tracking error against torque variation", y=0.97)
    ax.set_title(  # at a fixed height: an automatic one measures the tick labels
        f"median of {n} episode{'s' if n != 1 else ''} per policy"
        + (", 95 % bootstrap whiskers" if n > 1 else "")
        + "; ◆ and dashes: the non-dominated front; hollow: success < "
        + f"{WEAK_SUCCESS:.0%}\nfront: {', '.join(p.policy for p in best)}",
        fontsize=8,
        y=1.0,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def plot_pareto_grid(
    results: Results, scenarios: Sequence[str], path: str | Path, colours: Mapping[str, str]
) -> Path:
    """Every scenario's Pareto panel in one figure (small multiples, one legend)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    ncols = min(4, max(1, len(scenarios)))
    nrows = math.ceil(len(scenarios) / ncols)
    width = 3.3 * ncols + 2.4
    fig = Figure(figsize=(width, 2.9 * nrows + 0.9))
    fig.subplots_adjust(
        left=0.55 / width,
        right=1 - 2.4 / width,
        bottom=0.55 / fig.get_figheight(),
        top=1 - 0.75 / fig.get_figheight(),
        wspace=0.28,
        hspace=0.42,
    )
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax, scenario in zip(axes.flat, scenarios, strict=False):
        best = draw(ax, points(results, scenario), colours, labels=False)
        ax.set_title(f"{scenario} ({len(best)} on the front)", fontsize=9, y=1.0)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(scenarios) :]:
        ax.set_visible(False)
    for ax in axes[-1, :]:
        ax.set_xlabel("TV(τ)/s (N·m/s)", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("IAE (rad·s)", fontsize=8)
    handles = [
        Line2D([], [], marker="o", ls="none", color=c, mec=c, label=name)
        for name, c in colours.items()
    ]
    handles += [
        Line2D([], [], marker="D", ls="--", color="0.35", mfc="0.35", label="non-dominated front"),
        Line2D([], [], marker="o", ls="none", color="0.35", mfc="white", label="success < 90 %"),
    ]
    fig.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1 - 2.25 / width, 1 - 0.75 / fig.get_figheight()),
        fontsize=8,
        frameon=False,
    )
    fig.suptitle(
        "IAE against torque variation per scenario (medians, 95 % bootstrap whiskers; log-log)"
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


__all__ = [
    "ParetoPoint",
    "draw",
    "front",
    "fronts",
    "plot_pareto",
    "plot_pareto_grid",
    "points",
]
