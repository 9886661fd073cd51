"""The thesis reproduction (``two-link-arm reproduce``): its experiments, claims and report.

:func:`run_experiments` (:mod:`agents.thesis.experiments`) runs the thesis's scenarios with its
controllers and the project's references; :func:`evaluate_claims` (:mod:`agents.thesis.claims`)
gives each claim of the thesis, listed as data with its stated criterion, the verdict the numbers
give it; :func:`write_report` (:mod:`agents.thesis.report`) writes the report, its figures and
tables. :mod:`agents.thesis.beyond` adds the controllers that answer the thesis's two questions
(adaptive and super-twisting sliding mode)::

    from agents import thesis

    experiments = thesis.run_experiments()
    for claim in thesis.evaluate_claims(experiments):
        print(claim.claim, "->", claim.verdict)
"""

from __future__ import annotations

from agents.thesis.claims import CLAIM_HEADER, THESIS_CLAIMS, Claim, evaluate_claims
from agents.thesis.experiments import (
    SMC_DESIGNED,
    SMC_THESIS_BL,
    THESIS_PHI,
    Experiments,
    designed_smc,
    experiment_episodes,
    fine_dt,
    run_experiments,
    thesis_policies,
)
from agents.thesis.report import write_report

__all__ = [
    "CLAIM_HEADER",
    "SMC_DESIGNED",
    "SMC_THESIS_BL",
    "THESIS_CLAIMS",
    "THESIS_PHI",
    "Claim",
    "Experiments",
    "designed_smc",
    "evaluate_claims",
    "experiment_episodes",
    "fine_dt",
    "run_experiments",
    "thesis_policies",
    "write_report",
]
