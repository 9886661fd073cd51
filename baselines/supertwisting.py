r"""Super-twisting sliding-mode control: a second-order sliding mode with a continuous control.

The law
-------

The same feedback-linearizing form as :mod:`baselines.smc` (``e = q - qd``, ``ė = q̇ - q̇d``,
``s = ė + λ e``), with the switching term ``-K φ(s)`` replaced by the super-twisting
algorithm (Levant, "Sliding order and sliding accuracy in sliding mode control", *Int. J.
Control* 58(6), 1993)::

    τ = M̂(q) [q̈d - λ ė + u] + ĉ(q, q̇) + Ĝ(q) + b̂ q̇
    u = -k1 |s|^½ sign(s) + v,      v̇ = -k2 sign(s)

per joint, computed as ``inverse_dynamics(q, q̇, q̈d - λ ė + u, nominal)``. If the plant
differs from the model only by a perturbation ``ρ(t)`` of the sliding dynamics,
``ṡ = u + ρ``, and ``|ρ̇| <= L``, then ``s`` and ``ṡ`` reach 0 in finite time: the sign
switching acts on ``v̇``, so ``u`` (and the torque) is continuous, and the integrator ``v``
converges to ``-ρ``, cancelling a Lipschitz disturbance that a first-order sliding mode can only
dominate by switching.

Gains
-----

From the bound ``L`` on ``|ρ̇|`` (:attr:`SuperTwistingGains.perturbation_rate`, rad/s³ per
joint) the gains are ``k1 = 1.5 √L``, ``k2 = 1.1 L``: the rule that Levant gives with the
algorithm (1993; and "Higher-order sliding modes, differentiation and output-feedback
control", *Int. J. Control* 76(9/10), 2003), for which Moreno & Osorio ("Strict Lyapunov
functions for the super-twisting algorithm", *IEEE Trans. Automatic Control* 57(4), 2012)
give a Lyapunov proof of finite-time convergence (their quadratic, non-smooth Lyapunov function
also yields other admissible gain sets and a bound on the reaching time). Explicit ``k1``,
``k2`` override the rule.

The default ``L = 25`` rad/s³ covers the ``thesis-disturbance`` scenario with a margin of two:
there ``ρ = M⁻¹ τ_dist`` with ``τ_dist = 2 sin(2π t)`` N·m on both joints, and at the target
pose ``M⁻¹ (1, 1)ᵀ = (0, 1)`` (kg·m²)⁻¹, so ``|ρ̇2| <= 2 · 2π ≈ 12.6`` rad/s³ there.

Discrete time
-------------

The policy runs at the env's period ``dt`` with the torque held (zero-order hold); ``v`` is
integrated by explicit Euler, ``v_{k+1} = v_k - dt k2 sign(s_k)``, and ``u_k`` uses ``v_k``.
Sampling turns the ideal ``s = 0`` into a small oscillation, of a different order than for
``smc``:

* ``smc`` (``φ = sign``) moves ``s`` by about ``K dt`` every period: ``|s| = O(dt)`` and the
  torque jumps by ``2 M̂ K`` every step, whatever ``dt``.
* super-twisting is homogeneous of degree ``-1`` in ``(s, ṡ)`` with weights ``(2, 1)``; sampled
  at ``dt`` it keeps ``|s| <= μ0 dt²`` and ``|ṡ| <= μ1 dt`` once converged (Levant 1993, 2003),
  with constants set by the gains and ``L``. So halving ``dt`` divides the residual ``s`` (and
  the error ``e ≈ s / λ``) by about 4, and the torque's step-to-step changes (from ``v``'s
  ``k2 dt`` and from ``k1 |s|^½ = O(dt)``) by about 2: the torque's total variation per second
  stays roughly constant while its amplitude shrinks.
* As ``dt`` grows the residual grows like ``dt²``, and it stays a bounded oscillation: no
  condition like ``smc-bl``'s ``K dt / Φ <= 1`` exists, because there is no layer to step
  across. ``tests/test_baselines_st.py`` measures the tail ``max |s|`` on ``thesis-disturbance``
  at several ``dt`` and checks the ``dt²`` order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import Controller, FloatArray, Pair, positive_pair
from two_link_env.dynamics import inverse_dynamics
from two_link_env.observation import unpack
from two_link_env.params import ArmParams

K1_FACTOR = 1.5
"""``k1 = K1_FACTOR √L`` (Levant's rule)."""

K2_FACTOR = 1.1
"""``k2 = K2_FACTOR L`` (Levant's rule)."""


@dataclass(frozen=True, slots=True)
class SuperTwistingGains:
    """Super-twisting gains (validated; a scalar applies to both joints).

    Attributes:
        lam: Sliding-surface slope ``λ`` (1/s), > 0.
        perturbation_rate: Bound ``L`` on the derivative of the perturbation of ``ṡ``
            (rad/s³), > 0; sets ``k1 = 1.5 √L`` and ``k2 = 1.1 L`` unless they are given.
        k1: Gain on ``|s|^½ sign(s)`` (rad^½/s^(3/2)), > 0; ``None`` uses the rule.
        k2: Gain of ``v̇ = -k2 sign(s)`` (rad/s³), > 0; ``None`` uses the rule.
    """

    lam: Pair = (4.0, 4.0)
    perturbation_rate: Pair = (25.0, 25.0)
    k1: Pair | None = None
    k2: Pair | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", positive_pair("lam", self.lam))
        rate = positive_pair("perturbation_rate", self.perturbation_rate)
        object.__setattr__(self, "perturbation_rate", rate)
        if self.k1 is not None:
            object.__setattr__(self, "k1", positive_pair("k1", self.k1))
        if self.k2 is not None:
            object.__setattr__(self, "k2", positive_pair("k2", self.k2))

    @property
    def resolved_k1(self) -> Pair:
        """``k1``, from the rule ``1.5 √L`` when not given."""
        if self.k1 is not None:
            return self.k1
        return tuple(K1_FACTOR * math.sqrt(x) for x in self.perturbation_rate)  # type: ignore[return-value]

    @property
    def resolved_k2(self) -> Pair:
        """``k2``, from the rule ``1.1 L`` when not given."""
        if self.k2 is not None:
            return self.k2
        return tuple(K2_FACTOR * x for x in self.perturbation_rate)  # type: ignore[return-value]


SUPER_TWISTING_GAINS = SuperTwistingGains()
"""Default gains: ``λ = 4`` as the thesis's SMC, ``L = 25`` rad/s³ (see the module docstring),
so ``k1 = 7.5``, ``k2 = 27.5``. Not from the thesis."""


class SuperTwistingController(Controller):
    """Super-twisting sliding-mode tracking controller; see the module docstring.

    Memory per arm: the integrator ``v`` (2 values, rad/s²).

    Attributes:
        gains: The gains.
        k1: The resolved ``k1`` per joint.
        k2: The resolved ``k2`` per joint.
    """

    memory_size: ClassVar[int] = 2

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: SuperTwistingGains = SUPER_TWISTING_GAINS,
    ) -> None:
        """Build the controller.

        Args:
            dt: Control period (s), > 0: ``v`` is integrated at it.
            max_torque: Per-joint torque limit (N·m), > 0.
            nominal: The controller's model (``M̂``, ``ĉ``, ``Ĝ``, ``b̂``).
            gains: ``λ`` and ``L`` (or ``k1``, ``k2``).

        Raises:
            TypeError: If ``gains`` is not :class:`SuperTwistingGains`.
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        if not isinstance(gains, SuperTwistingGains):
            raise TypeError(f"gains must be SuperTwistingGains, got {type(gains).__name__}")
        self.gains = gains
        self.k1: Pair = gains.resolved_k1
        self.k2: Pair = gains.resolved_k2
        self._lam = np.array(gains.lam)
        self._k1 = np.array(self.k1)
        self._k2 = np.array(self.k2)

    def sliding_variable(self, observation: ArrayLike) -> FloatArray:
        """``s = ė + λ e`` (rad/s) for observation(s) of shape ``(..., 16)``."""
        obs = unpack(np.asarray(observation))
        return (obs["dq"] - obs["dqd"]) + self._lam * obs["e"]

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        de = obs["dq"] - obs["dqd"]
        s = de + self._lam * obs["e"]
        sign = np.sign(s)
        u = -self._k1 * np.sqrt(np.abs(s)) * sign + memory
        tau = inverse_dynamics(obs["q"], obs["dq"], obs["ddqd"] - self._lam * de + u, self.nominal)
        return tau, memory - self.dt * self._k2 * sign

    def __repr__(self) -> str:
        return f"SuperTwistingController(k1={self.k1}, k2={self.k2}, lam={self.gains.lam})"
