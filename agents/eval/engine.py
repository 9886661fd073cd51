"""The batched evaluation engine: every rollout of a policy on a scenario goes through here.

Library first: the CLI's ``evaluate``, ``compare``, ``sweep`` and ``reproduce``, training's
periodic evaluation and the notebooks all call :func:`evaluate` (or :func:`evaluate_many`)::

    from agents.eval import evaluate
    from two_link_env.scenarios import get_scenario

    result = evaluate("smc-bl", get_scenario("random-masses"), episodes=1000)
    result.success_rate()                  # both joints, per episode
    result.metric("iae", joint=1).mean()

**How.** The episodes of a scenario run as the arms of one native vector env
(:class:`~two_link_env.vector.TwoLinkArmVectorEnv`), in blocks of at most a few thousand arms;
the policy is called once per control step on the whole block (the baselines keep one memory row
per arm; a trained agent is a feed-forward network). Arm ``i`` of a block is reset with the seed
``seed + i`` of its episode, exactly as ``gym.make("TwoLinkArm-v0", ...).reset(seed=seed + i)``,
so every episode's plant, start, target and disturbance is the one a sequential loop would meet,
and every policy evaluated on the same scenario and seeds meets the same episodes (common random
numbers). An episode that diverges is masked from the step it ends on (its arm gets zero torque
and nothing more is recorded).

**Memory.** Only the errors and torques of the running block are kept; the metrics of a block
are computed on it at once (:func:`two_link_env.metrics.batch_joint_metrics`) and the block is
dropped. Full trajectories are kept only for the episodes asked for (``trajectories=``), or
handed to a ``sink`` block by block, so an evaluation of any size runs in bounded memory.

What it returns (:class:`~agents.eval.results.EvalResult`, :class:`~agents.eval.results.Trajectory`)
and how block results merge are in :mod:`agents.eval.results`.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import NDArray

from agents.eval.policies import NamedPolicy, adapt_to_env, make_policy, policy_max_torque
from agents.eval.policy_errors import PolicyError
from agents.eval.results import BOOLEAN_METRICS, EvalResult, Trajectory
from two_link_env.constraints import CONSTRAINT_METRIC_NAMES, ConstraintTally
from two_link_env.metrics import METRIC_NAMES, SIGNAL_METRIC_NAMES, batch_joint_metrics
from two_link_env.params import ArmParams
from two_link_env.scenarios import Scenario
from two_link_env.simulation import WARN_ANGLE_ERROR, IntegrationWarning
from two_link_env.vector import TwoLinkArmVectorEnv

TRAJECTORY_CHOICES: Final = ("none", "first", "all")
"""What :func:`evaluate` keeps of the trajectories (``--trajectories``)."""

FIRST_EPISODES: Final = 10
"""How many episodes ``trajectories="first"`` keeps per policy and scenario."""

BLOCK_BYTES: Final = 64 * 2**20
"""Memory budget of one recorded signal of a block (errors and torques: two of them)."""

MAX_BLOCK: Final = 4096
"""Largest number of arms stepped together."""

METRIC_ROWS: Final = 256
"""Episodes whose metrics are computed together (the result does not depend on it)."""

RECORD_CHUNK: Final = 64
"""Steps buffered time-major before they are transposed into the per-arm rows."""

PolicySpec = str | NamedPolicy | Any | Callable[[Any, Any], Any]
"""A policy name, a :class:`~agents.eval.policies.NamedPolicy`, a policy object
(``predict``/``reset``, taking a batch of observations), or ``factory(env, nominal)``."""

TrajectoryMode = Literal["none", "first", "all"]


# --------------------------------------------------------------------------- policies


def _build_policy(policy: PolicySpec, env: Any, scenario: Scenario) -> tuple[Any, str]:
    if isinstance(policy, str):
        return make_policy(policy, env, scenario.nominal), policy
    if isinstance(policy, NamedPolicy):
        return adapt_to_env(policy.factory(env, scenario.nominal), env), policy.name
    if hasattr(policy, "predict"):
        return adapt_to_env(policy, env), type(policy).__name__
    if callable(policy):
        built = policy(env, scenario.nominal)
        return adapt_to_env(built, env), type(built).__name__
    raise TypeError(
        "policy must be a name, an object with predict()/reset(), or a factory(env, nominal); "
        f"got {type(policy).__name__}"
    )


def policy_fallbacks(policy: Any, state: Any, n_arms: int) -> NDArray[np.int64]:
    """Fallbacks so far of each arm, from a policy's ``solver_counts(state)["fallbacks"]``.

    A policy (or the policy a :class:`~agents.eval.policies.TorqueRescaled` wraps) that has no
    ``solver_counts`` never falls back: zeros.
    """
    inner = getattr(policy, "policy", policy)
    counts = getattr(inner, "solver_counts", None)
    if counts is None or state is None:
        return np.zeros(n_arms, dtype=np.int64)
    values = np.asarray(counts(state).get("fallbacks", np.zeros(n_arms)))
    return values.reshape(n_arms).astype(np.int64)


def check_actions(name: str, action: Any, n_arms: int) -> None:
    """Refuse actions that are not a numeric ``(n_arms, 2)`` array, naming the policy.

    Raises:
        PolicyError: For another shape, or a dtype that is neither float nor integer.
    """
    if isinstance(action, np.ndarray) and action.shape == (n_arms, 2):
        if action.dtype.kind in "fiu":
            return
        raise PolicyError(
            f"policy {name!r} returned actions of dtype {action.dtype}; expected floats in "
            "[-1, 1] (the torque over the torque limit)"
        )
    shape = np.shape(action) if isinstance(action, (np.ndarray, list, tuple)) else None
    what = f"shape {shape}" if shape is not None else f"a {type(action).__name__}"
    raise PolicyError(
        f"policy {name!r} returned actions of {what} for {n_arms} observations; expected an "
        f"array of shape ({n_arms}, 2): predict() gets a batch of observations (N, 16) and "
        "returns (actions (N, 2), state)"
    )


def _check_mode(trajectories: str) -> None:
    if trajectories not in TRAJECTORY_CHOICES:
        raise ValueError(
            f"trajectories must be one of {list(TRAJECTORY_CHOICES)}, got {trajectories!r}"
        )


def _kept(mode: str, episodes: int) -> range:
    if mode == "all":
        return range(episodes)
    if mode == "first":
        return range(min(FIRST_EPISODES, episodes))
    return range(0)


def block_size(steps: int, episodes: int, max_block: int | None = None) -> int:
    """Arms stepped together for ``episodes`` episodes of ``steps`` steps (memory-bounded)."""
    by_memory = max(1, BLOCK_BYTES // (16 * max(steps, 1)))
    return max(1, min(episodes, by_memory, MAX_BLOCK if max_block is None else max_block))


# --------------------------------------------------------------------------- one block


@dataclass
class _Block:
    """What one block of arms recorded (errors and torques as ``(2, B, n)`` for the metrics)."""

    e: NDArray[np.float64]
    tau: NDArray[np.float64]
    steps: NDArray[np.int64]
    returns: NDArray[np.float64]
    diverged: NDArray[np.bool_]
    fallbacks: NDArray[np.int64]
    constraints: dict[str, NDArray[np.float64]]
    trajectories: dict[int, Trajectory]


def _run_block(
    name: str,
    policy: Any,
    venv: TwoLinkArmVectorEnv,
    seeds: Sequence[int],
    steps: int,
    keep: Sequence[int],
    params: Sequence[ArmParams] | None = None,
    record_state: bool = False,
) -> _Block:
    """Roll out one episode per arm of ``venv`` (seeds ``seeds``), ``keep``: local arm indices.

    ``name`` is the policy's name in the errors about its actions.
    """
    n_arms = venv.num_envs
    options = None if params is None else {"params": [p.to_dict() for p in params]}
    obs, info = venv.reset(seed=[int(s) for s in seeds], options=options)
    plants = venv.plant_params
    if hasattr(policy, "reset"):
        policy.reset()
    # Errors and torques go to (joint, arm, time) rows for the metrics, through a short
    # time-major buffer (a cache-friendly transpose every RECORD_CHUNK steps).
    e_rows = np.empty((2, n_arms, steps))
    tau_rows = np.empty((2, n_arms, steps))
    chunk = min(RECORD_CHUNK, steps)
    e_buf = np.empty((chunk, n_arms, 2))
    tau_buf = np.empty((chunk, n_arms, 2))
    keep = list(keep)
    full = {name: np.empty((steps, len(keep), 2)) for name in ("q", "dq", "qd", "tau", "tau_dist")}
    returns = np.zeros(n_arms)
    alive = np.ones(n_arms, dtype=bool)
    length = np.full(n_arms, steps, dtype=np.int64)
    state = None
    start = np.ones(n_arms, dtype=bool)
    not_start = np.zeros(n_arms, dtype=bool)
    zero = np.zeros((n_arms, 2), dtype=np.float32)
    any_dead = False
    states = None
    fallbacks = np.zeros(n_arms, dtype=np.int64)
    diverged = np.zeros(n_arms, dtype=bool)
    limits = venv.config.joint_limits
    tally = (
        None if limits is None
        else ConstraintTally(n_arms, venv.config.dt, limits.bounds, limits.margin)
    )  # fmt: skip
    for k in range(steps):
        c = k % chunk
        q, qd = info["q"], info["qd"]
        np.subtract(q, qd, out=e_buf[c])
        if keep:
            full["q"][k], full["dq"][k], full["qd"][k] = q[keep], info["dq"][keep], qd[keep]
        out = policy.predict(
            obs, state=state, episode_start=start if k == 0 else not_start, deterministic=True
        )
        if type(out) is not tuple or len(out) != 2:
            raise PolicyError(
                f"policy {name!r}: predict() returned a {type(out).__name__}; it must return "
                "(actions, state), as stable-baselines3's predict does (state may be None)"
            )
        action, state = out
        if (
            type(action) is not np.ndarray
            or action.shape != zero.shape
            or action.dtype.kind not in "fiu"
        ):
            check_actions(name, action, n_arms)
        if record_state and keep and state is not None:
            if states is None:
                states = np.zeros((steps, len(keep), np.shape(state)[-1]))
            states[k] = np.asarray(state)[keep]
        if any_dead:
            action = np.where(alive[:, None], action, zero)
        obs, reward, terminated, _, info = venv.step(action)
        tau_buf[c] = info["tau"]
        if keep:
            full["tau"][k], full["tau_dist"][k] = info["tau"][keep], info["tau_dist"][keep]
        if any_dead:
            returns += np.where(alive, reward, 0.0)
        else:
            returns += reward
        if tally is not None:
            tally.add(info["q"], info["contact"], alive if any_dead else None)
        if terminated.any():
            ended = terminated & alive
            length[ended] = k + 1
            fallbacks[ended] = policy_fallbacks(policy, state, n_arms)[ended]
            diverged |= ended & info["diverged"]  # the other ends: a stop with terminate=True
            alive &= ~terminated
            any_dead = True
        if c == chunk - 1 or k == steps - 1:
            k0 = k - c
            e_rows[:, :, k0 : k + 1] = e_buf[: c + 1].transpose(2, 1, 0)
            tau_rows[:, :, k0 : k + 1] = tau_buf[: c + 1].transpose(2, 1, 0)
    fallbacks[alive] = policy_fallbacks(policy, state, n_arms)[alive]
    constraints = (
        {name: np.zeros((n_arms, 2)) for name in CONSTRAINT_METRIC_NAMES}
        if tally is None else tally.result()
    )  # fmt: skip
    t = np.arange(steps) * venv.config.dt
    kept = {}
    for j, i in enumerate(keep):
        n = int(length[i])
        kept[i] = Trajectory(
            t[:n].copy(),
            full["q"][:n, j].copy(),
            full["dq"][:n, j].copy(),
            full["qd"][:n, j].copy(),
            full["tau"][:n, j].copy(),
            full["tau_dist"][:n, j].copy(),
            int(seeds[i]),
            plants[i],
            float(returns[i]),
            bool(diverged[i]),
            None if states is None else states[:n, j].copy(),
        )  # fmt: skip
    return _Block(e_rows, tau_rows, length, returns, diverged, fallbacks, constraints, kept)


def _block_metrics(
    block: _Block, dt: float, limit: tuple[float, float], options: dict[str, float]
) -> dict[str, NDArray[Any]]:
    """``{name: (B, 2)}``; full-length episodes in one batch, diverged ones each on its prefix."""
    n_arms, steps = block.e.shape[1], block.e.shape[2]
    t = np.arange(steps) * dt
    out = {
        name: np.zeros((n_arms, 2), dtype=bool if name in BOOLEAN_METRICS else np.float64)
        for name in METRIC_NAMES
    }
    full = np.flatnonzero(block.steps == steps)
    short = np.flatnonzero(block.steps < steps)
    for j in range(2):
        # full-length episodes in chunks of rows (temporaries stay small and in cache)
        groups = [(full[lo : lo + METRIC_ROWS], steps) for lo in range(0, full.size, METRIC_ROWS)]
        groups += [(np.array([i]), int(block.steps[i])) for i in short]
        for rows, n in groups:
            if rows.size == 0:
                continue
            m = batch_joint_metrics(
                t[:n], block.e[j, rows, :n], block.tau[j, rows, :n], max_torque=limit[j], **options
            )
            for name in SIGNAL_METRIC_NAMES:
                out[name][rows, j] = m[name]
    for name in CONSTRAINT_METRIC_NAMES:
        out[name] = block.constraints[name]
    out["success"][block.diverged | (block.steps < steps)] = False  # diverged or ended at a stop
    return out


# --------------------------------------------------------------------------- the engine


def evaluate(
    policy: PolicySpec,
    scenario: Scenario,
    episodes: int | None = None,
    seed: int | None = None,
    *,
    dt: float | None = None,
    metric_options: dict[str, float] | None = None,
    trajectories: TrajectoryMode = "first",
    sink: Callable[[int, Trajectory], None] | None = None,
    max_block: int | None = None,
    on_progress: Callable[[int], None] | None = None,
    record_state: bool = False,
) -> EvalResult:
    """Roll out ``policy`` on ``scenario`` in batches and compute every episode's metrics.

    Args:
        policy: A policy name (``pid``, ``smc-bl``, ``ppo``, ``agent:PATH``, ...), a policy object
            whose ``predict`` takes a batch of observations, or a factory
            ``f(env, nominal) -> policy``. A name is built for the scenario's env with the
            scenario's nominal model (:func:`agents.eval.policies.make_policy`). Actions are
            read in units of the policy's own ``max_torque`` if it has one (else the env's).
        scenario: What to run.
        episodes: Override the scenario's episode count.
        seed: Override the scenario's base seed (episode ``i`` uses ``seed + i``).
        dt: Override the control period (the episode keeps its duration in seconds).
        metric_options: Keywords for :func:`two_link_env.metrics.batch_joint_metrics`
            (``rel_band``, ``abs_band``, ``tail``, ``success_tol``, ``cutoff``).
        trajectories: Which full trajectories to keep in the result: ``"none"``, ``"first"``
            (the first :data:`FIRST_EPISODES` episodes) or ``"all"``.
        sink: If given, every kept trajectory is handed to ``sink(episode, trajectory)`` as its
            block finishes (in episode order) instead of being kept in the result; a writer can
            then stream any number of episodes to disk.
        max_block: Largest number of arms stepped together (default: memory-bounded, at most
            :data:`MAX_BLOCK`); results do not depend on it.
        on_progress: Called with the number of episodes each finished block held.
        record_state: Keep the policy's memory at every step in the kept trajectories
            (:attr:`Trajectory.policy_state`).

    Returns:
        The per-episode metrics (and the kept trajectories), in seed order.

    Raises:
        ValueError: For an unknown ``trajectories`` value or bad metric options.
    """
    return evaluate_many(
        policy,
        [scenario.with_overrides(episodes=episodes, seed=seed, dt=dt)],
        metric_options=metric_options,
        trajectories=trajectories,
        sink=sink,
        max_block=max_block,
        on_progress=on_progress,
        record_state=record_state,
    )[0]


def group_key(scenario: Scenario) -> tuple[Any, ...] | None:
    """Scenarios with the same key share one vector env in :func:`evaluate_many`.

    They differ only in their fixed plant (the cells of a mass sweep at one disturbance), and
    either all or none of their plants has Coulomb friction (which only the kernel's full path
    simulates, chosen by the env's configuration); ``None``: the scenario runs alone (its
    randomization is relative to its own plant).
    """
    config = scenario.config
    if config.randomization is not None:
        return None  # the randomization is relative to each scenario's own params
    plain = replace(config, params=ArmParams())
    return (plain, config.has_coulomb, scenario.nominal, scenario.steps())


def evaluate_many(
    policy: PolicySpec,
    scenarios: Sequence[Scenario],
    *,
    metric_options: dict[str, float] | None = None,
    trajectories: TrajectoryMode = "first",
    sink: Callable[[int, Trajectory], None] | None = None,
    max_block: int | None = None,
    on_progress: Callable[[int], None] | None = None,
    record_state: bool = False,
) -> list[EvalResult]:
    """:func:`evaluate` of one policy on several scenarios, batching them where it can.

    Scenarios that differ only in their fixed plant (the cells of a mass sweep at one
    disturbance) run as arms of one vector env, each arm reset with its own episode's seed and its
    scenario's plant; others run one after another. Every result equals that of
    :func:`evaluate` on its scenario alone.

    Returns:
        One result per scenario, in order.
    """
    _check_mode(trajectories)
    options = dict(metric_options or {})
    groups: dict[Any, list[int]] = {}
    for index, scenario in enumerate(scenarios):
        key = group_key(scenario)
        groups.setdefault(("alone", index) if key is None else key, []).append(index)
    results: list[EvalResult | None] = [None] * len(scenarios)
    for members in groups.values():
        group = [scenarios[i] for i in members]
        with _one_integration_warning(group):
            ran = _evaluate_group(
                policy, group, options, trajectories, sink, max_block, on_progress, record_state
            )
        for index, result in zip(members, ran, strict=True):
            results[index] = result
    return [r for r in results if r is not None]


@contextlib.contextmanager
def _one_integration_warning(scenarios: Sequence[Scenario]) -> Iterator[None]:
    """The env's warnings that the fixed RK4 step is too coarse, as one per scenario group.

    Every batch of arms warns on its own (a scenario of many blocks, every policy); this says
    it once per scenario group and process, naming the scenarios. Other warnings pass
    unchanged.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    coarse = [w for w in caught if issubclass(w.category, IntegrationWarning)]
    for w in caught:
        if not issubclass(w.category, IntegrationWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    names = ", ".join(s.name for s in scenarios)
    if coarse and names not in _COARSE_REPORTED:
        _COARSE_REPORTED.add(names)
        step = scenarios[0].config.dt / scenarios[0].config.fixed_substeps
        warnings.warn(
            f"scenario {names}: the fixed RK4 step dt/substeps = {step:g} s is too coarse for "
            f"some episodes' motion (an error estimate above {WARN_ANGLE_ERROR:g} rad); their "
            "trajectories carry that integration error (substeps: auto in the scenario's env "
            "removes it)",
            IntegrationWarning,
            stacklevel=3,
        )


_COARSE_REPORTED: set[str] = set()
"""Scenario groups whose too-coarse step this process has warned about (each is said once:
Python's own once-per-location registry is reset whenever warning filters change, which every
``catch_warnings`` does)."""


def _evaluate_group(
    policy: PolicySpec,
    scenarios: Sequence[Scenario],
    options: dict[str, float],
    mode: str,
    sink: Callable[[int, Trajectory], None] | None,
    max_block: int | None,
    on_progress: Callable[[int], None] | None,
    record_state: bool = False,
) -> list[EvalResult]:
    """Scenarios of one group: same config but the plant, same nominal model, same length."""
    first = scenarios[0]
    steps = first.steps()
    # (scenario index, episode index) of every arm, scenario-major
    jobs = [(s, i) for s, sc in enumerate(scenarios) for i in range(sc.episodes)]
    size = block_size(steps, len(jobs), max_block)
    fixed_plants = len(scenarios) > 1
    venv = TwoLinkArmVectorEnv(
        size, max_episode_steps=None, autoreset_mode="Disabled", **first.env_kwargs()
    )
    try:
        built, name = _build_policy(policy, venv, first)
        limit = policy_max_torque(built, venv)
        per = [_Collector(sc) for sc in scenarios]
        for lo in range(0, len(jobs), size):
            chunk = jobs[lo : lo + size]
            if len(chunk) < venv.num_envs:
                venv.close()
                venv = TwoLinkArmVectorEnv(
                    len(chunk),
                    max_episode_steps=None,
                    autoreset_mode="Disabled",
                    **first.env_kwargs(),
                )
                built, _ = _build_policy(policy, venv, first)
            seeds = [scenarios[s].seed + i for s, i in chunk]
            keep = [k for k, (s, i) in enumerate(chunk) if i in _kept(mode, scenarios[s].episodes)]
            plants = [scenarios[s].config.params for s, _ in chunk] if fixed_plants else None
            block = _run_block(name, built, venv, seeds, steps, keep, plants, record_state)
            metrics = _block_metrics(block, first.config.dt, limit, options)
            for k, (s, i) in enumerate(chunk):
                per[s].add(i, k, block, metrics)
            for k in keep:
                s, i = chunk[k]
                if sink is not None:
                    sink(i, block.trajectories[k])
                else:
                    per[s].trajectories[i] = block.trajectories[k]
            if on_progress is not None:
                on_progress(len(chunk))
            del block, metrics  # the next block's arrays must not meet this one's in memory
    finally:
        venv.close()
    return [c.result(name, limit, options) for c in per]


class _Collector:
    """Per-episode arrays of one scenario, filled block by block."""

    def __init__(self, scenario: Scenario) -> None:
        n = scenario.episodes
        self.scenario = scenario
        self.seeds = np.asarray(scenario.seeds(), dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.returns = np.zeros(n)
        self.diverged = np.zeros(n, dtype=bool)
        self.fallbacks = np.zeros(n, dtype=np.int64)
        self.metrics = {
            name: np.zeros((n, 2), dtype=bool if name in BOOLEAN_METRICS else np.float64)
            for name in METRIC_NAMES
        }
        self.trajectories: dict[int, Trajectory] = {}

    def add(self, i: int, k: int, block: _Block, metrics: dict[str, NDArray[Any]]) -> None:
        self.steps[i] = block.steps[k]
        self.returns[i] = block.returns[k]
        self.diverged[i] = block.diverged[k]
        self.fallbacks[i] = block.fallbacks[k]
        for name in METRIC_NAMES:
            self.metrics[name][i] = metrics[name][k]

    def result(self, name: str, limit: tuple[float, float], options: dict) -> EvalResult:
        return EvalResult(
            name, self.scenario, self.seeds, self.steps, self.returns, self.diverged,
            self.metrics, self.fallbacks, limit, dict(options),
            dict(sorted(self.trajectories.items())),
        )  # fmt: skip


# --------------------------------------------------------------------------- episode blocks


def episode_block(scenario: Scenario, lo: int, hi: int) -> Scenario:
    """Episodes ``[lo, hi)`` of ``scenario`` as a scenario of their own.

    Episode ``i`` of a scenario is reset with ``seed + i``, so the block's episode ``k`` is the
    scenario's episode ``lo + k``: the same plant, start, target and disturbance.

    Raises:
        ValueError: Unless ``0 <= lo < hi <= scenario.episodes``.
    """
    if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo < hi <= scenario.episodes):
        raise ValueError(
            f"lo, hi must be integers with 0 <= lo < hi <= {scenario.episodes} (the scenario's "
            f"episodes), got lo={lo!r}, hi={hi!r}"
        )
    return scenario.with_overrides(seed=scenario.seed + lo, episodes=hi - lo)


def _block_mode(mode: TrajectoryMode, lo: int, hi: int) -> TrajectoryMode:
    """The engine mode that keeps what ``mode`` keeps of the whole scenario within ``[lo, hi)``."""
    if mode == "first":
        return "first" if lo < FIRST_EPISODES else "none"
    return mode


def evaluate_blocks(
    policy: PolicySpec,
    blocks: Sequence[tuple[Scenario, int, int]],
    *,
    metric_options: dict[str, float] | None = None,
    trajectories: TrajectoryMode = "first",
    max_block: int | None = None,
) -> list[EvalResult]:
    """Evaluate episode blocks ``(scenario, lo, hi)`` of one policy.

    Each result holds the episodes ``[lo, hi)`` of its scenario; its kept trajectories are keyed
    by the episode's index in the whole scenario, and ``trajectories="first"`` keeps those of the
    scenario's first :data:`FIRST_EPISODES` episodes that fall in the block. Merging the results
    of blocks that cover a scenario (:func:`agents.eval.results.merge_results`) gives
    :func:`evaluate`'s result on it, bit for bit.

    Returns:
        One result per block, in order.
    """
    _check_mode(trajectories)
    out: list[EvalResult | None] = [None] * len(blocks)
    by_mode: dict[TrajectoryMode, list[int]] = {}
    for index, (scenario, lo, hi) in enumerate(blocks):
        episode_block(scenario, lo, hi)  # validates the range
        by_mode.setdefault(_block_mode(trajectories, lo, hi), []).append(index)
    for mode, members in by_mode.items():
        results = evaluate_many(
            policy,
            [episode_block(*blocks[i]) for i in members],
            metric_options=metric_options,
            trajectories=mode,
            max_block=max_block,
        )
        for i, result in zip(members, results, strict=True):
            _, lo, _ = blocks[i]
            kept = {
                lo + k: t
                for k, t in result.trajectories.items()
                if trajectories != "first" or lo + k < FIRST_EPISODES
            }
            out[i] = replace(result, trajectories=kept)
    return [r for r in out if r is not None]


CHUNK_EPISODES: Final = 16 * MAX_BLOCK
"""Episodes of one result of :func:`evaluate_chunks` (about 4.5 MB of per-episode records)."""


def evaluate_chunks(
    policy: PolicySpec,
    scenario: Scenario,
    *,
    chunk: int | None = None,
    metric_options: dict[str, float] | None = None,
    trajectories: TrajectoryMode = "first",
    sink: Callable[[int, Trajectory], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
) -> Iterator[EvalResult]:
    """:func:`evaluate` of ``scenario`` as consecutive results of ``chunk`` episodes each.

    ``chunk`` defaults to :data:`CHUNK_EPISODES`.

    Chunk ``c`` holds episodes ``[c * chunk, (c + 1) * chunk)`` (:func:`episode_block`), so the
    chunks, merged, are :func:`evaluate`'s result bit for bit; a caller that writes each and
    drops it evaluates any number of episodes in the memory of one chunk. Kept trajectories
    (or those handed to ``sink``) are numbered as episodes of the whole scenario.
    """
    chunk = CHUNK_EPISODES if chunk is None else chunk
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ValueError(f"chunk must be an int >= 1, got {chunk!r}")
    for lo in range(0, scenario.episodes, chunk):
        hi = min(lo + chunk, scenario.episodes)
        mode = _block_mode(trajectories, lo, hi)
        offset = None if sink is None else _offset_sink(sink, lo)
        part = evaluate(
            policy,
            episode_block(scenario, lo, hi),
            metric_options=metric_options,
            trajectories=mode,
            sink=offset,
            on_progress=on_progress,
        )
        yield replace(part, trajectories={lo + k: t for k, t in part.trajectories.items()})


def _offset_sink(
    sink: Callable[[int, Trajectory], None], lo: int
) -> Callable[[int, Trajectory], None]:
    def shifted(episode: int, trajectory: Trajectory) -> None:
        sink(lo + episode, trajectory)

    return shifted


def total_episodes(scenarios: Sequence[Scenario]) -> int:
    """Episodes of one policy over ``scenarios`` (for progress bars)."""
    return int(sum(s.episodes for s in scenarios))


__all__ = [
    "CHUNK_EPISODES",
    "TRAJECTORY_CHOICES",
    "episode_block",
    "evaluate",
    "evaluate_blocks",
    "evaluate_chunks",
    "evaluate_many",
]
