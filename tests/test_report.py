import dataclasses
import importlib.util
import json

import numpy as np
import pytest

import agents.thesis as report
from agents.cli import app as cli
from agents.thesis import experiments
from two_link_env.scenarios import BUILTIN_SCENARIOS


@pytest.fixture
def short_thesis(monkeypatch):
    """The thesis scenarios cut to 2 s so the report runs in a few seconds."""
    short = {
        name: dataclasses.replace(s, duration=2.0) if name.startswith("thesis") else s
        for name, s in BUILTIN_SCENARIOS.items()
    }
    monkeypatch.setattr(experiments, "BUILTIN_SCENARIOS", short)


def test_fine_dt_satisfies_the_discrete_condition():
    dt, ratio, ratio_fine = report.fine_dt(0.01)
    assert max(ratio) > 1.0 >= max(ratio_fine)
    assert abs(0.01 / dt - round(0.01 / dt)) < 1e-9


@pytest.mark.slow
def test_reproduce_end_to_end(tmp_path, short_thesis, capsys):
    out = tmp_path / "rep"
    assert cli.main(["reproduce", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "SMC beats PID" in printed
    text = (out / "report.md").read_text()
    for fig in (
        "3_3-3_6",
        "4_4-4_7",
        "4_8-4_11",
        "4_12-4_15",
        "4_16-4_19_heavy_model_1kg",
        "4_16-4_19_heavy_model_10kg",
        "4_20-4_23",
    ):
        assert fig in text
        assert list((out / "figures").glob(f"fig_{fig}*.png"))
    claims = json.loads((out / "claims.json").read_text())
    assert len(claims) >= 7
    readings = " ".join(c["reading"] for c in claims)
    assert "left at 1 kg" in readings
    assert "updated to 10 kg" in readings
    verdicts = {c["verdict"].split(":")[0].split(" (")[0] for c in claims}
    assert verdicts <= {"holds", "does not hold"} | {
        v for v in verdicts if v.startswith("holds only")
    }
    has_markdown = importlib.util.find_spec("markdown") is not None
    assert (out / "report.html").is_file() == has_markdown  # HTML only where it is cheap
    assert (out / "run_card.json").is_file()


@pytest.mark.slow
def test_reproduce_puts_a_break_even_study_beyond_the_thesis(tmp_path, short_thesis, tiny):
    study = tmp_path / "be"
    argv = ["break-even", "--policies", "ctc", "smc-st", "--learners", "smc-st", "--scenario",
            tiny, "--mass-scales", "1", "2", "--coulomb", "0", "1", "--episodes", "2",
            "--out", str(study), "-q", "--no-progress"]  # fmt: skip
    assert cli.main(argv) == 0
    out = tmp_path / "rep"
    argv = ["reproduce", "--break-even", str(study), "--out", str(out), "-q", "--no-progress"]
    assert cli.main(argv) == 0
    text = (out / "report.md").read_text()
    section = text[text.index("### Where learning overtakes a model") :]
    assert "![break-even](figures/beyond_breakeven.png)" in section
    assert "| smc-st vs ctc |" in section
    assert (out / "figures" / "beyond_breakeven.png").is_file()
    plain = tmp_path / "plain"
    assert cli.main(["reproduce", "--out", str(plain), "-q", "--no-progress"]) == 0
    assert "two-link-arm reproduce --break-even" in (plain / "report.md").read_text()


@pytest.mark.slow
def test_claims_are_computed_from_the_numbers(short_thesis):
    ex = report.run_experiments()
    claims = report.evaluate_claims(ex)
    # make PID perfect on the nominal arm: SMC can no longer beat it there
    pid = ex.results[("pid", "thesis-nominal")]
    perfect = {**pid.metrics, "iae": np.zeros_like(pid.metrics["iae"])}
    ex.results[("pid", "thesis-nominal")] = dataclasses.replace(pid, metrics=perfect)
    changed = report.evaluate_claims(ex)
    assert changed[3].claim == "SMC beats PID in tracking"
    assert changed[3].verdict == "does not hold"
    assert "pid IAE (0, 0)" in changed[3].numbers
    assert [c.verdict for c in changed[4:]] == [c.verdict for c in claims[4:]]


@pytest.mark.slow
def test_full_reproduce(tmp_path):
    out = tmp_path / "full"
    assert cli.main(["reproduce", "--out", str(out), "--no-progress", "-q"]) == 0
    claims = json.loads((out / "claims.json").read_text())
    assert claims[0]["claim"].startswith("SMC brings joint 1")
