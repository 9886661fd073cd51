"""``two-link-arm break-even``: where a learned policy overtakes the model-based controllers."""

from __future__ import annotations

import argparse
import time
from typing import Any

from agents.cli import options
from agents.cli.argtypes import non_negative_float, positive_float
from agents.cli.errors import UsageError
from agents.cli.parser import PROG, add_command, say
from agents.cli.runs import backend_of, check_policies, output_facts, progress, settings, write_card
from agents.eval import policies as policy_names
from agents.eval.breakeven import (
    CROSSING_COLUMNS,
    CROSSINGS_FILE,
    CURVE_COLUMNS,
    DEFAULT_COULOMB,
    DEFAULT_MASS_SCALES,
    DEFAULT_POLICIES,
    FIGURE_FILE,
    crossing_rows,
    crossings,
    curves,
    plot_study,
    run_study,
    study_cells,
    study_episodes,
    study_summary,
    tidy_header,
    tidy_rows,
)
from agents.eval.tables import text_table
from agents.io import OutputDir, atomic_write_csv, atomic_write_json
from two_link_env.scenarios import get_scenario


def _arguments() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument(
        "--policies",
        nargs="+",
        default=list(DEFAULT_POLICIES),
        metavar="POLICY",
        help="policies: model-based controllers and learned agents",
    )
    p.add_argument(
        "--learners",
        nargs="+",
        default=None,
        metavar="POLICY",
        help="the policies whose break-even against every other one is found (default: the "
        "learned ones among --policies: ppo, ppo-robust, agent:PATH)",
    )
    p.add_argument("--scenario", default="random-targets", help="base scenario (nominal plant)")
    p.add_argument(
        "--mass-scales",
        nargs="+",
        type=positive_float,
        default=list(DEFAULT_MASS_SCALES),
        metavar="X",
        help="payload axis: factors on both plant masses, 1 included (the model's)",
    )
    p.add_argument(
        "--coulomb",
        nargs="+",
        type=non_negative_float,
        default=list(DEFAULT_COULOMB),
        metavar="C",
        help="friction axis: Coulomb friction the model does not have, N·m per joint, 0 included",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figure")
    return p


def add_parser(subparsers: Any) -> None:
    """Register ``break-even``."""
    p = add_command(
        subparsers,
        "break-even",
        help="model error at which a learned policy overtakes each controller",
        description="Along two axes of model error through the nominal plant (both plant masses "
        "scaled; Coulomb friction added that the controllers' model does not have), run every "
        "policy with the same seeds in every cell and find where each learner's success rate "
        "and IAE first beat each controller's (linear interpolation between grid points), with "
        "a paired bootstrap interval over episodes. Writes breakeven.csv (every episode), "
        "curves.csv, crossings.csv and crossings.json, figures/breakeven.png.",
        epilog=f"example:\n  {PROG} break-even --policies mpc ctc ppo-robust --mass-scales 0.5 1 "
        "2 4 --coulomb 0 1 3 --episodes 100 --out runs/breakeven",
        parents=[_arguments(), options.episodes("runs/breakeven"), options.backend()],
    )
    p.set_defaults(handler=run)


def _roles(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """``(learners, controllers)`` of the run (one-line errors for a bad choice)."""
    check_policies(args.policies)
    if args.learners is None:
        learners = [p for p in args.policies if policy_names.is_learned_name(p)]
    else:
        stray = [p for p in args.learners if p not in args.policies]
        if stray:
            raise UsageError(f"--learners {stray} must be among --policies {args.policies}")
        learners = list(dict.fromkeys(args.learners))
    controllers = [p for p in args.policies if p not in learners]
    if not learners:
        raise UsageError(
            "break-even needs a learned policy among --policies (ppo, ppo-robust or agent:PATH), "
            "or --learners"
        )
    if not controllers:
        raise UsageError("break-even needs a policy besides the learners among --policies")
    return learners, controllers


def run(args: argparse.Namespace) -> int:
    """Run ``break-even``."""
    started = time.perf_counter()
    learners, controllers = _roles(args)
    base = get_scenario(args.scenario)
    for flag, values, nominal, meaning in (
        ("--mass-scales", args.mass_scales, 1.0, "the model's masses"),
        ("--coulomb", args.coulomb, 0.0, "the model's friction"),
    ):
        if nominal not in values or len(set(values)) < 2:
            raise UsageError(
                f"{flag} must include {nominal:g} ({meaning}) and another value, got "
                f"{' '.join(f'{v:g}' for v in values)}"
            )
    study_cells(base, args.mass_scales, args.coulomb)  # the library's checks, before any run
    out = OutputDir(args.out, args.force)
    with out, backend_of(args) as backend:
        n_ep = base.episodes if args.episodes is None else args.episodes
        total = study_episodes(args.policies, args.mass_scales, args.coulomb, n_ep)
        with progress(total, not args.no_progress, "break-even") as bar:
            results = run_study(
                args.policies,
                base,
                args.mass_scales,
                args.coulomb,
                episodes=n_ep,
                seed=args.seed,
                dt=args.dt,
                on_progress=bar.update,
                backend=backend,
            )
        found = crossings(results, learners, controllers)
        atomic_write_csv(out / "breakeven.csv", tidy_header(), tidy_rows(results))
        table = curves(results)
        atomic_write_csv(out / "curves.csv", CURVE_COLUMNS, [list(r.values()) for r in table])
        atomic_write_csv(out / "crossings.csv", CROSSING_COLUMNS, crossing_rows(found))
        summary = study_summary(
            base, n_ep, learners, controllers, results, found, not args.no_figures
        )
        atomic_write_json(out / CROSSINGS_FILE, summary)
        if not args.no_figures:
            title = (
                f"{', '.join(learners)} against the model-based controllers on {base.name}: "
                f"model error of the plant, {n_ep} episodes per point (same seeds)"
            )
            plot_study(results, found, out.staging / FIGURE_FILE, title=title)
        facts = settings(args, backend, base_resolved=base.to_dict(), **output_facts("none"))
        write_card(out, "break-even", facts, started)
    rows = [[c.metric, c.describe()] for c in found if c.status != "not within the grid"]
    say(args, text_table(["metric", "where the learner overtakes (95 % interval)"], rows))
    say(args, f"wrote {out.path}/ (crossings.csv/json, curves.csv, breakeven.csv, figures/)")
    return 0
