"""Controllers of the two-link arm as fixed policies (PID, sliding mode, computed torque, ...).

Every controller has stable-baselines3's policy call, so it drops in wherever a trained agent
does (``evaluate_policy``, the project's evaluator)::

    import gymnasium as gym
    import two_link_env  # noqa: F401  (registers TwoLinkArm-v0)
    import baselines

    env = gym.make("TwoLinkArm-v0")
    policy = baselines.make("smc-bl", env)           # dt, torque limit, nominal model from env
    obs, info = env.reset(seed=0)
    policy.reset()
    action, state = policy.predict(obs, deterministic=True)

Names (:func:`available`): ``pid`` (thesis, inertia-scaled), ``pid-torque`` (per-joint torque
PID, gravity compensation), ``smc`` (sign), ``smc-bl`` (boundary layer ``sat(s/Φ)`` with the
discrete-time default ``Φ = 2 K dt``), ``smc-tanh``, ``ctc`` (computed-torque PD) and
``adaptive`` (Slotine–Li adaptive control of the five inertial and gravity parameters; the
estimates are the policy's state, :meth:`AdaptiveController.estimates` reads them) and
``smc-st`` (super-twisting sliding mode: continuous torque, gains from a bound on the
perturbation's rate), ``mpc`` (nonlinear MPC on the nominal model and the env's actuator, its
delay, motor lag and rate limit, with hard torque limits, every arm of a batch in one compiled
call: control-limited iLQR, one iteration per step, microseconds per arm and step),
``mpc-of`` (offset-free MPC: ``mpc`` with an input-disturbance observer) and ``mpc-ipopt``
(the reference: the same problem, without an actuator model, solved by IPOPT to convergence on
every step; needs CasADi, ``pip install "two-link-arm[mpc]"``, imported only when it is built;
milliseconds per arm and step). Overrides by keyword: ``nominal=ArmParams(m1=10, m2=10)``,
``gains=...``, single gain fields (``k=``, ``phi=(0.01, 0.01)``, ``kp=``...), ``anti_windup=``,
``gravity_compensation=``, ``actuator=`` (what the MPCs know of the actuator). Controllers read
only the observation, their nominal model (and the MPCs the configured actuator) and ``dt``;
they import no ML framework.

How to add a controller
-----------------------

1. Subclass :class:`baselines.base.Controller` and implement ``_law(obs, memory)``: ``obs`` is
   :func:`two_link_env.observation.unpack` of the rows (``q``, ``dq``, ``qd``, ``dqd``,
   ``ddqd``, ``e``; each ``(N, 2)``), ``memory`` is ``(N, memory_size)``; return the torques in
   N·m ``(N, 2)`` and the next memory. Use :mod:`two_link_env.dynamics` for any model term::

       from dataclasses import dataclass
       from typing import ClassVar

       import numpy as np

       from baselines.base import Controller, non_negative_pair
       from two_link_env.dynamics import gravity


       @dataclass(frozen=True, slots=True)
       class PDGravityGains:
           kp: tuple[float, float] = (50.0, 20.0)
           kd: tuple[float, float] = (10.0, 5.0)

           def __post_init__(self):
               object.__setattr__(self, "kp", non_negative_pair("kp", self.kp))
               object.__setattr__(self, "kd", non_negative_pair("kd", self.kd))


       class PDGravity(Controller):
           memory_size: ClassVar[int] = 0  # memoryless: predict returns state=None

           def __init__(self, *, dt, max_torque, nominal, gains=PDGravityGains()):
               super().__init__(dt=dt, max_torque=max_torque, nominal=nominal)
               self.gains = gains

           def _law(self, obs, memory):
               kp, kd = np.array(self.gains.kp), np.array(self.gains.kd)
               tau = -kp * obs["e"] - kd * obs["dq"] + gravity(obs["q"], self.nominal)
               return tau, memory

2. Register it with :func:`register`. The plain form, ``baselines.register("pd-gravity",
   PDGravity)``, takes the class (or any factory ``f(env, nominal)``, see
   :func:`build_policy`); ``make`` then takes ``nominal=``. With a gains type, ``make``
   validates the gains fields as overrides too (``nominal``, ``gains``, each field, the
   ``options``)::

       import baselines

       def build(config, nominal, gains):
           return PDGravity(dt=config.dt, max_torque=config.max_torque, nominal=nominal,
                            gains=gains)

       baselines.register("pd-gravity", build, gains_type=PDGravityGains,
                          default_gains=PDGravityGains(), summary="PD + gravity compensation")
       policy = baselines.make("pd-gravity", env, kp=(80.0, 30.0))

3. For a built-in controller, add the ``register`` call to :mod:`baselines.factory`: the
   tests in ``tests/test_baselines.py`` and ``tests/test_baselines_claims.py`` are
   parametrized over :func:`available`, so the new name is checked at once (shapes, batch vs
   single, reset, ``evaluate_policy``, the observation-only run, the nominal move).
"""

from __future__ import annotations

from baselines.adaptive import (
    ADAPTIVE_GAINS,
    PARAMETER_NAMES,
    AdaptiveController,
    AdaptiveGains,
    parameters,
    regressor,
)
from baselines.base import Controller
from baselines.ctc import CTC_GAINS, ComputedTorque, CTCGains
from baselines.factory import (
    available,
    build_policy,
    describe,
    env_config,
    make,
    register,
    step_cost,
)
from baselines.mpc import MPC_GAINS, ModelPredictiveController, MPCGains
from baselines.mpc_cost import MPCCost
from baselines.mpc_ipopt import IPOPT_MPC_GAINS, IpoptMPC, IpoptMPCGains
from baselines.mpc_offset_free import OFFSET_FREE_MPC_GAINS, OffsetFreeMPC, OffsetFreeMPCGains
from baselines.pid import PID, THESIS_PID_GAINS, TORQUE_PID_GAINS, PIDGains
from baselines.smc import (
    BOUNDARY_LAYER_RATIO,
    SWITCHING_FUNCTIONS,
    THESIS_SMC_GAINS,
    DiscreteTimeWarning,
    SlidingDesign,
    SlidingModeController,
    SMCGains,
    design_switching_gains,
    discrete_boundary_layer,
    layer_ratio,
)
from baselines.supertwisting import (
    SUPER_TWISTING_GAINS,
    SuperTwistingController,
    SuperTwistingGains,
)

__all__ = [
    "ADAPTIVE_GAINS",
    "BOUNDARY_LAYER_RATIO",
    "CTC_GAINS",
    "IPOPT_MPC_GAINS",
    "MPC_GAINS",
    "OFFSET_FREE_MPC_GAINS",
    "PARAMETER_NAMES",
    "PID",
    "SUPER_TWISTING_GAINS",
    "SWITCHING_FUNCTIONS",
    "THESIS_PID_GAINS",
    "THESIS_SMC_GAINS",
    "TORQUE_PID_GAINS",
    "AdaptiveController",
    "AdaptiveGains",
    "CTCGains",
    "ComputedTorque",
    "Controller",
    "DiscreteTimeWarning",
    "IpoptMPC",
    "IpoptMPCGains",
    "MPCCost",
    "MPCGains",
    "ModelPredictiveController",
    "OffsetFreeMPC",
    "OffsetFreeMPCGains",
    "PIDGains",
    "SMCGains",
    "SlidingDesign",
    "SlidingModeController",
    "SuperTwistingController",
    "SuperTwistingGains",
    "available",
    "build_policy",
    "describe",
    "design_switching_gains",
    "discrete_boundary_layer",
    "env_config",
    "layer_ratio",
    "make",
    "parameters",
    "register",
    "regressor",
    "step_cost",
]
