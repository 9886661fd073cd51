"""``two-link-arm reproduce``: the thesis report (:mod:`agents.thesis`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agents.cli import options
from agents.cli.errors import UsageError
from agents.cli.parser import PROG, add_command, say
from agents.cli.runs import VIDEO_DEFAULT, backend_of, progress, settings, write_card
from agents.eval import policies as policy_names
from agents.eval.breakeven import load_study
from agents.eval.engine import evaluate
from agents.eval.tables import text_table
from agents.eval.video import write_video
from agents.io import OutputDir, git_commit, package_version
from agents.thesis import (
    CLAIM_HEADER,
    Experiments,
    experiment_episodes,
    run_experiments,
    write_report,
)
from two_link_env.scenarios import BUILTIN_SCENARIOS


def add_parser(subparsers: Any) -> None:
    """Register ``reproduce``."""
    p = add_command(
        subparsers,
        "reproduce",
        help="the thesis report: figures, tables, claims",
        description="Run the thesis's experiments and write report.md (+ report.html), "
        "figures/, claims.csv/json and metrics.csv: each claim with its numbers and a verdict "
        "(holds / does not hold / holds only if ...), under both readings of the 10 kg test.",
        epilog=f"example:\n  {PROG} reproduce --out report/",
        parents=[options.video(scenarios=False), options.output("report"), options.backend()],
    )
    p.add_argument(
        "--break-even",
        type=Path,
        default=None,
        metavar="DIR",
        help="a finished `two-link-arm break-even` output to include in the section beyond the "
        "thesis (its crossings.json and figure)",
    )
    p.set_defaults(handler=run)


def _video(args: argparse.Namespace, ex: Experiments, out: OutputDir) -> None:
    """``video/thesis-nominal.{mp4,gif}``: the chosen policies on the thesis move."""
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


def run(args: argparse.Namespace) -> int:
    """Run ``reproduce``."""
    started = time.perf_counter()
    study = None
    if args.break_even is not None:
        try:
            study = load_study(args.break_even)
        except ValueError as exc:
            raise UsageError(f"--break-even: {exc}") from None
    out = OutputDir(args.out, args.force)
    with out, backend_of(args) as backend:
        with progress(experiment_episodes(), not args.no_progress, "reproduce") as bar:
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
        claims = write_report(ex, out.staging, header, study)
        if args.video is not None:
            _video(args, ex, out)
        write_card(out, "reproduce", settings(args, backend, dt_fine=ex.dt_fine), started)
    rows = [[c.row()[0], c.claim, c.reading, c.verdict] for c in claims]
    say(args, text_table([CLAIM_HEADER[0], "claim", "reading", "verdict"], rows))
    say(args, f"wrote {out.path}/report.md (+ report.html, figures/, claims.csv)")
    return 0
