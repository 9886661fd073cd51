"""An experiment config resolved once, into the frozen :class:`Experiment` that a run carries.

Resolving a config looks up its scenarios, builds each training group's env (the scenario's
env, then the experiment's ``env_kwargs``, then the group's own, checked by the env itself,
:meth:`two_link_env.simulation.EnvConfig.from_dict`), checks that the groups share their control
period and torque limits, looks up the evaluation scenario and converts the algorithm's
keywords into stable-baselines3's objects (:mod:`agents.rl.sb3_kwargs`). Training resolves its
config once, before anything is written, and every later step reads the fields of the result::

    experiment = resolve(load_config("agents/configs/ppo_two_link_arm.yaml"))
    experiment.env_config.max_torque        # the env the agent is trained on
    experiment.config                       # the config with every env setting written out
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agents.rl.config import ENV_ID, ConfigError, ExperimentConfig
from agents.rl.sb3_kwargs import algo_keywords
from two_link_env.scenarios import Scenario, ScenarioError, get_scenario
from two_link_env.simulation import EnvConfig


@dataclass(frozen=True)
class EnvGroup:
    """One group of training arms with its env (all arms, without ``env_mixture``).

    Attributes:
        name: The group's label (``""`` without a mixture).
        n_envs: Its number of arms.
        env: Its env settings.
    """

    name: str
    n_envs: int
    env: EnvConfig


@dataclass(frozen=True)
class Experiment:
    """A resolved experiment: what a training run reads, computed once.

    Attributes:
        config: The config with the scenarios folded into ``env_kwargs`` (every env setting
            written out): what the run saves as ``config.yml`` and in its run card.
        groups: The training groups, in arm order (one without ``env_mixture``).
        eval_scenario: The scenario of the periodic evaluation.
        algo_kwargs: The keywords of the algorithm's stable-baselines3 class as its objects
            (schedules as callables, the activation as a ``torch.nn`` class, ...).
    """

    config: ExperimentConfig
    groups: tuple[EnvGroup, ...]
    eval_scenario: Scenario
    algo_kwargs: dict[str, Any]

    @property
    def ppo_kwargs(self) -> dict[str, Any]:
        """:attr:`algo_kwargs` of a PPO experiment.

        Raises:
            ValueError: If the experiment trains another algorithm.
        """
        if self.config.algo != "ppo":
            raise ValueError(f"the experiment trains {self.config.algo}; read algo_kwargs")
        return self.algo_kwargs

    @property
    def env_config(self) -> EnvConfig:
        """The first group's env (every group shares its ``dt`` and torque limits)."""
        return self.groups[0].env

    @property
    def n_envs(self) -> int:
        """Training arms in all."""
        return self.config.n_envs


def _scenario_env(scenario: str | None, where: str) -> dict[str, Any]:
    if scenario is None:
        return {}
    try:
        return get_scenario(scenario).config.to_dict()
    except ScenarioError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _env(merged: dict[str, Any], where: str) -> EnvConfig:
    try:
        return EnvConfig.from_dict(merged)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: key 'env': {exc}") from None


def env_groups(config: ExperimentConfig, source: str = "<config>") -> tuple[EnvGroup, ...]:
    """The training groups of ``config``, in arm order.

    Without ``env_mixture`` this is one group, ``(config.n_envs, scenario env + env_kwargs)``.
    A group's env is its scenario (or the experiment's), the experiment's ``env_kwargs``, then
    its own ``env_kwargs``. All groups must share ``dt`` and ``max_torque`` (the agent records
    one of each).

    Raises:
        ConfigError: For an unknown scenario, invalid env keywords or groups whose ``dt`` or
            ``max_torque`` differ (source and group named).
    """
    where = f"{source}: {ENV_ID}"
    if not config.env_mixture:
        base = _scenario_env(config.scenario, f"{source}: scenario")
        env = _env({**base, **config.env_kwargs}, f"{source}: env_kwargs")
        return (EnvGroup("", config.n_envs, env),)
    groups = []
    for i, m in enumerate(config.env_mixture):
        w = f"{where}.env_mixture[{i}] ({m.name})"
        scenario = m.scenario if m.scenario is not None else config.scenario
        base = _scenario_env(scenario, f"{w}.scenario")
        env = _env({**base, **config.env_kwargs, **m.env_kwargs}, f"{w}.env_kwargs")
        groups.append(EnvGroup(m.name, m.n_envs, env))
    first = groups[0]
    for group in groups[1:]:
        for attr in ("dt", "max_torque"):
            if getattr(group.env, attr) != getattr(first.env, attr):
                raise ConfigError(
                    f"{where}.env_mixture: group {group.name!r} has {attr} "
                    f"{getattr(group.env, attr)}, group {first.name!r} "
                    f"{getattr(first.env, attr)}; every group must share {attr}"
                )
    return tuple(groups)


def folded(config: ExperimentConfig, groups: tuple[EnvGroup, ...]) -> ExperimentConfig:
    """``config`` with its scenarios folded into ``env_kwargs`` (``groups``: its env groups)."""
    if not config.env_mixture:
        return config.model_copy(update={"scenario": None, "env_kwargs": groups[0].env.to_dict()})
    mixture = tuple(
        g.model_copy(update={"scenario": None, "env_kwargs": group.env.to_dict()})
        for g, group in zip(config.env_mixture, groups, strict=True)
    )
    return config.model_copy(update={"scenario": None, "env_kwargs": {}, "env_mixture": mixture})


def resolve(config: ExperimentConfig, source: str = "<config>") -> Experiment:
    """Resolve ``config`` into the :class:`Experiment` a run carries.

    Raises:
        ConfigError: For an unknown training or evaluation scenario, invalid env keywords, or
            mixture groups that differ in ``dt`` or ``max_torque`` (source and key named).
    """
    groups = env_groups(config, source)
    try:
        eval_scenario = get_scenario(config.eval.scenario)
    except ScenarioError as exc:
        raise ConfigError(f"{source}: eval.scenario: {exc}") from None
    kwargs = algo_keywords(config, groups[0].env.dt)
    return Experiment(folded(config, groups), groups, eval_scenario, kwargs)


__all__ = ["EnvGroup", "Experiment", "env_groups", "folded", "resolve"]
