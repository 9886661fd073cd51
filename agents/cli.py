"""The ``two-link-arm`` command line: evaluate, compare, sweep, reproduce (and train).

Every subcommand is a thin layer over the library (:mod:`agents.evaluation`,
:mod:`agents.compare`, :mod:`agents.sweep`, :mod:`agents.report`). Results go under ``--out``:
the folder is built beside it and renamed into place at the end, so an interrupted run leaves no
half-written output. User errors (unknown names, bad numbers, bad files, an occupied ``--out``)
print one line and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, NoReturn

from agents import policies as policy_names
from agents.argtypes import non_negative_float, positive_float, positive_int, seed_int
from agents.io import OutputDir, OutputExistsError
from agents.sweep import DEFAULT_AMPLITUDES, DEFAULT_MASS_SCALES, DEFAULT_METRICS
from two_link_env.scenarios import (
    BUILTIN_SCENARIOS,
    THESIS_SCENARIOS,
    Scenario,
    ScenarioError,
    get_scenario,
)

PROG = "two-link-arm"

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """``argparse`` that reports errors on one line (plus where to get help), exit status 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG sub: error: message (see --help)`` and exit 2."""
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the examples' line breaks; shows a default only where it says something."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default in (None, False, argparse.SUPPRESS)
            or not action.option_strings
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list) else default
        return f"{text} (default: {shown})"


# --------------------------------------------------------------------------- argument types


# --------------------------------------------------------------------------- helpers


def _progress(total: int, enabled: bool, desc: str) -> Any:
    from tqdm import tqdm

    # disable=None: off when stderr is not a terminal (logs, CI); --no-progress forces it off.
    return tqdm(total=total, desc=desc, unit="ep", disable=None if enabled else True, leave=False)


def _unique(kind: str, names: Sequence[str]) -> None:
    repeated = sorted({n for n in names if list(names).count(n) > 1})
    if repeated:
        raise UsageError(f"{kind} named more than once: {', '.join(repeated)}")


def _scenarios(names: Sequence[str]) -> list[Scenario]:
    scenarios = [get_scenario(n) for n in names]
    _unique("scenario", [s.name for s in scenarios])
    return scenarios


def _check_policies(names: Sequence[str]) -> None:
    _unique("policy", names)
    for name in names:
        policy_names.check_name(name)


def _settings(args: argparse.Namespace, **extra: Any) -> dict[str, Any]:
    skip = {"func", "handler"}
    out = {
        k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k not in skip
    }
    out.update(extra)
    return out


def _write_card(out: OutputDir, command: str, settings: dict[str, Any], started: float) -> None:
    from agents.io import RUN_CARD, atomic_write_json, run_card

    files = sorted(str(p.relative_to(out.staging)) for p in out.staging.rglob("*") if p.is_file())
    card = run_card(command, settings, wall_time_s=round(time.perf_counter() - started, 3))
    card["files"] = files
    atomic_write_json(out / RUN_CARD, card)


def _say(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(text, end="" if text.endswith("\n") else "\n")


# --------------------------------------------------------------------------- evaluate


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Run ``evaluate``."""
    from agents.compare import summary_table, text_table
    from agents.evaluation import TRAJECTORY_COLUMNS, evaluate
    from agents.io import atomic_write_csv, atomic_write_json

    started = time.perf_counter()
    _check_policies([args.policy])
    scenario = get_scenario(args.scenario).with_overrides(
        episodes=args.episodes, seed=args.seed, dt=args.dt
    )
    out = OutputDir(args.out, args.force)
    with out:
        with _progress(scenario.episodes, not args.no_progress, args.policy) as bar:
            result = evaluate(args.policy, scenario, on_episode=bar.update)
        atomic_write_csv(out / "metrics.csv", result.header(), result.rows())
        atomic_write_json(out / "summary.json", result.summary())
        for i, tr in enumerate(result.trajectories):
            atomic_write_csv(
                out / "trajectories" / f"episode_{i:04d}.csv", TRAJECTORY_COLUMNS, tr.table()
            )
        settings = _settings(
            args, scenario_resolved=scenario.to_dict(), seeds=result.seeds,
            policy_max_torque=list(result.max_torque),
        )  # fmt: skip
        _write_card(out, "evaluate", settings, started)
    header, rows = summary_table({(result.policy, scenario.name): result})
    _say(args, text_table(header, rows))
    _say(args, f"wrote {out.path}/ (metrics.csv, summary.json, run_card.json, trajectories/)")
    return 0


# --------------------------------------------------------------------------- compare


def cmd_compare(args: argparse.Namespace) -> int:
    """Run ``compare``."""
    from agents.compare import (
        markdown_table,
        metric_legend,
        plot_scenarios,
        run_compare,
        summary_table,
        text_table,
        tidy_header,
        tidy_rows,
        total_episodes,
    )
    from agents.io import atomic_write_csv, atomic_write_json, atomic_write_text

    started = time.perf_counter()
    names = args.policies if args.policies else policy_names.available()
    if not names:
        raise UsageError("no policies available (is the baselines package installed?)")
    _check_policies(names)
    scenarios = _scenarios(args.scenarios)
    out = OutputDir(args.out, args.force)
    with out:
        total = total_episodes(len(names), scenarios, args.episodes)
        with _progress(total, not args.no_progress, "compare") as bar:
            results = run_compare(
                names, scenarios, episodes=args.episodes, seed=args.seed, dt=args.dt,
                on_episode=bar.update,
            )  # fmt: skip
        atomic_write_csv(out / "metrics.csv", tidy_header(), tidy_rows(results))
        header, rows = summary_table(results)
        atomic_write_text(
            out / "summary.md",
            "# Comparison\n\nMean ± std over the episodes (same seeds for every policy).\n\n"
            + markdown_table(header, rows)
            + "\n"
            + metric_legend(),
        )
        atomic_write_json(out / "summary.json", [r.summary() for r in results.values()])
        if not args.no_figures:
            plot_scenarios(results, out.staging / "figures")
        seeds = {
            s.name: s.with_overrides(episodes=args.episodes, seed=args.seed).seeds()
            for s in scenarios
        }
        settings = _settings(
            args, policies=names, scenarios_resolved=[s.to_dict() for s in scenarios], seeds=seeds
        )
        _write_card(out, "compare", settings, started)
    _say(args, text_table(header, rows))
    _say(
        args, f"wrote {out.path}/ (metrics.csv, summary.md, summary.json, figures/, run_card.json)"
    )
    return 0


# --------------------------------------------------------------------------- sweep


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run ``sweep``."""
    from agents.compare import text_table
    from agents.io import atomic_write_csv
    from agents.sweep import grid, plot_heatmap, run_sweep, tidy_header, tidy_rows
    from two_link_env.metrics import METRIC_NAMES

    started = time.perf_counter()
    _check_policies(args.policies)
    args.mass_scales = list(dict.fromkeys(args.mass_scales))  # a repeated cell adds nothing
    args.amplitudes = list(dict.fromkeys(args.amplitudes))
    unknown = [m for m in args.metrics if m not in METRIC_NAMES]
    if unknown:
        raise UsageError(f"unknown metric(s) {unknown}; valid: {', '.join(METRIC_NAMES)}")
    base = get_scenario(args.scenario)
    out = OutputDir(args.out, args.force)
    with out:
        n_ep = base.episodes if args.episodes is None else args.episodes
        total = len(args.policies) * len(args.mass_scales) * len(args.amplitudes) * n_ep
        with _progress(total, not args.no_progress, "sweep") as bar:
            results = run_sweep(
                args.policies, base, args.mass_scales, args.amplitudes,
                frequency=args.frequency, episodes=args.episodes, seed=args.seed, dt=args.dt,
                on_episode=bar.update,
            )  # fmt: skip
        atomic_write_csv(out / "sweep.csv", tidy_header(), tidy_rows(results))
        if not args.no_figures:
            for policy in args.policies:
                for metric in args.metrics:
                    plot_heatmap(
                        results,
                        policy,
                        metric,
                        out.staging / "heatmaps" / f"{metric}__{policy}.png",
                    )
        _write_card(out, "sweep", _settings(args, base_resolved=base.to_dict()), started)
    metric = args.metrics[0]
    rows = []
    for policy in args.policies:
        scales, _amps, values = grid(results, policy, metric, 1)
        for i, m in enumerate(scales):
            rows.append([policy, f"{m:g}", *(f"{v:.3g}" for v in values[i])])
    header = ["policy", "mass x", *(f"{a:g} N·m" for a in args.amplitudes)]
    _say(args, f"{metric}, joint 1 (episode mean), rows: mass scale, columns: amplitude")
    _say(args, text_table(header, rows))
    _say(args, f"wrote {out.path}/ (sweep.csv, heatmaps/, run_card.json)")
    return 0


# --------------------------------------------------------------------------- reproduce


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run ``reproduce``."""
    from agents.compare import text_table
    from agents.io import git_commit, package_version
    from agents.report import CLAIM_HEADER, experiment_episodes, run_experiments, write_report

    started = time.perf_counter()
    out = OutputDir(args.out, args.force)
    with out:
        with _progress(experiment_episodes(), not args.no_progress, "reproduce") as bar:
            ex = run_experiments(on_episode=bar.update)
        git = git_commit()
        header = {
            "package version": package_version(),
            "git commit": "none"
            if git is None
            else git["commit"] + (" (dirty)" if git["dirty"] else ""),
            "control period": f"{ex.dt:g} s (boundary-layer experiment also at {ex.dt_fine:g} s)",
            "simulation time": f"{time.perf_counter() - started:.1f} s",
            "command": f"{PROG} reproduce --out {args.out}",
        }
        claims = write_report(ex, out.staging, header)
        _write_card(out, "reproduce", _settings(args, dt_fine=ex.dt_fine), started)
    wall = time.perf_counter() - started
    rows = [[c.row()[0], c.claim, c.reading, c.verdict] for c in claims]
    _say(args, text_table([CLAIM_HEADER[0], "claim", "reading", "verdict"], rows))
    _say(args, f"wrote {out.path}/report.md (+ report.html, figures/, claims.csv) in {wall:.1f} s")
    return 0


# --------------------------------------------------------------------------- list


def cmd_list(args: argparse.Namespace) -> int:
    """Run ``list``."""
    del args
    print("policies:")
    try:
        import baselines

        for name, text in baselines.describe().items():
            print(f"  {name:12s} {text}")
    except ModuleNotFoundError as exc:
        if exc.name != "baselines":
            raise
    shipped = policy_names.shipped_agent_path()
    print(f"  {'ppo':12s} the shipped PPO agent" + ("" if shipped else " (not in this install)"))
    print(f"  {'ppo:PATH':12s} a trained agent saved by `{PROG} train`")
    print("scenarios:")
    for name, s in BUILTIN_SCENARIOS.items():
        print(f"  {name:20s} {s.description}")
    print("  PATH.yaml            a scenario file (see two_link_env.scenarios.load_scenario)")
    return 0


# --------------------------------------------------------------------------- the parser

EPILOG = f"""\
examples:
  {PROG} list                                   # policies and scenarios
  {PROG} evaluate --policy smc-bl --scenario thesis-nominal --out runs/smc
  {PROG} evaluate --policy ppo:runs/ppo/model.zip --scenario random-targets --out runs/ev
  {PROG} compare                                # baselines (+ shipped PPO), thesis scenarios
  {PROG} compare --policies pid smc --scenarios thesis-heavy my_scenario.yaml --out runs/cmp
  {PROG} sweep --policies pid smc-bl --mass-scales 1 2 5 --amplitudes 0 5 --out runs/sweep
  {PROG} reproduce --out report/                # the thesis report (under a minute)

Policies are baseline names ({", ".join(policy_names.baseline_names()) or "none installed"}),
`ppo` (the shipped agent) or `ppo:PATH`. Scenarios are built-in names or YAML files.
Every policy in a run meets the same seeds: episode i of a scenario is reset with seed + i.
Exit status: 0 on success, 2 on a usage error, 130 when interrupted.
"""


def _common(p: argparse.ArgumentParser, out_default: str | None) -> None:
    p.add_argument(
        "--episodes",
        type=positive_int,
        default=None,
        help="episodes per scenario (default: the scenario's own)",
    )
    p.add_argument(
        "--seed",
        type=seed_int,
        default=None,
        help="base seed; episode i uses seed + i (default: the scenario's own)",
    )
    p.add_argument(
        "--dt",
        type=positive_float,
        default=None,
        help="control period in s; episodes keep their duration (default: scenario's)",
    )
    _out(p, out_default)  # fmt: skip


def _out(p: argparse.ArgumentParser, out_default: str | None) -> None:
    p.add_argument(
        "--out",
        type=Path,
        default=out_default,
        required=out_default is None,
        help="output folder (must not exist or be empty, unless --force)",
    )
    p.add_argument(
        "--force", action="store_true", help="replace an earlier two-link-arm output in --out"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")


def _train_cli() -> ModuleType | None:
    """The ``train`` subcommand's module (the PPO helper's), or ``None`` if not installed."""
    try:
        return importlib.import_module("agents.train_cli")
    except ModuleNotFoundError as exc:
        if exc.name != "agents.train_cli":
            raise
        return None


def build_parser() -> argparse.ArgumentParser:
    """The ``two-link-arm`` argument parser with every subcommand."""
    parser = _Parser(
        prog=PROG,
        description="Evaluate, compare and reproduce controllers of a planar two-link arm "
        "(PID, sliding mode, computed torque, PPO) on named scenarios.",
        epilog=EPILOG,
        formatter_class=_Formatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("list", help="list policies and scenarios", formatter_class=_Formatter)
    p.set_defaults(handler=cmd_list)

    p = sub.add_parser(
        "evaluate", help="evaluate one policy on one scenario", formatter_class=_Formatter,
        description="Roll out one policy on one scenario; write metrics.csv (one row per episode "
        "and joint), summary.json, run_card.json and trajectories/episode_XXXX.csv (t, q1, q2, "
        "dq1, dq2, qd1, qd2, tau1, tau2, tau_dist1, tau_dist2).",
        epilog=f"example:\n  {PROG} evaluate --policy pid --scenario thesis-heavy --out runs/pid",
    )  # fmt: skip
    p.add_argument("--policy", required=True, help="baseline name, ppo or ppo:PATH")
    p.add_argument("--scenario", required=True, help="scenario name or YAML file")
    _common(p, None)
    p.set_defaults(handler=cmd_evaluate)

    p = sub.add_parser(
        "compare", help="every policy on every scenario, same seeds", formatter_class=_Formatter,
        description="Run every policy on every scenario with common random numbers; write a tidy "
        "metrics.csv, summary.md (Markdown table), summary.json and one figure per scenario "
        "(angle, error and torque per joint, all policies overlaid).",
        epilog=f"example:\n  {PROG} compare --policies pid smc smc-bl --scenarios thesis-nominal",
    )  # fmt: skip
    p.add_argument(
        "--policies",
        nargs="+",
        default=None,
        metavar="POLICY",
        help="policies (default: every baseline, plus the shipped PPO agent if any)",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=list(THESIS_SCENARIOS),
        metavar="SCENARIO",
        help="scenario names or YAML files",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")  # fmt: skip
    _common(p, "runs/compare")
    p.set_defaults(handler=cmd_compare)

    p = sub.add_parser(
        "sweep", help="grid: plant mass scale x disturbance amplitude", formatter_class=_Formatter,
        description="Scale both plant masses (the controllers' model stays the base scenario's) "
        "and add a sinusoidal disturbance on both joints; every cell uses the same seeds. Writes "
        "sweep.csv and heatmaps/<metric>__<policy>.png.",
        epilog=f"example:\n  {PROG} sweep --policies pid smc-bl --mass-scales 0.5 1 2 "
        "--amplitudes 0 2 5",
    )  # fmt: skip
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
    p.add_argument("--no-figures", action="store_true", help="skip the heatmaps")  # fmt: skip
    _common(p, "runs/sweep")
    p.set_defaults(handler=cmd_sweep)

    p = sub.add_parser(
        "reproduce", help="the thesis report: figures, tables, claims", formatter_class=_Formatter,
        description="Run the thesis's experiments (SPEC §7) and write report.md (+ report.html), "
        "figures/, claims.csv/json and metrics.csv: each claim with its numbers and a verdict "
        "(holds / does not hold / holds only if ...), under both readings of the 10 kg test.",
        epilog=f"example:\n  {PROG} reproduce --out report/",
    )  # fmt: skip
    _out(p, "report")
    p.set_defaults(handler=cmd_reproduce)

    train = _train_cli()
    if train is not None:
        train.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``two-link-arm`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:  # the train subcommand registers its own run(args)
        train = _train_cli()
        handler = train.run
    prog = f"{PROG} {args.command}"
    try:
        return int(handler(args))
    except (UsageError, ScenarioError, OutputExistsError, policy_names.UnknownPolicyError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # e.g. --out inside a file, or not writable
        where = f" {exc.filename!r}" if exc.filename else ""
        print(f"{prog}: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no output was written", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
