"""The episode's plant parameters as ``info`` entries: one flat key per parameter.

``info`` holds only NumPy values, so that array clients (torchrl's automatic info reader,
Gymnasium's vector envs, SB3's info lists) read it as they read the state and the reward terms.
Each field of :class:`~two_link_env.params.ArmParams` is the key ``params_<field>``
(:data:`PARAMS_INFO_KEYS`): an ``np.float64`` scalar, or a float64 array of shape ``(2,)`` for
the per-joint ``friction`` and ``coulomb``; the vector env stacks them over arms, ``(N,)`` and
``(N, 2)``. ``params_lc1``/``params_lc2`` are the centres of mass in use (``l1``/``l2`` for the
point-mass default). :func:`params_from_info` turns an info back into the ``ArmParams``,
e.g. to replay an episode's plant with ``reset(options={"params": ...})``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from two_link_env.params import ArmParams

PARAMS_INFO_KEYS: Final = (
    "params_m1", "params_m2", "params_l1", "params_l2", "params_g", "params_friction",
    "params_coulomb", "params_lc1", "params_lc2", "params_I1", "params_I2",
)  # fmt: skip
"""The ``info`` keys of the plant's parameters, in :class:`ArmParams` field order."""

PAIR_KEYS: Final = ("params_friction", "params_coulomb")
"""The keys whose value is a per-joint pair (the others are scalars)."""

_COLUMNS: Final = {
    key: slice(j, j + 2 if key in PAIR_KEYS else j + 1)
    for key, j in zip(PARAMS_INFO_KEYS, (0, 1, 2, 3, 4, 5, 7, 9, 10, 11, 12), strict=True)
}
"""Each key's columns in a row of :func:`_values`."""
_WIDTH: Final = 13


def _values(params: ArmParams) -> tuple[float, ...]:
    """The parameters in :data:`PARAMS_INFO_KEYS` order, pairs flattened (13 numbers)."""
    p = params
    return (p.m1, p.m2, p.l1, p.l2, p.g, *p.friction, *p.coulomb, p.com1, p.com2, p.I1, p.I2)


def params_info(params: ArmParams) -> dict[str, Any]:
    """``params`` as the single env's ``info`` entries: ``np.float64`` scalars, ``(2,)`` pairs.

    Each call returns fresh arrays, so an info stays as it was whatever is done to a later one.
    """
    row = np.array(_values(params))
    return {key: row[s] if key in PAIR_KEYS else row[s.start] for key, s in _COLUMNS.items()}


def params_from_info(info: Mapping[str, Any], arm: int | None = None) -> ArmParams:
    """The :class:`ArmParams` that an ``info`` reports (arm ``arm`` of a vector env's info).

    A centre of mass at the end of its link comes back as ``lc = None``, the point-mass default
    (the same plant).

    Raises:
        KeyError: If ``info`` lacks one of :data:`PARAMS_INFO_KEYS`.
    """
    values: dict[str, Any] = {}
    for key in PARAMS_INFO_KEYS:
        value = np.asarray(info[key] if arm is None else info[key][arm], dtype=float)
        values[key.removeprefix("params_")] = (
            tuple(value.tolist()) if key in PAIR_KEYS else float(value)
        )
    for lc, length in (("lc1", "l1"), ("lc2", "l2")):
        if values[lc] == values[length]:
            values[lc] = None
    return ArmParams(**values)


class PlantInfoArrays:
    """The ``params_*`` arrays of ``n`` arms, as every vector-env step hands them out.

    Steps between resets hand out the same arrays at no cost; the first :meth:`load` after a
    hand-out writes into copies, so the arrays of an earlier ``info`` never change.

    Args:
        n: Number of arms.
        params: The plant every arm starts with.
    """

    def __init__(self, n: int, params: ArmParams) -> None:
        """See the class docstring."""
        row = np.array(_values(params))
        self._arrays = {
            key: np.tile(row[s], (n, 1)) if key in PAIR_KEYS else np.full(n, row[s.start])
            for key, s in _COLUMNS.items()
        }
        self._handed_out = False

    def load(self, rows: NDArray[np.int64], params: Sequence[ArmParams] | ArmParams) -> None:
        """Set the plants of arms ``rows``: one ``ArmParams`` for all, or one per row."""
        if isinstance(params, ArmParams):
            values = np.array(_values(params))[None, :]
        else:
            values = np.array([_values(p) for p in params]).reshape(-1, _WIDTH)
        if self._handed_out:
            self._arrays = {key: a.copy() for key, a in self._arrays.items()}
            self._handed_out = False
        for key, s in _COLUMNS.items():
            self._arrays[key][rows] = values[:, s] if key in PAIR_KEYS else values[:, s.start]

    def arrays(self) -> dict[str, NDArray[np.float64]]:
        """``{key: (n,) or (n, 2) array}`` for :data:`PARAMS_INFO_KEYS`.

        The same arrays until the next :meth:`load`: read them, do not write into them.
        """
        self._handed_out = True
        return self._arrays
