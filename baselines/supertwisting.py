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

The policy runs at the env's period ``dt`` with the torque held (zero-order hold). By default
(``discretization="explicit"``, the factory name ``smc-st``) ``v`` is integrated by explicit
Euler, ``v_{k+1} = v_k - dt k2 sign(s_k)``, and ``u_k`` uses ``v_k``. Sampling turns the ideal
``s = 0`` into a small oscillation, of a different order than for ``smc``:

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

That oscillation is numerical chattering: ``sign(s_k)`` keeps flipping at the sampling rate, so
``v`` and the torque never rest. On ``thesis-nominal`` it makes joint 1's torque vary 4.1 times
as much as ``smc-bl``'s.

Implicit (backward-Euler) discretization
----------------------------------------

``discretization="implicit"`` (the factory name ``smc-st-implicit``) evaluates the switching
term and the integrator at the *next* value of ``s`` instead, as Brogliato, Polyakov and Efimov
("The implicit discretization of the super-twisting sliding-mode control algorithm", *IEEE
Trans. Automatic Control* 65(8), 2020) do after Acary and Brogliato's implicit first-order
sliding mode (*Systems & Control Letters* 59, 2010); Koch and Reichhartinger ("Discrete-time
equivalents of the super-twisting algorithm", *Automatica* 107, 2019) study this family of
discrete-time super-twisting laws. The controller predicts ``s̄ = s_{k+1}`` of the unperturbed
loop ``s_{k+1} = s_k + dt u_k`` and requires::

    u_k = -k1 |s̄|^½ sign(s̄) + v_{k+1},    v_{k+1} = v_k - dt k2 ξ,    ξ ∈ Sgn(s̄)

with the set-valued sign ``Sgn(0) = [-1, 1]``. Eliminating ``u_k`` and ``v_{k+1}``, ``s̄``
solves the generalized equation::

    s̄ + dt k1 |s̄|^½ sign(s̄) + dt² k2 Sgn(s̄) ∋ z,    z = s_k + dt v_k

whose left side is strictly increasing, so its solution is unique, and in closed form
(:meth:`SuperTwistingController.implicit_step`):

* ``|z| <= dt² k2``: ``s̄ = 0`` and ``ξ = z / (dt² k2)``, so ``v_{k+1} = u_k = -s_k / dt``;
* otherwise ``s̄ = sign(z) r²``, with ``r`` the positive root of ``r² + dt k1 r = |z| - dt² k2``,
  and ``ξ = sign(z)``.

What it changes (``tests/test_baselines_st.py`` checks each point):

* Without perturbation the discrete loop reaches ``s = 0`` exactly after finitely many steps
  and stays there (Brogliato et al. 2020), where the explicit loop oscillates forever: the
  numerical chattering is gone. On ``thesis-nominal`` joint 1's torque variation falls from
  4.1 to 1.06 times ``smc-bl``'s.
* The price is accuracy under a persistent perturbation ``ρ`` of ``ṡ``. Inside the zero set
  ``v`` is not integrated but re-selected, ``v_{k+1} = -s_k / dt``, so ``s`` settles at what the
  perturbation did over the last period: ``s_{k+1} ≈ dt ρ``, first order in ``dt`` where the
  explicit residual is second order. On ``thesis-disturbance`` (``|ρ2| <= 2`` rad/s² at the
  target) the tail ``max |s2|`` is ``2 dt`` (0.020 rad/s at ``dt = 0.01``, explicit 0.0056),
  while the torque varies only as much as the disturbance it cancels. Under model error the
  offset costs success: 96.8 % of 500 ``random-masses`` episodes against 100 % for the explicit
  law. Seeber and Andritsch (*Automatica* 173, 2025) propose an implicit discretization that
  keeps the ``O(L dt²)`` worst case; it is not implemented here.

``smc-st`` keeps the explicit law for that reason: it is the more accurate one whenever the
model is not exact, and the implicit one is a choice of smoothness over accuracy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Final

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

DISCRETIZATIONS: Final = ("explicit", "implicit")
"""Values of :attr:`SuperTwistingGains.discretization`."""


@dataclass(frozen=True, slots=True)
class SuperTwistingGains:
    """Super-twisting gains (validated; a scalar applies to both joints).

    Attributes:
        lam: Sliding-surface slope ``λ`` (1/s), > 0.
        perturbation_rate: Bound ``L`` on the derivative of the perturbation of ``ṡ``
            (rad/s³), > 0; sets ``k1 = 1.5 √L`` and ``k2 = 1.1 L`` unless they are given.
        k1: Gain on ``|s|^½ sign(s)`` (rad^½/s^(3/2)), > 0; ``None`` uses the rule.
        k2: Gain of ``v̇ = -k2 sign(s)`` (rad/s³), > 0; ``None`` uses the rule.
        discretization: How the law is sampled at ``dt``: ``"explicit"`` (forward Euler on
            the measured ``s``) or ``"implicit"`` (backward Euler, solved exactly; see the
            module docstring).
    """

    lam: Pair = (4.0, 4.0)
    perturbation_rate: Pair = (25.0, 25.0)
    k1: Pair | None = None
    k2: Pair | None = None
    discretization: str = "explicit"

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", positive_pair("lam", self.lam))
        rate = positive_pair("perturbation_rate", self.perturbation_rate)
        object.__setattr__(self, "perturbation_rate", rate)
        if self.k1 is not None:
            object.__setattr__(self, "k1", positive_pair("k1", self.k1))
        if self.k2 is not None:
            object.__setattr__(self, "k2", positive_pair("k2", self.k2))
        if self.discretization not in DISCRETIZATIONS:
            raise ValueError(
                f"discretization must be one of {DISCRETIZATIONS}, got {self.discretization!r}"
            )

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

    def implicit_step(
        self, s: ArrayLike, v: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One backward-Euler step of the law from ``s_k`` and ``v_k`` (rad/s, rad/s²).

        Solves ``s̄ + dt k1 |s̄|^½ sign(s̄) + dt² k2 Sgn(s̄) ∋ s_k + dt v_k`` for the predicted
        ``s̄ = s_{k+1}`` (see the module docstring) and returns it with the resulting
        ``u_k = (s̄ - s_k) / dt`` and ``v_{k+1}``, each with the shape of ``s``.
        """
        s = np.asarray(s, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        h, k1, k2 = self.dt, self._k1, self._k2
        z = s + h * v
        excess = np.maximum(np.abs(z) - h * h * k2, 0.0)
        b = h * k1
        root = 2.0 * excess / (b + np.sqrt(b * b + 4.0 * excess))  # √|s̄|, without cancellation
        s_next = np.sign(z) * root * root
        # ξ ∈ Sgn(s̄) is sign(z) where s̄ != 0; where s̄ = 0 it is z / (dt² k2), which makes
        # v_{k+1} = v_k - z / dt = -s_k / dt (written so, it is exactly 0 when s_k is)
        v_next = np.where(excess > 0.0, v - h * k2 * np.sign(z), -s / h)
        u = -k1 * root * np.sign(z) + v_next
        return s_next, u, v_next

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        de = obs["dq"] - obs["dqd"]
        s = de + self._lam * obs["e"]
        if self.gains.discretization == "implicit":
            _, u, memory_next = self.implicit_step(s, memory)
        else:
            sign = np.sign(s)
            u = -self._k1 * np.sqrt(np.abs(s)) * sign + memory
            memory_next = memory - self.dt * self._k2 * sign
        tau = inverse_dynamics(obs["q"], obs["dq"], obs["ddqd"] - self._lam * de + u, self.nominal)
        return tau, memory_next

    def __repr__(self) -> str:
        return (
            f"SuperTwistingController(k1={self.k1}, k2={self.k2}, lam={self.gains.lam}, "
            f"discretization={self.gains.discretization!r})"
        )
