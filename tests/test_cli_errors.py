"""Every bad input reaches the CLI user as one line and exit status 2; nothing is lost.

Regression tests for the classes of faults found by trying ~190 bad inputs, and a fuzz test over
every subcommand with malformed numbers, files and folders.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agents.cli import main

ROOT = Path(__file__).resolve().parents[1]

FAST = {"duration": 0.05, "seed": 3}
"""The shared tiny scenario, shorter: the fuzz runs it many times."""


def one_line_usage_error(capsys, argv) -> str:
    capsys.readouterr()
    code = main([*argv, "--no-progress"] if argv[0] != "list" else argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, (argv, err)
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def test_settings_refused_after_parsing_are_one_line(tmp_path, capsys, scenario_file):
    bad = {"env": {"disturbance": [{"kind": "sinusoid", "amplitude": 1.0, "frequency": -2.0}]}}
    bad_frequency = scenario_file(tmp_path / "neg.yaml", **bad)
    err = one_line_usage_error(
        capsys,
        [
            "evaluate",
            "--policy",
            "pid",
            "--scenario",
            str(bad_frequency),
            "--out",
            str(tmp_path / "a"),
        ],
    )
    assert "frequency" in err
    latin = Path(scenario_file(tmp_path / "latin.yaml"))
    latin.write_bytes(latin.read_bytes() + "# caf\xe9\n".encode("latin-1"))
    err = one_line_usage_error(
        capsys,
        ["evaluate", "--policy", "pid", "--scenario", str(latin), "--out", str(tmp_path / "b")],
    )
    assert "UTF-8" in err
    assert not (tmp_path / "a").exists()
    assert not (tmp_path / "b").exists()


def test_agent_file_with_an_absurd_action_scale_is_refused(tmp_path, capsys):
    import agents

    shipped = Path(agents.shipped_agent_path()).parent
    agent = tmp_path / "agent"
    shutil.copytree(shipped, agent)
    meta = json.loads((agent / "agent.json").read_text())
    meta["action_scale"] = 1e300
    (agent / "agent.json").write_text(json.dumps(meta))
    err = one_line_usage_error(
        capsys,
        [
            "evaluate",
            "--policy",
            f"ppo:{agent}",
            "--scenario",
            "thesis-nominal",
            "--out",
            str(tmp_path / "e"),
        ],
    )
    assert "action_scale" in err


@pytest.mark.parametrize(
    ("change", "word"),
    [({"n_steps": 1, "n_envs": 1}, "n_steps * n_envs"), ({"eval": {"scenario": "nope"}}, "eval")],
)
def test_train_refuses_before_writing_anything(tmp_path, capsys, change, word):
    import yaml

    from agents.rl.config import default_config_path

    data = yaml.safe_load(default_config_path().read_text())
    data["TwoLinkArm-v0"].update(change)
    config = tmp_path / "c.yml"
    config.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    err = one_line_usage_error(
        capsys, ["train", "--config", str(config), "--seed", "0", "--out", str(out)]
    )
    assert word in err
    assert not out.exists()


HOLD_LOCK = """
import sys, time
from agents.io import output_lock
with output_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(60)
"""

TAKE_LOCK = """
import sys, time
from agents.io import OutputExistsError, output_lock
while time.time() < float(sys.argv[2]):  # every process tries at the same moment
    pass
try:
    with output_lock(sys.argv[1]):
        print("took", flush=True)
        time.sleep(1.0)
except OutputExistsError:
    print("refused", flush=True)
"""


def test_the_output_lock_cannot_be_taken_twice(tmp_path):
    """Four processes try to take over a stale lock at once: exactly one gets it."""
    import time

    out = tmp_path / "ev"
    (tmp_path / ".ev.lock").write_text("999999999\n")  # left by a run that no longer exists
    start = time.time() + 3.0
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", TAKE_LOCK, str(out), str(start)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(4)
    ]
    answers = sorted(p.communicate(timeout=120)[0].strip() for p in procs)
    assert answers == ["refused", "refused", "refused", "took"]
    assert not (tmp_path / ".ev.lock").exists()


def test_a_second_writer_into_the_same_out_is_refused(tmp_path, capsys, monkeypatch):
    out = tmp_path / "ev"
    argv = [
        "evaluate",
        "--policy",
        "pid",
        "--scenario",
        "thesis-nominal",
        "--dt",
        "0.05",
        "--out",
        str(out),
        "--no-progress",
        "-q",
    ]
    # another live run holds the lock
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(out)], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None
        assert holder.stdout.readline().strip() == "held"
        err = one_line_usage_error(capsys, argv[:-2])
        assert "another two-link-arm run" in err
        assert str(holder.pid) in err
    finally:
        holder.kill()  # killed while holding it: its lock file stays, with its PID
        holder.communicate()
    assert (tmp_path / ".ev.lock").read_text().strip() == str(holder.pid)
    # its writer is gone: the stale lock is taken over
    assert main(argv) == 0
    assert not (tmp_path / ".ev.lock").exists()
    # a writer that ignores the lock and fills --out while we run: we refuse at commit
    import agents.eval.engine as engine

    real = engine._block_metrics

    def meddle(*args, **kwargs):
        other = tmp_path / "ev2"
        other.mkdir(exist_ok=True)
        (other / "theirs.txt").write_text("mine")
        return real(*args, **kwargs)

    monkeypatch.setattr(engine, "_block_metrics", meddle)
    err = one_line_usage_error(capsys, [*argv[:-4], "--out", str(tmp_path / "ev2")])
    assert "another process" in err
    assert (tmp_path / "ev2" / "theirs.txt").read_text() == "mine"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@pytest.mark.slow
def test_ctrl_c_while_the_libraries_load_exits_130_quietly():
    code = (
        "import builtins, sys\n"
        "real = builtins.__import__\n"
        "def imp(name, *a, **k):\n"
        "    if name == 'numba':\n"
        "        raise KeyboardInterrupt\n"
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = imp\n"
        "from agents.cli import main\n"
        "sys.exit(main(['list']))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 130
    assert "Traceback" not in done.stderr
    assert done.stderr.strip() == "two-link-arm: interrupted"


# --------------------------------------------------------------------------- fuzz

NUMBERS = ["0", "-1", "1.5", "abc", "", "nan", "inf", "-inf", "1e999", "1e-300", "0x10", "2", "3"]
FILES = ["missing.yaml", "dir.yaml", "binary.yaml", "garbage.yaml", "tiny.yaml", "keep.txt"]


def _setup(folder: Path, scenario_file) -> None:
    (folder / "dir.yaml").mkdir()
    (folder / "binary.yaml").write_bytes(bytes(range(256)))
    (folder / "garbage.yaml").write_text("name: [unclosed\n  - : :\n")
    scenario_file(folder / "tiny.yaml", **FAST)
    (folder / "keep.txt").write_text("a file the CLI did not write\n")
    (folder / "full").mkdir()
    (folder / "full" / "mine.txt").write_text("not an output\n")


def _snapshot(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@st.composite
def argv_strategy(draw):
    command = draw(st.sampled_from(["evaluate", "compare", "sweep", "train", "list", "reproduce"]))
    # half of the runs are valid (they write outputs), the others have malformed settings
    good = draw(st.booleans())

    def pick(valid: list[str], invalid: list[str]) -> str:
        return draw(st.sampled_from(valid if good else valid + invalid))

    num = NUMBERS
    argv = [command]
    if command == "evaluate":
        argv += ["--policy", pick(["pid", "smc-bl"], ["nope", "ppo:missing"])]
        argv += ["--scenario", pick(["tiny.yaml"], [*FILES, "x"])]
        argv += ["--trajectories", pick(["none", "first", "all"], ["some"])]
    elif command == "compare":
        argv += ["--policies", pick(["pid", "ctc"], ["nope"]), "--scenarios"]
        argv += [pick(["tiny.yaml"], FILES)]
    elif command == "sweep":
        argv += ["--policies", "pid", "--scenario", pick(["tiny.yaml"], FILES), "--no-figures"]
        argv += ["--mass-scales", pick(["2"], num), "--amplitudes", pick(["1"], num)]
    elif command == "train":
        # never a valid training run: one malformed setting at least
        argv += draw(
            st.sampled_from(
                [
                    ["--timesteps", draw(st.sampled_from(["abc", "0", "-5", "1e999", ""]))],
                    ["--n-envs", draw(st.sampled_from(["0", "-1", "x"]))],
                    ["--config", draw(st.sampled_from([f for f in FILES if f != "tiny.yaml"]))],
                    ["--resume", draw(st.sampled_from(["missing", "keep.txt", "full"]))],
                    ["--seed", draw(st.sampled_from(["-1", "x", "1.5", "99999999999"]))],
                ]
            )
        )
    elif command == "reproduce":
        return [*argv, "--out", draw(st.sampled_from(["keep.txt", "full", "keep.txt/sub"]))]
    if command == "list":
        return argv + draw(st.sampled_from([[], ["--bogus"]]))
    if command in ("evaluate", "compare", "sweep"):
        argv += ["--episodes", pick(["1", "2"], num), "--seed", pick(["0", "7"], num)]
        argv += ["--dt", pick(["0.01", "0.025"], num)]
    out = ["out_new"] if good else ["out_new", "full", "keep.txt", "keep.txt/sub"]
    return [*argv, "--out", draw(st.sampled_from(out))]


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@pytest.mark.slow
@given(argv=argv_strategy())
def test_cli_fuzz_never_crashes_and_never_touches_other_files(
    tmp_path_factory, scenario_file, argv
):
    folder = tmp_path_factory.mktemp("fuzz")
    _setup(folder, scenario_file)
    before = _snapshot(folder)
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        try:
            code = main([*argv, "--no-progress"] if argv[:1] != ["list"] else argv)
        except SystemExit as exc:  # argparse: usage errors (2) and --help (0)
            code = exc.code
    finally:
        os.chdir(cwd)
    assert code in (0, 2, 130), argv
    after = _snapshot(folder)
    for name, digest in before.items():  # nothing the CLI did not write is changed or deleted
        assert after.get(name) == digest, (argv, name)
    new = {Path(n).parts[0] for n in after if n not in before}
    assert new <= {"out_new"}, (argv, new)
    assert not [p for p in folder.iterdir() if p.name.startswith(".")], argv  # no staging/lock
