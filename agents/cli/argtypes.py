"""argparse ``type`` functions shared by the command lines (range stated in every error)."""

from __future__ import annotations

import argparse
import math
from typing import Any


def number_type(kind: type, minimum: float, *, strict: bool = False) -> Any:
    """An argparse ``type``: a finite ``kind`` (int or float) ``>= minimum`` (``>`` if strict).

    The error message states the allowed range; argparse names the option.
    """
    bound = f"{'>' if strict else '>='} {minimum:g}"
    what = f"{'an integer' if kind is int else 'a finite number'} {bound}"

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not math.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    parse.__name__ = f"{kind.__name__} {bound}"  # what argparse shows as the type's name
    return parse


positive_int = number_type(int, 1)
seed_int = number_type(int, 0)
positive_float = number_type(float, 0.0, strict=True)
non_negative_float = number_type(float, 0.0)


OLD_TRAIN_BACKENDS = ("auto", "native", "dummy")
"""``train``'s former ``--backend`` values, now ``--vec-env``'s."""


def backend_name(text: str) -> str:
    """An argparse ``type``: ``local`` or ``ray`` (a former training VecEnv name says so)."""
    if text in OLD_TRAIN_BACKENDS:
        raise argparse.ArgumentTypeError(
            f"{text!r} is a training VecEnv, now chosen with --vec-env {text}; --backend picks "
            "where the work runs: local or ray"
        )
    if text not in ("local", "ray"):
        raise argparse.ArgumentTypeError(f"expected local or ray, got {text!r}")
    return text


backend_name.__name__ = "backend"


def worker_count(text: str) -> int | str:
    """An argparse ``type``: ``auto`` or an integer >= 1 (worker processes)."""
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected 'auto' or an integer >= 1, got {text!r}")
    return value


worker_count.__name__ = "workers"


def add_backend_options(
    p: argparse.ArgumentParser, *, shards: bool = True, workers: bool = True
) -> None:
    """Add ``--backend`` and ``--address`` to ``p``, and ``--shard-episodes``, ``--workers``.

    ``--shard-episodes`` only if ``shards``, ``--workers`` only if ``workers``.
    """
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
