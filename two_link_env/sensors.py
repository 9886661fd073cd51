"""The joint sensors: encoder quantization, velocity estimation, measurement delay.

Controllers and agents see only the sensor; rewards, metrics and ``info`` use the true state.
Each control period the sensor takes one measurement of the post-step state:

1. **Angle**: the true angle plus the observation noise (``observation_noise[0]``), rounded to
   the encoder's grid ``2π / encoder_counts`` when ``encoder_counts`` is set
   (:func:`quantize_elements`).
2. **Velocity**: ``"measured"`` (a tachometer: the true velocity plus ``observation_noise[1]``)
   or ``"difference"``: the backward difference of the measured angle over ``dt``, optionally
   through a first-order low-pass filter of time constant ``velocity_filter``, discretized
   exactly for a held input (``y += (1 - e^(-dt/T_f)) (raw - y)``). The first difference of an
   episode is 0 (no earlier sample).
3. **Delay**: the observation at step ``k`` reports the measurement of step ``k - delay`` (the
   first measurement of the episode until then). The reference in the observation is the
   current one: a controller knows its own set point.

The observation's ``cos``/``sin`` features and the error ``e = q - qd`` are computed from the
reported angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from two_link_env.actuators import check_steps
from two_link_env.params import check_range

VELOCITY_MODES: Final = ("measured", "difference")
"""How the sensor obtains the joint velocity."""
MAX_SENSOR_DELAY: Final = 100
"""Longest measurement delay (control periods)."""
MIN_ENCODER_COUNTS: Final = 2
MAX_ENCODER_COUNTS: Final = 2**40
"""Encoder resolutions accepted (counts per revolution); 2**40 is finer than float64's angle
spacing near the largest angles an episode reaches."""
MAX_FILTER: Final = 10.0
"""Longest velocity-filter time constant (s)."""


@dataclass(frozen=True, slots=True)
class Sensor:
    """What the controller measures (see the module docstring).

    Attributes:
        encoder_counts: Encoder resolution per revolution, an int in ``[2, 2**40]``; ``None``
            for exact angles.
        velocity: ``"measured"`` or ``"difference"``.
        velocity_filter: Time constant of the first-order filter on the difference velocity
            (s), in ``[0, 10]``; 0 is no filter. Only with ``velocity="difference"``.
        delay: Measurement delay in control periods, an int in ``[0, 100]``.

    Raises:
        TypeError, ValueError: For a value of the wrong type or outside its range (named).
    """

    encoder_counts: int | None = None
    velocity: str = "measured"
    velocity_filter: float = 0.0
    delay: int = 0

    def __post_init__(self) -> None:
        counts = self.encoder_counts
        if counts is not None:
            if isinstance(counts, (bool, np.bool_)) or not isinstance(counts, (int, np.integer)):
                raise TypeError(
                    f"sensor.encoder_counts must be None or an int in [{MIN_ENCODER_COUNTS}, "
                    f"2**40] (counts per revolution), got {counts!r}"
                )
            if not MIN_ENCODER_COUNTS <= counts <= MAX_ENCODER_COUNTS:
                raise ValueError(
                    f"sensor.encoder_counts must be None or an int in [{MIN_ENCODER_COUNTS}, "
                    f"2**40] (counts per revolution), got {counts}"
                )
            object.__setattr__(self, "encoder_counts", int(counts))
        if self.velocity not in VELOCITY_MODES:
            raise ValueError(
                f"sensor.velocity must be one of {list(VELOCITY_MODES)}, got {self.velocity!r}"
            )
        value = check_range("sensor.velocity_filter", self.velocity_filter, 0.0, MAX_FILTER, "s")
        if value > 0.0 and self.velocity != "difference":
            raise ValueError(
                "sensor.velocity_filter filters the difference velocity; it needs "
                f"velocity='difference', got velocity={self.velocity!r}"
            )
        object.__setattr__(self, "velocity_filter", value)
        object.__setattr__(self, "delay", check_steps("sensor.delay", self.delay, MAX_SENSOR_DELAY))

    @property
    def is_ideal(self) -> bool:
        """Whether the sensor reports the state exactly (up to the observation noise)."""
        return self.encoder_counts is None and self.velocity == "measured" and self.delay == 0

    @property
    def resolution(self) -> float:
        """The encoder's angle step ``2π / encoder_counts`` (rad); 0 for exact angles."""
        return 0.0 if self.encoder_counts is None else 2.0 * math.pi / self.encoder_counts

    def filter_gain(self, dt: float) -> float:
        """The filter's gain per control period, ``1 - e^(-dt/T_f)`` (1: no filter)."""
        return 1.0 if self.velocity_filter == 0.0 else -math.expm1(-dt / self.velocity_filter)


def quantize_elements(q, resolution):
    """``q`` rounded to the nearest multiple of ``resolution`` (``q`` itself for 0).

    Branch-free (the kernel measures many arms at once): the rounded value of a zero
    resolution is computed and dropped.
    """
    rounded = resolution * np.floor(q / resolution + 0.5)
    return q if resolution == 0.0 else rounded


__all__ = ["VELOCITY_MODES", "Sensor", "quantize_elements"]
