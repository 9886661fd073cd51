"""The Ray backend on a real local Ray instance: same files as local, faults, seeds, tune.

One local instance (two CPUs) serves the module; tiny settings keep the module under two
minutes. Skipped where ray is not installed (CI installs it through the dev extra).
"""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from agents.cli import app as cli  # noqa: E402

pytestmark = [pytest.mark.ray, pytest.mark.filterwarnings("ignore::DeprecationWarning")]

TINY = """\
name: tiny
description: short random episodes
env:
  task: {kind: random, low: -1.0, high: 1.0}
  randomization: {m2: {uniform_scale: [0.5, 1.5]}}
  disturbance:
    - {kind: sinusoid, amplitude: 1.0, frequency: 2.0, phase: {uniform_absolute: [0.0, 6.0]}}
duration: 0.3
episodes: 13
seed: 11
"""

SLOW = TINY.replace("duration: 0.3", "duration: 10.0").replace("name: tiny", "name: slow")


@pytest.fixture(scope="module")
def ray_instance():
    ray.init(num_cpus=2, logging_level="WARNING")
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return str(path)


def files(folder):
    """``{relative path: bytes}`` of an output, without the run card (it records the backend)."""
    folder = Path(folder)
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != "run_card.json"
    }


def run_both(tmp_path, argv, shard="3"):
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert cli.main([*argv, "--out", str(local), "-q", "--no-progress"]) == 0
    assert cli.main([*argv, "--out", str(remote), "-q", "--no-progress", "--backend", "ray",
                     "--shard-episodes", shard]) == 0  # fmt: skip
    return files(local), files(remote)


def test_evaluate_on_ray_writes_the_local_files(ray_instance, tmp_path, tiny):
    local, remote = run_both(
        tmp_path, ["evaluate", "--policy", "smc-bl", "--scenario", tiny, "--trajectories", "all"]
    )
    assert set(local) == {"metrics.csv", "summary.json", "trajectories/smc-bl__tiny.parquet"} or (
        "trajectories/smc-bl__tiny.csv" in local
    )
    assert local == remote


def test_compare_on_ray_writes_the_local_files(ray_instance, tmp_path, tiny):
    local, remote = run_both(
        tmp_path,
        ["compare", "--policies", "pid", "smc", "--scenarios", tiny, "thesis-nominal",
         "--no-figures"],
    )  # fmt: skip
    assert {"metrics.csv", "summary.md", "summary.json"} <= set(local)
    assert len([k for k in local if k.startswith("trajectories/")]) == 4
    assert local == remote


def test_sweep_on_ray_writes_the_local_files(ray_instance, tmp_path, tiny):
    local, remote = run_both(
        tmp_path,
        ["sweep", "--policies", "pid", "smc-bl", "--scenario", tiny, "--mass-scales", "1", "2",
         "--amplitudes", "0", "3", "--no-figures"],
        shard="5",
    )  # fmt: skip
    assert list(local) == ["sweep.csv"]
    assert local == remote


def test_the_automatic_shard_size_gives_about_four_shards_per_cpu(ray_instance, tmp_path, tiny):
    from agents.eval.backends import EvalJob
    from agents.eval.distributed import RayBackend
    from two_link_env.scenarios import load_scenario

    scenario = load_scenario(tiny)
    backend = RayBackend()
    shards = backend.plan([EvalJob("pid", (scenario,))])
    assert len(shards) == 7  # 13 episodes, 2 CPUs: 8 shards of at most 2 episodes asked for
    assert next(b for s in shards for b in s.blocks) == (0, 0, 2)


def _shard_pids():
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                cmd = fh.read()
        except OSError:
            continue
        if cmd.startswith(b"ray::run_shard"):
            pids.append(int(entry))
    return pids


def test_a_killed_worker_is_retried_and_the_sweep_is_unchanged(ray_instance, tmp_path):
    scenario = tmp_path / "slow.yaml"
    scenario.write_text(SLOW)
    argv = ["sweep", "--policies", "pid", "--scenario", str(scenario), "--mass-scales", "1",
            "2", "--amplitudes", "0", "--episodes", "12", "--no-figures", "-q",
            "--no-progress"]  # fmt: skip
    assert cli.main([*argv, "--out", str(tmp_path / "local")]) == 0
    killed = []
    stop = threading.Event()

    def killer():
        while not stop.is_set() and not killed:
            for pid in _shard_pids():
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                break
            time.sleep(0.005)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    try:
        code = cli.main([*argv, "--out", str(tmp_path / "ray"), "--backend", "ray",
                         "--shard-episodes", "3"])  # fmt: skip
    finally:
        stop.set()
        thread.join()
    assert code == 0
    assert killed, "no shard was running to be killed"
    assert files(tmp_path / "local") == files(tmp_path / "ray")


def test_ctrl_c_cancels_the_tasks_and_leaves_no_output(ray_instance, tmp_path):
    scenario = tmp_path / "slow.yaml"
    scenario.write_text(SLOW.replace("episodes: 13", "episodes: 400"))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "agents.cli", "sweep", "--policies", "pid", "smc", "--scenario",
         str(scenario), "--mass-scales", "1", "2", "3", "--amplitudes", "0", "--no-figures",
         "--no-progress", "--backend", "ray", "--address", ray_instance, "--shard-episodes", "20",
         "--out", str(out)],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while not _shard_pids() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _shard_pids(), "the sweep's shards never started"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "no output was written" in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]
    deadline = time.monotonic() + 20
    while _shard_pids() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _shard_pids(), "cancelled shards still running"
