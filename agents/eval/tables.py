"""Formatting of the result tables: estimates with intervals, Markdown and terminal tables."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


def number(x: float) -> str:
    """A short, readable number (3 significant digits; exponent for very large or small)."""
    if x == 0:
        return "0"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if math.isnan(x):
        return "n/a"
    if abs(x) >= 1e4 or abs(x) < 1e-3:
        return f"{x:.2e}"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.3g}"


def _bound(x: float, never: bool) -> str:
    return "never" if never and math.isinf(x) else number(x)


def estimate(est: dict[str, float], *, never: bool = False) -> str:
    """``value [low, high]``; ``never`` for an infinite settling time; no interval if none."""
    value, low, high = est["value"], est["low"], est["high"]
    text = _bound(value, never)
    if math.isnan(low) or (low == value == high):
        return text
    return f"{text} [{_bound(low, never)}, {_bound(high, never)}]"


def success(summary: dict[str, Any]) -> str:
    """``k/n (p % [low, high])`` from a summary's ``success`` entry."""
    s = summary["success"]
    n = summary["episodes"]
    if n == 1:
        return f"{s['count']}/1"
    return (
        f"{s['count']}/{n} ({100 * s['value']:.0f}% [{100 * s['low']:.0f}, {100 * s['high']:.0f}])"
    )


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table."""

    def line(cells: Sequence[Any]) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    lines = [line(header), "|" + "|".join("---" for _ in header) + "|", *map(line, rows)]
    return "\n".join(lines) + "\n"


def text_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain-text table with aligned columns, for the terminal."""
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]

    def line(cells: Sequence[Any]) -> str:
        return "  ".join(str(c).ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    sep = "  ".join("-" * w for w in widths)
    return "\n".join([line(header), sep, *(line(r) for r in rows)]) + "\n"
