"""The thesis's claims, as data, and the verdicts the runs give them.

:data:`THESIS_CLAIMS` lists every claim with what tests it: the scenario, the policies, the
metric and the stated criterion (a threshold), one record per claim and reading. Each record is
of one of three kinds, which say how the numbers are turned into a verdict:

* :class:`Settles`: joint ``j``'s 2 % settling time within a tolerance of a target, per policy;
* :class:`LayerAgainstSign`: a per-joint ratio of the boundary-layer law to the sign law, at
  both control periods and for both layers, within a bound;
* :class:`Beats`: a lower IAE than a reference policy on both joints, per variant.

:func:`evaluate_claims` gives each its numbers and verdict; nothing is hard-coded, and a claim
that does not hold is reported as such.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from agents.eval.compare import format_stat
from agents.eval.results import EvalResult, Results
from agents.thesis.experiments import SMC_DESIGNED, SMC_THESIS_BL, Experiments

SETTLE_TARGET: Final = 1.5
"""Claim 1: "SMC brings joint 1 to the target in about 1.5 s"."""
SETTLE_TOLERANCE: Final = 0.15
"""We read "about 1.5 s" as a 2 % settling time within ±10 % (±0.15 s) of 1.5 s.

With the thesis's own gains (λ = 4, K = 10) the consistent law settles joint 1 in 1.83 s, also
in continuous time (``tests/test_baselines_claims.py``), so the claim does not hold as stated.
"""
CHATTER_RATIO: Final = 0.1
"""Chattering counts as removed when TV(τ)/s falls to at most 10 % of the sign law's."""
ALIKE_RATIO: Final = 0.1
"""Tracking counts as alike when the IAE differs by at most 10 % from the sign law's."""
TRACKING_METRIC: Final = "iae"
""""Beats in tracking": a lower IAE (∫|e| dt) on the joint."""

SMC_VARIANTS: Final = ("smc", SMC_THESIS_BL, "smc-bl")
"""The sliding-mode laws every SMC claim is tested on."""


@dataclass(frozen=True)
class Claim:
    """One claim of the thesis with the numbers that test it."""

    number: int
    claim: str
    figures: str
    reading: str
    numbers: str
    criterion: str
    verdict: str

    def row(self) -> list[str]:
        """Cells for the claims table."""
        return [
            str(self.number),
            self.claim,
            self.figures,
            self.reading,
            self.numbers,
            self.criterion,
            self.verdict,
        ]


CLAIM_HEADER: Final = ["#", "claim", "thesis figs", "reading", "numbers", "criterion", "verdict"]


def _m(r: EvalResult, metric: str, joint: int) -> float:
    return r.mean(metric, joint)


def value_text(x: float) -> str:
    """A number as the claims and the report write it (3 significant digits, ``never``...)."""
    return format_stat("x", {"mean": x, "std": math.nan}, 1)


def _iae(r: EvalResult) -> str:
    return f"({value_text(_m(r, 'iae', 1))}, {value_text(_m(r, 'iae', 2))})"


def _settle(r: EvalResult) -> str:
    t = [_m(r, "settling_time_rel", j) for j in (1, 2)]
    return "(" + ", ".join("never" if math.isinf(v) else f"{value_text(v)} s" for v in t) + ")"


def _joint_verdict(passes: Sequence[bool]) -> str:
    if all(passes):
        return "both joints"
    if not any(passes):
        return "neither joint"
    return f"joint {passes.index(True) + 1} only"


def _combine(per_variant: dict[str, str]) -> str:
    """Overall verdict from per-variant joint verdicts (``both joints``/...)."""
    if all(v == "both joints" for v in per_variant.values()):
        return "holds"
    if all(v == "neither joint" for v in per_variant.values()):
        return "does not hold"
    distinct = set(per_variant.values())
    if len(distinct) == 1:
        every = " (every SMC variant)" if len(per_variant) > 1 else ""
        return f"holds only on {distinct.pop().removesuffix(' only')}{every}"
    parts = [f"{name}: {v}" for name, v in per_variant.items() if v != "neither joint"]
    return "holds only for " + "; ".join(parts)


@dataclass(frozen=True)
class Settles:
    """Joint ``joint`` of each policy settles (2 % band) within ``tolerance`` s of ``target`` s.

    The numbers also give the settling time to the absolute band (0.01 rad).
    """

    number: int
    claim: str
    figures: str
    reading: str
    scenario: str
    policies: tuple[str, ...]
    joint: int
    target: float
    tolerance: float

    def evaluate(self, ex: Experiments) -> Claim:
        """The claim's numbers and verdict."""
        runs = {n: ex.results[(n, self.scenario)] for n in self.policies}
        times = {n: _m(r, "settling_time_rel", self.joint) for n, r in runs.items()}
        ok = {n: abs(t - self.target) <= self.tolerance for n, t in times.items()}
        verdict = (
            "holds"
            if all(ok.values())
            else "does not hold"
            if not any(ok.values())
            else "holds only for " + ", ".join(n for n, v in ok.items() if v)
        )
        abs_times = ", ".join(
            f"{n} {value_text(_m(r, 'settling_time_abs', self.joint))} s" for n, r in runs.items()
        )
        return Claim(
            self.number,
            self.claim,
            self.figures,
            self.reading,
            f"2 % settling time of joint {self.joint}: "
            + ", ".join(f"{n} {value_text(t)} s" for n, t in times.items())
            + f" (0.01 rad band: {abs_times})",
            f"|t_s(2 %) - {self.target}| <= {self.tolerance} s",
            verdict,
        )


@dataclass(frozen=True)
class LayerAgainstSign:
    """Per joint, ``metric`` of the boundary layer over the sign law's within ``bound``.

    Tested for the thesis's layer at the default and the fine control period and for the
    project's layer at the default one. ``deviation`` tests ``|ratio - 1|`` instead of the ratio.
    """

    number: int
    claim: str
    figures: str
    reading: str
    scenario: str
    metric: str
    deviation: bool
    bound: float
    what: str
    criterion: str

    def _ratios(self, results: Results, layer: str) -> list[float]:
        sign, bl = results[("smc", self.scenario)], results[(layer, self.scenario)]
        ratio = [_m(bl, self.metric, j) / _m(sign, self.metric, j) for j in (1, 2)]
        return [abs(r - 1.0) for r in ratio] if self.deviation else ratio

    def evaluate(self, ex: Experiments) -> Claim:
        """The claim's numbers and verdict."""
        settings = {
            f"thesis Φ=0.01 at dt={ex.dt:g} s (K·dt/Φ = {ex.ratio[0]:.3g}, "
            f"{ex.ratio[1]:.3g})": self._ratios(ex.results, SMC_THESIS_BL),
            f"thesis Φ=0.01 at dt={ex.dt_fine:g} s (K·dt/Φ = {ex.ratio_fine[0]:.3g}, "
            f"{ex.ratio_fine[1]:.3g})": self._ratios(ex.fine, SMC_THESIS_BL),
            f"project Φ=2·K·dt at dt={ex.dt:g} s (K·dt/Φ = 0.5)": self._ratios(
                ex.results, "smc-bl"
            ),
        }
        keys = list(settings)
        ok = {k: all(v <= self.bound for v in values) for k, values in settings.items()}
        nums = "; ".join(f"{k}: ({settings[k][0]:.3g}, {settings[k][1]:.3g})" for k in keys)
        if all(ok.values()):
            verdict = "holds"
        elif not any(ok.values()):
            verdict = "does not hold"
        elif ok[keys[1]] and not ok[keys[0]]:
            verdict = (
                f"holds only if K·dt/Φ <= 1: with the thesis's Φ = 0.01 at dt <= "
                f"{ex.dt / max(ex.ratio):.3g} s (here {ex.dt_fine:g} s), not at dt = {ex.dt:g} s"
                + ("; or with Φ = 2·K·dt" if ok[keys[2]] else "")
            )
        else:
            verdict = "holds only for " + ", ".join(k for k in keys if ok[k])
        return Claim(
            self.number,
            self.claim,
            self.figures,
            self.reading,
            f"{self.what}: {nums}",
            self.criterion,
            verdict,
        )


@dataclass(frozen=True)
class Beats:
    """Each variant's IAE lower than ``reference``'s on each joint, on ``scenario``."""

    number: int
    claim: str
    figures: str
    reading: str
    scenario: str
    variants: tuple[str, ...] = SMC_VARIANTS
    reference: str = "pid"

    def evaluate(self, ex: Experiments) -> Claim:
        """The claim's numbers and verdict."""
        ref = ex.results[(self.reference, self.scenario)]
        numbers = [f"{self.reference} IAE {_iae(ref)}, t_s {_settle(ref)}"]
        verdicts = {}
        for name in self.variants:
            r = ex.results[(name, self.scenario)]
            passes = [_m(r, TRACKING_METRIC, j) < _m(ref, TRACKING_METRIC, j) for j in (1, 2)]
            verdicts[name] = _joint_verdict(passes)
            numbers.append(f"{name} IAE {_iae(r)}, t_s {_settle(r)}")
        return Claim(
            self.number,
            self.claim,
            self.figures,
            self.reading,
            "; ".join(numbers),
            "IAE (rad·s) per joint lower than the thesis PID's, for each SMC variant",
            _combine(verdicts),
        )


THESIS_CLAIMS: Final[tuple[Settles | LayerAgainstSign | Beats, ...]] = (
    Settles(
        1, "SMC brings joint 1 to the target in about 1.5 s", "4.4-4.11", "nominal arm",
        "thesis-nominal", SMC_VARIANTS, joint=1, target=SETTLE_TARGET,
        tolerance=SETTLE_TOLERANCE,
    ),
    LayerAgainstSign(
        2, "the boundary layer removes chattering", "4.4-4.11", "nominal arm",
        "thesis-nominal", "torque_variation", deviation=False, bound=CHATTER_RATIO,
        what="TV(τ)/s of layer / sign", criterion=f"ratio <= {CHATTER_RATIO} on both joints",
    ),
    LayerAgainstSign(
        3, "the boundary layer leaves tracking alike", "4.4-4.11", "nominal arm",
        "thesis-nominal", TRACKING_METRIC, deviation=True, bound=ALIKE_RATIO,
        what="|IAE layer / IAE sign - 1|", criterion=f"<= {ALIKE_RATIO} on both joints",
    ),
    Beats(4, "SMC beats PID in tracking", "4.12-4.15", "nominal arm", "thesis-nominal"),
    Beats(
        5, "SMC beats PID under heavier masses", "4.16-4.19",
        "plant 10 kg, controller model left at 1 kg", "thesis-heavy",
    ),
    Beats(
        5, "SMC beats PID under heavier masses", "4.16-4.19",
        "plant 10 kg, model left at 1 kg, but K designed for masses 1-10x the model "
        "(Slotine & Li; not in the thesis)",
        "thesis-heavy", variants=(SMC_DESIGNED,),
    ),
    Beats(
        5, "SMC beats PID under heavier masses", "4.16-4.19",
        "plant 10 kg, controller model updated to 10 kg", "thesis-heavy-known",
    ),
    Beats(
        6, "SMC beats PID under the disturbance", "4.20-4.23",
        "2 N·m, 1 Hz sinusoid on both joints, in phase (our numbers: the thesis gives none)",
        "thesis-disturbance",
    ),
)  # fmt: skip
"""Every claim of the thesis, one record per reading (the table of the report)."""


def evaluate_claims(ex: Experiments) -> list[Claim]:
    """The thesis claims with their numbers and verdicts, computed from ``ex``."""
    return [claim.evaluate(ex) for claim in THESIS_CLAIMS]


__all__ = [
    "CLAIM_HEADER",
    "THESIS_CLAIMS",
    "Beats",
    "Claim",
    "LayerAgainstSign",
    "Settles",
    "evaluate_claims",
    "value_text",
]
