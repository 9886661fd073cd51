"""``two-link-arm compare``: every policy on every scenario, with the same seeds."""

from __future__ import annotations

import argparse
import shutil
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
    policy_specs,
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
    PARETO_FIGURE,
    PROFILE_REFERENCE,
    Comparison,
    comparison,
    equal_actuators,
    pareto_figure,
    tidy_header,
    tidy_rows,
    total_episodes,
)
from agents.eval.figures import plot_scenarios
from agents.eval.palette import colours
from agents.eval.pareto import plot_pareto, plot_pareto_grid
from agents.eval.report_html import standalone_html
from agents.eval.results import Results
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
        help="policies: names, agent:PATH or plug-ins module:attr / file.py:attr (default: every "
        "baseline except mpc-ipopt, the slow reference MPC, the shipped PPO agents and the "
        "policies installed packages add)",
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
        description="Run every policy on every scenario with common random numbers. Prints the "
        "scoreboard (success rate and mean IAE per scenario and policy, the best of each row and "
        "the policies on the front of IAE against torque variation marked) and the smoothness "
        "board (median torque variation, high-frequency power share and CAPS smoothness). "
        "Writes report.html (everything in one file, figures included), summary.md (the boards, "
        "the fronts, every number with its 95 % interval, per-joint tables), summary.json, a "
        "tidy metrics.csv (one row per policy, scenario, episode and joint), and figures/: per "
        "scenario the first episode's error and torque with one panel per policy, and the "
        "Pareto figure of IAE against torque variation; all fronts in pareto.png; the "
        "performance profile.",
        epilog=f"examples:\n  {PROG} compare --out runs/compare --force\n"
        f"  {PROG} compare --policies pid smc smc-bl --scenarios thesis-nominal --out runs/cmp\n"
        f"  {PROG} compare --policies my_pd.py:MyPD pid --scenarios random-targets "
        "--out runs/my-pd",
        parents=[
            _arguments(),
            options.agents(),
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
    check_policies(names, args.trust_pickle)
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
        specs = dict(zip(names, policy_specs(args, names), strict=True))
        with progress(total, not args.no_progress, "compare") as bar:
            ran = run_all_logged(
                out,
                backend,
                [(specs[name], scenario) for name, scenario in pairs],
                args.trajectories,
                keep_first=not args.no_figures or args.video is not None,
                on_progress=bar.update,
            )
        results = {(name, sc.name): r for (name, sc), r in zip(pairs, ran, strict=True)}
        atomic_write_csv(out / "metrics.csv", tidy_header(), tidy_rows(results))
        profile = PROFILE_REFERENCE in names and not args.no_figures
        tables = comparison(results, names, profile=profile, figures=not args.no_figures)
        atomic_write_text(out / "summary.md", tables.markdown)
        atomic_write_json(
            out / "summary.json",
            {
                "results": [r.summary() for r in results.values()],
                "fronts": tables.fronts,
                "probability_of_improvement": tables.improvement,
            },
        )
        if args.video is not None:
            write_videos(args, results, names, scenarios, out)
        if not args.no_figures:
            write_figures(results, names, out, profile)
        html = standalone_html(tables.markdown, out.staging, "Comparison")
        if html is not None:
            atomic_write_text(out / "report.html", html)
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
    say(args, terminal_report(tables, names, scenarios_count=len(scenarios)))
    wrote = "report.html, summary.md, summary.json, metrics.csv, run_card.json"
    if html is None:
        wrote = wrote.replace("report.html, ", "")
    if not args.no_figures:
        wrote += ", figures/"
    if args.trajectories != "none":
        wrote += ", trajectories/"
    say(args, f"wrote {out.path}/ ({wrote})")
    return 0


def write_figures(results: Results, names: list[str], out: OutputDir, profile: bool) -> None:
    """The trajectory and Pareto figures of every scenario, all fronts, the profile."""
    folder = out.staging / "figures"
    colour = colours(names)
    plot_scenarios(results, folder, colour)
    scenarios = list(dict.fromkeys(s for _, s in results))
    for s in scenarios:
        plot_pareto(results, s, out.staging / pareto_figure(s), colour)
    plot_pareto_grid(results, scenarios, out.staging / PARETO_FIGURE, colour)
    if profile:
        plot_performance_profiles(
            results, names, PROFILE_REFERENCE, folder / "performance_profile.png", colour
        )


def _count(n: int, one: str, many: str | None = None) -> str:
    return f"{n} {one if n == 1 else (many or one + 's')}"


def terminal_report(tables: Comparison, names: list[str], *, scenarios_count: int) -> str:
    """What ``compare`` prints: the scoreboard, the smoothness board, the improvements."""
    width = shutil.get_terminal_size((160, 24)).columns
    board, smooth = tables.scoreboard, tables.smoothness
    lines = [
        f"{_count(len(names), 'policy', 'policies')} on {_count(scenarios_count, 'scenario')}, "
        "every policy on the same seeds, plants, starts and disturbances",
        "",
        "SCOREBOARD: success rate and mean IAE (rad·s, both joints); * best of the row (highest "
        "success, then lowest IAE); + on the scenario's front of IAE against torque variation",
        "success: both joints within 0.02 rad of the target over the last 10 % of the episode",
        "",
        board.text(width),
        "SMOOTHNESS, medians over the episodes: TV(τ)/s (N·m/s, both joints), share of the "
        "torque's power above 10 Hz, CAPS smoothness Sm (N·m); lower is smoother",
        "",
        smooth.text(width),
    ]
    if tables.improvement_rows:
        lines += [
            "probability that the policy's IAE on a random episode beats the best classical "
            "controller's (scenarios with >= 20 episodes; 0.5: no difference):",
            "",
            text_table(tables.improvement_header, tables.improvement_rows),
        ]
    lines += [
        "every number with its 95 % interval, settling times, peak torques and per-joint "
        "tables: summary.md and report.html",
    ]
    return "\n".join(lines)
