r"""PID control: the thesis's inertia-scaled form and the per-joint torque PID.

Thesis form (eqs. 3.30, 3.35; :data:`THESIS_PID_GAINS`, factory name ``"pid"``)::

    e = qd - q,   f = Kp e - Kd q̇ + v,   v = Ki ∫ e dt,   τ = M̂(q) f

an acceleration-level PID scaled by the nominal inertia, with no gravity or Coriolis
compensation (the integrator has to learn gravity). Torque form (factory name
``"pid-torque"``)::

    τ = Kp e - Kd q̇ + v + Ĝ(q)        (Ĝ only with ``gravity_compensation=True``)

the industrial per-joint PID, gains in N·m/rad.

Both use **derivative on measurement**: the D term is ``-Kd q̇``, the measured joint velocity,
never a difference of the error, so a jump of the set point does not kick the torque.

Discretization: rectangular (forward Euler) integration at the control period ``dt``; the torque
of step ``k`` uses ``v_k``, then ``v_{k+1} = v_k + dt · (Ki e_k + (u_sat,k - u_k) / Tt)``.

**Anti-windup by back-calculation** (Åström & Hägglund): ``u`` is the PID output (``f`` for the
thesis form, ``τ`` for the torque form) and ``u_sat`` the output that the torque limit lets
through, i.e. ``τ`` clipped to ``±max_torque`` and mapped back (``f_sat = M̂⁻¹ τ_sat`` for the
thesis form). While the torque saturates, the term ``(u_sat - u)/Tt`` bleeds the integrator back
towards the value that just reaches the limit, with time constant ``Tt`` (``tracking_time``;
default ``√(Ti Td) = √(Kd/Ki)`` per joint, the usual rule of thumb). When nothing saturates the
term is exactly zero and the law is the plain PID. ``anti_windup=False`` removes the term.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import Controller, FloatArray, Pair, non_negative_pair, positive_pair
from two_link_env.dynamics import gravity, mass_matrix, solve_mass_matrix
from two_link_env.params import ArmParams


@dataclass(frozen=True, slots=True)
class PIDGains:
    """Per-joint PID gains (validated; a scalar applies to both joints).

    Units are those of the law they feed: for the thesis form ``kp`` is 1/s², ``kd`` 1/s, ``ki``
    1/s³ (acceleration per rad); for the torque form N·m/rad, N·m·s/rad and N·m/(rad·s).

    Attributes:
        kp: Proportional gain, >= 0.
        kd: Derivative gain on the measured velocity, >= 0.
        ki: Integral gain, >= 0.
        tracking_time: Anti-windup back-calculation time constant ``Tt`` (s), > 0; ``None``
            means ``√(kd/ki)`` per joint (``dt`` where ``kd`` or ``ki`` is 0).
    """

    kp: Pair = (15.0, 15.0)
    kd: Pair = (7.0, 10.0)
    ki: Pair = (10.0, 10.0)
    tracking_time: Pair | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "ki"):
            object.__setattr__(self, name, non_negative_pair(name, getattr(self, name)))
        if self.tracking_time is not None:
            object.__setattr__(
                self, "tracking_time", positive_pair("tracking_time", self.tracking_time)
            )


THESIS_PID_GAINS = PIDGains(kp=(15.0, 15.0), kd=(7.0, 10.0), ki=(10.0, 10.0))
"""Thesis Table 3.1 gains of the inertia-scaled PID."""

TORQUE_PID_GAINS = PIDGains(kp=(45.0, 15.0), kd=(21.0, 10.0), ki=(30.0, 10.0))
"""Default gains of the torque PID: the thesis gains times the nominal arm's diagonal inertia at
``q2 = ±π/2`` (``M11 = 3``, ``M22 = 1`` kg·m² for the 1 kg, 1 m arm), so that both PIDs start
from comparable closed-loop bandwidths. Not from the thesis."""


class PID(Controller):
    """PID joint controller, thesis (inertia-scaled) or torque form; see the module docstring.

    Memory per arm: the integrator ``v`` (2 values, in the units of the output ``u``).
    """

    memory_size: ClassVar[int] = 2

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: PIDGains = THESIS_PID_GAINS,
        inertia_scaled: bool = True,
        gravity_compensation: bool = False,
        anti_windup: bool = True,
    ) -> None:
        """Build the controller.

        Args:
            dt: Control period (s), > 0.
            max_torque: Per-joint torque limit (N·m), > 0.
            nominal: The controller's model (used for ``M̂`` and ``Ĝ``).
            gains: The PID gains.
            inertia_scaled: ``True`` for the thesis form ``τ = M̂ f``; ``False`` for the torque
                form.
            gravity_compensation: Add the nominal gravity torque ``Ĝ(q)``.
            anti_windup: Back-calculation against the torque limit.

        Raises:
            TypeError: If ``gains`` is not a :class:`PIDGains` or a flag is not a bool.
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        if not isinstance(gains, PIDGains):
            raise TypeError(f"gains must be PIDGains, got {type(gains).__name__}")
        for name, flag in (
            ("inertia_scaled", inertia_scaled),
            ("gravity_compensation", gravity_compensation),
            ("anti_windup", anti_windup),
        ):
            if not isinstance(flag, bool):
                raise TypeError(f"{name} must be a bool, got {type(flag).__name__}")
        self.gains = gains
        self.inertia_scaled = inertia_scaled
        self.gravity_compensation = gravity_compensation
        self.anti_windup = anti_windup
        self._kp, self._kd, self._ki = (np.array(g) for g in (gains.kp, gains.kd, gains.ki))
        self._tt = np.array(self.tracking_time)

    @property
    def tracking_time(self) -> Pair:
        """Back-calculation time constant per joint (s)."""
        if self.gains.tracking_time is not None:
            return self.gains.tracking_time
        kd, ki = self.gains.kd, self.gains.ki
        return tuple(  # type: ignore[return-value]
            float(np.sqrt(kd[j] / ki[j])) if kd[j] > 0 and ki[j] > 0 else self.dt for j in range(2)
        )

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        q, dq = obs["q"], obs["dq"]
        e = -obs["e"]  # the thesis's e_q = qd - q
        u = self._kp * e - self._kd * dq + memory
        if self.inertia_scaled:
            m = mass_matrix(q, self.nominal)
            tau = np.einsum("...ij,...j->...i", m, u)
        else:
            tau = u.copy()
        if self.gravity_compensation:
            tau = tau + gravity(q, self.nominal)
        memory = memory + self.dt * self._ki * e
        if self.anti_windup:
            excess = np.clip(tau, -self._max_torque, self._max_torque) - tau
            if self.inertia_scaled:
                excess = solve_mass_matrix(q, excess, self.nominal)
            memory = memory + self.dt * excess / self._tt
        return tau, memory

    def __repr__(self) -> str:
        form = "thesis" if self.inertia_scaled else "torque"
        return (
            f"PID(form={form!r}, gains={self.gains}, gravity_compensation="
            f"{self.gravity_compensation}, anti_windup={self.anti_windup}, dt={self.dt})"
        )
