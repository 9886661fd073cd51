"""The policy interface shared by the classical controllers (and by trained agents).

Every controller here is a :class:`Controller`: a fixed policy with stable-baselines3's call::

    action, state = policy.predict(observation, state=None, episode_start=None, deterministic=True)
    policy.reset()

It reads **only** the observation (through :func:`two_link_env.observation.unpack`), its own
nominal :class:`~two_link_env.params.ArmParams`, the control period ``dt`` and the torque limit it
was built with; it never sees the simulator. It thinks in N·m (:meth:`Controller.torque`) and
returns normalized float32 actions made by :func:`two_link_env.actions.torque_to_action`, the one
place where torques become actions.

One observation ``(16,)`` gives one action ``(2,)``; a batch ``(N, 16)`` gives ``(N, 2)``, each row
an arm with its own memory. The memory (a PID's integrator) is explicit: it is returned as
``state`` (``None`` for memoryless laws, as SB3 does for non-recurrent policies), it is used
instead of the stored memory when passed back in, and rows where ``episode_start`` is true start
from zero. :meth:`Controller.reset` clears it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from two_link_env.actions import torque_to_action
from two_link_env.observation import OBS_DIM, unpack
from two_link_env.params import ArmParams, _non_negative, _positive, pair

FloatArray = NDArray[np.float64]
Pair = tuple[float, float]


def positive_pair(name: str, value: Any) -> Pair:
    """Validate a per-joint pair of numbers > 0 (a scalar applies to both joints)."""
    return pair(name, value, _positive)


def non_negative_pair(name: str, value: Any) -> Pair:
    """Validate a per-joint pair of numbers >= 0 (a scalar applies to both joints)."""
    return pair(name, value, _non_negative)


def positive_number(name: str, value: Any) -> float:
    """Validate one finite number > 0."""
    return _positive(name, value)


def episode_starts(episode_start: ArrayLike | None, n: int) -> NDArray[np.bool_]:
    """``predict``'s ``episode_start`` as one bool per row of a batch of ``n``.

    ``None`` is no start; one bool applies to every row.

    Raises:
        ValueError: For another number of bools than one or ``n``.
    """
    if episode_start is None:
        return np.zeros(n, dtype=bool)
    starts = np.asarray(episode_start, dtype=bool).reshape(-1)
    if starts.size == 1:
        starts = np.repeat(starts, n)
    if starts.shape != (n,):
        raise ValueError(
            f"episode_start must be one bool or {n} bools (one per row), "
            f"got shape {np.shape(episode_start)}"
        )
    return starts


class Controller(ABC):
    """Base class of the fixed policies: SB3's ``predict``/``reset`` over a torque law.

    Subclasses implement :meth:`_law`, which maps the unpacked observation rows and their memory
    to joint torques (N·m) and the next memory, and set :attr:`memory_size`.

    Attributes:
        dt: Control period (s) the law is discretized for.
        max_torque: Per-joint torque limit (N·m) used to normalize actions (and by anti-windup).
        nominal: The controller's own model of the arm (never the episode's plant).
    """

    memory_size: ClassVar[int] = 0
    """Number of memory values per arm (0: memoryless, ``state`` is ``None``)."""

    def __init__(self, *, dt: float, max_torque: ArrayLike, nominal: ArmParams) -> None:
        """Validate and store the control period, the torque limit and the nominal model.

        Args:
            dt: Control period (s), > 0.
            max_torque: Per-joint torque limit (N·m), > 0 (a scalar applies to both joints).
            nominal: The controller's model of the arm.

        Raises:
            TypeError: If ``nominal`` is not an :class:`~two_link_env.params.ArmParams`.
            ValueError: If ``dt`` or ``max_torque`` is not > 0.
        """
        if not isinstance(nominal, ArmParams):
            raise TypeError(f"nominal must be ArmParams, got {type(nominal).__name__}")
        self.dt = positive_number("dt", dt)
        self.max_torque: Pair = positive_pair("max_torque", max_torque)
        self.nominal = nominal
        self._max_torque = np.array(self.max_torque)
        self._memory: FloatArray | None = None

    # -- what subclasses provide -------------------------------------------------------------

    @abstractmethod
    def _law(self, obs: dict[str, FloatArray], memory: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Torques (N·m) ``(N, 2)`` and next memory ``(N, memory_size)`` for ``N`` rows."""

    # -- the policy interface ----------------------------------------------------------------

    def reset(self) -> None:
        """Clear the memory of every arm (the next call starts from zero)."""
        self._memory = None

    def torque(
        self,
        observation: ArrayLike,
        state: ArrayLike | None = None,
        episode_start: ArrayLike | None = None,
    ) -> FloatArray:
        """Commanded joint torques (N·m) for ``observation``, before the torque limit.

        Takes the same arguments as :meth:`predict` and advances the stored memory the same way;
        use it for analysis (the env applies ``clip(tau, -max_torque, max_torque)``).

        Returns:
            Torques of shape ``(2,)`` for one observation or ``(N, 2)`` for a batch.
        """
        tau, _ = self._step(observation, state, episode_start)
        return tau

    def predict(
        self,
        observation: ArrayLike,
        state: ArrayLike | None = None,
        episode_start: ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], FloatArray | None]:
        """Normalized action(s) for ``observation`` (stable-baselines3's ``predict``).

        Args:
            observation: One observation ``(16,)`` or a batch ``(N, 16)``.
            state: Memory returned by the previous call (``(memory_size,)`` or
                ``(N, memory_size)``); ``None`` uses the memory stored in the controller.
            episode_start: Bool per row (or one bool); rows where it is true start from zero
                memory, as after :meth:`reset`.
            deterministic: Ignored (the controllers are deterministic); kept for SB3.

        Returns:
            ``(action, state)``: float32 actions in [-1, 1] of shape ``(2,)`` or ``(N, 2)``, and
            the new memory (``None`` for a memoryless controller).

        Raises:
            ValueError: On a wrong observation, state or episode_start shape, or a batch size
                that changes without a reset.
        """
        del deterministic
        tau, new_state = self._step(observation, state, episode_start)
        return torque_to_action(tau, self._max_torque), new_state

    # -- shared machinery --------------------------------------------------------------------

    def _step(
        self, observation: ArrayLike, state: ArrayLike | None, episode_start: ArrayLike | None
    ) -> tuple[FloatArray, FloatArray | None]:
        obs = np.asarray(observation)
        if obs.ndim not in (1, 2) or obs.shape[-1] != OBS_DIM:
            raise ValueError(
                f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), got {obs.shape}"
            )
        single = obs.ndim == 1
        rows = obs.reshape(-1, OBS_DIM)
        n = rows.shape[0]
        memory = self._memory_for(n, state, episode_start)
        tau, memory = self._law(unpack(rows), memory)
        self._memory = memory
        out_state = None if self.memory_size == 0 else memory.copy()
        if single:
            return tau[0], None if out_state is None else out_state[0]
        return tau, out_state

    def _memory_for(
        self, n: int, state: ArrayLike | None, episode_start: ArrayLike | None
    ) -> FloatArray:
        size = self.memory_size
        starts = episode_starts(episode_start, n)
        if state is not None and size > 0:
            memory = np.array(state, dtype=np.float64).reshape(-1, size)
            if memory.shape[0] != n:
                raise ValueError(
                    f"state must have shape ({size},) or ({n}, {size}), got {np.shape(state)}"
                )
        elif self._memory is None or self._memory.shape[0] != n:
            if self._memory is not None and not starts.all():
                raise ValueError(
                    f"batch size changed from {self._memory.shape[0]} to {n} rows; call reset() "
                    "or pass episode_start=True for every row"
                )
            memory = np.zeros((n, size))
        else:
            memory = self._memory.copy()
        memory[starts] = 0.0
        return memory

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dt={self.dt}, max_torque={self.max_torque})"
