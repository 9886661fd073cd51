"""The compact views of a comparison: who wins each scenario, and how smoothly.

Two scenario × policy tables, the policies grouped by kind with the torque limit they act under:

* the **scoreboard**: the success rate and the mean IAE (both joints) of every policy on every
  scenario; ``*`` marks the best of the row (the highest success rate, then the lowest mean
  IAE) and ``+`` the policies on the scenario's front of IAE against torque variation
  (:mod:`agents.eval.pareto`);
* the **smoothness board**: per policy and scenario the median torque variation (N·m/s), the
  median share of the torque's power above 10 Hz, and the median CAPS smoothness ``Sm`` (N·m).

Each renders as Markdown (``summary.md``) and as plain text that wraps its columns to a width
(the terminal's).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from agents.eval import tables
from agents.eval.palette import by_family
from agents.eval.pareto import fronts
from agents.eval.policies import policy_kind
from agents.eval.results import Results

BEST: Final = "*"
ON_FRONT: Final = "+"

KIND_TITLES: Final = {
    "classical": "controllers",
    "plug-in": "plug-ins",
    "agent": "agents",
}


@dataclass(frozen=True)
class Board:
    """A scenario × policy table.

    Attributes:
        title: What the cells hold.
        groups: ``(title, policies)`` of each column group, in order (its title says the torque
            limit its policies act under).
        scenarios: The row names, in order.
        limits: The scenario's torque limit of each row (N·m, text).
        cells: ``cells[row][column]``, the columns in group order.
        marks: ``marks[row][column]``: the markers of the cell (``*``, ``+``).
        legend: What the board shows, in sentences (Markdown).
    """

    title: str
    groups: list[tuple[str, list[str]]]
    scenarios: list[str]
    limits: list[str]
    cells: list[list[str]]
    marks: list[list[str]]
    legend: str

    @property
    def policies(self) -> list[str]:
        """The columns, in order."""
        return [p for _, members in self.groups for p in members]

    def markdown(self) -> str:
        """The board as a Markdown table (marked cells in bold)."""
        header = ["scenario", "limit (N·m)", *(f"`{p}`" for p in self.policies)]
        rows = []
        for name, limit, cells, marks in zip(
            self.scenarios, self.limits, self.cells, self.marks, strict=True
        ):
            shown = [
                (f"**{c}**" if BEST in m else c) + (" " + m.replace("*", "\\*") if m else "")
                for c, m in zip(cells, marks, strict=True)
            ]
            rows.append([f"`{name}`", limit, *shown])
        return tables.markdown_table(header, rows)

    def text(self, width: int = 160) -> str:
        """The board as aligned plain text, its policy columns wrapped into blocks of ``width``."""
        columns = [
            (group, p, [c + (m and " " + m) for c, m in zip(col, mk, strict=True)])
            for group, p, col, mk in self._columns()
        ]
        left = [["scenario", *self.scenarios], ["limit", *self.limits]]
        left_w = [max(len(v) for v in col) for col in left]
        prefix = sum(left_w) + 2 * len(left_w)
        blocks: list[list[tuple[str, str, list[str]]]] = [[]]
        used = prefix
        for column in columns:
            w = max(len(column[1]), *(len(v) for v in column[2])) + 2
            if blocks[-1] and used + w > width:
                blocks.append([])
                used = prefix
            blocks[-1].append(column)
            used += w
        out = []
        for block in blocks:
            widths = [max(len(p), *(len(v) for v in vals)) for _, p, vals in block]
            # a group's title fits over its columns: its last column takes what is missing,
            # as far as the width allows (beyond it the title is cut)
            for group in dict.fromkeys(g for g, _, _ in block):
                index = [i for i, (g, _, _) in enumerate(block) if g == group]
                span = sum(widths[i] for i in index) + 2 * (len(index) - 1)
                room = width - (prefix + sum(widths) + 2 * (len(widths) - 1))
                widths[index[-1]] += max(0, min(len(group) - span, room))
            spans: list[tuple[str, int]] = []
            for (group, _, _), w in zip(block, widths, strict=True):
                if spans and spans[-1][0] == group:
                    spans[-1] = (group, spans[-1][1] + w + 2)
                else:
                    spans.append((group, w))
            group_line = " " * prefix + "  ".join(
                (g if len(g) <= s else g[: max(s - 1, 0)] + "…").ljust(s) for g, s in spans
            )
            lines = [group_line.rstrip()]
            rows = [["scenario", "limit", *(p for _, p, _ in block)]]
            for r in range(len(self.scenarios)):
                rows.append([left[0][r + 1], left[1][r + 1], *(vals[r] for _, _, vals in block)])
            all_w = [*left_w, *widths]
            for k, row in enumerate(rows):
                lines.append(
                    "  ".join(v.ljust(w) for v, w in zip(row, all_w, strict=True)).rstrip()
                )
                if k == 0:
                    lines.append("  ".join("-" * w for w in all_w))
            out.append("\n".join(lines))
        return "\n\n".join(out) + "\n"

    def _columns(self) -> list[tuple[str, str, list[str], list[str]]]:
        out = []
        j = 0
        for group, members in self.groups:
            for p in members:
                out.append(
                    (group, p, [row[j] for row in self.cells], [row[j] for row in self.marks])
                )
                j += 1
        return out


def _groups(results: Results, policies: Sequence[str]) -> list[tuple[str, list[str]]]:
    """The policies by kind, each group titled with the torque limit its policies act under.

    Within a group the policies are in family order (:func:`agents.eval.palette.by_family`).
    """
    kinds: dict[str, list[str]] = {}
    for p in [m for _, members in by_family(policies) for m in members]:
        kinds.setdefault(policy_kind(p), []).append(p)
    groups = []
    for kind in ("classical", "plug-in", "agent"):
        members = kinds.get(kind)
        if not members:
            continue
        own = {
            tuple(r.max_torque)
            for (p, _), r in results.items()
            if p in members and tuple(r.max_torque) != tuple(r.scenario.config.max_torque)
        }
        if not own:
            limit = "the row's limit"
        elif len(own) == 1 and all(
            tuple(r.max_torque) in own for (p, _), r in results.items() if p in members
        ):
            limit = f"their own {_limit_text(next(iter(own)))} N·m"
        else:
            limit = "their own limits (see summary.md)"
        groups.append((f"{KIND_TITLES[kind]} at {limit}", members))
    return groups


def _limit_text(pair: Sequence[float]) -> str:
    a, b = (float(x) for x in pair)
    return f"{a:g}" if a == b else f"{a:g}, {b:g}"


def _rows(results: Results) -> tuple[list[str], list[str]]:
    scenarios = list(dict.fromkeys(s for _, s in results))
    limits = []
    for s in scenarios:
        r = next(r for (_, name), r in results.items() if name == s)
        limits.append(_limit_text(r.scenario.config.max_torque))
    return scenarios, limits


def success_text(count: int, episodes: int) -> str:
    """``k/1`` for a single episode, else the rate in percent.

    Whole percent, but one decimal where rounding would say 0 % or 100 % of a rate that is
    neither (199 of 200 is ``99.5%``, not ``100%``).
    """
    if episodes == 1:
        return f"{count}/1"
    rate = 100 * count / episodes
    text = f"{rate:.0f}%"
    if text in ("0%", "100%") and 0 < count < episodes:
        text = f"{rate:.1f}%" if 0.05 <= rate <= 99.95 else ("<0.1%" if rate < 1 else ">99.9%")
    return text


def scoreboard(results: Results, policies: Sequence[str]) -> Board:
    """The success rate and mean IAE of every policy on every scenario, best and front marked."""
    groups = _groups(results, policies)
    ordered = [p for _, members in groups for p in members]
    scenarios, limits = _rows(results)
    front = fronts(results)
    cells, marks = [], []
    for s in scenarios:
        summaries = {p: results[(p, s)].summary() for p in ordered if (p, s) in results}
        keys = {
            p: (sm["success"]["count"] / sm["episodes"], -sm["scores"]["iae"]["mean"]["value"])
            for p, sm in summaries.items()
        }
        top = max(keys.values()) if keys else None
        row, mark = [], []
        for p in ordered:
            sm = summaries.get(p)
            if sm is None:
                row.append("–")
                mark.append("")
                continue
            iae = sm["scores"]["iae"]["mean"]["value"]
            row.append(f"{success_text(sm['success']['count'], sm['episodes'])} {_iae(iae)}")
            mark.append(("*" if keys[p] == top else "") + ("+" if p in front.get(s, []) else ""))
        cells.append(row)
        marks.append(mark)
    legend = (
        "Each cell: the success rate (both joints end within 0.02 rad of the target and stay "
        "there over the last 10 % of the episode; `k/1` for a scenario of one episode) and the "
        "mean IAE over both joints (rad·s). `*`: the best of the row (highest success rate, "
        "then lowest mean IAE). `+`: on the scenario's non-dominated front of median IAE "
        "against median torque variation (no policy has both lower). The column groups say "
        "the torque limit their policies act under; `limit` is the scenario's."
    )
    return Board("success and mean IAE (rad·s)", groups, scenarios, limits, cells, marks, legend)


def _iae(x: float) -> str:
    return tables.number(x)


def _share(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    if x < 0.001:
        return "<0.1%"
    return f"{100 * x:.1f}%" if x < 0.1 else f"{100 * x:.0f}%"


def smoothness_board(results: Results, policies: Sequence[str]) -> Board:
    """Median torque variation, high-frequency share and CAPS smoothness per policy, scenario."""
    groups = _groups(results, policies)
    ordered = [p for _, members in groups for p in members]
    scenarios, limits = _rows(results)
    cells, marks = [], []
    for s in scenarios:
        row = []
        for p in ordered:
            r = results.get((p, s))
            if r is None:
                row.append("–")
                continue
            sm = r.summary()
            tv = sm["scores"]["torque_variation"]["median"]["value"]
            hf = sm["smoothness"]["hf_power_share"]["median"]
            caps = sm["smoothness"]["spectral_smoothness"]["median"]
            row.append(f"{tables.number(tv)} {_share(hf)} {tables.number(caps)}")
        cells.append(row)
        marks.append([""] * len(ordered))
    legend = (
        "Each cell, medians over the episodes: the torque variation TV(τ)/s (N·m/s, both "
        "joints), the share of the torque's power above 10 Hz (mean of the joints), and the "
        "CAPS smoothness Sm (Mysore et al. 2021: the torque spectrum's amplitudes weighted by "
        "their frequencies, N·m, both joints). Lower is smoother on all three."
    )
    return Board("TV(τ)/s  HF share  Sm", groups, scenarios, limits, cells, marks, legend)


__all__ = ["BEST", "ON_FRONT", "Board", "scoreboard", "smoothness_board", "success_text"]
