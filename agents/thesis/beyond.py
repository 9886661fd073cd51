"""Beyond the thesis: its two questions answered by adaptive and super-twisting control.

The thesis asks whether sliding mode survives a heavier payload (with the controller's model left
at 1 kg no fixed-gain controller settles the 10 kg arm) and whether its chattering can be
removed (the boundary layer does so only when ``K·dt/Φ <= 1``). :func:`run` evaluates the
standard answers next to the thesis's controllers; :data:`BEYOND_CLAIMS` states each target with
its criterion, as data, and :func:`claims` gives each the verdict computed from the numbers;
:func:`write_section` writes the report section and its figures (the adaptive controller's
parameter estimates over the 10 kg move, the torques of ``smc``, ``smc-bl`` and ``smc-st``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

from agents.eval.breakeven import StudyRecord
from agents.eval.compare import per_joint_table, run_compare
from agents.eval.engine import evaluate
from agents.eval.figures import plot_overlay
from agents.eval.results import EvalResult, Results
from agents.eval.stats import wilson
from agents.eval.tables import markdown_table, number
from agents.io import atomic_write_bytes
from baselines.adaptive import N_PARAMETERS, PARAMETER_NAMES, parameters
from two_link_env.scenarios import BUILTIN_SCENARIOS

POLICIES: Final = ("pid", "smc", "smc-bl", "ctc", "adaptive", "smc-st")
SCENARIOS: Final = ("thesis-nominal", "thesis-heavy", "thesis-disturbance")
RANDOM_MASSES_EPISODES: Final = 200

IAE_TOLERANCE: Final = 0.10
""""Matches"/"within": IAE within ±10 % of the reference controller's, per joint."""
TV_FACTOR: Final = 2.0
"""``smc-st``'s torque variation may be at most this multiple of ``smc-bl``'s."""
SUCCESS_TARGET: Final = 0.95


@dataclass
class Beyond:
    """Results of the section: the thesis scenarios, random masses, and the estimates."""

    results: Results
    masses: dict[str, EvalResult]
    heavy_adaptive: EvalResult


def run(on_progress: Callable[[int], None] | None = None) -> Beyond:
    """Evaluate :data:`POLICIES` on :data:`SCENARIOS` and ``random-masses``."""
    scenarios = [BUILTIN_SCENARIOS[s] for s in SCENARIOS]
    results = run_compare(list(POLICIES), scenarios, on_progress=on_progress)
    masses = {
        p: evaluate(
            p,
            BUILTIN_SCENARIOS["random-masses"],
            RANDOM_MASSES_EPISODES,
            trajectories="none",
            on_progress=on_progress,
        )
        for p in ("pid", "smc-bl", "ctc", "adaptive", "smc-st")
    }
    heavy = evaluate("adaptive", BUILTIN_SCENARIOS["thesis-heavy"], record_state=True)
    return Beyond(results, masses, heavy)


def episodes() -> int:
    """Episodes :func:`run` runs (for a progress bar)."""
    n = len(POLICIES) * sum(BUILTIN_SCENARIOS[s].episodes for s in SCENARIOS)
    return n + 5 * RANDOM_MASSES_EPISODES + 1


def _m(r: EvalResult, metric: str, j: int) -> float:
    return r.mean(metric, j)


def _pair(values: list[float], unit: str = "") -> str:
    u = f" {unit}" if unit else ""
    return "(" + ", ".join(number(v) for v in values) + ")" + u


@dataclass(frozen=True)
class OnlyAdaptiveHolds:
    """``adaptive`` reaches and holds the target on ``scenario``; no fixed-gain policy does."""

    target: str
    scenario: str
    criterion: str

    def evaluate(self, b: Beyond) -> list[str]:
        """The row ``target, numbers, criterion, verdict``."""
        runs = {p: b.results[(p, self.scenario)] for p in POLICIES}
        fixed = [p for p in POLICIES if p != "adaptive"]
        ok = runs["adaptive"].success_rate() == 1.0 and not any(
            runs[p].success_rate() for p in fixed
        )
        numbers = "tail error (rad) " + "; ".join(
            f"{p} {_pair([_m(runs[p], 'tail_error', j) for j in (1, 2)])}" for p in POLICIES
        )
        return [self.target, numbers, self.criterion, "holds" if ok else "does not hold"]


@dataclass(frozen=True)
class SucceedsOften:
    """``policy`` succeeds on at least ``rate`` of the random-masses episodes."""

    policy: str
    rate: float

    def evaluate(self, b: Beyond) -> list[str]:
        """The row ``target, numbers, criterion, verdict``."""
        m = b.masses[self.policy]
        k = int(m.success().sum())
        w = wilson(k, m.episodes)
        others = ", ".join(
            f"{p} {b.masses[p].success_rate():.0%}" for p in b.masses if p != self.policy
        )
        return [
            f"{self.policy} succeeds on >= {self.rate:.0%} of random-masses episodes",
            f"{k}/{m.episodes} ({w.value:.1%}, 95 % CI [{w.low:.1%}, {w.high:.1%}]); {others}",
            f"success rate >= {self.rate:.0%} over {m.episodes} episodes",
            "holds" if w.value >= self.rate else "does not hold",
        ]


@dataclass(frozen=True)
class Ratio:
    """Per joint, ``metric`` of ``policy`` over ``reference``'s on ``scenario``.

    ``within``: the ratio within ``IAE_TOLERANCE`` of 1; ``factor``: at most ``TV_FACTOR``.
    """

    target: str
    policy: str
    reference: str
    scenario: str
    metric: str
    rule: Literal["within", "factor"]

    def evaluate(self, b: Beyond) -> list[str]:
        """The row ``target, numbers, criterion, verdict``."""
        a, ref, metric = self.policy, self.reference, self.metric
        ra = [_m(b.results[(a, self.scenario)], metric, j) for j in (1, 2)]
        rr = [_m(b.results[(ref, self.scenario)], metric, j) for j in (1, 2)]
        ratio = [x / y for x, y in zip(ra, rr, strict=True)]
        if self.rule == "within":
            ok = [abs(r - 1.0) <= IAE_TOLERANCE for r in ratio]
            better = all(r < 1.0 for r in ratio)
            verdict = (
                "holds"
                if all(ok)
                else f"does not hold: {a} is {100 * (1 - max(ratio)):.0f}-"
                f"{100 * (1 - min(ratio)):.0f} % lower (better)"
                if better
                else "does not hold"
            )
            criterion = f"|{metric} {a} / {metric} {ref} - 1| <= {IAE_TOLERANCE:.0%} per joint"
        else:
            ok = [r <= TV_FACTOR for r in ratio]
            verdict = (
                "holds"
                if all(ok)
                else f"holds only on joint {ok.index(True) + 1}"
                if any(ok)
                else "does not hold"
            )
            criterion = f"{metric} {a} <= {TV_FACTOR:g} x {ref}'s, per joint"
        numbers = f"{a} {_pair(ra)}, {ref} {_pair(rr)}, ratio {_pair(ratio)}"
        return [self.target, numbers, criterion, verdict]


@dataclass(frozen=True)
class SmallerTailError:
    """Per joint, ``policy``'s largest error over the tail below ``reference``'s on ``scenario``."""

    target: str
    policy: str
    reference: str
    scenario: str

    def evaluate(self, b: Beyond) -> list[str]:
        """The row ``target, numbers, criterion, verdict``."""
        runs = [b.results[(p, self.scenario)] for p in (self.policy, self.reference)]
        tails = [[_m(r, "tail_error", j) for j in (1, 2)] for r in runs]
        better = [a < b for a, b in zip(*tails, strict=True)]
        return [
            self.target,
            f"tail error (rad): {self.policy} {_pair(tails[0])}, {self.reference} "
            f"{_pair(tails[1])}",
            f"largest |e| over the last 10 % lower for {self.policy}, per joint",
            "holds"
            if all(better)
            else f"holds only on joint {better.index(True) + 1}"
            if any(better)
            else "does not hold",
        ]


BEYOND_CLAIMS: Final[
    tuple[OnlyAdaptiveHolds | SucceedsOften | Ratio | SmallerTailError, ...]
] = (
    OnlyAdaptiveHolds(
        "adaptive reaches and holds the 10 kg target with its model at 1 kg, where every "
        "fixed-gain controller fails",
        "thesis-heavy",
        "adaptive within 0.02 rad over the last 10 % on both joints; the others not",
    ),
    SucceedsOften("adaptive", SUCCESS_TARGET),
    Ratio(
        "adaptive matches ctc on the nominal arm", "adaptive", "ctc", "thesis-nominal", "iae",
        "within",
    ),
    Ratio(
        "smc-st's torque is about as smooth as smc-bl's at dt = 0.01 s (no boundary layer)",
        "smc-st", "smc-bl", "thesis-nominal", "torque_variation", "factor",
    ),
    Ratio("smc-st tracks like smc", "smc-st", "smc", "thesis-nominal", "iae", "within"),
    SmallerTailError(
        "smc-st rejects the 2 N·m, 1 Hz disturbance better than smc-bl (smaller tail error)",
        "smc-st", "smc-bl", "thesis-disturbance",
    ),
)  # fmt: skip
"""The section's targets, each with its criterion (the table of the report's section)."""


def claims(b: Beyond) -> list[list[str]]:
    """Rows ``target, numbers, criterion, verdict`` of the section's claims table."""
    return [claim.evaluate(b) for claim in BEYOND_CLAIMS]


CLAIM_HEADER: Final = ["target", "numbers", "criterion", "verdict"]


def plot_estimates(result: EvalResult, path: Path) -> Path:
    """The adaptive controller's five parameter estimates over the episode, against the plant's."""
    from matplotlib.figure import Figure

    tr = result.trajectory(0)
    policy_state = tr.policy_state
    if policy_state is None:
        raise ValueError("the trajectory holds no policy state (evaluate with record_state=True)")
    if result.scenario.nominal is None:  # a Scenario always sets it; for the type checker
        raise ValueError("the scenario has no nominal model")
    nominal = parameters(result.scenario.nominal)
    truth = parameters(tr.params)
    # the memory's first columns are the estimates' offset from the nominal model
    estimates = nominal + policy_state[:, :N_PARAMETERS]
    fig = Figure(figsize=(12, 5.4))
    axes = fig.subplots(2, 3).ravel()
    fig.subplots_adjust(left=0.07, right=0.98, top=0.88, bottom=0.1, wspace=0.3, hspace=0.4)
    for i, name in enumerate(PARAMETER_NAMES):
        ax = axes[i]
        ax.plot(tr.t, estimates[:, i], lw=1.3, label="estimate â")
        ax.axhline(truth[i], color="k", ls="--", lw=1.0, label="plant (10 kg)")
        ax.axhline(nominal[i], color="0.5", ls=":", lw=1.0, label="model (1 kg)")
        ax.set_title(name)
        ax.set_xlabel("t (s)")
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize="small")
    e = tr.error
    axes[5].plot(tr.t, e[:, 0], lw=1.2, label="joint 1")
    axes[5].plot(tr.t, e[:, 1], lw=1.2, ls="--", label="joint 2")
    axes[5].set_title("tracking error e = q - qd (rad)")
    axes[5].set_xlabel("t (s)")
    axes[5].grid(True, lw=0.3)
    axes[5].legend(fontsize="small")
    fig.suptitle(
        "adaptive on thesis-heavy: plant 10 kg, model 1 kg; estimates of the five parameters"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


BREAK_EVEN_FIGURE: Final = "beyond_breakeven.png"
"""The break-even study's figure in the report's ``figures/``."""


def break_even_section(study: StudyRecord | None, figures: Path) -> str:
    """The subsection on where learning overtakes a model (Markdown; the figure copied).

    ``study`` is a finished ``two-link-arm break-even`` run (:func:`load_study`); without one
    the subsection says how to make it.
    """
    md = [
        "### Where learning overtakes a model",
        "",
        "Koryakovskiy et al. (*Benchmarking model-free and model-based optimal control*, 2017) "
        "found that NMPC beats model-free RL with an exact model and loses to it past a "
        "break-even amount of model error. On the arm the model error is a payload (both plant "
        "masses scaled, the controllers' model left at the nominal) or Coulomb friction the "
        "model does not have; the break-even of a learner against a controller is the first "
        "model error, walking away from the nominal plant, at which the learner's success rate "
        "(or mean IAE) beats the controller's (linear interpolation between grid points), with "
        "a 95 % paired bootstrap interval over episodes (`agents.eval.breakeven`).",
        "",
    ]
    if study is None:
        md += [
            "Not part of this run: `two-link-arm break-even --out runs/breakeven` runs the "
            "study (minutes), then `two-link-arm reproduce --break-even runs/breakeven` puts it "
            "here.",
            "",
        ]
        return "\n".join(md)
    md += [
        f"{', '.join(study.learners)} against {', '.join(study.controllers)} on "
        f"`{study.scenario}`, {study.episodes_per_cell} episodes per point with the same seeds; "
        f"payload × {', '.join(f'{v:g}' for v in study.mass_scales)}, unmodelled Coulomb "
        f"friction {', '.join(f'{v:g}' for v in study.coulomb)} N·m.",
        "",
    ]
    if study.figure is not None:
        atomic_write_bytes(figures / BREAK_EVEN_FIGURE, study.figure.read_bytes())
        md += [f"![break-even](figures/{BREAK_EVEN_FIGURE})", ""]
    rows = [
        [f"{c.learner} vs {c.controller}", f"{c.axis} ({c.side})", c.metric, c.status,
         c.describe(), f"{c.crossed_share:.0%}"]
        for c in study.crossings
    ]  # fmt: skip
    header = ["pair", "model error", "metric", "status", "what", "break-even inside the grid"]
    md += [markdown_table(header, rows)]
    return "\n".join(md)


def write_section(
    b: Beyond, figures: Path, study: StudyRecord | None = None
) -> tuple[str, list[list[str]]]:
    """The section's Markdown (figures written into ``figures``) and its claims rows.

    ``study``: a finished break-even study for its subsection (:func:`break_even_section`).
    """
    rows = claims(b)
    plot_estimates(b.heavy_adaptive, figures / "beyond_adaptive_estimates.png")
    nominal = [b.results[(p, "thesis-nominal")] for p in ("smc", "smc-bl", "smc-st")]
    plot_overlay(
        nominal,
        figures / "beyond_smc_st_torque.png",
        panels=("torque",),
        t_max=3.0,
        title="thesis-nominal, first 3 s: torque of sign SMC, boundary layer and super-twisting",
    )
    heavy = {k: r for k, r in b.results.items() if k[1] == "thesis-heavy"}
    plot_overlay(
        list(heavy.values()),
        figures / "beyond_heavy.png",
        title="thesis-heavy (plant 10 kg, models 1 kg): every controller",
    )
    h, jrows = per_joint_table(
        b.results, ("iae", "tail_error", "settling_time_rel", "peak_torque", "torque_variation")
    )
    md = [
        "## Beyond the thesis: adaptive and super-twisting control",
        "",
        "The thesis's two questions have standard answers in the control literature. "
        "`adaptive` (Slotine and Li, *Applied Nonlinear Control*, ch. 9) estimates the arm's five "
        "inertial and gravity parameters online, starting from its 1 kg model; `smc-st` "
        "(super-twisting, Levant 1993) is a second-order sliding mode whose torque is "
        "continuous without a boundary layer. Each target below is computed from the runs; a "
        "target that is missed is reported as missed.",
        "",
        markdown_table(CLAIM_HEADER, rows),
        "![adaptive estimates](figures/beyond_adaptive_estimates.png)",
        "",
        "The gravity parameters, which hold the arm at the target, converge to the plant's; the "
        "inertial ones need not: one set-point move is not persistently exciting, and the "
        "adaptive law only needs the estimates that make the tracking error vanish.",
        "",
        "![heavy arm](figures/beyond_heavy.png)",
        "",
        "![super-twisting torque](figures/beyond_smc_st_torque.png)",
        "",
        markdown_table(h, jrows),
        break_even_section(study, figures),
    ]
    return "\n".join(md), rows
