"""The break-even study (agents.eval.breakeven) and its command, ``two-link-arm break-even``."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from agents.cli import main
from agents.eval.breakeven import (
    FIGURE_FILE,
    break_even_distances,
    crossings,
    episode_scores,
    load_study,
    run_study,
    study_cells,
)
from agents.thesis.beyond import BREAK_EVEN_FIGURE, break_even_section
from two_link_env.scenarios import get_scenario

# -- the rule -----------------------------------------------------------------------------------


def test_the_break_even_is_where_the_advantage_first_turns_positive():
    distance = np.array([0.0, 0.5, 1.0, 2.0])
    rows = np.array([
        [-0.2, -0.1, 0.3, 0.5],  # zero of the interpolant between 0.5 and 1: 0.5 + 0.5 * 0.25
        [0.1, -0.5, -0.5, -0.5],  # better at the nominal plant
        [-1.0, -1.0, -0.1, -0.2],  # never better within the grid
        [0.0, 0.0, 0.2, 0.4],  # a tie (two 100 % rates) then better: the middle of 0.5 and 1
        [-0.4, 0.2, -0.3, 0.5],  # the first turn counts
    ])  # fmt: skip
    found = break_even_distances(rows, distance)
    np.testing.assert_allclose(found, [0.625, 0.0, math.inf, 0.75, 0.5 * 0.4 / 0.6])
    for row, expected in zip(rows, found, strict=True):  # batched = one row at a time
        assert break_even_distances(row, distance) == expected


# -- the study on the arm -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def study():
    """ctc (no integral action: model error leaves an offset) against smc-st, 10 episodes of
    random set points per cell."""
    base = get_scenario("random-targets")
    return run_study(["ctc", "smc-st"], base, [0.5, 1.0, 2.0], [0.0, 1.0, 2.0], episodes=10)


def test_every_cell_has_the_same_seeds_and_its_own_plant(study):
    assert sorted({(m, c) for _, m, c in study}) == [
        (0.5, 0.0), (1.0, 0.0), (1.0, 1.0), (1.0, 2.0), (2.0, 0.0),
    ]  # fmt: skip
    seeds = {tuple(r.seeds) for r in study.values()}
    assert seeds == {tuple(range(10))}
    for (_, m, c), r in study.items():
        plant = r.scenario.config.params
        assert (plant.m1, plant.m2, plant.coulomb) == (m, m, (c, c))
        assert r.scenario.nominal.coulomb == (0.0, 0.0)
        assert r.scenario.nominal.m1 == 1.0


def test_crossings_follow_the_rule_on_the_cells_own_numbers(study):
    """Each reported break-even is the rule applied to the per-cell success rates and IAEs of
    the study; the interval holds the point; two runs give the same numbers (seeded)."""
    found = crossings(study, ["smc-st"], ["ctc"], resamples=400)
    assert len(found) == 3 * 2  # lighter, heavier, more friction; success and IAE
    for c in found:
        values = {"lighter": [1.0, 0.5], "heavier": [1.0, 2.0], "more friction": [0.0, 1.0, 2.0]}
        path = values[c.side]
        keys = (
            [("mass_scale", v) for v in path]
            if c.axis == "mass_scale"
            else [("coulomb", v) for v in path]
        )
        cells = [(m, 0.0) if axis == "mass_scale" else (1.0, m) for axis, m in keys]
        sign = 1.0 if c.metric == "success" else -1.0
        adv = np.array([
            sign * (episode_scores(study[("smc-st", *cell)], c.metric).mean()
                    - episode_scores(study[("ctc", *cell)], c.metric).mean())
            for cell in cells
        ])  # fmt: skip
        d = break_even_distances(adv, np.abs(np.array(path) - path[0]))
        if math.isinf(d):
            assert c.status == "not within the grid"
            assert math.isnan(c.value)
        elif d == 0.0:
            assert c.status == "learner better at the nominal plant"
            assert c.value == path[0]
        else:
            assert c.status == "break-even"
            direction = -1.0 if c.side == "lighter" else 1.0
            assert c.value == pytest.approx(path[0] + direction * d)
            low = min(path) if math.isnan(c.low) else c.low
            high = max(path) if math.isnan(c.high) else c.high
            assert low <= c.value <= high
            assert c.grid_low < c.value < c.grid_high
            assert {c.grid_low, c.grid_high} <= set(path)
        assert 0.0 <= c.crossed_share <= 1.0
        assert c.describe()
    assert crossings(study, ["smc-st"], ["ctc"], resamples=400) == found
    # the model-error cells are where ctc fails: smc-st overtakes it in success off the nominal
    success = [c for c in found if c.metric == "success"]
    assert {c.status for c in success} == {"break-even"}


def test_bad_grids_and_names_are_refused():
    base = get_scenario("random-targets")
    with pytest.raises(ValueError, match="mass scales must include the nominal plant's 1"):
        study_cells(base, [0.5, 2.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="Coulomb frictions needs a value besides the nominal"):
        study_cells(base, [1.0, 2.0], [0.0])
    with pytest.raises(ValueError, match=r"Coulomb friction must be a finite number >= 0 N·m"):
        study_cells(base, [1.0, 2.0], [0.0, -1.0])


# -- the command ----------------------------------------------------------------------------------


def test_break_even_cli_writes_its_files(tmp_path: Path, tiny: str, capsys) -> None:
    out = tmp_path / "be"
    argv = ["break-even", "--policies", "ctc", "smc-st", "--learners", "smc-st", "--scenario",
            tiny, "--mass-scales", "1", "3", "--coulomb", "0", "2", "--episodes", "3",
            "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    files = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert files == {"breakeven.csv", "curves.csv", "crossings.csv", "crossings.json",
                     "figures/breakeven.png", "run_card.json"}  # fmt: skip
    doc = json.loads((out / "crossings.json").read_text())
    assert doc["learners"] == ["smc-st"]
    assert doc["controllers"] == ["ctc"]
    assert len(doc["crossings"]) == 2 * 2  # heavier and more friction, success and IAE
    assert all(c["text"] for c in doc["crossings"])
    lines = (out / "breakeven.csv").read_text().strip().splitlines()
    assert lines[0].startswith("policy,mass_scale,coulomb,")
    assert len(lines) == 1 + 2 * 3 * 3 * 2  # policies x cells x episodes x joints
    assert "where the learner overtakes" in capsys.readouterr().out
    assert main(argv) == 2  # no overwrite without --force
    # the report's section reads the folder back
    record = load_study(out)
    assert (record.learners, record.controllers) == (("smc-st",), ("ctc",))
    assert (record.mass_scales, record.coulomb) == ((1.0, 3.0), (0.0, 2.0))
    for crossing, entry in zip(record.crossings, doc["crossings"], strict=True):
        for key, value in asdict(crossing).items():  # JSON's null stands for NaN
            assert math.isnan(value) if entry[key] is None else value == entry[key], key
    figures = tmp_path / "report_figures"
    text = break_even_section(record, figures)
    assert f"figures/{BREAK_EVEN_FIGURE}" in text
    assert (figures / BREAK_EVEN_FIGURE).read_bytes() == (out / FIGURE_FILE).read_bytes()
    assert text.count("| smc-st vs ctc |") == len(record.crossings)
    assert "Not part of this run" in break_even_section(None, figures)


def test_a_folder_without_a_study_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(ValueError, match="holds no break-even study"):
        load_study(tmp_path)
    (tmp_path / "crossings.json").write_text('{"scenario": "x"}')
    with pytest.raises(ValueError, match=r"crossings.json: not a break-even summary \(KeyError"):
        load_study(tmp_path)
    argv = ["reproduce", "--break-even", str(tmp_path), "--out", str(tmp_path / "r")]
    assert main([*argv, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "--break-even" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--policies", "mpc", "ctc"], "needs a learned policy"),
        (["--policies", "ctc", "ppo-robust", "--learners", "pid"], "--learners ['pid']"),
        (["--policies", "ppo-robust", "--learners", "ppo-robust"], "besides the learners"),
        (["--mass-scales", "2", "3"], "--mass-scales must include 1"),
        (["--coulomb", "0"], "--coulomb must include 0"),
        (["--coulomb", "-1", "0"], "--coulomb"),
        (["--policies", "mpc", "mpc", "ppo-robust"], "more than once"),
    ],
)
def test_bad_break_even_input_exits_2_with_one_line(tmp_path, capsys, argv, needle):
    try:
        code = main(["break-even", *argv, "--out", str(tmp_path / "o"), "--no-progress"])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle in err
    assert not (tmp_path / "o").exists()
