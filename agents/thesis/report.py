"""The thesis report: ``report.md`` (and HTML), its figures, the claims and metrics tables.

:func:`write_report` writes what ``two-link-arm reproduce`` leaves in ``--out``: the claims of
:mod:`agents.thesis.claims` with their numbers and verdicts, the peak torques, one figure and
per-joint table per thesis figure (:data:`FIGURES`), the boundary-layer experiment, the section
beyond the thesis (:mod:`agents.thesis.beyond`), and ``claims.csv``/``claims.json``/
``metrics.csv``. ``report.html`` (the report with its figures embedded, one file) is written
when the ``markdown`` package is installed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from agents.eval.breakeven import StudyRecord
from agents.eval.compare import (
    KEY_METRICS,
    metric_legend,
    peak_torques,
    per_joint_table,
    tidy_header,
    tidy_rows,
)
from agents.eval.figures import plot_overlay
from agents.eval.report_html import standalone_html
from agents.eval.results import EvalResult, Results
from agents.eval.tables import markdown_table
from agents.io import atomic_write_csv, atomic_write_json, atomic_write_text
from agents.thesis import beyond
from agents.thesis.claims import CLAIM_HEADER, Claim, evaluate_claims, value_text
from agents.thesis.experiments import SMC_THESIS_BL, Experiments
from two_link_env.scenarios import NON_BINDING_TORQUE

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


def write_report(
    ex: Experiments,
    folder: Path,
    header: dict[str, Any],
    break_even: StudyRecord | None = None,
) -> list[Claim]:
    """Write ``report.md`` (and ``.html``), ``figures/``, ``claims.*`` and ``metrics.csv``.

    Args:
        ex: The experiments' results.
        folder: Output folder (the staging folder of an :class:`agents.io.OutputDir`).
        header: Run facts printed at the top (version, commit, wall time, ...).
        break_even: A finished break-even study for the section beyond the thesis
            (:func:`agents.eval.breakeven.load_study`); ``None``: the section says how to run it.

    Returns:
        The claims.
    """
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
            [
                [s, *(value_text(peaks[s][p]) if p in peaks[s] else "-" for p in policies)]
                for s in peaks
            ],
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
        section, beyond_rows = beyond.write_section(ex.beyond, figs, break_even)
        md += [section, ""]
    md += ["## Metrics", "", metric_legend(KEY_METRICS), ""]
    md += [
        "All metrics of every run are in `metrics.csv` (one row per policy, scenario, episode "
        "and joint); the claims in `claims.csv` and `claims.json`.",
        "",
    ]
    text = "\n".join(md)
    atomic_write_text(folder / "report.md", text)
    html = standalone_html(text, folder, "Thesis reproduction")
    if html is not None:
        atomic_write_text(folder / "report.html", html)
    atomic_write_csv(folder / "claims.csv", CLAIM_HEADER, [c.row() for c in claims])
    atomic_write_json(folder / "claims.json", [c.__dict__ for c in claims])
    if beyond_rows:
        atomic_write_csv(folder / "beyond_claims.csv", beyond.CLAIM_HEADER, beyond_rows)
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


__all__ = ["FIGURES", "write_report"]
