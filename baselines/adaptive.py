r"""Slotine–Li adaptive tracking control of the point-mass arm, with parameter projection.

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
    â̇ = -Γ Yᵀ s

``b̂`` is the nominal model's viscous friction (0 by default), taken as known. With
``ã = â - a`` and an exact friction term, ``M ṡ + C s + K_D s = Y ã``, and
``V = ½ sᵀ M s + ½ ãᵀ Γ⁻¹ ã`` has ``V̇ = -sᵀ K_D s <= 0`` (Slotine & Li, *Applied Nonlinear
Control*, 1991, §9.2): ``s -> 0`` and hence ``e -> 0`` for any constant plant of this form,
whatever the initial estimate, without ``â`` necessarily converging to ``a`` (that needs a
persistently exciting motion). With ``V = ½ sᵀ M s`` a correction at torque level is sound; it
is the thesis's ``V = ½ sᵀ s`` that needs its switching term at acceleration level.

Sampled time and projection
---------------------------

The controller runs at the env's period ``dt``: ``τ_k`` uses ``â_k``, then
``â_{k+1} = Π(â_k - dt Γ Y_kᵀ s_k)`` (explicit Euler), where ``Π`` clips every parameter into
its bounds (:attr:`AdaptiveGains.bounds`, by default ``bound_factors`` times the nominal value).
A disturbance (or a torque limit that binds) breaks the ideal argument and can make the
unprojected estimate drift without bound; the clip keeps ``â`` physical and bounded whatever
happens. For a diagonal ``Γ`` the clip is the projection in the ``Γ⁻¹`` metric, so it never
increases ``V`` (the ideal argument survives it); for a full ``Γ`` it still bounds ``â``.
``â`` starts from the controller's nominal model at every episode start.

Reading the estimates
---------------------

The memory of each arm (the ``state`` that :meth:`~baselines.base.Controller.predict`
returns, one row per arm) is the estimate's offset from the nominal parameters,
``â - a(nominal)``, so a zero memory (an episode start) is the nominal model. Use
:meth:`AdaptiveController.estimates` to turn a state into ``â`` (columns in
:data:`PARAMETER_NAMES` order) and :func:`parameters` for the true values of a plant::

    action, state = policy.predict(obs, state=state, episode_start=start)
    a_hat = policy.estimates(state)  # (5,) or (N, 5)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Final

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import Controller, FloatArray, Pair, non_negative_pair, positive_pair
from two_link_env.dynamics import base_parameters
from two_link_env.params import ArmParams, _finite

PARAMETER_NAMES: Final = ("(m1+m2) l1²", "m2 l2²", "m2 l1 l2", "(m1+m2) g l1", "m2 g l2")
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
    """

    lam: Pair = (4.0, 4.0)
    kd: Pair = (24.0, 8.0)
    gamma: Any = (2.0, 1.0, 1.0, 20.0, 10.0)
    bound_factors: Pair = (0.1, 20.0)
    bounds: tuple[Pair, ...] | None = None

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
faster than the inertia ones (a few kg·m²)."""


class AdaptiveController(Controller):
    """Slotine–Li adaptive tracking controller; see the module docstring.

    Memory per arm: ``â - a(nominal)`` (5 values, :data:`PARAMETER_NAMES` order).

    Attributes:
        gains: The gains.
        bounds: The projection bounds, shape ``(5, 2)`` (low, high per parameter).
        nominal_parameters: ``a`` of the nominal model, where every estimate starts.
    """

    memory_size: ClassVar[int] = N_PARAMETERS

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
            max_torque: Per-joint torque limit (N·m), > 0.
            nominal: The controller's model: the initial estimate and the friction ``b̂``.
            gains: ``Λ``, ``K_D``, ``Γ`` and the projection bounds.

        Raises:
            TypeError: If ``gains`` is not :class:`AdaptiveGains`.
            ValueError: If the bounds exclude the nominal parameters.
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        if not isinstance(gains, AdaptiveGains):
            raise TypeError(f"gains must be AdaptiveGains, got {type(gains).__name__}")
        self.gains = gains
        self.nominal_parameters = parameters(nominal)
        self.bounds = gains.resolved_bounds(nominal)
        self._lam = np.array(gains.lam)
        self._kd = np.array(gains.kd)
        self._gamma = np.array(gains.gamma)
        self._friction = np.array(nominal.friction)
        self._offset_bounds = self.bounds - self.nominal_parameters[:, None]

    def estimates(self, state: ArrayLike | None = None) -> FloatArray:
        """Parameter estimates ``â`` from a ``state`` (default: the stored memory).

        Args:
            state: Memory as returned by ``predict``: ``(5,)`` or ``(N, 5)``; ``None`` uses the
                controller's stored memory (the nominal parameters before the first call).

        Returns:
            ``â`` with the shape of ``state`` (``(5,)`` per arm), :data:`PARAMETER_NAMES` order.
        """
        if state is None:
            if self._memory is None:
                return self.nominal_parameters.copy()
            state = self._memory
        offset = np.asarray(state, dtype=np.float64)
        if offset.shape[-1:] != (N_PARAMETERS,):
            raise ValueError(f"state must have shape (..., {N_PARAMETERS}), got {offset.shape}")
        # The clip only removes the rounding of ``a0 + (bound - a0)``: the memory is projected.
        return np.clip(self.nominal_parameters + offset, self.bounds[:, 0], self.bounds[:, 1])

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        q, dq, e = obs["q"], obs["dq"], obs["e"]
        de = dq - obs["dqd"]
        s = de + self._lam * e
        dqr = obs["dqd"] - self._lam * e
        ddqr = obs["ddqd"] - self._lam * de
        y = regressor(q, dq, dqr, ddqr)
        a_hat = self.nominal_parameters + memory
        tau = np.einsum("nij,nj->ni", y, a_hat) - self._kd * s + self._friction * dq
        ys = np.einsum("nij,ni->nj", y, s)  # Yᵀ s
        step = -self.dt * ys @ self._gamma.T
        memory = np.clip(memory + step, self._offset_bounds[:, 0], self._offset_bounds[:, 1])
        return tau, memory

    def __repr__(self) -> str:
        return f"AdaptiveController(gains={self.gains}, dt={self.dt})"
