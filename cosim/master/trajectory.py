"""Trajectory CSV files, written row by row as a run goes so that a fault loses nothing."""
from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

# Rows are flushed to disk this often; a killed process loses at most these.
FLUSH_EVERY = 10


class TrajectoryWriter:
    """CSV with a `time` column, then `columns`; use as a context manager."""

    def __init__(self, path: str | Path, columns: Sequence[str]):
        self.path = Path(path)
        self.columns = list(columns)
        self._file = self.path.open("w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(["time", *self.columns])
        self._pending = 0
        self.rows = 0

    def write(self, time: float, values: Mapping[str, float]) -> None:
        self._csv.writerow([_fmt(time), *(_fmt(values[c]) for c in self.columns)])
        self.rows += 1
        self._pending += 1
        if self._pending >= FLUSH_EVERY:
            self._file.flush()
            self._pending = 0

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "TrajectoryWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _fmt(value: float) -> str:
    if type(value) is float:  # nearly every value: the shortest text that reads back the same
        return repr(value)
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return repr(float(value))


def read_trajectory(path: str | Path) -> np.ndarray:
    """A trajectory CSV as a numpy structured array with one field per column."""
    path = Path(path)
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="", dtype=float, encoding="utf-8")
    if data.size == 0 or data.dtype.names is None or "time" not in data.dtype.names:
        raise ValueError(f"{path}: not a trajectory (expected a header starting with 'time' and at least one row)")
    return np.atleast_1d(data)
