r"""Slotine–Li adaptive tracking control of the point-mass arm: composite update, projection.

Linear parametrization
----------------------

For point masses at the link ends the arm's dynamics are linear in five parameters
(:data:`PARAMETER_NAMES`)::

    a = (m1 lc1² + I1 + m2 l1², m2 lc2² + I2, m2 l1 lc2, (m1 lc1 + m2 l1) g, m2 lc2 g)

(:func:`two_link_env.dynamics.base_parameters`; for point masses at the tips, ``lc = l`` and
``I = 0``, this is ``((m1+m2) l1², m2 l2², m2 l1 l2, (m1+m2) g l1, m2 g l2)``).

With ``c2 = cos q2``, ``s2 = sin q2``, ``s1 = sin q1``, ``s12 = sin(q1+q2)``:

* ``M = [[a1 + a2 + 2 a3 c2, a2 + a3 c2], [a2 + a3 c2, a2]]``,
* ``C = a3 s2 [[-q̇2, -(q̇1+q̇2)], [q̇1, 0]]`` (the Christoffel form: ``C q̇`` is the
  Coriolis vector ``c`` of the model and ``Ṁ - 2C`` is skew-symmetric,
  see :func:`two_link_env.dynamics.coriolis_matrix`),
* ``G = [-a4 s1 - a5 s12, -a5 s12]``.

So for any ``q, q̇`` and any reference velocity and acceleration ``q̇r, q̈r``,
``M q̈r + C q̇r + G = Y(q, q̇, q̇r, q̈r) a`` with the ``2×5`` regressor (:func:`regressor`)::

    Y = [[q̈r1, q̈r1 + q̈r2, c2 (2 q̈r1 + q̈r2) - s2 (q̇2 q̇r1 + (q̇1+q̇2) q̇r2), -s1, -s12],
         [0,    q̈r1 + q̈r2, c2 q̈r1 + s2 q̇1 q̇r1,                              0,   -s12]]

The skew-symmetry matters: the proof below uses ``sᵀ(Ṁ - 2C)s = 0``. Another factorization
of the same vector ``c`` (``C' q̇ = c`` with ``Ṁ - 2C'`` not skew) makes ``Y a`` a valid
computed torque on the reference but breaks the Lyapunov argument.

The law
-------

With ``e = q - qd``, ``ė = q̇ - q̇d``, ``s = ė + Λ e``, ``q̇r = q̇d - Λ e`` and
``q̈r = q̈d - Λ ė`` (so ``s = q̇ - q̇r``)::

    τ = Y(q, q̇, q̇r, q̈r) â - K_D s + b̂ q̇
    â̇ = -Γ (χ Yᵀ s + κ Wᵀ ε / m²),    ε = W â - τ_f,    m² = 1 + tr(W Γ Wᵀ)

``b̂`` is the nominal model's viscous friction (0 by default), taken as known. The first term
of the update is Slotine and Li's tracking-error law (*Applied Nonlinear Control*, 1991, §9.2;
``χ = 1`` while no commanded torque is beyond its limit, below). The second is the
torque-prediction error that makes it their *composite* law ("Composite adaptive control of
robot manipulators", *Automatica* 25(4), 1989; ``κ`` = :attr:`AdaptiveGains.prediction_rate`):
``τ_f`` is the applied torque passed through the filter ``λf / (p + λf)``, and ``W`` the
regressor that predicts it, ``W a = τ_f``, built without the acceleration from Lagrange's
equations in momentum form, ``τ = d/dt(Z a) + Q a + b̂ q̇`` (:func:`lagrangian_regressors`)::

    W = λf (Z - Z_f) + Q_f,    τ_f = filter of (τ_applied - b̂ q̇)

with ``Z_f``, ``Q_f`` the filtered ``Z``, ``Q`` (``Z_f`` started at ``Z(0)``, the rest at 0,
so that ``W a = τ_f`` from the first sample on). So ``ε = W ã`` with ``ã = â - a``: zero when
the estimate is right, whatever the tracking error. With an exact friction term,
``M ṡ + C s + K_D s = Y ã``, and ``V = ½ sᵀ M s + ½ ãᵀ Γ⁻¹ ã`` has
``V̇ = -sᵀ K_D s - κ |W ã|² / m² <= 0``: ``s -> 0`` and hence ``e -> 0`` for any constant
plant of this form, whatever the initial estimate, without ``â`` necessarily converging to
``a`` (that needs a persistently exciting motion). With ``V = ½ sᵀ M s`` a correction at torque
level is sound; it is the thesis's ``V = ½ sᵀ s`` that needs its switching term at acceleration
level.

Why the prediction term
-----------------------

On ``random-targets``, where the model is exact, the tracking-error law alone
(``prediction_rate=0``) fails 100 of 500 episodes (seeds 9000-9499). The cause is not the
model but the step: at the start ``s = Λ e0`` reaches 25 rad/s, ``Yᵀ s`` drives the right
estimates far off (the inertia ones to their bounds within a few tenths of a second), and the
gravity estimates come back only slowly at poses that excite them little (at rest their rate
scales with ``sin² q``), leaving 0.02-0.12 rad after 10 s. The torque limit is a part of it,
not the root: freezing the update while saturated lifts success from 80.0 % to 87.2 % only (4
episodes then diverge), removing the limit lowers it to 75.4 %, and with no adaptation at all
it is 100 %. The prediction error is blind to the tracking transient and pulls the estimates
back to what the applied torque says: 100 % with the default gains (``random-masses``: 100 %
before and after).

The torque limit
----------------

The torque the arm receives is the command clipped to ``max_torque``, and ``τ_f`` is built
from it, so ``ε = W ã`` holds under saturation too: the prediction term adapts on the applied
torque, as an estimator must see the plant's real input (Åström and Wittenmark, *Adaptive
Control*, 2nd ed., 1995, ch. 11). The tracking-error term cannot: with the deficit
``Δ = τ_applied - τ``, ``M ṡ + (C + K_D) s = Y ã + Δ``, and ``Yᵀ s`` integrates ``Δ`` as if it
were parameter error, the adaptive counterpart of integrator windup. So on a step where any
commanded torque is beyond its limit, ``χ = 0`` (:attr:`AdaptiveGains.freeze_when_saturated`):
the update is frozen there as conditional integration freezes an integrator, and (in continuous
time) ``d/dt (½ ãᵀ Γ⁻¹ ã) = -κ |W ã|² / m² <= 0``: the parameter error cannot grow while the
torque is saturated. Nothing is claimed about ``s`` then (``V̇`` gains the indefinite
``sᵀ (Y ã + Δ)``); ``V̇ <= 0`` holds again once every command is within its limit. Measured on
500 ``random-targets`` episodes: frozen only 87.2 %, prediction only 98.8 %, both 100 %.

Sampled time, projection and disturbances
-----------------------------------------

The controller runs at the env's period ``dt``: ``τ_k`` uses ``â_k``, then
``â_{k+1} = Π(â_k - dt Γ (χ_k Y_kᵀ s_k + κ W_kᵀ ε_k / m_k²))`` (explicit Euler). The filters
advance over each period with the applied torque held (exactly) and ``Z``, ``Q`` and the
friction torque by the trapezoid, so ``W_k a - τ_f,k`` is of second order in ``dt``. The
prediction step is the normalized gradient step (Ioannou and Sun, *Robust Adaptive Control*,
1996, ch. 4), which contracts ``ε`` for ``κ dt < 2`` (checked when the controller is built).
``Π`` clips every parameter into its bounds (:attr:`AdaptiveGains.bounds`, by default
``bound_factors`` times the nominal value). A disturbance breaks the ideal argument: ``τ_f``
does not contain it, so ``ε = W ã - filter(τ_dist)`` and both terms fit it with the
parameters; the clip keeps ``â`` physical and bounded whatever happens. For a diagonal ``Γ`` the
clip is the projection in the ``Γ⁻¹`` metric, so it never increases ``V`` (the ideal argument
survives it); for a full ``Γ`` it still bounds ``â``. ``â`` starts from the controller's
nominal model at every episode start.

Reading the estimates
---------------------

The memory of each arm (the ``state`` that :meth:`~baselines.base.Controller.predict`
returns, one row per arm; columns in :data:`MEMORY_LAYOUT`) starts with the estimate's offset
from the nominal parameters, ``â - a(nominal)``, followed by the prediction term's filters; a
zero memory (an episode start) is the nominal model with fresh filters. Use
:meth:`AdaptiveController.estimates` to turn a state into ``â`` (columns in
:data:`PARAMETER_NAMES` order) and :func:`parameters` for the true values of a plant::

    action, state = policy.predict(obs, state=state, episode_start=start)
    a_hat = policy.estimates(state)  # (5,) or (N, 5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Final

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import (
    Controller,
    FloatArray,
    Pair,
    non_negative_pair,
    positive_number,
    positive_pair,
)
from two_link_env.dynamics import base_parameters
from two_link_env.observation import unpack
from two_link_env.params import ArmParams, _finite, _non_negative

PARAMETER_NAMES: Final = (
    "m1 lc1² + I1 + m2 l1²",
    "m2 lc2² + I2",
    "m2 l1 lc2",
    "(m1 lc1 + m2 l1) g",
    "m2 lc2 g",
)
"""The five dynamic parameters, in the regressor's column order."""

PARAMETER_UNITS: Final = ("kg·m²", "kg·m²", "kg·m²", "N·m", "N·m")
"""Unit of each parameter."""

N_PARAMETERS: Final = len(PARAMETER_NAMES)


def parameters(params: ArmParams) -> FloatArray:
    """The parameter vector ``a`` (:data:`PARAMETER_NAMES`) of an arm, shape ``(5,)``.

    Raises:
        TypeError: If ``params`` is not an :class:`~two_link_env.params.ArmParams`.
    """
    return np.array(base_parameters(params))


def regressor(q: ArrayLike, dq: ArrayLike, dqr: ArrayLike, ddqr: ArrayLike) -> FloatArray:
    """The regressor ``Y`` with ``Y a = M(q) q̈r + C(q, q̇) q̇r + G(q)``, shape ``(..., 2, 5)``.

    ``C`` is the Christoffel-form Coriolis matrix (``Ṁ - 2C`` skew-symmetric); with
    ``q̇r = q̇`` and ``q̈r = q̈`` this is the model's ``M q̈ + c + G``.

    Args:
        q: Joint angles (rad), shape ``(..., 2)``.
        dq: Joint velocities (rad/s), shape ``(..., 2)``.
        dqr: Reference velocities (rad/s), shape ``(..., 2)``.
        ddqr: Reference accelerations (rad/s²), shape ``(..., 2)``.
    """
    q, dq, dqr, ddqr = (np.asarray(x, dtype=np.float64) for x in (q, dq, dqr, ddqr))
    s1 = np.sin(q[..., 0])
    s2, c2 = np.sin(q[..., 1]), np.cos(q[..., 1])
    s12 = np.sin(q[..., 0] + q[..., 1])
    dq1, dq2 = dq[..., 0], dq[..., 1]
    r1, r2 = dqr[..., 0], dqr[..., 1]
    a1, a2 = ddqr[..., 0], ddqr[..., 1]
    shape = np.broadcast_shapes(q.shape, dq.shape, dqr.shape, ddqr.shape)[:-1]
    y = np.zeros((*shape, 2, N_PARAMETERS))
    y[..., 0, 0] = a1
    y[..., 0, 1] = a1 + a2
    y[..., 0, 2] = c2 * (2.0 * a1 + a2) - s2 * (dq2 * r1 + (dq1 + dq2) * r2)
    y[..., 0, 3] = -s1
    y[..., 0, 4] = -s12
    y[..., 1, 1] = a1 + a2
    y[..., 1, 2] = c2 * a1 + s2 * dq1 * r1
    y[..., 1, 4] = -s12
    return y


def lagrangian_regressors(q: ArrayLike, dq: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The regressors ``Z``, ``Q`` with ``Z a = M(q) q̇`` and ``Q a = G(q) - ∂T/∂q``.

    Lagrange's equations in momentum form, ``τ = d/dt(M q̇) - ∂T/∂q + G`` with the kinetic
    energy ``T = ½ q̇ᵀ M q̇``, are linear in ``a`` without the acceleration::

        Z = [[q̇1, q̇1 + q̇2, c2 (2 q̇1 + q̇2), 0, 0],     Q = [[0, 0, 0,                  -s1, -s12],
             [0,   q̇1 + q̇2, c2 q̇1,          0, 0]]          [0, 0, s2 q̇1 (q̇1 + q̇2), 0,   -s12]]

    (``-∂T/∂q2 = a3 s2 q̇1 (q̇1 + q̇2)``, ``∂T/∂q1 = 0``), so that ``τ = d/dt(Z a) + Q a``: filtered
    by a stable first-order filter, the torque needs only ``q`` and ``q̇`` (Slotine & Li 1989).

    Args:
        q: Joint angles (rad), shape ``(..., 2)``.
        dq: Joint velocities (rad/s), shape ``(..., 2)``.

    Returns:
        ``(Z, Q)``, each of shape ``(..., 2, 5)``.
    """
    q, dq = (np.asarray(x, dtype=np.float64) for x in (q, dq))
    s1 = np.sin(q[..., 0])
    s2, c2 = np.sin(q[..., 1]), np.cos(q[..., 1])
    s12 = np.sin(q[..., 0] + q[..., 1])
    dq1, dq2 = dq[..., 0], dq[..., 1]
    shape = np.broadcast_shapes(q.shape, dq.shape)[:-1]
    z = np.zeros((*shape, 2, N_PARAMETERS))
    z[..., 0, 0] = dq1
    z[..., 0, 1] = dq1 + dq2
    z[..., 0, 2] = c2 * (2.0 * dq1 + dq2)
    z[..., 1, 1] = dq1 + dq2
    z[..., 1, 2] = c2 * dq1
    lq = np.zeros((*shape, 2, N_PARAMETERS))
    lq[..., 0, 3] = -s1
    lq[..., 0, 4] = -s12
    lq[..., 1, 2] = s2 * dq1 * (dq1 + dq2)
    lq[..., 1, 4] = -s12
    return z, lq


def _gamma_matrix(value: Any) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64) if _is_numeric(value) else None
    if arr is None:
        raise TypeError(f"gamma must be a number, 5 numbers or a 5×5 matrix, got {value!r}")
    if arr.ndim == 0:
        arr = np.full(N_PARAMETERS, float(arr))
    if arr.shape == (N_PARAMETERS,):
        arr = np.diag(arr)
    if arr.shape != (N_PARAMETERS, N_PARAMETERS):
        raise ValueError(
            f"gamma must be a number, 5 numbers or a 5×5 matrix, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("gamma must be finite")
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=0.0):
        raise ValueError("gamma must be symmetric positive definite; it is not symmetric")
    if np.linalg.eigvalsh(arr).min() <= 0.0:
        raise ValueError(
            "gamma must be symmetric positive definite; its smallest eigenvalue is "
            f"{np.linalg.eigvalsh(arr).min():.3g}"
        )
    return arr


def _is_numeric(value: Any) -> bool:
    try:
        arr = np.asarray(value)
    except Exception:  # pragma: no cover - defensive
        return False
    return arr.dtype.kind in "iuf" and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class AdaptiveGains:
    """Slotine–Li gains and projection bounds (validated; a scalar applies to both joints).

    Attributes:
        lam: Sliding-surface slope ``Λ`` (1/s), > 0 per joint (diagonal).
        kd: Damping ``K_D`` on ``s`` (N·m·s/rad), > 0 per joint (diagonal).
        gamma: Adaptation gain ``Γ``: a number (``γ I``), five numbers (a diagonal) or a 5×5
            symmetric positive definite matrix, in the parameters' units squared per
            (N·m·rad/s·s); stored as a tuple of five rows.
        bound_factors: ``(low, high)`` with ``0 <= low <= 1 <= high``: when ``bounds`` is
            ``None`` each parameter is kept within ``[low, high]`` times its nominal value.
        bounds: Absolute ``(low, high)`` per parameter (five pairs, :data:`PARAMETER_NAMES`
            order) or ``None``; they must contain the nominal parameters (checked when the
            controller is built).
        prediction_rate: Weight ``κ`` (1/s) of the torque-prediction term of the composite
            update, >= 0, with ``κ dt < 2``; 0 leaves the tracking-error update alone.
        filter_bandwidth: Bandwidth ``λf`` (rad/s) of the first-order filter that the
            prediction term applies to the torque and the regressors, > 0.
        freeze_when_saturated: Whether the tracking-error term stops while a commanded torque
            is beyond the limit (the prediction term, which uses the applied torque, goes on).
    """

    lam: Pair = (4.0, 4.0)
    kd: Pair = (24.0, 8.0)
    gamma: Any = (2.0, 1.0, 1.0, 20.0, 10.0)
    bound_factors: Pair = (0.1, 20.0)
    bounds: tuple[Pair, ...] | None = None
    prediction_rate: float = 10.0
    filter_bandwidth: float = 1.0
    freeze_when_saturated: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", positive_pair("lam", self.lam))
        object.__setattr__(self, "kd", positive_pair("kd", self.kd))
        gamma = _gamma_matrix(self.gamma)
        object.__setattr__(self, "gamma", tuple(tuple(float(v) for v in row) for row in gamma))
        low, high = non_negative_pair("bound_factors", self.bound_factors)
        if not low <= 1.0 <= high:
            raise ValueError(
                "bound_factors must be (low, high) with low <= 1 <= high so that the bounds "
                f"contain the nominal model, got {self.bound_factors!r}"
            )
        object.__setattr__(self, "bound_factors", (low, high))
        if self.bounds is not None:
            rows = tuple(self.bounds) if not isinstance(self.bounds, str) else ()
            if len(rows) != N_PARAMETERS:
                raise ValueError(
                    f"bounds must be {N_PARAMETERS} (low, high) pairs, one per parameter "
                    f"{PARAMETER_NAMES}, got {self.bounds!r}"
                )
            checked = []
            for i, row in enumerate(rows):
                lo, hi = (_finite(f"bounds[{i}][{j}]", v) for j, v in enumerate(_two(i, row)))
                if lo > hi:
                    raise ValueError(f"bounds[{i}] must have low <= high, got {row!r}")
                checked.append((lo, hi))
            object.__setattr__(self, "bounds", tuple(checked))
        object.__setattr__(
            self, "prediction_rate", _non_negative("prediction_rate", self.prediction_rate)
        )
        object.__setattr__(
            self, "filter_bandwidth", positive_number("filter_bandwidth", self.filter_bandwidth)
        )
        if not isinstance(self.freeze_when_saturated, (bool, np.bool_)):
            raise TypeError(
                "freeze_when_saturated must be a bool, got "
                f"{type(self.freeze_when_saturated).__name__}"
            )
        object.__setattr__(self, "freeze_when_saturated", bool(self.freeze_when_saturated))

    def resolved_bounds(self, nominal: ArmParams) -> FloatArray:
        """The projection bounds ``(5, 2)`` for a nominal model (``bounds`` or the factors).

        Raises:
            ValueError: If the bounds exclude a nominal parameter.
        """
        a0 = parameters(nominal)
        if self.bounds is None:
            lo, hi = self.bound_factors
            return np.stack([lo * a0, hi * a0], axis=-1)
        bounds = np.array(self.bounds, dtype=np.float64)
        outside = np.flatnonzero((a0 < bounds[:, 0]) | (a0 > bounds[:, 1]))
        if outside.size:
            i = int(outside[0])
            raise ValueError(
                f"bounds[{i}] = {tuple(bounds[i])} excludes the nominal value {a0[i]:.6g} of "
                f"{PARAMETER_NAMES[i]}; the estimate starts there, so the bounds must contain it"
            )
        return bounds


def _two(i: int, row: Any) -> tuple[Any, Any]:
    items = tuple(row) if isinstance(row, (tuple, list, np.ndarray)) else ()
    if len(items) != 2:
        raise ValueError(f"bounds[{i}] must be a (low, high) pair, got {row!r}")
    return items[0], items[1]


ADAPTIVE_GAINS = AdaptiveGains()
"""Default gains (not from the thesis). ``Λ = 4`` /s as the thesis's SMC. ``K_D = 2Λ M̂_ii``
with the nominal arm's diagonal inertia at ``q2 = ±π/2`` (3 and 1 kg·m²): with an exact model
``s`` then decays about twice as fast as the surface ``ė = -Λ e`` it feeds (an inner loop
faster than the outer one). With ``K_D = Λ M̂_ii = (12, 4)`` instead, the 10 kg plant is still
0.03 rad off the target after 10 s. ``Γ`` moves the gravity parameters (tens of N·m) ten times
faster than the inertia ones (a few kg·m²).

``κ = 10`` /s, ``λf = 1`` rad/s and the freeze trade how fast the estimates are repaired against
how much they chase a disturbance that neither the model nor the applied torque contains.
Measured at ``dt = 0.01`` s, 500 episodes (seeds 9000-9499) per random scenario, and the
largest ``|e|`` over the last second of ``thesis-disturbance`` under 200 N·m (0.02 rad to
succeed), as ``random-targets`` / ``random-disturbance`` / tail: ``κ, λf = 10, 1`` (default):
100 % / 61.2 % / 0.0193 rad; ``10, 2``: 100 % / 61.8 % / 0.0218; ``20, 1``: 100 % / 63.0 % /
0.0202; ``5, 1``: 99.4 % / 57.4 % / 0.0184; ``10, 1`` without the freeze: 98.8 % / 61.4 % /
0.0135; the tracking-error law alone (``κ = 0``, no freeze): 80.0 % / 39.6 % / 0.0112.
``random-masses`` is at 100 % in all. On fresh seeds (50000-50499, 70000-70499) the default
gives 99.8 % on ``random-targets`` and 100 % on ``random-masses`` (the law alone: 80.8 %,
77.8 %; 100 %); at ``dt = 0.02`` s 98.6 % and 94.0 % (the law alone: 54.6 %, 72.0 %)."""


MEMORY_LAYOUT: Final = {
    "estimate_offset": slice(0, 5),
    "momentum_filtered": slice(5, 15),
    "lagrangian_filtered": slice(15, 25),
    "torque_filtered": slice(25, 27),
    "q_previous": slice(27, 29),
    "dq_previous": slice(29, 31),
    "torque_previous": slice(31, 33),
    "started": slice(33, 34),
}
"""Columns of an :class:`AdaptiveController`'s memory (one row per arm).

``estimate_offset`` is ``â - a(nominal)``; the others belong to the prediction term: the
filtered regressors ``Z_f``, ``Q_f`` (each ``2×5``, row-major) and the filtered rigid-body
torque, the previous sample's ``q``, ``q̇`` and applied torque, and 1 once the filters are
started (0 at an episode start, when the memory is zero)."""


class AdaptiveController(Controller):
    """Slotine–Li adaptive tracking controller; see the module docstring.

    Memory per arm: :data:`MEMORY_LAYOUT` (34 values); the first five are ``â - a(nominal)``
    (:data:`PARAMETER_NAMES` order), read with :meth:`estimates`.

    Attributes:
        gains: The gains.
        bounds: The projection bounds, shape ``(5, 2)`` (low, high per parameter).
        nominal_parameters: ``a`` of the nominal model, where every estimate starts.
    """

    memory_size: ClassVar[int] = MEMORY_LAYOUT["started"].stop

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: AdaptiveGains = ADAPTIVE_GAINS,
    ) -> None:
        """Build the controller.

        Args:
            dt: Control period (s), > 0: the adaptation is integrated at it.
            max_torque: Per-joint torque limit (N·m), > 0: the applied torque is the command
                clipped to it.
            nominal: The controller's model: the initial estimate and the friction ``b̂``.
            gains: ``Λ``, ``K_D``, ``Γ``, the projection bounds and the composite terms.

        Raises:
            TypeError: If ``gains`` is not :class:`AdaptiveGains`.
            ValueError: If the bounds exclude the nominal parameters, or if
                ``prediction_rate * dt >= 2`` (the normalized step would not contract).
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        if not isinstance(gains, AdaptiveGains):
            raise TypeError(f"gains must be AdaptiveGains, got {type(gains).__name__}")
        if gains.prediction_rate * self.dt >= 2.0:
            raise ValueError(
                f"prediction_rate * dt must be < 2 for the normalized prediction step to "
                f"contract, got {gains.prediction_rate} * {self.dt} = "
                f"{gains.prediction_rate * self.dt:.6g}; lower prediction_rate below "
                f"{2.0 / self.dt:.6g} 1/s"
            )
        self.gains = gains
        self.nominal_parameters = parameters(nominal)
        self.bounds = gains.resolved_bounds(nominal)
        self._lam = np.array(gains.lam)
        self._kd = np.array(gains.kd)
        self._gamma = np.array(gains.gamma)
        self._friction = np.array(nominal.friction)
        self._offset_bounds = self.bounds - self.nominal_parameters[:, None]
        self._decay = math.exp(-gains.filter_bandwidth * self.dt)

    def estimates(self, state: ArrayLike | None = None) -> FloatArray:
        """Parameter estimates ``â`` from a ``state`` (default: the stored memory).

        Args:
            state: Memory as returned by ``predict`` (``(34,)`` or ``(N, 34)``), or its first
                five columns; ``None`` uses the controller's stored memory (the nominal
                parameters before the first call).

        Returns:
            ``â``, shape ``(5,)`` per arm (``(..., 5)``), :data:`PARAMETER_NAMES` order.

        Raises:
            ValueError: If the last axis of ``state`` is neither 5 nor 34 long.
        """
        if state is None:
            if self._memory is None:
                return self.nominal_parameters.copy()
            state = self._memory
        memory = np.asarray(state, dtype=np.float64)
        if memory.shape[-1:] not in ((N_PARAMETERS,), (self.memory_size,)):
            raise ValueError(
                f"state must have shape (..., {self.memory_size}) or (..., {N_PARAMETERS}), "
                f"got {memory.shape}"
            )
        offset = memory[..., :N_PARAMETERS]
        # The clip only removes the rounding of ``a0 + (bound - a0)``: the memory is projected.
        return np.clip(self.nominal_parameters + offset, self.bounds[:, 0], self.bounds[:, 1])

    def filtered_regression(
        self, state: ArrayLike, observation: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """The prediction term's ``W`` and ``τ_f`` at the sample after ``state``.

        ``W a = τ_f`` for the plant's parameters ``a`` (up to the sampling, when the plant has
        the model's structure and no disturbance acts), and the next step's prediction error is
        ``ε = W â - τ_f``.

        Args:
            state: Memory returned by a ``predict`` call (``(34,)`` or ``(N, 34)``).
            observation: The observation that follows it, ``(16,)`` or ``(N, 16)``.

        Returns:
            ``(W, τ_f)``, of shapes ``(2, 5)`` and ``(2,)`` (or with a leading ``N``).
        """
        memory = np.array(state, dtype=np.float64)  # a copy: the filters advance in it
        single = memory.ndim == 1
        memory = memory.reshape(-1, self.memory_size)
        obs = unpack(np.asarray(observation).reshape(memory.shape[0], -1))
        w, torque = self._filtered(obs["q"], obs["dq"], memory)
        return (w[0], torque[0]) if single else (w, torque)

    def _filtered(
        self, q: FloatArray, dq: FloatArray, memory: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """``W_k`` and ``τ_f,k``, the filters advanced over the last period.

        The filter columns of ``memory`` (``Z_f``, ``Q_f``, ``τ_f``) are updated in place.
        """
        n = memory.shape[0]
        lay = MEMORY_LAYOUT
        z, lq = lagrangian_regressors(q, dq)
        zf = memory[:, lay["momentum_filtered"]].reshape(n, 2, N_PARAMETERS)
        qf = memory[:, lay["lagrangian_filtered"]].reshape(n, 2, N_PARAMETERS)
        torque_f = memory[:, lay["torque_filtered"]]
        started = memory[:, lay["started"]][:, 0] > 0.0
        # Over the last period: the applied torque was held (its filter is exact), Z, Q and
        # the friction torque moved (trapezoid between the two samples).
        q_prev, dq_prev = memory[:, lay["q_previous"]], memory[:, lay["dq_previous"]]
        z_prev, lq_prev = lagrangian_regressors(q_prev, dq_prev)
        a = self._decay
        friction = 0.5 * self._friction * (dq_prev + dq)
        held = memory[:, lay["torque_previous"]] - friction
        zf = np.where(started[:, None, None], a * zf + (1.0 - a) * 0.5 * (z_prev + z), z)
        qf = np.where(started[:, None, None], a * qf + (1.0 - a) * 0.5 * (lq_prev + lq), 0.0)
        torque_f = np.where(started[:, None], a * torque_f + (1.0 - a) * held, 0.0)
        memory[:, lay["momentum_filtered"]] = zf.reshape(n, -1)
        memory[:, lay["lagrangian_filtered"]] = qf.reshape(n, -1)
        memory[:, lay["torque_filtered"]] = torque_f
        return self.gains.filter_bandwidth * (z - zf) + qf, torque_f

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        lay = MEMORY_LAYOUT
        q, dq, e = obs["q"], obs["dq"], obs["e"]
        de = dq - obs["dqd"]
        s = de + self._lam * e
        dqr = obs["dqd"] - self._lam * e
        ddqr = obs["ddqd"] - self._lam * de
        y = regressor(q, dq, dqr, ddqr)
        memory = memory.copy()
        offset = memory[:, lay["estimate_offset"]]
        a_hat = self.nominal_parameters + offset
        tau = np.einsum("nij,nj->ni", y, a_hat) - self._kd * s + self._friction * dq
        ys = np.einsum("nij,ni->nj", y, s)  # Yᵀ s
        step = -self.dt * ys @ self._gamma.T
        if self.gains.freeze_when_saturated:
            step[np.any(np.abs(tau) > self._max_torque, axis=1)] = 0.0
        if self.gains.prediction_rate > 0.0:
            w, torque_f = self._filtered(q, dq, memory)
            eps = np.einsum("nij,nj->ni", w, a_hat) - torque_f
            norm = 1.0 + np.einsum("nij,jk,nik->n", w, self._gamma, w)  # 1 + tr(W Γ Wᵀ)
            we = np.einsum("nij,ni->nj", w, eps) / norm[:, None]  # Wᵀ ε / m²
            step -= self.dt * self.gains.prediction_rate * we @ self._gamma.T
            memory[:, lay["q_previous"]] = q
            memory[:, lay["dq_previous"]] = dq
            memory[:, lay["torque_previous"]] = np.clip(tau, -self._max_torque, self._max_torque)
            memory[:, lay["started"]] = 1.0
        memory[:, lay["estimate_offset"]] = np.clip(
            offset + step, self._offset_bounds[:, 0], self._offset_bounds[:, 1]
        )
        return tau, memory

    def __repr__(self) -> str:
        return f"AdaptiveController(gains={self.gains}, dt={self.dt})"
