"""Experiment configs for ``TwoLinkArm-v0``: the YAML that ``two-link-arm train`` reads.

A config file has one top-level key, the env id, whose entries are the experiment settings plus
the keyword arguments of the algorithm's stable-baselines3 class **one to one** (``algo``:
``ppo``, the default, ``sac`` or ``td3``; :mod:`agents.rl.algos` says which keywords each
takes)::

    TwoLinkArm-v0:
      algo: ppo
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

An off-policy algorithm takes its replay-buffer keywords instead of PPO's rollout ones::

    TwoLinkArm-v0:
      algo: sac
      learning_rate: 3.0e-4
      buffer_size: 1000000
      learning_starts: 10000
      batch_size: 256
      tau: 0.005
      gamma: 0.99
      train_freq: 1                     # or {frequency: 1, unit: episode}
      gradient_steps: 1
      ent_coef: auto                    # or a number, or {kind: auto, init: 0.1}
      policy_kwargs: {net_arch: [256, 256], activation_fn: relu}

A keyword of another algorithm (``n_steps`` with ``algo: sac``), and ``ppo_update`` or ``caps``
with an off-policy algorithm, are errors naming the algorithms that take them.

This is the project's own format, not rl-baselines3-zoo's, although both are keyed by the env
id: ``scenario``, ``env_mixture``, ``features``, ``shaping``, ``eval``, ``checkpoint_freq`` and
``ppo_update`` are this trainer's keys, and schedules and ``policy_kwargs`` are structured data
(never strings passed to ``eval``). A file in rl-zoo3's own format (``agents/configs/zoo/ppo.yml``)
is read too (:mod:`agents.rl.zoo_format`). The format is the pydantic model
:class:`ExperimentFile` (``two-link-arm schema experiment`` writes its JSON Schema): every key is
checked, an unknown key is an error naming the file, the key and the closest valid one, and
numbers written as strings (PyYAML reads ``3e-4`` as a string) are refused with a hint.

This module imports neither torch nor stable-baselines3: resolving a config
(:mod:`agents.rl.experiment`) builds its envs and its SB3 keywords (:mod:`agents.rl.sb3_kwargs`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Annotated, Any, Final, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import AfterValidator, BeforeValidator, Discriminator, Field, Tag, model_validator

from agents.policy.actions import ActionConfig
from agents.policy.activations import ActivationName
from agents.policy.features import FeatureConfig
from agents.rl import zoo_format
from agents.rl.algos import (
    ALGO_NAMES,
    ALL_KEYWORDS,
    PPO_KEYWORDS,
    PPO_ONLY_SETTINGS,
    algo,
    algos_taking,
)
from agents.schema import (
    Count,
    Flag,
    Integer,
    Name,
    NoneIsEmpty,
    NonNegative,
    NonNegativeCount,
    Number,
    Positive,
    SchemaError,
    StrictModel,
    UnitFraction,
    fail,
    validate,
)

ENV_ID: Final = "TwoLinkArm-v0"
ALGOS: Final = ALGO_NAMES


class ConfigError(SchemaError):
    """An invalid experiment config; the message names the source and the key."""


def unset() -> Any:
    """A key that may be left out (then stable-baselines3's default applies)."""
    return Field(default=None, json_schema_extra=_no_default)


def _no_default(schema: dict[str, Any]) -> None:
    schema.pop("default", None)


# --------------------------------------------------------------------------- schedules


@dataclass(frozen=True, slots=True)
class Schedule:
    """A value that varies with SB3's ``progress_remaining`` (1 at the start, 0 at the end).

    ``kind="constant"`` returns ``start``; ``kind="linear"`` interpolates from ``start`` to
    ``end``. SB3 pickles it into every ``model.zip`` by this module's path, so it stays here.

    Attributes:
        kind: ``"constant"`` or ``"linear"``.
        start: Value at the start of training.
        end: Value at the end of training (``linear`` only).
    """

    kind: str
    start: float
    end: float = 0.0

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


class ConstantSchedule(StrictModel):
    """``{kind: constant, value: x}``: ``x`` throughout training."""

    kind: Literal["constant"]
    value: NonNegative

    def schedule(self) -> Schedule:
        """The callable SB3 receives."""
        return Schedule("constant", self.value)


class LinearSchedule(StrictModel):
    """``{kind: linear, start: x, end: y}``: from ``x`` at the start to ``y`` (default 0)."""

    kind: Literal["linear"]
    start: NonNegative
    end: NonNegative = 0.0

    def schedule(self) -> Schedule:
        """The callable SB3 receives."""
        return Schedule("linear", self.start, self.end)


def _number_or_schedule(value: Any) -> str:
    return "schedule" if isinstance(value, Mapping | StrictModel) else "number"


ScheduleModel = ConstantSchedule | LinearSchedule
"""A schedule of the file (the kinds, by their ``kind`` key)."""
NumberOrSchedule = Annotated[
    Annotated[NonNegative, Tag("number")]
    | Annotated[Annotated[ScheduleModel, Field(discriminator="kind")], Tag("schedule")],
    Discriminator(_number_or_schedule),
]
"""A number >= 0, or a schedule mapping."""


def parse_schedule(value: Any, where: str) -> float | Schedule:
    """A number or a schedule mapping -> a float or a :class:`Schedule`.

    Accepted mappings: ``{kind: constant, value: x}`` and ``{kind: linear, start: x, end: y}``
    (``end`` defaults to 0).

    Raises:
        ConfigError: Naming ``where``.
    """
    parsed = validate(_ScheduleValue, {"value": value}, where, error=ConfigError).value
    return parsed if isinstance(parsed, float) else parsed.schedule()


class _ScheduleValue(StrictModel):
    value: NumberOrSchedule


# --------------------------------------------------------------------------- sections


class NormalizeConfig(StrictModel):
    """``VecNormalize`` settings (its discount is PPO's ``gamma``); ``true``/``false`` sets both.

    Attributes:
        norm_obs: Normalize observations with running mean/std.
        norm_reward: Scale rewards by the running std of the discounted return.
        clip_obs: Clip normalized observations to ``[-clip_obs, clip_obs]``.
        clip_reward: Clip normalized rewards.
        epsilon: Added to the variance before the square root.
    """

    norm_obs: Flag = True
    norm_reward: Flag = True
    clip_obs: Positive = 10.0
    clip_reward: Positive = 10.0
    epsilon: Positive = 1.0e-8

    @model_validator(mode="before")
    @classmethod
    def _both(cls, data: Any) -> Any:
        """``normalize: true`` (or ``false``): observations and rewards alike."""
        return {"norm_obs": data, "norm_reward": data} if isinstance(data, bool) else data


def _or_boolean(schema: dict[str, Any]) -> None:
    """A section that also takes ``true``/``false`` (``normalize``)."""
    ref = schema.pop("$ref", None)
    if ref is not None:
        schema["anyOf"] = [{"$ref": ref}, {"type": "boolean"}]


class ShapingConfig(StrictModel):
    """Training-only reward shaping and action scaling (the env's reward is never changed).

    Attributes:
        precision_weight: Weight ``w`` of the bonus ``w * exp(-‖e‖ / precision_scale)`` added
            to the env's reward each step (0 disables it); rewards precision near the target.
        precision_scale: Scale (rad) of the bonus, > 0.
        action_scale: The policy's output in [-1, 1] is multiplied by this before it reaches
            the env (the agent applies the same factor at evaluation), in (0, 1].
        action_rate_weight: Weight ``w`` of the penalty ``-w * ‖u_t - u_{t-1}‖²`` on the change
            of the env command between steps (``u_{-1} = 0`` at each reset), >= 0. The command
            is made from the *sampled* action, so the penalty also charges the exploration
            noise.
        mean_action_rate_weight: Weight ``w`` of the penalty ``-w * ‖m_t - m_{t-1}‖²`` on the
            change of the policy's *mean* action between steps, ``m_t = action_scale *
            clip(μ(s_t), -1, 1)`` (``m_{-1} = 0`` at each reset), >= 0: the torque rate of the
            deterministic policy that is deployed, free of the exploration noise. With a
            ``rate`` action it penalizes the change of the rate. It needs the policy while the
            env steps, so only ``two-link-arm train``'s VecEnv applies it.
    """

    precision_weight: NonNegative = 0.0
    precision_scale: Positive = 0.05
    action_scale: UnitFraction = 1.0
    action_rate_weight: NonNegative = 0.0
    mean_action_rate_weight: NonNegative = 0.0

    def env_action(self, action: Any) -> NDArray[np.float32]:
        """The env action for policy output(s) ``(..., 2)``: clipped to [-1, 1], scaled.

        The ``direct`` action of :class:`agents.policy.actions.ActionMap` (float32).
        """
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * self.action_scale
        return a.astype(np.float32)

    def shaped_reward(
        self,
        reward: Any,
        error: Any,
        action: NDArray[Any],
        prev_action: NDArray[Any],
        mean_action: NDArray[Any] | None = None,
        prev_mean_action: NDArray[Any] | None = None,
    ) -> NDArray[np.float64]:
        """The env's reward plus the precision bonus, minus the action-rate penalties.

        Works on one arm (``reward`` a number, the others ``(2,)``) or a batch (``reward``
        ``(n,)``, the others ``(n, 2)``).

        Args:
            reward: The env's reward(s) for the step.
            error: Tracking error ``e = q - qd`` (rad) of the post-step observation(s).
            action: The env command(s) of the step.
            prev_action: The env command(s) of the step before (zeros after a reset).
            mean_action: The policy's scaled, clipped mean action(s) ``m_t`` of the step
                (needed when ``mean_action_rate_weight > 0``).
            prev_mean_action: ``m_{t-1}`` (zeros after a reset).

        Returns:
            The shaped reward(s), float64, of the shape of ``reward``.

        Raises:
            ValueError: If ``mean_action_rate_weight > 0`` and the mean actions are missing.
        """
        out = np.asarray(reward, dtype=np.float64)
        if self.precision_weight > 0:
            e = np.asarray(error, dtype=np.float64)
            norm = np.sqrt(np.sum(e * e, axis=-1))
            out = out + self.precision_weight * np.exp(-norm / self.precision_scale)
        if self.action_rate_weight > 0:
            da = np.asarray(action, np.float64) - np.asarray(prev_action, np.float64)
            out = out - self.action_rate_weight * np.sum(da * da, axis=-1)
        if self.mean_action_rate_weight > 0:
            if mean_action is None or prev_mean_action is None:
                raise ValueError(
                    "shaping.mean_action_rate_weight > 0 needs the policy's mean actions "
                    "(only two-link-arm train's VecEnv has them)"
                )
            dm = np.asarray(mean_action, np.float64) - np.asarray(prev_mean_action, np.float64)
            out = out - self.mean_action_rate_weight * np.sum(dm * dm, axis=-1)
        return out


class CapsConfig(StrictModel):
    """CAPS regularization of the policy mean (Mysore et al., ICRA 2021), added to PPO's loss.

    With ``μ`` the policy's mean action (the network's output, before clipping), each minibatch
    adds ``temporal_weight * L_T + spatial_weight * L_S`` to the loss, where

    * ``L_T`` is the mean over the minibatch's states ``s_t`` whose successor ``s_{t+1}`` (the
      same arm's next observation) is in the rollout and in the same episode of
      ``‖μ(s_t) - μ(s_{t+1})‖₂`` (temporal smoothness);
    * ``L_S`` is the mean over the minibatch of ``‖μ(s) - μ(s̃)‖₂`` with
      ``s̃ ~ N(s, spatial_sigma² I)`` drawn per state and update from torch's generator
      (spatial smoothness).

    The states are the policy's inputs, after ``VecNormalize``, so ``spatial_sigma`` is in
    standard deviations of each input. Both weights 0 (the default) leave PPO's loss alone.

    Attributes:
        temporal_weight: ``λ_T`` >= 0.
        spatial_weight: ``λ_S`` >= 0.
        spatial_sigma: ``σ`` > 0 of the spatial term's perturbation.
    """

    temporal_weight: NonNegative = 0.0
    spatial_weight: NonNegative = 0.0
    spatial_sigma: Positive = 0.05

    @property
    def enabled(self) -> bool:
        """Whether either term is on."""
        return self.temporal_weight > 0 or self.spatial_weight > 0


class EvalConfig(StrictModel):
    """Periodic evaluation during training (deterministic actions, fixed seeds).

    Attributes:
        freq: Evaluate every ``freq`` environment steps (0 disables evaluation).
        episodes: Episodes per evaluation; episode ``i`` is reset with ``seed + i``.
        seed: Base seed of the evaluation episodes (kept apart from the scenario's own seeds,
            which ``compare`` uses as the test set).
        scenario: Scenario name (or YAML path) evaluated.
        success_threshold: Success rate counted as competence (time-to-competence).
    """

    freq: NonNegativeCount = 100_000
    episodes: Count = 20
    seed: NonNegativeCount = 1_000_000
    scenario: Name = "random-targets"
    success_threshold: UnitFraction = 0.9


Layers = Annotated[list[Count], Field(strict=False)]


class SeparateLayers(StrictModel):
    """``net_arch: {pi: [...], vf: [...]}`` (PPO) or ``{pi: [...], qf: [...]}`` (SAC, TD3).

    The actor's and the critic's hidden layers: ``vf`` is PPO's value function, ``qf`` the
    off-policy algorithms' Q-functions.
    """

    pi: Layers = unset()
    vf: Layers = unset()
    qf: Layers = unset()


def _layers_or_separate(value: Any) -> str:
    return "separate" if isinstance(value, Mapping | StrictModel) else "layers"


class OptimizerKwargs(StrictModel):
    """Adam's keywords (``policy_kwargs.optimizer_kwargs``)."""

    eps: Number = unset()
    weight_decay: Number = unset()
    betas: Annotated[list[Number], Field(strict=False)] = unset()
    amsgrad: Flag = unset()


class PolicyKwargs(StrictModel):
    """SB3's ``policy_kwargs``; a key left out keeps SB3's default.

    The keys of every algorithm's policy (``ActorCriticPolicy``, ``SACPolicy``, ``TD3Policy``);
    :data:`agents.rl.algos.ALGOS` says which one takes which (``n_critics`` is SAC's and TD3's,
    ``ortho_init`` PPO's), and the experiment refuses the others.
    """

    net_arch: Annotated[
        Annotated[Layers, Tag("layers")] | Annotated[SeparateLayers, Tag("separate")],
        Discriminator(_layers_or_separate),
    ] = unset()
    activation_fn: ActivationName = unset()
    ortho_init: Flag = unset()
    log_std_init: Number = unset()
    full_std: Flag = unset()
    use_expln: Flag = unset()
    squash_output: Flag = unset()
    share_features_extractor: Flag = unset()
    optimizer_kwargs: OptimizerKwargs = unset()
    n_critics: Count = unset()

    def to_dict(self) -> dict[str, Any]:
        """The keys that were given, as plain data."""
        return self.model_dump(exclude_unset=True)


class MixtureGroup(StrictModel):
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

    n_envs: Count
    name: Name = ""
    scenario: Name | None = None
    env_kwargs: Annotated[dict[str, Any], NoneIsEmpty] = Field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain data, accepted back as an ``env_mixture`` entry."""
        out: dict[str, Any] = {"name": self.name, "n_envs": self.n_envs}
        if self.scenario is not None:
            out["scenario"] = self.scenario
        out["env_kwargs"] = self.env_kwargs
        return out


# --------------------------------------------------------------------------- off-policy keywords


class TrainFrequency(StrictModel):
    """``train_freq: {frequency: n, unit: step}``: update every ``n`` steps (or episodes).

    A plain integer ``n`` means ``{frequency: n, unit: step}``; with several arms a step is one
    step of every arm (stable-baselines3's ``TrainFreq``).
    """

    frequency: Count
    unit: Literal["step", "episode"] = "step"


def _count_or_mapping(value: Any) -> str:
    return "mapping" if isinstance(value, Mapping | StrictModel) else "count"


TrainFreq = Annotated[
    Annotated[Count, Tag("count")] | Annotated[TrainFrequency, Tag("mapping")],
    Discriminator(_count_or_mapping),
]
"""An integer >= 1 (steps), or a :class:`TrainFrequency` mapping."""


class NormalNoise(StrictModel):
    """``{kind: normal, sigma: s}``: Gaussian exploration noise ``N(0, s²)`` per joint.

    Added to the actor's action (``NormalActionNoise``), drawn from NumPy's global generator,
    which the run's seed seeds.
    """

    kind: Literal["normal"]
    sigma: NonNegative


class OrnsteinUhlenbeckNoise(StrictModel):
    """``{kind: ornstein_uhlenbeck, sigma: s, theta: t}``: temporally correlated noise.

    stable-baselines3's ``OrnsteinUhlenbeckActionNoise`` with the env's ``dt`` as its time step.
    """

    kind: Literal["ornstein_uhlenbeck"]
    sigma: NonNegative
    theta: Positive = 0.15


ActionNoise = Annotated[NormalNoise | OrnsteinUhlenbeckNoise, Field(discriminator="kind")]
"""An exploration-noise mapping, by its ``kind``."""


class AutoEntropy(StrictModel):
    """``ent_coef: {kind: auto, init: x}`` (or just ``auto``): SAC learns its entropy weight.

    Starting from ``x`` (default 1; SB3's ``"auto"``/``"auto_x"``).
    """

    kind: Literal["auto"]
    init: Positive = 1.0

    def sb3_value(self) -> str:
        """SB3's spelling, ``"auto"`` or ``"auto_<init>"``."""
        return "auto" if self.init == 1.0 else f"auto_{self.init!r}"


def _number_or_auto(value: Any) -> str:
    if value == "auto":
        return "auto"
    return "mapping" if isinstance(value, Mapping | StrictModel) else "number"


EntropyCoefficient = Annotated[
    Annotated[Number, Tag("number")]
    | Annotated[Literal["auto"], Tag("auto")]
    | Annotated[AutoEntropy, Tag("mapping")],
    Discriminator(_number_or_auto),
]
"""A number, or ``auto`` / ``{kind: auto, init: x}`` (SAC only)."""


def _number_or_literal_auto(value: Any) -> str:
    return "auto" if value == "auto" else "number"


TargetEntropy = Annotated[
    Annotated[Number, Tag("number")] | Annotated[Literal["auto"], Tag("auto")],
    Discriminator(_number_or_literal_auto),
]
"""A number, or ``auto`` (``-dim(action)``, SB3's default)."""


def _not_zero(value: int) -> int:
    if value == 0:
        raise ValueError("gradient_steps must be >= 1, or -1 (as many as steps collected), got 0")
    return value


# --------------------------------------------------------------------------- the experiment

EXPERIMENT_KEYS: Final = (
    "algo",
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
    "action",
    "caps",
)
"""Settings of an experiment other than PPO's keyword arguments."""

PPO_KWARGS: Final = PPO_KEYWORDS
"""Keyword arguments of ``stable_baselines3.PPO`` accepted in a config (one to one).

``policy_kwargs`` is handled separately (:class:`PolicyKwargs`); ``env``, ``seed``, ``device``,
``verbose`` and ``tensorboard_log`` are set by the trainer. Every algorithm's:
:data:`ALGO_KWARGS`.
"""

ALGO_KWARGS: Final = ALL_KEYWORDS
"""Keyword arguments of the registered algorithms' SB3 classes accepted in a config (each by
the algorithms of :data:`agents.rl.algos.ALGOS` that take it)."""

SCHEDULE_KWARGS: Final = ("learning_rate", "clip_range", "clip_range_vf")
"""PPO arguments that accept a schedule (``{kind: linear, ...}`` or ``{kind: constant, ...}``)."""

POLICY_KWARGS: Final = tuple(PolicyKwargs.model_fields)
"""Keys accepted in ``policy_kwargs`` (those of SB3's ``ActorCriticPolicy``)."""

NORMALIZE_KEYS: Final = tuple(NormalizeConfig.model_fields)
"""Keys of ``normalize`` (``VecNormalize`` arguments; its ``gamma`` is PPO's ``gamma``)."""

PPO_UPDATES: Final = ("lean", "sb3")
"""Implementations of PPO's update (``ppo_update``): :mod:`agents.rl.lean_ppo`'s or SB3's own."""

VEC_ENVS: Final = ("auto", "native", "dummy")
"""Choices of the training VecEnv (``train --vec-env``, :func:`agents.rl.envs.make_base_venv`)."""

SB3_DEFAULT_N_STEPS: Final = 2048
SB3_DEFAULT_BATCH_SIZE: Final = 64


def _mixture_groups(data: Any) -> Any:
    """A non-empty list of groups (``null``: no mixture); ``group<i>`` names those unnamed."""
    if data is None:
        return ()
    if not isinstance(data, list | tuple) or not data:
        raise fail(f"expected a non-empty list of groups {{n_envs, env_kwargs, ...}}, got {data!r}")
    return [
        {"name": f"group{i}", **g} if isinstance(g, Mapping) and "name" not in g else g
        for i, g in enumerate(data)
    ]


def _registered(value: str) -> str:
    algo(value)  # a ValueError naming the registered algorithms
    return value


class ExperimentConfig(StrictModel):
    """One experiment on ``TwoLinkArm-v0``: the body of a config file under its env id.

    Attributes:
        algo: The algorithm (:data:`agents.rl.algos.ALGOS`: ``ppo``, ``sac``, ``td3``); its
            SB3 keywords are given one to one, those of another algorithm are refused.
        n_envs: Number of parallel training arms (with ``env_mixture``: the groups' sum).
        n_timesteps: Total environment steps.
        policy: SB3 policy name (``MlpPolicy``).
        scenario: Scenario whose env settings are the base of training (``None``: the env's
            defaults).
        env_kwargs: Env keywords (scenario ``env`` format) applied on top of the scenario,
            checked by the env (:meth:`two_link_env.simulation.EnvConfig.from_dict`).
        env_mixture: Groups of arms with their own env settings, trained at once (a task
            mixture; empty: every arm uses ``scenario`` + ``env_kwargs``). ``n_envs`` is then
            the sum of the groups' arms; arm ``i`` of the whole gets seed ``seed + i``.
        normalize: ``VecNormalize`` settings.
        features: Extra observation features.
        shaping: Training-only reward shaping and action scaling.
        action: The action parameterization the agent carries (``direct``, a ``lowpass``
            filter or ``rate`` actions; :class:`~agents.policy.actions.ActionConfig`), applied
            alike in training, by the evaluation engine and by ``agents.load``.
        caps: CAPS regularization of the policy mean in PPO's loss (:class:`CapsConfig`), in
            the lean update and in SB3's (PPO only).
        eval: Periodic evaluation.
        checkpoint_freq: Save a checkpoint every this many steps (0: only at the end).
        policy_kwargs: SB3 ``policy_kwargs`` (activation by name).
        ppo_update: ``"lean"`` (default): PPO's update with its gradient written out
            (:class:`agents.rl.lean_ppo.LeanPPO`, about 1.7× the env steps/s); ``"sb3"``:
            stable-baselines3's own ``PPO.train``. The same loss; the weights agree to
            rounding after an update, so runs of the two differ as runs of two seeds do.
            PPO only: SAC and TD3 train with stable-baselines3's own update.
        learning_rate, n_steps, ...: stable-baselines3's ``PPO`` keywords
            (:data:`PPO_KWARGS`); one left out keeps SB3's default (:attr:`algo_kwargs` holds
            the given ones of the config's algorithm). ``use_sde: true`` explores with gSDE
            (Raffin et al., 2022), in the lean update and SB3's; ``sde_sample_freq`` and
            ``policy_kwargs``' ``full_std``/``use_expln`` apply to it only.
        buffer_size, learning_starts, tau, train_freq, gradient_steps, action_noise: the
            off-policy keywords of SAC and TD3 (``train_freq`` an integer or a
            :class:`TrainFrequency`, ``action_noise`` a :class:`NormalNoise` or
            :class:`OrnsteinUhlenbeckNoise` mapping, ``gradient_steps`` >= 1 or -1).
        ent_coef: PPO's entropy weight, or SAC's entropy coefficient (a number, ``auto`` or
            :class:`AutoEntropy`); ``target_update_interval``, ``target_entropy``: SAC's;
            ``policy_delay``, ``target_policy_noise``, ``target_noise_clip``: TD3's.
    """

    algo: Annotated[
        Name, AfterValidator(_registered), Field(json_schema_extra={"enum": list(ALGO_NAMES)})
    ] = "ppo"
    n_envs: Count = 16
    n_timesteps: Count = 1_000_000
    policy: Literal["MlpPolicy"] = "MlpPolicy"
    scenario: Name | None = "random-targets"
    env_kwargs: Annotated[dict[str, Any], NoneIsEmpty] = Field(default_factory=dict)
    env_mixture: Annotated[
        tuple[MixtureGroup, ...],
        BeforeValidator(_mixture_groups),
        Field(strict=False),
    ] = ()
    normalize: Annotated[NormalizeConfig, NoneIsEmpty] = Field(
        default_factory=NormalizeConfig, json_schema_extra=_or_boolean
    )
    features: Annotated[FeatureConfig, NoneIsEmpty] = Field(default_factory=FeatureConfig)
    shaping: Annotated[ShapingConfig, NoneIsEmpty] = Field(default_factory=ShapingConfig)
    eval: Annotated[EvalConfig, NoneIsEmpty] = Field(default_factory=EvalConfig)
    checkpoint_freq: NonNegativeCount = 100_000
    policy_kwargs: Annotated[PolicyKwargs, NoneIsEmpty] = Field(default_factory=PolicyKwargs)
    ppo_update: Literal["lean", "sb3"] = "lean"
    action: Annotated[ActionConfig, NoneIsEmpty] = Field(default_factory=ActionConfig)
    caps: Annotated[CapsConfig, NoneIsEmpty] = Field(default_factory=CapsConfig)
    # stable-baselines3's PPO keywords, one to one (PPO_KWARGS)
    learning_rate: NumberOrSchedule = unset()
    n_steps: Count = unset()
    batch_size: Count = unset()
    n_epochs: Count = unset()
    gamma: UnitFraction = unset()
    gae_lambda: UnitFraction = unset()
    clip_range: NumberOrSchedule = unset()
    clip_range_vf: NumberOrSchedule | None = unset()
    normalize_advantage: Flag = unset()
    ent_coef: EntropyCoefficient = unset()
    vf_coef: Number = unset()
    max_grad_norm: Number = unset()
    use_sde: Flag = unset()
    sde_sample_freq: Annotated[int, Integer(-1)] = unset()
    target_kl: Number | None = unset()
    stats_window_size: Count = unset()
    # the off-policy keywords (SAC, TD3), one to one
    buffer_size: Count = unset()
    learning_starts: NonNegativeCount = unset()
    tau: UnitFraction = unset()
    train_freq: TrainFreq = unset()
    gradient_steps: Annotated[int, Integer(-1), AfterValidator(_not_zero)] = unset()
    action_noise: ActionNoise | None = unset()
    target_update_interval: Count = unset()
    target_entropy: TargetEntropy = unset()
    policy_delay: Count = unset()
    target_policy_noise: NonNegative = unset()
    target_noise_clip: NonNegative = unset()

    @model_validator(mode="after")
    def _check_algo_keys(self) -> ExperimentConfig:
        """Keywords and settings of another algorithm are refused, naming those that take them."""
        entry = algo(self.algo)
        given = self.model_fields_set
        for key in (*ALL_KEYWORDS, *PPO_ONLY_SETTINGS):
            if (
                key in given
                and key not in entry.keywords
                and not (key in PPO_ONLY_SETTINGS and entry.name == "ppo")
            ):
                takers = algos_taking(key) or ["ppo"]
                raise ValueError(
                    f"{key}: not a setting of algo {entry.name!r} (taken by: {', '.join(takers)}); "
                    f"{entry.name}'s keywords: {', '.join(entry.keywords)}"
                )
        for key in self.policy_kwargs.model_fields_set:
            if key not in entry.policy_kwargs:
                takers = algos_taking(key, "policy_kwargs")
                raise ValueError(
                    f"policy_kwargs.{key}: not a key of {entry.name}'s policy (taken by: "
                    f"{', '.join(takers)}); {entry.name}'s: {', '.join(entry.policy_kwargs)}"
                )
        arch = self.policy_kwargs.net_arch
        if isinstance(arch, SeparateLayers):
            critic, other = ("qf", "vf") if entry.off_policy else ("vf", "qf")
            if other in arch.model_fields_set:
                raise ValueError(
                    f"policy_kwargs.net_arch.{other}: {entry.name}'s critic is {critic!r} "
                    f"(net_arch: {{pi: [...], {critic}: [...]}})"
                )
        if (self.ent_coef == "auto" or isinstance(self.ent_coef, AutoEntropy)) and (
            entry.name != "sac"
        ):
            raise ValueError(
                f"ent_coef: 'auto' (a learned entropy coefficient) is SAC's; {entry.name} "
                "takes a number"
            )
        return self

    @model_validator(mode="after")
    def _check_mixture(self) -> ExperimentConfig:
        if not self.env_mixture:
            return self
        names = [g.name for g in self.env_mixture]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"env_mixture: group names must be unique, repeated: {repeated}")
        total = sum(g.n_envs for g in self.env_mixture)
        if "n_envs" in self.model_fields_set and self.n_envs != total:
            raise ValueError(
                f"n_envs: {self.n_envs} differs from the sum of the env_mixture groups' n_envs "
                f"({total}); leave n_envs out or set it to {total}"
            )
        return self if self.n_envs == total else self.model_copy(update={"n_envs": total})

    @model_validator(mode="after")
    def _check_sde(self) -> ExperimentConfig:
        """Settings of gSDE without ``use_sde`` (SB3 would ignore them) are refused."""
        if self.use_sde:
            return self
        given = [k for k in ("sde_sample_freq",) if k in self.model_fields_set]
        pk = self.policy_kwargs.model_fields_set
        given += [f"policy_kwargs.{k}" for k in ("full_std", "use_expln") if k in pk]
        if given:
            raise ValueError(
                f"{', '.join(given)} set gSDE's exploration, which is off; add use_sde: true "
                "or leave them out"
            )
        return self

    @model_validator(mode="after")
    def _check_rollout(self) -> ExperimentConfig:
        """The sizes stable-baselines3 asserts on, refused before anything is written."""
        if self.algo != "ppo":
            return self
        n_steps = SB3_DEFAULT_N_STEPS if self.n_steps is None else self.n_steps
        if n_steps * self.n_envs < 2:
            raise ValueError(
                f"n_steps * n_envs must be > 1 (PPO's rollout buffer), got {n_steps} * "
                f"{self.n_envs}"
            )
        batch = SB3_DEFAULT_BATCH_SIZE if self.batch_size is None else self.batch_size
        if batch < 2:
            raise ValueError(f"batch_size must be > 1, got {batch}")
        return self

    @property
    def env_id(self) -> str:
        """Always :data:`ENV_ID`."""
        return ENV_ID

    @property
    def algo_kwargs(self) -> dict[str, Any]:
        """The keywords of the config's algorithm given, as plain data (schedules as mappings).

        In the registry's order (:attr:`agents.rl.algos.Algo.keywords`).
        """
        out: dict[str, Any] = {}
        for key in algo(self.algo).keywords:
            if key in self.model_fields_set:
                value = getattr(self, key)
                out[key] = value.model_dump() if isinstance(value, StrictModel) else value
        return out

    @property
    def ppo(self) -> dict[str, Any]:
        """The PPO keywords given (:attr:`algo_kwargs` of a PPO config).

        Raises:
            ValueError: If the config trains another algorithm.
        """
        if self.algo != "ppo":
            raise ValueError(f"the config trains {self.algo}, not ppo; read algo_kwargs")
        return self.algo_kwargs

    @property
    def discount(self) -> float:
        """The algorithm's discount ``gamma`` (SB3's default 0.99 if unset)."""
        return 0.99 if self.gamma is None else float(self.gamma)

    def to_dict(self) -> dict[str, Any]:
        """Plain data ``{env_id: {...}}``, accepted back by :func:`config_from_dict`."""
        body: dict[str, Any] = {
            "algo": self.algo,
            "n_envs": self.n_envs,
            "n_timesteps": self.n_timesteps,
            "policy": self.policy,
            "scenario": self.scenario,
            "env_kwargs": self.env_kwargs,
        }
        if self.env_mixture:
            body["env_mixture"] = [g.to_dict() for g in self.env_mixture]
        body.update(
            normalize=self.normalize.model_dump(),
            features=self.features.to_dict(),
            shaping=self.shaping.model_dump(),
            eval=self.eval.model_dump(),
            checkpoint_freq=self.checkpoint_freq,
            policy_kwargs=self.policy_kwargs.to_dict(),
        )
        if self.algo == "ppo":
            body["ppo_update"] = self.ppo_update
        body["action"] = self.action.to_dict()
        if self.algo == "ppo":
            body["caps"] = self.caps.model_dump()
        body.update(self.algo_kwargs)
        return {ENV_ID: body}

    def replace(self, **changes: Any) -> ExperimentConfig:
        """A copy with some fields changed (validated like a loaded config)."""
        return config_from_dict(self.model_copy(update=changes).to_dict(), "<replace>")


class ExperimentFile(StrictModel):
    """A config file: the experiment under its env id, the only top-level key."""

    experiment: ExperimentConfig = Field(alias=ENV_ID)


def config_from_dict(
    data: Any, source: str = "<config>", zoo_algo: str | None = None
) -> ExperimentConfig:
    """Validate config data ``{env_id: {...}}`` into an :class:`ExperimentConfig`.

    The format only: the scenarios and the env keywords are checked when the config is resolved
    (:func:`agents.rl.experiment.resolve`).

    A body in rl-zoo3's hyperparameter format is read as the project's first
    (:func:`agents.rl.zoo_format.project_body`), trained with ``zoo_algo`` (the zoo names the
    algorithm on its command line; ``None``: PPO).

    Raises:
        ConfigError: For a wrong env id, an unknown key or an invalid value (source and key named).
    """
    if isinstance(data, Mapping) and zoo_format.is_zoo_body(data.get(ENV_ID)):
        where = f"{source}: {ENV_ID}"
        try:
            data = {**data, ENV_ID: zoo_format.project_body(data[ENV_ID], where, zoo_algo)}
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    return validate(ExperimentFile, data, source, error=ConfigError).experiment


def load_config(path: str | Path) -> ExperimentConfig:
    """Read an experiment config from a YAML file.

    A file in rl-zoo3's format named after an algorithm (``sac.yml``, as the zoo's
    ``hyperparams/sac.yml``) trains that algorithm.

    Raises:
        FileNotFoundError: If ``path`` does not exist.
        ConfigError: If it is not valid YAML or does not follow the format (file and key
            named).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {str(path)!r}")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: malformed YAML{at}") from None
    zoo_algo = path.stem if path.stem in ALGO_NAMES else None
    return config_from_dict(data, str(path), zoo_algo)


def dump_config(config: ExperimentConfig) -> str:
    """The config as YAML text (``config.yml`` of a run)."""
    return yaml.safe_dump(config.to_dict(), sort_keys=False, default_flow_style=None)


def default_config_path(algo_name: str = "ppo") -> Path:
    """Path of the default config of ``algo_name`` shipped in ``agents/configs/``.

    PPO's is the tuned ``ppo_two_link_arm.yaml``.

    Raises:
        ValueError: For an unknown algorithm (the registered ones named).
    """
    return Path(str(files("agents") / "configs" / algo(algo_name).default_config))


def default_config(algo_name: str = "ppo") -> ExperimentConfig:
    """The default config of ``algo_name`` (:func:`default_config_path`)."""
    return load_config(default_config_path(algo_name))


__all__ = [
    "ALGOS",
    "ALGO_KWARGS",
    "ENV_ID",
    "PPO_KWARGS",
    "PPO_UPDATES",
    "ActionConfig",
    "ActionNoise",
    "AutoEntropy",
    "CapsConfig",
    "ConfigError",
    "EvalConfig",
    "ExperimentConfig",
    "ExperimentFile",
    "FeatureConfig",
    "MixtureGroup",
    "NormalNoise",
    "NormalizeConfig",
    "OrnsteinUhlenbeckNoise",
    "PolicyKwargs",
    "Schedule",
    "ShapingConfig",
    "TrainFrequency",
    "config_from_dict",
    "default_config",
    "default_config_path",
    "dump_config",
    "load_config",
    "parse_schedule",
]
