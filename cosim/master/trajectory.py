"""Trajectory CSV files, written row by row as a run goes so that a fault loses nothing."""
from __future__ import annotations

import csv
import operator
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .interrupts import deferred
from .outdir import OutputError

# Rows are flushed to disk this often; a killed process loses at most these.
FLUSH_EVERY = 10
# The types whose text _fmt gives as repr does (%r): a row of only these is formatted in one go.
PLAIN_TYPES = frozenset((float, int))


class TrajectoryWriter:
    """CSV with a `time` column, then `columns`; use as a context manager. The file only ever
    grows by whole rows: when a write fails (a full disk) the file is cut back to the last
    whole row and OutputError is raised."""

    def __init__(self, path: str | Path, columns: Sequence[str]):
        self.path = Path(path)
        self.columns = list(columns)
        try:
            self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as error:
            raise OutputError(self.path, error) from None
        self._lines: list[str] = []
        self._csv = csv.writer(_Lines(self._lines))
        self._size = 0  # bytes of whole rows on disk
        self._csv.writerow(["time", *self.columns])
        self.flush()
        self.rows = 0
        self._row = operator.itemgetter(*self.columns) if len(self.columns) > 1 else lambda v: (v[self.columns[0]],)
        # the row as csv.writer writes _fmt's texts (no text of a number needs quoting), in one
        # format operation: half the cost of a _fmt call per value (0.6 s of CPU on the standard course)
        self._line = ",".join(["%r"] * (1 + len(self.columns))) + self._csv.dialect.lineterminator

    def write(self, time: float, values: Mapping[str, float]) -> None:
        row = (time, *self._row(values))
        if PLAIN_TYPES.issuperset(map(type, row)):
            self._lines.append(self._line % row)
        else:
            self._csv.writerow([_fmt(value) for value in row])
        self.rows += 1
        if len(self._lines) >= FLUSH_EVERY:
            self.flush()

    def flush(self) -> None:
        if not self._lines or self._fd is None:
            return
        data = "".join(self._lines).encode()
        self._lines.clear()
        with deferred:  # a signal does not leave the size unrecorded between two writes
            try:
                written = 0
                while written < len(data):
                    written += os.write(self._fd, data[written:])
            except OSError as error:
                os.ftruncate(self._fd, self._size)
                os.lseek(self._fd, self._size, os.SEEK_SET)
                raise OutputError(self.path, error) from None
            self._size += len(data)

    def close(self) -> None:
        if self._fd is not None:
            try:
                self.flush()
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self) -> "TrajectoryWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Lines:
    """What csv.writer writes to: each row's text, kept for the next flush."""

    def __init__(self, lines: list[str]):
        self.write = lines.append


def _fmt(value: float) -> str:
    if type(value) is float:  # nearly every value: the shortest text that reads back the same
        return repr(value)
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return repr(float(value))


def read_trajectory(path: str | Path) -> np.ndarray:
    """A trajectory CSV as a numpy structured array with one field per column."""
    path = Path(path)
    expected = "expected a header starting with 'time' and at least one row"
    try:
        data = np.genfromtxt(path, delimiter=",", names=True, deletechars="", dtype=float, encoding="utf-8")
    except IndexError:  # numpy's way of saying the file is empty
        raise ValueError(f"{path}: not a trajectory (an empty file; {expected})") from None
    if data.size == 0 or data.dtype.names is None or "time" not in data.dtype.names:
        raise ValueError(f"{path}: not a trajectory ({expected})")
    return np.atleast_1d(data)


def last_time(path: str | Path) -> float | None:
    """The time of the last whole row of a trajectory CSV (one a killed run may have left), or
    None when there is no row."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            header = f.readline()
            f.seek(0, os.SEEK_END)
            f.seek(max(len(header), f.tell() - 64 * 1024))
            tail = f.read().decode(errors="replace").splitlines()
    except OSError:
        return None
    fields = header.count(b",") + 1
    for line in reversed(tail):
        cells = line.split(",")
        if len(cells) == fields:
            try:
                return float(cells[0])
            except ValueError:
                return None
    return None
