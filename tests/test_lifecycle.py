"""No process outlives its command, and an interrupted command leaves earlier output as it was.

The commands run as real processes that are stopped with Ctrl-C (SIGINT), SIGTERM and SIGKILL
while their workers (the local pool, or a Ray instance the command started) are busy. Every
process of a run carries a test tag in its environment, inherited down the process tree, so
that the test finds each of them, however deep, from ``/proc``. After each stop: exit status
130, 143 or -9; no tagged process alive 2 s after the command ended; the earlier output in
``--out`` byte for byte as it was; and the next run into the same folder takes over the lock a
killed run left.

The pieces are tested on their own first, fast: the parent-death signal and its fallback, the
SIGTERM handler, the reaper of tagged processes, the recovery of a killed commit, and a worker
that dies mid-run (one line, exit 1, no output).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import uuid
from pathlib import Path

import pytest
import yaml

from agents.cli import app as cli
from agents.io import OutputDir, recover_output
from agents.processes import (
    OWNER_VARIABLE,
    WATCH_PERIOD_S,
    SigtermHandler,
    Terminated,
    sigterm_as_interrupt,
    stop_processes,
)
from tests.process_state import alive, command_line

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="reads the process tree from /proc"
)

ROOT = Path(__file__).resolve().parents[1]
TAG_VARIABLE = "TWO_LINK_ARM_TEST_RUN"
GRACE_S = 2.0
"""How long after its command ends a process of it may still be seen."""


# --------------------------------------------------------------------------- helpers


def tagged(tag: str) -> list[int]:
    """Live processes whose environment holds ``TAG_VARIABLE=tag``."""
    entry = f"{TAG_VARIABLE}={tag}".encode()
    found = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            environ = Path(f"/proc/{name}/environ").read_bytes().split(b"\0")
            state = Path(f"/proc/{name}/stat").read_bytes().rpartition(b")")[2].split()[0]
        except (OSError, IndexError):
            continue
        if entry in environ and state not in (b"Z", b"X"):
            found.append(int(name))
    return found


def wait_until(predicate, timeout: float, step: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


def assert_all_gone(tag: str) -> None:
    """No process of the run is alive within :data:`GRACE_S` of its end."""
    if not wait_until(lambda: not tagged(tag), GRACE_S):
        left = {pid: command_line(pid) for pid in tagged(tag)}
        for pid in left:  # do not leave them to the next test
            with_suppressed_kill(pid)
        raise AssertionError(f"processes outlived their command by {GRACE_S} s: {left}")


def with_suppressed_kill(pid: int) -> None:
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGKILL)


def snapshot(folder: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every file under ``folder``."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def leftovers(out: Path) -> list[str]:
    """The staging folders and lock file beside ``out``."""
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


class Run:
    """``python -m agents.cli ARGV`` as a tagged process, its output in files."""

    def __init__(self, argv: list[str], folder: Path) -> None:
        self.tag = uuid.uuid4().hex
        folder.mkdir(parents=True, exist_ok=True)
        self.err_path = folder / f"stderr-{self.tag}.txt"
        env = {**os.environ, TAG_VARIABLE: self.tag, "PYTHONUNBUFFERED": "1"}
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(":")
        # the workers' inherited descriptors must not hold this test on a pipe: files
        with self.err_path.open("w") as err:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "agents.cli", *argv],
                cwd=ROOT,
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=err,
            )

    def processes(self) -> list[int]:
        return tagged(self.tag)

    def stop(self, signum: int, timeout: float = 60.0) -> int:
        self.proc.send_signal(signum)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            for pid in self.processes():
                with_suppressed_kill(pid)
            raise

    def wait(self, timeout: float = 300.0) -> int:
        return self.proc.wait(timeout)

    @property
    def stderr(self) -> str:
        return self.err_path.read_text()


def run_cli(argv: list[str]) -> None:
    """Run a command in this process to its end; it must succeed."""
    assert cli.main(argv) == 0


EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGKILL: -signal.SIGKILL}
MESSAGE = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated (SIGTERM)"}
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGKILL]


def check_stopped(run: Run, signum: int, code: int) -> None:
    """Exit status, one line saying why (not for SIGKILL), and no process left."""
    assert code == EXIT[signum], run.stderr
    assert_all_gone(run.tag)
    if signum in MESSAGE:
        lines = [line for line in run.stderr.splitlines() if line.strip()]
        assert "Traceback" not in run.stderr, run.stderr
        assert MESSAGE[signum] in lines[-1], run.stderr


# --------------------------------------------------------------------------- the pieces


WORKER_MODULE = textwrap.dedent(
    """
    import time

    def worker(parent_pid, fallback):
        import agents.processes as processes

        if fallback:  # as where PR_SET_PDEATHSIG does not exist
            processes._set_parent_death_signal = lambda signum: False
        print(processes.die_with_parent(parent_pid), flush=True)
        time.sleep(120)
    """
)

PARENT = textwrap.dedent(
    """
    import multiprocessing, os, sys, time
    sys.path.insert(0, sys.argv[1])
    from lifecycle_worker import worker
    if __name__ == "__main__":
        context = multiprocessing.get_context("spawn")
        p = context.Process(target=worker, args=(os.getpid(), sys.argv[2] == "fallback"))
        p.start()
        print(p.pid, flush=True)
        time.sleep(120)
    """
)


@pytest.mark.parametrize("how", ["pdeathsig", "fallback"])
def test_a_worker_dies_with_its_killed_parent(tmp_path, how):
    """The worker, watching its parent one way or the other, is gone once the parent is."""
    (tmp_path / "lifecycle_worker.py").write_text(WORKER_MODULE)
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    tag = uuid.uuid4().hex
    env = {**os.environ, TAG_VARIABLE: tag}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(":")
    parent = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path), how],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert parent.stdout is not None
    worker = int(parent.stdout.readline())
    assert parent.stdout.readline().strip() == ("sentinel" if how == "fallback" else how)
    assert worker in tagged(tag)
    parent.kill()
    parent.communicate()
    assert wait_until(lambda: worker not in tagged(tag), GRACE_S), "the worker outlived its parent"


def test_sigterm_raises_terminated_once_and_the_handler_is_restored():
    before = signal.getsignal(signal.SIGTERM)
    with sigterm_as_interrupt() as handler:
        with pytest.raises(Terminated):
            signal.raise_signal(signal.SIGTERM)
        assert handler.terminated
        signal.raise_signal(signal.SIGTERM)  # a second one does not cut the cleanup short
        assert handler.received == 2
        with sigterm_as_interrupt() as inner:
            assert inner is handler  # nested blocks report to the outermost
    assert signal.getsignal(signal.SIGTERM) is before
    assert isinstance(handler, SigtermHandler)
    assert issubclass(Terminated, KeyboardInterrupt)  # every Ctrl-C cleanup runs on SIGTERM


OWNER = textwrap.dedent(
    """
    import subprocess, sys, time
    from agents.processes import owned_processes
    with owned_processes():
        # as Ray's agents, which overwrite what /proc shows of their environment: untagged
        hidden = subprocess.Popen(
            [sys.executable, "-c", "import time; time.sleep(120)"],
            env={},
            start_new_session=True,
            stdout=subprocess.DEVNULL,
        )
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
        grandchild = subprocess.Popen(
            [sys.executable, "-c",
             "import subprocess, sys, time;"
             "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)']);"
             "time.sleep(120)"],
            start_new_session=True,  # out of the process group too
        )
        print(child.pid, grandchild.pid, hidden.pid, flush=True)
        if sys.argv[1] == "leave":
            time.sleep(1.0)
        else:
            time.sleep(120)
    print("left", flush=True)
    time.sleep(120 if sys.argv[1] == "leave" else 0)
    """
)


@pytest.mark.parametrize("how", ["killed", "leave"])
def test_the_processes_of_an_owned_block_end_with_it(tmp_path, how):
    """Whatever they became (new session, grandchildren, untagged), the block's processes end."""
    tag = uuid.uuid4().hex
    env = {**os.environ, TAG_VARIABLE: tag}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(":")
    owner = subprocess.Popen(
        [sys.executable, "-c", OWNER, how], cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True
    )
    assert owner.stdout is not None
    pids = [int(v) for v in owner.stdout.readline().split()]
    hidden = pids.pop()
    assert wait_until(lambda: len(tagged(tag)) >= 5, 10)  # owner, reaper, child, 2 grandchildren
    assert alive(hidden)
    assert TAG_VARIABLE not in Path(f"/proc/{hidden}/environ").read_text()
    try:
        if how == "killed":
            time.sleep(2 * WATCH_PERIOD_S)  # the reaper has seen the untagged one
            owner.kill()
            owner.wait()
            assert_all_gone(tag)
            assert wait_until(lambda: not alive(hidden), GRACE_S)
        else:
            assert owner.stdout.readline().strip() == "left"
            assert wait_until(lambda: tagged(tag) == [owner.pid], GRACE_S), [
                command_line(p) for p in tagged(tag)
            ]
            assert not set(pids) & set(tagged(tag))
            assert not alive(hidden)
    finally:
        owner.kill()
        for pid in [*tagged(tag), hidden]:
            with_suppressed_kill(pid)
        owner.communicate()
    assert OWNER_VARIABLE not in os.environ


def test_stop_processes_ends_a_worker_that_ignores_sigterm():
    context = multiprocessing.get_context("spawn")
    p = context.Process(target=_ignore_sigterm_and_sleep)
    p.start()
    time.sleep(0.5)
    started = time.monotonic()
    stop_processes([p], grace_s=0.3)
    assert not p.is_alive()
    assert time.monotonic() - started < 3.0


def _ignore_sigterm_and_sleep() -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    time.sleep(60)


def test_a_commit_cut_short_by_a_kill_is_undone_by_the_next_run(tmp_path):
    """Killed between the two renames: the earlier output comes back, staging goes."""
    out = tmp_path / "out"
    old = tmp_path / ".out.old-abc"
    (old / "out").mkdir(parents=True)
    (old / "out" / "run_card.json").write_text("{}")
    (old / "out" / "metrics.csv").write_text("earlier\n")
    (tmp_path / ".out.partial-xyz").mkdir()
    (tmp_path / ".out.partial-xyz" / "half.csv").write_text("half")
    (tmp_path / ".other.partial-keep").mkdir()  # another folder's: not ours to touch
    with pytest.raises(Exception, match="not empty"):
        OutputDir(out)  # the restored earlier output is not replaced without --force
    assert (out / "metrics.csv").read_text() == "earlier\n"
    assert leftovers(out) == []
    assert (tmp_path / ".other.partial-keep").is_dir()
    assert recover_output(out) == []


def test_a_worker_that_dies_is_one_line_exit_1_and_no_output(tmp_path, capsys, scenario_file):
    """A pool worker killed mid-run (as by the OOM killer): one line, status 1, nothing written."""
    scenario = scenario_file(tmp_path / "slow.yaml", name="slow", duration=10.0, episodes=300)
    out = tmp_path / "out"
    killed: list[int] = []
    stop = threading.Event()

    def killer() -> None:
        while not stop.is_set() and not killed:
            workers = [p for p in multiprocessing.active_children() if p.name.startswith("Spawn")]
            if len(workers) == 2:
                time.sleep(1.0)  # let them import and start evaluating
                os.kill(workers[0].pid, signal.SIGKILL)
                killed.append(workers[0].pid)
            time.sleep(0.02)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    try:
        code = cli.main(
            [
                "compare",
                "--policies",
                "pid",
                "smc",
                "--scenarios",
                scenario,
                "--workers",
                "2",
                "--no-figures",
                "--no-equal-actuators",
                "--trajectories",
                "none",
                "--no-progress",
                "--out",
                str(out),
            ]
        )
    finally:
        stop.set()
        thread.join()
    err = capsys.readouterr().err.strip()
    assert killed
    assert code == 1, err
    assert len(err.splitlines()) == 1, err
    assert "worker process ended" in err
    assert not out.exists()
    assert leftovers(out) == []
    assert not multiprocessing.active_children()


# --------------------------------------------------------------------------- whole commands


@pytest.fixture
def slow_scenario(tmp_path, scenario_file):
    """Episodes long enough that a run is still busy when it is stopped."""
    return scenario_file(tmp_path / "slow.yaml", name="slow", duration=10.0, episodes=300)


@pytest.fixture
def quick_scenario(tmp_path, scenario_file):
    return scenario_file(tmp_path / "quick.yaml", name="quick", duration=0.1, episodes=2)


def evaluation(command: str, scenario: str, backend: list[str]) -> list[str]:
    common = ["--no-progress", "--force", *backend]
    if command == "compare":
        return [
            "compare",
            "--policies",
            "pid",
            "smc",
            "smc-bl",
            "ctc",
            "--scenarios",
            scenario,
            "--no-figures",
            "--no-equal-actuators",
            "--trajectories",
            "none",
            *common,
        ]
    return [
        "sweep",
        "--policies",
        "pid",
        "smc",
        "--scenario",
        scenario,
        "--mass-scales",
        "1",
        "2",
        "--amplitudes",
        "0",
        "1",
        "--no-figures",
        *common,
    ]


BACKENDS = {"local": ["--workers", "2"], "ray": ["--backend", "ray", "--shard-episodes", "50"]}


def busy(run: Run, backend: str) -> bool:
    """Whether the run's workers are up: two pool workers, or Ray's shards."""
    pids = run.processes()
    if backend == "local":
        return sum("spawn_main" in command_line(p) for p in pids) >= 2
    return any(command_line(p).startswith("ray::run_shard") for p in pids)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["local", pytest.param("ray", marks=pytest.mark.ray)])
@pytest.mark.parametrize("command", ["compare", "sweep"])
@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_a_stopped_evaluation_leaves_no_process_and_the_earlier_output(
    tmp_path, slow_scenario, quick_scenario, command, backend, signum
):
    if backend == "ray":
        pytest.importorskip("ray")
    out = tmp_path / "out"
    run_cli([*evaluation(command, quick_scenario, ["--workers", "1"]), "--out", str(out)])
    earlier = snapshot(out)
    run = Run([*evaluation(command, slow_scenario, BACKENDS[backend]), "--out", str(out)], tmp_path)
    assert wait_until(lambda: busy(run, backend), 120, step=0.05), run.stderr
    time.sleep(0.5)
    code = run.stop(signum)
    check_stopped(run, signum, code)
    assert snapshot(out) == earlier
    if signum == signal.SIGKILL:  # no chance to clean up: the next run does it
        assert f".{out.name}.lock" in leftovers(out)
    else:
        assert leftovers(out) == []
    run_cli([*evaluation(command, quick_scenario, ["--workers", "1"]), "--out", str(out)])
    assert leftovers(out) == []
    assert json.loads((out / "run_card.json").read_text())["command"] == command


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["local", pytest.param("ray", marks=pytest.mark.ray)])
@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_stopped_training_seeds_leave_no_process_and_the_finished_seed(
    tmp_path, tiny_ppo, backend, signum
):
    if backend == "ray":
        pytest.importorskip("ray")
    config = tmp_path / "long.yaml"
    local = backend == "local"
    # locally the seeds train in turn: seed 0 to its end, then seed 1 is stopped while it
    # trains; on Ray both train at once, for as long as it takes
    config.write_text(yaml.safe_dump(tiny_ppo(n_timesteps=2048 if local else 1_000_000)))
    out = tmp_path / "seeds"
    argv = ["train", "--config", str(config), "--n-envs", "2", "--seeds", "0-1", "-q"]
    run = Run([*argv, "--out", str(out), *([] if local else ["--backend", "ray"])], tmp_path)
    cards = [out / f"seed_{k}" / "run_card.json" for k in (0, 1)]

    def training(card: Path) -> bool:
        try:
            return bool(json.loads(card.read_text())["evaluations"])
        except (OSError, ValueError, KeyError):
            return False

    finished = None
    if local:
        assert wait_until(cards[1].is_file, 180, step=0.01), run.stderr
        finished = snapshot(out / "seed_0")
        assert json.loads(cards[0].read_text())["status"] == "finished"
    assert wait_until(lambda: all(training(c) for c in cards[0 if local else 1 :]), 180, step=0.02)
    code = run.stop(signum, timeout=150)
    check_stopped(run, signum, code)
    assert json.loads(cards[1].read_text())["status"] != "finished"
    if finished is not None:
        assert snapshot(out / "seed_0") == finished
    if signum == signal.SIGKILL:
        assert f".{out.name}.lock" in leftovers(out)
    else:
        assert leftovers(out) == []
    # the next run takes over any stale lock and finishes the work (a short budget on Ray's)
    resume = ["train", "--resume", str(out), "-q", *([] if local else ["--timesteps", "512"])]
    run_cli(resume)
    if finished is not None:
        assert snapshot(out / "seed_0") == finished
    assert all(json.loads(c.read_text())["status"] == "finished" for c in cards)
    assert (out / "seeds.json").is_file()
    assert leftovers(out) == []
