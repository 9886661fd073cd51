"""How a policy's output becomes the env action: the action parameterization an agent carries.

One description (:class:`ActionConfig`, the ``action`` section of an experiment config and of
``agent.json``) and one implementation (:class:`ActionMap`), used by the training VecEnv, by
the trained agent (:class:`~agents.policy.agent.TrainedAgent`, hence the evaluation engine) and by
nothing else, so that training and inference apply the same map. With ``s`` the action scale
(``shaping.action_scale``), ``a_t`` the policy's output and ``u_t`` the normalized command sent
to the env (``u_{-1} = 0`` at every reset):

* ``direct`` (default): ``u_t = s clip(a_t, -1, 1)``;
* ``lowpass``: a first-order filter with time constant ``T``,
  ``u_t = u_{t-1} + β (s clip(a_t, -1, 1) - u_{t-1})`` with ``β = 1 - exp(-dt / T)`` (the exact
  zero-order-hold discretization of ``T du/dt = s a - u``);
* ``rate``: the output is a torque rate, ``u_t = clip(u_{t-1} + r dt clip(a_t, -1, 1), -s, s)``
  with ``r`` the largest rate in torque limits per second (``r = 25`` at 200 N·m: 5000 N·m/s).

A ``lowpass`` or ``rate`` command has memory, so the policy observes it: its input gains
``u_{t-1}`` (two entries, after the features), and the agent keeps ``u`` per arm as its
``state``. Commands are rounded to float32 once, where they are made, so the env receives the
same number from training's VecEnv and from a loaded agent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import model_validator

from agents.schema import Positive, StrictModel
from baselines.base import episode_starts

ACTION_KINDS: Final = ("direct", "lowpass", "rate")
"""The action parameterizations (:class:`ActionConfig`'s ``kind``)."""

COMMAND_DIM: Final = 2
"""Entries the policy input gains with a ``lowpass`` or ``rate`` action (the last command)."""


class ActionConfig(StrictModel):
    """The action parameterization: how the policy's output becomes the env's command.

    Attributes:
        kind: ``"direct"`` (the scaled, clipped output), ``"lowpass"`` (a first-order filter of
            it) or ``"rate"`` (the output is the command's rate of change).
        time_constant: The filter's time constant (s), > 0; ``lowpass`` only.
        max_rate: The command's rate at output ±1, in torque limits per second, > 0; ``rate``
            only.
    """

    kind: Literal["direct", "lowpass", "rate"] = "direct"
    time_constant: Positive | None = None
    max_rate: Positive | None = None

    @model_validator(mode="after")
    def _parameters_of_the_kind(self) -> ActionConfig:
        for key, owner in (("time_constant", "lowpass"), ("max_rate", "rate")):
            given = getattr(self, key) is not None
            if owner == self.kind and not given:
                raise ValueError(f"kind {self.kind!r} needs {key} (> 0)")
            if owner != self.kind and given:
                raise ValueError(f"{key} belongs to kind {owner!r}, not to {self.kind!r}")
        return self

    @property
    def stateful(self) -> bool:
        """Whether the command has memory (``lowpass``, ``rate``): the policy then observes it."""
        return self.kind != "direct"

    @property
    def n_inputs(self) -> int:
        """Entries the policy's input gains (the last command): 2 if stateful, else 0."""
        return COMMAND_DIM if self.stateful else 0

    def to_dict(self) -> dict[str, Any]:
        """Plain data with the kind's own parameter only (accepted back)."""
        return self.model_dump(exclude_none=True)


@dataclass(frozen=True)
class ActionMap:
    """:class:`ActionConfig` at a control period and an action scale: output -> command.

    Attributes:
        config: The parameterization.
        dt: Control period (s).
        scale: The action scale ``s`` in (0, 1].
    """

    config: ActionConfig
    dt: float
    scale: float

    def __post_init__(self) -> None:
        """Check the period and the scale."""
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be > 0, got {self.dt}")
        if not 0.0 < self.scale <= 1.0:
            raise ValueError(f"the action scale must be in (0, 1], got {self.scale}")

    @property
    def stateful(self) -> bool:
        """Whether commands have memory (the last command is then part of the policy input)."""
        return self.config.stateful

    @property
    def gain(self) -> float:
        """``β`` of ``lowpass``, the largest step ``r dt`` of ``rate``, 1 for ``direct``."""
        c = self.config
        if c.kind == "lowpass" and c.time_constant is not None:
            return -math.expm1(-self.dt / c.time_constant)
        if c.kind == "rate" and c.max_rate is not None:
            return c.max_rate * self.dt
        return 1.0

    def command(self, output: Any, previous: Any = None) -> NDArray[np.float32]:
        """The env's normalized command ``u_t`` for the policy's output ``a_t`` (rows of 2).

        Args:
            output: The policy's output(s) ``a_t``.
            previous: The last command(s) ``u_{t-1}`` (same shape; zeros after a reset);
                ignored by ``direct``.

        Returns:
            float32 commands in ``[-s, s]``, of the shape of ``output``.
        """
        a = np.clip(np.asarray(output, dtype=np.float64), -1.0, 1.0)
        kind = self.config.kind
        if kind == "direct":
            return (a * self.scale).astype(np.float32)
        u = np.zeros_like(a) if previous is None else np.asarray(previous, dtype=np.float64)
        if kind == "lowpass":
            out = u + self.gain * (self.scale * a - u)
        else:
            out = np.clip(u + self.gain * a, -self.scale, self.scale)
        return out.astype(np.float32)

    def policy_input(self, features: Any, previous: Any) -> NDArray[np.float32]:
        """The policy's input: observation features, then the last command if stateful.

        Args:
            features: Observation(s) with their features, ``(..., n)``.
            previous: The last command(s) ``(..., 2)`` (used only if stateful).
        """
        x = np.asarray(features, dtype=np.float32)
        if not self.stateful:
            return x
        return np.concatenate([x, np.asarray(previous, dtype=np.float32)], axis=-1)


class CommandMemory:
    """The last command of each arm, for a policy called with SB3's ``state``/``episode_start``.

    ``state`` given: it is the memory (one row per observation); otherwise the stored memory is
    used. Rows where ``episode_start`` is true start from zero, as after :meth:`reset`.
    """

    def __init__(self) -> None:
        """Start empty (the first call starts every row from zero)."""
        self._rows: NDArray[np.float32] | None = None

    def reset(self) -> None:
        """Forget every arm's command."""
        self._rows = None

    def rows(self, n: int, state: Any, episode_start: Any) -> NDArray[np.float32]:
        """The last commands ``(n, 2)`` for a call on ``n`` observations.

        Raises:
            ValueError: For a ``state`` or ``episode_start`` of the wrong shape, or a batch
                size that changes without a reset.
        """
        starts = episode_starts(episode_start, n)
        if state is not None:
            memory = np.array(state, dtype=np.float32).reshape(-1, COMMAND_DIM)
            if memory.shape[0] != n:
                raise ValueError(
                    f"state must have shape ({COMMAND_DIM},) or ({n}, {COMMAND_DIM}) (the last "
                    f"commands), got {np.shape(state)}"
                )
        elif self._rows is None or self._rows.shape[0] != n:
            if self._rows is not None and not starts.all():
                raise ValueError(
                    f"batch size changed from {self._rows.shape[0]} to {n} rows; call reset() "
                    "or pass episode_start=True for every row"
                )
            memory = np.zeros((n, COMMAND_DIM), dtype=np.float32)
        else:
            memory = self._rows.copy()
        memory[starts] = 0.0
        return memory

    def store(self, commands: NDArray[np.float32]) -> None:
        """Remember ``commands`` ``(n, 2)`` as every arm's last command."""
        self._rows = np.array(commands, dtype=np.float32).reshape(-1, COMMAND_DIM)


__all__ = ["ACTION_KINDS", "COMMAND_DIM", "ActionConfig", "ActionMap", "CommandMemory"]
