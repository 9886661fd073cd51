"""``two-link-arm compare``: every policy on every scenario, with the same seeds."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from agents.cli import options
from agents.cli.errors import UsageError
from agents.cli.parser import PROG, add_command, say
from agents.cli.runs import (
    backend_of,
    check_policies,
    output_facts,
    progress,
    run_all_logged,
    scenarios_named,
    settings,
    write_card,
    write_videos,
)
from agents.eval import policies as policy_names
from agents.eval.aggregate import plot_performance_profiles
from agents.eval.compare import (
    PROFILE_REFERENCE,
    comparison,
    equal_actuators,
    tidy_header,
    tidy_rows,
    total_episodes,
)
from agents.eval.figures import plot_scenarios
from agents.eval.tables import text_table
from agents.io import OutputDir, atomic_write_csv, atomic_write_json, atomic_write_text
from two_link_env.scenarios import BUILTIN_SCENARIOS


def _arguments() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument(
        "--policies",
        nargs="+",
        default=None,
        metavar="POLICY",
        help="policies (default: every baseline except mpc-ipopt, the slow reference MPC, plus "
        "the shipped PPO agents)",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=list(BUILTIN_SCENARIOS),
        metavar="SCENARIO",
        help="scenario names or YAML files",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument(
        "--no-equal-actuators",
        action="store_true",
        help="skip the equal-actuators reading: by default every scenario whose torque limit is "
        "not 200 N·m (the thesis scenarios: 1e4 N·m) is also run as <scenario>@200Nm, under the "
        "agents' 200 N·m for every policy",
    )
    return p


def add_parser(subparsers: Any) -> None:
    """Register ``compare``."""
    p = add_command(
        subparsers,
        "compare",
        help="every policy on every scenario, same seeds",
        description="Run every policy on every scenario with common random numbers; print and "
        "write the comparison table (episodes, success rate with its 95 % Wilson interval, IAE, "
        "settling time and torque variation with 95 % bootstrap intervals, peak torque, torque "
        "limit), a tidy metrics.csv, summary.md, summary.json and one figure per scenario "
        "(angle, error and torque per joint of the first episode, all policies overlaid).",
        epilog=f"example:\n  {PROG} compare --policies pid smc smc-bl --scenarios thesis-nominal",
        parents=[
            _arguments(),
            options.trajectories(),
            options.video(scenarios=True),
            options.episodes("runs/compare"),
            options.backend(),
        ],
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run ``compare``."""
    started = time.perf_counter()
    names = args.policies if args.policies else policy_names.default_policies()
    left_out = [
        n for n in policy_names.available() if n not in names + list(policy_names.NOT_BY_DEFAULT)
    ]
    if not args.policies and left_out:
        print(
            f"{PROG} compare: note: {', '.join(left_out)} left out (they need the RL extra: "
            "pip install 'two-link-arm[rl]')",
            file=sys.stderr,
        )
    if not names:
        raise UsageError("no policies available (is the baselines package installed?)")
    check_policies(names)
    scenarios = [
        s.with_overrides(episodes=args.episodes, seed=args.seed, dt=args.dt)
        for s in scenarios_named(args.scenarios)
    ]
    if not args.no_equal_actuators:
        scenarios += equal_actuators(scenarios)
    out = OutputDir(args.out, args.force)
    with out, backend_of(args) as backend:
        total = total_episodes(len(names), scenarios, None)
        pairs = [(name, scenario) for scenario in scenarios for name in names]
        with progress(total, not args.no_progress, "compare") as bar:
            ran = run_all_logged(
                out,
                backend,
                pairs,
                args.trajectories,
                keep_first=not args.no_figures or args.video is not None,
                on_progress=bar.update,
            )
        results = {(name, sc.name): r for (name, sc), r in zip(pairs, ran, strict=True)}
        atomic_write_csv(out / "metrics.csv", tidy_header(), tidy_rows(results))
        profile = PROFILE_REFERENCE in names and not args.no_figures
        tables = comparison(results, names, profile=profile)
        atomic_write_text(out / "summary.md", tables.markdown)
        atomic_write_json(
            out / "summary.json",
            {
                "results": [r.summary() for r in results.values()],
                "probability_of_improvement": tables.improvement,
            },
        )
        if args.video is not None:
            write_videos(args, results, names, scenarios, out)
        if not args.no_figures:
            plot_scenarios(results, out.staging / "figures")
            if profile:
                plot_performance_profiles(
                    results,
                    names,
                    PROFILE_REFERENCE,
                    out.staging / "figures" / "performance_profile.png",
                )
        seeds = {s.name: {"first_seed": s.seed, "episodes": s.episodes} for s in scenarios}
        facts = settings(
            args,
            backend,
            policies=names,
            scenarios_resolved=[s.to_dict() for s in scenarios],
            seeds=seeds,
            **output_facts(args.trajectories),
        )
        write_card(out, "compare", facts, started)
    say(args, text_table(tables.header, tables.rows))
    if tables.improvement_rows:
        say(args, "probability of improvement over the best classical controller (IAE):")
        say(args, text_table(tables.improvement_header, tables.improvement_rows))
    wrote = "metrics.csv, summary.md, summary.json, run_card.json"
    if not args.no_figures:
        wrote += ", figures/"
    if args.trajectories != "none":
        wrote += ", trajectories/"
    say(args, f"wrote {out.path}/ ({wrote})")
    return 0
