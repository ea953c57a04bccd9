"""What watches a run (libcosim's observers): each is told of the first row, of every completed
macro step and of the end, with the values of every output by `component.variable`. Observing
never stops a run; that is the execution's stop condition."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from .progress import ProgressLine
from .trajectory import TrajectoryWriter


class Observer:
    """Override what you need; every call is made once per row, in row order."""

    def simulation_initialized(self, columns: Sequence[str], time: float, values: Mapping[str, float]) -> None:
        """The initialized system at the start time: `columns` names every value of every row."""
        self.step_complete(time, values)

    def step_complete(self, time: float, values: Mapping[str, float]) -> None:
        """A macro step has ended at `time`."""

    def simulation_ended(self) -> None:
        """The run is over, however it ended."""


class CsvRecorder(Observer):
    """trajectory.csv: `time`, then every output, one row per macro step, written as the run goes."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.writer: TrajectoryWriter | None = None

    def simulation_initialized(self, columns, time, values):
        self.writer = TrajectoryWriter(self.path, columns)
        self.writer.write(time, values)

    def step_complete(self, time, values):
        self.writer.write(time, values)

    def simulation_ended(self):
        if self.writer is not None:
            self.writer.close()


class LastValues(Observer):
    """The values of the last row, and its time."""

    def __init__(self):
        self.time: float | None = None
        self.values: Mapping[str, float] = {}

    def step_complete(self, time, values):
        self.time, self.values = time, values


class ProgressObserver(Observer):
    """The one-line progress display on the terminal."""

    def __init__(self, end_time: float, enabled: bool = True):
        self.line = ProgressLine(end_time, enabled=enabled)

    def step_complete(self, time, values):
        self.line.update(time)

    def simulation_ended(self):
        self.line.close()
