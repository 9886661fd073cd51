"""The thesis reproduction: every experiment of the thesis, its figures, tables and claims.

:func:`run_experiments` runs the thesis scenarios with the thesis's controllers (and the
project's references), plus the boundary-layer experiment at a second control period where the
sampled boundary layer works. :func:`evaluate_claims` turns the numbers into verdicts with
explicit, stated criteria; nothing is hard-coded. :func:`write_report` writes the Markdown (and
HTML when the ``markdown`` package is installed), the figures and the CSV/JSON tables.

Policies (display names):

* ``pid``: the thesis PID (Table 3.1); ``smc``: sliding mode with ``sign`` (Table 4.1);
* ``smc-bl (thesis Φ=0.01)``: the thesis's boundary layer ``Φ = 0.01`` rad/s;
* ``smc-bl``: the project's discrete-time boundary layer ``Φ = 2 K dt`` (:mod:`baselines.smc`);
* ``ctc``: computed-torque PD (the literature review's third reference).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents.eval.compare import (
    KEY_METRICS,
    format_stat,
    metric_legend,
    peak_torques,
    per_joint_table,
    run_compare,
    tidy_header,
    tidy_rows,
)
from agents.eval.figures import plot_overlay
from agents.eval.policies import NamedPolicy
from agents.eval.results import EvalResult, Results
from agents.eval.tables import markdown_table
from two_link_env.scenarios import BUILTIN_SCENARIOS, NON_BINDING_TORQUE, THESIS_SCENARIOS

THESIS_PHI: Final = (0.01, 0.01)
"""The thesis's boundary-layer thickness (Table 4.1), rad/s."""

SMC_THESIS_BL: Final = "smc-bl (thesis Φ=0.01)"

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


def _thesis_bl(env: Any, nominal: Any) -> Any:
    import baselines
    from baselines.smc import DiscreteTimeWarning

    with warnings.catch_warnings():
        # Built on purpose where K dt / Φ > 1: the report measures what that does.
        warnings.simplefilter("ignore", DiscreteTimeWarning)
        return baselines.make("smc-bl", env, nominal=nominal, phi=THESIS_PHI)


SMC_DESIGNED: Final = "smc-bl (K designed for 1-10x mass)"
DESIGN_MASS_FACTOR: Final = (1.0, 10.0)
"""Mass bound the designed SMC is built for: the plant is 1 to 10 times the 1 kg model."""


def designed_smc() -> NamedPolicy:
    """Boundary-layer SMC whose ``K`` is designed (Slotine & Li) for plant masses 1-10x the model.

    Uses :func:`baselines.smc.design_switching_gains` with one common mass factor in
    :data:`DESIGN_MASS_FACTOR` and its other defaults; the layer is the discrete-time default.
    """

    def build(env: Any, nominal: Any) -> Any:
        import baselines
        from baselines.smc import design_switching_gains

        design = design_switching_gains(
            nominal, mass_factor=DESIGN_MASS_FACTOR, common_mass_factor=True
        )
        return baselines.make("smc-bl", env, nominal=nominal, k=design.gains.k)

    return NamedPolicy(SMC_DESIGNED, build)


def thesis_policies() -> list[Any]:
    """The policies the report runs: pid, smc, the thesis's and the project's layer, ctc."""
    return ["pid", "smc", NamedPolicy(SMC_THESIS_BL, _thesis_bl), "smc-bl", "ctc"]


def fine_dt(default_dt: float) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """The control period at which the thesis's boundary layer satisfies the sampled condition.

    Uses :mod:`baselines.smc`: the ratio ``r = K dt / Φ`` per joint must be ``<= 1`` (monotone
    sampled loop); we take ``dt = BOUNDARY_LAYER_RATIO * min(Φ / K)`` so that the largest ratio
    equals the baselines' design ratio (0.5), rounded down to divide ``default_dt``.

    Returns:
        ``(dt, ratio at default_dt, ratio at dt)``.
    """
    from baselines.smc import BOUNDARY_LAYER_RATIO, THESIS_SMC_GAINS, layer_ratio

    k = THESIS_SMC_GAINS.k
    target = BOUNDARY_LAYER_RATIO * min(THESIS_PHI[0] / k[0], THESIS_PHI[1] / k[1])
    dt = default_dt / math.ceil(default_dt / target - 1e-9)
    return dt, layer_ratio(k, THESIS_PHI, default_dt), layer_ratio(k, THESIS_PHI, dt)


@dataclass
class Experiments:
    """Everything the report needs: results at the default ``dt`` and the fine ``dt``."""

    results: Results
    fine: Results
    dt: float
    dt_fine: float
    ratio: tuple[float, float]
    ratio_fine: tuple[float, float]
    beyond: Any = None


def run_experiments(
    on_progress: Callable[[int], None] | None = None, backend: Any = None
) -> Experiments:
    """Run the thesis scenarios and the boundary-layer experiment at the fine ``dt``.

    ``backend`` runs the evaluations (see :func:`agents.eval.compare.run_compare`).
    """
    scenarios = [BUILTIN_SCENARIOS[name] for name in THESIS_SCENARIOS]
    dt = scenarios[0].config.dt
    on = {"on_progress": on_progress, "backend": backend}
    results = run_compare(thesis_policies(), scenarios, **on)
    heavy = BUILTIN_SCENARIOS["thesis-heavy"]
    results.update(run_compare([designed_smc()], [heavy], **on))
    dt_fine, ratio, ratio_fine = fine_dt(dt)
    fine_policies = ["smc", NamedPolicy(SMC_THESIS_BL, _thesis_bl)]
    fine = run_compare(fine_policies, scenarios[:1], dt=dt_fine, **on)
    from agents.eval import beyond

    extra = beyond.run(on_progress=on_progress)
    return Experiments(results, fine, dt, dt_fine, ratio, ratio_fine, extra)


def experiment_episodes() -> int:
    """Episodes :func:`run_experiments` runs (for a progress bar)."""
    n = len(thesis_policies()) * sum(BUILTIN_SCENARIOS[s].episodes for s in THESIS_SCENARIOS)
    from agents.eval import beyond

    n += BUILTIN_SCENARIOS["thesis-heavy"].episodes
    return n + 2 * BUILTIN_SCENARIOS["thesis-nominal"].episodes + beyond.episodes()


# --------------------------------------------------------------------------- claims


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


def _fmt(x: float) -> str:
    return format_stat("x", {"mean": x, "std": math.nan}, 1)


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


def _beats_claim(
    number: int,
    text: str,
    figures: str,
    reading: str,
    results: Results,
    scenario: str,
    variants: Sequence[str] = ("smc", SMC_THESIS_BL, "smc-bl"),
) -> Claim:
    pid = results[("pid", scenario)]
    numbers, verdicts = [f"pid IAE {_iae(pid)}, t_s {_settle(pid)}"], {}
    for name in variants:
        r = results[(name, scenario)]
        passes = [_m(r, TRACKING_METRIC, j) < _m(pid, TRACKING_METRIC, j) for j in (1, 2)]
        verdicts[name] = _joint_verdict(passes)
        numbers.append(f"{name} IAE {_iae(r)}, t_s {_settle(r)}")
    return Claim(
        number,
        text,
        figures,
        reading,
        "; ".join(numbers),
        "IAE (rad·s) per joint lower than the thesis PID's, for each SMC variant",
        _combine(verdicts),
    )


def _iae(r: EvalResult) -> str:
    return f"({_fmt(_m(r, 'iae', 1))}, {_fmt(_m(r, 'iae', 2))})"


def _settle(r: EvalResult) -> str:
    t = [_m(r, "settling_time_rel", j) for j in (1, 2)]
    return "(" + ", ".join("never" if math.isinf(v) else f"{_fmt(v)} s" for v in t) + ")"


def evaluate_claims(ex: Experiments) -> list[Claim]:
    """The thesis claims with their numbers and verdicts, computed from ``ex``."""
    res, fine = ex.results, ex.fine
    nominal = "thesis-nominal"
    claims = []

    # 1. settling of joint 1
    variants = {
        "smc": res[("smc", nominal)],
        SMC_THESIS_BL: res[(SMC_THESIS_BL, nominal)],
        "smc-bl": res[("smc-bl", nominal)],
    }
    times = {n: _m(r, "settling_time_rel", 1) for n, r in variants.items()}
    ok = {n: abs(t - SETTLE_TARGET) <= SETTLE_TOLERANCE for n, t in times.items()}
    verdict = (
        "holds"
        if all(ok.values())
        else "does not hold"
        if not any(ok.values())
        else "holds only for " + ", ".join(n for n, v in ok.items() if v)
    )
    abs_times = ", ".join(
        f"{n} {_fmt(_m(r, 'settling_time_abs', 1))} s" for n, r in variants.items()
    )
    claims.append(
        Claim(
            1,
            "SMC brings joint 1 to the target in about 1.5 s",
            "4.4-4.11",
            "nominal arm",
            "2 % settling time of joint 1: "
            + ", ".join(f"{n} {_fmt(t)} s" for n, t in times.items())
            + f" (0.01 rad band: {abs_times})",
            f"|t_s(2 %) - {SETTLE_TARGET}| <= {SETTLE_TOLERANCE} s",
            verdict,
        )
    )

    # 2./3. boundary layer: chattering and tracking, at both control periods
    def layer(results: Results, bl_name: str) -> tuple[list[float], list[float]]:
        sign, bl = results[("smc", nominal)], results[(bl_name, nominal)]
        tv = [_m(bl, "torque_variation", j) / _m(sign, "torque_variation", j) for j in (1, 2)]
        iae = [abs(_m(bl, "iae", j) / _m(sign, "iae", j) - 1.0) for j in (1, 2)]
        return tv, iae

    settings = {
        f"thesis Φ=0.01 at dt={ex.dt:g} s (K·dt/Φ = {ex.ratio[0]:.3g}, {ex.ratio[1]:.3g})": layer(
            res, SMC_THESIS_BL
        ),
        f"thesis Φ=0.01 at dt={ex.dt_fine:g} s (K·dt/Φ = {ex.ratio_fine[0]:.3g}, "
        f"{ex.ratio_fine[1]:.3g})": layer(fine, SMC_THESIS_BL),
        f"project Φ=2·K·dt at dt={ex.dt:g} s (K·dt/Φ = 0.5)": layer(res, "smc-bl"),
    }
    keys = list(settings)
    chatter_ok = {k: all(v <= CHATTER_RATIO for v in tv) for k, (tv, _) in settings.items()}
    alike_ok = {k: all(v <= ALIKE_RATIO for v in d) for k, (_, d) in settings.items()}
    for number, text, ok_map, what, crit in (
        (
            2,
            "the boundary layer removes chattering",
            chatter_ok,
            "TV(τ)/s of layer / sign",
            f"ratio <= {CHATTER_RATIO} on both joints",
        ),
        (
            3,
            "the boundary layer leaves tracking alike",
            alike_ok,
            "|IAE layer / IAE sign - 1|",
            f"<= {ALIKE_RATIO} on both joints",
        ),
    ):
        idx = 0 if number == 2 else 1
        nums = "; ".join(
            f"{k}: ({settings[k][idx][0]:.3g}, {settings[k][idx][1]:.3g})" for k in keys
        )
        if all(ok_map.values()):
            verdict = "holds"
        elif not any(ok_map.values()):
            verdict = "does not hold"
        elif ok_map[keys[1]] and not ok_map[keys[0]]:
            verdict = (
                f"holds only if K·dt/Φ <= 1: with the thesis's Φ = 0.01 at dt <= "
                f"{ex.dt / max(ex.ratio):.3g} s (here {ex.dt_fine:g} s), not at dt = {ex.dt:g} s"
                + ("; or with Φ = 2·K·dt" if ok_map[keys[2]] else "")
            )
        else:
            verdict = "holds only for " + ", ".join(k for k in keys if ok_map[k])
        claims.append(
            Claim(number, text, "4.4-4.11", "nominal arm", f"{what}: {nums}", crit, verdict)
        )

    # 4.-6. SMC beats PID
    claims.append(
        _beats_claim(4, "SMC beats PID in tracking", "4.12-4.15", "nominal arm", res, nominal)
    )
    claims.append(
        _beats_claim(
            5,
            "SMC beats PID under heavier masses",
            "4.16-4.19",
            "plant 10 kg, controller model left at 1 kg",
            res,
            "thesis-heavy",
        )
    )
    claims.append(
        _beats_claim(
            5,
            "SMC beats PID under heavier masses",
            "4.16-4.19",
            "plant 10 kg, model left at 1 kg, but K designed for masses 1-10x the model "
            "(Slotine & Li; not in the thesis)",
            res,
            "thesis-heavy",
            variants=(SMC_DESIGNED,),
        )
    )
    claims.append(
        _beats_claim(
            5,
            "SMC beats PID under heavier masses",
            "4.16-4.19",
            "plant 10 kg, controller model updated to 10 kg",
            res,
            "thesis-heavy-known",
        )
    )
    claims.append(
        _beats_claim(
            6,
            "SMC beats PID under the disturbance",
            "4.20-4.23",
            "2 N·m, 1 Hz sinusoid on both joints, in phase (our numbers: the thesis gives none)",
            res,
            "thesis-disturbance",
        )
    )
    return claims


# --------------------------------------------------------------------------- the report files

FIGURES: Final = (
    ("fig_3_3-3_6_pid.png", "Figs. 3.3-3.6: thesis PID, nominal arm", "thesis-nominal", ["pid"]),
    (
        "fig_4_4-4_7_smc_sign.png",
        "Figs. 4.4-4.7: SMC without boundary layer (sign)",
        "thesis-nominal",
        ["smc"],
    ),
    (
        "fig_4_8-4_11_smc_bl.png",
        "Figs. 4.8-4.11: SMC with boundary layer",
        "thesis-nominal",
        [SMC_THESIS_BL, "smc-bl"],
    ),
    (
        "fig_4_12-4_15_comparison.png",
        "Figs. 4.12-4.15: PID vs SMC, nominal arm",
        "thesis-nominal",
        None,
    ),
    (
        "fig_4_16-4_19_heavy_model_1kg.png",
        "Figs. 4.16-4.19, reading 1: plant 10 kg, controller model 1 kg",
        "thesis-heavy",
        None,
    ),
    (
        "fig_4_16-4_19_heavy_model_10kg.png",
        "Figs. 4.16-4.19, reading 2: plant 10 kg, controller model 10 kg",
        "thesis-heavy-known",
        None,
    ),
    (
        "fig_4_20-4_23_disturbance.png",
        "Figs. 4.20-4.23: sinusoidal disturbance, 2 N·m at 1 Hz",
        "thesis-disturbance",
        None,
    ),
)
"""``(file, title, scenario, policies or None for all)`` of each figure."""


def _scenario_results(results: Results, scenario: str, names: Sequence[str] | None) -> list:
    return [r for (p, s), r in results.items() if s == scenario and (names is None or p in names)]


def write_report(ex: Experiments, folder: Path, header: dict[str, Any]) -> list[Claim]:
    """Write ``report.md`` (and ``.html``), ``figures/``, ``claims.*`` and ``metrics.csv``.

    Args:
        ex: The experiments' results.
        folder: Output folder (the staging folder of an :class:`agents.io.OutputDir`).
        header: Run facts printed at the top (version, commit, wall time, ...).

    Returns:
        The claims.
    """
    from agents.io import atomic_write_csv, atomic_write_json, atomic_write_text

    claims = evaluate_claims(ex)
    figs = folder / "figures"
    md = ["# Thesis reproduction: PID and sliding-mode control of a two-link arm", ""]
    md += [f"- {k}: {v}" for k, v in header.items()]
    md += [
        "",
        "The model is the Lagrangian point-mass arm of the thesis (angles from the upward "
        "vertical, q2 relative to link 1). Thesis errors not copied: the Coriolis sign of joint "
        "2, the saturation printed as 0 inside the layer, the SMC law's mixed error signs (see "
        "`two_link_env.dynamics`, `baselines.smc`).",
        "",
        "## Claims",
        "",
        markdown_table(CLAIM_HEADER, [c.row() for c in claims]),
        f"Torque limits: {NON_BINDING_TORQUE:g} N·m on every thesis scenario (the thesis has "
        "none); the peaks below show that they never bind. The price is resolution: actions are "
        "float32 in [-1, 1], so torques are quantized to about "
        f"{NON_BINDING_TORQUE * 2.0**-24:.1g} N·m.",
        "",
        "## Peak torques (N·m, max over joints and episodes)",
        "",
    ]
    peaks = peak_torques(ex.results)
    policies = list(dict.fromkeys(p for p, _ in ex.results))
    md.append(
        markdown_table(
            ["scenario", *policies],
            [[s, *(_fmt(peaks[s][p]) if p in peaks[s] else "-" for p in policies)] for s in peaks],
        )
    )
    md += [_scaling_note(ex.results), "", "## Figures and tables", ""]
    for fname, title, scenario, names in FIGURES:
        rs = _scenario_results(ex.results, scenario, names)
        if fname.startswith("fig_4_8"):
            rs = rs + [
                _relabel(r, f"{r.policy} @ dt={ex.dt_fine:g}")
                for r in _scenario_results(ex.fine, scenario, [SMC_THESIS_BL])
            ]
        plot_overlay(rs, figs / fname, title=title, t_max=None)
        table = {(r.policy, scenario): r for r in rs}
        h, rows = per_joint_table(table)
        md += [f"### {title}", "", f"![{title}](figures/{fname})", "", markdown_table(h, rows)]
    zoom = "fig_4_4-4_11_torque_zoom.png"
    rs = _scenario_results(ex.results, "thesis-nominal", ["smc", SMC_THESIS_BL, "smc-bl"])
    rs += [_relabel(r, f"{r.policy} @ dt={ex.dt_fine:g}") for r in ex.fine.values()]
    plot_overlay(
        rs,
        figs / zoom,
        title="Chattering: torque of sign and boundary-layer SMC, first 3 s",
        panels=("torque",),
        t_max=3.0,
    )
    md += [
        "## Boundary-layer experiment",
        "",
        f"Sampled boundary-layer ratio K·dt/Φ with the thesis's Φ = 0.01: ({ex.ratio[0]:.3g}, "
        f"{ex.ratio[1]:.3g}) at dt = {ex.dt:g} s and ({ex.ratio_fine[0]:.3g}, "
        f"{ex.ratio_fine[1]:.3g}) at dt = {ex.dt_fine:g} s; the sampled loop inside the layer is "
        "monotone only for a ratio <= 1 (`baselines.smc.layer_ratio`).",
        "",
        f"![torque zoom](figures/{zoom})",
        "",
    ]
    h, rows = per_joint_table(ex.fine)
    md += [f"At dt = {ex.dt_fine:g} s:", "", markdown_table(h, rows)]
    beyond_rows: list[list[str]] = []
    if ex.beyond is not None:
        from agents.eval import beyond

        section, beyond_rows = beyond.write_section(ex.beyond, figs)
        md += [section, ""]
    md += ["## Metrics", "", metric_legend(KEY_METRICS), ""]
    md += [
        "All metrics of every run are in `metrics.csv` (one row per policy, scenario, episode "
        "and joint); the claims in `claims.csv` and `claims.json`.",
        "",
    ]
    text = "\n".join(md)
    atomic_write_text(folder / "report.md", text)
    html = _html(text)
    if html is not None:
        atomic_write_text(folder / "report.html", html)
    atomic_write_csv(folder / "claims.csv", CLAIM_HEADER, [c.row() for c in claims])
    atomic_write_json(folder / "claims.json", [c.__dict__ for c in claims])
    if beyond_rows:
        from agents.eval.beyond import CLAIM_HEADER as BEYOND_HEADER

        atomic_write_csv(folder / "beyond_claims.csv", BEYOND_HEADER, beyond_rows)
    all_results = {
        **ex.results,
        **{(f"{p} @ dt={ex.dt_fine:g}", s): r for (p, s), r in ex.fine.items()},
    }
    atomic_write_csv(folder / "metrics.csv", tidy_header(), tidy_rows(all_results))
    return claims


def _scaling_note(results: Results) -> str:
    """Compare the motion of reading 2 of the 10 kg test with the nominal run, per policy."""
    diffs = {}
    for (policy, scenario), r in results.items():
        other = results.get((policy, "thesis-nominal"))
        if scenario == "thesis-heavy-known" and other is not None:
            diffs[policy] = max(
                float(np.max(np.abs(a.q - b.q)))
                for a, b in zip(r.trajectories.values(), other.trajectories.values(), strict=True)
            )
    if not diffs:
        return ""
    worst = max(diffs.values())
    text = (
        f"Reading 2 of the 10 kg test against the nominal run: the largest joint-angle "
        f"difference over all policies is {worst:.3g} rad."
    )
    if worst < 1e-6:
        text += (
            " Scaling both masses and the controller's model by the same factor scales M, c and "
            "G alike, so M⁻¹(c + G) and every closed loop above are unchanged: this reading "
            "repeats the nominal experiment with torques 10 times larger."
        )
    return text


def _relabel(r: EvalResult, name: str) -> EvalResult:
    return r.relabel(name)


def _html(markdown_text: str) -> str | None:
    """The report as standalone HTML, if the ``markdown`` package is installed."""
    try:
        import markdown
    except ModuleNotFoundError:
        return None
    body = markdown.markdown(markdown_text, extensions=["tables"])
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:3px}"
        "img{max-width:100%}"
    )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>Thesis reproduction</title>"
        f"<style>{style}</style></head><body>{body}</body></html>\n"
    )
