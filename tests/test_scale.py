"""What lets runs grow: rows streamed to disk, bounded bootstrap batches, a 65 536-arm env.

The sizes and speeds themselves are measured in ``benchmarks/soak.py``; these tests pin the
behaviour the measurements rely on: the streamed rows are the bytes the row-by-row writer
writes, a sweep hands on its cells job by job in a fixed order whatever the backend, an
interval does not depend on how many resamples are drawn at a time, and every arm of a vector
env of 65 536 arms steps, resets and autoresets as a single env seeded the same way.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import two_link_env  # noqa: F401  (registers the env)
from agents.cli import app as cli
from agents.eval import evaluate, stats
from agents.eval.backends import LocalBackend
from agents.eval.jobs import EvalJob
from agents.eval.sweep import (
    CellMeans,
    grid,
    iter_sweep,
    run_sweep,
    sweep_cells,
    sweep_jobs,
    tidy_header,
    tidy_rows,
)
from agents.io import atomic_write_csv, atomic_write_csv_lines
from two_link_env.scenarios import get_scenario, load_scenario
from two_link_env.vector import TwoLinkArmVectorEnv


def test_streamed_rows_are_the_bytes_of_the_row_writer(tmp_path):
    result = evaluate("pid", get_scenario("thesis-heavy"), episodes=9, trajectories="none")
    assert np.isinf(result.metrics["settling_time_rel"]).any()  # inf cells are in the test
    nan = result.metrics["overshoot"].copy()
    nan[3, 1] = math.nan
    result = dataclasses.replace(result, metrics={**result.metrics, "overshoot": nan})
    prefix = ('ppo:runs/a,b "x"', 2.5, 0.0)  # a name CSV must quote, floats as cells
    header = ["policy", "mass", "amplitude", *result.header()]
    rows = tmp_path / "rows.csv"
    lines = tmp_path / "lines.csv"
    atomic_write_csv(rows, header, [[*prefix, *row] for row in result.rows()])
    atomic_write_csv_lines(lines, header, result.csv_lines(prefix, episodes=4))
    assert lines.read_bytes() == rows.read_bytes()
    assert "nan" in rows.read_text()


@pytest.mark.parametrize("trajectories", ["none", "all"])
def test_evaluate_streamed_in_chunks_writes_the_files_of_the_whole_result(
    tmp_path, monkeypatch, trajectories, tiny
):
    import agents.eval.engine as engine
    from agents.io import atomic_write_json

    scenario = load_scenario(tiny).with_overrides(episodes=23)
    whole = evaluate("smc", scenario, trajectories="none")
    atomic_write_csv(tmp_path / "rows.csv", whole.header(), whole.rows())
    atomic_write_json(tmp_path / "summary.json", whole.summary())
    monkeypatch.setattr(engine, "CHUNK_EPISODES", 5)  # five chunks, the last of three
    argv = ["evaluate", "--policy", "smc", "--scenario", tiny, "--episodes", "23"]
    argv += ["--trajectories", trajectories, "--no-progress", "-q", "--out", str(tmp_path / "e")]
    assert cli.main(argv) == 0
    out = tmp_path / "e"
    assert (out / "metrics.csv").read_bytes() == (tmp_path / "rows.csv").read_bytes()
    assert (out / "summary.json").read_bytes() == (tmp_path / "summary.json").read_bytes()
    if trajectories == "all":
        [written] = (out / "trajectories").iterdir()
        if written.suffix == ".csv":
            episodes = {int(line.split(",")[0]) for line in written.read_text().splitlines()[1:]}
        else:
            import pyarrow.parquet as pq

            episodes = set(pq.read_table(written).column("episode").to_pylist())
        assert episodes == set(range(23))  # numbered in the whole run, every chunk's


def test_an_interval_does_not_depend_on_the_resamples_per_batch(monkeypatch):
    x = np.random.default_rng(3).lognormal(size=400)
    x[::97] = math.inf  # the median's inf handling too
    wide = [stats.bootstrap(x, s) for s in ("mean", "median")]
    monkeypatch.setattr(stats, "BOOTSTRAP_VALUES", 50 * x.size)  # 50 resamples at a time
    assert stats.bootstrap_batch(x.size) == 50
    assert [stats.bootstrap(x, s) for s in ("mean", "median")] == wide
    assert stats.bootstrap_batch(10**6) * 10**6 <= 2**21 * 2  # bounded for a million episodes


@pytest.fixture
def base_file(tmp_path, scenario_file):
    """A sweep base without randomization (its cells batch by amplitude), 3 short episodes."""
    return scenario_file(
        tmp_path / "base.yaml", episodes=3, duration=0.2, env={"randomization": None}
    )


@pytest.fixture
def cells_base(base_file):
    return load_scenario(base_file)


def test_a_sweep_is_one_job_per_policy_and_amplitude_in_a_fixed_order(cells_base):
    cells = sweep_cells(cells_base, [1.0, 2.0, 3.0], [0.0, 1.0])
    planned = sweep_jobs(["pid", "smc"], cells)
    assert [(job.policy, keys) for job, keys in planned] == [
        (p, [(m, a) for m in (1.0, 2.0, 3.0)]) for p in ("pid", "smc") for a in (0.0, 1.0)
    ]
    done: list[int] = []
    first_seen = []
    stream = iter_sweep(
        ["pid", "smc"], cells_base, [1.0, 2.0, 3.0], [0.0, 1.0], on_progress=done.append
    )
    for key, _ in stream:
        first_seen.append((key, sum(done)))
    # the first job's cells are handed on before the second job has run: streamed
    assert first_seen[0] == (("pid", 1.0, 0.0), 9)
    assert [k for k, _ in first_seen] == [
        (p, m, a) for p in ("pid", "smc") for a in (0.0, 1.0) for m in (1.0, 2.0, 3.0)
    ]


def test_the_streamed_sweep_file_is_the_one_the_results_give(tmp_path, base_file, cells_base):
    argv = ["sweep", "--policies", "pid", "smc", "--scenario", base_file]
    argv += ["--mass-scales", "1", "2", "--amplitudes", "0", "3", "--no-figures", "-q"]
    assert cli.main([*argv, "--out", str(tmp_path / "one"), "--workers", "1"]) == 0
    streamed = (tmp_path / "one" / "sweep.csv").read_bytes()
    results = run_sweep(["pid", "smc"], cells_base, [1.0, 2.0], [0.0, 3.0])
    atomic_write_csv(tmp_path / "rows.csv", tidy_header(), tidy_rows(results))
    assert (tmp_path / "rows.csv").read_bytes() == streamed
    means = {k: CellMeans.of(r) for k, r in results.items()}
    assert np.array_equal(grid(means, "pid", "iae")[2], grid(results, "pid", "iae")[2])


@pytest.mark.slow  # worker processes: seconds to start
def test_worker_processes_stream_the_same_sweep_in_the_same_order(tmp_path, base_file):
    scenario = get_scenario("thesis-nominal").with_overrides(episodes=2, dt=0.05)
    jobs = [EvalJob(p, (scenario,)) for p in ("smc", "pid", "ctc")]
    stream = LocalBackend(workers=2).iter_run(jobs)
    assert [results[0].policy for results in stream] == ["smc", "pid", "ctc"]
    argv = ["sweep", "--policies", "pid", "smc", "--scenario", base_file]
    argv += ["--mass-scales", "1", "2", "--amplitudes", "0", "3", "--no-figures", "-q"]
    for workers in ("1", "2"):
        assert cli.main([*argv, "--out", str(tmp_path / workers), "--workers", workers]) == 0
    files = [(tmp_path / w / "sweep.csv").read_bytes() for w in ("1", "2")]
    assert files[0] == files[1]


@pytest.mark.slow
def test_every_arm_of_65536_steps_resets_and_autoresets_as_its_single_env():
    """Arms across the SIMD blocks and at the end of the batch, over two autoresets."""
    n, seed, limit = 65_536, 7, 3
    envs = TwoLinkArmVectorEnv(n, task="random", max_episode_steps=limit, max_speed=50.0)
    arms = [0, 1, 127, 128, 129, 4095, 4096, 40_000, n - 129, n - 1]
    singles = {
        i: gym.make("TwoLinkArm-v0", task="random", max_episode_steps=limit, max_speed=50.0)
        for i in arms
    }
    obs, _ = envs.reset(seed=seed)
    for i, env in singles.items():
        np.testing.assert_array_equal(obs[i], env.reset(seed=seed + i)[0])
    rng = np.random.default_rng(1)
    resets = 0
    pending = dict.fromkeys(arms, False)
    for _ in range(2 * limit + 2):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, reward, terminated, truncated, _ = envs.step(actions)
        for i, env in singles.items():
            if pending[i]:  # the next step after an episode's end resets the arm
                o, r, te, tr = env.reset()[0], 0.0, False, False
                resets += 1
            else:
                o, r, te, tr, _ = env.step(actions[i])
            assert (terminated[i], truncated[i]) == (te, tr)
            done = te or tr
            np.testing.assert_array_equal(obs[i], o)
            assert reward[i] == r
            pending[i] = done
    assert resets == 2 * len(arms)
    assert envs.np_random_seed[n - 1] == seed + n - 1
