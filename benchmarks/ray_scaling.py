"""Ray backend scaling: one sweep run locally and on Ray in the same process, plus the overhead.

    python -m benchmarks.ray_scaling                  # ~1 minute sweep, 2 Ray workers
    python -m benchmarks.ray_scaling --episodes 100 --workers 4 --json out.json

Measures, in one run:

* ``local_s``: the sweep with the local backend (the engine's own batching, one process);
* ``ray_cold_s``: the same sweep on a new local Ray instance with ``--workers`` CPUs, counting
  ``ray.init`` and the workers' start and imports (what one ``--backend ray`` command pays);
* ``ray_warm_s``: the same sweep again on the now running instance (what each further job of a
  long-lived cluster pays), alternated with further local runs (``--repeats``; medians);
* the one-shard overhead: one episode of ``thesis-nominal`` (a one-shard job) on the warm
  instance minus the same locally, and the cold start (``ray.init`` plus a first task).

The Ray results are checked equal to the local ones. Numbers depend on the machine and on what
else it runs: the script reports ``os.getloadavg()`` before and after, the local run's CPU time
and the CPU time the Ray workers got during the warm run (``ray_warm_cores_used`` below the
worker count means other processes held the cores).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("TWO_LINK_ARM_TORCH_THREADS", "1")

from agents.eval.sweep import run_sweep, tidy_rows
from two_link_env.scenarios import get_scenario

POLICIES = ("pid", "smc", "smc-bl", "ctc")


def _sweep(episodes: int, backend=None):
    return run_sweep(
        list(POLICIES), get_scenario("random-targets"), episodes=episodes, backend=backend
    )


def _worker_cpu() -> dict[int, float]:
    """CPU seconds so far of every Ray worker process (``ray::...``) of this machine."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                if not fh.read().startswith(b"ray::"):
                    continue
            with open(f"/proc/{entry}/stat", encoding="ascii") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(entry)] = (int(fields[11]) + int(fields[12])) / tick
    return out


def _cpu_delta(before: dict[int, float], after: dict[int, float]) -> float:
    return sum(v - before.get(pid, 0.0) for pid, v in after.items())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=600, help="episodes per sweep cell")
    parser.add_argument("--workers", type=int, default=2, help="CPUs of the local Ray instance")
    parser.add_argument("--shard-episodes", type=int, default=None, help="default: automatic")
    parser.add_argument("--repeats", type=int, default=2, help="warm Ray runs (alternated)")
    parser.add_argument("--json", default=None, help="also write the numbers here")
    args = parser.parse_args()

    load_before = os.getloadavg()
    _sweep(1)  # compile the kernel (cached) and import everything once
    t, c = time.perf_counter(), time.process_time()
    local = _sweep(args.episodes)
    local_s, local_cpu_s = time.perf_counter() - t, time.process_time() - c

    import ray

    from agents.eval.backends import LocalBackend
    from agents.eval.distributed import WORKER_NICENESS, RayBackend
    from agents.eval.jobs import EvalJob

    os.environ.setdefault(WORKER_NICENESS, "0")  # as --backend ray does for its own instance
    backend = RayBackend(shard_episodes=args.shard_episodes)
    t = time.perf_counter()
    ray.init(num_cpus=args.workers, logging_level="WARNING")
    init_s = time.perf_counter() - t
    one = [EvalJob("pid", (get_scenario("thesis-nominal"),))]
    backend.run(one)
    cold_start_s = time.perf_counter() - t
    remote = _sweep(args.episodes, backend)
    ray_cold_s = time.perf_counter() - t
    # The machine's load changes over minutes: alternate local and warm Ray runs.
    local_runs, warm_runs, worker_cpu = [local_s], [], []
    for k in range(args.repeats):
        t, cpu = time.perf_counter(), _worker_cpu()
        remote_warm = _sweep(args.episodes, backend)
        warm_runs.append(time.perf_counter() - t)
        worker_cpu.append(_cpu_delta(cpu, _worker_cpu()))
        if k < args.repeats - 1:
            t = time.perf_counter()
            _sweep(args.episodes)
            local_runs.append(time.perf_counter() - t)
    ray_warm_s = statistics.median(warm_runs)
    local_s = statistics.median(local_runs)
    ray_worker_cpu_s = statistics.median(worker_cpu)

    def timed(run, repeats=5):
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - t0)
        return best

    one_local_s = timed(lambda: LocalBackend().run(one))
    one_ray_s = timed(lambda: backend.run(one))
    ray.shutdown()

    same = tidy_rows(local) == tidy_rows(remote) == tidy_rows(remote_warm)
    cells = len(local) // len(POLICIES)
    out = {
        "sweep": f"{len(POLICIES)} policies x {cells} cells x {args.episodes} episodes "
        "(random-targets, 10 s episodes)",
        "episodes_total": len(POLICIES) * cells * args.episodes,
        "workers": args.workers,
        "cpu_count": os.cpu_count(),
        "local_runs_s": [round(x, 2) for x in local_runs],
        "ray_warm_runs_s": [round(x, 2) for x in warm_runs],
        "local_s": round(local_s, 2),
        "ray_cold_s": round(ray_cold_s, 2),
        "ray_warm_s": round(ray_warm_s, 2),
        "speedup_cold": round(local_s / ray_cold_s, 2),
        "speedup_warm": round(local_s / ray_warm_s, 2),
        "local_cpu_s": round(local_cpu_s, 2),
        "ray_warm_worker_cpu_s": round(ray_worker_cpu_s, 2),
        "ray_warm_cores_used": round(ray_worker_cpu_s / ray_warm_s, 2),
        "local_cores_used": round(local_cpu_s / local_runs[0], 2),
        "ray_init_s": round(init_s, 2),
        "cold_start_s": round(cold_start_s, 2),
        "one_shard_local_s": round(one_local_s, 4),
        "one_shard_ray_s": round(one_ray_s, 4),
        "one_shard_overhead_s": round(one_ray_s - one_local_s, 4),
        "results_identical": same,
        "loadavg_before": [round(x, 2) for x in load_before],
        "loadavg_after": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)
    if not same:
        raise SystemExit("Ray results differ from the local ones")


if __name__ == "__main__":
    main()
