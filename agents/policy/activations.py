"""The hidden-layer activations a policy may use: one table, by the config's name.

Each entry gives the name an experiment config writes (``policy_kwargs.activation_fn``), the
``torch.nn`` class stable-baselines3 builds, and the NumPy function a loaded agent acts with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.special import erf

Array = NDArray[np.float32]


def _relu(x: Array) -> Array:
    return np.maximum(x, np.float32(0))


def _elu(x: Array) -> Array:
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0))).astype(np.float32)


def _leaky_relu(x: Array) -> Array:
    return np.where(x > 0, x, np.float32(0.01) * x).astype(np.float32)


def _gelu(x: Array) -> Array:
    return (0.5 * x * (1.0 + erf(x / np.float32(math.sqrt(2.0))))).astype(np.float32)


def _silu(x: Array) -> Array:
    return (x / (1.0 + np.exp(-x))).astype(np.float32)


@dataclass(frozen=True)
class Activation:
    """One activation.

    Attributes:
        name: The config's name (``tanh``).
        torch_class: The ``torch.nn`` class name (``Tanh``).
        function: The same function on float32 NumPy arrays.
    """

    name: str
    torch_class: str
    function: Callable[[Array], Array]


ACTIVATIONS: Final[dict[str, Activation]] = {
    a.name: a
    for a in (
        Activation("tanh", "Tanh", np.tanh),
        Activation("relu", "ReLU", _relu),
        Activation("elu", "ELU", _elu),
        Activation("leaky_relu", "LeakyReLU", _leaky_relu),
        Activation("gelu", "GELU", _gelu),
        Activation("silu", "SiLU", _silu),
    )
}
"""The activations, by name."""

NAMES: Final = tuple(ACTIVATIONS)
"""Their names, as the config writes them."""

BY_TORCH_CLASS: Final = {a.torch_class: a for a in ACTIVATIONS.values()}
"""The activations by ``torch.nn`` class name."""

if TYPE_CHECKING:
    ActivationName = str
else:
    ActivationName = Literal[NAMES]
"""The type of a field holding an activation's name (one of :data:`NAMES`)."""

__all__ = ["ACTIVATIONS", "BY_TORCH_CLASS", "NAMES", "Activation", "ActivationName"]
