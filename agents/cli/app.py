"""The ``two-link-arm`` command line: evaluate, compare, sweep, reproduce (and train).

Every subcommand is a thin layer over the library (:mod:`agents.eval.engine`,
:mod:`agents.eval.compare`, :mod:`agents.eval.sweep`, :mod:`agents.thesis`). Results go
under ``--out``: the folder is built beside it and renamed into place at the end, so an
interrupted run leaves no half-written output. User errors (unknown names, bad numbers, bad
files, an occupied ``--out``) print one line and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Final, NoReturn, cast

from agents.cli.argtypes import (
    add_backend_options,
    non_negative_float,
    positive_float,
    positive_int,
    seed_int,
)
from agents.eval import policies as policy_names
from agents.eval.jobs import BackendUnavailableError
from agents.eval.sweep import DEFAULT_AMPLITUDES, DEFAULT_MASS_SCALES, DEFAULT_METRICS
from agents.io import OutputDir, OutputExistsError
from agents.policy.shipped import SHIPPED_AGENTS, shipped_agent_path
from agents.schema import did_you_mean
from two_link_env.scenarios import (
    BUILTIN_SCENARIOS,
    Scenario,
    ScenarioError,
    get_scenario,
)

if TYPE_CHECKING:
    from agents.eval.engine import TrajectoryMode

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


def _settings(args: argparse.Namespace, backend: Any = None, **extra: Any) -> dict[str, Any]:
    skip = {"func", "handler"}
    out = {
        k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k not in skip
    }
    if backend is not None and backend.name == "local":
        out["workers_used"] = backend.last_workers  # what --workers auto chose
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


def _trajectory_sink(out: OutputDir, policy: str, scenario: str, mode: str) -> Any:
    """A writer for ``trajectories/<policy>__<scenario>.<fmt>``; ``None`` when none is written."""
    from agents.eval.outputs import TrajectoryWriter, file_stem

    if mode == "none":
        return None
    return TrajectoryWriter(out.staging / "trajectories", file_stem(policy, scenario))


def _run_logged(
    out: OutputDir,
    policy: Any,
    scenario: Scenario,
    mode: str,
    *,
    keep_first: bool = False,
    **kwargs: Any,
) -> Any:
    """Evaluate one policy on one scenario, streaming its trajectories into ``out``.

    ``keep_first`` keeps episode 0 in the result (for the figures) whatever ``mode`` writes.
    """
    from dataclasses import replace

    from agents.eval.engine import evaluate

    name = policy if isinstance(policy, str) else getattr(policy, "name", type(policy).__name__)
    writer = _trajectory_sink(out, name, scenario.name, mode)
    kept: dict[int, Any] = {}

    def sink(episode: int, trajectory: Any) -> None:
        if writer is not None:
            writer.write(episode, trajectory)
        if keep_first and episode == 0:
            kept[0] = trajectory

    # mode is one of TRAJECTORY_CHOICES (argparse's choices)
    engine_mode = cast(
        "TrajectoryMode", mode if mode != "none" else ("first" if keep_first else "none")
    )
    if writer is None:
        result = evaluate(policy, scenario, trajectories=engine_mode, sink=sink, **kwargs)
    else:
        with writer:
            result = evaluate(policy, scenario, trajectories=engine_mode, sink=sink, **kwargs)
    return replace(result, trajectories=kept)


def _backend(args: argparse.Namespace) -> Any:
    """The evaluation backend of ``--backend`` (a context manager; Ray is imported only here)."""
    from agents.eval.backends import open_backend

    if args.backend == "local":
        for flag in ("address", "shard_episodes"):
            if getattr(args, flag, None) is not None:
                raise UsageError(f"--{flag.replace('_', '-')} needs --backend ray")
        workers = "auto" if args.workers is None else args.workers
        return open_backend("local", workers=workers)
    if args.workers is not None:
        raise UsageError("--workers needs --backend local (Ray schedules its own workers)")
    return open_backend(
        "ray", address=args.address, shard_episodes=getattr(args, "shard_episodes", None)
    )


def _run_all_logged(
    out: OutputDir,
    backend: Any,
    pairs: Sequence[tuple[Any, Scenario]],
    mode: str,
    *,
    keep_first: bool = False,
    on_progress: Any = None,
) -> list[Any]:
    """:func:`_run_logged` for every ``(policy, scenario)``, on ``backend``.

    The local backend in this process streams each evaluation's trajectories to disk as it runs;
    worker processes or Ray run all pairs at once and the trajectories are written after, in the
    same order and form.
    """
    from agents.eval.jobs import EvalJob

    engine_mode = cast(  # mode is one of TRAJECTORY_CHOICES (argparse's choices)
        "TrajectoryMode", mode if mode != "none" else ("first" if keep_first else "none")
    )
    if backend.name == "local":
        # one job per policy: its scenarios that differ only in the plant share a vector env
        members: dict[int, list[int]] = {}
        for k, (p, _) in enumerate(pairs):
            first = next(i for i, (q, _) in enumerate(pairs) if q is p or q == p)
            members.setdefault(first, []).append(k)
        groups = list(members.values())
        jobs = [EvalJob(pairs[g[0]][0], tuple(pairs[k][1] for k in g), engine_mode) for g in groups]
        workers = backend.workers_for(jobs)
        if workers == 1:
            backend.last_workers = 1
            return [
                _run_logged(out, p, sc, mode, keep_first=keep_first, on_progress=on_progress)
                for p, sc in pairs
            ]
        ran_jobs = backend.run(jobs, on_progress, workers=workers)
    else:  # Ray shards each pair's episodes over the cluster
        groups = [[k] for k in range(len(pairs))]
        jobs = [EvalJob(p, (sc,), engine_mode) for p, sc in pairs]
        ran_jobs = backend.run(jobs, on_progress)
    ran: list[Any] = [None] * len(pairs)
    for group, job_results in zip(groups, ran_jobs, strict=True):
        for k, result in zip(group, job_results, strict=True):
            ran[k] = result
    results = []
    for result in ran:
        writer = _trajectory_sink(out, result.policy, result.scenario.name, mode)
        if writer is not None:
            with writer:
                for episode, trajectory in result.trajectories.items():
                    writer.write(episode, trajectory)
        kept = {0: result.trajectories[0]} if keep_first and 0 in result.trajectories else {}
        results.append(result.with_trajectories(kept))
    return results


def _output_facts(mode: str) -> dict[str, Any]:
    from agents.eval.outputs import trajectory_format
    from agents.eval.summary import interval_settings

    return {
        "trajectories": mode,
        "trajectory_format": None if mode == "none" else trajectory_format(),
        "intervals": interval_settings(),
    }


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Run ``evaluate``."""
    from agents.eval.compare import comparison_table
    from agents.eval.tables import text_table
    from agents.io import atomic_write_csv, atomic_write_json

    started = time.perf_counter()
    _check_policies([args.policy])
    scenario = get_scenario(args.scenario).with_overrides(
        episodes=args.episodes, seed=args.seed, dt=args.dt
    )
    out = OutputDir(args.out, args.force)
    with out, _backend(args) as backend:
        with _progress(scenario.episodes, not args.no_progress, args.policy) as bar:
            [result] = _run_all_logged(
                out, backend, [(args.policy, scenario)], args.trajectories,
                on_progress=bar.update,
            )  # fmt: skip
        atomic_write_csv(out / "metrics.csv", result.header(), result.rows())
        atomic_write_json(out / "summary.json", result.summary())
        settings = _settings(
            args, backend, scenario_resolved=scenario.to_dict(), first_seed=scenario.seed,
            episodes_resolved=scenario.episodes, policy_max_torque=list(result.max_torque),
            **_output_facts(args.trajectories),
        )  # fmt: skip
        _write_card(out, "evaluate", settings, started)
    header, rows = comparison_table({(result.policy, scenario.name): result})
    _say(args, text_table(header, rows))
    wrote = "metrics.csv, summary.json, run_card.json"
    if args.trajectories != "none":
        wrote += ", trajectories/"
    _say(args, f"wrote {out.path}/ ({wrote})")
    return 0


# --------------------------------------------------------------------------- compare


def cmd_compare(args: argparse.Namespace) -> int:
    """Run ``compare``."""
    from agents.eval.aggregate import improvement_table, plot_performance_profiles
    from agents.eval.compare import (
        COMPARISON_HEADER,
        comparison_legend,
        comparison_row,
        equal_actuators,
        metric_legend,
        per_joint_table,
        policy_notes,
        tidy_header,
        tidy_rows,
        total_episodes,
    )
    from agents.eval.figures import plot_scenarios
    from agents.eval.tables import markdown_table, text_table
    from agents.io import atomic_write_csv, atomic_write_json, atomic_write_text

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
    _check_policies(names)
    scenarios = [
        s.with_overrides(episodes=args.episodes, seed=args.seed, dt=args.dt)
        for s in _scenarios(args.scenarios)
    ]
    if not args.no_equal_actuators:
        scenarios += equal_actuators(scenarios)
    out = OutputDir(args.out, args.force)
    with out, _backend(args) as backend:
        total = total_episodes(len(names), scenarios, None)
        pairs = [(name, scenario) for scenario in scenarios for name in names]
        with _progress(total, not args.no_progress, "compare") as bar:
            ran = _run_all_logged(
                out, backend, pairs, args.trajectories,
                keep_first=not args.no_figures or args.video is not None, on_progress=bar.update,
            )  # fmt: skip
        results = {(name, sc.name): r for (name, sc), r in zip(pairs, ran, strict=True)}
        atomic_write_csv(out / "metrics.csv", tidy_header(), tidy_rows(results))
        rows = [comparison_row(r.summary()) for r in results.values()]
        header = list(COMPARISON_HEADER)
        jh, jrows = per_joint_table(results)
        agents = [n for n in names if not policy_names.is_classical(n)]
        classical = [n for n in names if policy_names.is_classical(n)]
        ih, irows, improvement = improvement_table(results, agents, classical)
        aggregates = ""
        if irows:
            aggregates = (
                "\n## Probability of improvement\n\nThe probability that an agent's IAE on a "
                "random episode is lower than the best classical controller's (highest success "
                "rate, then lowest mean IAE) on a random episode of the same scenario; 0.5 is no "
                "difference. 95 % bootstrap intervals.\n\n" + markdown_table(ih, irows)
            )
        profile = "ctc" in names and not args.no_figures
        if profile:
            aggregates += (
                "\n## Performance profile\n\n![performance profile](figures/"
                "performance_profile.png)\n\nEach policy's per-episode IAE divided by `ctc`'s "
                "IAE on the same episode, pooled over every scenario: the fraction of episodes at "
                "or below each ratio.\n"
            )
        atomic_write_text(
            out / "summary.md",
            "# Comparison\n\nEvery policy meets the same seeds, plants, starts and disturbances "
            "on each scenario.\n\n"
            + markdown_table(header, rows)
            + "\n"
            + comparison_legend()
            + "\n## Policies\n\n"
            + policy_notes(results)
            + aggregates
            + "\n## Per joint (mean ± std over the episodes)\n\n"
            + markdown_table(jh, jrows)
            + "\n"
            + metric_legend(),
        )
        atomic_write_json(
            out / "summary.json",
            {
                "results": [r.summary() for r in results.values()],
                "probability_of_improvement": improvement,
            },
        )
        if args.video is not None:
            _write_videos(args, results, names, scenarios, out)
        if not args.no_figures:
            plot_scenarios(results, out.staging / "figures")
            if profile:
                plot_performance_profiles(
                    results, names, "ctc", out.staging / "figures" / "performance_profile.png"
                )
        seeds = {s.name: {"first_seed": s.seed, "episodes": s.episodes} for s in scenarios}
        settings = _settings(
            args, backend, policies=names, scenarios_resolved=[s.to_dict() for s in scenarios],
            seeds=seeds, **_output_facts(args.trajectories),
        )  # fmt: skip
        _write_card(out, "compare", settings, started)
    _say(args, text_table(header, rows))
    if irows:
        _say(args, "probability of improvement over the best classical controller (IAE):")
        _say(args, text_table(ih, irows))
    wrote = "metrics.csv, summary.md, summary.json, run_card.json"
    if not args.no_figures:
        wrote += ", figures/"
    if args.trajectories != "none":
        wrote += ", trajectories/"
    _say(args, f"wrote {out.path}/ ({wrote})")
    return 0


VIDEO_DEFAULT: Final = ("pid", "smc", "smc-bl", "ppo")
"""The policies of ``--video`` without names (those that were compared)."""


def _video_policies(args: argparse.Namespace, names: Sequence[str]) -> list[str]:
    chosen = list(args.video) or [p for p in VIDEO_DEFAULT if p in names] or list(names[:4])
    for p in chosen:
        if p not in names:
            raise UsageError(
                f"--video {p!r} is not among the compared policies ({', '.join(names)})"
                f"{did_you_mean(p, list(names))}"
            )
    return chosen


def _write_videos(
    args: argparse.Namespace,
    results: dict,
    names: Sequence[str],
    scenarios: Sequence[Any],
    out: Any,
) -> None:
    """``video/<scenario>.{mp4,gif}``: the chosen policies side by side on each scenario."""
    from agents.eval.outputs import file_stem
    from agents.eval.video import write_video

    chosen = _video_policies(args, names)
    for s in scenarios:
        if s.name not in (args.video_scenarios or [s.name]):
            continue
        write_video(
            [results[(p, s.name)] for p in chosen], out.staging / "video" / file_stem("", s.name),
            max_seconds=args.video_seconds,
        )  # fmt: skip


def _video_arguments(p: argparse.ArgumentParser, scenarios: bool) -> None:
    p.add_argument(
        "--video",
        nargs="*",
        default=None,
        metavar="POLICY",
        help="write video/<scenario>.mp4 and .gif: the named policies (default: pid, smc, "
        "smc-bl and ppo, those compared) side by side on the first episode, drawn by the env's "
        "renderer, with a time stamp; needs pip install 'two-link-arm[video]'",
    )
    p.add_argument(
        "--video-seconds",
        type=positive_float,
        default=None,
        metavar="S",
        help="only the first S seconds of each clip (default: the whole episode)",
    )
    if scenarios:
        p.add_argument(
            "--video-scenarios",
            nargs="+",
            default=None,
            metavar="SCENARIO",
            help="scenarios to film (default: every compared scenario)",
        )


# --------------------------------------------------------------------------- sweep


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run ``sweep``."""
    from agents.eval.sweep import grid, plot_heatmaps, run_sweep, tidy_header, tidy_rows
    from agents.eval.tables import text_table
    from agents.io import atomic_write_csv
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
    with out, _backend(args) as backend:
        n_ep = base.episodes if args.episodes is None else args.episodes
        total = len(args.policies) * len(args.mass_scales) * len(args.amplitudes) * n_ep
        with _progress(total, not args.no_progress, "sweep") as bar:
            results = run_sweep(
                args.policies, base, args.mass_scales, args.amplitudes,
                frequency=args.frequency, episodes=args.episodes, seed=args.seed, dt=args.dt,
                on_progress=bar.update, backend=backend,
            )  # fmt: skip
        atomic_write_csv(out / "sweep.csv", tidy_header(), tidy_rows(results))
        if not args.no_figures:
            plot_heatmaps(results, args.policies, args.metrics, out.staging / "heatmaps")
        settings = _settings(args, backend, base_resolved=base.to_dict(), **_output_facts("none"))
        _write_card(out, "sweep", settings, started)
    metric = args.metrics[0]
    rows = []
    for policy in args.policies:
        scales, _amps, values = grid(results, policy, metric)
        for i, m in enumerate(scales):
            rows.append([policy, f"{m:g}", *(f"{v:.3g}" for v in values[0, i])])
    header = ["policy", "mass x", *(f"{a:g} N·m" for a in args.amplitudes)]
    _say(args, f"{metric}, joint 1 (episode mean), rows: mass scale, columns: amplitude")
    _say(args, text_table(header, rows))
    _say(args, f"wrote {out.path}/ (sweep.csv, heatmaps/, run_card.json)")
    return 0


# --------------------------------------------------------------------------- reproduce


def _reproduce_video(args: argparse.Namespace, ex: Any, out: Any) -> None:
    """``video/thesis-nominal.{mp4,gif}``: the chosen policies on the thesis move."""
    from agents.eval.engine import evaluate
    from agents.eval.video import write_video

    scenario = BUILTIN_SCENARIOS["thesis-nominal"]
    chosen = list(args.video) or [p for p in VIDEO_DEFAULT if policy_names.can_act(p)]
    results = []
    for name in chosen:
        r = ex.results.get((name, scenario.name))
        if r is None:  # not one of the report's policies (e.g. ppo): evaluate it for the clip
            policy_names.check_name(name)
            r = evaluate(name, scenario)
        results.append(r)
    write_video(results, out.staging / "video" / scenario.name, max_seconds=args.video_seconds)


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run ``reproduce``."""
    from agents.eval.tables import text_table
    from agents.io import git_commit, package_version
    from agents.thesis import CLAIM_HEADER, experiment_episodes, run_experiments, write_report

    started = time.perf_counter()
    out = OutputDir(args.out, args.force)
    with out, _backend(args) as backend:
        with _progress(experiment_episodes(), not args.no_progress, "reproduce") as bar:
            ex = run_experiments(on_progress=bar.update, backend=backend)
        git = git_commit()
        header = {
            "package version": package_version(),
            "git commit": "none"
            if git is None
            else git["commit"] + (" (dirty)" if git["dirty"] else ""),
            "control period": f"{ex.dt:g} s (boundary-layer experiment also at {ex.dt_fine:g} s)",
            "wall time of the experiments": f"{time.perf_counter() - started:.1f} s",
            "command": f"{PROG} reproduce --out {args.out}",
        }
        claims = write_report(ex, out.staging, header)
        if args.video is not None:
            _reproduce_video(args, ex, out)
        _write_card(out, "reproduce", _settings(args, backend, dt_fine=ex.dt_fine), started)
    rows = [[c.row()[0], c.claim, c.reading, c.verdict] for c in claims]
    _say(args, text_table([CLAIM_HEADER[0], "claim", "reading", "verdict"], rows))
    _say(args, f"wrote {out.path}/report.md (+ report.html, figures/, claims.csv)")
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
    for name, what in SHIPPED_AGENTS.items():
        here = shipped_agent_path(name) is not None
        print(f"  {name:12s} {what}" + ("" if here else " (absent)"))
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
  {PROG} compare                                # every policy but mpc, every built-in scenario
  {PROG} compare --policies pid smc --scenarios thesis-heavy my_scenario.yaml --out runs/cmp
  {PROG} sweep --policies pid smc-bl --mass-scales 1 2 5 --amplitudes 0 5 --out runs/sweep
  {PROG} reproduce --out report/                # the thesis report (under a minute)

Policies are baseline names ({", ".join(policy_names.baseline_names()) or "none installed"}),
`ppo` and `ppo-robust` (the shipped agents) or `ppo:PATH`. Scenarios are built-in names or
YAML files.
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


def _trajectories(p: argparse.ArgumentParser) -> None:
    from agents.eval.engine import FIRST_EPISODES, TRAJECTORY_CHOICES

    p.add_argument(
        "--trajectories",
        choices=TRAJECTORY_CHOICES,
        default="first",
        help=f"which episodes' trajectories to write: none, the first {FIRST_EPISODES} per "
        "policy and scenario, or all; one file per policy and scenario in trajectories/ "
        "(Parquet if pyarrow is installed, else CSV) (default: first)",
    )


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
        return importlib.import_module("agents.cli.train")
    except ModuleNotFoundError as exc:
        if exc.name != "agents.cli.train":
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
    from two_link_env import __version__

    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("list", help="list policies and scenarios", formatter_class=_Formatter)
    p.set_defaults(handler=cmd_list)

    p = sub.add_parser(
        "evaluate", help="evaluate one policy on one scenario", formatter_class=_Formatter,
        description="Roll out one policy on one scenario, every episode as an arm of one batched "
        "env; write metrics.csv (one row per episode and joint), summary.json (success rate "
        "with its Wilson interval, means and medians with bootstrap intervals), run_card.json "
        "and trajectories/<policy>__<scenario>.{parquet,csv} (columns episode, t, q1, q2, dq1, "
        "dq2, qd1, qd2, tau1, tau2, tau_dist1, tau_dist2).",
        epilog=f"example:\n  {PROG} evaluate --policy pid --scenario thesis-heavy --out runs/pid"
        f"\n  {PROG} evaluate --policy ppo --scenario random-targets --episodes 10000 "
        "--trajectories none --out runs/ppo",
    )  # fmt: skip
    p.add_argument("--policy", required=True, help="baseline name, ppo or ppo:PATH")
    p.add_argument("--scenario", required=True, help="scenario name or YAML file")
    _trajectories(p)
    _common(p, None)
    add_backend_options(p)
    p.set_defaults(handler=cmd_evaluate)

    p = sub.add_parser(
        "compare", help="every policy on every scenario, same seeds", formatter_class=_Formatter,
        description="Run every policy on every scenario with common random numbers; print and "
        "write the comparison table (episodes, success rate with its 95 % Wilson interval, IAE, "
        "settling time and torque variation with 95 % bootstrap intervals, peak torque, torque "
        "limit), a tidy metrics.csv, summary.md, summary.json and one figure per scenario "
        "(angle, error and torque per joint of the first episode, all policies overlaid).",
        epilog=f"example:\n  {PROG} compare --policies pid smc smc-bl --scenarios thesis-nominal",
    )  # fmt: skip
    p.add_argument(
        "--policies",
        nargs="+",
        default=None,
        metavar="POLICY",
        help="policies (default: every baseline except mpc, which is slow, plus the shipped PPO "
        "agent)",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=list(BUILTIN_SCENARIOS),
        metavar="SCENARIO",
        help="scenario names or YAML files",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")  # fmt: skip
    p.add_argument(
        "--no-equal-actuators",
        action="store_true",
        help="skip the equal-actuators reading: by default every scenario whose torque limit is "
        "not 200 N·m (the thesis scenarios: 1e4 N·m) is also run as <scenario>@200Nm, under the "
        "agents' 200 N·m for every policy",
    )
    _trajectories(p)
    _video_arguments(p, scenarios=True)
    _common(p, "runs/compare")
    add_backend_options(p)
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
    add_backend_options(p)
    p.set_defaults(handler=cmd_sweep)

    p = sub.add_parser(
        "reproduce", help="the thesis report: figures, tables, claims", formatter_class=_Formatter,
        description="Run the thesis's experiments and write report.md (+ report.html), "
        "figures/, claims.csv/json and metrics.csv: each claim with its numbers and a verdict "
        "(holds / does not hold / holds only if ...), under both readings of the 10 kg test.",
        epilog=f"example:\n  {PROG} reproduce --out report/",
    )  # fmt: skip
    _video_arguments(p, scenarios=False)
    _out(p, "report")
    add_backend_options(p)
    p.set_defaults(handler=cmd_reproduce)

    train = _train_cli()
    if train is not None:
        train.add_parser(sub)
        importlib.import_module("agents.cli.tune").add_parser(sub)
    return parser


DEBUG_VARIABLE = "TWO_LINK_ARM_DEBUG"
"""Set to 1 to get the traceback of an error that the CLI would print as one line."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``two-link-arm`` console script; returns the exit status.

    Exit status 0 on success; 2 for every error in the user's input, whatever stage finds it
    (arguments, files, settings refused by the env, the controllers or the trainer), printed
    as one line; 130 when interrupted (Ctrl-C or SIGTERM), with no output left behind.
    """
    import os

    # torch (a loaded agent, training) runs one thread unless told otherwise: on a shared
    # machine two threads collapse when another process holds a core
    os.environ.setdefault("TWO_LINK_ARM_TORCH_THREADS", "1")
    prog = PROG
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        handler = getattr(args, "handler", None)
        if handler is None:  # the train subcommand registers its own run(args)
            train = _train_cli()
            if train is None:  # pragma: no cover - argparse only offers train when present
                raise UsageError("the train subcommand is not installed")
            handler = train.run
        prog = f"{PROG} {args.command}"
        return int(handler(args))
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no output was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (
        UsageError, ScenarioError, OutputExistsError, policy_names.UnknownPolicyError,
        BackendUnavailableError,
    ) as exc:  # fmt: skip
        return _usage_error(prog, exc)
    except (ValueError, TypeError) as exc:
        # Every check of the user's input in this project raises ValueError or TypeError with
        # a message that names the setting; it reaches the user as one line.
        if os.environ.get(DEBUG_VARIABLE):
            raise
        return _usage_error(prog, exc)
    except OSError as exc:  # e.g. --out inside a file, or not writable
        if os.environ.get(DEBUG_VARIABLE):
            raise
        where = f" {exc.filename!r}" if exc.filename else ""
        print(f"{prog}: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


def _usage_error(prog: str, exc: BaseException) -> int:
    text = " ".join(str(exc).split()) or type(exc).__name__
    print(f"{prog}: error: {text}", file=sys.stderr)
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
