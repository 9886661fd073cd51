"""``two-link-arm evaluate``: one policy on one scenario."""

from __future__ import annotations

import argparse
import time
from typing import Any

from agents.cli import options
from agents.cli.parser import PROG, add_command, say
from agents.cli.runs import (
    backend_of,
    check_policies,
    output_facts,
    policy_specs,
    progress,
    run_all_logged,
    settings,
    stream_evaluation,
    write_card,
)
from agents.eval.compare import COMPARISON_HEADER, comparison_row
from agents.eval.tables import text_table
from agents.io import OutputDir, atomic_write_csv_lines, atomic_write_json
from two_link_env.scenarios import get_scenario


def _arguments() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument(
        "--policy",
        required=True,
        help="baseline name, ppo, ppo-robust, agent:PATH (ppo:PATH), or a plug-in module:attr or "
        "file.py:attr",
    )
    p.add_argument("--scenario", required=True, help="scenario name or YAML file")
    return p


def add_parser(subparsers: Any) -> None:
    """Register ``evaluate``."""
    p = add_command(
        subparsers,
        "evaluate",
        help="evaluate one policy on one scenario",
        description="Roll out one policy on one scenario, every episode as an arm of one batched "
        "env; write metrics.csv (one row per episode and joint), summary.json (success rate "
        "with its Wilson interval, means and medians with bootstrap intervals), run_card.json "
        "and trajectories/<policy>__<scenario>.{parquet,csv} (columns episode, t, q1, q2, dq1, "
        "dq2, qd1, qd2, tau1, tau2, tau_dist1, tau_dist2).",
        epilog=f"example:\n  {PROG} evaluate --policy pid --scenario thesis-heavy --out runs/pid"
        f"\n  {PROG} evaluate --policy ppo --scenario random-targets --episodes 10000 "
        "--trajectories none --out runs/ppo",
        parents=[
            _arguments(),
            options.agents(),
            options.trajectories(),
            options.episodes(None),
            options.backend(),
        ],
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``evaluate``."""
    started = time.perf_counter()
    check_policies([args.policy], args.trust_pickle)
    scenario = get_scenario(args.scenario).with_overrides(
        episodes=args.episodes, seed=args.seed, dt=args.dt
    )
    out = OutputDir(args.out, args.force)
    [policy] = policy_specs(args, [args.policy])
    with out, backend_of(args) as backend:
        with progress(scenario.episodes, not args.no_progress, args.policy) as bar:
            if backend.name == "local":  # in this process, in bounded memory
                backend.last_workers = 1
                summary = stream_evaluation(
                    out, policy, scenario, args.trajectories, on_progress=bar.update
                )
            else:
                [result] = run_all_logged(
                    out, backend, [(policy, scenario)], args.trajectories, on_progress=bar.update
                )
                atomic_write_csv_lines(out / "metrics.csv", result.header(), result.csv_lines())
                summary = result.summary()
        atomic_write_json(out / "summary.json", summary)
        facts = settings(
            args,
            backend,
            scenario_resolved=scenario.to_dict(),
            first_seed=scenario.seed,
            episodes_resolved=scenario.episodes,
            policy_max_torque=list(summary["max_torque"]),
            **output_facts(args.trajectories),
        )
        write_card(out, "evaluate", facts, started)
    say(args, text_table(list(COMPARISON_HEADER), [comparison_row(summary)]))
    wrote = "metrics.csv, summary.json, run_card.json"
    if args.trajectories != "none":
        wrote += ", trajectories/"
    say(args, f"wrote {out.path}/ ({wrote})")
    return 0
