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


def timesteps(text: str) -> int:
    """An argparse ``type``: a number of env steps >= 1, also written as 2e6."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of steps >= 1, got {text!r}") from None
    if not value.is_integer() or value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of steps >= 1, got {text!r}")
    return int(value)


def training_seed(text: str) -> int:
    """An argparse ``type``: a training seed, an integer in ``[0, 2**31)``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer in [0, 2**31), got {text!r}"
        ) from None
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2**31), got {value}")
    return value
