"""The benchmark command runs (quick mode) and writes its JSON and Markdown table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_quick_benchmark_writes_json_and_table(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from benchmarks.run import main

    assert main(["--quick", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "benchmarks.json").read_text())
    table = (tmp_path / "benchmarks.md").read_text()
    for key in (
        "single_TwoLinkArm-v0",
        "single_Acrobot-v1",
        "single_Pendulum-v1",
        "native_16",
        "cartpole_16",
        "sync_1",
        "native_randomized_16",
        "ppo_adapter",
        "ppo_dummy_pendulum",
        "startup_single",
    ):
        s = result["summary"][key]
        assert s["min"] <= s["median"] <= s["max"]
        assert s["median"] > 0
    assert result["memory"]["16"]["retained_bytes_per_arm"] > 0
    assert "| TwoLinkArm-v0 |" in table
    assert "| 16 |" in table
    assert not list(tmp_path.glob(".*"))  # atomic writes leave no temporary files


@pytest.mark.slow
@pytest.mark.parametrize(
    ("module", "flag"), [("benchmarks.run", "--repeats"), ("benchmarks.ppo_update", "--iterations")]
)
def test_bad_cli_input_exits_2_with_one_line(tmp_path: Path, module: str, flag: str) -> None:
    res = subprocess.run(
        [sys.executable, "-m", module, flag, "0", "--out", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1
    assert flag in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.slow
def test_ppo_update_benchmark_measures_both_updates(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from benchmarks.ppo_update import main

    assert main(["--quick", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "ppo_update.json").read_text())
    for update in ("lean", "sb3"):
        m = result["median"][update]
        assert m["steps_per_s"] > 0
        assert 0 < m["update_ms"] + m["rollout_ms"] < 1e3 * 4096 / m["steps_per_s"]
    assert result["lean_over_sb3"] == pytest.approx(
        result["median"]["lean"]["steps_per_s"] / result["median"]["sb3"]["steps_per_s"]
    )
    assert "| lean |" in (tmp_path / "ppo_update.md").read_text()
