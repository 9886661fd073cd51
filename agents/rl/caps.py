"""CAPS: the temporal and spatial smoothness terms of the policy mean in PPO's loss.

Mysore et al. (ICRA 2021, "Regularizing Action Policies for Smooth Control with Reinforcement
Learning") add to the policy's loss, for the policy mean ``μ``,

* ``λ_T L_T``, ``L_T = mean ‖μ(s_t) - μ(s_{t+1})‖₂`` over consecutive states of one episode, and
* ``λ_S L_S``, ``L_S = mean ‖μ(s) - μ(s̃)‖₂`` with ``s̃ ~ N(s, σ² I)``.

Here the states are the minibatch's rows of the rollout; the successor of a row is the same
arm's next row, where it lies in the rollout and in the same episode (:func:`successor_rows`);
``s̃`` is drawn per row and minibatch from torch's generator. :func:`caps_terms` is the
definition in autograd. Two updates minimize the regularized loss:

* the lean update (:mod:`agents.rl.lean_ppo`), with the terms' gradient written out;
* stable-baselines3's own ``PPO.train``, unchanged, in :class:`RegularizedPPO`: while it runs,
  the policy's ``evaluate_actions`` adds the terms to the graph of the log-probabilities
  (:class:`_AddToLoss`: the value passes unchanged, the backward pass also differentiates the
  terms), so ``loss.backward()`` computes the gradient of the regularized loss and SB3's
  gradient clipping and Adam step act on it. The minibatch's rows come from the rollout
  buffer (:class:`IndexedRolloutBuffer` remembers them).

:class:`CapsCoefficients` (from the config's ``caps`` section) is saved with the model.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import ActorCriticPolicy


@dataclass(frozen=True)
class CapsCoefficients:
    """The CAPS terms' weights and the spatial perturbation (the config's ``caps``).

    Attributes:
        temporal: ``λ_T`` >= 0.
        spatial: ``λ_S`` >= 0.
        sigma: ``σ`` > 0 of ``s̃ ~ N(s, σ² I)`` (in the policy's normalized inputs).
    """

    temporal: float
    spatial: float
    sigma: float

    def __post_init__(self) -> None:
        """Check the ranges."""
        if not (self.temporal >= 0 and self.spatial >= 0 and self.sigma > 0):
            raise ValueError(
                f"CAPS needs temporal >= 0, spatial >= 0 and sigma > 0, got {self.temporal}, "
                f"{self.spatial}, {self.sigma}"
            )

    @property
    def enabled(self) -> bool:
        """Whether either term is on."""
        return self.temporal > 0 or self.spatial > 0


def successor_rows(episode_starts: NDArray[Any]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Each flat rollout row's successor and whether it has one.

    Row ``k`` of a flat rollout is step ``k % n_steps`` of arm ``k // n_steps`` (the order in
    which stable-baselines3's buffer flattens, and :func:`agents.rl.lean_ppo.flat_rollout`).
    Its successor is row ``k + 1``, the same arm's next step; it counts where that step is in
    the rollout and does not start an episode.

    Args:
        episode_starts: The buffer's ``(n_steps, n_envs)`` episode starts (1: the step's
            observation is the first of an episode).

    Returns:
        ``(successor, valid)``, both of length ``n_steps * n_envs``; ``successor[k] = k`` where
        ``valid[k]`` is false.
    """
    starts = np.asarray(episode_starts).reshape(episode_starts.shape[0], -1)
    n_steps, n_envs = starts.shape
    k = np.arange(n_steps * n_envs)
    inside = (k % n_steps) < n_steps - 1
    successor = np.where(inside, k + 1, k)
    starts_by_row = starts.T.reshape(-1) != 0
    return successor.astype(np.int64), inside & ~starts_by_row[successor]


def policy_mean(policy: ActorCriticPolicy, obs: th.Tensor) -> th.Tensor:
    """The mean action ``μ(obs)`` of an SB3 actor-critic (the network's output), in autograd."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    if not isinstance(features, th.Tensor):
        raise TypeError("CAPS needs a policy whose features extractor returns one tensor")
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def caps_terms(
    mean: th.Tensor,
    next_mean: th.Tensor,
    valid: th.Tensor,
    noisy_mean: th.Tensor,
) -> tuple[th.Tensor, th.Tensor]:
    """``(L_T, L_S)`` for a minibatch: the definition of :mod:`agents.rl.caps`.

    Args:
        mean: ``μ(s)`` of the minibatch's states, ``(b, action_dim)``.
        next_mean: ``μ`` of each state's successor (any value where ``valid`` is false).
        valid: ``(b,)`` bool: the state has a successor.
        noisy_mean: ``μ(s̃)`` of the perturbed states.

    Returns:
        The mean distance to the successors' means (over the valid rows; 0 if none) and the
        mean distance to the perturbed states' means.
    """
    w = valid.to(mean.dtype)
    temporal = (th.linalg.vector_norm(mean - next_mean, dim=1) * w).sum() / w.sum().clamp_min(1)
    spatial = th.linalg.vector_norm(mean - noisy_mean, dim=1).mean()
    return temporal, spatial


class _AddToLoss(th.autograd.Function):
    """``x`` unchanged forward; backward also sends gradient 1 into the scalar ``penalty``.

    A loss computed from ``x`` then has the gradient of ``loss + penalty``.
    """

    @staticmethod
    def forward(ctx: Any, x: th.Tensor, penalty: th.Tensor) -> th.Tensor:
        ctx.save_for_backward(penalty)
        return x.clone()

    @staticmethod
    def backward(ctx: Any, *grads: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        (penalty,) = ctx.saved_tensors
        return grads[0], th.ones_like(penalty)


class IndexedRolloutBuffer(RolloutBuffer):
    """stable-baselines3's ``RolloutBuffer`` that remembers the rows of its last minibatch."""

    last_indices: NDArray[np.int64] | None = None

    def _get_samples(self, batch_inds: NDArray[Any], env: Any = None) -> Any:
        self.last_indices = np.asarray(batch_inds, dtype=np.int64)
        return super()._get_samples(batch_inds, env)


class RegularizedPPO(PPO):
    """stable-baselines3's ``PPO``, its own update, with the CAPS terms in its loss.

    ``caps`` (:class:`CapsCoefficients`, or ``None``) is saved with the model. Without it, or
    with both weights 0, this is ``PPO`` itself; with it, the rollout buffer is an
    :class:`IndexedRolloutBuffer` and ``train`` runs ``PPO.train`` while ``evaluate_actions``
    carries the terms' gradient (see the module docstring). The terms' values are logged as
    ``train/caps_temporal`` and ``train/caps_spatial``.
    """

    caps: CapsCoefficients | None

    def __init__(self, *args: Any, caps: CapsCoefficients | None = None, **kwargs: Any) -> None:
        self.caps = caps
        if caps is not None and caps.enabled:
            kwargs.setdefault("rollout_buffer_class", IndexedRolloutBuffer)
        super().__init__(*args, **kwargs)

    def train(self) -> None:
        """``PPO.train``, with the CAPS terms added to its loss when they are on."""
        caps = self.caps
        if caps is None or not caps.enabled:
            super().train()
            return
        buffer = self.rollout_buffer
        if not isinstance(buffer, IndexedRolloutBuffer):
            raise TypeError(
                "the CAPS terms in stable-baselines3's update need its rollout buffer to be an "
                f"IndexedRolloutBuffer, got {type(buffer).__name__}"
            )
        successor, valid = successor_rows(buffer.episode_starts)
        values: list[tuple[float, float]] = []
        with _regularized(self.policy, buffer, successor, valid, caps, values):
            super().train()
        if values:
            temporal, spatial = np.mean(values, axis=0)
            self.logger.record("train/caps_temporal", float(temporal))
            self.logger.record("train/caps_spatial", float(spatial))


@contextlib.contextmanager
def _regularized(
    policy: ActorCriticPolicy,
    buffer: IndexedRolloutBuffer,
    successor: NDArray[np.int64],
    valid: NDArray[np.bool_],
    caps: CapsCoefficients,
    values: list[tuple[float, float]],
) -> Iterator[None]:
    """While SB3's update runs, ``policy.evaluate_actions`` carries the CAPS terms' gradient."""
    evaluate = policy.evaluate_actions

    def evaluate_actions(obs: th.Tensor, actions: th.Tensor) -> Any:
        value, log_prob, entropy = evaluate(obs, actions)
        rows = buffer.last_indices
        if rows is None:
            raise RuntimeError("the rollout buffer gave a minibatch without its rows")
        next_obs = th.as_tensor(buffer.observations[successor[rows]], device=obs.device)
        has_next = th.as_tensor(valid[rows], device=obs.device)
        noisy = obs + th.randn_like(obs) * caps.sigma
        temporal, spatial = caps_terms(
            policy_mean(policy, obs),
            policy_mean(policy, next_obs.float()),
            has_next,
            policy_mean(policy, noisy),
        )
        values.append((float(temporal.detach()), float(spatial.detach())))
        penalty = caps.temporal * temporal + caps.spatial * spatial
        return value, _AddToLoss.apply(log_prob, penalty), entropy

    policy.evaluate_actions = evaluate_actions  # type: ignore[method-assign, assignment]
    try:
        yield
    finally:
        del policy.evaluate_actions


__all__ = [
    "CapsCoefficients",
    "IndexedRolloutBuffer",
    "RegularizedPPO",
    "caps_terms",
    "policy_mean",
    "successor_rows",
]
