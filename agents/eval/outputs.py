"""Trajectory files: one file per policy and scenario holding all its written episodes.

Columns are :data:`agents.eval.results.TRAJECTORY_COLUMNS` (``episode, t, q1, q2, dq1, dq2, qd1,
qd2, tau1, tau2, tau_dist1, tau_dist2``). The format is Parquet when ``pyarrow`` is installed and
CSV otherwise (:func:`trajectory_format`; run cards record which). Episodes are appended as the
engine finishes them, so writing every episode of a large evaluation needs no more memory than
one block.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from types import TracebackType
from typing import Any, Final

import numpy as np

from agents.eval.results import TRAJECTORY_COLUMNS, Trajectory

FORMATS: Final = ("parquet", "csv")


def trajectory_format() -> str:
    """``"parquet"`` if ``pyarrow`` is importable, else ``"csv"``."""
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ModuleNotFoundError:
        return "csv"
    return "parquet"


def file_stem(policy: str, scenario: str) -> str:
    """A file-name-safe ``<policy>__<scenario>`` (``ppo:runs/a`` becomes ``ppo_runs_a``)."""
    return re.sub(r"[^A-Za-z0-9._=+-]+", "_", f"{policy}__{scenario}").strip("_")


class TrajectoryWriter:
    """Appends episodes to ``folder/<stem>.<format>``; use as a context manager.

    Args:
        folder: Where the file goes (the output's staging folder).
        stem: File name without extension (see :func:`file_stem`).
        fmt: ``"parquet"`` or ``"csv"`` (default: :func:`trajectory_format`).
    """

    def __init__(self, folder: Path, stem: str, fmt: str | None = None) -> None:
        self.format = trajectory_format() if fmt is None else fmt
        if self.format not in FORMATS:
            raise ValueError(f"format must be one of {list(FORMATS)}, got {fmt!r}")
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / f"{stem}.{self.format}"
        self.episodes = 0
        self._fh: Any = None
        self._writer: Any = None

    def __enter__(self) -> TrajectoryWriter:
        if self.format == "csv":
            self._fh = self.path.open("w", newline="", encoding="utf-8")
            self._writer = csv.writer(self._fh, lineterminator="\n")
            self._writer.writerow(TRAJECTORY_COLUMNS)
        return self

    def write(self, episode: int, trajectory: Trajectory) -> None:
        """Append one episode."""
        table = trajectory.table(episode)
        if self.format == "csv":
            for row in table:
                self._writer.writerow([int(row[0]), *(repr(float(v)) for v in row[1:])])
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            columns = {
                name: pa.array(table[:, c].astype(np.int64) if c == 0 else table[:, c])
                for c, name in enumerate(TRAJECTORY_COLUMNS)
            }
            batch = pa.table(columns)
            if self._writer is None:
                self._writer = pq.ParquetWriter(str(self.path), batch.schema)
            self._writer.write_table(batch)
        self.episodes += 1

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.format == "csv":
            self._fh.close()
        elif self._writer is not None:
            self._writer.close()
