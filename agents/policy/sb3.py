"""What the policy runtime needs of stable-baselines3 and torch (imports both).

* :func:`network_from_sb3` copies a trained SB3 policy's deterministic action network into a
  :class:`~agents.policy.network.PolicyNetwork` (PPO's :func:`actor_critic_network`, SAC's
  :func:`sac_network`, TD3's :func:`td3_network`: the exporters of
  :data:`agents.rl.algos.ALGOS`);
* :func:`read_sb3_folder` reads an agent folder written before ``policy.npz`` existed (its
  ``model.zip`` and ``vecnormalize.pkl``: pickles underneath, load only files you trust), and
  :func:`export_network` adds the ``policy.npz`` to such a folder.

Only these readers import this module, when a folder lacks ``policy.npz`` or a policy is copied
out of a model.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.torch_layers import FlattenExtractor

from agents import io as aio
from agents.policy.activations import BY_TORCH_CLASS
from agents.policy.agent_file import AgentFile, read_agent_file
from agents.policy.folder import agent_files
from agents.policy.network import PolicyNetwork, network_bytes
from agents.policy.threads import torch_threads


def _flat_extractor(extractor: Any) -> None:
    if not isinstance(extractor, FlattenExtractor):
        raise ValueError(
            f"only flat observations are supported, the policy's features extractor is "
            f"{type(extractor).__name__}"
        )


def _mlp(modules: list[Any], squash: str = "none") -> PolicyNetwork:
    """A :class:`PolicyNetwork` of linear layers with one activation between them."""
    weights: list[NDArray[np.float32]] = []
    biases: list[NDArray[np.float32]] = []
    activations: set[str] = set()
    for module in modules:
        if isinstance(module, torch.nn.Linear):
            weights.append(module.weight.detach().cpu().numpy().astype(np.float32, copy=True))
            biases.append(module.bias.detach().cpu().numpy().astype(np.float32, copy=True))
        elif type(module).__name__ in BY_TORCH_CLASS:
            activations.add(BY_TORCH_CLASS[type(module).__name__].name)
        else:
            raise ValueError(f"unsupported layer {type(module).__name__} in the policy network")
    if len(activations) > 1:
        raise ValueError(f"the policy network mixes activations {sorted(activations)}")
    return PolicyNetwork(
        tuple(weights), tuple(biases), activations.pop() if activations else "tanh", squash
    )


def actor_critic_network(policy: Any) -> PolicyNetwork:
    """The deterministic action network of a stable-baselines3 ``ActorCriticPolicy`` (PPO).

    Args:
        policy: An SB3 ``MlpPolicy`` (``model.policy``) with a flattening features extractor,
            a Gaussian action distribution and no output squashing.

    Returns:
        A copy of its weights as a :class:`PolicyNetwork`: ``action_net(policy_net(x))``.

    Raises:
        ValueError: If the policy has another structure (the message says which part).
    """
    _flat_extractor(getattr(policy, "pi_features_extractor", policy.features_extractor))
    if getattr(policy, "squash_output", False):
        raise ValueError("policies with squashed (tanh) outputs are not supported")
    return _mlp([*policy.mlp_extractor.policy_net, policy.action_net])


def sac_network(policy: Any) -> PolicyNetwork:
    """The deterministic actor of a stable-baselines3 ``SACPolicy``.

    SAC acts deterministically with the mode of its squashed Gaussian, ``tanh`` of the mean
    ``mu(latent_pi(x))``; the action space is ``[-1, 1]``, so SB3's rescaling is the identity.

    Raises:
        ValueError: If the actor has another structure (gSDE, learned features, ...).
    """
    actor = policy.actor
    _flat_extractor(actor.features_extractor)
    if getattr(actor, "use_sde", False):
        raise ValueError("SAC actors with gSDE exploration are not supported")
    if not isinstance(actor.mu, torch.nn.Linear):
        raise ValueError(f"unsupported SAC action head {type(actor.mu).__name__}")
    return _mlp([*actor.latent_pi, actor.mu], squash="tanh")


def td3_network(policy: Any) -> PolicyNetwork:
    """The actor of a stable-baselines3 ``TD3Policy``: ``mu(x)``, an MLP ending in ``tanh``.

    Raises:
        ValueError: If the actor has another structure.
    """
    actor = policy.actor
    _flat_extractor(actor.features_extractor)
    modules = list(actor.mu)
    if not modules or not isinstance(modules[-1], torch.nn.Tanh):
        raise ValueError("a TD3 actor ends in tanh; this one does not")
    return _mlp(modules[:-1], squash="tanh")


def network_from_sb3(policy: Any) -> PolicyNetwork:
    """The deterministic action network of a trained stable-baselines3 policy, by its class.

    PPO's ``ActorCriticPolicy`` (:func:`actor_critic_network`), ``SACPolicy``
    (:func:`sac_network`) or ``TD3Policy`` (:func:`td3_network`).

    Raises:
        ValueError: For another policy class or structure.
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    if isinstance(policy, ActorCriticPolicy):
        return actor_critic_network(policy)
    if isinstance(policy, SACPolicy):
        return sac_network(policy)
    if isinstance(policy, TD3Policy):
        return td3_network(policy)
    raise ValueError(f"unsupported policy class {type(policy).__name__}")


def apply_thread_setting() -> None:
    """Give torch the thread count of :data:`~agents.policy.threads.THREADS_VARIABLE`, if set."""
    threads = torch_threads()
    if threads is not None:
        torch.set_num_threads(threads)


class _NoOptimizer:
    """Stands in for the policy's optimizer: acting needs none.

    torch's optimizers import its compiler stack on first use: seconds of start-up.
    """

    def __init__(self, params: Any, lr: float = 0.0, **kwargs: Any) -> None:
        del params, lr, kwargs


class _PolicyOnly:
    """What acting needs of a saved SB3 model: its policy network and spaces."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.observation_space = policy.observation_space
        self.action_space = policy.action_space


def _load_policy(model_path: Path) -> _PolicyOnly:
    """The policy network of a saved ``model.zip``, without its optimizer or schedules."""
    # Schedules are not needed to act; replacing them avoids unpickling training-only objects.
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    data, params, _ = load_from_zip_file(model_path, device="cpu", custom_objects=custom)
    if data is None or params is None or "policy" not in params:
        raise ValueError("not a stable-baselines3 model (no data or policy parameters)")
    kwargs = {**data.get("policy_kwargs", {}), "optimizer_class": _NoOptimizer}
    policy = data["policy_class"](
        data["observation_space"], data["action_space"], lambda _: 0.0, **kwargs
    )
    policy.load_state_dict(params["policy"])
    policy.set_training_mode(False)
    return _PolicyOnly(policy)


def _read_obs_stats(path: Path, dim: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    try:
        with path.open("rb") as fh:
            vecnorm = pickle.load(fh)
        mean = np.asarray(vecnorm.obs_rms.mean, dtype=np.float64)
        var = np.asarray(vecnorm.obs_rms.var, dtype=np.float64)
    except FileNotFoundError:
        raise FileNotFoundError(f"normalization statistics not found: {str(path)!r}") from None
    except Exception as exc:
        raise ValueError(
            f"cannot read VecNormalize statistics {str(path)!r}: {type(exc).__name__}: {exc}"
        ) from None
    if mean.shape != (dim,) or var.shape != (dim,):
        raise ValueError(
            f"{str(path)!r}: normalization statistics have shape {mean.shape}, the policy "
            f"expects ({dim},)"
        )
    return mean, var


def read_sb3_folder(
    model_path: Path, vecnorm_path: Path, meta: AgentFile
) -> tuple[PolicyNetwork, NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """The network and normalization of a folder without ``policy.npz``, read through SB3.

    Raises:
        FileNotFoundError: If the statistics are missing.
        ValueError: If the model or the statistics are corrupt or of another shape.
    """
    apply_thread_setting()
    try:
        model = _load_policy(model_path)
        network = network_from_sb3(model.policy)
    except Exception as exc:
        raise ValueError(
            f"cannot load the model {str(model_path)!r}: {type(exc).__name__}: {exc}"
        ) from None
    dim = meta.input_dim
    obs_shape = getattr(model.observation_space, "shape", None)
    act_shape = getattr(model.action_space, "shape", None)
    if obs_shape != (dim,) or act_shape != (2,):
        raise ValueError(
            f"{str(model_path)!r}: the model takes observations {obs_shape} and actions "
            f"{act_shape}; this env's agent needs ({dim},) and (2,)"
        )
    mean = var = None
    if meta.norm_obs:
        mean, var = _read_obs_stats(vecnorm_path, dim)
    return network, mean, var


def export_network(path: str | Path) -> Path:
    """Write ``policy.npz`` into an agent folder that lacks it (read through SB3 and torch).

    Args:
        path: An agent folder (see :func:`agents.policy.agent.load`).

    Returns:
        The path of the written file (written atomically).

    Raises:
        FileNotFoundError: If the folder's model or agent file is missing.
        ValueError: If a file is corrupt or describes another kind of agent.
    """
    model_path, vecnorm_path, meta_path, network_path = agent_files(Path(path))
    for p in (model_path, meta_path):
        if not p.is_file():
            raise FileNotFoundError(f"agent file not found: {str(p)!r}")
    meta = read_agent_file(meta_path)
    network, mean, var = read_sb3_folder(model_path, vecnorm_path, meta)
    aio.atomic_write_bytes(network_path, network_bytes(network, mean, var))
    return network_path


__all__ = [
    "actor_critic_network",
    "apply_thread_setting",
    "export_network",
    "network_from_sb3",
    "sac_network",
    "td3_network",
]
