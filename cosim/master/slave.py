"""One FMU instance as the master sees it (libcosim's slave): loaded with fmpy, its outputs and
connected inputs in exchange buffers, every FMI status checked; and the check of a system's
connections and parameter bindings against the FMUs' model descriptions.

Call order: `Slave(...)`, `load`, `prepare_exchange`, `set_parameters` and the initialization
calls, then per step `write_inputs`, `step`, `read_outputs`; `close` at the end. A failing status
raises FmuFault; one that reported fmi2Fatal is left alone when closed.
"""
from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks
from fmpy.logging import addLoggerProxy

from .errors import CosimError, FmuFault, InterfaceMismatchError
from .ssp import Component, Connection, SystemStructure

STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
FMI2_WARNING, FMI2_FATAL = 1, 4
# FMI 2.0 types the master exchanges through connections, with their ctypes.
EXCHANGED_TYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}
SETTABLE_CAUSALITIES = ("parameter", "input")
# Log messages kept per FMU instance, quoted in a fault's reason.
LOG_MESSAGES_KEPT = 5


class FmuLog:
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


class Slave:
    """One FMU instance with its exchange buffers: value references and values of its outputs and
    connected inputs, per type, as ctypes arrays (one FMI call per type and step)."""

    def __init__(self, component: Component, fmu_path: Path, log: FmuLog):
        self.name, self.fmu_path, self.log = component.name, fmu_path, log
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
        # The library's own FMI functions (fmpy set their argument types): the step loop checks
        # the statuses itself, without fmpy's per-call wrapper.
        library = self.fmu.dll
        self._get = {"Real": library.fmi2GetReal, "Integer": library.fmi2GetInteger,
                     "Boolean": library.fmi2GetBoolean}
        self._set = {"Real": library.fmi2SetReal, "Integer": library.fmi2SetInteger,
                     "Boolean": library.fmi2SetBoolean}
        self._do_step = library.fmi2DoStep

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


def check_interfaces(system: SystemStructure, slaves: Mapping[str, Slave]) -> None:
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
