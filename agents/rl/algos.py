"""The algorithms ``two-link-arm train`` runs: one registry entry per stable-baselines3 class.

An entry (:class:`Algo`) says everything the trainer needs of an algorithm: the SB3 class (for
PPO the project's lean update or SB3's own, by the config's ``ppo_update``), the keywords a
config may give it one to one (validated by :class:`agents.rl.config.ExperimentConfig`, whose
fields hold their types), the ``policy_kwargs`` keys its policy takes, the shipped default
config, and the exporter that copies its deterministic actor into the NumPy network of
``policy.npz`` (:mod:`agents.policy.sb3`)::

    ALGOS["sac"].sb3_class(config)          # stable_baselines3.SAC
    ALGOS["sac"].keywords                   # ("learning_rate", "buffer_size", ...)
    algo("a2c")                             # ValueError: unknown algorithm 'a2c'; ...

* ``ppo``: ``PPO`` (the project's lean update or SB3's, by ``ppo_update``); its deterministic
  action, what ``policy.npz`` computes, is the Gaussian's mean ``action_net(policy_net(x))``;
* ``sac``: ``SAC``; ``tanh`` of the squashed Gaussian's mean, ``tanh(mu(latent_pi(x)))``;
* ``td3``: ``TD3``; the actor's output, ``tanh(mu(x))``.

The action space is ``[-1, 1]``, so SB3's rescaling of a squashed action is the identity.
Importing this module imports neither torch nor stable-baselines3: the classes and exporters
are imported when asked for.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Final

OFF_POLICY_KEYWORDS: Final = (
    "buffer_size",
    "learning_starts",
    "tau",
    "train_freq",
    "gradient_steps",
    "action_noise",
)
"""Keywords of SB3's ``OffPolicyAlgorithm`` taken by SAC and TD3 (one to one, besides
``train_freq`` and ``action_noise``, written as data: :mod:`agents.rl.sb3_kwargs`)."""

PPO_KEYWORDS: Final = (
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "clip_range_vf",
    "normalize_advantage",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "use_sde",
    "sde_sample_freq",
    "target_kl",
    "stats_window_size",
)
SAC_KEYWORDS: Final = (
    "learning_rate",
    *OFF_POLICY_KEYWORDS,
    "batch_size",
    "gamma",
    "ent_coef",
    "target_update_interval",
    "target_entropy",
    "stats_window_size",
)
TD3_KEYWORDS: Final = (
    "learning_rate",
    *OFF_POLICY_KEYWORDS,
    "batch_size",
    "gamma",
    "policy_delay",
    "target_policy_noise",
    "target_noise_clip",
    "stats_window_size",
)

_POLICY_COMMON: Final = (
    "net_arch",
    "activation_fn",
    "share_features_extractor",
    "optimizer_kwargs",
)
PPO_POLICY_KWARGS: Final = (
    *_POLICY_COMMON,
    "ortho_init",
    "log_std_init",
    "full_std",
    "use_expln",
    "squash_output",
)
SAC_POLICY_KWARGS: Final = (*_POLICY_COMMON, "log_std_init", "n_critics")
TD3_POLICY_KWARGS: Final = (*_POLICY_COMMON, "n_critics")

PPO_ONLY_SETTINGS: Final = ("ppo_update", "caps")
"""Experiment settings that only PPO's training reads."""


def _ppo_class(config: Any) -> type[Any]:
    from agents.rl.lean_ppo import ppo_class  # torch and stable-baselines3

    return ppo_class(config.ppo_update)


def _sac_class(config: Any) -> type[Any]:
    from stable_baselines3 import SAC

    return SAC


def _td3_class(config: Any) -> type[Any]:
    from stable_baselines3 import TD3

    return TD3


def _actor_critic_network(policy: Any) -> Any:
    from agents.policy.sb3 import actor_critic_network  # torch

    return actor_critic_network(policy)


def _sac_network(policy: Any) -> Any:
    from agents.policy.sb3 import sac_network  # torch

    return sac_network(policy)


def _td3_network(policy: Any) -> Any:
    from agents.policy.sb3 import td3_network  # torch

    return td3_network(policy)


@dataclass(frozen=True)
class Algo:
    """One algorithm ``two-link-arm train`` runs.

    Attributes:
        name: The config's ``algo`` and ``train --algo`` value (``"sac"``).
        title: How logs and docs name it (``"SAC"``).
        keywords: SB3 keyword arguments a config may give, one to one, in the order
            ``config.yml`` writes them.
        policy_kwargs: Keys of ``policy_kwargs`` its policy takes.
        off_policy: Whether it learns from a replay buffer (SB3's ``OffPolicyAlgorithm``).
        default_config: File name, in ``agents/configs/``, of the config ``train --algo NAME``
            uses without ``--config``.
        load_class: The SB3 class for a config (imports stable-baselines3).
        export_network: The deterministic actor of a trained SB3 policy as a
            :class:`~agents.policy.network.PolicyNetwork` (imports torch).
    """

    name: str
    title: str
    keywords: tuple[str, ...]
    policy_kwargs: tuple[str, ...]
    off_policy: bool
    default_config: str
    load_class: Callable[[Any], type[Any]]
    export_network: Callable[[Any], Any]

    def sb3_class(self, config: Any) -> type[Any]:
        """The stable-baselines3 class that trains ``config`` (an ``ExperimentConfig``)."""
        return self.load_class(config)


ALGOS: Final[Mapping[str, Algo]] = {
    "ppo": Algo(
        "ppo",
        "PPO",
        PPO_KEYWORDS,
        PPO_POLICY_KWARGS,
        False,
        "ppo_two_link_arm.yaml",
        _ppo_class,
        _actor_critic_network,
    ),
    "sac": Algo(
        "sac",
        "SAC",
        SAC_KEYWORDS,
        SAC_POLICY_KWARGS,
        True,
        "sac_two_link_arm.yaml",
        _sac_class,
        _sac_network,
    ),
    "td3": Algo(
        "td3",
        "TD3",
        TD3_KEYWORDS,
        TD3_POLICY_KWARGS,
        True,
        "td3_two_link_arm.yaml",
        _td3_class,
        _td3_network,
    ),
}
"""The registered algorithms by name."""

ALGO_NAMES: Final = tuple(ALGOS)
"""Their names, in registry order (``train --algo`` choices)."""

ALL_KEYWORDS: Final = tuple(dict.fromkeys(k for a in ALGOS.values() for k in a.keywords))
"""Every algorithm keyword an experiment config may hold (each valid for some algorithms)."""

ALL_POLICY_KWARGS: Final = tuple(dict.fromkeys(k for a in ALGOS.values() for k in a.policy_kwargs))


def algo(name: str) -> Algo:
    """The registry entry of ``name``.

    Raises:
        ValueError: For an unknown name (one line naming the registered ones).
    """
    try:
        return ALGOS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown algorithm {name!r}; registered: {', '.join(ALGO_NAMES)}"
        ) from None


def algos_taking(key: str, kind: str = "keywords") -> list[str]:
    """Names of the algorithms whose ``keywords`` (or ``policy_kwargs``) include ``key``."""
    return [a.name for a in ALGOS.values() if key in getattr(a, kind)]


__all__ = [
    "ALGOS",
    "ALGO_NAMES",
    "ALL_KEYWORDS",
    "ALL_POLICY_KWARGS",
    "PPO_ONLY_SETTINGS",
    "Algo",
    "algo",
    "algos_taking",
]
