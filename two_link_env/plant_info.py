"""The episode's plant parameters as ``info`` entries: one flat key per number.

``info`` holds only NumPy values, so that array clients (torchrl's automatic info reader,
Gymnasium's vector envs, SB3's info lists) read it as they read the state and the reward terms.
Each parameter of :class:`~two_link_env.params.ArmParams` is the key ``params_<field>``, and
each joint of the per-joint ``friction`` and ``coulomb`` its own key (``params_friction1``,
``params_friction2``), as the fields ``m1``/``m2`` are (:data:`PARAMS_INFO_KEYS`). The single env
reports ``np.float64`` scalars, the vector env float64 arrays of shape ``(N,)``.
``params_lc1``/``params_lc2`` are the centres of mass in use (``l1``/``l2`` for the point-mass
default). :func:`params_from_info` turns an info back into the ``ArmParams``, e.g. to replay an
episode's plant with ``reset(options={"params": ...})``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from two_link_env.params import ArmParams

PARAMS_INFO_KEYS: Final = (
    "params_m1", "params_m2", "params_l1", "params_l2", "params_g",
    "params_friction1", "params_friction2", "params_coulomb1", "params_coulomb2",
    "params_lc1", "params_lc2", "params_I1", "params_I2",
)  # fmt: skip
"""The ``info`` keys of the plant's parameters, in :class:`ArmParams` field order."""


def _values(params: ArmParams) -> tuple[float, ...]:
    """The parameters in :data:`PARAMS_INFO_KEYS` order."""
    p = params
    return (p.m1, p.m2, p.l1, p.l2, p.g, *p.friction, *p.coulomb, p.com1, p.com2, p.I1, p.I2)


def params_info(params: ArmParams) -> dict[str, np.float64]:
    """``params`` as the single env's ``info`` entries, ``np.float64`` scalars."""
    return dict(zip(PARAMS_INFO_KEYS, np.array(_values(params)), strict=True))


def params_from_info(info: Mapping[str, Any], arm: int | None = None) -> ArmParams:
    """The :class:`ArmParams` that an ``info`` reports (arm ``arm`` of a vector env's info).

    A centre of mass at the end of its link comes back as ``lc = None``, the point-mass default
    (the same plant).

    Raises:
        KeyError: If ``info`` lacks one of :data:`PARAMS_INFO_KEYS`.
    """
    v = {
        key.removeprefix("params_"): float(info[key] if arm is None else info[key][arm])
        for key in PARAMS_INFO_KEYS
    }
    return ArmParams(
        m1=v["m1"], m2=v["m2"], l1=v["l1"], l2=v["l2"], g=v["g"],
        friction=(v["friction1"], v["friction2"]), coulomb=(v["coulomb1"], v["coulomb2"]),
        lc1=None if v["lc1"] == v["l1"] else v["lc1"],
        lc2=None if v["lc2"] == v["l2"] else v["lc2"],
        I1=v["I1"], I2=v["I2"],
    )  # fmt: skip


class PlantInfoArrays:
    """The ``params_*`` arrays of ``n`` arms, as every vector-env step hands them out.

    Arrays once handed out never change. A key whose values :meth:`load` changes gets a new
    array at the next hand-out; the others keep theirs, so that steps between resets, and resets
    that load the same plant again (every reset of a configuration without randomization), cost
    nothing.

    Args:
        n: Number of arms.
        params: The plant every arm starts with.
    """

    def __init__(self, n: int, params: ArmParams) -> None:
        """See the class docstring."""
        self._table = np.tile(np.array(_values(params))[:, None], (1, n))
        self._masks = np.ones((len(PARAMS_INFO_KEYS), n), dtype=bool)
        self._entries: dict[str, NDArray[Any]] = {}
        for key, values, mask in zip(PARAMS_INFO_KEYS, self._table, self._masks, strict=True):
            self._entries[key] = values.copy()
            self._entries[f"_{key}"] = mask
        self._changed = np.zeros(len(PARAMS_INFO_KEYS), dtype=bool)

    def load(self, rows: NDArray[np.int64], params: Sequence[ArmParams] | ArmParams) -> None:
        """Set the plants of arms ``rows``: one ``ArmParams`` for all, or one per row."""
        if isinstance(params, ArmParams):
            values = np.array(_values(params))[:, None]
        else:
            values = np.array([_values(p) for p in params]).reshape(-1, len(PARAMS_INFO_KEYS)).T
        old = self._table[:, rows]
        # compared bit for bit (0.0 and -0.0 differ), so the arrays handed out stay exact
        self._changed |= (old.view(np.uint64) != values.view(np.uint64)).any(axis=1)
        self._table[:, rows] = values

    def entries(self) -> dict[str, NDArray[Any]]:
        """Each key's ``(n,)`` array and its all-true ``_key`` mask (Gymnasium's vector info).

        The same arrays until a :meth:`load` changes their values: read them, do not write
        into them.
        """
        if self._changed.any():
            for j in np.flatnonzero(self._changed).tolist():
                self._entries[PARAMS_INFO_KEYS[j]] = self._table[j].copy()
            self._changed[:] = False
        return self._entries
