"""The free-CPU measurement that sizes the compiled step's threads, and the threads themselves."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator

import numpy as np
import pytest

from two_link_env.cpu_load import FreeCpus, cpu_jiffies, idle_cpus, usable_cpus
from two_link_env.simulation import PARALLEL_MIN_ARMS, ArmBatch, EnvConfig, sample_episode

LINUX = sys.platform.startswith("linux")


@pytest.fixture
def busy_cpu() -> Iterator[None]:
    """Another process holding one CPU (a Python loop) for the test's duration."""
    cpu = max(usable_cpus() or {0})
    code = f"import os; os.sched_setaffinity(0, {{{cpu}}})\nwhile True: pass"
    proc = subprocess.Popen([sys.executable, "-c", code])
    try:
        time.sleep(0.1)  # started and spinning
        yield
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.skipif(not LINUX, reason="/proc/stat and CPU affinity are Linux's")
def test_cpu_jiffies_count_the_usable_cpus_only() -> None:
    cpus = usable_cpus()
    assert cpus
    busy, total = cpu_jiffies(cpus)
    all_busy, all_total = cpu_jiffies()
    assert 0 <= busy <= total <= all_total
    assert busy <= all_busy
    assert cpu_jiffies(frozenset({max(cpus)}))[1] < all_total or len(cpus) == 1


@pytest.mark.skipif(not LINUX, reason="/proc/stat and CPU affinity are Linux's")
def test_a_core_held_by_another_process_is_not_free(busy_cpu: None) -> None:
    meter = FreeCpus(window=0.3)
    assert meter.threads(8) == 1  # one thread until a window is measured
    end = time.perf_counter() + 0.35
    while time.perf_counter() < end:  # this process's own work does not count against it
        pass
    free = meter.poll()
    assert free is not None
    assert free <= meter.count - 0.75  # the busy loop holds (nearly) all of its CPU
    assert meter.threads(meter.count) <= meter.count - 1
    assert 1 <= idle_cpus(0.2) <= meter.count - 1


class ScriptedCpus(FreeCpus):
    """Thread counts from a fixed script, so that a test can switch them between steps."""

    def __init__(self, script: list[int]) -> None:
        super().__init__()
        self.script = script
        self.calls = 0

    def threads(self, most: int) -> int:
        count = self.script[self.calls % len(self.script)]
        self.calls += 1
        return min(count, most)


def test_thread_counts_switched_between_steps_give_bit_identical_results() -> None:
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2 or numba.config.DISABLE_JIT:
        pytest.skip("Numba has one thread here: no threaded kernel to compare")
    config = EnvConfig(task="random", max_speed=8.0, disturbances=({"kind": "noise"},))
    n = PARALLEL_MIN_ARMS + 7
    script = [2, 1, 2, 2, 1]
    batches = [
        ArmBatch(config, n, num_threads=1),
        ArmBatch(config, n, num_threads=2, free_cpus=ScriptedCpus(script)),
    ]
    rng = np.random.default_rng(0)
    episodes = [sample_episode(config, np.random.default_rng(i)) for i in range(n)]
    used = []
    for b in batches:
        b.load_rows(np.arange(n), episodes)
    for _ in range(10):
        actions = rng.uniform(-1, 1, (n, 2))
        for b in batches:
            b.action[:] = actions
            b.step()
        used.append(batches[1].threads_in_use)
        np.testing.assert_array_equal(batches[0].x, batches[1].x)
        np.testing.assert_array_equal(batches[0].obs, batches[1].obs)
        np.testing.assert_array_equal(batches[0].out, batches[1].out)
        np.testing.assert_array_equal(batches[0].diverged, batches[1].diverged)
    assert used == (script * 2)[:10]  # the threaded kernel ran where the script said
    assert batches[0].diverged.any()  # divergent arms were in the comparison too


@pytest.mark.parametrize(
    ("n", "threads"), [(PARALLEL_MIN_ARMS - 1, "auto"), (PARALLEL_MIN_ARMS, 1)]
)
def test_small_batches_and_one_thread_run_the_serial_kernel(n: int, threads: int | str) -> None:
    meter = ScriptedCpus([2])
    batch = ArmBatch(EnvConfig(), n, num_threads=threads, free_cpus=meter)
    batch.load_rows(np.arange(n), None)
    batch.step()
    assert batch.threads_in_use == 1
    assert meter.calls == 0  # not even asked


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="CPU affinity is Linux's")
def test_usable_cpus_follow_the_affinity() -> None:
    assert usable_cpus() == frozenset(os.sched_getaffinity(0))
