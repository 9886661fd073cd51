"""Arguments shared by several subcommands, as argparse parents (``parents=[...]``).

Each function returns a new parent parser (no ``--help`` of its own) that a subcommand lists in
its ``parents``; its arguments then appear in the subcommand's help, in the order given.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.cli.argtypes import (
    backend_name,
    positive_float,
    positive_int,
    seed_int,
    worker_count,
)
from agents.eval.engine import FIRST_EPISODES, TRAJECTORY_CHOICES


def _parent() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(add_help=False)


def _add_output(p: argparse.ArgumentParser, out_default: str | None) -> None:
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


def output(out_default: str | None) -> argparse.ArgumentParser:
    """``--out`` (required without a default), ``--force``, ``--no-progress``, ``-q``."""
    p = _parent()
    _add_output(p, out_default)
    return p


def episodes(out_default: str | None) -> argparse.ArgumentParser:
    """``--episodes``, ``--seed``, ``--dt`` (the scenario's overrides), then :func:`output`'s."""
    p = _parent()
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
    _add_output(p, out_default)
    return p


def trajectories() -> argparse.ArgumentParser:
    """``--trajectories none|first|all``."""
    p = _parent()
    p.add_argument(
        "--trajectories",
        choices=TRAJECTORY_CHOICES,
        default="first",
        help=f"which episodes' trajectories to write: none, the first {FIRST_EPISODES} per "
        "policy and scenario, or all; one file per policy and scenario in trajectories/ "
        "(Parquet if pyarrow is installed, else CSV) (default: first)",
    )
    return p


def video(scenarios: bool) -> argparse.ArgumentParser:
    """``--video [POLICY ...]``, ``--video-seconds``, and ``--video-scenarios`` if ``scenarios``."""
    p = _parent()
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
    return p


def agents() -> argparse.ArgumentParser:
    """``--trust-pickle``: read trained agents from their pickles (folders without policy.npz)."""
    p = _parent()
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="read an agent folder (agent:PATH) that has no policy.npz from its model.zip and "
        "vecnormalize.pkl: pickles, which run code when read; only for folders you trust "
        "(without it, only agent.json and policy.npz are read, as data)",
    )
    return p


def backend(*, shards: bool = True, workers: bool = True) -> argparse.ArgumentParser:
    """``--backend`` and ``--address``, and ``--workers`` and ``--shard-episodes`` if asked for."""
    p = _parent()
    p.add_argument(
        "--backend",
        type=backend_name,
        default="local",
        metavar="{local,ray}",
        help="where the work runs: on this machine, or as Ray tasks (needs the ray extra: "
        'pip install "two-link-arm[ray]") (default: %(default)s)',
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --backend ray: the cluster to join, 'auto' (a running cluster), HOST:PORT or "
        "ray://HOST:PORT (default: RAY_ADDRESS if set, else a new local Ray instance sized to "
        "this machine)",
    )
    if workers:
        p.add_argument(
            "--workers",
            type=worker_count,
            default=None,
            metavar="N",
            help="with --backend local: worker processes of this machine, each running whole "
            "evaluations with one thread (results do not depend on it), or 'auto': one per idle "
            "CPU (CPUs not kept busy by other work, at most 8) when there is enough work to pay "
            "for their start-up (default: auto)",
        )
    if shards:
        p.add_argument(
            "--shard-episodes",
            type=positive_int,
            default=None,
            metavar="N",
            help="with --backend ray: episodes per Ray task (default: about 4 tasks per CPU of "
            "the cluster)",
        )
    return p


__all__ = ["agents", "backend", "episodes", "output", "trajectories", "video"]
