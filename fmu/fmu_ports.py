"""What the project's FMU wrappers share: FMI variables made from interface signals, with their
values held in dicts that the wrapped plant or controller reads and fills.

Every FMU built by fmu.build carries the `fmu` package in its resources; its slave scripts import
this module as fmu.fmu_ports.
"""
import atexit
import ctypes
import functools
import os
import sys
import threading
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class SignalSlave(Fmi2Slave):
    """A slave whose Real and Integer values are read and written in lists a master repeats every
    step: pythonfmu looks up and type-checks each variable on every call, here each list is
    checked once (pythonfmu's own check, which raises TypeError) and its getters or setters kept."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._accessors = {}  # (kind, value references) -> getters or setters

    def _kept(self, kind: str, vrs, check) -> list:
        """The getters or setters of the value references `vrs`, checked by pythonfmu's `check`
        the first time this list comes."""
        key = (kind, tuple(vrs))
        accessors = self._accessors.get(key)
        if accessors is None:
            check()
            side = "getter" if kind.startswith("get") else "setter"
            accessors = self._accessors[key] = [getattr(self.vars[vr], side) for vr in vrs]
        return accessors

    def get_real(self, vrs):
        return [float(get()) for get in self._kept("get_real", vrs, lambda: Fmi2Slave.get_real(self, vrs))]

    def get_integer(self, vrs):
        return [int(get()) for get in self._kept("get_integer", vrs, lambda: Fmi2Slave.get_integer(self, vrs))]

    def set_real(self, vrs, values):
        setters = self._kept("set_real", vrs, lambda: Fmi2Slave.set_real(self, vrs, values))
        for set_value, value in zip(setters, values):
            set_value(value)

    def set_integer(self, vrs, values):
        setters = self._kept("set_integer", vrs, lambda: Fmi2Slave.set_integer(self, vrs, values))
        for set_value, value in zip(setters, values):
            set_value(value)


def register_signals(slave, signals, causality, values: dict) -> None:
    """One FMI variable per interface signal, its value in values[signal.name]."""
    for signal in signals:
        integer = signal.type == "Integer"
        values[signal.name] = 0 if integer else 0.0
        setter = None
        if causality == Fmi2Causality.input:
            def setter(value, name=signal.name):
                values[name] = value
        slave.register_variable((Integer if integer else Real)(
            signal.name, causality=causality,
            variability=Fmi2Variability.discrete if integer else Fmi2Variability.continuous,
            description=f"{signal.description} [{signal.unit}]",
            getter=lambda name=signal.name: values[name], setter=setter))


def register_parameter(slave, name: str, description: str, kind=String) -> None:
    """A fixed parameter held in the attribute `name` of `slave`."""
    slave.register_variable(kind(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                 description=description))


BUNDLED_VEHICLE = "vehicles/reference.toml"  # inside every project FMU's resources


def bundled_or_given(given: str, resources: str, bundled: str) -> Path:
    """The file a path parameter names, or the one bundled in the FMU resources when it is empty."""
    return Path(given).expanduser().resolve() if given else Path(resources) / bundled


def store(values: dict, new: dict, signals) -> None:
    """values updated from `new` for every signal, Integer ones as int (FMI Integer needs one)."""
    reals, integers = _names_by_type(signals)
    for name in reals:
        values[name] = float(new[name])
    for name in integers:
        values[name] = int(new[name])


@functools.cache
def _names_by_type(signals) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The names of the Real and of the Integer signals (store runs every step)."""
    return (tuple(s.name for s in signals if s.type != "Integer"), tuple(s.name for s in signals if s.type == "Integer"))


# pythonfmu 0.7.0's FMU library, on every fmi2Instantiate, runs the slave module's code again in
# the module's namespace and then releases one reference to that namespace that it never owned;
# after a few instances in one process the namespace is freed under the interpreter and the process
# crashes. Each FMU script calls hold_namespace(globals()) at module level: that line runs on import
# and again in each such re-run, before the release, so the count stays balanced.
_HELD_NAMESPACES = []


def hold_namespace(namespace: dict) -> None:
    _HELD_NAMESPACES.append(namespace)


# pythonfmu 0.7.0's FMU library keeps its interpreter guard in a static std::shared_ptr (pyState) and
# resets it again from a library destructor (finalizePythonInterpreter). At process exit the C++
# static destructor runs first and frees the guard; the library destructor then releases the freed
# control block once more and writes into freed heap memory. Depending on what the heap holds there
# the exit goes unnoticed or aborts later ("corrupted double-linked list", exit code 134, often in
# the fini of a library loaded before the FMU, such as libGLX). Resetting the guard ourselves while
# Python shuts down leaves both destructors an empty pointer. Where the host runs Python itself the
# guard holds nothing (it finalizes the interpreter only if it started it), so nothing is lost.
PYTHONFMU_FINALIZER = "finalizePythonInterpreter"


class _LoadedObject(ctypes.Structure):  # the head of glibc's struct dl_phdr_info
    _fields_ = [("address", ctypes.c_void_p), ("name", ctypes.c_char_p)]


_EACH_LOADED_OBJECT = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_LoadedObject), ctypes.c_size_t, ctypes.c_void_p)


def loaded_fmu_libraries() -> list[str]:
    """Paths of the FMU binaries (<fmu>/binaries/<platform>/<id>.so) loaded in this process."""
    names = []

    def collect(info, _size, _data):
        name = info.contents.name.decode(errors="surrogateescape") if info.contents.name else ""
        if Path(name).parent.parent.name == "binaries":
            names.append(name)
        return 0

    ctypes.CDLL(None).dl_iterate_phdr(_EACH_LOADED_OBJECT(collect), None)
    return names


def reset_pythonfmu_guards() -> int:
    """Reset the interpreter guard of every pythonfmu library loaded in this process (see above);
    returns how many were reset. Only where the process itself runs Python (its interpreter started
    on the main thread): an interpreter that pythonfmu started is finalized through that guard."""
    if threading.main_thread().native_id != os.getpid():
        return 0
    reset = 0
    for path in loaded_fmu_libraries():
        try:  # the loaded object, by the name the loader knows it under (its file may be gone)
            library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        except OSError:
            continue
        finalizer = getattr(library, PYTHONFMU_FINALIZER, None)
        if finalizer is not None:
            finalizer()
            reset += 1
    return reset


if sys.platform.startswith("linux"):  # the Linux build's library destructor; Windows (DllMain) is untested
    atexit.register(reset_pythonfmu_guards)
