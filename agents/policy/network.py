"""A trained policy's deterministic action network as plain NumPy arrays (no torch to act).

stable-baselines3's PPO ``MlpPolicy`` acts deterministically through
``action_net(policy_net(flatten(x)))``: a stack of linear layers with one activation between
them, then a linear head whose output is the Gaussian's mean (the deterministic action, before
clipping). SAC's actor is the same stack, ``mu(latent_pi(x))``, whose output goes through
``tanh`` (the mode of its squashed Gaussian), and TD3's actor ends in ``tanh`` too: the
network's ``squash`` says whether ``tanh`` follows the head. :class:`PolicyNetwork` holds those
weights as float32 arrays and evaluates them with NumPy, so a trained agent acts without
importing torch or stable-baselines3 — the seconds of start-up that ``two-link-arm evaluate
--policy ppo`` would otherwise spend — and every path that acts (evaluation, training's periodic
evaluation, ``compare``, the Ray shards) runs the same arithmetic.

Each layer's matrix product sums its inputs in one fixed order per output (a compiled loop, or
the same order in NumPy when Numba is disabled), so an observation's action does not
depend on how many other observations share the call, the thread count or the BLAS library:
one observation and a batch of thousands give bit-identical actions (``tests/test_engine.py``).
It rounds differently from torch's product, by about 1e-7 of the action range.

An agent folder keeps the arrays in ``policy.npz`` (:data:`NETWORK_FILE`, written beside
``model.zip`` by training or by :func:`agents.policy.sb3.export_network` for older folders),
together with the frozen observation normalization, read with ``allow_pickle=False``.
:func:`agents.policy.sb3.network_from_sb3` copies the weights out of a stable-baselines3 policy.
"""

from __future__ import annotations

import functools
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numba
import numpy as np
from numpy.typing import NDArray

from agents.policy.activations import ACTIVATIONS

NETWORK_FILE: Final = "policy.npz"
"""File of an agent folder holding the action network and the observation normalization."""
NETWORK_FORMAT: Final = 1
"""Version of the ``policy.npz`` layout."""
SQUASHES: Final = ("none", "tanh")
"""What follows the network's head: nothing (PPO's Gaussian mean) or ``tanh`` (SAC, TD3)."""


def _affine_ordered(
    x: NDArray[np.float32], w_t: NDArray[np.float32], b: NDArray[np.float32]
) -> NDArray[np.float32]:
    """``x @ w_t + b`` summed over inputs in index order, in float32 (the NumPy version)."""
    acc = np.zeros((x.shape[0], w_t.shape[1]), dtype=np.float32)
    for k in range(w_t.shape[0]):
        acc += x[:, k : k + 1] * w_t[k]
    return acc + b


def _affine_loop(
    x: NDArray[np.float32], w_t: NDArray[np.float32], b: NDArray[np.float32]
) -> NDArray[np.float32]:
    """The same sums as :func:`_affine_ordered`, as loops for Numba to compile."""
    n, n_in = x.shape
    n_out = w_t.shape[1]
    out = np.zeros((n, n_out), dtype=np.float32)
    for i in range(n):
        for k in range(n_in):
            xi = x[i, k]
            for j in range(n_out):
                out[i, j] += xi * w_t[k, j]
        for j in range(n_out):
            out[i, j] += b[j]
    return out


@functools.cache
def affine_kernel() -> Any:
    """The function behind :func:`affine`.

    Compiled by Numba (or read from its cache) on the first call; the NumPy version where Numba
    is disabled (``NUMBA_DISABLE_JIT=1``).
    """
    if getattr(numba.config, "DISABLE_JIT", False):
        return _affine_ordered
    signature = "float32[:, ::1](float32[:, ::1], float32[:, ::1], float32[::1])"
    return numba.njit(signature, cache=True, error_model="numpy")(_affine_loop)


def affine(
    x: NDArray[np.float32], w_t: NDArray[np.float32], b: NDArray[np.float32]
) -> NDArray[np.float32]:
    """``x @ w_t + b`` for C-contiguous float32 ``x (N, in)``, ``w_t (in, out)``, ``b (out,)``.

    Summed in input order: compiled by Numba where it runs (compiled or read from its cache when
    the first network is built), otherwise the same sums in NumPy.
    """
    result: NDArray[np.float32] = affine_kernel()(x, w_t, b)
    return result


@dataclass(frozen=True, eq=False)
class PolicyNetwork:
    """Weights of a deterministic MLP policy: hidden layers with one activation, a linear head.

    Attributes:
        weights: One ``(out, in)`` float32 matrix per layer, the action head last.
        biases: One ``(out,)`` float32 vector per layer.
        activation: Name of the activation after every hidden layer (a key of
            :data:`agents.policy.activations.ACTIVATIONS`).
        squash: ``"none"`` or ``"tanh"``, applied to the head's output (:data:`SQUASHES`).
    """

    weights: tuple[NDArray[np.float32], ...]
    biases: tuple[NDArray[np.float32], ...]
    activation: str
    squash: str = "none"
    _transposed: tuple[NDArray[np.float32], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Check that the layers chain and the activation is known."""
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"activation must be one of {list(ACTIVATIONS)}, got {self.activation!r}"
            )
        if self.squash not in SQUASHES:
            raise ValueError(f"squash must be one of {list(SQUASHES)}, got {self.squash!r}")
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError(
                f"a network needs as many bias vectors as weight matrices (at least one), got "
                f"{len(self.weights)} and {len(self.biases)}"
            )
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != 2 or b.shape != (w.shape[0],):
                raise ValueError(f"layer {i}: weight {w.shape} and bias {b.shape} do not match")
            if i and w.shape[1] != self.weights[i - 1].shape[0]:
                raise ValueError(
                    f"layer {i} takes {w.shape[1]} inputs, layer {i - 1} gives "
                    f"{self.weights[i - 1].shape[0]}"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"layer {i} has non-finite weights")
        object.__setattr__(
            self, "biases", tuple(np.ascontiguousarray(b, np.float32) for b in self.biases)
        )
        affine_kernel()  # compiled (or read from the cache) now, not at the first action
        transposed = tuple(np.ascontiguousarray(w.T, dtype=np.float32) for w in self.weights)
        object.__setattr__(self, "_transposed", transposed)

    @property
    def input_dim(self) -> int:
        """Length of the network's input vector."""
        return int(self.weights[0].shape[1])

    @property
    def output_dim(self) -> int:
        """Length of the network's output (the action) vector."""
        return int(self.weights[-1].shape[0])

    def __call__(self, x: NDArray[np.float32]) -> NDArray[np.float32]:
        """The network's output ``(N, output_dim)`` for inputs ``(N, input_dim)``."""
        h = np.ascontiguousarray(x, dtype=np.float32)
        if h.ndim != 2 or h.shape[1] != self.input_dim:
            raise ValueError(f"input must have shape (N, {self.input_dim}), got {h.shape}")
        act = ACTIVATIONS[self.activation].function
        last = len(self.weights) - 1
        for i, (w_t, b) in enumerate(zip(self._transposed, self.biases, strict=True)):
            h = affine(h, w_t, b)
            if i < last:
                h = act(h)
        if self.squash == "tanh":
            h = np.tanh(h)
        return h


def network_bytes(
    network: PolicyNetwork,
    obs_mean: NDArray[np.float64] | None,
    obs_var: NDArray[np.float64] | None,
) -> bytes:
    """The ``policy.npz`` content for ``network`` and the observation normalization.

    ``squash`` is written only when it is ``tanh`` (a file without it has none).
    """
    arrays: dict[str, NDArray[Any]] = {
        "format": np.array(NETWORK_FORMAT),
        "activation": np.array(network.activation),
        "n_layers": np.array(len(network.weights)),
    }
    if network.squash != "none":
        arrays["squash"] = np.array(network.squash)
    for i, (w, b) in enumerate(zip(network.weights, network.biases, strict=True)):
        arrays[f"weight_{i}"] = w
        arrays[f"bias_{i}"] = b
    if obs_mean is not None and obs_var is not None:
        arrays["obs_mean"] = np.asarray(obs_mean, dtype=np.float64)
        arrays["obs_var"] = np.asarray(obs_var, dtype=np.float64)
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=False, **arrays)
    return buf.getvalue()


def read_network(
    path: Path,
) -> tuple[PolicyNetwork, NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """Read a ``policy.npz``: the network, and the observation mean and variance (or ``None``).

    The file is read as arrays only (``allow_pickle=False``): whatever it holds, reading it
    runs no code.

    Raises:
        ValueError: If the file is not a readable network file of this layout: not a NumPy
            archive, truncated, or with an array missing, of the wrong kind or shape, or not
            finite (the message names the file).
    """
    where = f"network file {str(path)!r}"
    try:  # opened here: NumPy leaves its own handle open when the archive is damaged
        with open(path, "rb") as fh:
            data = np.load(fh, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ValueError("a single array, not an .npz archive")
            with data:
                arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # truncated or foreign files fail in zipfile, zlib or NumPy
        raise ValueError(f"cannot read {where} ({type(exc).__name__}: {exc})") from None
    try:
        if int(arrays["format"]) != NETWORK_FORMAT:
            raise ValueError(f"layout {int(arrays['format'])}, expected {NETWORK_FORMAT}")
        n = int(arrays["n_layers"])
        if not 1 <= n <= MAX_LAYERS:
            raise ValueError(f"n_layers must be in [1, {MAX_LAYERS}], got {n}")
        network = PolicyNetwork(
            tuple(
                _real(arrays[f"weight_{i}"], f"weight_{i}", 2).astype(np.float32) for i in range(n)
            ),
            tuple(_real(arrays[f"bias_{i}"], f"bias_{i}", 1).astype(np.float32) for i in range(n)),
            str(arrays["activation"]),
            str(arrays["squash"]) if "squash" in arrays else "none",
        )
    except KeyError as exc:
        raise ValueError(f"{where} lacks array {exc}") from None
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{where}: {exc}") from None
    mean = arrays.get("obs_mean")
    var = arrays.get("obs_var")
    if (mean is None) != (var is None):
        raise ValueError(f"{where} holds only one of obs_mean and obs_var")
    if mean is None or var is None:
        return network, None, None
    try:
        mean = _real(mean, "obs_mean", 1).astype(np.float64)
        var = _real(var, "obs_var", 1).astype(np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None
    if mean.shape != var.shape or np.any(var < 0):
        raise ValueError(
            f"{where}: obs_var must be >= 0 and of obs_mean's shape {mean.shape}, got "
            f"shape {var.shape}"
        )
    return network, mean, var


MAX_LAYERS: Final = 64
"""Most layers a network file may declare."""


def _real(array: NDArray[Any], name: str, ndim: int) -> NDArray[Any]:
    """``array`` itself if it is a finite array of real numbers with ``ndim`` dimensions."""
    if array.dtype.kind not in "fiu" or array.ndim != ndim:
        raise ValueError(
            f"array {name} must be a {ndim}-D array of real numbers, got dtype {array.dtype} "
            f"and shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise ValueError(f"array {name} has non-finite values")
    return array


__all__ = [
    "NETWORK_FILE",
    "PolicyNetwork",
    "affine",
    "affine_kernel",
    "network_bytes",
    "read_network",
]
