"""What the project's FMU wrappers share: FMI variables made from interface signals, with their
values held in dicts that the wrapped plant or controller reads and fills.

Every FMU built by fmu.build carries the `fmu` package in its resources; its slave scripts import
this module as fmu.fmu_ports.
"""
import atexit
import ctypes
import operator
import os
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class SignalValues(dict):
    """The values of a list of interface signals by name, Real ones as float and Integer ones as
    int, as FMI passes them: what a SignalSlave's signal variables read and write."""

    def __init__(self, signals):
        super().__init__((s.name, 0 if s.type == "Integer" else 0.0) for s in signals)
        self._reals = tuple(s.name for s in signals if s.type != "Integer")
        self._integers = tuple(s.name for s in signals if s.type == "Integer")
        self._pick_reals, self._pick_integers = _picker(self._reals), _picker(self._integers)

    def store(self, new: Mapping) -> None:
        """Every signal's value from `new`, converted to its type (a KeyError names a missing one)."""
        self.update(zip(self._reals, map(float, self._pick_reals(new))))
        self.update(zip(self._integers, map(int, self._pick_integers(new))))


def _picker(names: Sequence[str]) -> Callable[[Mapping], tuple]:
    """A function giving the values of `names` in a mapping as a tuple, at C speed."""
    if len(names) == 1:
        name = names[0]
        return lambda mapping: (mapping[name],)
    return operator.itemgetter(*names) if names else lambda mapping: ()


class SignalSlave(Fmi2Slave):
    """A slave whose interface signals are FMI variables with their values in SignalValues.

    A master repeats the same lists of value references every step, and pythonfmu looks up and
    type-checks each variable on every call. Here each list is checked once (pythonfmu's own
    check, which raises TypeError) and kept as one access of the SignalValues that hold it: an
    operator.itemgetter to read, dict.update to write. A list that is not all signals of one
    SignalValues (a parameter in it, say) keeps its variables' own getters and setters."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._signal_homes = {}  # value reference -> (the SignalValues holding it, signal name)
        self._accessors = {}  # (kind, value references) -> reader or writer of that list

    def register_signals(self, signals, causality) -> SignalValues:
        """One FMI variable per interface signal (an input, or an output); returns their values."""
        values = SignalValues(signals)
        for signal in signals:
            integer = signal.type == "Integer"
            setter = None
            if causality == Fmi2Causality.input:
                def setter(value, name=signal.name):
                    values[name] = value
            variable = (Integer if integer else Real)(
                signal.name, causality=causality,
                variability=Fmi2Variability.discrete if integer else Fmi2Variability.continuous,
                description=f"{signal.description} [{signal.unit}]",
                getter=lambda name=signal.name: values[name], setter=setter)
            self.register_variable(variable)
            self._signal_homes[variable.value_reference] = (values, signal.name)
        return values

    def register_parameter(self, name: str, description: str, kind=String) -> None:
        """A fixed parameter held in the attribute `name`."""
        self.register_variable(kind(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description=description))

    def get_real(self, vrs):
        key = ("get_real", tuple(vrs))
        return (self._accessors.get(key) or self._keep(key, Fmi2Slave.get_real, vrs))()

    def get_integer(self, vrs):
        key = ("get_integer", tuple(vrs))
        return (self._accessors.get(key) or self._keep(key, Fmi2Slave.get_integer, vrs))()

    def set_real(self, vrs, values):
        key = ("set_real", tuple(vrs))
        (self._accessors.get(key) or self._keep(key, Fmi2Slave.set_real, vrs, values))(values)

    def set_integer(self, vrs, values):
        key = ("set_integer", tuple(vrs))
        (self._accessors.get(key) or self._keep(key, Fmi2Slave.set_integer, vrs, values))(values)

    def _keep(self, key, check, vrs, *values) -> Callable:
        """The accessor of the list `vrs`, kept once pythonfmu's `check` has passed it."""
        check(self, vrs, *values)
        kind = key[0]
        if kind.startswith("get"):
            accessor = self._reader(vrs, float if kind == "get_real" else int)
        else:
            accessor = self._writer(vrs)
        self._accessors[key] = accessor
        return accessor

    def _reader(self, vrs, convert) -> Callable[[], list]:
        signals = self._signals_of_one_home(vrs)
        if signals is None:
            getters = [self.vars[vr].getter for vr in vrs]
            return lambda: [convert(get()) for get in getters]
        values, names = signals
        pick = _picker(names)
        return lambda: list(pick(values))  # SignalValues hold their values converted

    def _writer(self, vrs) -> Callable[[Sequence], None]:
        signals = self._signals_of_one_home(vrs)
        if signals is None:
            setters = [self.vars[vr].setter for vr in vrs]

            def write(new):
                for set_value, value in zip(setters, new):
                    set_value(value)
            return write
        values, names = signals
        return lambda new: values.update(zip(names, new))

    def _signals_of_one_home(self, vrs) -> tuple[SignalValues, tuple[str, ...]] | None:
        """The SignalValues holding every variable of `vrs` and their names, if one holds them all."""
        homes = [self._signal_homes.get(vr) for vr in vrs]
        if not homes or None in homes or any(values is not homes[0][0] for values, _ in homes):
            return None
        return homes[0][0], tuple(name for _, name in homes)


BUNDLED_VEHICLE = "vehicles/reference.toml"  # inside every project FMU's resources


def bundled_or_given(given: str, resources: str, bundled: str) -> Path:
    """The file a path parameter names, or the one bundled in the FMU resources when it is empty."""
    return Path(given).expanduser().resolve() if given else Path(resources) / bundled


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
