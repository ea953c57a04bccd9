"""An execution (libcosim's noun): the slaves of one SSP system, an algorithm that steps them with
a fixed macro step, observers that watch every row, and a stop condition apart from them.

    execution = Execution(ssp_dir, algorithm="jacobi")          # read and checked, nothing loaded
    execution.add_observer(CsvRecorder(out / "trajectory.csv"))
    execution.stop_when(lambda t, values: values["plant.x"] > 4.0)
    summary = execution.run()                                   # load, initialize, step, free

Every connection and parameter binding is checked against the FMUs' model descriptions before
anything is loaded, all mismatches at once; a failing FMU ends the run with outcome "fault" and a
reason naming the component, the signal and the simulated time; the observers have seen every
row computed before it.
"""
from __future__ import annotations

import atexit
import functools
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np

from .algorithm import ALGORITHM_CLASSES, ALGORITHMS, Route, connect
from .errors import CosimError, FmuFault
from .interrupts import deferred
from .observers import CsvRecorder, Observer, ProgressObserver
from .outdir import write_json
from .slave import FmuLog, Slave, check_interfaces
from .ssp import SystemStructure, read_ssp

# The time grid: t = start + n * step, compared with this tolerance (relative to the step).
TIME_TOLERANCE = 1e-9
TIME_DIGITS = 12

StopCondition = Callable[[float, Mapping[str, float]], bool]


class Execution:
    """One run of an SSP system from its start time to `stop_time` with macro step `step_size`
    (both default to the SSP's DefaultExperiment); `fmu_overrides` puts other FMU files in place
    of components. Run it once."""

    def __init__(self, ssp_dir: str | Path, algorithm: str = "jacobi", stop_time: float | None = None,
                 step_size: float | None = None, fmu_overrides: Mapping[str, str | Path] | None = None):
        if algorithm not in ALGORITHMS:
            raise CosimError(f"unknown algorithm {algorithm!r} (expected {' or '.join(ALGORITHMS)})")
        self.algorithm_name = algorithm
        self.system: SystemStructure = read_ssp(ssp_dir)
        self.start_time, self.stop_time, self.step_size = _experiment(self.system, stop_time, step_size)
        self.sources = _fmu_sources(self.system, fmu_overrides or {})
        self.log = FmuLog()
        self.slaves = {c.name: Slave(c, self.sources[c.name], self.log) for c in self.system.components}
        check_interfaces(self.system, self.slaves)
        self.observers: list[Observer] = []
        self.stop_conditions: list[StopCondition] = []
        self.summary: dict[str, Any] = {
            "ssp": str(ssp_dir), "algorithm": algorithm, "start_time": self.start_time,
            "stop_time": self.stop_time, "step_size": self.step_size, "sim_time": self.start_time, "steps": 0,
            "wall_time": 0.0, "real_time_factor": None, "outcome": "fault", "reason": "",
            "components": {name: str(path) for name, path in self.sources.items()}}
        self._ran = False

    def add_observer(self, observer: Observer) -> None:
        self.observers.append(observer)

    def stop_when(self, condition: StopCondition) -> None:
        """End the run after the first row for which `condition(t, values)` is true (outcome "stopped")."""
        self.stop_conditions.append(condition)

    def run(self) -> dict[str, Any]:
        """Load and initialize the FMUs, step to the stop time (or a stop condition), free them.
        Returns the summary: outcome completed | stopped | fault, with the reason of a fault."""
        if self._ran:
            raise CosimError("an execution runs once: make a new one")
        self._ran = True
        summary = self.summary
        wall_start = time.perf_counter()
        unzip_root = Path(tempfile.mkdtemp(prefix="run-", dir=_unzip_area()))
        started: list[Observer] = []
        try:
            try:
                with deferred:  # an interrupt inside an FMU's code would be taken for its failure
                    for slave in self.slaves.values():
                        slave.load(unzip_root)
                routes = connect(self.system, self.slaves)
                algorithm = ALGORITHM_CLASSES[self.algorithm_name](self.system, self.slaves, routes)
                columns = [f"{s.name}.{n}" for s in self.slaves.values() for n in s.column_names]
                with deferred:
                    _initialize(self.system, self.slaves, routes, self.start_time, self.stop_time)
            except CosimError as error:
                summary["reason"] = str(error)
                raise
            sim_time = self.start_time
            n_steps = int(round((self.stop_time - self.start_time) / self.step_size))
            try:
                values = self._row(columns)
                for observer in self.observers:
                    started.append(observer)
                    observer.simulation_initialized(columns, sim_time, values)
                stopped = self._should_stop(sim_time, values)
                grid = time_grid(self.start_time, n_steps, self.step_size)
                for n in range(1, n_steps + 1):
                    if stopped:
                        break
                    next_time = grid[n]
                    with deferred:
                        algorithm.step(sim_time, self.step_size, next_time)
                    sim_time = next_time
                    summary.update(steps=n, sim_time=sim_time)
                    values = self._row(columns)
                    for observer in self.observers:
                        observer.step_complete(sim_time, values)
                    stopped = self._should_stop(sim_time, values)
                summary.update(outcome="stopped" if stopped and summary["steps"] < n_steps else "completed",
                               reason="")
            except FmuFault as fault:
                summary["reason"] = str(fault)
            return summary
        except BaseException as error:  # interrupted, or a bug: the summary still says what happened
            if isinstance(error, KeyboardInterrupt):
                summary["outcome"] = "interrupted"
            summary["reason"] = summary["reason"] or f"{type(error).__name__}: {error}"
            raise
        finally:
            for observer in started:
                observer.simulation_ended()
            with deferred:
                for slave in self.slaves.values():
                    slave.close()
            summary["wall_time"] = time.perf_counter() - wall_start
            if summary["wall_time"] > 0:
                summary["real_time_factor"] = (summary["sim_time"] - summary["start_time"]) / summary["wall_time"]

    def _row(self, columns: list[str]) -> dict[str, float]:
        return dict(zip(columns, chain.from_iterable([slave.output_values() for slave in self.slaves.values()])))

    def _should_stop(self, sim_time: float, values: Mapping[str, float]) -> bool:
        return any(condition(sim_time, values) for condition in self.stop_conditions)


def simulate_ssp(ssp_dir: str | Path, stop_time: float | None = None, step_size: float | None = None,
                 algorithm: str = "jacobi", out_dir: str | Path | None = None,
                 fmu_overrides: Mapping[str, str | Path] | None = None, progress: bool = False,
                 observers: tuple[Observer, ...] = ()) -> dict[str, Any]:
    """Run the SSP in `ssp_dir` and write trajectory.csv (`time`, then `component.variable` for
    every output) and summary.json into `out_dir` (default ./simulate-<ssp name>). `progress`
    shows a progress line on the terminal; `observers` watch the run too.

    Returns the summary. A failing FMU ends the run early with outcome "fault"; a broken SSP or FMU
    file or a mismatched interface raises CosimError (after writing summary.json)."""
    ssp_dir = Path(ssp_dir)
    out_dir = Path(out_dir) if out_dir is not None else Path.cwd() / f"simulate-{ssp_dir.name}"
    out_dir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"ssp": str(ssp_dir), "algorithm": algorithm, "outcome": "fault", "reason": ""}
    try:
        execution = Execution(ssp_dir, algorithm=algorithm, stop_time=stop_time, step_size=step_size,
                              fmu_overrides=fmu_overrides)
        summary = execution.summary
        execution.add_observer(CsvRecorder(out_dir / "trajectory.csv"))
        if progress:
            execution.add_observer(ProgressObserver(execution.stop_time))
        for observer in observers:
            execution.add_observer(observer)
        return execution.run()
    except CosimError as error:
        summary["reason"] = summary["reason"] or str(error)
        raise
    finally:
        write_json(out_dir / "summary.json", summary)


def time_grid(start_time: float, n_steps: int, step_size: float) -> list[float]:
    """The communication points, rounded so that 0.1 + 0.2 is written as 0.3."""
    return np.round(start_time + np.arange(n_steps + 1) * step_size, TIME_DIGITS).tolist()


UNZIP_PREFIX = "cosim-fmus-"


@functools.cache
def _unzip_area() -> Path:
    """Where this process extracts FMUs, removed when it exits: not sooner, because pythonfmu FMUs
    import their bundled Python packages from there, and the interpreter may import more of them
    (a submodule not loaded yet) after the run that extracted them has ended. Its name holds the
    pid: the areas of processes that were killed (no exit handler ran) are removed here."""
    root = Path(tempfile.gettempdir())
    for stale in root.glob(f"{UNZIP_PREFIX}*-*"):
        pid = stale.name[len(UNZIP_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)
    area = Path(tempfile.mkdtemp(prefix=f"{UNZIP_PREFIX}{os.getpid()}-", dir=root))
    atexit.register(shutil.rmtree, area, ignore_errors=True)
    return area


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _experiment(system: SystemStructure, stop_time: float | None,
                step_size: float | None) -> tuple[float, float, float]:
    start = system.start_time
    stop = stop_time if stop_time is not None else system.stop_time
    step = step_size if step_size is not None else system.step_size
    if stop is None:
        raise CosimError(f"{system.ssd}: no stop time (give one, or a DefaultExperiment stopTime)")
    if step is None:
        raise CosimError(f"{system.ssd}: no step size (give one, or a DefaultExperiment with the "
                         f"osp:FixedStepAlgorithm baseStepSize annotation)")
    if not (math.isfinite(step) and step > 0):
        raise CosimError(f"step size must be a positive number, got {step}")
    if not math.isfinite(stop):
        raise CosimError(f"stop time must be a finite number, got {stop}")
    if stop < start:
        raise CosimError(f"stop time {stop} is before the start time {start}")
    n_steps = (stop - start) / step
    if abs(n_steps - round(n_steps)) > TIME_TOLERANCE * max(1.0, n_steps):
        raise CosimError(f"the run from {start} to {stop} s is not a whole number of {step} s steps")
    return start, stop, step


def _fmu_sources(system: SystemStructure, overrides: Mapping[str, str | Path]) -> dict[str, Path]:
    names = [c.name for c in system.components]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise CosimError(f"FMU override for unknown component(s) {', '.join(unknown)} "
                         f"(components: {', '.join(names)})")
    return {c.name: Path(overrides[c.name]).resolve() if c.name in overrides else c.source
            for c in system.components}


def _initialize(system: SystemStructure, slaves: Mapping[str, Slave], routes: list[Route],
                start_time: float, stop_time: float) -> None:
    """FMI 2.0 initialization: setupExperiment, parameters and start values, initialization mode
    with the connections propagated (one pass per component, so feed-through chains settle), exit."""
    components = {c.name: c for c in system.components}
    for slave in slaves.values():
        slave.call("setupExperiment", start_time, lambda: slave.fmu.setupExperiment(startTime=start_time,
                                                                                     stopTime=stop_time))
        slave.set_parameters(components[slave.name].parameters)
    for slave in slaves.values():
        slave.call("enterInitializationMode", start_time, slave.fmu.enterInitializationMode)
    for _ in slaves:
        for slave in slaves.values():
            slave.read_outputs(start_time)
        for route in routes:
            route.target[route.target_index] = route.source[route.source_index]
        for slave in slaves.values():
            slave.write_inputs(start_time)
    for slave in slaves.values():
        slave.call("exitInitializationMode", start_time, slave.fmu.exitInitializationMode)
        slave.read_outputs(start_time)
