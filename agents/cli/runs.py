"""What the evaluation subcommands share.

Policy and scenario names, the backend, the progress bar, trajectories streamed into ``--out``,
the videos, and the run card.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Final, cast

from tqdm import tqdm

from agents.cli.errors import UsageError
from agents.eval import policies as policy_names
from agents.eval.backends import open_backend
from agents.eval.engine import TrajectoryMode, evaluate, evaluate_chunks
from agents.eval.jobs import EvalJob
from agents.eval.outputs import TrajectoryWriter, file_stem, trajectory_format
from agents.eval.results import EvalResult, Results, Trajectory
from agents.eval.summary import RunningSummary, interval_settings
from agents.eval.video import write_video
from agents.io import RUN_CARD, OutputDir, atomic_file, atomic_write_json, csv_row, run_card
from agents.schema import did_you_mean
from two_link_env.scenarios import Scenario, get_scenario

VIDEO_DEFAULT: Final = ("pid", "smc", "smc-bl", "ppo")
"""The policies of ``--video`` without names (those that were compared)."""


def progress(total: int, enabled: bool, desc: str) -> Any:
    """A progress bar over ``total`` episodes (off when stderr is not a terminal)."""
    # disable=None: off when stderr is not a terminal (logs, CI); --no-progress forces it off.
    return tqdm(total=total, desc=desc, unit="ep", disable=None if enabled else True, leave=False)


def unique(kind: str, names: Sequence[str]) -> None:
    """Refuse a name given twice (``kind`` names what they are)."""
    repeated = sorted({n for n in names if list(names).count(n) > 1})
    if repeated:
        raise UsageError(f"{kind} named more than once: {', '.join(repeated)}")


def scenarios_named(names: Sequence[str]) -> list[Scenario]:
    """The scenarios of built-in names or YAML files, each once."""
    scenarios = [get_scenario(n) for n in names]
    unique("scenario", [s.name for s in scenarios])
    return scenarios


def check_policies(names: Sequence[str], trust_pickle: bool = False) -> None:
    """Refuse a policy name that does not resolve, one given twice, or an unreadable agent.

    A trained agent is loaded once here, so that a missing or damaged file (or, without
    ``trust_pickle``, a folder without ``policy.npz``) is reported before any work starts.
    """
    unique("policy", names)
    for name in names:
        policy_names.check_agent(name, trust_pickle)


def policy_specs(args: argparse.Namespace, names: Sequence[str]) -> list[Any]:
    """What the engine gets for each of ``names`` (``--trust-pickle`` goes with ``agent:PATH``)."""
    trust = bool(getattr(args, "trust_pickle", False))
    return [policy_names.policy_spec(name, trust) for name in names]


def settings(args: argparse.Namespace, backend: Any = None, **extra: Any) -> dict[str, Any]:
    """Every setting of the run for its run card (the parsed arguments and ``extra``)."""
    skip = {"func", "handler"}
    out = {
        k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k not in skip
    }
    if backend is not None and backend.name == "local":
        out["workers_used"] = backend.last_workers  # what --workers auto chose
    out.update(extra)
    return out


def write_card(out: OutputDir, command: str, settings: dict[str, Any], started: float) -> None:
    """The run card of ``out``, listing its files."""
    files = sorted(str(p.relative_to(out.staging)) for p in out.staging.rglob("*") if p.is_file())
    card = run_card(command, settings, wall_time_s=round(time.perf_counter() - started, 3))
    card["files"] = files
    atomic_write_json(out / RUN_CARD, card)


def output_facts(mode: str) -> dict[str, Any]:
    """What the run card says of the outputs: trajectories, their format, the intervals."""
    return {
        "trajectories": mode,
        "trajectory_format": None if mode == "none" else trajectory_format(),
        "intervals": interval_settings(),
    }


def backend_of(args: argparse.Namespace) -> Any:
    """The evaluation backend of ``--backend`` (a context manager; Ray is imported only there)."""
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


def _trajectory_sink(out: OutputDir, policy: str, scenario: str, mode: str) -> Any:
    """A writer for ``trajectories/<policy>__<scenario>.<fmt>``; ``None`` when none is written."""
    if mode == "none":
        return None
    return TrajectoryWriter(out.staging / "trajectories", file_stem(policy, scenario))


def _engine_mode(mode: str, keep_first: bool) -> TrajectoryMode:
    """What the engine keeps for ``--trajectories mode`` (``first`` for the figures)."""
    # mode is one of TRAJECTORY_CHOICES (argparse's choices)
    return cast("TrajectoryMode", mode if mode != "none" else ("first" if keep_first else "none"))


def _run_logged(
    out: OutputDir,
    policy: Any,
    scenario: Scenario,
    mode: str,
    *,
    keep_first: bool = False,
    **kwargs: Any,
) -> EvalResult:
    """Evaluate one policy on one scenario, streaming its trajectories into ``out``.

    ``keep_first`` keeps episode 0 in the result (for the figures) whatever ``mode`` writes.
    """
    name = policy if isinstance(policy, str) else getattr(policy, "name", type(policy).__name__)
    writer = _trajectory_sink(out, name, scenario.name, mode)
    kept: dict[int, Trajectory] = {}

    def sink(episode: int, trajectory: Trajectory) -> None:
        if writer is not None:
            writer.write(episode, trajectory)
        if keep_first and episode == 0:
            kept[0] = trajectory

    engine_mode = _engine_mode(mode, keep_first)
    if writer is None:
        result = evaluate(policy, scenario, trajectories=engine_mode, sink=sink, **kwargs)
    else:
        with writer:
            result = evaluate(policy, scenario, trajectories=engine_mode, sink=sink, **kwargs)
    return replace(result, trajectories=kept)


def stream_evaluation(
    out: OutputDir,
    policy: Any,
    scenario: Scenario,
    mode: str,
    *,
    on_progress: Any = None,
) -> dict[str, Any]:
    """Evaluate in this process, streaming ``metrics.csv`` and the trajectories into ``out``.

    The episodes run in chunks (:func:`agents.eval.engine.evaluate_chunks`): each chunk's rows
    are written and its per-episode records dropped before the next, and the summary is built
    as they go (:class:`agents.eval.summary.RunningSummary`), so that memory does not grow with
    the number of episodes but by the 24 bytes of episode scores the bootstrap needs.

    Returns:
        The summary (what ``summary.json`` holds), equal to the whole result's.
    """
    name = policy if isinstance(policy, str) else getattr(policy, "name", type(policy).__name__)
    writer = _trajectory_sink(out, name, scenario.name, mode)
    running = RunningSummary(name, scenario.name)
    with contextlib.ExitStack() as stack:
        if writer is not None:
            stack.enter_context(writer)
        csv_file = stack.enter_context(atomic_file(out / "metrics.csv"))
        chunks = evaluate_chunks(
            policy,
            scenario,
            trajectories=_engine_mode(mode, False),
            sink=None if writer is None else writer.write,
            on_progress=on_progress,
        )
        header_written = False
        first = 0
        for part in chunks:
            if not header_written:
                csv_file.write(csv_row(part.header()) + "\n")
                header_written = True
            csv_file.writelines(part.csv_lines(first_episode=first))
            running.add(part)
            first += part.episodes
            del part
    return running.finish()


def run_all_logged(
    out: OutputDir,
    backend: Any,
    pairs: Sequence[tuple[Any, Scenario]],
    mode: str,
    *,
    keep_first: bool = False,
    on_progress: Any = None,
) -> list[EvalResult]:
    """Evaluate every ``(policy, scenario)`` on ``backend``, writing the trajectories into ``out``.

    The local backend in this process streams each evaluation's trajectories to disk as it runs;
    worker processes or Ray run all pairs at once and the trajectories are written after, in the
    same order and form.
    """
    engine_mode = _engine_mode(mode, keep_first)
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


def video_policies(args: argparse.Namespace, names: Sequence[str]) -> list[str]:
    """The policies of ``--video``: those named (each among ``names``), or the default ones."""
    chosen = list(args.video) or [p for p in VIDEO_DEFAULT if p in names] or list(names[:4])
    for p in chosen:
        if p not in names:
            raise UsageError(
                f"--video {p!r} is not among the compared policies ({', '.join(names)})"
                f"{did_you_mean(p, list(names))}"
            )
    return chosen


def write_videos(
    args: argparse.Namespace,
    results: Results,
    names: Sequence[str],
    scenarios: Sequence[Scenario],
    out: OutputDir,
) -> None:
    """``video/<scenario>.{mp4,gif}``: the chosen policies side by side on each scenario."""
    chosen = video_policies(args, names)
    for s in scenarios:
        if s.name not in (args.video_scenarios or [s.name]):
            continue
        write_video(
            [results[(p, s.name)] for p in chosen],
            out.staging / "video" / file_stem("", s.name),
            max_seconds=args.video_seconds,
        )


__all__ = [
    "VIDEO_DEFAULT",
    "backend_of",
    "check_policies",
    "output_facts",
    "policy_specs",
    "progress",
    "run_all_logged",
    "scenarios_named",
    "settings",
    "stream_evaluation",
    "unique",
    "video_policies",
    "write_card",
    "write_videos",
]
