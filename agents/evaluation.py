"""Evaluate a policy on a scenario: roll out episodes, keep the trajectories, compute the metrics.

Library first: the CLI's ``evaluate``, ``compare``, ``sweep`` and ``reproduce`` are thin layers
over :func:`evaluate`, which notebooks call directly::

    from agents.evaluation import evaluate
    from two_link_env.scenarios import get_scenario

    result = evaluate("smc-bl", get_scenario("thesis-nominal"))
    result.summary()["joints"][0]["settling_time_rel"]["mean"]

Episodes run one after another in one ``gymnasium.make("TwoLinkArm-v0", ...)`` env, reset with the
scenario's seed ``seed + i``; every policy evaluated on the same scenario and seeds therefore
meets the same plants, start states and disturbances (common random numbers). Policies act
deterministically (``deterministic=True``).

Trajectory convention: row ``k`` holds the true state and the reference at ``t_k = k dt`` and the
torque applied (and the disturbance acting) over ``[t_k, t_k + dt)``; an episode of ``n`` steps
has ``n`` rows, the last at ``t = (n - 1) dt``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
from agents.policies import NamedPolicy, adapt_to_env, make_policy, policy_max_torque
from two_link_env import ENV_ID
from two_link_env.metrics import METRIC_NAMES, episode_metrics
from two_link_env.scenarios import Scenario

TRAJECTORY_COLUMNS: Final = (
    "t", "q1", "q2", "dq1", "dq2", "qd1", "qd2", "tau1", "tau2", "tau_dist1", "tau_dist2",
)  # fmt: skip
"""Columns of a trajectory CSV, in order (s, rad, rad/s, rad, N·m, N·m)."""

EPISODE_COLUMNS: Final = ("episode", "seed", "joint", "diverged", "steps", "return")
"""Per-episode columns that precede the metrics in a metrics table."""

PolicySpec = str | NamedPolicy | Any | Callable[[gym.Env, Any], Any]
"""A policy name, a :class:`~agents.policies.NamedPolicy`, a policy object (``predict``/``reset``),
or ``factory(env, nominal)``."""


@dataclass(frozen=True)
class Trajectory:
    """One episode, sampled once per control period (see the module docstring).

    Attributes:
        t: Times (s), shape ``(n,)``.
        q: Joint angles (rad), ``(n, 2)``.
        dq: Joint velocities (rad/s), ``(n, 2)``.
        qd: Reference angles (rad), ``(n, 2)``.
        tau: Applied torques (N·m), ``(n, 2)``.
        tau_dist: Disturbance torques (N·m), ``(n, 2)``.
        seed: The reset seed.
        params: The episode's true plant (``info["params"]``, for analysis).
        episode_return: Sum of the env's rewards.
        diverged: Whether the env reported divergence (the episode then ended early).
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    qd: NDArray[np.float64]
    tau: NDArray[np.float64]
    tau_dist: NDArray[np.float64]
    seed: int
    params: dict[str, Any]
    episode_return: float
    diverged: bool

    @property
    def error(self) -> NDArray[np.float64]:
        """Tracking error ``q - qd`` (rad), ``(n, 2)``."""
        return self.q - self.qd

    def table(self) -> NDArray[np.float64]:
        """The trajectory as an ``(n, 11)`` array in :data:`TRAJECTORY_COLUMNS` order."""
        return np.column_stack([self.t, self.q, self.dq, self.qd, self.tau, self.tau_dist])


@dataclass(frozen=True)
class EvalResult:
    """Episodes of one policy on one scenario, with their metrics.

    Attributes:
        policy: The policy's name (or its type name for an object).
        scenario: The scenario as run (after any ``episodes``/``seed``/``dt`` override).
        trajectories: One per episode, in seed order.
        metrics: ``metrics[episode][joint]``, dicts of
            :func:`two_link_env.metrics.joint_metrics`.
        max_torque: The torque limit the policy acted under (N·m).
        metric_options: The options the metrics were computed with (bands, tail, ...).
    """

    policy: str
    scenario: Scenario
    trajectories: list[Trajectory]
    metrics: list[list[dict[str, float | bool]]]
    max_torque: tuple[float, float]
    metric_options: dict[str, float] = field(default_factory=dict)

    @property
    def seeds(self) -> list[int]:
        """Reset seed of each episode."""
        return [tr.seed for tr in self.trajectories]

    def header(self) -> list[str]:
        """Column names of :meth:`rows`."""
        return [*EPISODE_COLUMNS, *METRIC_NAMES]

    def rows(self) -> list[list[Any]]:
        """One row per episode and joint (joints numbered 1 and 2), in :meth:`header` order."""
        out = []
        for i, (tr, per_joint) in enumerate(zip(self.trajectories, self.metrics, strict=True)):
            for j, m in enumerate(per_joint):
                out.append(
                    [i, tr.seed, j + 1, tr.diverged, len(tr.t), tr.episode_return]
                    + [m[name] for name in METRIC_NAMES]
                )
        return out

    def summary(self) -> dict[str, Any]:
        """Mean, standard deviation, min and max of every metric over the episodes, per joint.

        Booleans (``settled_*``, ``success``) are summarized as the fraction of episodes where
        they hold. A mean involving a run that never settled is ``inf``.
        """
        joints = []
        for j in range(2):
            stats = {}
            for name in METRIC_NAMES:
                values = np.array([float(ep[j][name]) for ep in self.metrics])
                stats[name] = _stats(values)
            joints.append(stats)
        returns = np.array([tr.episode_return for tr in self.trajectories])
        return {
            "policy": self.policy,
            "scenario": self.scenario.name,
            "episodes": len(self.trajectories),
            "seeds": self.seeds,
            "diverged": int(sum(tr.diverged for tr in self.trajectories)),
            "return": _stats(returns),
            "max_torque": list(self.max_torque),
            "metric_options": dict(self.metric_options),
            "joints": joints,
        }

    def mean(self, metric: str, joint: int) -> float:
        """Mean of ``metric`` over the episodes for ``joint`` (1 or 2), as in :meth:`summary`."""
        return float(np.mean([float(ep[joint - 1][metric]) for ep in self.metrics]))


def _stats(values: NDArray[np.float64]) -> dict[str, float]:
    with np.errstate(invalid="ignore"):
        std = float(np.std(values)) if np.all(np.isfinite(values)) else math.nan
    return {
        "mean": float(np.mean(values)),
        "std": std,
        "min": float(np.min(values)),
        "max": float(np.max(values)),
    }


def make_env(scenario: Scenario) -> gym.Env:
    """``gymnasium.make`` the scenario's env with its episode length as the time limit."""
    return gym.make(ENV_ID, max_episode_steps=scenario.steps(), **scenario.env_kwargs())


def _build_policy(policy: PolicySpec, env: gym.Env, scenario: Scenario) -> tuple[Any, str]:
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


def rollout(env: gym.Env, policy: Any, seed: int, steps: int) -> Trajectory:
    """Run one episode of at most ``steps`` control periods, reset with ``seed``."""
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    params = info["params"]
    t = np.empty(steps)
    q, dq, qd, tau, dist = (np.empty((steps, 2)) for _ in range(5))
    state = None
    total = 0.0
    diverged = False
    n = 0
    for k in range(steps):
        t[k], q[k], dq[k], qd[k] = info["t"], info["q"], info["dq"], info["qd"]
        action, state = policy.predict(obs, state=state, episode_start=k == 0, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        tau[k], dist[k] = info["tau"], info["tau_dist"]
        total += reward
        n = k + 1
        if terminated or truncated:
            diverged = bool(info["diverged"])
            break
    return Trajectory(
        t[:n], q[:n], dq[:n], qd[:n], tau[:n], dist[:n], seed, params, float(total), diverged
    )


def evaluate(
    policy: PolicySpec,
    scenario: Scenario,
    episodes: int | None = None,
    seed: int | None = None,
    *,
    dt: float | None = None,
    metric_options: dict[str, float] | None = None,
    on_episode: Callable[[], None] | None = None,
) -> EvalResult:
    """Roll out ``policy`` on ``scenario`` and compute the metrics of every episode and joint.

    Args:
        policy: A policy name (``pid``, ``smc``, ``ppo:PATH``, ...), a policy object, or a
            factory ``f(env, nominal) -> policy``. A name is built for the scenario's env with
            the scenario's nominal model (:func:`agents.policies.make_policy`). Actions are read
            in units of the policy's own ``max_torque`` if it has one (else the env's).
        scenario: What to run.
        episodes: Override the scenario's episode count.
        seed: Override the scenario's base seed (episode ``i`` uses ``seed + i``).
        dt: Override the control period (the episode keeps its duration in seconds).
        metric_options: Keywords for :func:`two_link_env.metrics.joint_metrics` (``rel_band``,
            ``abs_band``, ``tail``, ``success_tol``, ``cutoff``).
        on_episode: Called after each episode (progress bars).

    Returns:
        The trajectories and metrics, in seed order.
    """
    scenario = scenario.with_overrides(episodes=episodes, seed=seed, dt=dt)
    options = dict(metric_options or {})
    env = make_env(scenario)
    try:
        built, name = _build_policy(policy, env, scenario)
        limit = policy_max_torque(built, env)
        steps = scenario.steps()
        trajectories, metrics = [], []
        for s in scenario.seeds():
            tr = rollout(env, built, s, steps)
            per_joint = episode_metrics(tr.t, tr.error, tr.tau, max_torque=limit, **options)
            if tr.diverged:
                for m in per_joint:
                    m["success"] = False
            trajectories.append(tr)
            metrics.append(per_joint)
            if on_episode is not None:
                on_episode()
    finally:
        env.close()
    return EvalResult(name, scenario, trajectories, metrics, limit, options)
