"""PPO experiment configs for ``TwoLinkArm-v0``: the YAML that ``two-link-arm train`` reads.

A config file has one top-level key, the env id, whose entries are the experiment settings plus
stable-baselines3's ``PPO`` keyword arguments **one to one**::

    TwoLinkArm-v0:
      n_envs: 16
      n_timesteps: 2.0e6
      policy: MlpPolicy
      scenario: random-targets          # base env settings (a built-in scenario or a YAML path)
      env_kwargs: {divergence_penalty: 1000.0}   # overrides on top of the scenario's env
      normalize: {norm_obs: true, norm_reward: true}
      features: {error_scales: [0.1, 0.02], velocity_scales: [1.0]}
      shaping: {precision_weight: 0.5, precision_scale: 0.05}
      eval: {freq: 100000, episodes: 20, seed: 1000000, scenario: random-targets}
      checkpoint_freq: 100000
      learning_rate: {kind: linear, start: 3.0e-4, end: 0.0}
      n_steps: 256
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -1.0}
      ppo_update: lean                  # or sb3: stable-baselines3's own PPO.train

This is the project's own format, not rl-baselines3-zoo's, although both are keyed by the env
id: ``scenario``, ``env_mixture``, ``features``, ``shaping``, ``eval``, ``checkpoint_freq`` and
``ppo_update`` are this trainer's keys, and schedules and ``policy_kwargs`` are structured data
(never strings passed to ``eval``). rl-zoo3 reads its own file, ``agents/configs/zoo/ppo.yml``
(:mod:`agents.rl.zoo`). Every key is checked and an unknown key is an error naming the file and
the key; numbers written as strings (PyYAML reads ``3e-4`` as a string) are rejected with a
hint. This module imports neither torch nor stable-baselines3; the
conversion to SB3 objects (:func:`sb3_kwargs`) imports torch lazily.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from two_link_env.observation import DQ, DQD, ERROR

ENV_ID: Final = "TwoLinkArm-v0"
ALGOS: Final = ("ppo",)

PPO_KWARGS: Final = (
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
"""Keyword arguments of ``stable_baselines3.PPO`` accepted in a config (one to one).

``policy_kwargs`` is handled separately (:data:`POLICY_KWARGS`); ``env``, ``seed``, ``device``,
``verbose`` and ``tensorboard_log`` are set by the trainer.
"""

SCHEDULE_KWARGS: Final = ("learning_rate", "clip_range", "clip_range_vf")
"""PPO arguments that accept a schedule (``{kind: linear, ...}`` or ``{kind: constant, ...}``)."""

POLICY_KWARGS: Final = (
    "net_arch",
    "activation_fn",
    "ortho_init",
    "log_std_init",
    "full_std",
    "use_expln",
    "squash_output",
    "share_features_extractor",
    "optimizer_kwargs",
)
"""Keys accepted in ``policy_kwargs`` (those of SB3's ``ActorCriticPolicy``)."""

ACTIVATIONS: Final = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
"""Activation names accepted by ``policy_kwargs.activation_fn`` (``torch.nn`` classes)."""

_TORCH_ACTIVATIONS: Final = {
    "tanh": "Tanh",
    "relu": "ReLU",
    "elu": "ELU",
    "leaky_relu": "LeakyReLU",
    "gelu": "GELU",
    "silu": "SiLU",
}

NORMALIZE_KEYS: Final = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon")
"""Keys of ``normalize`` (``VecNormalize`` arguments; its ``gamma`` is PPO's ``gamma``)."""


class ConfigError(ValueError):
    """An invalid experiment config; the message names the source and the key."""


# --------------------------------------------------------------------------- schedules


@dataclass(frozen=True, slots=True)
class Schedule:
    """A value that varies with SB3's ``progress_remaining`` (1 at the start, 0 at the end).

    ``kind="constant"`` returns ``start``; ``kind="linear"`` interpolates from ``start`` to
    ``end``. Instances are picklable (SB3 stores schedules in the model file).

    Attributes:
        kind: ``"constant"`` or ``"linear"``.
        start: Value at the start of training.
        end: Value at the end of training (``linear`` only).
    """

    kind: str
    start: float
    end: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("constant", "linear"):
            raise ConfigError(f"schedule kind must be 'constant' or 'linear', got {self.kind!r}")
        for name in ("start", "end"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"schedule {name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ConfigError(f"schedule {name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, float(value))

    def __call__(self, progress_remaining: float) -> float:
        """Value at ``progress_remaining`` in [0, 1]."""
        if self.kind == "constant":
            return self.start
        p = min(max(float(progress_remaining), 0.0), 1.0)
        return self.end + (self.start - self.end) * p

    def to_dict(self) -> dict[str, Any]:
        """Plain data (accepted back by :func:`parse_schedule`)."""
        if self.kind == "constant":
            return {"kind": "constant", "value": self.start}
        return {"kind": "linear", "start": self.start, "end": self.end}


def parse_schedule(value: Any, where: str) -> float | Schedule:
    """A number or a schedule mapping -> a float or a :class:`Schedule`.

    Accepted mappings: ``{kind: constant, value: x}`` and ``{kind: linear, start: x, end: y}``
    (``end`` defaults to 0).
    """
    if isinstance(value, Mapping):
        data = dict(value)
        kind = data.pop("kind", None)
        allowed = {"constant": {"value"}, "linear": {"start", "end"}}
        if kind not in allowed:
            raise ConfigError(
                f"{where}: a schedule needs kind 'constant' or 'linear', got {value!r}"
            )
        unknown = sorted(set(data) - allowed[kind])
        if unknown:
            raise ConfigError(
                f"{where}: unknown schedule key(s) {unknown}; allowed: {sorted(allowed[kind])}"
            )
        try:
            if kind == "constant":
                if "value" not in data:
                    raise ConfigError("a constant schedule needs 'value'")
                return Schedule("constant", _number(data["value"], where))
            if "start" not in data:
                raise ConfigError("a linear schedule needs 'start'")
            return Schedule(
                "linear",
                _number(data["start"], where),
                _number(data.get("end", 0.0), where),
            )
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return _number(value, where)


# --------------------------------------------------------------------------- sections


def _number(value: Any, where: str) -> float:
    if isinstance(value, str):
        raise ConfigError(
            f"{where}: expected a number, got the string {value!r} (YAML reads 3e-4 as a string; "
            "write 3.0e-4)"
        )
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value}")
    return float(value)


def _int(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, str):
        raise ConfigError(
            f"{where}: expected an integer >= {minimum}, got the string {value!r} (YAML reads "
            "1e6 as a string; write 1000000 or 1.0e+6)"
        )
    if isinstance(value, float) and value.is_integer():
        value = int(value)  # 2.0e6 in YAML
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{where}: expected an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ConfigError(f"{where}: expected an integer >= {minimum}, got {value}")
    return int(value)


def _bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where}: expected true or false, got {value!r}")
    return value


def _check_keys(data: Any, allowed: tuple[str, ...] | set[str], where: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {data!r}")
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return dict(data)


@dataclass(frozen=True, slots=True)
class NormalizeConfig:
    """``VecNormalize`` settings (its discount is PPO's ``gamma``).

    Attributes:
        norm_obs: Normalize observations with running mean/std.
        norm_reward: Scale rewards by the running std of the discounted return.
        clip_obs: Clip normalized observations to ``[-clip_obs, clip_obs]``.
        clip_reward: Clip normalized rewards.
        epsilon: Added to the variance before the square root.
    """

    norm_obs: bool = True
    norm_reward: bool = True
    clip_obs: float = 10.0
    clip_reward: float = 10.0
    epsilon: float = 1.0e-8

    @classmethod
    def from_dict(cls, data: Any, where: str) -> NormalizeConfig:
        """Validate a ``normalize`` mapping."""
        if isinstance(data, bool):  # ``normalize: true``: both on
            return cls(norm_obs=data, norm_reward=data)
        d = _check_keys(data, NORMALIZE_KEYS, where)
        kw: dict[str, Any] = {}
        for k in ("norm_obs", "norm_reward"):
            if k in d:
                kw[k] = _bool(d[k], f"{where}.{k}")
        for k in ("clip_obs", "clip_reward", "epsilon"):
            if k in d:
                kw[k] = _number(d[k], f"{where}.{k}")
                if kw[k] <= 0:
                    raise ConfigError(f"{where}.{k}: must be > 0, got {kw[k]}")
        return cls(**kw)


@dataclass(frozen=True, slots=True)
class FeatureConfig:
    """Extra observation features computed from the env's observation (policy input only).

    Normalized angle errors of 0.02 rad are tiny next to errors of several radians, so a policy
    sees them poorly; ``tanh(e / s)`` for a few scales ``s`` zooms in on the target.

    Attributes:
        error_scales: Scales (rad) of the ``tanh(e / s)`` features, two per scale.
        velocity_scales: Scales (rad/s) of the ``tanh((dq - dqd) / s)`` features.
    """

    error_scales: tuple[float, ...] = ()
    velocity_scales: tuple[float, ...] = ()

    @classmethod
    def from_dict(cls, data: Any, where: str) -> FeatureConfig:
        """Validate a ``features`` mapping."""
        d = _check_keys(data, ("error_scales", "velocity_scales"), where)
        kw = {}
        for k, v in d.items():
            if not isinstance(v, (list, tuple)):
                raise ConfigError(f"{where}.{k}: expected a list of scales > 0, got {v!r}")
            scales = tuple(_number(s, f"{where}.{k}") for s in v)
            if any(s <= 0 for s in scales):
                raise ConfigError(f"{where}.{k}: scales must be > 0, got {list(scales)}")
            kw[k] = scales
        return cls(**kw)

    @property
    def n_extra(self) -> int:
        """Number of features added to the env's observation."""
        return 2 * (len(self.error_scales) + len(self.velocity_scales))

    def apply(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Append the features to observations of shape ``(..., OBS_DIM)`` (float32)."""
        obs = np.asarray(obs, dtype=np.float32)
        if self.n_extra == 0:
            return obs
        e = obs[..., ERROR].astype(np.float64)
        de = (obs[..., DQ] - obs[..., DQD]).astype(np.float64)
        extra = [np.tanh(e / s) for s in self.error_scales]
        extra += [np.tanh(de / s) for s in self.velocity_scales]
        return np.concatenate([obs, *(x.astype(np.float32) for x in extra)], axis=-1)


@dataclass(frozen=True, slots=True)
class ShapingConfig:
    """Training-only reward shaping and action scaling (the env's reward is never changed).

    Attributes:
        precision_weight: Weight ``w`` of the bonus ``w * exp(-‖e‖ / precision_scale)`` added
            to the env's reward each step (0 disables it); rewards precision near the target.
        precision_scale: Scale (rad) of the bonus, > 0.
        action_scale: The policy's output in [-1, 1] is multiplied by this before it reaches
            the env (the agent applies the same factor at evaluation), in (0, 1].
        action_rate_weight: Weight ``w`` of the penalty ``-w * ‖a_t - a_{t-1}‖²`` on the change
            of the env action between steps (``a_{-1} = 0`` at each reset), >= 0; discourages
            torque chattering.
    """

    precision_weight: float = 0.0
    precision_scale: float = 0.05
    action_scale: float = 1.0
    action_rate_weight: float = 0.0

    @classmethod
    def from_dict(cls, data: Any, where: str) -> ShapingConfig:
        """Validate a ``shaping`` mapping."""
        keys = ("precision_weight", "precision_scale", "action_scale", "action_rate_weight")
        d = _check_keys(data, keys, where)
        kw = {k: _number(v, f"{where}.{k}") for k, v in d.items()}
        if kw.get("precision_weight", 0.0) < 0:
            raise ConfigError(f"{where}.precision_weight: must be >= 0")
        if kw.get("action_rate_weight", 0.0) < 0:
            raise ConfigError(f"{where}.action_rate_weight: must be >= 0")
        if kw.get("precision_scale", 1.0) <= 0:
            raise ConfigError(f"{where}.precision_scale: must be > 0")
        if not 0 < kw.get("action_scale", 1.0) <= 1:
            raise ConfigError(f"{where}.action_scale: must be in (0, 1]")
        return cls(**kw)

    def env_action(self, action: Any) -> NDArray[np.float64]:
        """The env action for policy output(s) ``(..., 2)``: clipped to [-1, 1], scaled."""
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * self.action_scale

    def shaped_reward(
        self,
        reward: Any,
        error: Any,
        action: NDArray[np.float64],
        prev_action: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The env's reward plus the precision bonus, minus the action-rate penalty.

        Works on one arm (``reward`` a number, the others ``(2,)``) or a batch (``reward``
        ``(n,)``, the others ``(n, 2)``).

        Args:
            reward: The env's reward(s) for the step.
            error: Tracking error ``e = q - qd`` (rad) of the post-step observation(s).
            action: The env action(s) of the step (:meth:`env_action`).
            prev_action: The env action(s) of the step before (zeros after a reset).

        Returns:
            The shaped reward(s), float64, of the shape of ``reward``.
        """
        out = np.asarray(reward, dtype=np.float64)
        if self.precision_weight > 0:
            e = np.asarray(error, dtype=np.float64)
            norm = np.sqrt(np.sum(e * e, axis=-1))
            out = out + self.precision_weight * np.exp(-norm / self.precision_scale)
        if self.action_rate_weight > 0:
            da = action - prev_action
            out = out - self.action_rate_weight * np.sum(da * da, axis=-1)
        return out


@dataclass(frozen=True, slots=True)
class EvalConfig:
    """Periodic evaluation during training (deterministic actions, fixed seeds).

    Attributes:
        freq: Evaluate every ``freq`` environment steps (0 disables evaluation).
        episodes: Episodes per evaluation; episode ``i`` is reset with ``seed + i``.
        seed: Base seed of the evaluation episodes (kept apart from the scenario's own seeds,
            which ``compare`` uses as the test set).
        scenario: Scenario name (or YAML path) evaluated.
        success_threshold: Success rate counted as competence (time-to-competence).
    """

    freq: int = 100_000
    episodes: int = 20
    seed: int = 1_000_000
    scenario: str = "random-targets"
    success_threshold: float = 0.9

    @classmethod
    def from_dict(cls, data: Any, where: str) -> EvalConfig:
        """Validate an ``eval`` mapping."""
        d = _check_keys(data, ("freq", "episodes", "seed", "scenario", "success_threshold"), where)
        kw: dict[str, Any] = {}
        if "freq" in d:
            kw["freq"] = _int(d["freq"], f"{where}.freq", 0)
        if "episodes" in d:
            kw["episodes"] = _int(d["episodes"], f"{where}.episodes", 1)
        if "seed" in d:
            kw["seed"] = _int(d["seed"], f"{where}.seed", 0)
        if "scenario" in d:
            if not isinstance(d["scenario"], str) or not d["scenario"]:
                raise ConfigError(f"{where}.scenario: expected a scenario name or path")
            kw["scenario"] = d["scenario"]
        if "success_threshold" in d:
            kw["success_threshold"] = _number(d["success_threshold"], f"{where}.success_threshold")
            if not 0 < kw["success_threshold"] <= 1:
                raise ConfigError(f"{where}.success_threshold: must be in (0, 1]")
        return cls(**kw)


def _policy_kwargs(data: Any, where: str) -> dict[str, Any]:
    d = _check_keys(data, POLICY_KWARGS, where)
    out: dict[str, Any] = {}
    for k, v in d.items():
        w = f"{where}.{k}"
        if k == "net_arch":
            out[k] = _net_arch(v, w)
        elif k == "activation_fn":
            if v not in ACTIVATIONS:
                raise ConfigError(f"{w}: expected one of {list(ACTIVATIONS)}, got {v!r}")
            out[k] = v
        elif k == "log_std_init":
            out[k] = _number(v, w)
        elif k == "optimizer_kwargs":
            opt = _check_keys(v, ("eps", "weight_decay", "betas", "amsgrad"), w)
            out[k] = {
                ok: (
                    [_number(b, f"{w}.betas") for b in ov]
                    if ok == "betas"
                    else _bool(ov, f"{w}.{ok}")
                    if ok == "amsgrad"
                    else _number(ov, f"{w}.{ok}")
                )
                for ok, ov in opt.items()
            }
        else:
            out[k] = _bool(v, w)
    return out


def _layers(value: Any, where: str) -> list[int]:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{where}: expected a list of layer sizes, got {value!r}")
    return [_int(n, where, 1) for n in value]


def _net_arch(value: Any, where: str) -> list[int] | dict[str, list[int]]:
    if isinstance(value, Mapping):
        d = _check_keys(value, ("pi", "vf"), where)
        return {k: _layers(v, f"{where}.{k}") for k, v in d.items()}
    return _layers(value, where)


def _ppo_kwargs(data: dict[str, Any], where: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    ints = {"n_steps": 1, "batch_size": 1, "n_epochs": 1, "stats_window_size": 1}
    bools = {"normalize_advantage", "use_sde"}
    for k, v in data.items():
        w = f"{where}.{k}"
        if k in SCHEDULE_KWARGS:
            if k == "clip_range_vf" and v is None:
                out[k] = None
                continue
            s = parse_schedule(v, w)
            out[k] = s.to_dict() if isinstance(s, Schedule) else s
        elif k in ints:
            out[k] = _int(v, w, ints[k])
        elif k in bools:
            out[k] = _bool(v, w)
        elif k == "sde_sample_freq":
            out[k] = _int(v, w, -1)
        elif k == "target_kl":
            out[k] = None if v is None else _number(v, w)
        else:
            out[k] = _number(v, w)
    for k in ("gamma", "gae_lambda"):
        if k in out and not 0 < out[k] <= 1:
            raise ConfigError(f"{where}.{k}: must be in (0, 1], got {out[k]}")
    return out


MIXTURE_GROUP_KEYS: Final = ("name", "n_envs", "scenario", "env_kwargs")
"""Keys of one ``env_mixture`` group."""


@dataclass(frozen=True, slots=True)
class MixtureGroup:
    """One group of training arms of a task mixture (``env_mixture``).

    The group's env is its ``scenario`` (default: the experiment's ``scenario``), then the
    experiment's ``env_kwargs``, then the group's own ``env_kwargs`` on top (key by key).

    Attributes:
        n_envs: Number of arms of this group, >= 1.
        name: A label (run card, logs); default ``group<i>``.
        scenario: Scenario name or YAML path of the group's base env (``None``: the
            experiment's ``scenario``).
        env_kwargs: Env keywords (scenario ``env`` format) of this group.
    """

    n_envs: int
    name: str = ""
    scenario: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, data: Any, where: str, index: int) -> MixtureGroup:
        """Validate one ``env_mixture`` entry."""
        d = _check_keys(data, MIXTURE_GROUP_KEYS, where)
        if "n_envs" not in d:
            raise ConfigError(f"{where}: a mixture group needs n_envs (its number of arms)")
        name = d.get("name", f"group{index}")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}.name: expected a non-empty string, got {name!r}")
        scenario = d.get("scenario")
        if scenario is not None and (not isinstance(scenario, str) or not scenario):
            raise ConfigError(f"{where}.scenario: expected a scenario name, a path or null")
        ek = d.get("env_kwargs") or {}
        if not isinstance(ek, Mapping):
            raise ConfigError(f"{where}.env_kwargs: expected a mapping, got {ek!r}")
        return cls(
            n_envs=_int(d["n_envs"], f"{where}.n_envs", 1),
            name=name,
            scenario=scenario,
            env_kwargs=dict(ek),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data, accepted back by :meth:`from_dict`."""
        out: dict[str, Any] = {"name": self.name, "n_envs": self.n_envs}
        if self.scenario is not None:
            out["scenario"] = self.scenario
        out["env_kwargs"] = self.env_kwargs
        return out


def _mixture(data: Any, where: str) -> tuple[MixtureGroup, ...]:
    if not isinstance(data, (list, tuple)) or not data:
        raise ConfigError(
            f"{where}: expected a non-empty list of groups {{n_envs, env_kwargs, ...}}, "
            f"got {data!r}"
        )
    groups = tuple(MixtureGroup.from_dict(g, f"{where}[{i}]", i) for i, g in enumerate(data))
    names = [g.name for g in groups]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ConfigError(f"{where}: group names must be unique, repeated: {dupes}")
    return groups


# --------------------------------------------------------------------------- the experiment

EXPERIMENT_KEYS: Final = (
    "n_envs",
    "n_timesteps",
    "policy",
    "scenario",
    "env_kwargs",
    "env_mixture",
    "normalize",
    "features",
    "shaping",
    "eval",
    "checkpoint_freq",
    "policy_kwargs",
    "ppo_update",
)
"""Settings of an experiment other than PPO's keyword arguments."""

PPO_UPDATES: Final = ("lean", "sb3")
"""Implementations of PPO's update (``ppo_update``): :mod:`agents.rl.lean_ppo`'s or SB3's own."""


@dataclass(frozen=True, slots=True)
class ExperimentConfig:
    """One PPO experiment on ``TwoLinkArm-v0`` (see the module docstring for the YAML form).

    Attributes:
        env_id: Always :data:`ENV_ID`.
        n_envs: Number of parallel training arms.
        n_timesteps: Total environment steps.
        policy: SB3 policy name (``MlpPolicy``).
        scenario: Scenario whose env settings are the base of training (``None``: the env's
            defaults).
        env_kwargs: Env keywords (scenario ``env`` format) applied on top of the scenario.
        env_mixture: Groups of arms with their own env settings, trained at once (a task
            mixture; empty: every arm uses ``scenario`` + ``env_kwargs``). ``n_envs`` is then
            the sum of the groups' arms; arm ``i`` of the whole gets seed ``seed + i``.
        normalize: ``VecNormalize`` settings.
        features: Extra observation features.
        shaping: Training-only reward shaping and action scaling.
        eval: Periodic evaluation.
        checkpoint_freq: Save a checkpoint every this many steps (0: only at the end).
        policy_kwargs: SB3 ``policy_kwargs`` as plain data (activation by name).
        ppo: PPO keyword arguments as plain data (schedules as mappings).
        ppo_update: ``"lean"`` (default): PPO's update with its gradient written out and
            Adam fused (:class:`agents.rl.lean_ppo.LeanPPO`, about 1.7× the env steps/s); ``"sb3"``:
            stable-baselines3's own ``PPO.train``. The same loss; the weights agree to
            rounding after an update, so runs of the two differ as runs of two seeds do.
    """

    env_id: str = ENV_ID
    n_envs: int = 16
    n_timesteps: int = 1_000_000
    policy: str = "MlpPolicy"
    scenario: str | None = "random-targets"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    env_mixture: tuple[MixtureGroup, ...] = ()
    normalize: NormalizeConfig = field(default_factory=NormalizeConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    shaping: ShapingConfig = field(default_factory=ShapingConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint_freq: int = 100_000
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    ppo: dict[str, Any] = field(default_factory=dict)
    ppo_update: str = "lean"

    def to_dict(self) -> dict[str, Any]:
        """Plain data ``{env_id: {...}}``, accepted back by :func:`config_from_dict`."""
        body: dict[str, Any] = {
            "n_envs": self.n_envs,
            "n_timesteps": self.n_timesteps,
            "policy": self.policy,
            "scenario": self.scenario,
            "env_kwargs": self.env_kwargs,
            **self._mixture_dict(),
            "normalize": dataclasses.asdict(self.normalize),
            "features": {k: list(v) for k, v in dataclasses.asdict(self.features).items()},
            "shaping": dataclasses.asdict(self.shaping),
            "eval": dataclasses.asdict(self.eval),
            "checkpoint_freq": self.checkpoint_freq,
            "policy_kwargs": self.policy_kwargs,
            "ppo_update": self.ppo_update,
            **self.ppo,
        }
        return {self.env_id: body}

    def _mixture_dict(self) -> dict[str, Any]:
        if not self.env_mixture:
            return {}
        return {"env_mixture": [g.to_dict() for g in self.env_mixture]}

    def replace(self, **changes: Any) -> ExperimentConfig:
        """A copy with some fields changed (validated like a loaded config)."""
        data = dataclasses.replace(self, **changes).to_dict()
        return config_from_dict(data, "<replace>")

    @property
    def gamma(self) -> float:
        """PPO's discount (SB3's default 0.99 if unset)."""
        return float(self.ppo.get("gamma", 0.99))


def config_from_dict(data: Any, source: str = "<config>") -> ExperimentConfig:
    """Validate config data ``{env_id: {...}}`` into an :class:`ExperimentConfig`.

    Raises:
        ConfigError: For a wrong env id, an unknown key or an invalid value (source and key named).
    """
    if not isinstance(data, Mapping) or len(data) != 1:
        raise ConfigError(
            f"{source}: a config is a mapping with one key, the env id {ENV_ID!r}, got "
            f"{type(data).__name__ if not isinstance(data, Mapping) else sorted(data)}"
        )
    env_id, body = next(iter(data.items()))
    if env_id != ENV_ID:
        raise ConfigError(f"{source}: unknown env id {env_id!r}; this trainer supports {ENV_ID!r}")
    where = f"{source}: {ENV_ID}"
    from agents.rl import zoo

    if zoo.is_zoo_body(body):  # rl-zoo3's hyperparameter format (agents/configs/zoo/ppo.yml)
        try:
            body = zoo.project_body(body, where)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    body = _check_keys(body, (*EXPERIMENT_KEYS, *PPO_KWARGS), where)
    kw: dict[str, Any] = {}
    if "n_envs" in body:
        kw["n_envs"] = _int(body["n_envs"], f"{where}.n_envs", 1)
    if "n_timesteps" in body:
        kw["n_timesteps"] = _int(body["n_timesteps"], f"{where}.n_timesteps", 1)
    if "policy" in body:
        if body["policy"] != "MlpPolicy":
            raise ConfigError(
                f"{where}.policy: only 'MlpPolicy' is supported, got {body['policy']!r}"
            )
        kw["policy"] = "MlpPolicy"
    if "scenario" in body:
        s = body["scenario"]
        if s is not None and (not isinstance(s, str) or not s):
            raise ConfigError(f"{where}.scenario: expected a scenario name, a path or null")
        kw["scenario"] = s
    if "env_kwargs" in body:
        ek = body["env_kwargs"] or {}
        if not isinstance(ek, Mapping):
            raise ConfigError(f"{where}.env_kwargs: expected a mapping, got {ek!r}")
        kw["env_kwargs"] = dict(ek)
    if body.get("env_mixture") is not None:
        groups = _mixture(body["env_mixture"], f"{where}.env_mixture")
        total = sum(g.n_envs for g in groups)
        if "n_envs" in kw and kw["n_envs"] != total:
            raise ConfigError(
                f"{where}.n_envs: {kw['n_envs']} differs from the sum of the env_mixture "
                f"groups' n_envs ({total}); leave n_envs out or set it to {total}"
            )
        kw["env_mixture"] = groups
        kw["n_envs"] = total
    if "normalize" in body:
        kw["normalize"] = NormalizeConfig.from_dict(body["normalize"], f"{where}.normalize")
    if "features" in body:
        kw["features"] = FeatureConfig.from_dict(body["features"] or {}, f"{where}.features")
    if "shaping" in body:
        kw["shaping"] = ShapingConfig.from_dict(body["shaping"] or {}, f"{where}.shaping")
    if "eval" in body:
        kw["eval"] = EvalConfig.from_dict(body["eval"] or {}, f"{where}.eval")
    if "checkpoint_freq" in body:
        kw["checkpoint_freq"] = _int(body["checkpoint_freq"], f"{where}.checkpoint_freq", 0)
    if "policy_kwargs" in body:
        kw["policy_kwargs"] = _policy_kwargs(body["policy_kwargs"] or {}, f"{where}.policy_kwargs")
    if "ppo_update" in body:
        if body["ppo_update"] not in PPO_UPDATES:
            raise ConfigError(
                f"{where}.ppo_update: expected one of {list(PPO_UPDATES)}, got "
                f"{body['ppo_update']!r}"
            )
        kw["ppo_update"] = body["ppo_update"]
    kw["ppo"] = _ppo_kwargs({k: v for k, v in body.items() if k in PPO_KWARGS}, where)
    config = ExperimentConfig(**kw)
    # The env section is validated now (not at the first reset), with the file named.
    resolve_env_config(config, source)
    return config


def load_config(path: str | Path) -> ExperimentConfig:
    """Read an experiment config from a YAML file.

    Raises:
        FileNotFoundError: If ``path`` does not exist.
        ConfigError: If it is not valid YAML or not a valid config (file and key named).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {str(path)!r}")
    import yaml

    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: malformed YAML{at}") from None
    return config_from_dict(data, str(path))


def dump_config(config: ExperimentConfig) -> str:
    """The config as YAML text (``config.yml`` of a run)."""
    import yaml

    return yaml.safe_dump(config.to_dict(), sort_keys=False, default_flow_style=None)


def default_config_path() -> Path:
    """Path of the tuned default config shipped in ``agents/configs/``."""
    from importlib.resources import files

    return Path(str(files("agents") / "configs" / "ppo_two_link_arm.yaml"))


def default_config() -> ExperimentConfig:
    """The tuned default config (:func:`default_config_path`)."""
    return load_config(default_config_path())


# --------------------------------------------------------------------------- resolution


def _scenario_env(scenario: str | None, where: str) -> dict[str, Any]:
    from two_link_env import scenarios

    if scenario is None:
        return {}
    try:
        return scenarios.config_to_dict(scenarios.get_scenario(scenario).config)
    except scenarios.ScenarioError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _env_config(merged: dict[str, Any], where: str) -> Any:
    from two_link_env import scenarios

    try:
        return scenarios.config_from_dict(merged, where)
    except scenarios.ScenarioError as exc:
        raise ConfigError(str(exc)) from None


def resolve_mixture(config: ExperimentConfig, source: str = "<config>") -> list[tuple[int, Any]]:
    """``(n_envs, EnvConfig)`` of each training group, in arm order.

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
        merged = {**base, **config.env_kwargs}
        return [(config.n_envs, _env_config(merged, f"{source}: env_kwargs"))]
    groups = []
    for i, g in enumerate(config.env_mixture):
        w = f"{where}.env_mixture[{i}] ({g.name})"
        scenario = g.scenario if g.scenario is not None else config.scenario
        base = _scenario_env(scenario, f"{w}.scenario")
        merged = {**base, **config.env_kwargs, **g.env_kwargs}
        groups.append((g.n_envs, _env_config(merged, f"{w}.env_kwargs")))
    first = groups[0][1]
    for (_, env), g in zip(groups[1:], config.env_mixture[1:], strict=True):
        for attr in ("dt", "max_torque"):
            if getattr(env, attr) != getattr(first, attr):
                raise ConfigError(
                    f"{where}.env_mixture: group {g.name!r} has {attr} {getattr(env, attr)}, "
                    f"group {config.env_mixture[0].name!r} {getattr(first, attr)}; every group "
                    f"must share {attr}"
                )
    return groups


def resolve_env_config(config: ExperimentConfig, source: str = "<config>") -> Any:
    """The training :class:`~two_link_env.simulation.EnvConfig`: scenario env + ``env_kwargs``.

    With ``env_mixture``, the first group's (every group shares its ``dt`` and torque limits;
    :func:`resolve_mixture` gives all of them).

    Raises:
        ConfigError: For an unknown scenario or invalid env keywords (source named).
    """
    return resolve_mixture(config, source)[0][1]


def resolved(config: ExperimentConfig) -> ExperimentConfig:
    """The config with the scenarios folded into ``env_kwargs`` (every env setting explicit)."""
    from two_link_env import scenarios

    if not config.env_mixture:
        env = scenarios.config_to_dict(resolve_env_config(config))
        return dataclasses.replace(config, scenario=None, env_kwargs=env)
    groups = tuple(
        dataclasses.replace(g, scenario=None, env_kwargs=scenarios.config_to_dict(env))
        for g, (_, env) in zip(config.env_mixture, resolve_mixture(config), strict=True)
    )
    return dataclasses.replace(config, scenario=None, env_kwargs={}, env_mixture=groups)


def sb3_kwargs(config: ExperimentConfig) -> dict[str, Any]:
    """PPO keyword arguments as SB3 objects: schedules as callables, activations as classes."""
    import torch

    kw: dict[str, Any] = {}
    for k, v in config.ppo.items():
        kw[k] = parse_schedule(v, k) if k in SCHEDULE_KWARGS and v is not None else v
    pk = dict(config.policy_kwargs)
    if "activation_fn" in pk:
        pk["activation_fn"] = getattr(torch.nn, _TORCH_ACTIVATIONS[pk["activation_fn"]])
    if "optimizer_kwargs" in pk and "betas" in pk["optimizer_kwargs"]:
        pk["optimizer_kwargs"] = {
            **pk["optimizer_kwargs"],
            "betas": tuple(pk["optimizer_kwargs"]["betas"]),
        }
    kw["policy_kwargs"] = pk
    return kw


ScheduleLike = float | Callable[[float], float]

__all__ = [
    "ALGOS",
    "ENV_ID",
    "PPO_KWARGS",
    "PPO_UPDATES",
    "ConfigError",
    "EvalConfig",
    "ExperimentConfig",
    "FeatureConfig",
    "MixtureGroup",
    "NormalizeConfig",
    "Schedule",
    "ShapingConfig",
    "config_from_dict",
    "default_config",
    "default_config_path",
    "dump_config",
    "load_config",
    "parse_schedule",
    "resolve_env_config",
    "resolve_mixture",
    "resolved",
    "sb3_kwargs",
]
