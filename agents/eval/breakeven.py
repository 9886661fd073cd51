r"""Where learning overtakes a model: the break-even amount of model error.

Koryakovskiy et al. (*Benchmarking model-free and model-based optimal control*, Robotics and
Autonomous Systems 92, 2017) found that NMPC beats model-free RL with an exact model and loses to
it past a break-even amount of model error. This module measures that point on the arm, for
every model-based controller against every learned policy, along two axes of model error
through the nominal plant (the controllers' model stays the base scenario's):

* **payload**: both plant masses times ``s`` (the model's are times 1), lighter and heavier;
* **unmodelled Coulomb friction**: ``c`` N·m more on both joints than the model has.

Every cell is reset with the same seeds (:func:`agents.eval.sweep.cell_scenario` builds it), so
two policies, or two cells, differ on episode ``i`` only by the policy or the plant.

**The break-even point.** Walking away from the nominal plant along one side of an axis, the
learned policy's *advantage* over a controller is ``A(e) = success_L(e) - success_C(e)`` for the
success rate and ``A(e) = IAE_C(e) - IAE_L(e)`` for the mean IAE (both joints, rad·s). The
break-even ``e*`` is the first model error at which ``A`` turns positive: the zero of its
linear interpolant between the last grid point with ``A <= 0`` and the first with ``A > 0``
(:func:`break_even_distances`; where the two tie at the former, two success rates of 100 %,
the middle of the two points). A learner that is better already at the nominal plant has no
break-even (reported as such, ``e* =`` the nominal value); one that is never better within the
grid has none within it (``e*`` beyond the grid). The point is resolved to the grid's spacing;
the interval below is the sampling uncertainty at that resolution.

**Its interval** is a paired percentile bootstrap over episodes (:data:`BOOTSTRAP_RESAMPLES`
resamples, seeded by :data:`~agents.eval.stats.BOOTSTRAP_SEED`): one resample of the episode
indices serves every policy and every cell, since they share seeds, and the break-even of each
resample is found by the same rule. The 95 % interval is the 2.5 % and 97.5 % order statistics
of those points, where "better at the nominal plant" counts as distance 0 and "not within the
grid" as beyond it (an interval that reaches past the grid is open on that side);
:attr:`Crossing.crossed_share` is the share of resamples with a break-even inside the grid.
Where the point comes from a tie, the resamples mostly tie too and the interval shrinks to the
point: the two grid points around it (:attr:`Crossing.grid_low`, :attr:`Crossing.grid_high`)
are then its resolution, and both are reported.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import NDArray

from agents.eval.backends import LocalBackend
from agents.eval.engine import PolicySpec
from agents.eval.jobs import Backend, EvalJob
from agents.eval.results import EPISODE_COLUMNS, EvalResult
from agents.eval.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CONFIDENCE, bootstrap, wilson
from agents.eval.summary import EPISODE_SCORES
from agents.eval.sweep import cell_scenario
from two_link_env.metrics import METRIC_NAMES
from two_link_env.scenarios import Scenario

DEFAULT_POLICIES: Final = ("mpc", "mpc-of", "ctc", "adaptive", "smc-st", "ppo-robust")
"""The study's policies: the model-based controllers and the robust agent."""
DEFAULT_MASS_SCALES: Final = (
    0.5, 0.625, 0.75, 0.875, 1.0, 1.125, 1.25, 1.375, 1.5, 1.625, 1.75, 1.875, 2.0, 2.25, 2.5,
    2.75, 3.0, 3.5, 4.0,
)  # fmt: skip
"""Payload axis: factors on both plant masses (the model's are 1), finer near the nominal."""
DEFAULT_COULOMB: Final = (
    0.0, 0.125, 0.25, 0.375, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0,
)  # fmt: skip
"""Unmodelled Coulomb friction axis (N·m on both joints)."""

AXES: Final = ("mass_scale", "coulomb")
"""The model-error axes, by their grid column."""
AXIS_NOMINAL: Final = {"mass_scale": 1.0, "coulomb": 0.0}
"""Where each axis meets the nominal plant."""
AXIS_LABELS: Final = {
    "mass_scale": "plant mass scale (× the model's)",
    "coulomb": "unmodelled Coulomb friction (N·m per joint)",
}
METRICS: Final = ("success", "iae")
"""What the break-even compares: the success rate, and the mean IAE over both joints."""
METRIC_LABELS: Final = {"success": "success rate (%)", "iae": "IAE, both joints (rad·s)"}

GRID_COLUMNS: Final = ("mass_scale", "coulomb")

Metric = Literal["success", "iae"]
StudyResults = dict[tuple[str, float, float], EvalResult]
"""Results keyed ``(policy, mass_scale, coulomb)``."""


# -- the cells and the run ---------------------------------------------------------------------


def _axis_values(axis: str, name: str, values: Sequence[float]) -> tuple[float, ...]:
    """The grid of ``axis`` (given as ``name``): sorted, each once, with the nominal value."""
    out = sorted({float(v) for v in values})
    if not out:
        raise ValueError(f"{name} needs at least one value")
    nominal = AXIS_NOMINAL[axis]
    if nominal not in out:
        raise ValueError(f"{name} must include the nominal plant's {nominal:g}, got {out}")
    if len(out) < 2:
        raise ValueError(f"{name} needs a value besides the nominal {nominal:g}, got {out}")
    return tuple(out)


def study_cells(
    base: Scenario, mass_scales: Sequence[float], coulombs: Sequence[float]
) -> list[tuple[float, float, Scenario]]:
    """``(mass_scale, coulomb, scenario)`` of every cell of the study.

    The payload axis (no unmodelled friction), then the friction axis (nominal masses) without
    the nominal cell, which the two share.

    Raises:
        ValueError: For an axis without the nominal value (1 and 0) or with nothing else, or a
            value out of range (a mass scale <= 0, a negative friction).
    """
    scales = _axis_values("mass_scale", "mass scales", mass_scales)
    frictions = _axis_values("coulomb", "Coulomb frictions", coulombs)
    cells = [(m, 0.0) for m in scales] + [(1.0, c) for c in frictions if c != 0.0]
    return [(m, c, cell_scenario(base, m, 0.0, 1.0, coulomb=c)) for m, c in cells]


def run_study(
    policies: Sequence[PolicySpec],
    base: Scenario,
    mass_scales: Sequence[float] = DEFAULT_MASS_SCALES,
    coulombs: Sequence[float] = DEFAULT_COULOMB,
    *,
    episodes: int | None = None,
    seed: int | None = None,
    dt: float | None = None,
    on_progress: Callable[[int], None] | None = None,
    backend: Backend | None = None,
) -> StudyResults:
    """Evaluate every policy in every cell of :func:`study_cells` (same seeds everywhere).

    ``backend`` runs the evaluations (default: in this process); every backend gives the same
    results. ``episodes=None`` keeps the base scenario's own count.
    """
    base = base.with_overrides(episodes=episodes, seed=seed, dt=dt)
    cells = study_cells(base, mass_scales, coulombs)
    jobs = [EvalJob(p, tuple(c for _, _, c in cells), "none") for p in policies]
    out: StudyResults = {}
    for results in (backend or LocalBackend()).run(jobs, on_progress):
        for (m, c, _), r in zip(cells, results, strict=True):
            out[(r.policy, m, c)] = r
    return out


def study_episodes(
    policies: Sequence[Any], mass_scales: Sequence[float], coulombs: Sequence[float], n: int
) -> int:
    """Episodes :func:`run_study` runs (for a progress bar)."""
    cells = len(set(mass_scales) | {1.0}) + len(set(coulombs) - {0.0})
    return len(policies) * cells * n


def policies_of(results: StudyResults) -> list[str]:
    """The policies of ``results``, in the order they were run."""
    return list(dict.fromkeys(p for p, _, _ in results))


def axis_path(results: StudyResults, axis: str) -> tuple[float, ...]:
    """The values of ``axis`` in ``results`` (the other axis at its nominal value), sorted."""
    k = AXES.index(axis)
    other = AXIS_NOMINAL[AXES[1 - k]]
    cells = [(m, c) for _, m, c in results]
    return tuple(sorted({cell[k] for cell in cells if cell[1 - k] == other}))


def _key(policy: str, axis: str, value: float) -> tuple[str, float, float]:
    return (policy, value, 0.0) if axis == "mass_scale" else (policy, 1.0, value)


def episode_scores(result: EvalResult, metric: Metric) -> NDArray[np.float64]:
    """Per episode: 1.0/0.0 for ``success``, the IAE over both joints for ``iae``."""
    if metric == "success":
        return result.success().astype(np.float64)
    return np.asarray(EPISODE_SCORES["iae"](result), dtype=np.float64)


# -- the break-even ----------------------------------------------------------------------------


def break_even_distances(advantage: NDArray[np.float64], distance: NDArray[np.float64]) -> Any:
    """Distance from the nominal plant at which the advantage first turns positive, per row.

    Args:
        advantage: ``(..., K)``: the learner's advantage at ``K`` grid points along one side of
            an axis, the nominal plant first.
        distance: ``(K,)``: their distances from the nominal plant, increasing from 0.

    Returns:
        ``(...)``: 0 where the learner is better at the nominal plant, ``inf`` where it is
        never better within the grid, else a point between the last grid point with
        ``advantage <= 0`` and the first with ``advantage > 0``: the zero of the linear
        interpolant where the learner is worse at the former, the middle of the two where they
        tie there (two success rates of 100 %: the switch lies somewhere between).
    """
    a = np.asarray(advantage, dtype=np.float64)
    positive = a > 0.0
    found = positive.any(axis=-1)
    first = np.argmax(positive, axis=-1)
    before = np.maximum(first - 1, 0)
    a0 = np.take_along_axis(a, before[..., None], axis=-1)[..., 0]
    a1 = np.take_along_axis(a, first[..., None], axis=-1)[..., 0]
    d0, d1 = distance[before], distance[first]
    with np.errstate(divide="ignore", invalid="ignore"):  # rows without a crossing
        weight = np.where(a0 < 0.0, -a0 / (a1 - a0), 0.5)
        crossing = d0 + (d1 - d0) * weight
    return np.where(~found, math.inf, np.where(first == 0, 0.0, crossing))


@dataclass(frozen=True)
class Crossing:
    """The break-even of one learner against one controller on one side of one axis.

    Attributes:
        learner: The learned policy.
        controller: The model-based policy.
        axis: ``"mass_scale"`` or ``"coulomb"``.
        side: ``"lighter"``, ``"heavier"`` or ``"more friction"``.
        metric: ``"success"`` or ``"iae"``.
        status: ``"break-even"``, ``"learner better at the nominal plant"`` or
            ``"not within the grid"``.
        value: The break-even model error ``e*`` (the nominal value when the learner is better
            there, ``nan`` when not within the grid).
        low: The 95 % interval's lower end (``nan``: past the grid, on the lighter side).
        high: Its upper end (``nan``: past the grid, on the heavier or more-friction side).
        grid_low: The lower of the two grid points between which the advantage turns positive
            (``nan`` without a break-even): the resolution of ``e*``.
        grid_high: The upper one.
        crossed_share: Share of bootstrap resamples with a break-even inside the grid.
        nominal_share: Share of resamples in which the learner is better at the nominal plant.
        grid_end: The grid's last value on this side.
    """

    learner: str
    controller: str
    axis: str
    side: str
    metric: str
    status: str
    value: float
    low: float
    high: float
    grid_low: float
    grid_high: float
    crossed_share: float
    nominal_share: float
    grid_end: float

    def describe(self) -> str:
        """One sentence: where the learner overtakes the controller, with the interval."""
        what = "succeeds more often than" if self.metric == "success" else "has a lower IAE than"
        unit = "×" if self.axis == "mass_scale" else " N·m"
        where = "a payload" if self.axis == "mass_scale" else "an unmodelled Coulomb friction"
        pair = f"{self.learner} {what} {self.controller}"
        if self.status == "learner better at the nominal plant":
            return f"{pair} already on the nominal plant ({self.nominal_share:.0%} of resamples)"
        lighter = self.side == "lighter"
        if self.status == "not within the grid":
            return (
                f"{self.learner} never {what} {self.controller} {'down' if lighter else 'up'} "
                f"to {self.grid_end:g}{unit} ({self.side}; a break-even inside the grid in "
                f"{self.crossed_share:.0%} of resamples)"
            )
        beyond = f"{'<' if lighter else '>'} {self.grid_end:g}{unit}"
        low = beyond if math.isnan(self.low) else f"{self.low:.3g}{unit}"
        high = beyond if math.isnan(self.high) else f"{self.high:.3g}{unit}"
        return (
            f"{pair} from {where} of {self.value:.3g}{unit} [{low}, {high}] ({self.side}; it "
            f"turns between the grid's {self.grid_low:g} and {self.grid_high:g}{unit})"
        )


def _sides(axis: str, path: tuple[float, ...]) -> list[tuple[str, list[int]]]:
    """``(side, indices into path from the nominal plant outward)`` of every side with data."""
    k0 = path.index(AXIS_NOMINAL[axis])
    out = []
    if k0 > 0:
        out.append(("lighter", list(range(k0, -1, -1))))
    if k0 < len(path) - 1:
        out.append(("heavier" if axis == "mass_scale" else "more friction",
                    list(range(k0, len(path)))))  # fmt: skip
    return out


def crossings(
    results: StudyResults,
    learners: Sequence[str],
    controllers: Sequence[str],
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> list[Crossing]:
    """The break-even of every learner against every controller, axis, side and metric.

    Raises:
        ValueError: If a policy is missing from ``results``, or cells differ in their seeds.
    """
    known = policies_of(results)
    missing = [p for p in (*learners, *controllers) if p not in known]
    if missing:
        raise ValueError(f"policies {missing} are not in the results; there: {known}")
    out: list[Crossing] = []
    for axis in AXES:
        path = axis_path(results, axis)
        if len(path) < 2:
            continue
        cells = {p: [results[_key(p, axis, v)] for v in path] for p in known}
        seeds = cells[known[0]][0].seeds
        for rs in cells.values():
            for r in rs:
                if not np.array_equal(r.seeds, seeds):
                    raise ValueError("every policy and cell must share the episode seeds")
        n = seeds.size
        rng = np.random.default_rng(seed)
        draws = rng.integers(0, n, (resamples, n))
        for side, order in _sides(axis, path):
            values = np.array([path[i] for i in order])
            distance = np.abs(values - AXIS_NOMINAL[axis])
            for metric in METRICS:
                sign = 1.0 if metric == "success" else -1.0
                scores = {
                    p: np.stack([episode_scores(cells[p][i], metric) for i in order])
                    for p in (*learners, *controllers)
                }
                for learner in learners:
                    for controller in controllers:
                        diff = sign * (scores[learner] - scores[controller])  # (K, n)
                        advantage = diff.mean(axis=1)
                        point = break_even_distances(advantage, distance)
                        boot = break_even_distances(diff[:, draws].mean(axis=2).T, distance)
                        names = (learner, controller, axis, side, metric)
                        out.append(_crossing(names, float(point), boot, values, advantage))
    return out


def _crossing(
    names: tuple[str, str, str, str, str],
    point: float,
    boot: NDArray[np.float64],
    values: NDArray[np.float64],
    advantage: NDArray[np.float64],
) -> Crossing:
    """A :class:`Crossing` from the point estimate and the bootstrap's break-even distances.

    ``names`` is ``(learner, controller, axis, side, metric)``, ``values`` the grid from the
    nominal plant outward and ``advantage`` the learner's advantage there.
    """
    learner, controller, axis, side, metric = names
    direction = 1.0 if side != "lighter" else -1.0
    nominal = AXIS_NOMINAL[axis]

    def at(d: float) -> float:
        return math.nan if math.isinf(d) else nominal + direction * d

    alpha = (1.0 - CONFIDENCE) / 2.0
    ends = np.quantile(boot, [alpha, 1.0 - alpha], method="inverted_cdf")
    near, far = at(float(ends[0])), at(float(ends[1]))
    low, high = (far, near) if side == "lighter" else (near, far)
    status = (
        "not within the grid"
        if math.isinf(point)
        else "learner better at the nominal plant"
        if point == 0.0
        else "break-even"
    )
    grid_low = grid_high = math.nan
    if status == "break-even":
        j = int(np.argmax(advantage > 0.0))
        grid_low, grid_high = sorted((float(values[j - 1]), float(values[j])))
    return Crossing(
        learner=learner,
        controller=controller,
        axis=axis,
        side=side,
        metric=metric,
        status=status,
        value=at(point),
        low=low,
        high=high,
        grid_low=grid_low,
        grid_high=grid_high,
        crossed_share=float(np.mean(np.isfinite(boot) & (boot > 0.0))),
        nominal_share=float(np.mean(boot == 0.0)),
        grid_end=float(values[-1]),
    )


# -- curves, tables and the figure -------------------------------------------------------------


def curves(results: StudyResults) -> list[dict[str, Any]]:
    """Per policy and cell: the success rate (Wilson interval) and mean IAE (bootstrap)."""
    rows = []
    for (policy, m, c), r in results.items():
        ok = int(r.success().sum())
        rate = wilson(ok, r.episodes)
        iae = bootstrap(episode_scores(r, "iae"))
        rows.append({
            "policy": policy, "mass_scale": m, "coulomb": c, "episodes": r.episodes,
            "success": rate.value, "success_low": rate.low, "success_high": rate.high,
            "iae": iae.value, "iae_low": iae.low, "iae_high": iae.high,
        })  # fmt: skip
    return rows


CURVE_COLUMNS: Final = (
    "policy", "mass_scale", "coulomb", "episodes", "success", "success_low", "success_high",
    "iae", "iae_low", "iae_high",
)  # fmt: skip
CROSSING_COLUMNS: Final = tuple(Crossing.__dataclass_fields__)


CROSSINGS_FILE: Final = "crossings.json"
"""The study's summary in its output folder (``two-link-arm break-even`` writes it)."""
FIGURE_FILE: Final = "figures/breakeven.png"
"""The study's figure in its output folder."""


@dataclass(frozen=True)
class StudyRecord:
    """A finished study, read back from its output folder (:func:`load_study`).

    Attributes:
        scenario: The base scenario's name.
        episodes_per_cell: Episodes per cell.
        learners: The learned policies.
        controllers: The model-based ones.
        mass_scales: The payload axis.
        coulomb: The friction axis (N·m).
        crossings: Every break-even.
        figure: The figure's file, ``None`` if the study drew none.
    """

    scenario: str
    episodes_per_cell: int
    learners: tuple[str, ...]
    controllers: tuple[str, ...]
    mass_scales: tuple[float, ...]
    coulomb: tuple[float, ...]
    crossings: tuple[Crossing, ...]
    figure: Path | None


def study_summary(
    base: Scenario,
    episodes: int,
    learners: Sequence[str],
    controllers: Sequence[str],
    results: StudyResults,
    found: Sequence[Crossing],
    figure: bool,
) -> dict[str, Any]:
    """What :data:`CROSSINGS_FILE` holds (plain data; :func:`load_study` reads it back)."""
    return {
        "scenario": base.name,
        "episodes_per_cell": episodes,
        "learners": list(learners),
        "controllers": list(controllers),
        "mass_scales": list(axis_path(results, "mass_scale")),
        "coulomb": list(axis_path(results, "coulomb")),
        "figure": FIGURE_FILE if figure else None,
        "crossings": [{**asdict(c), "text": c.describe()} for c in found],
    }


def _number(value: Any) -> float:
    """A number of the summary; ``null`` (JSON's stand-in for NaN) is NaN."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"expected a number or null, got {value!r}")
    return float(value)


def _crossing_from_data(c: dict[str, Any]) -> Crossing:
    """A :class:`Crossing` from its entry in :data:`CROSSINGS_FILE`."""
    return Crossing(
        learner=str(c["learner"]),
        controller=str(c["controller"]),
        axis=str(c["axis"]),
        side=str(c["side"]),
        metric=str(c["metric"]),
        status=str(c["status"]),
        value=_number(c["value"]),
        low=_number(c["low"]),
        high=_number(c["high"]),
        grid_low=_number(c["grid_low"]),
        grid_high=_number(c["grid_high"]),
        crossed_share=_number(c["crossed_share"]),
        nominal_share=_number(c["nominal_share"]),
        grid_end=_number(c["grid_end"]),
    )


def load_study(folder: str | Path) -> StudyRecord:
    """Read a study's output folder (its :data:`CROSSINGS_FILE`, JSON only).

    Raises:
        ValueError: If the folder holds no study, or its file is malformed (one line, naming
            the file and what is wrong).
    """
    path = Path(folder) / CROSSINGS_FILE
    if not path.is_file():
        raise ValueError(f"{folder} holds no break-even study ({CROSSINGS_FILE} is missing)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        found = tuple(_crossing_from_data(c) for c in data["crossings"])
        figure = data["figure"]
        record = StudyRecord(
            scenario=str(data["scenario"]),
            episodes_per_cell=int(data["episodes_per_cell"]),
            learners=tuple(map(str, data["learners"])),
            controllers=tuple(map(str, data["controllers"])),
            mass_scales=tuple(map(float, data["mass_scales"])),
            coulomb=tuple(map(float, data["coulomb"])),
            crossings=found,
            figure=None if figure is None else Path(folder) / str(figure),
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(
            f"{path}: not a break-even summary ({type(exc).__name__}: {exc})"
        ) from None
    if record.figure is not None and not record.figure.is_file():
        raise ValueError(f"{path}: its figure {record.figure} is missing")
    return record


def crossing_rows(found: Sequence[Crossing]) -> list[list[Any]]:
    """Rows of :data:`CROSSING_COLUMNS`."""
    return [list(asdict(c).values()) for c in found]


def tidy_header() -> list[str]:
    """Columns of :func:`tidy_rows`."""
    return ["policy", *GRID_COLUMNS, *EPISODE_COLUMNS, *METRIC_NAMES]


def tidy_rows(results: StudyResults) -> list[list[Any]]:
    """One row per policy, cell, episode and joint."""
    rows: list[list[Any]] = []
    for (policy, m, c), r in results.items():
        rows.extend([policy, m, c, *row] for row in r.rows())
    return rows


def _series(
    table: list[dict[str, Any]], policy: str, axis: str, values: Sequence[float], metric: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(value, low, high)`` of ``metric`` for ``policy`` at ``values`` of ``axis``."""
    index = {(t["policy"], t["mass_scale"], t["coulomb"]): t for t in table}
    rows = [index[_key(policy, axis, v)] for v in values]
    return tuple(  # type: ignore[return-value]
        np.array([t[f"{metric}{end}"] for t in rows], dtype=np.float64)
        for end in ("", "_low", "_high")
    )


def plot_study(results: StudyResults, found: Sequence[Crossing], path: Path, *, title: str) -> Path:
    """Success and IAE against each axis of model error, and the break-even points.

    Columns: the payload axis, the friction axis. Rows: the success rate (Wilson bands), the
    mean IAE (bootstrap bands, log scale), learned policies dashed; then the break-even of each
    learner against each controller on that axis, success (filled diamond) and IAE (open
    square) with their 95 % intervals (an arrow where an interval reaches past the grid), a
    cross at the nominal plant where the learner is better already there, and a faint triangle
    at the grid's end where it is never better within the grid.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    table = curves(results)
    policies = policies_of(results)
    colours = {p: f"C{i % 10}" for i, p in enumerate(policies)}
    learners = list(dict.fromkeys(c.learner for c in found))
    pairs = list(dict.fromkeys((c.learner, c.controller) for c in found))
    # Constrained layout keeps the pairs' labels and a legend of any length inside the figure.
    fig = Figure(figsize=(13, 8.5 + 0.25 * len(pairs)), layout="constrained")
    axes = fig.subplots(3, 2, squeeze=False, height_ratios=[1.0, 1.0, 0.2 + 0.12 * len(pairs)])
    for col, axis in enumerate(AXES):
        values = axis_path(results, axis)
        for row, metric in enumerate(METRICS):
            ax = axes[row][col]
            scale = 100.0 if metric == "success" else 1.0
            for p in policies:
                y, lo, hi = (v * scale for v in _series(table, p, axis, values, metric))
                ax.plot(values, y, "--" if p in learners else "-", marker="o", ms=3.5, lw=1.6,
                        color=colours[p], label=p)  # fmt: skip
                ax.fill_between(values, lo, hi, color=colours[p], alpha=0.12, lw=0)
            if metric == "iae":
                ax.set_yscale("log")
                ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
                ax.yaxis.set_minor_formatter(FuncFormatter(_two_and_five))
            ax.axvline(AXIS_NOMINAL[axis], color="0.6", lw=0.8, ls=":")
            ax.set_ylabel(METRIC_LABELS[metric])
            ax.grid(True, lw=0.3)
            ax.set_xlim(values[0] - 0.03 * (values[-1] - values[0]),
                        values[-1] + 0.03 * (values[-1] - values[0]))  # fmt: skip
        _plot_break_evens(axes[2][col], [c for c in found if c.axis == axis], pairs, colours,
                          (values[0], values[-1]), AXIS_NOMINAL[axis])  # fmt: skip
        if col == 1:
            axes[2][col].set_yticklabels([])
        axes[2][col].set_xlim(axes[0][col].get_xlim())
        axes[2][col].set_xlabel(AXIS_LABELS[axis])
        axes[0][col].set_title("payload" if axis == "mass_scale" else "unmodelled friction")
    handles = axes[0][0].get_legend_handles_labels()[0]
    handles += [
        Line2D([], [], ls="", marker="D", color="0.3", label="break-even, success"),
        Line2D([], [], ls="", marker="s", mfc="none", color="0.3", label="break-even, IAE"),
        Line2D([], [], ls="", marker="X", color="0.3", label="learner better at nominal"),
        Line2D([], [], ls="", marker=">", color="0.3", alpha=0.35, label="never in the grid"),
        Line2D([], [], lw=2.4, color="0.3", label="95 % interval"),
        Line2D([], [], lw=0.8, color="0.3", marker="|", label="grid points around it"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=6, frameon=False)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def _two_and_five(value: float, _position: Any) -> str:
    """A log axis' minor tick label, only at 2 and 5 times a power of ten."""
    if value <= 0.0:
        return ""
    mantissa = value / 10.0 ** math.floor(math.log10(value))
    return f"{value:g}" if round(mantissa, 6) in (2.0, 5.0) else ""


def _plot_break_evens(
    ax: Any,
    found: Sequence[Crossing],
    pairs: Sequence[tuple[str, str]],
    colours: dict[str, str],
    ends: tuple[float, float],
    nominal: float,
) -> None:
    """The break-even row of :func:`plot_study` for one axis: one line per learner-controller."""
    offsets = {"success": 0.15, "iae": -0.15}
    for c in found:
        y = len(pairs) - 1 - pairs.index((c.learner, c.controller)) + offsets[c.metric]
        colour = colours[c.controller]
        filled = c.metric == "success"
        marker = "D" if filled else "s"
        face = colour if filled else "white"
        tip = ends[0] if c.side == "lighter" else ends[1]
        if c.status == "learner better at the nominal plant":
            ax.plot([c.value], [y], marker="X", ms=8, color=colour, ls="")
        elif c.status == "not within the grid":
            ax.plot([tip], [y], marker="<" if c.side == "lighter" else ">", ms=6, color=colour,
                    alpha=0.35, ls="")  # fmt: skip
        else:
            low = tip if math.isnan(c.low) else c.low
            high = tip if math.isnan(c.high) else c.high
            ax.plot([low, high], [y, y], color=colour, lw=2.4, alpha=0.8, solid_capstyle="butt")
            grid = [[c.value - c.grid_low], [c.grid_high - c.value]]
            ax.errorbar([c.value], [y], xerr=grid, color=colour, lw=0.8, capsize=3, ls="")
            if math.isnan(c.low) or math.isnan(c.high):
                arrow = {"arrowstyle": "->", "color": colour, "lw": 1.2}
                ax.annotate("", xy=(tip, y), xytext=(c.value, y), arrowprops=arrow)
            ax.plot([c.value], [y], marker=marker, ms=7, mfc=face, mec=colour, mew=1.4, ls="")
    single = len({lrn for lrn, _ in pairs}) == 1
    names = [ctl if single else f"{lrn} vs {ctl}" for lrn, ctl in reversed(pairs)]
    ax.set_yticks(range(len(pairs)), names)
    if single:
        ax.set_ylabel(f"break-even of\n{pairs[0][0]} against")
    ax.set_ylim(-0.6, len(pairs) - 0.4)
    ax.axvline(nominal, color="0.6", lw=0.8, ls=":")
    ax.grid(True, axis="x", lw=0.3)
