"""The thesis's experiments: its scenarios run with its controllers and the project's references.

:func:`run_experiments` runs the thesis scenarios with the policies of :func:`thesis_policies`,
the designed SMC on the heavy arm, the boundary-layer experiment at a second control period
where the sampled boundary layer works (:func:`fine_dt`), and the section beyond the thesis
(:mod:`agents.thesis.beyond`).

Policies (display names):

* ``pid``: the thesis PID (Table 3.1); ``smc``: sliding mode with ``sign`` (Table 4.1);
* ``smc-bl (thesis Φ=0.01)``: the thesis's boundary layer ``Φ = 0.01`` rad/s;
* ``smc-bl``: the project's discrete-time boundary layer ``Φ = 2 K dt`` (:mod:`baselines.smc`);
* ``ctc``: computed-torque PD (the literature review's third reference).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

import baselines
from agents.eval.compare import run_compare
from agents.eval.policies import NamedPolicy
from agents.eval.results import Results
from agents.thesis import beyond
from baselines.smc import (
    BOUNDARY_LAYER_RATIO,
    THESIS_SMC_GAINS,
    DiscreteTimeWarning,
    design_switching_gains,
    layer_ratio,
)
from two_link_env.scenarios import BUILTIN_SCENARIOS, THESIS_SCENARIOS

THESIS_PHI: Final = (0.01, 0.01)
"""The thesis's boundary-layer thickness (Table 4.1), rad/s."""

SMC_THESIS_BL: Final = "smc-bl (thesis Φ=0.01)"

SMC_DESIGNED: Final = "smc-bl (K designed for 1-10x mass)"
DESIGN_MASS_FACTOR: Final = (1.0, 10.0)
"""Mass bound the designed SMC is built for: the plant is 1 to 10 times the 1 kg model."""


def _thesis_bl(env: Any, nominal: Any) -> Any:
    with warnings.catch_warnings():
        # Built on purpose where K dt / Φ > 1: the report measures what that does.
        warnings.simplefilter("ignore", DiscreteTimeWarning)
        return baselines.make("smc-bl", env, nominal=nominal, phi=THESIS_PHI)


def designed_smc() -> NamedPolicy:
    """Boundary-layer SMC whose ``K`` is designed (Slotine & Li) for plant masses 1-10x the model.

    Uses :func:`baselines.smc.design_switching_gains` with one common mass factor in
    :data:`DESIGN_MASS_FACTOR` and its other defaults; the layer is the discrete-time default.
    """

    def build(env: Any, nominal: Any) -> Any:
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
    extra = beyond.run(on_progress=on_progress)
    return Experiments(results, fine, dt, dt_fine, ratio, ratio_fine, extra)


def experiment_episodes() -> int:
    """Episodes :func:`run_experiments` runs (for a progress bar)."""
    n = len(thesis_policies()) * sum(BUILTIN_SCENARIOS[s].episodes for s in THESIS_SCENARIOS)
    n += BUILTIN_SCENARIOS["thesis-heavy"].episodes
    return n + 2 * BUILTIN_SCENARIOS["thesis-nominal"].episodes + beyond.episodes()


__all__ = [
    "SMC_DESIGNED",
    "SMC_THESIS_BL",
    "THESIS_PHI",
    "Experiments",
    "designed_smc",
    "experiment_episodes",
    "fine_dt",
    "run_experiments",
    "thesis_policies",
]
