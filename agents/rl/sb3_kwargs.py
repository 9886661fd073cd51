"""An experiment config's algorithm keywords as stable-baselines3's objects (imports torch).

The config holds plain data; stable-baselines3 takes schedules as callables
(:class:`agents.rl.config.Schedule`), the activation as a ``torch.nn`` class
(:data:`agents.policy.activations.ACTIVATIONS` maps the config's name to it), ``train_freq`` as
``(frequency, unit)``, SAC's learned entropy coefficient as ``"auto_<init>"`` and the
exploration noise as an ``ActionNoise`` object.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

from agents.policy.activations import ACTIVATIONS
from agents.rl.algos import algo
from agents.rl.caps import CapsCoefficients
from agents.rl.config import (
    AutoEntropy,
    ExperimentConfig,
    NormalNoise,
    OrnsteinUhlenbeckNoise,
    ScheduleModel,
    TrainFrequency,
)

ACTION_DIM = 2


def _sb3_value(value: Any, dt: float) -> Any:
    if isinstance(value, ScheduleModel):
        return value.schedule()
    if isinstance(value, TrainFrequency):
        return (value.frequency, value.unit)
    if isinstance(value, AutoEntropy):
        return value.sb3_value()
    if isinstance(value, NormalNoise):
        return NormalActionNoise(np.zeros(ACTION_DIM), np.full(ACTION_DIM, value.sigma))
    if isinstance(value, OrnsteinUhlenbeckNoise):
        return OrnsteinUhlenbeckActionNoise(
            np.zeros(ACTION_DIM), np.full(ACTION_DIM, value.sigma), theta=value.theta, dt=dt
        )
    return value


def algo_keywords(config: ExperimentConfig, dt: float = 0.01) -> dict[str, Any]:
    """The keywords of the config's algorithm and its ``policy_kwargs``, as SB3's objects.

    A keyword left out of the config is left out here (SB3's default applies). The config's
    ``caps`` section, when on, becomes the ``caps`` keyword of the project's PPO classes
    (:class:`~agents.rl.caps.RegularizedPPO`).

    Args:
        config: The experiment config.
        dt: The training env's control period (s): the time step of Ornstein-Uhlenbeck noise.
    """
    kw: dict[str, Any] = {}
    for key in algo(config.algo).keywords:
        if key in config.model_fields_set:
            kw[key] = _sb3_value(getattr(config, key), dt)
    pk = config.policy_kwargs.to_dict()
    if "activation_fn" in pk:
        pk["activation_fn"] = getattr(torch.nn, ACTIVATIONS[pk["activation_fn"]].torch_class)
    if "optimizer_kwargs" in pk and "betas" in pk["optimizer_kwargs"]:
        pk["optimizer_kwargs"] = {
            **pk["optimizer_kwargs"],
            "betas": tuple(pk["optimizer_kwargs"]["betas"]),
        }
    kw["policy_kwargs"] = pk
    caps = config.caps
    if config.algo == "ppo" and caps.enabled:
        kw["caps"] = CapsCoefficients(caps.temporal_weight, caps.spatial_weight, caps.spatial_sigma)
    return kw


def ppo_keywords(config: ExperimentConfig) -> dict[str, Any]:
    """:func:`algo_keywords` of a PPO config (the name the PPO benchmarks use)."""
    return algo_keywords(config)


__all__ = ["algo_keywords", "ppo_keywords"]
