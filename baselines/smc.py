r"""Sliding mode control of the two-link arm, its sampled boundary layer and gain design.

The law
-------

With ``e = q - qd`` (the observation's error), ``ė = q̇ - q̇d`` and ``s = ė + λ e``::

    τ = M̂(q) [q̈d - λ ė - K φ(s)] + ĉ(q, q̇) + Ĝ(q) + b̂ q̇

computed as ``inverse_dynamics(q, q̇, q̈d - λ ė - K φ(s), nominal)`` (the nominal friction
``b̂`` is 0 unless the nominal model has friction). If the model is exact the closed loop is
``ṡ = -K φ(s)`` per joint: ``s`` reaches 0 (or the layer) in finite time, then ``e`` decays as
``e^{-λ t}``. ``q̈d`` comes from the observation, so time-varying references are tracked.
Switching functions ``φ``: ``"sign"`` (the ideal law; chatters), ``"sat"`` (``sat(s/Φ)``:
``s/Φ`` inside the boundary layer ``|s| <= Φ``, ``sign(s)`` outside) and ``"tanh"``
(``tanh(s/Φ)``, smooth). Defaults are the thesis's Table 4.1: ``λ = (4, 4)``, ``K = (10, 4)``,
``Φ = (0.01, 0.01)`` (:data:`THESIS_SMC_GAINS`).

Thesis errors not copied (the saturation inside the layer, the mixed error signs):

* eq. 4.35 prints the saturation as 0 inside the boundary layer; it is ``s/Φ`` there (a 0 would
  switch the control off near the surface, not smooth it);
* the derivation mixes ``e = qd - q`` and ``e = q - qd`` and adds ``-K sign(s)`` at *torque*
  level, while its Lyapunov argument (``s ṡ <= -η |s|``) needs the switching term at
  *acceleration* level, multiplied by ``M̂``; as printed, the law drives ``s`` away from 0. The
  form above is the consistent one.

Discrete time: the boundary-layer condition
-------------------------------------------

The policy runs at the env's period ``dt`` and the torque is held over it (zero-order hold).
With an exact model (and ``M``, ``c``, ``G`` nearly constant over one period), ``q̈`` stays at
the commanded ``q̈d - λ ė_k - K φ(s_k)`` for the whole period; with ``q̈d`` constant over it,
integrating ``ė`` and ``e`` exactly over ``dt`` gives

    s_{k+1} = s_k - K dt (1 + λ dt / 2) φ(s_k) - (λ² dt² / 2) ė_k

* ``φ = sign``: every step moves ``s`` by ``K dt`` towards 0 and past it: ``s`` ends in a limit
  cycle of width about ``K dt`` around 0 and the torque jumps by ``2 M̂ K`` every period
  (chattering), whatever ``dt``.
* ``φ = sat(s/Φ)``, inside the layer: ``s_{k+1} = (1 - r) s_k`` plus the small, slowly
  varying ``ė`` term, with the ratio ``r = K dt (1 + λ dt / 2) / Φ ≈ K dt / Φ``. The sampled
  loop is monotone (no sign change, no chattering) for ``r < 1``, deadbeat at ``r = 1``,
  oscillating but stable for ``1 < r < 2``, and unstable for ``r > 2``: ``s`` is thrown out of
  the layer and the law chatters like ``sign``. The thesis's ``Φ = 0.01`` with ``K = 10`` at
  ``dt = 0.01`` gives ``r = 10``: its boundary layer does not work at the default period (it
  needs ``dt <= 0.001`` s).

Checked on the env (``tests/test_baselines_claims.py``): started inside the layer on the
target (``e = 0``, so ``ė = s``), the measured ``s_{k+1}/s_k`` equals
``1 - r (1 + λ dt/2) - λ² dt²/2`` to about 0.001 for ``r`` from 0.25 to 2.5 at ``dt = 0.01``,
and lasting chattering appears exactly past ``r = 2`` (1.9 settles, 2.1 chatters).

**Condition used here**: ``K dt / Φ <= 1`` per joint (:func:`layer_ratio`), i.e. ``Φ >= K dt``;
:class:`SlidingModeController` emits a :class:`DiscreteTimeWarning` when a ``"sat"`` or
``"tanh"`` configuration violates it. ``tanh`` has the same slope ``1/Φ`` at 0, so the same
condition. The default layer (``SMCGains.phi = None``, what the factory's ``smc-bl`` uses) is
``Φ = K dt / r*`` with ``r* =`` :data:`BOUNDARY_LAYER_RATIO` ``= 0.5``, i.e. ``Φ = 2 K dt``:
``s`` halves every period, and a plant whose inertia is up to twice smaller than the model (which
multiplies the effective ``K`` by up to 2) still stays monotone. The price of a thick layer is
precision: inside it the law is a linear loop of gain ``K/Φ = r*/dt``, so an unmodelled
acceleration ``d`` leaves ``s ≈ d Φ / K`` and ``e ≈ s / λ``.

Gain design
-----------

:func:`design_switching_gains` picks ``K`` from bounds on the plant relative to the nominal
model and on the disturbance (Slotine & Li, *Applied Nonlinear Control*, 1991, §7.2–7.4); the
derivation is in its docstring.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.base import (
    Controller,
    FloatArray,
    Pair,
    non_negative_pair,
    positive_number,
    positive_pair,
)
from two_link_env.dynamics import coriolis, friction_torque, gravity, inverse_dynamics, mass_matrix
from two_link_env.observation import unpack
from two_link_env.params import ArmParams

SWITCHING_FUNCTIONS: Final = ("sign", "sat", "tanh")
"""Names of the switching functions ``φ``."""

BOUNDARY_LAYER_RATIO: Final = 0.5
"""Target ``r* = K dt / Φ`` of the default boundary layer (``Φ = 2 K dt``)."""


class DiscreteTimeWarning(UserWarning):
    """A boundary layer too thin for the control period: ``K dt / Φ > 1`` (see the module)."""


@dataclass(frozen=True, slots=True)
class SMCGains:
    """Sliding-mode gains (validated; a scalar applies to both joints).

    Attributes:
        lam: Sliding-surface slope ``λ`` (1/s), > 0.
        k: Switching gain ``K`` (rad/s²), > 0.
        phi: Boundary-layer thickness ``Φ`` (rad/s), > 0; ``None`` means the discrete-time
            default ``K dt / BOUNDARY_LAYER_RATIO`` at the controller's ``dt``. Unused by
            ``"sign"``.
    """

    lam: Pair = (4.0, 4.0)
    k: Pair = (10.0, 4.0)
    phi: Pair | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", positive_pair("lam", self.lam))
        object.__setattr__(self, "k", positive_pair("k", self.k))
        if self.phi is not None:
            object.__setattr__(self, "phi", positive_pair("phi", self.phi))


THESIS_SMC_GAINS = SMCGains(lam=(4.0, 4.0), k=(10.0, 4.0), phi=(0.01, 0.01))
"""Thesis Table 4.1 values, boundary layer included (too thin at ``dt = 0.01``: ``K dt/Φ = 10``)."""


def layer_ratio(k: ArrayLike, phi: ArrayLike, dt: float) -> Pair:
    """The sampled boundary-layer ratio ``r = K dt / Φ`` per joint (stable, monotone if <= 1).

    Args:
        k: Switching gain per joint (rad/s²), > 0.
        phi: Boundary-layer thickness per joint (rad/s), > 0.
        dt: Control period (s), > 0.
    """
    k, phi = positive_pair("k", k), positive_pair("phi", phi)
    dt = positive_number("dt", dt)
    return (k[0] * dt / phi[0], k[1] * dt / phi[1])


def discrete_boundary_layer(k: ArrayLike, dt: float, ratio: float = BOUNDARY_LAYER_RATIO) -> Pair:
    """The boundary layer ``Φ = K dt / ratio`` that gives the sampled ratio ``ratio``.

    Args:
        k: Switching gain per joint (rad/s²), > 0.
        dt: Control period (s), > 0.
        ratio: Target ``K dt / Φ``, in (0, 1] for a monotone loop.
    """
    k = positive_pair("k", k)
    dt = positive_number("dt", dt)
    ratio = positive_number("ratio", ratio)
    if ratio > 1.0:
        raise ValueError(f"ratio must be in (0, 1] (monotone sampled loop), got {ratio}")
    return (k[0] * dt / ratio, k[1] * dt / ratio)


class SlidingModeController(Controller):
    """Sliding-mode tracking controller (memoryless); see the module docstring.

    Attributes:
        gains: The gains, with ``phi`` resolved (never ``None``).
        switching: ``"sign"``, ``"sat"`` or ``"tanh"``.
    """

    memory_size: ClassVar[int] = 0

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: SMCGains | None = None,
        switching: str = "sat",
    ) -> None:
        """Build the controller.

        Args:
            dt: Control period (s), > 0.
            max_torque: Per-joint torque limit (N·m), > 0.
            nominal: The controller's model (``M̂``, ``ĉ``, ``Ĝ``, ``b̂``).
            gains: ``λ``, ``K``, ``Φ``; ``None`` is ``SMCGains()`` (thesis ``λ``, ``K`` and the
                discrete-time default ``Φ``).
            switching: One of :data:`SWITCHING_FUNCTIONS`.

        Raises:
            TypeError: If ``gains`` is not :class:`SMCGains`.
            ValueError: If ``switching`` is unknown.

        Warns:
            DiscreteTimeWarning: If ``switching`` is ``"sat"``/``"tanh"`` and ``K dt / Φ > 1``.
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        gains = SMCGains() if gains is None else gains
        if not isinstance(gains, SMCGains):
            raise TypeError(f"gains must be SMCGains, got {type(gains).__name__}")
        if switching not in SWITCHING_FUNCTIONS:
            raise ValueError(
                f"switching must be one of {list(SWITCHING_FUNCTIONS)}, got {switching!r}"
            )
        phi = gains.phi
        if phi is None:
            phi = discrete_boundary_layer(gains.k, self.dt)
            gains = replace(gains, phi=phi)
        self.gains = gains
        self.switching = switching
        if switching != "sign":
            ratio = layer_ratio(gains.k, phi, self.dt)
            if max(ratio) > 1.0:
                warnings.warn(
                    f"boundary layer phi={gains.phi} is too thin for dt={self.dt} s with "
                    f"k={gains.k}: K*dt/phi = ({ratio[0]:.3g}, {ratio[1]:.3g}) > 1, so the "
                    "sampled loop inside the layer oscillates (>1) or is unstable (>2) and the "
                    "torque chatters; use phi >= K*dt (default phi = 2*K*dt)",
                    DiscreteTimeWarning,
                    stacklevel=2,
                )
        self._lam = np.array(gains.lam)
        self._k = np.array(gains.k)
        self._phi = np.array(gains.phi)

    def switching_function(self, s: ArrayLike) -> FloatArray:
        """``φ(s)`` per joint for sliding variables ``s`` of shape ``(..., 2)``."""
        s = np.asarray(s, dtype=np.float64)
        if self.switching == "sign":
            return np.sign(s)
        if self.switching == "sat":
            return np.clip(s / self._phi, -1.0, 1.0)
        return np.tanh(s / self._phi)

    def sliding_variable(self, observation: ArrayLike) -> FloatArray:
        """``s = ė + λ e`` (rad/s) for observation(s) of shape ``(..., 16)``."""
        obs = unpack(np.asarray(observation))
        return (obs["dq"] - obs["dqd"]) + self._lam * obs["e"]

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        e, de = obs["e"], obs["dq"] - obs["dqd"]
        s = de + self._lam * e
        v = obs["ddqd"] - self._lam * de - self._k * self.switching_function(s)
        return inverse_dynamics(obs["q"], obs["dq"], v, self.nominal), memory

    def __repr__(self) -> str:
        return f"SlidingModeController(switching={self.switching!r}, gains={self.gains})"


@dataclass(frozen=True, slots=True)
class SlidingDesign:
    """What :func:`design_switching_gains` found (all bounds over the sampled region).

    Attributes:
        gains: The designed gains (``k`` satisfies the sliding condition with margin ``eta``).
        input_gain_error: ``D``, bound on ``|Δ_ij|`` with ``M⁻¹ = (I + Δ) M̂⁻¹`` (2×2, rows are
            joints).
        drift_bound: ``F``, bound per joint on the model-error and disturbance acceleration that
            the switching term must beat (rad/s²).
        eta: The margin ``η`` (rad/s²).
    """

    gains: SMCGains
    input_gain_error: tuple[Pair, Pair]
    drift_bound: Pair
    eta: Pair


def _factor_range(name: str, value: Any) -> Pair:
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        value = (1.0, value) if value >= 1.0 else (value, 1.0)
    lo, hi = positive_pair(name, value)
    if lo > hi:
        raise ValueError(f"{name} must be (low, high) with low <= high, got {value!r}")
    return lo, hi


def design_switching_gains(
    nominal: ArmParams,
    *,
    mass_factor: float | Pair = 1.0,
    length_factor: float | Pair = 1.0,
    common_mass_factor: bool = False,
    disturbance: float | Pair = 0.0,
    max_speed: float | Pair = 4.0 * np.pi,
    max_reference_speed: float | Pair = 0.0,
    max_reference_acceleration: float | Pair = 0.0,
    lam: float | Pair = (4.0, 4.0),
    eta: float | Pair = (1.0, 1.0),
    phi: float | Pair | None = None,
    grid: int = 36,
    factor_samples: int = 5,
) -> SlidingDesign:
    r"""Switching gains ``K`` that satisfy the sliding condition for a family of plants.

    Derivation (Slotine & Li 1991, §7.2 for one input and §7.4 for several). Write the plant as
    ``q̈ = f(q, q̇) + B(q) (τ + d)`` with ``B = M⁻¹``, ``f = -M⁻¹ (c + G + b q̇)`` and a
    disturbance ``|d_j| <= d̄_j``; the nominal model gives ``B̂ = M̂⁻¹`` and ``f̂``. The law of
    :class:`SlidingModeController` is ``τ = B̂⁻¹ (q̈r - f̂ - K sgn(s))`` with
    ``q̈r = q̈d - λ ė``. Writing ``B = (I + Δ) B̂``, i.e. ``Δ = M⁻¹ M̂ - I``,

        ṡ = q̈ - q̈r = (f - f̂) + Δ (q̈r - f̂) + B d - (I + Δ) K sgn(s).

    Per joint ``i``, with ``D_ij >= |Δ_ij|``,

        s_i ṡ_i <= |s_i| [ |(f - f̂)_i + Σ_j Δ_ij (q̈r - f̂)_j| + Σ_j |B_ij| d̄_j
                          - (1 - D_ii) k_i + Σ_{j≠i} D_ij k_j ].

    So the sliding condition ``s_i ṡ_i <= -η_i |s_i|`` holds wherever

        (1 - D_ii) k_i - Σ_{j≠i} D_ij k_j >= F_i + η_i,

    with ``F_i`` the largest value of the first two terms over the operating region. This
    function computes ``D`` and ``F`` on a grid: ``q1, q2`` over a full turn (``grid`` points
    each), ``q̇`` at the corners and centre of ``[-max_speed, max_speed]²``, ``q̈d + λ q̇d`` at
    the corners of its box (the expression is affine in it), and ``m1, m2`` (``l1, l2``) at
    ``factor_samples`` values across ``mass_factor`` (``length_factor``) times the nominal ones;
    ``g`` and friction are taken as known. It then solves the 2×2 system with equality, which has
    a positive solution exactly when ``I - D`` (off-diagonal signs flipped) is a nonsingular
    M-matrix (``D_ii < 1`` and ``(1 - D_11)(1 - D_22) > D_12 D_21``): the input gain must be
    known well enough for any constant ``K`` to dominate the coupling.

    The region is sampled, not bounded analytically: keep ``eta`` as the margin for what falls
    between grid points. The guarantee holds only while ``|q̇|`` stays below ``max_speed``; on
    the surface ``ė = -λ e``, so a set-point move of size ``Δq`` needs about
    ``max_speed >= λ Δq`` (the default ``4π`` covers the thesis move with ``λ = 4``).

    Args:
        nominal: The controller's model.
        mass_factor: Plant masses within ``(low, high)`` times the nominal ones; one number
            ``a`` means ``(1, a)`` (or ``(a, 1)`` if ``a < 1``).
        length_factor: The same for the link lengths.
        common_mass_factor: ``True``: one factor scales both masses (a payload that makes the
            whole arm heavier, as in the thesis's 10 kg test); ``False``: ``m1`` and ``m2`` vary
            independently across ``mass_factor``, which allows far larger inertia-coupling
            errors.
        disturbance: Bound on the external torque per joint (N·m), >= 0.
        max_speed: Bound on ``|q̇|`` per joint (rad/s), >= 0.
        max_reference_speed: Bound on ``|q̇d|`` per joint (rad/s), >= 0.
        max_reference_acceleration: Bound on ``|q̈d|`` per joint (rad/s²), >= 0.
        lam: Sliding-surface slope ``λ`` (1/s), > 0.
        eta: Margin ``η`` (rad/s²), > 0: ``s`` reaches 0 within ``|s(0)|/η``.
        phi: Boundary layer of the returned gains (``None``: the discrete-time default).
        grid: Grid points per joint angle, >= 4.
        factor_samples: Samples per uncertain parameter, >= 2.

    Returns:
        A :class:`SlidingDesign` whose ``gains`` go to :class:`SlidingModeController`.

    Raises:
        ValueError: On invalid bounds, or if no constant ``K`` satisfies the condition.
    """
    if not isinstance(nominal, ArmParams):
        raise TypeError(f"nominal must be ArmParams, got {type(nominal).__name__}")
    masses = _factor_range("mass_factor", mass_factor)
    lengths = _factor_range("length_factor", length_factor)
    d_bar = np.array(non_negative_pair("disturbance", disturbance))
    v_bar = np.array(non_negative_pair("max_speed", max_speed))
    vd_bar = np.array(non_negative_pair("max_reference_speed", max_reference_speed))
    ad_bar = np.array(non_negative_pair("max_reference_acceleration", max_reference_acceleration))
    lam_arr = np.array(positive_pair("lam", lam))
    eta_arr = np.array(positive_pair("eta", eta))
    for name, value, low in (("grid", grid, 4), ("factor_samples", factor_samples, 2)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an int >= {low}, got {value!r}")

    angles = np.linspace(-np.pi, np.pi, int(grid), endpoint=False)
    q = np.stack(np.meshgrid(angles, angles, indexing="ij"), -1).reshape(-1, 1, 1, 2)
    dq = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=2))) * v_bar
    dq = dq.reshape(1, -1, 1, 2)
    w_bar = ad_bar + lam_arr * vd_bar  # q̈r = w - λ q̇ with |w| <= w_bar
    w = np.array(list(itertools.product((-1.0, 1.0), repeat=2))) * w_bar
    ddqr = w.reshape(1, 1, -1, 2) - lam_arr * dq

    def drift(p: ArmParams) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
        minv = np.linalg.inv(mass_matrix(q, p))
        rhs = -(coriolis(q, dq, p) + gravity(q, p)) + friction_torque(dq, p)
        return minv, np.einsum("...ij,...j->...i", minv, rhs)

    m_hat = mass_matrix(q, nominal)
    _, f_hat = drift(nominal)

    def samples(rng: Pair) -> FloatArray:
        return np.unique(np.linspace(rng[0], rng[1], int(factor_samples)))

    d_mat = np.zeros((2, 2))
    f_bound = np.zeros(2)
    mass_pairs = (
        [(a, a) for a in samples(masses)]
        if common_mass_factor
        else list(itertools.product(samples(masses), repeat=2))
    )
    for (a1, a2), b1, b2 in itertools.product(mass_pairs, samples(lengths), samples(lengths)):
        plant = replace(
            nominal, m1=nominal.m1 * a1, m2=nominal.m2 * a2, l1=nominal.l1 * b1, l2=nominal.l2 * b2
        )
        minv, f = drift(plant)
        delta = minv @ m_hat - np.eye(2)
        d_mat = np.maximum(d_mat, np.abs(delta).max(axis=(0, 1, 2)))
        model_error = (f - f_hat) + np.einsum("...ij,...j->...i", delta, ddqr - f_hat)
        dist = np.abs(minv) @ d_bar
        f_bound = np.maximum(
            f_bound, np.abs(model_error).max(axis=(0, 1, 2)) + dist.max(axis=(0, 1, 2))
        )

    a = np.eye(2) - d_mat  # 1 - D_ii on the diagonal, -D_ij off it
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    if a[0, 0] <= 0.0 or a[1, 1] <= 0.0 or det <= 0.0:
        raise ValueError(
            "no constant switching gain satisfies the sliding condition: the input-gain error "
            f"bound D = {d_mat.round(3).tolist()} needs D_ii < 1 and (1-D11)(1-D22) > D12*D21; "
            "narrow mass_factor/length_factor"
        )
    k = np.linalg.solve(a, f_bound + eta_arr)
    phi_pair = None if phi is None else positive_pair("phi", phi)
    gains = SMCGains(lam=tuple(lam_arr.tolist()), k=tuple(k.tolist()), phi=phi_pair)
    return SlidingDesign(
        gains=gains,
        input_gain_error=(tuple(d_mat[0].tolist()), tuple(d_mat[1].tolist())),
        drift_bound=tuple(f_bound.tolist()),
        eta=tuple(eta_arr.tolist()),
    )
