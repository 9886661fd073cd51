"""Turning a policy *name* into a policy for a given env.

Names:

* a baseline factory name (``baselines.available()``: ``pid``, ``smc``, ``smc-bl``, ...), built
  for the env by ``baselines.make(name, env, nominal=...)`` with the scenario's nominal model;
* ``agent:PATH``: a trained agent of any algorithm (PPO, SAC, TD3; a run folder or its
  ``model.zip``) saved by ``two-link-arm train``, loaded by :func:`agents.policy.load`, which
  reads only the folder's ``agent.json`` and ``policy.npz`` and acts in NumPy; a folder without
  ``policy.npz`` is refused unless its pickles are trusted (:func:`policy_spec` with
  ``trust_pickle``, ``--trust-pickle``: then stable-baselines3 and torch read its ``model.zip``
  and ``vecnormalize.pkl``). ``ppo:PATH`` is the same (the name from when PPO was the only
  algorithm); results carry the name as given;
* ``ppo``, ``ppo-robust``, ``ppo-smooth`` and ``sac-robust``: the agents shipped with the
  package, if this install has them (:data:`agents.policy.shipped.SHIPPED_AGENTS`): ``ppo``
  trained on set points of the nominal arm, ``ppo-robust`` on a task mixture (set points, moving
  references, randomized masses, disturbances), ``ppo-smooth`` on that mixture on the randomized
  hardware plant, for smooth torques, ``sac-robust`` by SAC on ``ppo-robust``'s mixture;
* plug-ins (:mod:`agents.eval.plugins`): ``module.path:attr``, ``path/to/file.py:attr``, and the
  names that installed distributions add through the ``two_link_arm.policies`` entry points.

A policy returns actions normalized to the torque limit *it* was built for (its ``max_torque``
attribute, which every baseline and loaded agent has). When that differs from the env's limit —
an agent trained with 200 N·m evaluated on a thesis scenario whose limit is 1e4 N·m — the
actions are re-expressed for the env by :class:`TorqueRescaled`, so the torque applied is the
torque the policy meant, saturated at the policy's own limit.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

import baselines
from agents.eval import plugins
from agents.eval.policy_errors import PolicyError, UnknownPolicyError
from agents.policy import load
from agents.policy.network import NETWORK_FILE
from agents.policy.shipped import SHIPPED_AGENTS, shipped_agent_path
from agents.schema import did_you_mean
from two_link_env.actions import action_to_torque, torque_to_action
from two_link_env.params import ArmParams

AGENT_PREFIX: Final = "agent:"
"""Prefix of a trained agent's folder, any algorithm (``agent:runs/sac``)."""
PPO_PREFIX: Final = "ppo:"
"""The same as :data:`AGENT_PREFIX` (kept from when PPO was the only algorithm)."""
AGENT_PREFIXES: Final = (AGENT_PREFIX, PPO_PREFIX)


def agent_prefix(name: str) -> str | None:
    """The prefix (``agent:`` or ``ppo:``) ``name`` starts with, or ``None``."""
    return next((p for p in AGENT_PREFIXES if name.startswith(p)), None)


def prefixed_path(name: str) -> Path | None:
    """The path of ``agent:PATH`` (or ``ppo:PATH``); ``None`` for a name without the prefix."""
    prefix = agent_prefix(name)
    return None if prefix is None else Path(name[len(prefix) :])


def is_learned_name(name: str) -> bool:
    """Whether ``name`` names a trained agent: a shipped one, ``agent:PATH`` or ``ppo:PATH``."""
    return agent_prefix(name) is not None or name in SHIPPED_AGENTS


def agent_path(name: str) -> Path | None:
    """Where the agent ``name`` lives (``None``: not a learned name, or not shipped here)."""
    if name in SHIPPED_AGENTS:
        return shipped_agent_path(name)
    return prefixed_path(name)


def baseline_names() -> list[str]:
    """Factory names of the classical controllers."""
    return list(baselines.available())


def entry_point_names() -> list[str]:
    """The names installed distributions add (``two_link_arm.policies``), but the built-in ones.

    A built-in name (a baseline or a shipped agent) hides an entry point of the same name.
    """
    taken = {*baseline_names(), *SHIPPED_AGENTS}
    return [n for n in plugins.entry_points() if n not in taken]


def is_plugin(name: str) -> bool:
    """Whether ``name`` is a plug-in: ``module:attr``, ``file.py:attr`` or an entry point's name."""
    if is_learned_name(name) or name in baseline_names():
        return False
    return plugins.is_reference(name) or name in entry_point_names()


def policy_kind(name: str) -> str:
    """``"classical"`` (a baseline), ``"agent"`` (a trained agent) or ``"plug-in"``."""
    if is_learned_name(name):
        return "agent"
    return "plug-in" if is_plugin(name) else "classical"


def portable_name(name: str) -> str:
    """``name`` as sent to other processes: ``agent:PATH`` and plug-in files made absolute."""
    prefix = agent_prefix(name)
    if prefix is not None:
        return prefix + str(Path(name[len(prefix) :]).resolve())
    if is_plugin(name) and plugins.is_reference(name):
        return plugins.portable_name(name)
    return name


NOT_BY_DEFAULT: Final = ("mpc-ipopt",)
"""Policies ``compare`` leaves out unless named: ``mpc-ipopt``, the reference MPC, runs IPOPT
per arm and step (about 6-14 ms each here), minutes for the default comparison's thousands of
episodes; the batched ``mpc`` and ``mpc-of`` solve the same problem in microseconds."""


def available() -> list[str]:
    """Every name :func:`make_policy` accepts except ``agent:PATH`` and ``module:attr``."""
    names = baseline_names()
    names += [n for n in SHIPPED_AGENTS if shipped_agent_path(n) is not None]
    names += entry_point_names()
    return names


def is_classical(name: str) -> bool:
    """Whether ``name`` is a classical controller (a baseline), not a learned agent."""
    return name in baseline_names()


def rl_available() -> bool:
    """Whether the RL extra (stable-baselines3 and torch) is installed, without importing it."""
    return all(importlib.util.find_spec(m) is not None for m in ("stable_baselines3", "torch"))


def can_act(name: str) -> bool:
    """Whether policy ``name`` can be built in this install.

    A baseline or a plug-in always can (a plug-in that fails to load says why when it is
    built); a shipped agent can when its folder holds ``policy.npz`` (it acts in NumPy) or the
    RL extra is installed (stable-baselines3 and torch read its ``model.zip``).
    """
    if is_classical(name) or is_plugin(name):
        return True
    path = agent_path(name) if name in SHIPPED_AGENTS else None
    if path is None:
        return False
    return (path.parent / NETWORK_FILE).is_file() or rl_available()


def default_policies() -> list[str]:
    """``compare``'s default list: :func:`available` without :data:`NOT_BY_DEFAULT`.

    A shipped agent that this install cannot build (:func:`can_act`) is left out too.
    """
    return [n for n in available() if n not in NOT_BY_DEFAULT and can_act(n)]


def describe_valid() -> str:
    """One line listing the valid policy names (for error messages)."""
    return ", ".join(
        [*available(), "agent:PATH", "ppo:PATH", "module.path:attr", "path/to/file.py:attr"]
    )


def check_name(name: str) -> None:
    """Raise :class:`UnknownPolicyError` (listing the valid names) unless ``name`` resolves.

    ``agent:PATH`` is checked for the file's existence only; loading happens in
    :func:`make_policy`.
    A plug-in is imported (in this process) and its target checked
    (:func:`agents.eval.plugins.load_reference`).

    Raises:
        UnknownPolicyError: For a name that does not resolve.
        PolicyError: For a plug-in that fails to import or is no policy factory.
    """
    if not isinstance(name, str) or not name:
        raise UnknownPolicyError(f"a policy name must be a non-empty string, got {name!r}")
    path = prefixed_path(name)
    if path is not None:
        if not path.exists():
            raise UnknownPolicyError(f"policy {name!r}: no such file or folder {str(path)!r}")
        return
    if name in SHIPPED_AGENTS:
        if shipped_agent_path(name) is None:
            raise UnknownPolicyError(
                f"policy {name!r}: this install does not ship that agent; valid: {describe_valid()}"
            )
        return
    if name in baseline_names():
        return
    if plugins.is_reference(name):
        plugins.load_reference(name)
        return
    eps = plugins.entry_points()
    if name in eps:
        plugins.load_entry_point(name, eps[name])
        return
    raise UnknownPolicyError(
        f"unknown policy {name!r}{did_you_mean(name, available())}; valid: {describe_valid()}"
    )


def _load_plugin(name: str) -> Any:
    """The target of the plug-in ``name`` (a reference or an entry point's name)."""
    if plugins.is_reference(name):
        return plugins.load_reference(name)
    return plugins.load_entry_point(name, plugins.entry_points()[name])


@dataclass
class TorqueRescaled:
    """Re-express a policy's actions for an env with a different torque limit.

    The policy's action ``a`` means the torque ``clip(a) * policy_max_torque``; the env receives
    the action that makes it apply exactly that torque under ``env_max_torque``.
    """

    policy: Any
    policy_max_torque: tuple[float, float]
    env_max_torque: tuple[float, float]

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic=True
    ) -> tuple[NDArray[np.float32], Any]:
        """The wrapped policy's action, converted to the env's torque limit."""
        action, state = self.policy.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        tau = action_to_torque(action, self.policy_max_torque)
        return torque_to_action(tau, self.env_max_torque), state

    def reset(self) -> None:
        """Reset the wrapped policy."""
        self.policy.reset()

    @property
    def max_torque(self) -> tuple[float, float]:
        """The torque limit the policy acts under (its own)."""
        return self.policy_max_torque


@dataclass(frozen=True)
class NamedPolicy:
    """A policy built by ``factory(env, nominal)`` under a display ``name`` (reports, tables).

    Example: the thesis's own boundary layer, ``NamedPolicy("smc-bl (thesis phi)",
    lambda env, nominal: baselines.make("smc-bl", env, nominal=nominal, phi=0.01))``.
    """

    name: str
    factory: Any


RL_MODULES: Final = ("stable_baselines3", "torch")
"""What an agent folder without ``policy.npz`` needs to be read (the RL extra)."""


def _load_agent(name: str, path: Path, trust_pickle: bool = False) -> Any:
    try:  # stable-baselines3 and torch are imported only to read pickles (trust_pickle)
        return load(path, trust_pickle=trust_pickle)
    except ModuleNotFoundError as exc:
        if exc.name not in RL_MODULES:
            raise
        raise UnknownPolicyError(
            f"policy {name!r} needs the RL extra ({exc.name} is missing): "
            "pip install 'two-link-arm[rl]'"
        ) from None
    except (FileNotFoundError, ValueError) as exc:  # missing or damaged agent files
        raise UnknownPolicyError(f"policy {name!r}: {exc}") from None


def check_agent(name: str, trust_pickle: bool = False) -> None:
    """Load the agent ``name`` once if it is a learned one, so that a bad file fails up front.

    Raises:
        UnknownPolicyError: If the name does not resolve, or the agent's files are missing or
            damaged, or (without ``trust_pickle``) its folder has no ``policy.npz`` (the
            message names the file and says how to export it).
    """
    check_name(name)
    path = agent_path(name) if is_learned_name(name) else None
    if path is not None:
        _load_agent(name, path, trust_pickle)


@dataclass(frozen=True)
class PickledAgent:
    """Builds the agent of ``path``, reading its pickles (see :func:`policy_spec`).

    Attributes:
        name: The policy's name (``agent:PATH``), for messages.
        path: The agent folder or model, absolute (workers may run elsewhere).
    """

    name: str
    path: str

    def __call__(self, env: Any, nominal: ArmParams | None = None) -> Any:
        """The agent (the engine adapts it to ``env``'s torque limit)."""
        return _load_agent(self.name, Path(self.path), trust_pickle=True)


def policy_spec(name: str, trust_pickle: bool = False) -> str | NamedPolicy:
    """What the engine and its workers get for the policy ``name``.

    The name itself, except ``agent:PATH`` with ``trust_pickle``: then a :class:`NamedPolicy`
    of that name whose factory reads the folder's pickles if it has no ``policy.npz``. The
    trust travels with the policy to every worker process and Ray task, and the results carry
    the name as given.
    """
    given = prefixed_path(name)
    if not trust_pickle or given is None:
        return name
    path = given.resolve()
    return NamedPolicy(name, PickledAgent(name, str(path)))


def make_policy(name: str, env: Any, nominal: ArmParams | None = None) -> Any:
    """Build the policy called ``name`` for ``env``.

    Args:
        name: A baseline factory name, a shipped agent's name, ``agent:PATH`` (or ``ppo:PATH``)
            or a plug-in
            (``module:attr``, ``file.py:attr``, an entry point's name).
        env: The (wrapped) TwoLinkArm env the policy will act in; baselines take ``dt`` and the
            torque limit from ``env.unwrapped.config``.
        nominal: The controller's model of the plant (a scenario's ``nominal``); ``None`` keeps
            the env's nominal params. Ignored by learned agents.

    Returns:
        An object with ``predict`` and ``reset`` whose actions are normalized to ``env``'s limit.

    Raises:
        UnknownPolicyError: For a name that does not resolve (the valid names are listed).
        PolicyError: For a plug-in that cannot be imported or built.
    """
    check_name(name)
    if is_plugin(name):
        return adapt_to_env(plugins.build_plugin(name, _load_plugin(name), env, nominal), env)
    if is_learned_name(name):
        path = agent_path(name)
        if path is None:  # check_name refused a shipped name this install lacks
            raise UnknownPolicyError(f"policy {name!r}: this install does not ship it")
        policy = _load_agent(name, path)
    else:
        kwargs = {} if nominal is None else {"nominal": nominal}
        try:
            policy = baselines.make(name, env, **kwargs)
        except ImportError as exc:  # an optional extra (casadi for mpc) is missing
            raise UnknownPolicyError(f"policy {name!r}: {exc}") from None
    return adapt_to_env(policy, env)


def adapt_to_env(policy: Any, env: Any) -> Any:
    """Wrap ``policy`` in :class:`TorqueRescaled` if its ``max_torque`` differs from ``env``'s.

    A policy without a ``max_torque`` attribute is taken to act in the env's units as it is.

    Raises:
        UnknownPolicyError: If the policy was built for another control period ``dt`` (a trained
            agent acts at the period it was trained at).
    """
    own_dt = getattr(policy, "dt", None)
    env_dt = float(env.unwrapped.config.dt)
    if isinstance(own_dt, (int, float)) and not np.isclose(
        float(own_dt), env_dt, rtol=1e-9, atol=0.0
    ):
        raise UnknownPolicyError(
            f"policy {policy!r} acts at dt={float(own_dt):g} s, the scenario at dt={env_dt:g} s; "
            "evaluate it at its own control period"
        )
    env_limit = _pair(env.unwrapped.config.max_torque)
    own = policy_max_torque(policy, env)
    return policy if own == env_limit else TorqueRescaled(policy, own, env_limit)


def policy_max_torque(policy: Any, env: Any) -> tuple[float, float]:
    """The torque limit a built policy acts under (its own, else the env's)."""
    own = getattr(policy, "max_torque", None)
    return _pair(env.unwrapped.config.max_torque if own is None else own)


def _pair(value: Any) -> tuple[float, float]:
    """A per-joint pair of floats from a scalar or a pair."""
    a, b = np.broadcast_to(np.asarray(value, dtype=float), (2,))
    return (float(a), float(b))


__all__ = [
    "AGENT_PREFIX",
    "AGENT_PREFIXES",
    "NOT_BY_DEFAULT",
    "PPO_PREFIX",
    "RL_MODULES",
    "NamedPolicy",
    "PolicyError",
    "TorqueRescaled",
    "UnknownPolicyError",
    "adapt_to_env",
    "agent_path",
    "agent_prefix",
    "available",
    "baseline_names",
    "can_act",
    "check_name",
    "default_policies",
    "describe_valid",
    "entry_point_names",
    "is_classical",
    "is_learned_name",
    "is_plugin",
    "make_policy",
    "policy_kind",
    "policy_max_torque",
    "portable_name",
    "prefixed_path",
    "rl_available",
]
