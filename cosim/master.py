"""A generic FMI 2.0 co-simulation master driven by an SSP 1.0 directory.

It knows nothing of vehicles: it loads the FMUs an SSP names (fmpy), checks every connection
against the FMUs' model descriptions, initializes them per FMI 2.0 and steps them with a fixed
macro step in one of two orderings:

- "jacobi": every FMU steps from the outputs all FMUs had at the start of the macro step (as
  libcosim's fixed-step algorithm does);
- "gauss-seidel": the FMUs step one after another, each on the latest outputs; the order is that
  in which components first appear as the source of a connection, then the rest in SSD order.

Every output is written to trajectory.csv row by row; a failing FMU stops the run with a message
naming the component, the signal and the simulated time, and nothing computed before is lost.
"""
from __future__ import annotations

import argparse
import atexit
import ctypes
import functools
import io
import json
import math
import os
import shutil
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks
from fmpy.logging import addLoggerProxy
from fmpy.ssp import ssd as fmpy_ssd
from lxml import etree

from .interrupts import deferred
from .outdir import OwnedFolder, write_json
from .progress import ProgressLine
from .trajectory import TrajectoryWriter

SSD_NAME = "SystemStructure.ssd"
ALGORITHMS = ("jacobi", "gauss-seidel")
OSP_ANNOTATION = "com.opensimulationplatform"
STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
FMI2_WARNING, FMI2_FATAL = 1, 4
# FMI 2.0 types the master exchanges through connections, with their ctypes.
EXCHANGED_TYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}
SETTABLE_CAUSALITIES = ("parameter", "input")
# The time grid: t = start + n * step, compared with this tolerance (relative to the step).
TIME_TOLERANCE = 1e-9
TIME_DIGITS = 12
# Log messages kept per FMU instance, quoted in a fault's reason.
LOG_MESSAGES_KEPT = 5


class CosimError(Exception):
    """A run cannot go on: a broken SSP or FMU, a mismatched interface, a failing FMU. The message
    says which component, which signal and at what simulated time; the CLI prints it without a
    traceback."""


class SspError(CosimError):
    """The SSP directory is missing, malformed or uses what this master does not support."""


class InterfaceMismatchError(CosimError):
    """Connections or bindings that do not fit the FMUs: all of them, one a line."""

    def __init__(self, mismatches: list[str]):
        self.mismatches = mismatches
        super().__init__(f"{len(mismatches)} interface mismatch(es):\n  " + "\n  ".join(mismatches))


class FmuFault(CosimError):
    """An FMU failed during the run."""

    def __init__(self, component: str, signal: str | None, sim_time: float, problem: str):
        self.component, self.signal, self.sim_time = component, signal, sim_time
        where = f"component '{component}'" + (f", signal '{signal}'" if signal else "")
        super().__init__(f"{where}, at t = {sim_time:.6g} s: {problem}")


# ---------------------------------------------------------------------------------------------
# The system structure

@dataclass(frozen=True)
class Connector:
    name: str
    kind: str  # input, output, parameter, calculatedParameter, inout


@dataclass(frozen=True)
class Component:
    name: str
    source: Path                                       # the FMU file
    connectors: tuple[Connector, ...] = ()
    parameters: Mapping[str, tuple[str, str]] = field(default_factory=dict)  # name -> (type, value text)


@dataclass(frozen=True)
class Connection:
    start_component: str
    start_connector: str
    end_component: str
    end_connector: str

    def __str__(self) -> str:
        return f"{self.start_component}.{self.start_connector} -> {self.end_component}.{self.end_connector}"


@dataclass(frozen=True)
class SystemStructure:
    ssd: Path
    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None


def read_ssp(ssp_dir: str | Path) -> SystemStructure:
    """The system structure of an SSP directory (SystemStructure.ssd, its .ssv files, resources/),
    validated against the SSP 1.0 schemas by fmpy.ssp.ssd."""
    ssp_dir = Path(ssp_dir)
    ssd_path = ssp_dir / SSD_NAME
    if not ssd_path.is_file():
        raise SspError(f"{ssp_dir}: not an SSP directory (no {SSD_NAME})")
    # fmpy reads SSPs as zip archives: give it one in memory holding the XML files of the directory.
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w") as zf:
        for path in ssp_dir.rglob("*"):
            if path.is_file() and path.suffix in (".ssd", ".ssv", ".ssm", ".ssb"):
                zf.write(path, path.relative_to(ssp_dir).as_posix())
    try:
        description = fmpy_ssd.read_ssd(archive, validate=True)
        root = etree.parse(str(ssd_path)).getroot()
    except etree.XMLSyntaxError as error:
        raise SspError(f"{ssd_path}: not well-formed XML: {error}") from None
    except KeyError as error:  # a ParameterBinding source that is not in the directory
        raise SspError(f"{ssd_path}: a referenced file is missing: {error}") from None
    except Exception as error:  # fmpy raises a bare Exception when the schema validation fails
        raise SspError(f"{ssd_path}: {error}") from None

    system = description.system
    components = []
    for element in system.elements:
        if not isinstance(element, fmpy_ssd.Component):
            raise SspError(f"{ssd_path}: element '{element.name}': only FMU components are supported "
                           "(no nested systems or signal dictionaries)")
        if not element.source:
            raise SspError(f"{ssd_path}: component '{element.name}' has no source")
        parameters: dict[str, tuple[str, str]] = {}
        for binding in element.parameterBindings:
            prefix = binding.prefix or ""
            for parameter_set in binding.parameterValues:
                for parameter in parameter_set.parameters:
                    name = parameter.name[len(prefix):] if parameter.name.startswith(prefix) else parameter.name
                    parameters[name] = (parameter.type, parameter.value)
        components.append(Component(
            name=element.name, source=(ssp_dir / element.source).resolve(),
            connectors=tuple(Connector(c.name, c.kind) for c in element.connectors), parameters=parameters))
    connections = []
    for c in system.connections:
        if c.startElement is None or c.endElement is None:
            raise SspError(f"{ssd_path}: connection {c.startConnector} -> {c.endConnector}: connections to "
                           "the system's own connectors are not supported")
        if getattr(c, "linearTransformation", None) is not None:
            raise SspError(f"{ssd_path}: connection {c.startElement}.{c.startConnector} -> "
                           f"{c.endElement}.{c.endConnector}: transformations are not supported")
        connections.append(Connection(c.startElement, c.startConnector, c.endElement, c.endConnector))
    start_time, stop_time, step_size = _default_experiment(root)
    return SystemStructure(ssd=ssd_path, name=system.name or ssp_dir.name, components=tuple(components),
                           connections=tuple(connections), start_time=start_time, stop_time=stop_time,
                           step_size=step_size)


def _default_experiment(root: etree._Element) -> tuple[float, float | None, float | None]:
    """startTime, stopTime and the fixed step: libcosim's OSP annotation
    (osp:FixedStepAlgorithm baseStepSize), else SSP's SimulationInformation/FixedStepMaster."""
    ns = fmpy_ssd.ns
    experiment = root.find("ssd:DefaultExperiment", ns)
    start, stop, step = 0.0, None, None
    if experiment is not None:
        start = float(experiment.get("startTime", 0.0))
        stop = float(experiment.get("stopTime")) if experiment.get("stopTime") is not None else None
        for annotation in experiment.findall("ssd:Annotations/ssc:Annotation", ns):
            if annotation.get("type") == OSP_ANNOTATION:
                for algorithm in annotation.iter("{*}FixedStepAlgorithm"):
                    step = float(algorithm.get("baseStepSize"))
    if step is None:
        master = root.find("ssd:System/ssd:SimulationInformation/ssd:FixedStepMaster", ns)
        if master is not None and master.get("stepSize") is not None:
            step = float(master.get("stepSize"))
    return start, stop, step


# ---------------------------------------------------------------------------------------------
# The FMUs

class _FmuLog:
    """The FMUs' log messages, kept per instance so that a fault can quote them."""

    def __init__(self):
        self.messages: dict[str, list[str]] = {}
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(ctypes.byref(self.callbacks))  # formats the C variadic message for us

    def _log(self, _env, instance_name, status, _category, message) -> None:
        if status >= FMI2_WARNING:
            kept = self.messages.setdefault(instance_name.decode(errors="replace"), [])
            kept.append(" ".join(message.decode(errors="replace").split()))
            del kept[:-LOG_MESSAGES_KEPT]

    def last(self, instance: str) -> str:
        kept = self.messages.get(instance)
        return f" (FMU says: {kept[-1]})" if kept else ""


def _status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"the illegal status {status}"


class _Slave:
    """One FMU instance with its exchange buffers: value references and values of its outputs and
    connected inputs, per type, as ctypes arrays (one FMI call per type and step)."""

    def __init__(self, component: Component, fmu_path: Path, log: _FmuLog):
        self.name, self.fmu_path, self.log = component.name, fmu_path, log
        if fmu_path.is_dir():
            raise CosimError(f"component '{self.name}': {fmu_path} is a folder, expected an FMU file (a zip archive)")
        if not fmu_path.is_file():
            raise CosimError(f"component '{self.name}': FMU file {fmu_path} does not exist")
        try:
            self.model = read_model_description(str(fmu_path), validate=False)
        except Exception as error:
            raise CosimError(f"component '{self.name}': {fmu_path} is not a readable FMU: {error}") from None
        if self.model.fmiVersion != "2.0" or self.model.coSimulation is None:
            raise CosimError(f"component '{self.name}': {fmu_path} is not an FMI 2.0 co-simulation FMU")
        self.variables = {v.name: v for v in self.model.modelVariables}
        self.outputs = [v for v in self.model.modelVariables if v.causality == "output"]
        self.fmu: FMU2Slave | None = None
        self.instantiated = False
        self.failed = False

    def load(self, unzip_root: Path) -> None:
        try:
            unzip_dir = extract(str(self.fmu_path), unzipdir=str(unzip_root / self.name))
            self.fmu = FMU2Slave(guid=self.model.guid, unzipDirectory=unzip_dir,
                                 modelIdentifier=self.model.coSimulation.modelIdentifier,
                                 instanceName=self.name)
            self.fmu.instantiate(callbacks=self.log.callbacks, loggingOn=True)
        except Exception as error:
            raise CosimError(f"component '{self.name}': cannot load {self.fmu_path}: {error}"
                             f"{self.log.last(self.name)}") from None
        self.instantiated = True
        functions = self.fmu._functions  # the raw FMI functions: the step loop checks statuses itself
        self._get = {"Real": functions["fmi2GetReal"], "Integer": functions["fmi2GetInteger"],
                     "Boolean": functions["fmi2GetBoolean"]}
        self._set = {"Real": functions["fmi2SetReal"], "Integer": functions["fmi2SetInteger"],
                     "Boolean": functions["fmi2SetBoolean"]}
        self._do_step = functions["fmi2DoStep"]

    def prepare_exchange(self, inputs: list[str]) -> None:
        """Buffers for all outputs (read each step) and for the connected `inputs`."""
        self.out = {}   # type -> (names, vr array, value array, numpy view of the values)
        self.inp = {}
        for buffers, names in ((self.out, [v.name for v in self.outputs]), (self.inp, inputs)):
            for type_name, ctype in EXCHANGED_TYPES.items():
                chosen = [n for n in names if self.variables[n].type == type_name]
                if chosen:
                    vrs = (ctypes.c_uint * len(chosen))(*(self.variables[n].valueReference for n in chosen))
                    values = (ctype * len(chosen))()
                    buffers[type_name] = (chosen, vrs, values, np.ctypeslib.as_array(values))
        self.column_names = [n for names, *_ in self.out.values() for n in names]

    def read_outputs(self, sim_time: float) -> None:
        for type_name, (names, vrs, values, view) in self.out.items():
            status = self._get[type_name](self.fmu.component, vrs, len(names), values)
            if status > FMI2_WARNING:
                self._fail(sim_time, f"fmi2Get{type_name} returned {_status_name(status)}", status)
            # a sum is finite when every term is (a cheap test for few values); an overflowing
            # sum of finite values is told apart by the search
            if type_name == "Real" and not math.isfinite(sum(view.tolist())):
                bad = np.flatnonzero(~np.isfinite(view))
                if bad.size:
                    raise FmuFault(self.name, names[bad[0]], sim_time, f"output is {float(view[bad[0]])}")

    def write_inputs(self, sim_time: float) -> None:
        for type_name, (names, vrs, values, _) in self.inp.items():
            status = self._set[type_name](self.fmu.component, vrs, len(names), values)
            if status > FMI2_WARNING:
                self._fail(sim_time, f"fmi2Set{type_name} returned {_status_name(status)}", status)

    def step(self, sim_time: float, step_size: float) -> None:
        status = self._do_step(self.fmu.component, sim_time, step_size, 1)
        if status > FMI2_WARNING:
            self._fail(sim_time, f"fmi2DoStep returned {_status_name(status)}", status)

    def output_values(self) -> list:
        return [value for *_, view in self.out.values() for value in view.tolist()]

    def set_parameters(self, parameters: Mapping[str, tuple[str, str]]) -> None:
        for name, (type_name, text) in parameters.items():
            vr = [self.variables[name].valueReference]
            try:
                if type_name == "Real":
                    self.fmu.setReal(vr, [float(text)])
                elif type_name == "Integer":
                    self.fmu.setInteger(vr, [int(text)])
                elif type_name == "Boolean":
                    self.fmu.setBoolean(vr, [text.strip().lower() in ("true", "1")])
                else:
                    self.fmu.setString(vr, [text])
            except Exception as error:
                raise CosimError(f"component '{self.name}', parameter '{name}' = {text!r}: "
                                 f"the FMU refused it: {error}") from None

    def call(self, what: str, sim_time: float, function: Callable[[], Any]) -> None:
        """An fmpy call outside the step loop; a failing status becomes an FmuFault."""
        try:
            function()
        except FMICallException as error:
            self._fail(sim_time, f"{what} returned {_status_name(error.status)}", error.status)

    def _fail(self, sim_time: float, problem: str, status: int) -> None:
        self.failed = status >= FMI2_FATAL
        raise FmuFault(self.name, None, sim_time, problem + self.log.last(self.name))

    def close(self) -> None:
        """Terminate and free the instance; one that reported fmi2Fatal is left alone: FMI 2.0 calls
        its state irreparable, and pythonfmu 0.7.0 instances, having released their Python objects
        when reporting the error, would release them again when freed and crash the process."""
        if self.instantiated and not self.failed:
            try:
                self.fmu.terminate()
            except Exception:  # an FMU in error state may refuse; it is freed all the same
                pass
            # Only the instance is freed, not the library: unloading a pythonfmu library leaves the
            # interpreter holding objects made through it.
            self.fmu.fmi2FreeInstance(self.fmu.component)
        self.instantiated = False


def check_interfaces(system: SystemStructure, slaves: Mapping[str, _Slave]) -> None:
    """Every connection, connector and parameter binding checked against the FMUs' model
    descriptions; raises InterfaceMismatchError listing all problems at once."""
    problems = []

    def variable(component: str, name: str, what: str):
        if component not in slaves:
            problems.append(f"{what} {component}.{name}: there is no component '{component}'")
            return None
        found = slaves[component].variables.get(name)
        if found is None:
            problems.append(f"{what} {component}.{name}: FMU {slaves[component].fmu_path.name} "
                            f"has no variable '{name}'")
        return found

    for slave_name, slave in slaves.items():
        component = next(c for c in system.components if c.name == slave_name)
        for connector in component.connectors:
            found = variable(slave_name, connector.name, f"connector ({connector.kind})")
            if found is not None and found.causality != connector.kind:
                problems.append(f"connector {slave_name}.{connector.name}: declared {connector.kind} in the SSD "
                                f"but the FMU has causality {found.causality}")
        for name, (type_name, _) in component.parameters.items():
            found = variable(slave_name, name, "parameter binding")
            if found is None:
                continue
            if found.causality not in SETTABLE_CAUSALITIES:
                problems.append(f"parameter binding {slave_name}.{name}: causality {found.causality} "
                                f"cannot be set (expected parameter or input)")
            if found.type != type_name:
                problems.append(f"parameter binding {slave_name}.{name}: the SSD gives a {type_name}, "
                                f"the FMU expects {found.type}")
    fed: dict[tuple[str, str], Connection] = {}
    for connection in system.connections:
        start = variable(connection.start_component, connection.start_connector, f"connection {connection}: start")
        end = variable(connection.end_component, connection.end_connector, f"connection {connection}: end")
        if start is not None and start.causality != "output":
            problems.append(f"connection {connection}: start {connection.start_connector} has causality "
                            f"{start.causality}, expected output")
        if end is not None and end.causality != "input":
            problems.append(f"connection {connection}: end {connection.end_connector} has causality "
                            f"{end.causality}, expected input")
        if start is not None and end is not None:
            if start.type != end.type:
                problems.append(f"connection {connection}: type {start.type} -> {end.type}")
            elif start.type not in EXCHANGED_TYPES:
                problems.append(f"connection {connection}: {start.type} signals are not exchanged")
        key = (connection.end_component, connection.end_connector)
        if key in fed:
            problems.append(f"connection {connection}: input already fed by {fed[key]}")
        fed[key] = connection
    if problems:
        raise InterfaceMismatchError(problems)


# ---------------------------------------------------------------------------------------------
# The run

@dataclass
class _Route:
    """One connection as buffer positions: source values[i] -> destination values[j]."""
    source: Any
    source_index: int
    target: Any
    target_index: int
    target_owner: str


def simulate_ssp(ssp_dir: str | Path, stop_time: float | None = None, step_size: float | None = None,
                 algorithm: str = "jacobi", out_dir: str | Path | None = None,
                 fmu_overrides: Mapping[str, str | Path] | None = None,
                 progress: Callable[[float], Any] | None = None,
                 on_row: Callable[[float, Mapping[str, float]], bool] | None = None,
                 record: bool = True) -> dict[str, Any]:
    """Run the SSP in `ssp_dir` from its DefaultExperiment start time to `stop_time` with macro step
    `step_size` (both default to the DefaultExperiment), writing trajectory.csv (the record, unless
    `record` is False: a caller that keeps the rows itself) and summary.json into `out_dir`
    (default: ./simulate-<ssp name>). `fmu_overrides` puts other FMU files in place of components.
    `progress(t)` is called after every step; `on_row(t, {column: value})` with every row, and when
    it returns True the run ends there (outcome "stopped").

    Returns the summary. A failing FMU ends the run early with outcome "fault"; a broken SSP or FMU
    file or a mismatched interface raises CosimError (after writing summary.json)."""
    wall_start = time.perf_counter()
    ssp_dir = Path(ssp_dir)
    out_dir = Path(out_dir) if out_dir is not None else Path.cwd() / f"simulate-{ssp_dir.name}"
    out_dir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"ssp": str(ssp_dir), "algorithm": algorithm, "start_time": 0.0,
                               "stop_time": stop_time, "step_size": step_size, "sim_time": 0.0, "steps": 0,
                               "wall_time": 0.0, "real_time_factor": None, "outcome": "fault", "reason": "",
                               "components": {}}
    slaves: dict[str, _Slave] = {}
    unzip_root = Path(tempfile.mkdtemp(prefix="run-", dir=_unzip_area()))
    writer = None
    try:
        try:
            if algorithm not in ALGORITHMS:
                raise CosimError(f"unknown algorithm {algorithm!r} (expected {' or '.join(ALGORITHMS)})")
            system = read_ssp(ssp_dir)
            start_time, stop_time, step_size = _experiment(system, stop_time, step_size)
            summary.update(start_time=start_time, stop_time=stop_time, step_size=step_size, sim_time=start_time)
            sources = _fmu_sources(system, fmu_overrides or {})
            summary["components"] = {name: str(path) for name, path in sources.items()}
            log = _FmuLog()
            for component in system.components:
                slaves[component.name] = _Slave(component, sources[component.name], log)
            check_interfaces(system, slaves)
            with deferred:  # an interrupt inside an FMU's code would be taken for its failure
                for slave in slaves.values():
                    slave.load(unzip_root)
            routes = _prepare_routes(system, slaves)
            columns = [f"{s.name}.{n}" for s in slaves.values() for n in s.column_names]
            writer = TrajectoryWriter(out_dir / "trajectory.csv", columns) if record else None
            with deferred:
                _initialize(system, slaves, routes, start_time, stop_time)
        except CosimError as error:
            summary["reason"] = str(error)
            raise
        if algorithm == "jacobi":
            macro_step = functools.partial(_jacobi_step, list(slaves.values()), routes)
        else:
            sequence = [(slaves[name], [r for r in routes if r.target_owner == name])
                        for name in _stepping_order(system)]
            macro_step = functools.partial(_gauss_seidel_step, sequence)
        sim_time = start_time
        try:
            row = _write_row(writer, columns, slaves, sim_time)
            stopped = on_row is not None and on_row(sim_time, row)
            n_steps = int(round((stop_time - start_time) / step_size))
            grid = _time_grid(start_time, n_steps, step_size)
            for n in range(1, n_steps + 1):
                if stopped:
                    break
                next_time = grid[n]
                with deferred:
                    macro_step(sim_time, step_size, next_time)
                sim_time = next_time
                summary.update(steps=n, sim_time=sim_time)
                row = _write_row(writer, columns, slaves, sim_time)
                if progress is not None:
                    progress(sim_time)
                stopped = on_row is not None and on_row(sim_time, row)
            summary.update(outcome="stopped" if stopped and summary["steps"] < n_steps else "completed", reason="")
        except FmuFault as fault:
            summary["reason"] = str(fault)
        return summary
    except BaseException as error:  # interrupted, or a bug: the summary still says what happened
        if isinstance(error, KeyboardInterrupt):
            summary["outcome"] = "interrupted"
        summary["reason"] = summary["reason"] or f"{type(error).__name__}: {error}"
        raise
    finally:
        if writer is not None:
            writer.close()
        with deferred:
            for slave in slaves.values():
                slave.close()
        summary["wall_time"] = time.perf_counter() - wall_start
        if summary["wall_time"] > 0:
            summary["real_time_factor"] = (summary["sim_time"] - summary["start_time"]) / summary["wall_time"]
        write_json(out_dir / "summary.json", summary)


def _jacobi_step(slaves: list[_Slave], routes: list[_Route], sim_time: float, step_size: float,
                 next_time: float) -> None:
    """Every FMU steps on the outputs all of them had at sim_time."""
    for route in routes:
        route.target[route.target_index] = route.source[route.source_index]
    for slave in slaves:
        slave.write_inputs(sim_time)
    for slave in slaves:
        slave.step(sim_time, step_size)
    for slave in slaves:
        slave.read_outputs(next_time)


def _gauss_seidel_step(sequence: list[tuple[_Slave, list[_Route]]], sim_time: float, step_size: float,
                       next_time: float) -> None:
    """The FMUs step one after another, each on the latest outputs of those before it."""
    for slave, routes_in in sequence:
        for route in routes_in:
            route.target[route.target_index] = route.source[route.source_index]
        slave.write_inputs(sim_time)
        slave.step(sim_time, step_size)
        slave.read_outputs(next_time)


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


def _time_grid(start_time: float, n_steps: int, step_size: float) -> list[float]:
    """The communication points, rounded so that 0.1 + 0.2 is written as 0.3."""
    return np.round(start_time + np.arange(n_steps + 1) * step_size, TIME_DIGITS).tolist()


def _fmu_sources(system: SystemStructure, overrides: Mapping[str, str | Path]) -> dict[str, Path]:
    names = [c.name for c in system.components]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise CosimError(f"FMU override for unknown component(s) {', '.join(unknown)} "
                         f"(components: {', '.join(names)})")
    return {c.name: Path(overrides[c.name]).resolve() if c.name in overrides else c.source
            for c in system.components}


def _prepare_routes(system: SystemStructure, slaves: Mapping[str, _Slave]) -> list[_Route]:
    inputs: dict[str, list[str]] = {name: [] for name in slaves}
    for c in system.connections:
        inputs[c.end_component].append(c.end_connector)
    for name, slave in slaves.items():
        slave.prepare_exchange(inputs[name])
    routes = []
    for c in system.connections:
        source, target = slaves[c.start_component], slaves[c.end_component]
        type_name = source.variables[c.start_connector].type
        source_names, _, source_values, _ = source.out[type_name]
        target_names, _, target_values, _ = target.inp[type_name]
        routes.append(_Route(source_values, source_names.index(c.start_connector),
                             target_values, target_names.index(c.end_connector), c.end_component))
    return routes


def _stepping_order(system: SystemStructure) -> list[str]:
    order = []
    for c in system.connections:
        if c.start_component not in order:
            order.append(c.start_component)
    return order + [c.name for c in system.components if c.name not in order]


def _initialize(system: SystemStructure, slaves: Mapping[str, _Slave], routes: list[_Route],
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


def _write_row(writer: TrajectoryWriter | None, columns: list[str], slaves: Mapping[str, _Slave],
               sim_time: float) -> dict[str, float]:
    row = dict(zip(columns, (v for slave in slaves.values() for v in slave.output_values())))
    if writer is not None:
        writer.write(sim_time, row)
    return row


# ---------------------------------------------------------------------------------------------
# Command line: `python -m cosim simulate SSP_DIR ...` (registered by cosim/cli.py)

EXIT_OK, EXIT_FAULT = 0, 2
SIMULATE_FILES = ("trajectory.csv", "summary.json")


def add_simulate_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("simulate", help="run an SSP directory of FMI 2.0 co-simulation FMUs",
                                   description=simulate_ssp.__doc__)
    parser.add_argument("ssp_dir", help="SSP directory (SystemStructure.ssd, resources/*.fmu)")
    parser.add_argument("--stop-time", type=float, help="end of the run [s] (default: the DefaultExperiment's)")
    parser.add_argument("--step", type=float, help="macro step [s] (default: the DefaultExperiment's)")
    parser.add_argument("--algorithm", choices=ALGORITHMS, default="jacobi")
    parser.add_argument("--out", required=True, help="output folder for trajectory.csv and summary.json")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the files of an earlier run in --out (without it such a folder is refused)")
    parser.add_argument("--fmu", action="append", default=[], metavar="NAME=PATH",
                        help="use the FMU at PATH for component NAME (repeatable)")
    parser.set_defaults(handler=main_simulate)
    return parser


def parse_fmu_overrides(pairs: list[str]) -> dict[str, str]:
    """--fmu NAME=PATH arguments as {component name: FMU path}."""
    overrides = {}
    for item in pairs:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise CosimError(f"--fmu expects NAME=PATH, got {item!r}")
        overrides[name] = path
    return overrides


def main_simulate(args: argparse.Namespace) -> int:
    try:
        overrides = parse_fmu_overrides(args.fmu)
    except CosimError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_FAULT
    progress = ProgressLine(args.stop_time or 0.0, enabled=sys.stderr.isatty() and args.stop_time is not None)
    try:
        with OwnedFolder(args.out, SIMULATE_FILES, args.overwrite):
            summary = simulate_ssp(args.ssp_dir, stop_time=args.stop_time, step_size=args.step,
                                   algorithm=args.algorithm, out_dir=args.out, fmu_overrides=overrides,
                                   progress=progress.update)
    except CosimError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_FAULT
    finally:
        progress.close()
    print(json.dumps({k: summary[k] for k in ("ssp", "outcome", "sim_time", "steps", "wall_time")}, indent=2))
    if summary["outcome"] != "completed":
        print(f"fault: {summary['reason']}", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK
