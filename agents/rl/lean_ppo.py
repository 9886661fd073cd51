"""PPO with a lean update: stable-baselines3's algorithm with less work per minibatch.

The project trains SB3's ``MlpPolicy``: separate actor and critic MLPs on the flat observation
and a diagonal Gaussian whose log-std does not depend on the observation. For networks this
small, most of the time of SB3's update goes to bookkeeping around the arithmetic: a
``torch.distributions.Normal`` built (and its arguments checked) for every forward pass, a fresh
tensor copy of every minibatch, a ``.item()`` per logged loss, autograd's graph of a few dozen
small operations, and Adam's loop over the parameter tensors one by one. :class:`LeanPPO`
computes the same update without them:

* the gradient of PPO's loss written out (:func:`ppo_gradients`): the MLPs' backward pass by
  hand, the Gaussian's log-density and entropy in closed form;
* the minibatches cut from one tensor built once per update, in the order of SB3's rollout
  buffer (one ``np.random.permutation`` per epoch from NumPy's global RNG, as SB3 draws it);
* the gradients in one flat buffer on the policy's device (the norm clipped in one operation),
  Adam run as one fused kernel where this torch has one for the device
  (:func:`fused_adam_available`; torch's CPU kernel arrived in 2.4), and the losses logged once
  per update.

The loss, the advantage normalization, the clipping of ratio, value and gradient norm, the KL
early stop and the logged values are those of ``stable_baselines3.PPO.train``; the CAPS terms
of the config's ``caps`` (:mod:`agents.rl.caps`) are added to the loss with their gradient
written out too. gSDE (``use_sde``: SB3's state-dependent Gaussian, its variance
``(z²)(σ²)`` of the actor's last hidden layer ``z``, not differentiated through ``z``, with
``exp`` of the log-std, full or per feature) has its log-density and entropy written out in
the same way. :class:`LeanMlpPolicy` acts as SB3's policy does (the same draws of torch's
generator; during a rollout the actor and critic run as one fused network, equal to float32
rounding), with less overhead; a gSDE policy acts through SB3's own code. A policy outside
:func:`lean_update_supported` (another activation than ``tanh``/``relu``, gSDE with
``use_expln`` or learned features, another distribution) runs SB3's own update
(:class:`~agents.rl.caps.RegularizedPPO`'s, with the CAPS terms). The models save and load as
SB3's ``PPO`` models.

The update reads a few of stable-baselines3's internals (:data:`SB3_INTERNALS`: the rollout
buffer's arrays, the progress of the schedules) and two of torch's aten ops. SB3 is bounded in
``pyproject.toml`` to the versions tested; where one of them is missing all the same
(:func:`missing_internal`), :class:`LeanPPO` says so in one warning
(:class:`LeanUpdateUnavailable`) and runs SB3's own update instead.

``benchmarks/lean_gradient.py`` times the written-out gradient against autograd and
``torch.func.grad`` of the same loss, eager and under ``torch.compile``. On the default
network (22 inputs, 64 x 64 tanh, minibatches of 256; torch 2.13, one CPU thread) autograd takes
2.1x and eager ``torch.func.grad`` 3.3x the written-out gradient's time; compiled, it takes
0.87-0.91x, but it compiles for 24 s on first use (4 s from inductor's cache) and needs a C++
compiler. A default run computes about 59 000 minibatch gradients, so the compiled one would save
about 4 s against that compile, and where no compiler is found its eager form would make the
update slower than stable-baselines3's: the written-out gradient is kept.
"""

from __future__ import annotations

import contextlib
import functools
import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar, Final

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.distributions import (
    DiagGaussianDistribution,
    StateDependentNoiseDistribution,
)
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
from stable_baselines3.common.utils import explained_variance
from torch import nn
from torch.nn import functional as F

from agents.policy.activations import ACTIVATIONS
from agents.rl.caps import CapsCoefficients, RegularizedPPO, successor_rows

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))

_ACTIVATIONS: tuple[type[nn.Module], ...] = (nn.Tanh, nn.ReLU)
"""Hidden-layer activations whose derivative :func:`ppo_gradients` writes out."""

_ELEMENTWISE: tuple[type[nn.Module], ...] = tuple(
    getattr(nn, a.torch_class) for a in ACTIVATIONS.values()
)
"""Activations that act on each feature alone (the actor and critic can share a tensor)."""


SB3_INTERNALS: Final = (
    ("rollout_buffer", "generator_ready"),
    ("rollout_buffer", "buffer_size"),
    ("rollout_buffer", "n_envs"),
    ("rollout_buffer", "observations"),
    ("rollout_buffer", "actions"),
    ("rollout_buffer", "values"),
    ("rollout_buffer", "log_probs"),
    ("rollout_buffer", "advantages"),
    ("rollout_buffer", "returns"),
    ("rollout_buffer", "episode_starts"),
    ("", "_current_progress_remaining"),
    ("", "_update_learning_rate"),
    ("", "_n_updates"),
)
"""What :meth:`LeanPPO.train` reads of stable-baselines3's ``PPO`` beyond its public API:
``(attribute of the model, attribute of that)`` (``""``: the model itself)."""

ATEN_OPS: Final = ("tanh_backward", "threshold_backward")
"""torch's aten ops the written-out backward pass calls."""


class LeanUpdateUnavailable(UserWarning):
    """The lean update needs an internal this stable-baselines3 or torch lacks: SB3's runs."""


def missing_internal(model: Any) -> str | None:
    """The first of :data:`SB3_INTERNALS` and :data:`ATEN_OPS` that ``model`` or torch lacks.

    ``None`` when the lean update has everything it reads.
    """
    for owner, name in SB3_INTERNALS:
        holder = getattr(model, owner, None) if owner else model
        if holder is None or not hasattr(holder, name):
            return f"{type(model).__name__}.{owner + '.' if owner else ''}{name}"
    for op in ATEN_OPS:
        if not hasattr(th.ops.aten, op):
            return f"torch.ops.aten.{op}"
    return None


@functools.cache
def fused_adam_available(device: str = "cpu") -> bool:
    """Whether this torch runs Adam as one fused kernel on ``device`` (CPU: torch >= 2.4)."""
    try:
        th.optim.Adam([th.zeros(1, device=device, requires_grad=True)], fused=True)
    except (RuntimeError, TypeError, ValueError):
        return False
    return True


def lean_policy_supported(policy: Any) -> bool:
    """Whether ``policy`` is an MLP actor-critic with a state-independent diagonal Gaussian."""
    return (
        _flat_mlp(policy)
        and not policy.use_sde
        and isinstance(policy.action_dist, DiagGaussianDistribution)
    )


def _sde_supported(policy: Any) -> bool:
    """A gSDE distribution whose log-density :func:`ppo_gradients` writes out."""
    dist = policy.action_dist
    return (
        isinstance(dist, StateDependentNoiseDistribution)
        and not dist.use_expln
        and not dist.learn_features
        and dist.bijector is None
    )


def _flat_mlp(policy: Any) -> bool:
    """An unsquashed MLP actor-critic on flat Box observations and actions."""
    if not isinstance(policy, ActorCriticPolicy) or policy.squash_output:
        return False
    space = policy.observation_space
    extractors = (
        [policy.features_extractor]
        if policy.share_features_extractor
        else [policy.pi_features_extractor, policy.vf_features_extractor]
    )
    return (
        isinstance(policy.mlp_extractor, MlpExtractor)
        and isinstance(space, spaces.Box)
        and len(space.shape) == 1
        and isinstance(policy.action_space, spaces.Box)
        and len(policy.action_space.shape) == 1
        and all(type(e) is FlattenExtractor for e in extractors)
    )


def lean_update_supported(policy: Any) -> bool:
    """Whether :func:`ppo_gradients` covers ``policy``.

    That is a policy :func:`lean_policy_supported` accepts, or the same with gSDE (``exp`` of
    the log-std, not learning the features), whose hidden layers are ``Linear`` followed by
    ``Tanh`` or ``ReLU``, and which has no parameters besides theirs, the heads' and the
    log-std.
    """
    if not (lean_policy_supported(policy) or (_flat_mlp(policy) and _sde_supported(policy))):
        return False
    actor, critic = _networks(policy)
    layers = actor + critic
    if any(type(m) is not nn.Linear and type(m) not in _ACTIVATIONS for m in layers):
        return False
    covered = {id(t) for m in layers if type(m) is nn.Linear for t in (m.weight, m.bias)}
    covered.add(id(policy.log_std))
    return {id(t) for t in policy.parameters()} == covered


def _networks(policy: ActorCriticPolicy) -> tuple[list[nn.Module], list[nn.Module]]:
    """The actor's and the critic's layers, each ending in its linear head."""
    ext = policy.mlp_extractor
    return [*ext.policy_net, policy.action_net], [*ext.value_net, policy.value_net]


def _forward(x: th.Tensor, layers: list[nn.Module]) -> list[th.Tensor]:
    """The input and every layer's output."""
    outs = [x]
    for layer in layers:
        if type(layer) is nn.Linear:
            x = th.addmm(layer.bias, x, layer.weight.t())
        elif type(layer) is nn.Tanh:
            x = th.tanh(x)
        elif type(layer) is nn.ReLU:
            x = th.relu(x)
        else:
            x = layer(x)
        outs.append(x)
    return outs


def _backward(
    grad: th.Tensor, layers: list[nn.Module], outs: list[th.Tensor], grads: dict[int, th.Tensor]
) -> None:
    """Write the gradient of the loss with respect to each layer's parameters into ``grads``.

    ``grad`` is the gradient at the last output; ``grads`` maps ``id(parameter)`` to the tensor
    that receives its gradient.
    """
    for i in range(len(layers) - 1, -1, -1):
        layer, out = layers[i], outs[i + 1]
        if type(layer) is nn.Linear:
            th.mm(grad.t(), outs[i], out=grads[id(layer.weight)])
            th.sum(grad, dim=0, out=grads[id(layer.bias)])
            if i > 0:
                grad = grad.mm(layer.weight)
        elif type(layer) is nn.Tanh:
            grad = th.ops.aten.tanh_backward(grad, out)
        else:  # nn.ReLU
            grad = th.ops.aten.threshold_backward(grad, out, 0.0)


def actor_critic(policy: ActorCriticPolicy, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The action mean ``(batch, action_dim)`` and the value ``(batch, 1)`` of flat ``obs``."""
    actor, critic = _networks(policy)
    return _forward(obs, actor)[-1], _forward(obs, critic)[-1]


def gaussian_log_prob(actions: th.Tensor, mean: th.Tensor, log_std: th.Tensor) -> th.Tensor:
    """Log-density of ``actions`` under N(mean, exp(log_std)^2), summed over action dims."""
    diff = actions - mean
    return _log_prob(diff * diff, log_std)


def _log_prob(squared_error: th.Tensor, log_std: th.Tensor) -> th.Tensor:
    inv_var = th.exp(-2 * log_std)
    return -0.5 * squared_error.mv(inv_var) - (log_std.sum() + len(log_std) * _LOG_SQRT_2PI)


def gaussian_entropy(log_std: th.Tensor) -> th.Tensor:
    """Entropy of the diagonal Gaussian with ``log_std`` (the same for every observation)."""
    return (0.5 + 0.5 * math.log(2 * math.pi) + log_std).sum()


class LeanMlpPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` with closed-form Gaussian math and Adam's fused kernel.

    Same networks, initialization, constructor and saved parameters as ``ActorCriticPolicy``;
    ``forward``, ``evaluate_actions`` and ``predict_values`` give the same results with less
    overhead (the parent's code runs for anything :func:`lean_policy_supported` rejects).
    Adam runs fused where this torch has the kernel (:func:`fused_adam_available`; the policy
    is built on the CPU), unless ``optimizer_kwargs`` say otherwise.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if kwargs.get("optimizer_class", th.optim.Adam) is th.optim.Adam:
            given = kwargs.get("optimizer_kwargs")
            # SB3's default for Adam is eps=1e-5 when no optimizer keywords are given.
            opt = {"eps": 1e-5} if given is None else dict(given)
            if fused_adam_available():
                opt.setdefault("fused", True)
            kwargs["optimizer_kwargs"] = opt
        super().__init__(*args, **kwargs)
        self._lean = lean_policy_supported(self)
        self._fused: list[tuple[th.Tensor, th.Tensor, nn.Module | None]] | None = None

    @contextlib.contextmanager
    def fixed_weights(self) -> Iterator[None]:
        """While the weights do not change (a rollout), act with one fused actor-critic network.

        The actor's and the critic's layers are joined once (the first layers stacked, the
        others block-diagonal), so each step runs one chain of products instead of two. The
        results equal the separate networks' to float32 rounding.
        """
        self._fused = _fused_layers(self) if self._lean else None
        try:
            yield
        finally:
            self._fused = None

    def _actor_critic(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        if self._fused is None:
            return actor_critic(self, obs)
        x = obs
        for weight, bias, activation in self._fused:
            x = F.linear(x, weight, bias)
            if activation is not None:
                x = activation(x)
        d = self.action_space.shape[0]  # type: ignore[index]
        return x[:, :d], x[:, d:]

    def forward(
        self, obs: th.Tensor, deterministic: bool = False
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Action, value and log-probability of the action (see ``ActorCriticPolicy``)."""
        if not self._lean:
            return super().forward(obs, deterministic)
        mean, values = self._actor_critic(obs.float())
        if deterministic:
            actions = mean
        else:  # torch's Normal.rsample: loc + (standard normal draw) * scale
            actions = mean + th.empty_like(mean).normal_() * self.log_std.exp()
        log_prob = gaussian_log_prob(actions, mean, self.log_std)
        return actions.reshape((-1, *self.action_space.shape)), values, log_prob  # type: ignore[misc]

    def evaluate_actions(
        self, obs: Any, actions: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """Value, log-probability and entropy of ``actions`` (see ``ActorCriticPolicy``)."""
        if not self._lean:
            return super().evaluate_actions(obs, actions)
        mean, values = actor_critic(self, obs.float())
        log_prob = gaussian_log_prob(actions, mean, self.log_std)
        return values, log_prob, gaussian_entropy(self.log_std).expand(len(mean))

    def predict_values(self, obs: Any) -> th.Tensor:
        """The critic's value of ``obs``, ``(batch, 1)``."""
        if not self._lean:
            return super().predict_values(obs)
        if self._fused is not None:
            return self._actor_critic(obs.float())[1]
        return _forward(obs.float(), _networks(self)[1])[-1]


def _fused_layers(
    policy: ActorCriticPolicy,
) -> list[tuple[th.Tensor, th.Tensor, nn.Module | None]] | None:
    """The actor and critic as one network ``[(weight, bias, activation after), ...]``.

    ``None`` unless both have the same depth and the same elementwise activations.
    """
    actor, critic = _networks(policy)
    if len(actor) != len(critic):
        return None
    layers: list[tuple[th.Tensor, th.Tensor, nn.Module | None]] = []
    with th.no_grad():
        for a, c in zip(actor, critic, strict=True):
            if type(a) is nn.Linear and type(c) is nn.Linear:
                first = not layers
                w = th.cat([a.weight, c.weight]) if first else th.block_diag(a.weight, c.weight)
                layers.append((w, th.cat([a.bias, c.bias]), None))
            elif type(a) in _ELEMENTWISE and repr(a) == repr(c) and layers:
                w, b, _ = layers[-1]
                layers[-1] = (w, b, a)
            else:
                return None
    return layers


class LeanPPO(RegularizedPPO):
    """stable-baselines3's ``PPO`` with the lean update of this module.

    ``"MlpPolicy"`` means :class:`LeanMlpPolicy`. The constructor (plus ``caps``, the CAPS
    terms: :class:`~agents.rl.caps.RegularizedPPO`), ``learn``, ``save`` and ``load`` are
    SB3's; ``train`` (one update on the filled rollout buffer) minimizes the loss of
    ``PPO.train`` and the CAPS terms with its gradient written out (:func:`ppo_gradients`)
    where :func:`lean_update_supported` holds, and runs SB3's own update otherwise
    (:meth:`RegularizedPPO.train <agents.rl.caps.RegularizedPPO.train>`), or where this
    stable-baselines3 lacks an internal the lean update reads (:func:`missing_internal`: then
    with one :class:`LeanUpdateUnavailable` warning).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        **PPO.policy_aliases,
        "MlpPolicy": LeanMlpPolicy,
    }
    _lean_missing: str | None

    def collect_rollouts(self, *args: Any, **kwargs: Any) -> bool:
        """SB3's rollout, acting with :meth:`LeanMlpPolicy.fixed_weights` where available."""
        fixed = getattr(self.policy, "fixed_weights", None)
        if fixed is None:
            return super().collect_rollouts(*args, **kwargs)
        with fixed():
            return super().collect_rollouts(*args, **kwargs)

    def train(self) -> None:
        """Update the policy on the rollout buffer (the update of ``stable_baselines3.PPO``)."""
        policy = self.policy
        if not (lean_update_supported(policy) and self._lean_update_available()):
            super().train()
            return
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        progress = self._current_progress_remaining
        coefs = LossCoefficients(
            clip_range=self.clip_range(progress),  # type: ignore[operator]
            clip_range_vf=(
                None if self.clip_range_vf is None else self.clip_range_vf(progress)  # type: ignore[operator]
            ),
            ent_coef=float(self.ent_coef),
            vf_coef=float(self.vf_coef),
            normalize_advantage=self.normalize_advantage,
        )
        data = flat_rollout(self.rollout_buffer).to(self.device)
        n = len(data)
        caps = self.caps if self.caps is not None and self.caps.enabled else None
        pairs = None
        if caps is not None:
            successor, valid = successor_rows(self.rollout_buffer.episode_starts)
            pairs = (th.from_numpy(successor).to(data.device), th.from_numpy(valid).to(data.device))
        d_obs = policy.observation_space.shape[0]  # type: ignore[index]
        flat_grad, grads = GradientBuffer.of(policy)
        stats: list[th.Tensor] = []
        approx_kl: list[th.Tensor] = []
        continue_training = True
        with th.no_grad():
            for epoch in range(self.n_epochs):
                approx_kl = []
                # SB3's rollout buffer draws from NumPy's global RNG, which SB3 seeds: so do we.
                order = th.from_numpy(np.random.permutation(n)).to(data.device)  # noqa: NPY002
                for start in range(0, n, self.batch_size):
                    rows = order[start : start + self.batch_size]
                    batch = Minibatch.of(data[rows], policy)
                    terms = None
                    if caps is not None and pairs is not None:
                        obs = batch.observations
                        terms = CapsBatch(
                            next_observations=data[pairs[0][rows], :d_obs],
                            next_valid=pairs[1][rows],
                            noisy_observations=obs + th.randn_like(obs) * caps.sigma,
                            coefficients=caps,
                        )
                    step = ppo_gradients(policy, batch, coefs, grads, terms)
                    stats.append(step)
                    approx_kl.append(step[4])
                    if self.target_kl is not None and step[4].item() > 1.5 * self.target_kl:
                        continue_training = False
                        if self.verbose >= 1:
                            print(
                                f"Early stopping at step {epoch} due to reaching max kl: "
                                f"{step[4].item():.2f}"
                            )
                        break
                    # clip_grad_norm_ over all parameters, on the one buffer that holds them
                    norm = flat_grad.norm()
                    flat_grad.mul_(th.clamp(self.max_grad_norm / (norm + 1e-6), max=1.0))
                    policy.optimizer.step()
                self._n_updates += 1
                if not continue_training:
                    break
        for p in policy.parameters():
            p.grad = None
        self._log_update(stats, approx_kl, coefs, caps is not None)

    def _lean_update_available(self) -> bool:
        """Whether SB3 and torch have what the lean update reads (checked, and warned, once)."""
        if not hasattr(self, "_lean_missing"):
            missing = self._lean_missing = missing_internal(self)
            if missing is not None:
                warnings.warn(
                    f"the lean PPO update reads {missing}, which this stable-baselines3 or torch "
                    "lacks; training runs stable-baselines3's own update",
                    LeanUpdateUnavailable,
                    stacklevel=3,
                )
        return self._lean_missing is None

    def _excluded_save_params(self) -> list[str]:
        """SB3's, and the check of the internals (a loaded model checks its own SB3 again)."""
        return [*super()._excluded_save_params(), "_lean_missing"]

    def _log_update(
        self,
        stats: list[th.Tensor],
        approx_kl: list[th.Tensor],
        coefs: LossCoefficients,
        caps: bool = False,
    ) -> None:
        """Record what ``PPO.train`` records, from the per-minibatch ``stats``."""
        buf = self.rollout_buffer
        table = th.stack(stats).cpu().numpy().astype(np.float64)
        pg, value, entropy, clipped = table[:, :4].mean(axis=0)
        log = self.logger.record
        log("train/entropy_loss", entropy)
        log("train/policy_gradient_loss", pg)
        log("train/value_loss", value)
        log("train/approx_kl", np.mean([float(k) for k in approx_kl]))
        log("train/clip_fraction", clipped)
        log("train/loss", table[-1, 5])
        log(
            "train/explained_variance",
            explained_variance(buf.values.flatten(), buf.returns.flatten()),
        )
        log("train/std", th.exp(self.policy.log_std).mean().item())
        log("train/n_updates", self._n_updates, exclude="tensorboard")
        log("train/clip_range", coefs.clip_range)
        if coefs.clip_range_vf is not None:
            log("train/clip_range_vf", coefs.clip_range_vf)
        if caps:
            log("train/caps_temporal", table[:, 6].mean())
            log("train/caps_spatial", table[:, 7].mean())


def ppo_class(update: str) -> type[RegularizedPPO]:
    """The PPO class of a config's ``ppo_update``.

    :class:`LeanPPO` for ``"lean"``; for ``"sb3"``, stable-baselines3's ``PPO`` with its own
    update (:class:`~agents.rl.caps.RegularizedPPO`: ``PPO`` itself unless the CAPS terms are
    on).
    """
    if update == "lean":
        return LeanPPO
    if update == "sb3":
        return RegularizedPPO
    raise ValueError(f"ppo_update must be 'lean' or 'sb3', got {update!r}")


@dataclass(frozen=True)
class LossCoefficients:
    """The settings of PPO's loss for one update (schedules evaluated at its progress)."""

    clip_range: float
    clip_range_vf: float | None
    ent_coef: float
    vf_coef: float
    normalize_advantage: bool


@dataclass(frozen=True)
class Minibatch:
    """One minibatch of the rollout: observations, actions and the rollout's estimates."""

    observations: th.Tensor
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor

    @classmethod
    def of(cls, rows: th.Tensor, policy: ActorCriticPolicy) -> Minibatch:
        """Split rows of :func:`flat_rollout` into their columns."""
        d_obs = policy.observation_space.shape[0]  # type: ignore[index]
        k = d_obs + policy.action_space.shape[0]  # type: ignore[index]
        return cls(
            rows[:, :d_obs],
            rows[:, d_obs:k],
            rows[:, k],
            rows[:, k + 1],
            rows[:, k + 2],
            rows[:, k + 3],
        )


class GradientBuffer:
    """One flat tensor that holds every parameter's gradient (the parameters' ``.grad``)."""

    @staticmethod
    def of(policy: ActorCriticPolicy) -> tuple[th.Tensor, dict[int, th.Tensor]]:
        """The flat buffer, and ``id(parameter)`` -> its ``.grad``, a view into the buffer.

        The buffer is on the parameters' device, with their dtype.
        """
        params = list(policy.parameters())
        flat = th.zeros(
            sum(p.numel() for p in params), dtype=params[0].dtype, device=params[0].device
        )
        grads: dict[int, th.Tensor] = {}
        offset = 0
        for p in params:
            p.grad = flat[offset : offset + p.numel()].view_as(p)
            grads[id(p)] = p.grad
            offset += p.numel()
        return flat, grads


def flat_rollout(buf: Any) -> th.Tensor:
    """The rollout buffer as one ``(n, columns)`` float32 tensor, rows in the buffer's order.

    Row ``k`` is step ``k % n_steps`` of arm ``k // n_steps`` (the order SB3's buffer flattens
    to); the columns are observation, action, value, log-probability, advantage and return.
    """
    n = buf.buffer_size * buf.n_envs
    parts = []
    columns = (buf.observations, buf.actions, buf.values, buf.log_probs, buf.advantages)
    for a in (*columns, buf.returns):
        flat = a if buf.generator_ready else a.swapaxes(0, 1)
        parts.append(np.asarray(flat, dtype=np.float32).reshape(n, -1))
    return th.from_numpy(np.concatenate(parts, axis=1))


@dataclass(frozen=True)
class CapsBatch:
    """What the CAPS terms need of one minibatch (:mod:`agents.rl.caps`).

    Attributes:
        next_observations: Each row's successor observation (any row where it has none).
        next_valid: ``(b,)`` bool: the row has a successor.
        noisy_observations: The perturbed observations ``s̃``.
        coefficients: The terms' weights.
    """

    next_observations: th.Tensor
    next_valid: th.Tensor
    noisy_observations: th.Tensor
    coefficients: CapsCoefficients


def _caps_gradients(
    means: th.Tensor, b: int, caps: CapsBatch
) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """Gradients of ``λ_T L_T + λ_S L_S`` at the stacked means ``[μ(s); μ(s'); μ(s̃)]``.

    Returns:
        The gradient ``(3b, action_dim)``, ``L_T`` and ``L_S``. Where a distance is 0 its
        gradient is 0 (the subgradient autograd takes).
    """
    mean, nxt, noisy = means[:b], means[b : 2 * b], means[2 * b :]
    c = caps.coefficients
    w = caps.next_valid.to(mean.dtype)
    n_valid = w.sum().clamp_min(1)
    d_t, d_s = mean - nxt, mean - noisy
    n_t, n_s = th.linalg.vector_norm(d_t, dim=1), th.linalg.vector_norm(d_s, dim=1)
    temporal = (n_t * w).sum() / n_valid
    spatial = n_s.mean()
    inv_t = th.where(n_t > 0, 1.0 / n_t, th.zeros_like(n_t))
    inv_s = th.where(n_s > 0, 1.0 / n_s, th.zeros_like(n_s))
    g_t = d_t * (inv_t * w * (c.temporal / n_valid))[:, None]
    g_s = d_s * (inv_s * (c.spatial / b))[:, None]
    return th.cat([g_t + g_s, -g_t, -g_s]), temporal, spatial


def _sde_variance(policy: ActorCriticPolicy, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The per-row variance ``(z²)(σ²) + ε`` of gSDE, and ``σ²`` as (features, actions)."""
    dist = policy.action_dist
    std = th.exp(policy.log_std)
    if not dist.full_std:  # type: ignore[attr-defined]
        std = std.expand(latent.shape[1], policy.action_space.shape[0])  # type: ignore[index]
    std2 = std * std
    return (latent * latent).mm(std2) + dist.epsilon, std2  # type: ignore[attr-defined]


def ppo_gradients(
    policy: ActorCriticPolicy,
    batch: Minibatch,
    coefs: LossCoefficients,
    grads: dict[int, th.Tensor],
    caps: CapsBatch | None = None,
) -> th.Tensor:
    """Write the gradient of PPO's loss on ``batch`` into ``grads`` (``id(parameter)`` -> tensor).

    The loss is that of ``stable_baselines3.PPO.train``: the clipped surrogate of the
    probability ratio on the (per-minibatch normalized) advantage, plus ``vf_coef`` times the
    mean squared error of the (optionally clipped) value, minus ``ent_coef`` times the
    Gaussian's entropy; plus, with ``caps``, ``λ_T L_T + λ_S L_S``
    (:func:`agents.rl.caps.caps_terms`). Where the surrogate's two terms are equal (the ratio
    inside the clip range), the gradient is the unclipped term's, as autograd gives it. The
    Gaussian is SB3's diagonal one or its gSDE distribution (:func:`lean_update_supported`).

    Returns:
        ``[policy loss, value loss, entropy loss, clip fraction, approximate KL, loss, L_T,
        L_S]`` (``loss`` without the CAPS terms, as SB3 logs it; ``L_T``, ``L_S`` 0 without
        ``caps``).
    """
    actor, critic = _networks(policy)
    obs, b = batch.observations, len(batch.observations)
    if caps is None:
        pi_outs = _forward(obs, actor)
    else:
        stacked = th.cat([obs, caps.next_observations, caps.noisy_observations])
        pi_outs = _forward(stacked, actor)
    vf_outs = _forward(obs, critic)
    mean, values = pi_outs[-1][:b], vf_outs[-1][:, 0]
    log_std = policy.log_std
    sde = policy.use_sde
    diff = batch.actions - mean
    squared = diff * diff
    if sde:
        latent = pi_outs[-2][:b]
        var, std2 = _sde_variance(policy, latent)
        log_var = th.log(var)
        log_prob = (-0.5 * (squared / var + log_var)).sum(dim=1) - diff.shape[1] * _LOG_SQRT_2PI
        entropy = (0.5 + 0.5 * math.log(2 * math.pi) + 0.5 * log_var).sum(dim=1)
        entropy_loss = -entropy.mean()
    else:
        inv_var = th.exp(-2 * log_std)
        log_prob = _log_prob(squared, log_std)
        entropy_loss = -gaussian_entropy(log_std)
    adv = batch.advantages
    if coefs.normalize_advantage and b > 1:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    log_ratio = log_prob - batch.old_log_prob
    ratio = log_ratio.exp()
    eps = coefs.clip_range
    surrogate = adv * ratio
    clipped = adv * ratio.clamp(1 - eps, 1 + eps)
    active = surrogate <= clipped  # the unclipped term is the minimum (or both are equal)
    policy_loss = -th.minimum(surrogate, clipped).mean()
    g_log_prob = (surrogate * active) * (-1.0 / b)  # d surrogate / d log_prob = surrogate
    if sde:
        # d log_prob / d var = (diff² / var - 1) / (2 var); d entropy / d var = 1 / (2 var)
        half_inv = 0.5 / var
        g_var = g_log_prob[:, None] * (squared / var - 1) * half_inv
        g_var = g_var - (coefs.ent_coef / b) * half_inv
        g_mean = g_log_prob[:, None] * diff / var
        g_log_std = 2 * std2 * (latent * latent).t().mm(g_var)  # d var / d log σ = 2 z² σ²
        if not policy.action_dist.full_std:  # type: ignore[attr-defined]
            g_log_std = g_log_std.sum(dim=1, keepdim=True)
    else:
        g_mean = (g_log_prob[:, None] * diff) * inv_var
        g_log_std = inv_var * squared.t().mv(g_log_prob) - g_log_prob.sum() - coefs.ent_coef
    if coefs.clip_range_vf is None:
        err = values - batch.returns
        g_values = err * (2 * coefs.vf_coef / b)
    else:
        c = coefs.clip_range_vf
        delta = values - batch.old_values
        err = batch.old_values + delta.clamp(-c, c) - batch.returns
        g_values = err * ((delta >= -c) & (delta <= c)) * (2 * coefs.vf_coef / b)
    value_loss = (err * err).mean()
    temporal = spatial = th.zeros((), dtype=mean.dtype, device=mean.device)
    if caps is not None:
        g_caps, temporal, spatial = _caps_gradients(pi_outs[-1], b, caps)
        g_caps[:b] += g_mean
        g_mean = g_caps
    _backward(g_mean, actor, pi_outs, grads)
    _backward(g_values[:, None], critic, vf_outs, grads)
    grads[id(log_std)].copy_(g_log_std)
    return th.stack(
        [
            policy_loss,
            value_loss,
            entropy_loss,
            ((ratio - 1).abs() > eps).float().mean(),
            ((ratio - 1) - log_ratio).mean(),
            policy_loss + coefs.ent_coef * entropy_loss + coefs.vf_coef * value_loss,
            temporal,
            spatial,
        ]
    )


__all__ = [
    "ATEN_OPS",
    "SB3_INTERNALS",
    "CapsBatch",
    "GradientBuffer",
    "LeanMlpPolicy",
    "LeanPPO",
    "LeanUpdateUnavailable",
    "LossCoefficients",
    "Minibatch",
    "actor_critic",
    "flat_rollout",
    "fused_adam_available",
    "gaussian_entropy",
    "gaussian_log_prob",
    "lean_policy_supported",
    "lean_update_supported",
    "missing_internal",
    "ppo_class",
    "ppo_gradients",
]
