"""Speed and memory of TwoLinkArm-v0 next to Gymnasium's own envs, measured in one run.

Usage (from the repository root)::

    python -m benchmarks.run --out benchmarks/results           # full run (several minutes)
    python -m benchmarks.run --out benchmarks/results --quick   # smoke run (seconds)

Writes ``benchmarks.json`` (every repeat, the machine, the settings) and ``benchmarks.md`` (the
table) to ``--out``. What is measured, with random actions drawn before the clock starts:

* single env steps/s through ``gym.make`` (wrappers included, reset on episode end) for
  ``TwoLinkArm-v0``, ``Acrobot-v1`` and ``Pendulum-v1``;
* env-steps/s of the native vector env at each N, next to Gymnasium's native ``CartPole-v1``
  vector env and a ``SyncVectorEnv`` of our single env, every step with observation, reward,
  info and autoreset: each window is ``max_episode_steps + 1`` steps from a reset, so it holds
  exactly one episode end and one autoreset of every arm (the default episode is 1000 steps);
* one row with randomization, disturbances and observation noise on (per-arm sampling at reset),
  and ones with ``num_threads=2`` and ``"auto"`` (threads on the CPUs other processes leave
  free; ``benchmarks.contention`` measures them against one thread under load);
* peak and retained traced memory (``tracemalloc``) per arm at each N;
* PPO (stable-baselines3, ``torch`` on one thread) training steps/s on the SB3 adapter, on a
  ``DummyVecEnv`` of our single env and on a ``DummyVecEnv`` of ``Pendulum-v1``, with the same
  ``n_envs`` and hyperparameters;
* start-up: a fresh interpreter that imports the package, makes, resets and steps the env.

Every figure is the median over ``--repeats`` (min–max given); configurations are measured
round-robin inside each repeat, so a load change on a shared machine hits all of them alike and
the ratios stay meaningful.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np

import two_link_env  # noqa: F401
from agents.cli.argtypes import positive_int
from agents.cli.parser import Parser
from two_link_env import BandLimitedNoise, ParamRandomization, Sinusoid, UniformScale

ROOT = Path(__file__).resolve().parents[1]

RANDOMIZED_KW: dict[str, Any] = {
    "task": "random",
    "randomization": ParamRandomization(m1=UniformScale(0.8, 1.2), m2=UniformScale(0.5, 2.0)),
    "disturbance": (Sinusoid(amplitude=2.0), BandLimitedNoise(std=1.0)),
    "observation_noise": (0.001, 0.01),
}


@dataclass
class Settings:
    """Sizes of one benchmark run."""

    repeats: int = 3
    single_steps: int = 3000
    single_repeats: int = 15
    vector_sizes: tuple[int, ...] = (1, 64, 1024, 4096, 16384)
    max_episode_steps: int = 1000
    sync_sizes: tuple[int, ...] = (1, 64, 1024)
    sync_steps: int = 100
    randomized_size: int = 4096
    memory_steps: int = 5
    ppo_n_envs: int = 8
    ppo_timesteps: int = 8192
    ppo_kwargs: dict[str, Any] = field(
        default_factory=lambda: {"n_steps": 256, "batch_size": 256, "n_epochs": 4}
    )
    startup_repeats: int = 3
    startup_warmup: bool = True

    @classmethod
    def quick(cls) -> Settings:
        """Tiny sizes for a smoke run (and the test that keeps this command working)."""
        return cls(
            repeats=1,
            single_steps=300,
            single_repeats=1,
            vector_sizes=(1, 16),
            max_episode_steps=50,
            sync_sizes=(1, 4),
            sync_steps=20,
            randomized_size=16,
            memory_steps=2,
            ppo_n_envs=2,
            ppo_timesteps=128,
            ppo_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
            startup_repeats=1,
            startup_warmup=False,
        )


def summary(values: Sequence[float]) -> dict[str, float]:
    """Median, min and max of the repeats."""
    return {
        "median": float(statistics.median(values)),
        "min": float(min(values)),
        "max": float(max(values)),
    }


# -- single envs -------------------------------------------------------------------------------


def single_env_rate(env_id: str, steps: int, seed: int = 0) -> Callable[[], float]:
    """A measurement: steps/s of ``gym.make(env_id)`` with pre-drawn random actions."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)

    def measure() -> float:
        env.reset(seed=seed)
        step = env.step
        t0 = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = step(a)
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - t0)

    measure()  # warm-up (JIT caches, first-call costs)
    return measure


# -- vector envs -------------------------------------------------------------------------------


def vector_rate(make: Callable[[], Any], n: int, steps: int, seed: int = 0) -> Callable[[], float]:
    """A measurement: env-steps/s (arms x steps / s) of a Gymnasium vector env over ``steps``."""
    envs = make()
    rng = np.random.default_rng(seed)
    space = envs.single_action_space
    pool = 64
    if isinstance(space, gym.spaces.Discrete):
        actions = rng.integers(0, space.n, size=(pool, n))
    else:
        actions = rng.uniform(-1.0, 1.0, size=(pool, n, *space.shape)).astype(space.dtype)

    def measure() -> float:
        envs.reset(seed=seed)
        step = envs.step
        t0 = time.perf_counter()
        for s in range(steps):
            step(actions[s % pool])
        return n * steps / (time.perf_counter() - t0)

    envs.reset(seed=seed)
    for s in range(3):
        envs.step(actions[s])
    return measure


def kernel_rate(n: int, steps: int, seed: int = 0) -> Callable[[], float]:
    """A measurement: arm-steps/s of the bare compiled step (``ArmBatch.step``: no info, no
    autoreset, no fresh output arrays), the limit the vector env is measured against."""
    from two_link_env.simulation import ArmBatch, EnvConfig

    batch = ArmBatch(EnvConfig(), n)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(64, n, 2))

    def measure() -> float:
        batch.load_rows(np.arange(n), None)
        t0 = time.perf_counter()
        for s in range(steps):
            batch.action[:] = actions[s % 64]
            batch.step()
        return n * steps / (time.perf_counter() - t0)

    measure()
    return measure


def make_native(n: int, max_episode_steps: int, **kw: Any) -> Callable[[], Any]:
    return lambda: gym.make_vec(
        "TwoLinkArm-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        max_episode_steps=max_episode_steps,
        **kw,
    )


def make_cartpole(n: int) -> Callable[[], Any]:
    return lambda: gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")


def make_sync(n: int, max_episode_steps: int) -> Callable[[], Any]:
    return lambda: gym.make_vec(
        "TwoLinkArm-v0",
        num_envs=n,
        vectorization_mode="sync",
        max_episode_steps=max_episode_steps,
    )


def memory_per_arm(n: int, steps: int, max_episode_steps: int, **kw: Any) -> dict[str, float]:
    """Traced bytes per arm: retained after build+reset+steps, and peak while doing it."""
    make = make_native(n, max_episode_steps, **kw)
    make().reset(seed=0)  # imports and JIT out of the traced region
    actions = np.zeros((n, 2), dtype=np.float32)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    envs = make()
    envs.reset(seed=0)
    for _ in range(steps):
        result = envs.step(actions)
    del result
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del envs
    return {"retained_bytes_per_arm": (current - base) / n, "peak_bytes_per_arm": (peak - base) / n}


# -- PPO ---------------------------------------------------------------------------------------


def ppo_rates(settings: Settings) -> dict[str, list[float]]:
    """PPO ``learn`` steps/s on the adapter, on DummyVecEnv(ours) and on DummyVecEnv(Pendulum)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from agents.rl.sb3_vec import TwoLinkArmVecEnv

    torch.set_num_threads(1)
    n = settings.ppo_n_envs
    makers: dict[str, Callable[[], Any]] = {
        "ppo_adapter": lambda: TwoLinkArmVecEnv(n, seed=0),
        "ppo_dummy_ours": lambda: make_vec_env("TwoLinkArm-v0", n_envs=n, seed=0),
        "ppo_dummy_pendulum": lambda: make_vec_env("Pendulum-v1", n_envs=n, seed=0),
    }
    out: dict[str, list[float]] = {k: [] for k in makers}
    for _ in range(settings.repeats):
        for name, make in makers.items():
            venv = make()
            model = PPO("MlpPolicy", venv, seed=0, device="cpu", **settings.ppo_kwargs)
            t0 = time.perf_counter()
            model.learn(settings.ppo_timesteps)
            out[name].append(model.num_timesteps / (time.perf_counter() - t0))
            venv.close()
    return out


# -- start-up ----------------------------------------------------------------------------------

STARTUP_SINGLE = (
    "import gymnasium as gym, two_link_env; e = gym.make('TwoLinkArm-v0'); e.reset(seed=0); "
    "e.step(e.action_space.sample())"
)
STARTUP_VECTOR = (
    "import gymnasium as gym, two_link_env; "
    "e = gym.make_vec('TwoLinkArm-v0', num_envs=64, vectorization_mode='vector_entry_point'); "
    "e.reset(seed=0); e.step(e.action_space.sample())"
)
STARTUP_GYMNASIUM = "import gymnasium as gym; e = gym.make('Acrobot-v1'); e.reset(seed=0)"


def startup_seconds(code: str) -> float:
    """Wall time of a fresh interpreter running ``code`` (JIT caches already on disk)."""
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True)
    return time.perf_counter() - t0


# -- the run -----------------------------------------------------------------------------------


def run(settings: Settings, progress: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Measure everything; return the raw repeats and their summaries."""
    raw: dict[str, list[float]] = {}
    meta: dict[str, dict[str, Any]] = {}

    def add(name: str, measure: Callable[[], float], **info: Any) -> tuple[str, Callable]:
        raw[name] = []
        meta[name] = info
        return name, measure

    progress("single envs")
    singles = [
        add(f"single_{env_id}", single_env_rate(env_id, settings.single_steps), env=env_id)
        for env_id in ("TwoLinkArm-v0", "Acrobot-v1", "Pendulum-v1")
    ]
    for _ in range(max(settings.repeats, settings.single_repeats)):
        for name, measure in singles:
            raw[name].append(measure())
    ours = raw["single_TwoLinkArm-v0"]
    paired = {
        env_id: [a / b for a, b in zip(ours, raw[f"single_{env_id}"], strict=True)]
        for env_id in ("Acrobot-v1", "Pendulum-v1")
    }

    steps = settings.max_episode_steps + 1
    memory: dict[str, dict[str, float]] = {}
    for n in settings.vector_sizes:
        progress(f"vector envs, N={n}")
        group = [
            add(
                f"native_{n}",
                vector_rate(make_native(n, settings.max_episode_steps), n, steps),
                n=n,
                steps=steps,
            ),
            add(f"cartpole_{n}", vector_rate(make_cartpole(n), n, steps), n=n, steps=steps),
        ]
        if n in settings.sync_sizes:
            sync_steps = min(steps, settings.sync_steps)
            group.append(
                add(
                    f"sync_{n}",
                    vector_rate(make_sync(n, settings.max_episode_steps), n, sync_steps),
                    n=n,
                    steps=sync_steps,
                )
            )
        if n == settings.randomized_size:
            make = make_native(n, settings.max_episode_steps, **RANDOMIZED_KW)
            group.append(
                add(f"native_randomized_{n}", vector_rate(make, n, steps), n=n, steps=steps)
            )
            group.append(add(f"kernel_{n}", kernel_rate(n, steps), n=n, steps=steps))
            for threads in (2, "auto"):
                make = make_native(n, settings.max_episode_steps, num_threads=threads)
                name = f"native_{threads}threads_{n}"
                group.append(add(name, vector_rate(make, n, steps), n=n, steps=steps))
        for _ in range(settings.repeats):
            for name, measure in group:
                raw[name].append(measure())
        memory[str(n)] = memory_per_arm(n, settings.memory_steps, settings.max_episode_steps)
        if n == settings.randomized_size:
            memory[f"{n}_randomized"] = memory_per_arm(
                n, settings.memory_steps, settings.max_episode_steps, **RANDOMIZED_KW
            )

    progress("PPO")
    raw.update(ppo_rates(settings))
    for name in ("ppo_adapter", "ppo_dummy_ours", "ppo_dummy_pendulum"):
        meta[name] = {"n_envs": settings.ppo_n_envs, "timesteps": settings.ppo_timesteps}

    progress("start-up")
    for name, code in (
        ("startup_single", STARTUP_SINGLE),
        ("startup_vector", STARTUP_VECTOR),
        ("startup_gymnasium_acrobot", STARTUP_GYMNASIUM),
    ):
        if settings.startup_warmup:
            startup_seconds(code)  # makes sure the JIT cache exists ("after the first run")
        raw[name] = [startup_seconds(code) for _ in range(settings.startup_repeats)]
        meta[name] = {"code": code}

    return {
        "settings": settings.__dict__,
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpu_count": os.cpu_count(),
            "loadavg_at_end": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "numpy": np.__version__,
            "gymnasium": gym.__version__,
            "numba_disabled": os.environ.get("NUMBA_DISABLE_JIT", "0") == "1",
        },
        "raw": raw,
        "meta": meta,
        "summary": {k: summary(v) for k, v in raw.items()},
        "memory": memory,
        "single_paired_ratios": {k: summary(v) for k, v in paired.items()},
    }


def _fmt_rate(s: dict[str, float]) -> str:
    def f(x: float) -> str:
        if x >= 1e6:
            return f"{x / 1e6:.2f} M"
        if x >= 1e3:
            return f"{x / 1e3:.1f} k"
        return f"{x:.0f}"

    return f"{f(s['median'])} ({f(s['min'])}–{f(s['max'])})"


def markdown(result: dict[str, Any]) -> str:
    """The Markdown table of a :func:`run` result."""
    s = result["summary"]
    med = {k: v["median"] for k, v in s.items()}
    lines = [
        "# TwoLinkArm-v0 benchmarks",
        "",
        f"Machine: {result['machine']['platform']}, {result['machine']['cpu_count']} CPUs, "
        f"load average at end {result['machine']['loadavg_at_end']}. Medians over "
        f"{result['settings']['repeats']} repeats (min–max).",
        "",
        "## Single env (`gym.make`, random actions drawn beforehand)",
        "",
        f"{len(result['raw']['single_TwoLinkArm-v0'])} short windows of "
        f"{result['settings']['single_steps']} steps, the envs alternating.",
        "",
        "| env | steps/s | TwoLinkArm / env (ratio of medians) | paired ratios, median (min–max) |",
        "|---|---|---|---|",
    ]
    ours = med["single_TwoLinkArm-v0"]
    for env_id in ("TwoLinkArm-v0", "Acrobot-v1", "Pendulum-v1"):
        key = f"single_{env_id}"
        pr = result["single_paired_ratios"].get(env_id)
        cell = f"{pr['median']:.2f} ({pr['min']:.2f}–{pr['max']:.2f})" if pr else "–"
        lines.append(f"| {env_id} | {_fmt_rate(s[key])} | {ours / med[key]:.2f} | {cell} |")
    lines += [
        "",
        "## Vector envs: env-steps/s (arms × steps / s), obs + reward + info + autoreset",
        "",
        f"Each window is {result['settings']['max_episode_steps'] + 1} steps from a reset "
        "(one episode end and autoreset of every arm); SyncVectorEnv windows are shorter "
        f"({result['settings']['sync_steps']} steps).",
        "",
        "| N | native TwoLinkArm | CartPole-v1 native | SyncVectorEnv(TwoLinkArm) | "
        "native / CartPole | native / Sync | bytes/arm retained | bytes/arm peak |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n in result["settings"]["vector_sizes"]:
        nat, cp, sy = f"native_{n}", f"cartpole_{n}", f"sync_{n}"
        mem = result["memory"][str(n)]
        sync_cell = _fmt_rate(s[sy]) if sy in s else "–"
        sync_ratio = f"{med[nat] / med[sy]:.0f}×" if sy in s else "–"
        lines.append(
            f"| {n} | {_fmt_rate(s[nat])} | {_fmt_rate(s[cp])} | {sync_cell} | "
            f"{med[nat] / med[cp]:.2f} | {sync_ratio} | {mem['retained_bytes_per_arm']:.0f} | "
            f"{mem['peak_bytes_per_arm']:.0f} |"
        )
    rn = result["settings"]["randomized_size"]
    key = f"native_randomized_{rn}"
    if key in s:
        mem = result["memory"][f"{rn}_randomized"]
        lines.append(
            f"| {rn}, randomized + disturbances + noise | {_fmt_rate(s[key])} | – | – | "
            f"{med[key] / med[f'cartpole_{rn}']:.2f} | – | {mem['retained_bytes_per_arm']:.0f} | "
            f"{mem['peak_bytes_per_arm']:.0f} |"
        )
    key = f"kernel_{rn}"
    if key in s:
        lines.append(
            f"| {rn}, bare compiled step (no info/autoreset) | {_fmt_rate(s[key])} | – | – | "
            f"{med[key] / med[f'cartpole_{rn}']:.2f} | – | – | – |"
        )
    for threads in (2, "auto"):
        key = f"native_{threads}threads_{rn}"
        if key in s:
            lines.append(
                f"| {rn}, num_threads={threads} | {_fmt_rate(s[key])} | – | – | "
                f"{med[key] / med[f'cartpole_{rn}']:.2f} | – | – | – |"
            )
    ppo = result["meta"]["ppo_adapter"]
    lines += [
        "",
        f"## PPO training (SB3, {ppo['n_envs']} envs, {ppo['timesteps']} timesteps, "
        f"{result['settings']['ppo_kwargs']}, torch 1 thread)",
        "",
        "| env | steps/s | ratio to Pendulum-v1 DummyVecEnv |",
        "|---|---|---|",
    ]
    for key, label in (
        ("ppo_adapter", "TwoLinkArm, native adapter (agents.rl.sb3_vec)"),
        ("ppo_dummy_ours", "TwoLinkArm, DummyVecEnv(gym.make)"),
        ("ppo_dummy_pendulum", "Pendulum-v1, DummyVecEnv"),
    ):
        ratio = med[key] / med["ppo_dummy_pendulum"]
        lines.append(f"| {label} | {_fmt_rate(s[key])} | {ratio:.2f} |")
    lines += [
        "",
        "## Start-up (fresh interpreter, JIT cache on disk)",
        "",
        "| what | seconds |",
        "|---|---|",
    ]
    for key, label in (
        ("startup_single", "import two_link_env; gym.make; reset; step"),
        ("startup_vector", "import two_link_env; make_vec(64); reset; step"),
        ("startup_gymnasium_acrobot", "import gymnasium; gym.make('Acrobot-v1'); reset"),
    ):
        v = s[key]
        lines.append(f"| {label} | {v['median']:.2f} ({v['min']:.2f}–{v['max']:.2f}) |")
    return "\n".join(lines) + "\n"


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit status."""
    parser = Parser(prog="python -m benchmarks.run", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "benchmarks" / "results",
        help="output folder (default: benchmarks/results)",
    )
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run")
    parser.add_argument(
        "--repeats",
        type=positive_int,
        default=None,
        help="repeats per measurement (default 3; 1 with --quick)",
    )
    args = parser.parse_args(argv)
    settings = Settings.quick() if args.quick else Settings()
    if args.repeats is not None:
        settings.repeats = args.repeats
    result = run(settings, progress=lambda s: print(f"[benchmarks] {s}", file=sys.stderr))
    table = markdown(result)
    _atomic_write(args.out / "benchmarks.json", json.dumps(result, indent=2, default=str) + "\n")
    _atomic_write(args.out / "benchmarks.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
