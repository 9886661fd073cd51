r"""The reference nonlinear MPC (``mpc-ipopt``): direct multiple shooting solved by IPOPT.

It solves the problem of :mod:`baselines.mpc_cost` with CasADi and IPOPT: states and torques
are both decision variables, linked by equality constraints, and IPOPT runs to its tolerance on
every control step. It is the reference the fast batched ``mpc`` (:mod:`baselines.mpc`) is
checked against: the same cost, model and warm start, solved to convergence.

The model is the nominal :class:`~two_link_env.params.ArmParams` written in CasADi symbols with
the same closed forms as :mod:`two_link_env.dynamics` (its element functions are called on
CasADi expressions; only the sines and cosines are CasADi's), so the plan uses exactly the
controller's model, never the plant.

Solver, warm start, failures
----------------------------

IPOPT is built once per controller (a CasADi ``nlpsol``) and reused for every row of a batch:
rows are solved one by one, each from its own warm start. The per-arm memory (the policy's
``state``, :data:`MEMORY_FIELDS`) holds the last successful plan (states and torques), its age
in control periods, and the episode's solve and failure counts. A warm start initializes IPOPT
at the previous plan, shifted by the time elapsed; a cold start (episode start) at the measured
state held still with the reference torque. A solve that IPOPT does not report as successful
(or that returns non-finite values) is a **failure**: the controller applies the previous
plan's torque at the current time (zero torque if there is none) and counts it in the
``failures`` field of the arm's memory; it never raises. Read the counts with
:meth:`IpoptMPC.solver_counts` (``fallbacks`` is the same count under the name every MPC
here uses).

It takes 5-14 ms per arm and step on the development machine (``benchmarks/mpc_solve_time.py``).
CasADi is an optional dependency (``pip install "two-link-arm[mpc]"``); it is imported when a
controller is built, never by ``import baselines``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar, Final

import numpy as np
from numpy.typing import ArrayLike

from baselines.base import Controller, FloatArray
from baselines.mpc_cost import MPCCost, positive_int
from two_link_env.dynamics import (
    base_parameters,
    coriolis_elements,
    gravity_elements,
    inverse_dynamics,
    mass_matrix_elements,
)
from two_link_env.params import ArmParams, _positive

INSTALL_HINT: Final = 'the mpc-ipopt controller needs CasADi: pip install "two-link-arm[mpc]"'
"""The message of the ImportError raised when CasADi is missing."""

MEMORY_FIELDS: Final = ("has_plan", "age", "solves", "failures")
"""Named leading entries of each arm's memory; the plan (states, then torques) follows."""


def import_casadi() -> Any:
    """Import CasADi, or raise a one-line ``ImportError`` saying how to install it.

    Raises:
        ImportError: If CasADi is not installed.
    """
    try:
        import casadi
    except ImportError:
        raise ImportError(INSTALL_HINT) from None
    return casadi


def casadi_forward_dynamics(x: Any, tau: Any, params: ArmParams) -> Any:
    """``ẋ = (q̇, q̈)`` of the arm as a CasADi expression (the same closed forms as the env).

    Args:
        x: CasADi state ``(q1, q2, q̇1, q̇2)`` (a 4-vector ``SX``/``MX``).
        tau: CasADi torque (a 2-vector).
        params: The model (masses, lengths, ``g``, friction) baked in as constants.

    Returns:
        A CasADi 4-vector.
    """
    ca = import_casadi()
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    s1, c1, s2, c2 = ca.sin(q1), ca.cos(q1), ca.sin(q2), ca.cos(q2)
    s12 = s1 * c2 + c1 * s2
    a1, a2, a3, a4, a5 = base_parameters(params)
    m11, m12, m22 = mass_matrix_elements(c2, a1, a2, a3)
    cor1, cor2 = coriolis_elements(s2, dq1, dq2, a3)
    g1, g2 = gravity_elements(s1, s12, a4, a5)
    b1, b2 = params.friction
    r1 = tau[0] - cor1 - g1 - b1 * dq1
    r2 = tau[1] - cor2 - g2 - b2 * dq2
    det = m11 * m22 - m12 * m12
    return ca.vertcat(dq1, dq2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)


def casadi_inverse_dynamics(q: Any, dq: Any, ddq: Any, params: ArmParams) -> Any:
    """``τ = M q̈ + c + G + b q̇`` as a CasADi expression (2-vector)."""
    ca = import_casadi()
    s1, c1, s2, c2 = ca.sin(q[0]), ca.cos(q[0]), ca.sin(q[1]), ca.cos(q[1])
    s12 = s1 * c2 + c1 * s2
    a1, a2, a3, a4, a5 = base_parameters(params)
    m11, m12, m22 = mass_matrix_elements(c2, a1, a2, a3)
    cor1, cor2 = coriolis_elements(s2, dq[0], dq[1], a3)
    g1, g2 = gravity_elements(s1, s12, a4, a5)
    b1, b2 = params.friction
    return ca.vertcat(
        m11 * ddq[0] + m12 * ddq[1] + cor1 + g1 + b1 * dq[0],
        m12 * ddq[0] + m22 * ddq[1] + cor2 + g2 + b2 * dq[1],
    )


@dataclass(frozen=True, slots=True)
class IpoptMPCGains(MPCCost):
    """The MPC problem (:class:`~baselines.mpc_cost.MPCCost`) and IPOPT's settings (validated).

    Attributes:
        max_iter: IPOPT iteration limit per solve, >= 1 (reaching it counts as a failure).
        tol: IPOPT convergence tolerance, > 0.
    """

    max_iter: int = 100
    tol: float = 1e-6

    def __post_init__(self) -> None:
        MPCCost.__post_init__(self)
        object.__setattr__(self, "max_iter", positive_int("max_iter", self.max_iter))
        object.__setattr__(self, "tol", _positive("tol", self.tol))


IPOPT_MPC_GAINS = IpoptMPCGains()
"""Default settings (not from the thesis): 0.3 s horizon in 15 intervals of 20 ms, a
position weight that dominates (the move is limited by the torque bounds, not by the cost)."""


class IpoptMPC(Controller):
    """Nonlinear MPC by direct multiple shooting solved by IPOPT; see the module docstring.

    Memory per arm: :data:`MEMORY_FIELDS`, then the plan's states ``(N+1) × 4`` and torques
    ``N × 2``.

    Attributes:
        gains: The settings.
        interval: Shooting interval ``h`` (s).
    """

    memory_size: ClassVar[int] = 0  # set per instance (it depends on the number of intervals)

    def __init__(
        self,
        *,
        dt: float,
        max_torque: ArrayLike,
        nominal: ArmParams,
        gains: IpoptMPCGains = IPOPT_MPC_GAINS,
    ) -> None:
        """Build the controller and its solver (once).

        Args:
            dt: Control period (s), > 0.
            max_torque: Per-joint torque limit (N·m), > 0: the hard bound of the plan.
            nominal: The controller's model: the plan's dynamics.
            gains: Horizon, weights and solver settings.

        Raises:
            ImportError: If CasADi is not installed (the message says how to install it).
            TypeError: If ``gains`` is not :class:`IpoptMPCGains`.
            ValueError: If the horizon is shorter than one control period.
        """
        super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
        if not isinstance(gains, IpoptMPCGains):
            raise TypeError(f"gains must be IpoptMPCGains, got {type(gains).__name__}")
        gains.check_period(self.dt)
        self.gains = gains
        self.interval = gains.horizon / gains.intervals
        n = gains.intervals
        self._n_x, self._n_u = 4 * (n + 1), 2 * n
        self.memory_size = len(MEMORY_FIELDS) + self._n_x + self._n_u  # type: ignore[misc]
        self.solve_times: list[float] = []
        """Wall time (s) of every solve since the last :meth:`reset`."""
        self._solver, self._lbg, self._ubg, self._lbw, self._ubw = self._build(import_casadi())

    # -- the optimal control problem ---------------------------------------------------------

    def _build(self, ca: Any) -> tuple[Any, ...]:
        g, n, h = self.gains, self.gains.intervals, self.interval
        x = ca.SX.sym("x", 4)
        u = ca.SX.sym("u", 2)
        step = h / g.rk4_steps
        xk = x
        for _ in range(g.rk4_steps):
            k1 = casadi_forward_dynamics(xk, u, self.nominal)
            k2 = casadi_forward_dynamics(xk + 0.5 * step * k1, u, self.nominal)
            k3 = casadi_forward_dynamics(xk + 0.5 * step * k2, u, self.nominal)
            k4 = casadi_forward_dynamics(xk + step * k3, u, self.nominal)
            xk = xk + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        transition = ca.Function("transition", [x, u], [xk])

        xs = ca.SX.sym("X", 4, n + 1)
        us = ca.SX.sym("U", 2, n)
        p = ca.SX.sym("p", 10)  # x0 (4), qd, dqd, ddqd (2 each)
        x0, qd, dqd, ddqd = p[0:4], p[4:6], p[6:8], p[8:10]
        wq = ca.DM(g.position_weight)
        wv = ca.DM(g.velocity_weight)
        r = ca.DM(g.torque_weight)

        def tracking(k: int) -> Any:
            t = k * h
            e = xs[0:2, k] - (qd + dqd * t + 0.5 * ddqd * t * t)
            de = xs[2:4, k] - (dqd + ddqd * t)
            return ca.dot(wq * e, e) + ca.dot(wv * de, de)

        cost = 0
        constraints = [xs[:, 0] - x0]
        for k in range(n):
            t = k * h
            tau_ref = casadi_inverse_dynamics(
                qd + dqd * t + 0.5 * ddqd * t * t, dqd + ddqd * t, ddqd, self.nominal
            )
            du = us[:, k] - tau_ref
            cost += h * (tracking(k) + ca.dot(r * du, du))
            constraints.append(transition(xs[:, k], us[:, k]) - xs[:, k + 1])
        cost += g.terminal_weight * tracking(n)
        w = ca.vertcat(ca.vec(xs), ca.vec(us))
        nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*constraints)}
        options = {
            "print_time": False,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "max_iter": g.max_iter,
                "tol": g.tol,
                "mu_strategy": "adaptive",
                "hessian_approximation": "exact",
            },
        }
        solver = ca.nlpsol("mpc", "ipopt", nlp, options)
        n_g = 4 * (n + 1)
        lbw = np.concatenate([np.full(self._n_x, -np.inf), np.tile(-self._max_torque, n)])
        ubw = np.concatenate([np.full(self._n_x, np.inf), np.tile(self._max_torque, n)])
        return solver, np.zeros(n_g), np.zeros(n_g), lbw, ubw

    # -- memory --------------------------------------------------------------------------------

    def solver_counts(self, state: ArrayLike | None = None) -> dict[str, FloatArray]:
        """Solves and failures of the current episode per arm, from ``state`` (or the memory).

        Returns:
            ``{"solves": ..., "failures": ..., "fallbacks": ...}`` (``fallbacks`` is
            ``failures``), each of shape ``state.shape[:-1]`` (integers as floats).
        """
        memory = self._memory if state is None else np.asarray(state, dtype=np.float64)
        if memory is None:
            return {"solves": np.zeros(0), "failures": np.zeros(0), "fallbacks": np.zeros(0)}
        if memory.shape[-1] != self.memory_size:
            raise ValueError(f"state must have shape (..., {self.memory_size}), got {memory.shape}")
        failures = memory[..., 3].copy()
        return {"solves": memory[..., 2].copy(), "failures": failures, "fallbacks": failures}

    def reset(self) -> None:
        """Clear every arm's plan and counts, and the recorded solve times."""
        super().reset()
        self.solve_times = []

    # -- the law -------------------------------------------------------------------------------

    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        rows = memory.shape[0]
        tau = np.empty((rows, 2))
        memory = memory.copy()
        for i in range(rows):
            tau[i] = self._solve_row(obs, i, memory[i])
        return tau, memory

    def _plan_torque_at(self, row: FloatArray, age: float) -> FloatArray:
        """Torque of the stored plan ``age`` control periods after it was made."""
        k = min(int(age * self.dt / self.interval + 1e-9), self.gains.intervals - 1)
        start = len(MEMORY_FIELDS) + self._n_x
        return row[start + 2 * k : start + 2 * k + 2]

    def _initial_guess(self, p: FloatArray, row: FloatArray) -> FloatArray:
        n = self.gains.intervals
        k0 = len(MEMORY_FIELDS)
        if row[0] > 0.5:  # warm start: the previous plan, shifted by its age
            xs = row[k0 : k0 + self._n_x].reshape(n + 1, 4)
            us = row[k0 + self._n_x :].reshape(n, 2)
            shift = (row[1] + 1.0) * self.dt / self.interval
            grid = np.arange(n + 1) + shift
            xs = np.stack([np.interp(grid, np.arange(n + 1), xs[:, j]) for j in range(4)], -1)
            us = np.stack([np.interp(grid[:-1], np.arange(n), us[:, j]) for j in range(2)], -1)
            xs[0] = p[0:4]
        else:  # cold start: hold the measured state, with the reference's holding torque
            xs = np.tile(p[0:4], (n + 1, 1))
            hold = np.clip(
                inverse_dynamics(p[4:6], p[6:8], p[8:10], self.nominal),
                -self._max_torque,
                self._max_torque,
            )
            us = np.tile(hold, (n, 1))
        return np.concatenate([xs.reshape(-1), us.reshape(-1)])

    def _solve_row(self, obs: dict[str, FloatArray], i: int, row: FloatArray) -> FloatArray:
        p = np.concatenate([obs["q"][i], obs["dq"][i], obs["qd"][i], obs["dqd"][i], obs["ddqd"][i]])
        guess = self._initial_guess(p, row)
        started = time.perf_counter()
        ok = False
        try:
            sol = self._solver(
                x0=guess, p=p, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg, ubg=self._ubg
            )
            w = np.asarray(sol["x"], dtype=np.float64).reshape(-1)
            ok = bool(self._solver.stats()["success"]) and bool(np.all(np.isfinite(w)))
        except RuntimeError:  # CasADi reports an evaluation error of the solver this way
            w = guess
        self.solve_times.append(time.perf_counter() - started)
        row[2] += 1.0
        k0 = len(MEMORY_FIELDS)
        if ok:
            # IPOPT may overshoot a bound by its relaxation (1e-8 relative): clip it off.
            w[self._n_x :] = np.clip(w[self._n_x :], self._lbw[self._n_x :], self._ubw[self._n_x :])
            row[0], row[1] = 1.0, 0.0
            row[k0:] = w
            return w[self._n_x : self._n_x + 2].copy()
        row[3] += 1.0
        if row[0] > 0.5:
            row[1] += 1.0
            return np.clip(self._plan_torque_at(row, row[1]), -self._max_torque, self._max_torque)
        return np.zeros(2)

    def __repr__(self) -> str:
        return f"IpoptMPC(gains={self.gains}, dt={self.dt})"


def median_solve_time(policy: IpoptMPC) -> float:
    """Median wall time (s) of the solves recorded since the last reset (``nan`` if none)."""
    times = policy.solve_times
    return float(np.median(times)) if times else math.nan
