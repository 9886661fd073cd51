"""``two-link-arm sweep``: a grid of plant mass scale x disturbance amplitude."""

from __future__ import annotations

import argparse
import time
from typing import Any

from agents.cli import options
from agents.cli.argtypes import non_negative_float, positive_float
from agents.cli.errors import UsageError
from agents.cli.parser import PROG, add_command, say
from agents.cli.runs import backend_of, check_policies, output_facts, progress, settings, write_card
from agents.eval.sweep import (
    DEFAULT_AMPLITUDES,
    DEFAULT_MASS_SCALES,
    DEFAULT_METRICS,
    grid,
    plot_heatmaps,
    run_sweep,
    tidy_header,
    tidy_rows,
)
from agents.eval.tables import text_table
from agents.io import OutputDir, atomic_write_csv
from two_link_env.metrics import METRIC_NAMES
from two_link_env.scenarios import get_scenario


def _arguments() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument(
        "--policies",
        nargs="+",
        default=["pid", "smc", "smc-bl", "ctc"],
        metavar="POLICY",
        help="policies",
    )
    p.add_argument("--scenario", default="thesis-nominal", help="base scenario")
    p.add_argument(
        "--mass-scales",
        nargs="+",
        type=positive_float,
        default=list(DEFAULT_MASS_SCALES),
        metavar="X",
        help="factors on both plant masses",
    )
    p.add_argument(
        "--amplitudes",
        nargs="+",
        type=non_negative_float,
        default=list(DEFAULT_AMPLITUDES),
        metavar="A",
        help="sinusoidal disturbance amplitudes (N·m)",
    )
    p.add_argument(
        "--frequency", type=positive_float, default=1.0, help="disturbance frequency (Hz)"
    )
    p.add_argument(
        "--metrics",
        nargs="+",
        default=list(DEFAULT_METRICS),
        metavar="METRIC",
        help="metrics to draw as heatmaps",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the heatmaps")
    return p


def add_parser(subparsers: Any) -> None:
    """Register ``sweep``."""
    p = add_command(
        subparsers,
        "sweep",
        help="grid: plant mass scale x disturbance amplitude",
        description="Scale both plant masses (the controllers' model stays the base scenario's) "
        "and add a sinusoidal disturbance on both joints; every cell uses the same seeds. Writes "
        "sweep.csv and heatmaps/<metric>__<policy>.png.",
        epilog=f"example:\n  {PROG} sweep --policies pid smc-bl --mass-scales 0.5 1 2 "
        "--amplitudes 0 2 5",
        parents=[_arguments(), options.episodes("runs/sweep"), options.backend()],
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``sweep``."""
    started = time.perf_counter()
    check_policies(args.policies)
    args.mass_scales = list(dict.fromkeys(args.mass_scales))  # a repeated cell adds nothing
    args.amplitudes = list(dict.fromkeys(args.amplitudes))
    unknown = [m for m in args.metrics if m not in METRIC_NAMES]
    if unknown:
        raise UsageError(f"unknown metric(s) {unknown}; valid: {', '.join(METRIC_NAMES)}")
    base = get_scenario(args.scenario)
    out = OutputDir(args.out, args.force)
    with out, backend_of(args) as backend:
        n_ep = base.episodes if args.episodes is None else args.episodes
        total = len(args.policies) * len(args.mass_scales) * len(args.amplitudes) * n_ep
        with progress(total, not args.no_progress, "sweep") as bar:
            results = run_sweep(
                args.policies,
                base,
                args.mass_scales,
                args.amplitudes,
                frequency=args.frequency,
                episodes=args.episodes,
                seed=args.seed,
                dt=args.dt,
                on_progress=bar.update,
                backend=backend,
            )
        atomic_write_csv(out / "sweep.csv", tidy_header(), tidy_rows(results))
        if not args.no_figures:
            plot_heatmaps(results, args.policies, args.metrics, out.staging / "heatmaps")
        facts = settings(args, backend, base_resolved=base.to_dict(), **output_facts("none"))
        write_card(out, "sweep", facts, started)
    metric = args.metrics[0]
    rows = []
    for policy in args.policies:
        scales, _amps, values = grid(results, policy, metric)
        for i, m in enumerate(scales):
            rows.append([policy, f"{m:g}", *(f"{v:.3g}" for v in values[0, i])])
    header = ["policy", "mass x", *(f"{a:g} N·m" for a in args.amplitudes)]
    say(args, f"{metric}, joint 1 (episode mean), rows: mass scale, columns: amplitude")
    say(args, text_table(header, rows))
    say(args, f"wrote {out.path}/ (sweep.csv, heatmaps/, run_card.json)")
    return 0
