"""``make(name, env, **overrides)``: build a named controller for an env's configuration.

A name is added with :func:`register`, in one of two forms:

* **plain**: ``register(name, factory)``. The factory is a :class:`~baselines.base.Controller`
  subclass, another class with ``predict``/``reset``, or a function ``factory(env, nominal)``;
  :func:`build_policy` says how each is called.
* **with gains** (the built-in controllers): ``register(name, build, gains_type=...,
  default_gains=...)``, where ``build(config, nominal, gains, **options)`` takes the env's
  :class:`~two_link_env.simulation.EnvConfig`; the gains' fields become keyword overrides of
  :func:`make`.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any, Final

from baselines.adaptive import ADAPTIVE_GAINS, AdaptiveController, AdaptiveGains
from baselines.base import Controller
from baselines.ctc import CTC_GAINS, ComputedTorque, CTCGains
from baselines.mpc import MPC_GAINS, ModelPredictiveController, MPCGains
from baselines.mpc_ipopt import IPOPT_MPC_GAINS, IpoptMPC, IpoptMPCGains
from baselines.mpc_offset_free import OFFSET_FREE_MPC_GAINS, OffsetFreeMPC, OffsetFreeMPCGains
from baselines.pid import PID, THESIS_PID_GAINS, TORQUE_PID_GAINS, PIDGains
from baselines.smc import SlidingModeController, SMCGains
from baselines.supertwisting import (
    SUPER_TWISTING_GAINS,
    SuperTwistingController,
    SuperTwistingGains,
)
from two_link_env.actuators import Actuator
from two_link_env.config_data import from_data
from two_link_env.params import ArmParams
from two_link_env.simulation import EnvConfig

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


MPC_STEP_COST: Final = 6.0
"""Time of a batched MPC's evaluation against another controller's, env steps included: in a
one-process default ``compare`` (117 s) the iLQR solves took 35.5 s for the two MPCs, nine other
controllers 16.4 s, and the env 16 s for all 14 policies: about 19 s per MPC against 3 s."""
IPOPT_STEP_COST: Final = 2000.0
"""The same for ``mpc-ipopt``: 6-14 ms per arm and step, against microseconds."""


@dataclass(frozen=True)
class _Entry:
    summary: str
    gains_type: type[DataclassInstance] | None
    default_gains: Any
    options: dict[str, Any]
    build: Callable[..., Any]
    step_cost: float = 1.0

    @property
    def allowed(self) -> list[str]:
        if self.gains_type is None:
            return sorted({"nominal", *self.options})
        gain_fields = [f.name for f in fields(self.gains_type)]
        return sorted({"nominal", "gains", *gain_fields, *self.options})


def _pid(*, inertia_scaled: bool) -> Callable[..., Controller]:
    def build(config: EnvConfig, nominal: ArmParams, gains: PIDGains, **options: Any) -> PID:
        return PID(
            dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains,
            inertia_scaled=inertia_scaled, **options,
        )  # fmt: skip

    return build


def _smc(switching: str) -> Callable[..., Controller]:
    def build(config: EnvConfig, nominal: ArmParams, gains: SMCGains) -> SlidingModeController:
        return SlidingModeController(
            dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains,
            switching=switching,
        )  # fmt: skip

    return build


def _ctc(config: EnvConfig, nominal: ArmParams, gains: CTCGains) -> ComputedTorque:
    return ComputedTorque(dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains)


def _adaptive(config: EnvConfig, nominal: ArmParams, gains: AdaptiveGains) -> AdaptiveController:
    return AdaptiveController(
        dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains
    )


def _super_twisting(
    config: EnvConfig, nominal: ArmParams, gains: SuperTwistingGains
) -> SuperTwistingController:
    return SuperTwistingController(
        dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains
    )


FROM_ENV: Final = "env"
"""The ``actuator`` option's default: model the env's configured actuator."""


def _actuator_model(config: EnvConfig, actuator: Any) -> Actuator:
    """The actuator an MPC is told of.

    The env's (``"env"``), or an ``Actuator``, its plain data or ``None`` (the ideal actuator:
    the MPC then knows of no delay, lag or rate limit).
    """
    if isinstance(actuator, str) and actuator == FROM_ENV:
        return config.actuator
    return from_data(Actuator, actuator, "actuator")


def _mpc(
    config: EnvConfig, nominal: ArmParams, gains: MPCGains, actuator: Any
) -> ModelPredictiveController:
    return ModelPredictiveController(
        dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains,
        actuator=_actuator_model(config, actuator),
    )  # fmt: skip


def _mpc_offset_free(
    config: EnvConfig, nominal: ArmParams, gains: OffsetFreeMPCGains, actuator: Any
) -> OffsetFreeMPC:
    return OffsetFreeMPC(
        dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains,
        actuator=_actuator_model(config, actuator),
    )  # fmt: skip


def _mpc_ipopt(config: EnvConfig, nominal: ArmParams, gains: IpoptMPCGains) -> IpoptMPC:
    return IpoptMPC(dt=config.dt, max_torque=config.max_torque, nominal=nominal, gains=gains)


_SMC_DEFAULT = SMCGains()  # thesis λ, K; Φ = 2 K dt at the env's dt (see baselines.smc)

REGISTRY: Final[dict[str, _Entry]] = {
    "pid": _Entry(
        "thesis PID, tau = M(q) [Kp e - Kd dq + Ki int e], e = qd - q (Table 3.1 gains)",
        PIDGains, THESIS_PID_GAINS, {"anti_windup": True, "gravity_compensation": False},
        _pid(inertia_scaled=True),
    ),
    "pid-torque": _Entry(
        "per-joint torque PID with nominal gravity compensation",
        PIDGains, TORQUE_PID_GAINS, {"anti_windup": True, "gravity_compensation": True},
        _pid(inertia_scaled=False),
    ),
    "smc": _Entry(
        "sliding mode, phi = sign(s) (Table 4.1 lambda, K)",
        SMCGains, _SMC_DEFAULT, {}, _smc("sign"),
    ),
    "smc-bl": _Entry(
        "sliding mode with boundary layer, phi = sat(s/Phi), Phi = 2 K dt by default",
        SMCGains, _SMC_DEFAULT, {}, _smc("sat"),
    ),
    "smc-tanh": _Entry(
        "sliding mode, phi = tanh(s/Phi), Phi = 2 K dt by default",
        SMCGains, _SMC_DEFAULT, {}, _smc("tanh"),
    ),
    "smc-st": _Entry(
        "super-twisting sliding mode, u = -k1 |s|^0.5 sign(s) + v, v' = -k2 sign(s)",
        SuperTwistingGains, SUPER_TWISTING_GAINS, {}, _super_twisting,
    ),
    "smc-st-implicit": _Entry(
        "super-twisting sliding mode, implicit (backward-Euler) discretization: no numerical "
        "chattering",
        SuperTwistingGains, replace(SUPER_TWISTING_GAINS, discretization="implicit"), {},
        _super_twisting,
    ),
    "ctc": _Entry(
        "computed-torque PD, critically damped at 4 rad/s",
        CTCGains, CTC_GAINS, {}, _ctc,
    ),
    "mpc": _Entry(
        "nonlinear MPC on the nominal model and the env's actuator (delay, lag, rate limit), "
        "batched (control-limited iLQR, hard torque limits)",
        MPCGains, MPC_GAINS, {"actuator": FROM_ENV}, _mpc, MPC_STEP_COST,
    ),
    "mpc-of": _Entry(
        "offset-free MPC: mpc planning with an observed input disturbance (removes offsets)",
        OffsetFreeMPCGains, OFFSET_FREE_MPC_GAINS, {"actuator": FROM_ENV}, _mpc_offset_free,
        MPC_STEP_COST,
    ),
    "mpc-ipopt": _Entry(
        "the reference nonlinear MPC: the same problem by multiple shooting in CasADi/IPOPT",
        IpoptMPCGains, IPOPT_MPC_GAINS, {}, _mpc_ipopt, IPOPT_STEP_COST,
    ),
    "adaptive": _Entry(
        "Slotine-Li adaptive control, tau = Y a_hat - K_D s, a_hat' = -Gamma Y^T s, projected",
        AdaptiveGains, ADAPTIVE_GAINS, {}, _adaptive,
    ),
}  # fmt: skip
"""Factory names and how each is built."""


def register(
    name: str,
    build: Callable[..., Any],
    *,
    summary: str | None = None,
    gains_type: type[DataclassInstance] | None = None,
    default_gains: Any = None,
    options: dict[str, Any] | None = None,
    step_cost: float = 1.0,
) -> None:
    """Add a controller to the factory (see "How to add a controller" in :mod:`baselines`).

    Plain form, ``register(name, factory)``: ``factory`` is built by :func:`build_policy` (a
    :class:`~baselines.base.Controller` subclass, a class with ``predict``/``reset``, or
    ``factory(env, nominal)``); :func:`make` then takes ``nominal=`` and the ``options``.

    With gains: ``build(config, nominal, gains, **options)`` gets the env's
    :class:`~two_link_env.simulation.EnvConfig` (``config.dt``, ``config.max_torque``), the
    nominal model and a ``gains_type`` instance; :func:`make` takes ``gains=`` and each gains
    field as a keyword too.

    Args:
        name: The new factory name (must not be taken).
        build: The factory (plain form) or ``build(config, nominal, gains, **options)``.
        summary: One line for :func:`describe` (default: the first line of ``build``'s
            docstring).
        gains_type: The frozen gains dataclass; its fields become keyword overrides.
        default_gains: The gains used when ``make`` gets none (needs ``gains_type``).
        options: Extra keyword options of ``build`` with their defaults.
        step_cost: Its time per step against a built-in PID's with the env's step (> 0; the
            batched MPCs: 6): parallel evaluations start the costliest jobs first.

    Raises:
        ValueError: If ``name`` is taken or empty, or ``step_cost`` is not > 0.
        TypeError: If ``build`` is not callable, ``default_gains`` is not a ``gains_type``, or
            only one of the two is given.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if name in REGISTRY:
        raise ValueError(f"controller name {name!r} is taken; taken: {available()}")
    if not callable(build):
        raise TypeError(f"build must be a class or a function, got {type(build).__name__}")
    if not isinstance(step_cost, (int, float)) or not math.isfinite(step_cost) or step_cost <= 0:
        raise ValueError(f"step_cost must be a finite number > 0, got {step_cost!r}")
    if (gains_type is None) != (default_gains is None):
        raise TypeError("gains_type and default_gains go together: give both or neither")
    if gains_type is not None and not isinstance(default_gains, gains_type):
        raise TypeError(
            f"default_gains must be {gains_type.__name__}, got {type(default_gains).__name__}"
        )
    if summary is None:
        doc = inspect.getdoc(build) or ""
        summary = doc.strip().splitlines()[0] if doc.strip() else f"{name} (registered)"
    REGISTRY[name] = _Entry(
        summary, gains_type, default_gains, dict(options or {}), build, float(step_cost)
    )


def build_policy(factory: Any, env: Any, nominal: ArmParams, **options: Any) -> Any:
    """Build a policy from ``factory`` for ``env``, with the controller's model ``nominal``.

    ``factory`` is one of:

    * a :class:`~baselines.base.Controller` subclass: built as ``factory(dt=..., max_torque=...,
      nominal=nominal, **options)`` with the env's control period and torque limit;
    * another class with ``predict`` and ``reset``: ``factory(env, nominal, **options)``, or
      ``factory()`` if its constructor takes no argument;
    * a function: ``factory(env, nominal, **options)``.

    ``env`` is the env the policy will drive, as given (a Gymnasium env or vector env, an
    ``EnvConfig``, ...); :func:`env_config` reads its ``dt`` and ``max_torque``.

    Returns:
        The policy: an object with ``predict`` and ``reset``.

    Raises:
        TypeError: If ``factory`` is not callable, a class's constructor takes neither
            ``(env, nominal)`` nor nothing, or what it built lacks ``predict`` or ``reset``.
    """
    if isinstance(factory, type) and issubclass(factory, Controller):
        config = env_config(env)
        policy = factory(dt=config.dt, max_torque=config.max_torque, nominal=nominal, **options)
    elif isinstance(factory, type):
        missing = [m for m in ("predict", "reset") if not callable(getattr(factory, m, None))]
        if missing:
            raise TypeError(f"class {factory.__name__} has no {' or '.join(missing)}() method")
        signature = inspect.signature(factory)
        if _accepts(signature, (env, nominal), options):
            policy = factory(env, nominal, **options)
        elif _accepts(signature, (), options):
            policy = factory(**options)
        else:
            raise TypeError(
                f"class {factory.__name__} must be constructed as {factory.__name__}(env, "
                f"nominal) or {factory.__name__}(); its constructor is {signature}"
            )
    elif callable(factory):
        policy = factory(env, nominal, **options)
    else:
        raise TypeError(
            "a policy factory must be a class or a function factory(env, nominal), got "
            f"{type(factory).__name__}"
        )
    missing = [m for m in ("predict", "reset") if not callable(getattr(policy, m, None))]
    if missing:
        raise TypeError(
            f"{getattr(factory, '__name__', repr(factory))} built a {type(policy).__name__}, "
            f"which has no {' or '.join(missing)}() method"
        )
    return policy


def _accepts(signature: inspect.Signature, args: tuple[Any, ...], kwargs: dict[str, Any]) -> bool:
    try:
        signature.bind(*args, **kwargs)
    except TypeError:
        return False
    return True


def available() -> list[str]:
    """Names accepted by :func:`make`, sorted."""
    return sorted(REGISTRY)


def step_cost(name: str) -> float:
    """The registered time per step of controller ``name`` against a PID's (1 if unknown)."""
    entry = REGISTRY.get(name)
    return entry.step_cost if entry is not None else 1.0


def describe() -> dict[str, str]:
    """One-line description of each factory name."""
    return {name: REGISTRY[name].summary for name in available()}


def env_config(env: Any) -> EnvConfig:
    """The :class:`~two_link_env.simulation.EnvConfig` that ``env`` runs (or ``env`` itself).

    Accepts, wrapped or not:

    * an ``EnvConfig``, or its plain data (a mapping of env keywords, as in a config file);
    * a Gymnasium ``TwoLinkArmEnv`` or vector env (``.unwrapped.config``; a vector env of
      sub-envs, such as ``SyncVectorEnv``, through its public ``get_attr("config")``);
    * a stable-baselines3 ``VecEnv`` (``DummyVecEnv``, ``SubprocVecEnv``, ``VecNormalize``, the
      native adapter, ...) through its public ``get_attr("config", [0])``.

    Every arm of a vector env shares one configuration; the first one's is returned.

    Raises:
        TypeError: If no TwoLinkArm configuration is found.
        ValueError: For plain data with unknown keys or invalid values (the key is named).
    """
    if isinstance(env, EnvConfig):
        return env
    if isinstance(env, Mapping):
        return EnvConfig.from_dict(env)
    for candidate in (env, getattr(env, "unwrapped", None)):
        for config in (getattr(candidate, "config", None), _first_config(candidate)):
            if isinstance(config, EnvConfig):
                return config
    raise TypeError(
        "env must be a TwoLinkArm env or vector env (Gymnasium or stable-baselines3, wrapped or "
        f"not), an EnvConfig or a mapping of env keywords, got {type(env).__name__}"
    )


def _first_config(venv: Any) -> Any:
    """``config`` of the first sub-env of a vector env, by its public ``get_attr``; else ``None``.

    SB3's ``VecEnv.get_attr(name, indices)`` is told from Gymnasium's ``VectorEnv.get_attr(name)``
    by SB3's ``env_method``.
    """
    get_attr = getattr(venv, "get_attr", None)
    if not callable(get_attr):
        return None
    try:
        values = get_attr("config", [0]) if hasattr(venv, "env_method") else get_attr("config")
    except AttributeError:  # sub-envs that are not TwoLinkArm envs
        return None
    return values[0] if isinstance(values, (list, tuple)) and values else None


def make(name: str, env: Any, **overrides: Any) -> Any:
    """Build the controller ``name`` for ``env``.

    The control period, the torque limit and the **nominal** model come from the env's
    configuration (``env.unwrapped.config``: ``dt``, ``max_torque``, ``params``), never from the
    plant of an episode, which may be randomized. The MPCs (``mpc``, ``mpc-of``) also model the
    configured ``actuator`` (transport delay, motor lag, rate limit; a setting drawn per episode
    by its range's geometric centre, see :func:`baselines.mpc_model.model_actuator`).

    Args:
        name: One of :func:`available`.
        env: The env the controller will drive: a Gymnasium env or vector env, an SB3 VecEnv,
            an ``EnvConfig`` or its plain data (see :func:`env_config`).
        **overrides: ``nominal=ArmParams(...)`` (the controller's own model), ``gains=`` a gains
            object of the controller's type, single gain fields (``kp=``, ``k=``, ``phi=``, ...,
            applied on top of ``gains``), and per-controller options (``anti_windup=``,
            ``gravity_compensation=`` for the PIDs; ``actuator=`` for ``mpc`` and ``mpc-of``:
            ``"env"``, the default, an :class:`~two_link_env.actuators.Actuator` or its plain
            data, or ``None`` for an MPC that models an ideal actuator).

    Returns:
        The controller, ready for ``predict`` (a :class:`~baselines.base.Controller` for every
        built-in name; what the factory builds for a name registered in the plain form).

    Raises:
        ValueError: For an unknown name or override key (the message lists the valid ones).
        TypeError: For an override of the wrong type.
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown controller {name!r}; available: {available()}")
    entry = REGISTRY[name]
    unknown = sorted(set(overrides) - set(entry.allowed))
    if unknown:
        raise ValueError(
            f"unknown override(s) {unknown} for controller {name!r}; allowed: {entry.allowed}"
        )
    config = env_config(env)
    nominal = overrides.pop("nominal", config.params)
    if isinstance(nominal, dict):
        nominal = from_data(ArmParams, nominal, "nominal")
    if not isinstance(nominal, ArmParams):
        raise TypeError(f"nominal must be ArmParams or a dict, got {type(nominal).__name__}")
    if entry.gains_type is None:
        return build_policy(entry.build, env, nominal, **{**entry.options, **overrides})
    gains = overrides.pop("gains", entry.default_gains)
    if not isinstance(gains, entry.gains_type):
        raise TypeError(
            f"gains for {name!r} must be {entry.gains_type.__name__}, got {type(gains).__name__}"
        )
    gain_fields = {f.name for f in fields(entry.gains_type)}
    field_overrides = {k: overrides.pop(k) for k in list(overrides) if k in gain_fields}
    if field_overrides:
        gains = replace(gains, **field_overrides)
    options = {**entry.options, **overrides}
    return entry.build(config, nominal, gains, **options)
