"""The Gymnasium environment ``TwoLinkArm-v0``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Final

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from two_link_env.actions import as_actions
from two_link_env.kernel import (
    OUT,
    OUT_CONTACT,
    OUT_DDQD,
    OUT_DQ,
    OUT_DQD,
    OUT_Q,
    OUT_QD,
    OUT_TAU,
    OUT_TAU_CMD,
    OUT_TAU_DIST,
)
from two_link_env.observation import OBS_DIM
from two_link_env.params import ArmParams
from two_link_env.plant_info import params_info
from two_link_env.simulation import (
    ArmBatch,
    EnvConfig,
    EnvKwargs,
    check_seed,
    parse_options,
    sample_episode,
)

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from two_link_env.rendering import ArmRenderer

RENDER_MODES = ("human", "rgb_array")


def observation_space() -> spaces.Box[np.float32]:
    """The observation space: cos/sin in [-1, 1]; every other entry unbounded (float32 max)."""
    high = np.full(OBS_DIM, np.finfo(np.float32).max, dtype=np.float32)
    high[:4] = 1.0
    return spaces.Box(-high, high, dtype=np.float32)


def action_space() -> spaces.Box[np.float32]:
    """The action space: normalized joint torques in [-1, 1]."""
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


STEP_INFO_KEYS: Final = (
    "t", "q", "dq", "qd", "dqd", "ddqd", "tau", "tau_cmd", "tau_dist",
    "reward_tracking", "reward_velocity", "reward_control", "reward_divergence", "reward_limit",
    "diverged", "contact",
)  # fmt: skip
"""The keys of every ``info``, in order, besides the plant's
(:data:`~two_link_env.plant_info.PARAMS_INFO_KEYS`)."""


class StepInfo:
    """Builds the ``info`` of arm ``i`` of ``batch`` after a step or a reset.

    The same keys, types and shapes every time. Every value is a NumPy value with a ``dtype``
    (what torchrl's default info reader and other array-minded clients expect): ``t``, the
    ``reward_*`` terms and the plant's ``params_*`` are ``np.float64`` scalars, the pairs float64
    arrays of shape ``(2,)``, and ``diverged`` a 0-d bool array (Gymnasium's ``SyncVectorEnv``
    batches NumPy numbers and arrays by dtype, but a ``np.bool_`` scalar into an object array).
    The arrays are views of one private copy of the arm's output row, so they stay valid after
    later steps.

    The plant's entries are the same on every step of an episode: :meth:`start` puts them in a
    template with every key in order, which each call copies and fills in (a copy of a dict of
    the final size costs less than building one and adding the plant's entries to it).

    Args:
        batch: The batch the arm is in.
        i: The arm's row.
    """

    def __init__(self, batch: ArmBatch, i: int = 0) -> None:
        """See the class docstring."""
        self._batch = batch
        self._i = i
        self._stops = batch.config.joint_limits is not None
        self._template: dict[str, Any] = {}
        self.start(batch.config.params)

    def start(self, params: ArmParams) -> None:
        """Start an episode on the plant ``params``."""
        self._template = {**dict.fromkeys(STEP_INFO_KEYS), **params_info(params)}

    def __call__(self) -> dict[str, Any]:
        """The arm's ``info`` now."""
        batch = self._batch
        out = batch.out[self._i].copy()
        info = self._template.copy()
        info["t"] = out[OUT.t]
        info["q"] = out[OUT_Q]
        info["dq"] = out[OUT_DQ]
        info["qd"] = out[OUT_QD]
        info["dqd"] = out[OUT_DQD]
        info["ddqd"] = out[OUT_DDQD]
        info["tau"] = out[OUT_TAU]
        info["tau_cmd"] = out[OUT_TAU_CMD]
        info["tau_dist"] = out[OUT_TAU_DIST]
        info["reward_tracking"] = out[OUT.reward_tracking]
        info["reward_velocity"] = out[OUT.reward_velocity]
        info["reward_control"] = out[OUT.reward_control]
        info["reward_divergence"] = out[OUT.reward_divergence]
        info["reward_limit"] = out[OUT.reward_limit]
        info["diverged"] = np.array(batch.diverged[self._i])
        # a nonzero count of stop contacts; without stops the kernel's count is always 0
        info["contact"] = out[OUT_CONTACT].astype(bool) if self._stops else np.zeros(2, bool)
        return info


class ConfigAccessors:
    """Read-only views of ``self.config`` shared by the single and the vector env."""

    config: EnvConfig

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self.config.dt

    @property
    def nominal_params(self) -> ArmParams:
        """The configured nominal plant (what a controller's model should be built from)."""
        return self.config.params

    @property
    def max_torque(self) -> tuple[float, float]:
        """Per-joint torque limit (N·m)."""
        return self.config.max_torque


class TwoLinkArmEnv(ConfigAccessors, gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    r"""Planar two-link arm in a vertical plane, driven by joint torques.

    ## Description

    Two links of lengths ``l1``, ``l2`` and masses ``m1``, ``m2`` move under gravity in a vertical
    plane: point masses at the link ends by default (the thesis's arm), or rigid links with their
    centres of mass at ``lc1``, ``lc2`` and inertias ``I1``, ``I2``. Angles are measured from the
    **upward vertical**, ``q2`` relative to link 1; they are **unwrapped** (never reduced to
    [-π, π)). The dynamics are the Euler–Lagrange equations
    ``M(q) q̈ + c(q, q̇) + G(q) = τ + τ_dist - b q̇ - τ_coulomb`` of
    :mod:`two_link_env.dynamics` (with the thesis's Coriolis misprint corrected), integrated with
    RK4, ``substeps`` steps per control period ``dt`` (or ``"auto"``: chosen per arm and period
    from an embedded error estimate). The default task is the thesis's move from
    ``q0 = (-π/2, π/2)`` to ``qd = (π/2, -π/2)``, exactly π on each joint.

    By default the plant is ideal: the commanded torque is applied at once, exactly, and held
    over the period; ``q`` and ``dq`` are measured exactly. Each of these can be made real
    (all off by default): Coulomb friction with stiction (``params.coulomb``), an ``actuator``
    (transport delay, motor lag, torque-rate limit; :mod:`two_link_env.actuators`), a ``sensor``
    (encoder quantization, velocity by filtered difference, measurement delay;
    :mod:`two_link_env.sensors`) and ``joint_limits`` (stiff, damped stops;
    :mod:`two_link_env.joint_limits`). Controllers and agents see the sensor; rewards and
    ``info`` report the true state.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: normalized joint torques. The commanded torque is
    ``clip(a, -1, 1) * max_torque`` (see :func:`two_link_env.actions.action_to_torque`), which
    the actuator applies at the joint (the ideal actuator: at once and exactly);
    out-of-range finite actions are clipped, NaN or infinite actions raise ``ValueError``, and
    arrays that are not of a float or int dtype (strings, complex, bool, object) ``TypeError``.

    | Num | Action              | Min | Max | Unit                    |
    |-----|---------------------|-----|-----|-------------------------|
    | 0   | torque at joint 1   | -1  | 1   | fraction of max_torque  |
    | 1   | torque at joint 2   | -1  | 1   | fraction of max_torque  |

    ## Observation Space

    ``Box(OBS_DIM=16,)`` float32 (:mod:`two_link_env.observation`); "Inf" below means the largest
    float32 (the bound is finite, the values are always finite). ``q`` and ``dq`` are what the
    sensor reports (measurement noise, encoder steps, a difference velocity, a delay), and the
    other features are computed from them.

    | Num   | Observation                         | Min  | Max | Unit   |
    |-------|-------------------------------------|------|-----|--------|
    | 0-1   | cos q1, cos q2                      | -1   | 1   | -      |
    | 2-3   | sin q1, sin q2                      | -1   | 1   | -      |
    | 4-5   | q1, q2 (unwrapped)                  | -Inf | Inf | rad    |
    | 6-7   | dq1, dq2                            | -Inf | Inf | rad/s  |
    | 8-9   | reference qd1, qd2                  | -Inf | Inf | rad    |
    | 10-11 | reference velocity dqd1, dqd2       | -Inf | Inf | rad/s  |
    | 12-13 | reference acceleration ddqd1, ddqd2 | -Inf | Inf | rad/s² |
    | 14-15 | tracking error e = q - qd           | -Inf | Inf | rad    |

    ## Rewards

    Computed on the post-step state ``s_{t+1}`` (true, noise-free state); each term is reported
    in ``info`` with its weight and sign applied:

    | Term (info key)   | Formula                                           | Unit of the norm |
    |-------------------|---------------------------------------------------|------------------|
    | reward_tracking   | -reward_tracking_weight * ‖q - qd‖                | rad              |
    | reward_velocity   | -reward_velocity_weight * ‖dq - dqd‖²             | (rad/s)²         |
    | reward_control    | -reward_control_weight * ‖clip(a, -1, 1)‖²        | -                |
    | reward_divergence | -divergence_penalty on a diverged step, else 0    | -                |
    | reward_limit      | -joint_limits.penalty on a terminating contact    | -                |

    ``info`` also holds the true state (``q``, ``dq``), the reference (``qd``, ``dqd``,
    ``ddqd``), the time ``t``, the torque at the joint at the end of the step ``tau``, the
    command ``tau_cmd`` and the disturbance ``tau_dist`` (N·m), ``diverged``, and ``contact``
    (per joint: it touched a stop during the step), and the episode's plant (the ``params_*``
    keys, see Starting State). Values are NumPy values with a ``dtype``: ``t``, the reward terms
    and the parameters ``np.float64`` scalars, the pairs float64 arrays, the flags 0-d bool
    arrays. Every step has the same keys as the reset.

    ## Starting State

    Given by the task: ``"thesis"`` (default) starts at rest at ``(-π/2, π/2)``; ``"random"``
    draws start and target uniformly in ``[-π, π]`` per joint; ``"tracking"`` starts at rest on a
    sinusoidal reference. ``reset(options=...)`` overrides any of it exactly:
    ``{"q0": (q1, q2), "dq0": (dq1, dq2), "qd": (q1d, q2d), "params": ArmParams or dict}``
    (angles within ±1e6 rad, :data:`~two_link_env.tasks.MAX_ANGLE`; velocities within ±1e6 rad/s,
    :data:`~two_link_env.tasks.MAX_SPEED`; with joint limits, starts inside them). ``seed`` is
    ``None`` or an int >= 0. The actuator starts at zero torque with no command in its delay,
    the sensor with no earlier sample (a difference velocity reads 0 at first).

    The episode's true plant (``params``, a draw of ``randomization``, or ``options["params"]``)
    is in ``info`` on every step, one key per parameter
    (:data:`~two_link_env.plant_info.PARAMS_INFO_KEYS`):

    | Key                                | Value                                  | Unit      |
    |------------------------------------|----------------------------------------|-----------|
    | params_m1, params_m2               | masses of links 1, 2                   | kg        |
    | params_l1, params_l2               | lengths of links 1, 2                  | m         |
    | params_g                           | gravitational acceleration             | m/s²      |
    | params_friction1, params_friction2 | viscous friction of joints 1, 2        | N·m·s/rad |
    | params_coulomb1, params_coulomb2   | Coulomb friction of joints 1, 2        | N·m       |
    | params_lc1, params_lc2             | centres of mass, from the joints       | m         |
    | params_I1, params_I2               | inertias about the centres of mass     | kg·m²     |

    Each is an ``np.float64`` scalar; ``params_lc1``/``params_lc2`` are the centres of mass in
    use (``l1``/``l2`` for point masses).

    :func:`~two_link_env.plant_info.params_from_info` gives the ``ArmParams`` back:
    ``reset(options={"params": params_from_info(info)})`` replays the plant.

    ## Episode End

    * Termination: numerical divergence (non-finite state, ``|dq| > max_speed`` or
      ``|q| > 1e8`` rad); the previous state is kept (observations stay finite) and
      ``info["diverged"]`` is ``True``. With ``joint_limits.terminate``, also the first contact
      with a stop.
    * Truncation: after ``max_episode_steps = 1000`` steps (10 s at the default ``dt``), added by
      ``gym.make``'s ``TimeLimit``; the env itself always returns ``truncated=False``.

    ## Arguments

    ``gym.make("TwoLinkArm-v0", **kwargs)`` accepts these keywords (validated; bad values raise
    ``ValueError``/``TypeError`` naming the parameter):

    | Argument               | Default        | Unit       | Meaning (range)                       |
    |------------------------|----------------|------------|---------------------------------------|
    | dt                     | 0.01           | s          | control period, in [1e-6, 1]          |
    | substeps               | 2              | -          | RK4 steps per period, 1-1000, "auto"  |
    | params                 | ArmParams()    | -          | nominal plant (1 kg, 1 m, g = 9.8)    |
    | max_torque             | (200.0, 200.0) | N·m        | torque limit per joint, > 0           |
    | task                   | "thesis"       | -          | "thesis", "random", "tracking", obj   |
    | randomization          | None           | -          | ParamRandomization, per episode       |
    | disturbance            | None           | N·m        | disturbance(s), summed                |
    | observation_noise      | (0.0, 0.0)     | rad, rad/s | noise std on measured q, dq, [0, 1e6] |
    | reward_tracking_weight | 1.0            | 1/rad      | weight of ‖e‖, in [0, 1e6]            |
    | reward_velocity_weight | 0.01           | s²/rad²    | weight of ‖ė‖², in [0, 1e6]           |
    | reward_control_weight  | 0.01           | -          | weight of ‖a‖², in [0, 1e6]           |
    | divergence_penalty     | 100.0          | -          | lost on a diverged step, [0, 1e6]     |
    | max_speed              | 100.0          | rad/s      | speed counted as divergence, (0, 1e6] |
    | actuator               | Actuator()     | -          | delay, motor lag, rate limit (ideal)  |
    | sensor                 | Sensor()       | -          | encoder, velocity, delay (ideal)      |
    | joint_limits           | None           | rad        | ((lo1, hi1), (lo2, hi2)), stops       |
    | render_mode            | None           | -          | None, "human" or "rgb_array"          |

    The ranges keep every observation finite in float32 and every reward finite: together with
    the task's bounds (angles within ±1e6 rad, start speeds within ±1e6 rad/s, tracking
    frequencies up to 1 kHz, minimum-jerk moves 0 or at least 1 ms) no observation entry can
    exceed about 1e14, far below float32's 3.4e38. Values outside them are refused here, with the
    range in the message.

    Every keyword but ``render_mode`` is a field of :class:`~two_link_env.simulation.EnvConfig`
    (its plain data too: ``actuator={"delay": 1, "time_constant": 0.02}``).

    Integration error at the defaults (``dt=0.01``, ``substeps=2``): see the README (energy
    drift of the passive arm over 10 s, measured by ``tests/test_dynamics.py``). A fixed-substep
    run whose embedded error estimate passes 1e-4 rad in a substep warns once
    (:class:`~two_link_env.simulation.IntegrationWarning`).

    ## Version History

    * v0: Initial version.

    ## References

    * Z. Abbas, *Motion Control of Robotic Arm Manipulator Using PID and Sliding Mode Technique*,
      MS thesis, CUST Islamabad, 2018 (model in ch. 3; the errors corrected here are listed in
      :mod:`two_link_env.dynamics`).
    * J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall, 1991, ch. 7.

    Examples:
        >>> import gymnasium as gym
        >>> import two_link_env
        >>> from two_link_env import ParamRandomization, Sinusoid, UniformScale
        >>> env = gym.make(
        ...     "TwoLinkArm-v0",
        ...     randomization=ParamRandomization(m2=UniformScale(0.5, 2.0)),
        ...     disturbance=Sinusoid(amplitude=2.0, frequency=1.0),
        ... )
        >>> obs, info = env.reset(seed=0, options={"qd": (0.5, -0.5)})
        >>> obs.shape, info["qd"].tolist()
        ((16,), [0.5, -0.5])
        >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        >>> sorted(k for k in info if k.startswith("reward_"))  # doctest: +NORMALIZE_WHITESPACE
        ['reward_control', 'reward_divergence', 'reward_limit', 'reward_tracking',
         'reward_velocity']
    """

    # An instance attribute, as Gymnasium declares it: __init__ sets the per-env render_fps.
    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 100}  # noqa: RUF012

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        **kwargs: Unpack[EnvKwargs],
    ) -> None:
        """Build the env; every keyword is documented in the class's Arguments table."""
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {list(RENDER_MODES)}, got {render_mode!r}"
            )
        self.config = EnvConfig.from_kwargs("TwoLinkArmEnv", kwargs)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self.config.dt))}
        self.observation_space = observation_space()
        self.action_space = action_space()
        self._batch = ArmBatch(self.config, 1)
        limits = self.config.joint_limits
        self._stop_ends = limits is not None and limits.terminate
        self._renderer: ArmRenderer | None = None
        self._has_reset = False
        self._info = StepInfo(self._batch)

    @property
    def plant_params(self) -> ArmParams:
        """The true plant of the current episode (for analysis; controllers must not read it)."""
        return self._batch.params[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode; see the class docstring for ``options``.

        Raises:
            TypeError, ValueError: For a seed that is not ``None`` or an int >= 0, or invalid
                options; the env is then left exactly as it was.
        """
        seed = check_seed(seed)  # validate everything before the generator is reseeded
        parse_options(options, self.config)
        super().reset(seed=seed)
        episode = sample_episode(self.config, self.np_random, options)
        self._batch.load(0, episode)
        self._has_reset = True
        self._info.start(episode.params)
        if self.render_mode == "human":
            self.render()
        return self._batch.obs[0].copy(), self._info()

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one control period ``dt``.

        Raises:
            RuntimeError: Before the first :meth:`reset`.
            TypeError: If ``action`` is not a numeric (float or int) array; e.g. strings,
                complex, bool or object arrays.
            ValueError: For a shape other than ``(2,)`` or a NaN/infinite entry. A rejected
                step changes nothing.
        """
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        batch = self._batch
        # NaN/inf are refused by batch.step before any state changes (the kernel checks them)
        batch.action[0] = as_actions(action, (2,), check_finite=False)
        batch.step()
        if self.render_mode == "human":
            self.render()
        out = batch.out
        terminated = bool(batch.diverged[0]) or (
            self._stop_ends and bool((out[0, OUT_CONTACT] != 0.0).any())
        )
        return batch.obs[0].copy(), float(out[0, OUT.reward]), terminated, False, self._info()

    def render(self) -> NDArray[np.uint8] | None:
        """Draw the arm, the target pose and the applied torques (``rgb_array`` or ``human``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from two_link_env.rendering import ArmRenderer

            self._renderer = ArmRenderer(self.render_mode, fps=self.metadata["render_fps"])
        b = self._batch
        return self._renderer.draw(
            q=b.x[0, :2], qd=b.out[0, OUT_QD], tau=b.out[0, OUT_TAU],
            max_torque=self.config.max_torque, params=b.params[0], t=float(b.k[0] * self.dt),
        )  # fmt: skip

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
