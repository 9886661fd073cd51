"""An experiment config's PPO keywords as stable-baselines3's objects (imports torch).

The config holds plain data; stable-baselines3's ``PPO`` takes schedules as callables
(:class:`agents.rl.config.Schedule`) and the activation as a ``torch.nn`` class
(:data:`agents.policy.activations.ACTIVATIONS` maps the config's name to it).
"""

from __future__ import annotations

from typing import Any

import torch

from agents.policy.activations import ACTIVATIONS
from agents.rl.caps import CapsCoefficients
from agents.rl.config import PPO_KWARGS, ExperimentConfig, ScheduleModel


def ppo_keywords(config: ExperimentConfig) -> dict[str, Any]:
    """The PPO keywords given in ``config`` and its ``policy_kwargs``, as SB3's objects.

    A keyword left out of the config is left out here (SB3's default applies). The config's
    ``caps`` section, when on, becomes the ``caps`` keyword of the project's PPO classes
    (:class:`~agents.rl.caps.RegularizedPPO`).
    """
    kw: dict[str, Any] = {}
    for key in PPO_KWARGS:
        if key in config.model_fields_set:
            value = getattr(config, key)
            kw[key] = value.schedule() if isinstance(value, ScheduleModel) else value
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
    if caps.enabled:
        kw["caps"] = CapsCoefficients(caps.temporal_weight, caps.spatial_weight, caps.spatial_sigma)
    return kw


__all__ = ["ppo_keywords"]
