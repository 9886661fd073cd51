"""The Ray backend on a real local Ray instance: same files as local, faults, seeds, tune.

One local instance (two CPUs) serves the module; tiny settings keep the module under two
minutes. Skipped where ray is not installed (CI installs it through the dev extra).
"""

import csv
import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

ray = pytest.importorskip("ray")

from agents.cli import app as cli  # noqa: E402
from tests.process_state import alive  # noqa: E402

pytestmark = [
    pytest.mark.ray,
    pytest.mark.slow,  # a local Ray instance and its tasks: about a minute
    pytest.mark.filterwarnings("ignore::DeprecationWarning"),
]


@pytest.fixture(scope="module")
def ray_instance():
    ray.init(num_cpus=2, logging_level="WARNING")
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


@pytest.fixture
def tiny(tmp_path, scenario_file):
    """The shared tiny scenario with 13 episodes: several shards."""
    return scenario_file(tmp_path / "tiny.yaml", episodes=13)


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
    assert (
        cli.main(
            [
                *argv,
                "--out",
                str(remote),
                "-q",
                "--no-progress",
                "--backend",
                "ray",
                "--shard-episodes",
                shard,
            ]
        )
        == 0
    )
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
        [
            "compare",
            "--policies",
            "pid",
            "smc",
            "--scenarios",
            tiny,
            "thesis-nominal",
            "--no-figures",
        ],
    )
    assert {"metrics.csv", "summary.md", "summary.json"} <= set(local)
    assert len([k for k in local if k.startswith("trajectories/")]) >= 4
    assert local == remote


def test_a_plugin_file_runs_on_ray_as_it_runs_here(ray_instance, tmp_path, tiny, monkeypatch):
    # each Ray task imports the plug-in by its name (the file's path made absolute)
    (tmp_path / "my_pd.py").write_text(
        "import numpy as np\n"
        "from baselines.base import Controller\n"
        "class PD(Controller):\n"
        "    def _law(self, obs, memory):\n"
        "        return -np.array([400.0, 150.0]) * obs['e'] - 40.0 * obs['dq'], memory\n"
    )
    monkeypatch.chdir(tmp_path)
    local, remote = run_both(
        tmp_path,
        ["compare", "--policies", "my_pd.py:PD", "pid", "--scenarios", tiny, "--no-figures"],
    )
    assert "my_pd.py:PD" in local["summary.md"].decode()
    assert local == remote


def test_sweep_on_ray_writes_the_local_files(ray_instance, tmp_path, tiny):
    local, remote = run_both(
        tmp_path,
        [
            "sweep",
            "--policies",
            "pid",
            "smc-bl",
            "--scenario",
            tiny,
            "--mass-scales",
            "1",
            "2",
            "--amplitudes",
            "0",
            "3",
            "--no-figures",
        ],
        shard="5",
    )
    assert list(local) == ["sweep.csv"]
    assert local == remote


def test_the_automatic_shard_size_gives_about_four_shards_per_cpu(ray_instance, tmp_path, tiny):
    from agents.eval.distributed import RayBackend
    from agents.eval.jobs import EvalJob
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


def test_a_killed_worker_is_retried_and_the_sweep_is_unchanged(
    ray_instance, tmp_path, scenario_file
):
    scenario = scenario_file(tmp_path / "slow.yaml", name="slow", duration=10.0, episodes=13)
    argv = [
        "sweep",
        "--policies",
        "pid",
        "--scenario",
        str(scenario),
        "--mass-scales",
        "1",
        "2",
        "--amplitudes",
        "0",
        "--episodes",
        "12",
        "--no-figures",
        "-q",
        "--no-progress",
    ]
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
        code = cli.main(
            [*argv, "--out", str(tmp_path / "ray"), "--backend", "ray", "--shard-episodes", "3"]
        )
    finally:
        stop.set()
        thread.join()
    assert code == 0
    assert killed, "no shard was running to be killed"
    assert files(tmp_path / "local") == files(tmp_path / "ray")


def test_ctrl_c_cancels_the_tasks_and_leaves_no_output(ray_instance, tmp_path, scenario_file):
    scenario = tmp_path / "slow.yaml"
    scenario_file(scenario, name="slow", duration=10.0, episodes=400)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "agents.cli",
            "sweep",
            "--policies",
            "pid",
            "smc",
            "--scenario",
            str(scenario),
            "--mass-scales",
            "1",
            "2",
            "3",
            "--amplitudes",
            "0",
            "--no-figures",
            "--no-progress",
            "--backend",
            "ray",
            "--address",
            ray_instance,
            "--shard-episodes",
            "20",
            "--out",
            str(out),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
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


def test_a_joined_cluster_is_not_this_process_s_and_its_shards_are_cancelled(ray_instance):
    from agents.eval.backends import open_backend
    from agents.eval.distributed import RayBackend, ray_session

    with ray_session(ray_instance) as started:
        assert started is False  # joined (already initialized here): not ended with the block
    with open_backend("ray", address=ray_instance) as backend:
        assert isinstance(backend, RayBackend)
        assert backend.cancel_pending  # on a cluster the command did not start: cancelled
    assert RayBackend(cancel_pending=False).cancel_pending is False


@ray.remote(max_retries=0)
def _stubborn(marker: str, ignore: bool) -> None:
    """Busy until cancelled; with ``ignore`` it notes the interrupt and goes on."""

    def interrupted(signum, frame):
        Path(marker + ".interrupted").touch()
        if not ignore:
            raise KeyboardInterrupt

    before = signal.signal(signal.SIGINT, interrupted)  # how Ray interrupts a task: SIGINT
    try:
        Path(marker).write_text(str(os.getpid()))
        while True:
            sum(range(10_000))
    finally:
        signal.signal(signal.SIGINT, before)


@pytest.mark.parametrize("ignore", [False, True], ids=["interruptible", "ignores-the-interrupt"])
def test_cancel_interrupts_first_and_kills_only_a_task_that_goes_on(ray_instance, tmp_path, ignore):
    from agents.eval.distributed import FORCE_AFTER_S, cancel

    marker = tmp_path / "pid"
    ref = _stubborn.remote(str(marker), ignore)
    deadline = time.monotonic() + 60
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    pid = int(marker.read_text())
    start = time.monotonic()
    cancel([ref], force=True)
    waited = time.monotonic() - start
    assert Path(f"{marker}.interrupted").exists()  # asked first, in every case
    with pytest.raises(ray.exceptions.TaskCancelledError):
        ray.get(ref, timeout=30)
    if ignore:  # killed only after the wait
        assert waited >= FORCE_AFTER_S
        deadline = time.monotonic() + 20
        while alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not alive(pid)
    else:  # ended by the interrupt: its worker lives on for the next task
        assert waited < FORCE_AFTER_S + 0.5
        assert alive(pid)


SPACE = """\
space:
  learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  gamma: {choice: [0.99, 2.0]}
initial:
  - {learning_rate: 3.0e-4, gamma: 0.99}
  - {learning_rate: 3.0e-4, gamma: 2.0}
"""


def test_tune_writes_a_best_config_that_train_takes(ray_instance, tmp_path, tiny_ppo_file):
    from agents.rl.config import load_config

    space = tmp_path / "space.yaml"
    space.write_text(SPACE)
    out = tmp_path / "tune"
    code = cli.main(
        [
            "tune",
            "--config",
            tiny_ppo_file,
            "--space",
            str(space),
            "--trials",
            "2",
            "--timesteps",
            "128",
            "--out",
            str(out),
            "-q",
        ]
    )
    assert code == 0
    with open(out / "trials.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(r["status"] for r in rows) == ["error", "finished"]
    failed = next(r for r in rows if r["status"] == "error")
    assert float(failed["gamma"]) == 2.0
    assert "gamma" in failed["error"]
    best = load_config(out / "best_config.yml")
    assert best.ppo["gamma"] == 0.99
    assert best.ppo["learning_rate"] == pytest.approx(3.0e-4)
    assert (out / "run_card.json").is_file()
    assert (
        cli.main(
            [
                "train",
                "--config",
                str(out / "best_config.yml"),
                "--timesteps",
                "64",
                "--n-envs",
                "2",
                "--seed",
                "0",
                "--out",
                str(tmp_path / "best"),
                "-q",
            ]
        )
        == 0
    )


def test_shards_keep_the_engines_batches_and_cover_every_episode_once():
    from agents.eval.distributed import plan_shards
    from agents.eval.engine import group_key
    from agents.eval.jobs import EvalJob
    from agents.eval.sweep import sweep_cells
    from two_link_env.scenarios import get_scenario

    cells = [
        c for _, _, c in sweep_cells(get_scenario("random-targets"), [1, 2, 5], [0, 3], episodes=7)
    ]
    jobs = [EvalJob("pid", tuple(cells)), EvalJob("smc", tuple(cells[:1]))]
    shards = plan_shards(jobs, 10)
    assert [s.id for s in shards] == list(range(len(shards)))
    for shard in shards:
        assert 0 < shard.episodes <= 10
        keys = {group_key(jobs[shard.job].scenarios[s]) for s, _, _ in shard.blocks}
        assert len(keys) == 1  # one vector env per shard, as in the local run
    for j, job in enumerate(jobs):
        for s, scenario in enumerate(job.scenarios):
            ranges = [(lo, hi) for sh in shards if sh.job == j for t, lo, hi in sh.blocks if t == s]
            assert ranges[0][0] == 0
            assert ranges[-1][1] == scenario.episodes
            assert all(a[1] == b[0] for a, b in itertools.pairwise(ranges))
    with pytest.raises(ValueError, match="shard_episodes"):
        plan_shards(jobs, 0)


def test_two_seeds_on_ray_stop_on_ctrl_c_resume_and_are_summarized(
    ray_instance, tmp_path, tiny_ppo
):
    config = tmp_path / "long.yaml"
    config.write_text(yaml.safe_dump(tiny_ppo(n_timesteps=1_000_000)))
    out = tmp_path / "seeds"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "agents.cli",
            "train",
            "--config",
            str(config),
            "--seeds",
            "0-1",
            "--backend",
            "ray",
            "--address",
            ray_instance,
            "--n-envs",
            "2",
            "--out",
            str(out),
            "-q",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 90
    cards = [out / f"seed_{k}" / "run_card.json" for k in (0, 1)]
    while time.monotonic() < deadline:
        if all(c.is_file() and json.loads(c.read_text())["evaluations"] for c in cards):
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)  # both seeds are training in parallel now
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert f"--resume {out}" in err
    for card in cards:
        assert json.loads(card.read_text())["status"] == "interrupted"
    assert not (out / "seeds.json").exists()
    code = cli.main(["train", "--resume", str(out), "--backend", "ray", "--timesteps", "512", "-q"])
    assert code == 0
    for seed, card in enumerate(cards):
        data = json.loads(card.read_text())
        assert (data["seed"], data["status"], len(data["resumed"])) == (seed, "finished", 1)
        assert data["num_timesteps"] >= 512  # the interrupt may have come later than 512
        assert (card.parent / "model.zip").is_file()
    summary = json.loads((out / "seeds.json").read_text())
    assert [r["seed"] for r in summary["seeds"]] == [0, 1]
    assert summary["aggregate"]["final_success"]["n"] == 2
    assert "Across seeds" in (out / "seeds.md").read_text()
    before = cards[0].read_text()
    assert cli.main(["train", "--resume", str(out), "--backend", "ray", "-q"]) == 0
    assert cards[0].read_text() == before  # a finished seed is left alone


def test_a_worker_that_dies_on_every_retry_is_one_line_exit_1_and_no_output(
    ray_instance, tmp_path, scenario_file, capfd
):
    from agents.eval.distributed import MAX_RETRIES

    scenario = scenario_file(tmp_path / "slow.yaml", name="slow", duration=10.0, episodes=4)
    out = tmp_path / "out"
    killed: set[int] = set()
    stop = threading.Event()

    def killer():  # every try of every shard dies, as under a persistent fault
        while not stop.is_set():
            for pid in set(_shard_pids()) - killed:
                os.kill(pid, signal.SIGKILL)
                killed.add(pid)
            time.sleep(0.005)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    capfd.readouterr()
    try:
        code = cli.main(
            [
                "evaluate",
                "--policy",
                "pid",
                "--scenario",
                str(scenario),
                "--backend",
                "ray",
                "--shard-episodes",
                "4",
                "--no-progress",
                "--out",
                str(out),
            ]
        )
    finally:
        stop.set()
        thread.join()
    err = capfd.readouterr().err
    ours = [line for line in err.splitlines() if line.startswith("two-link-arm")]
    assert code == 1, err
    assert len(killed) == MAX_RETRIES + 1  # the first try and every retry
    assert len(ours) == 1, err
    assert f"died running task 0 and its {MAX_RETRIES} retries" in ours[0]
    assert "Traceback" not in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]
