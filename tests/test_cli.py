import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.cli import app as cli
from agents.eval.compare import run_compare
from agents.eval.results import TRAJECTORY_COLUMNS
from two_link_env.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def test_evaluate_writes_everything(tmp_path, tiny, capsys):
    out = tmp_path / "ev"
    code = cli.main(
        [
            "evaluate",
            "--policy",
            "pid",
            "--scenario",
            tiny,
            "--episodes",
            "3",
            "--seed",
            "5",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    assert "pid" in capsys.readouterr().out
    rows = read_csv(out / "metrics.csv")
    assert len(rows) == 1 + 3 * 2
    assert rows[0][:3] == ["episode", "seed", "joint"]
    assert [r[1] for r in rows[1:]] == ["5", "5", "6", "6", "7", "7"]
    files = list((out / "trajectories").iterdir())
    assert [f.stem for f in files] == [f"pid__{Path(tiny).stem}"]
    card = json.loads((out / "run_card.json").read_text())
    assert card["settings"]["trajectory_format"] == files[0].suffix[1:]
    if files[0].suffix == ".csv":
        traj = read_csv(files[0])
        header, values = traj[0], np.array(traj[1:], dtype=float)
    else:
        import pyarrow.parquet as pq

        table = pq.read_table(files[0])
        header, values = table.column_names, np.column_stack([c.to_numpy() for c in table.columns])
    assert header == list(TRAJECTORY_COLUMNS)
    assert header == [
        "episode",
        "t",
        "q1",
        "q2",
        "dq1",
        "dq2",
        "qd1",
        "qd2",
        "tau1",
        "tau2",
        "tau_dist1",
        "tau_dist2",
    ]
    assert values.shape == (3 * 30, 12)  # every episode (the first 10 are written by default)
    np.testing.assert_array_equal(values[:, 0], np.repeat([0, 1, 2], 30))
    np.testing.assert_allclose(values[:30, 1], np.arange(30) * 0.01)
    metrics = np.array([r[3:] for r in rows[1:]], dtype=object)
    assert set(metrics[:, 0]) <= {"True", "False"}  # diverged
    float(rows[1][6])  # the metric cells parse as numbers
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 3
    assert summary["first_seed"] == 5
    assert len(summary["per_joint"]) == 2
    low, high = summary["success"]["low"], summary["success"]["high"]
    assert 0 <= low <= summary["success"]["value"] <= high <= 1
    for key in ("package_version", "git", "libraries", "settings", "python", "argv"):
        assert key in card
    assert card["settings"]["first_seed"] == 5
    assert card["settings"]["episodes_resolved"] == 3
    assert card["settings"]["intervals"]["bootstrap_seed"] == 0
    assert card["settings"]["scenario_resolved"]["env"]["observation_noise"] == [0.001, 0.01]
    assert "numpy" in card["libraries"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_compare_gives_every_policy_the_same_episodes(tiny):
    scenario = get_scenario(tiny)
    results = run_compare(["pid", "smc-bl", "ctc"], [scenario])
    trs = [r.trajectories for r in results.values()]
    for episode in range(scenario.episodes):
        ref = trs[0][episode]
        for other in trs[1:]:
            tr = other[episode]
            assert tr.seed == ref.seed
            np.testing.assert_array_equal(tr.q[0], ref.q[0])
            np.testing.assert_array_equal(tr.dq[0], ref.dq[0])
            np.testing.assert_array_equal(tr.qd, ref.qd)
            np.testing.assert_array_equal(tr.tau_dist, ref.tau_dist)
            assert tr.params.m2 == ref.params.m2
        assert not np.array_equal(trs[0][0].tau, trs[1][0].tau)  # the policies do differ
    # and episodes differ from each other (the seeds really are used)
    assert trs[0][0].params.m2 != trs[0][1].params.m2
    assert not np.array_equal(trs[0][0].qd, trs[0][1].qd)


@pytest.mark.slow
def test_compare_cli(tmp_path, tiny, capsys):
    out = tmp_path / "cmp"
    code = cli.main(
        [
            "compare",
            "--policies",
            "pid",
            "smc",
            "--scenarios",
            tiny,
            "thesis-nominal",
            "--episodes",
            "1",
            "--dt",
            "0.05",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "thesis-nominal" in printed
    assert "smc" in printed
    rows = read_csv(out / "metrics.csv")
    assert rows[0][:2] == ["policy", "scenario"]
    assert len(rows) == 1 + 2 * 3 * 2  # tiny, thesis-nominal and thesis-nominal@200Nm
    summary = (out / "summary.md").read_text()
    assert "| scenario | policy | episodes | success (95% CI) |" in summary
    assert "| scenario | policy | joint |" in summary
    for block in summary.split("\n\n"):  # each table: every row has the header's cell count
        table = [ln for ln in block.splitlines() if ln.startswith("|")]
        widths = {len(ln.replace("\\|", "").split("|")) for ln in table}
        assert len(widths) <= 1  # ("|τ|" is escaped)
    assert {p.name for p in (out / "figures").iterdir()} == {
        "tiny.png",
        "thesis-nominal.png",
        "thesis-nominal@200Nm.png",
    }
    # a second run into the same folder is refused, nothing touched
    before = (out / "metrics.csv").read_bytes()
    code = cli.main(["compare", "--policies", "pid", "--scenarios", tiny, "--out", str(out)])
    assert code == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "metrics.csv").read_bytes() == before
    code = cli.main(
        [
            "compare",
            "--policies",
            "pid",
            "--scenarios",
            tiny,
            "--out",
            str(out),
            "--force",
            "--no-figures",
            "-q",
        ]
    )
    assert code == 0
    assert not (out / "figures").exists()  # replaced, not merged
    assert len(read_csv(out / "metrics.csv")) == 1 + 2 * 2


@pytest.mark.slow
def test_sweep_cli(tmp_path, tiny):
    out = tmp_path / "sw"
    code = cli.main(
        [
            "sweep",
            "--policies",
            "pid",
            "smc-bl",
            "--scenario",
            tiny,
            "--mass-scales",
            "1",
            "3",
            "--amplitudes",
            "0",
            "4",
            "--episodes",
            "1",
            "--metrics",
            "iae",
            "peak_torque",
            "--out",
            str(out),
            "--no-progress",
            "-q",
        ]
    )
    assert code == 0
    rows = read_csv(out / "sweep.csv")
    assert rows[0][:3] == ["policy", "mass_scale", "amplitude"]
    assert len(rows) == 1 + 2 * 2 * 2 * 2
    by_cell = {}
    for r in rows[1:]:
        by_cell.setdefault((r[1], r[2]), set()).add(r[4])  # seed column
    assert all(seeds == {"11"} for seeds in by_cell.values())
    assert len(list((out / "heatmaps").glob("*.png"))) == 2 * 2


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["evaluate", "--policy", "pidd", "--scenario", "thesis-nominal"], "valid: "),
        (["evaluate", "--policy", "pid", "--scenario", "nope"], "thesis-nominal"),
        (
            ["evaluate", "--policy", "ppo:/no/such.zip", "--scenario", "thesis-nominal"],
            "no such file",
        ),
        (
            ["evaluate", "--policy", "pid", "--scenario", "thesis-nominal", "--episodes", "-2"],
            "--episodes",
        ),
        (["evaluate", "--policy", "pid", "--scenario", "thesis-nominal", "--dt", "abc"], "--dt"),
        (["evaluate", "--policy", "pid", "--scenario", "thesis-nominal", "--dt", "nan"], "--dt"),
        (["compare", "--policies", "pid", "bogus"], "bogus"),
        (["sweep", "--metrics", "speed"], "speed"),
        (["sweep", "--mass-scales", "0"], "--mass-scales"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, needle):
    if argv[0] != "frobnicate":
        argv = [*argv, "--out", str(tmp_path / "o")]
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


def exit_code(argv):
    """main()'s status, including argparse's SystemExit for malformed arguments."""
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return exc.code


def test_bad_yaml_and_foreign_folder(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nenv: {max_torq: 3}\n")
    code = cli.main(
        ["evaluate", "--policy", "pid", "--scenario", str(bad), "--out", str(tmp_path / "o")]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert str(bad) in err
    assert "max_torq" in err
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    code = cli.main(
        [
            "evaluate",
            "--policy",
            "pid",
            "--scenario",
            "thesis-nominal",
            "--out",
            str(foreign),
            "--force",
        ]
    )
    assert code == 2
    assert "run_card.json" in capsys.readouterr().err
    assert (foreign / "notes.txt").read_text() == "keep me"


def test_interrupted_run_leaves_nothing(tmp_path, tiny, monkeypatch, capsys):
    import agents.eval.engine as evaluation

    calls = []

    def interrupt(*args, **kwargs):
        calls.append(real(*args, **kwargs))
        raise KeyboardInterrupt  # after a block has run (its trajectories were being written)

    real = evaluation._block_metrics
    monkeypatch.setattr(evaluation, "_block_metrics", interrupt)
    out = tmp_path / "int"
    code = cli.main(["evaluate", "--policy", "pid", "--scenario", tiny, "--out", str(out)])
    assert code == 130
    assert "interrupted" in capsys.readouterr().err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [Path(tiny)]


def run_module(*args):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "-m", "agents.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )


@pytest.mark.slow
def test_subprocess_help_and_evaluate(tmp_path, tiny):
    done = run_module("--help")
    assert done.returncode == 0
    for word in ("evaluate", "compare", "sweep", "reproduce", "examples:"):
        assert word in done.stdout
    done = run_module(
        "evaluate", "--policy", "smc", "--scenario", tiny, "--out", str(tmp_path / "e")
    )
    assert done.returncode == 0, done.stderr
    assert len(list((tmp_path / "e" / "trajectories").iterdir())) == 1
    done = run_module(
        "evaluate", "--policy", "nope", "--scenario", tiny, "--out", str(tmp_path / "f")
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_list(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "thesis-heavy-known" in out
    assert "smc-bl" in out


class FixedTorque:
    """A local policy asking for 150 N·m on joint 1 under its own 200 N·m limit."""

    max_torque = (200.0, 200.0)

    def __init__(self):
        self.resets = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        rows = np.asarray(observation).shape[:-1]
        return np.broadcast_to(np.array([0.75, -2.0], dtype=np.float32), (*rows, 2)), state

    def reset(self):
        self.resets += 1


def test_library_evaluate_with_a_local_policy_rescales_to_the_env_limit():
    from agents.eval.engine import evaluate

    policy = FixedTorque()
    scenario = get_scenario("thesis-nominal").with_overrides(dt=0.05)  # limit 1e4 N·m
    result = evaluate(policy, scenario, episodes=2)
    assert policy.resets == 1  # once per block of arms: both episodes ran as one batch
    tau = result.trajectories[0].tau
    # actions are read in the policy's own units (200 N·m), not the env's 1e4 N·m
    np.testing.assert_allclose(tau[0], [150.0, -200.0], rtol=1e-5)
    assert result.max_torque == (200.0, 200.0)
    assert result.metrics["saturation_fraction"][0, 1] == 1.0
    assert result.metrics["saturation_fraction"][0, 0] == 0.0


def test_policy_without_a_limit_acts_in_env_units():
    from agents.eval.engine import evaluate

    class Raw(FixedTorque):
        max_torque = None

    result = evaluate(Raw(), get_scenario("thesis-nominal").with_overrides(dt=0.05))
    np.testing.assert_allclose(result.trajectories[0].tau[0], [0.75e4, -1e4], rtol=1e-6)


def test_train_subcommand_is_registered_when_present():
    import importlib.util

    parser = cli.build_parser()
    choices = parser._subparsers._group_actions[0].choices
    assert ("train" in choices) == (importlib.util.find_spec("agents.cli.train") is not None)


@pytest.mark.slow
def test_ppo_path_policy_end_to_end(tmp_path, tiny):
    pytest.importorskip("stable_baselines3")
    run = tmp_path / "ppo"
    done = run_module(
        "train",
        "--timesteps",
        "256",
        "--n-envs",
        "2",
        "--seed",
        "1",
        "--out",
        str(run),
        "--no-progress",
        "-q",
    )
    assert done.returncode == 0, done.stderr
    out = tmp_path / "ev"
    code = cli.main(
        [
            "evaluate",
            "--policy",
            f"ppo:{run}",
            "--scenario",
            "thesis-nominal",
            "--out",
            str(out),
            "-q",
        ]
    )
    assert code == 0
    # an agent acts at the control period it was trained at: another --dt is refused
    refused = cli.main(
        [
            "evaluate",
            "--policy",
            f"ppo:{run}",
            "--scenario",
            "thesis-nominal",
            "--dt",
            "0.05",
            "--out",
            str(tmp_path / "ev2"),
            "-q",
        ]
    )
    assert refused == 2
    card = json.loads((out / "run_card.json").read_text())
    # the agent's own 200 N·m limit, not the thesis scenario's 1e4 N·m
    assert card["settings"]["policy_max_torque"] == [200.0, 200.0]
    summary = json.loads((out / "summary.json").read_text())
    assert 0 < summary["peak_torque"] <= 200.0 + 1e-9


def test_outputs_get_the_umask_mode_not_tempfiles_private_one(tmp_path: Path) -> None:
    import os

    from agents.io import atomic_write_text

    old = os.umask(0o022)
    try:
        target = atomic_write_text(tmp_path / "a.csv", "x\n")
    finally:
        os.umask(old)
    assert target.stat().st_mode & 0o777 == 0o644


def test_review_bad_inputs_exit_2_with_one_line(tmp_path: Path, capsys) -> None:
    from agents.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    cases = [
        ["evaluate", "--policy", "pid", "--scenario", "thesis-nominal", "--episodes", "1",
         "--out", str(blocker / "sub")],
        ["compare", "--policies", "pid", "pid", "--scenarios", "thesis-nominal", "--out",
         str(tmp_path / "c1")],
        ["compare", "--policies", "pid", "--scenarios", "thesis-nominal", "thesis-nominal",
         "--out", str(tmp_path / "c2")],
        ["evaluate", "--policy", "pid", "--scenario", "thesis-nominal", "--dt", "1e-300",
         "--out", str(tmp_path / "e1")],
        ["evaluate", "--policy", "ppo", "--scenario", "thesis-nominal", "--dt", "0.005",
         "--episodes", "1", "--out", str(tmp_path / "e2")],
    ]  # fmt: skip
    for argv in cases:
        capsys.readouterr()
        assert main([*argv, "--no-progress"]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert "Traceback" not in err


def test_sweep_ignores_repeated_grid_values(tmp_path: Path) -> None:
    from agents.cli import main

    out = tmp_path / "sweep"
    argv = [
        "sweep",
        "--policies",
        "pid",
        "--mass-scales",
        "1",
        "--amplitudes",
        "0",
        "0",
        "--episodes",
        "1",
        "--no-figures",
        "--no-progress",
        "-q",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert len((out / "sweep.csv").read_text().strip().splitlines()) == 1 + 2  # one cell, 2 joints


def test_out_may_not_be_the_current_folder(tmp_path: Path, monkeypatch, capsys) -> None:
    from agents.cli import main

    monkeypatch.chdir(tmp_path)
    argv = [
        "evaluate",
        "--policy",
        "pid",
        "--scenario",
        "thesis-nominal",
        "--episodes",
        "1",
        "--no-progress",
        "--out",
        ".",
    ]
    assert main(argv) == 2
    assert "current folder" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_compare_video_writes_a_clip_per_scenario(tmp_path, tiny):
    out = tmp_path / "v"
    code = cli.main(
        [
            "compare",
            "--policies",
            "pid",
            "smc",
            "--scenarios",
            tiny,
            "--video",
            "--video-seconds",
            "0.1",
            "--no-figures",
            "--out",
            str(out),
            "-q",
            "--no-progress",
        ]
    )
    assert code == 0
    assert sorted(p.name for p in (out / "video").iterdir()) == ["tiny.gif", "tiny.mp4"]
    refused = cli.main(
        [
            "compare",
            "--policies",
            "pid",
            "--scenarios",
            tiny,
            "--video",
            "smc",
            "--out",
            str(tmp_path / "w"),
            "-q",
            "--no-progress",
        ]
    )
    assert refused == 2
    assert not (tmp_path / "w").exists()
