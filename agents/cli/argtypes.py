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
