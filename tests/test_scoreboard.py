"""What compare shows: the scoreboard, the smoothness board, the Pareto fronts, its figures.

Every expectation is computed again here from the per-episode metrics of real evaluations (or,
for the front, from points whose answer is known), not read back from the tables.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from agents.cli import app as cli
from agents.eval.aggregate import improvement_table
from agents.eval.compare import comparison, run_compare
from agents.eval.figures import label_colour, overlay_figure, pack_families
from agents.eval.palette import by_family, colours, family
from agents.eval.pareto import ParetoPoint, front, fronts, points
from agents.eval.scoreboard import scoreboard, smoothness_board, success_text
from agents.eval.summary import episode_score
from two_link_env.scenarios import get_scenario

POLICIES = ["pid", "smc", "smc-bl", "ctc", "ppo"]


@pytest.fixture(scope="module")
def results():
    scenarios = [
        get_scenario("random-targets").with_overrides(episodes=24),
        get_scenario("thesis-nominal"),
    ]
    return run_compare(POLICIES, scenarios)


def point(name, tv, iae):
    return ParetoPoint(name, tv, tv, tv, iae, iae, iae, 1.0, 10)


def test_the_front_keeps_exactly_the_non_dominated_points():
    pts = [
        point("a", 10.0, 5.0),
        point("b", 20.0, 2.0),
        point("c", 20.0, 3.0),  # dominated by b (same variation, more error)
        point("d", 30.0, 2.0),  # dominated by b (more variation, same error)
        point("e", 100.0, 1.0),
        point("f", 100.0, 1.0),  # equal to e: both stay
        point("g", 5.0, math.inf),  # no finite score: never on the front
        point("h", 50.0, 4.0),  # dominated by b
    ]
    assert [p.policy for p in front(pts)] == ["a", "b", "e", "f"]


def test_fronts_of_real_results_are_non_dominated_and_dominate_the_rest(results):
    for scenario, on in fronts(results).items():
        pts = {p.policy: (p.tv, p.iae) for p in points(results, scenario)}
        for name, (tv, iae) in pts.items():
            dominated = any(t <= tv and i <= iae and (t < tv or i < iae) for t, i in pts.values())
            assert (name in on) == (not dominated), (scenario, name)
        medians = {p: float(np.median(episode_score(results[(p, scenario)], "iae"))) for p in pts}
        assert all(math.isclose(pts[p][1], medians[p]) for p in pts)


def test_the_scoreboard_cells_and_the_best_of_each_row(results):
    board = scoreboard(results, POLICIES)
    assert board.groups[0][0] == "controllers at the row's limit"
    assert board.groups[-1] == ("agents at their own 200 N·m", ["ppo"])
    assert sorted(board.policies) == sorted(POLICIES)
    on_front = fronts(results)
    for row, scenario in enumerate(board.scenarios):
        rate = {p: results[(p, scenario)].success_rate() for p in POLICIES}
        mean_iae = {
            p: float(np.mean(episode_score(results[(p, scenario)], "iae"))) for p in POLICIES
        }
        best = max(POLICIES, key=lambda p: (rate[p], -mean_iae[p]))
        for col, name in enumerate(board.policies):
            cell, marks = board.cells[row][col], board.marks[row][col]
            n = results[(name, scenario)].episodes
            success = f"{round(rate[name] * n)}/1" if n == 1 else f"{100 * rate[name]:.0f}%"
            assert cell.startswith(success + " "), (scenario, name, cell)
            assert math.isclose(float(cell.split()[1]), mean_iae[name], rel_tol=5e-3)
            assert ("*" in marks) == (name == best), (scenario, name)
            assert ("+" in marks) == (name in on_front[scenario]), (scenario, name)


def test_success_is_never_rounded_to_all_or_nothing():
    assert success_text(199, 200) == "99.5%"  # not 100 %: one episode failed
    assert success_text(1, 200) == "0.5%"
    assert success_text(200, 200) == "100%"
    assert success_text(0, 200) == "0%"
    assert success_text(127, 200) == "64%"
    assert success_text(9999, 10000) == ">99.9%"
    assert success_text(1, 1) == "1/1"


def test_the_smoothness_board_holds_the_medians(results):
    board = smoothness_board(results, POLICIES)
    for row, scenario in enumerate(board.scenarios):
        for col, name in enumerate(board.policies):
            r = results[(name, scenario)]
            tv, hf, sm = board.cells[row][col].split()
            assert math.isclose(
                float(tv), np.median(episode_score(r, "torque_variation")), rel_tol=5e-3
            )
            share = float(np.median(np.mean(r.metrics["hf_power_share"], axis=1)))
            assert hf == "<0.1%" or math.isclose(float(hf[:-1]) / 100, share, rel_tol=0.05)
            caps = float(np.median(np.sum(r.metrics["spectral_smoothness"], axis=1)))
            assert math.isclose(float(sm), caps, rel_tol=5e-3)


def test_a_board_wraps_its_columns_to_the_width(results):
    board = scoreboard(results, POLICIES)
    for width, n_blocks in ((50, None), (400, 1)):
        blocks = board.text(width).strip("\n").split("\n\n")
        if n_blocks is None:
            assert len(blocks) > 1
        else:
            assert len(blocks) == n_blocks
        for block in blocks:
            lines = block.splitlines()
            assert lines[1].split()[:2] == ["scenario", "limit"]  # each block names the rows
            assert all(len(line) <= width for line in lines)
        shown = [w for b in blocks for w in b.splitlines()[1].split()[2:]]
        assert shown == board.policies  # each policy once, in order


def test_probability_of_improvement_needs_20_episodes_on_both_sides(results):
    _, rows, records = improvement_table(results, ["ppo"], ["pid", "smc", "smc-bl", "ctc"])
    assert {r["scenario"] for r in records} == {"random-targets"}  # not the 1-episode move
    assert rows[0][:2] == ["random-targets", "ppo"]
    _, rows, _ = improvement_table(results, ["ppo"], ["ctc"], min_episodes=25)
    assert rows == []


def test_summary_md_starts_with_the_scoreboard(results):
    report = comparison(results, POLICIES, profile=False)
    md = report.markdown
    assert md.index("## Scoreboard") < md.index("## Smoothness") < md.index("## All numbers")
    assert "| scenario | limit (N·m) | `pid` |" in md
    assert "Sm (N·m)" in md
    assert "HF share" in md
    assert "0.02 rad" in md
    assert "0.01 rad" in md
    assert "Mysore et al." in md


def test_palette_one_colour_per_policy_and_families_in_order():
    names = ["ppo", "smc-bl", "pid", "mpc", "smc", "ctc", "my_pd.py:PD", "adaptive"]
    colour = colours(names)
    assert len(set(colour.values())) == len(names)
    assert colours(list(reversed(names)))["ppo"] == colours(["ppo", "pid"])["ppo"]
    assert [f for f, _ in by_family(names)] == [
        "PID",
        "sliding mode",
        "computed torque, adaptive",
        "MPC",
        "plug-ins",
        "trained agents",
    ]
    assert family("my_pd.py:PD") == "plug-ins"


def test_families_are_packed_first_fit_without_splitting_a_family():
    families = [("A", ["a1", "a2"]), ("B", ["b1", "b2", "b3", "b4", "b5"]), ("C", ["c1", "c2"])]
    rows = pack_families(families, 5)
    assert [[p for _, p in row] for row in rows] == [
        ["a1", "a2", "c1", "c2"],
        ["b1", "b2", "b3", "b4", "b5"],
    ]
    assert [f for row in rows for f, _ in row if f] == ["A", "C", "B"]
    wide = pack_families([("W", [f"w{i}" for i in range(7)])], 5)
    assert [len(r) for r in wide] == [5, 2]


def test_heatmap_labels_contrast_with_their_cell():
    from matplotlib import colormaps

    viridis = colormaps["viridis"]
    assert label_colour(viridis(1.0)) == "k"  # the light yellow end
    assert label_colour(viridis(0.0)) == "w"  # the dark purple end


def test_overlay_legends_are_not_cut(results):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    rs = [results[(p, "thesis-nominal")] for p in ("pid", "smc-bl")]
    long = rs[1].relabel("smc-bl (K designed for 1-10x mass)")
    fig = overlay_figure([rs[0], long], title="t")
    FigureCanvasAgg(fig).draw()
    [legend] = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["pid", long.policy, "reference"]
    assert legend.get_window_extent().x1 <= fig.bbox.x1
    for text in legend.get_texts():
        assert text.get_window_extent().x1 <= fig.bbox.x1


@pytest.mark.slow
def test_compare_writes_one_self_contained_report_and_prints_the_boards(tmp_path, tiny, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "--policies", "pid", "ctc", "ppo", "--scenarios", tiny]
    argv += ["--episodes", "20", "--out", str(out), "--no-progress"]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.index("SCOREBOARD") < printed.index("SMOOTHNESS") < printed.index("wrote ")
    assert "probability that the policy's IAE" in printed
    assert "IAE mean [95% CI]" not in printed  # the long table is in summary.md only
    html = (out / "report.html").read_text()
    images = re.findall(r'<img[^>]*src="([^"]+)"', html)
    assert len(images) >= 4
    assert all(src.startswith("data:image/png;base64,") for src in images)
    for name in ("tiny.png", "pareto.png", "pareto/tiny.png", "performance_profile.png"):
        assert (out / "figures" / name).is_file(), name
    summary = (out / "summary.md").read_text()
    assert summary.splitlines()[0] == "# Comparison"
    sections = [line for line in summary.splitlines() if line.startswith("## ")]
    assert sections[:3] == [
        "## Scoreboard",
        "## Smoothness",
        "## Tracking error against torque variation",
    ]
