"""What the project's FMU wrappers share: FMI variables made from interface signals, with their
values held in dicts that the wrapped plant or controller reads and fills.

Bundled at the top of every project FMU's resources (hence the distinct module name).
"""
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real, String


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
    for signal in signals:
        value = new[signal.name]
        values[signal.name] = int(value) if signal.type == "Integer" else float(value)


# pythonfmu 0.7.0's FMU library, on every fmi2Instantiate, runs the slave module's code again in
# the module's namespace and then releases one reference to that namespace that it never owned;
# after a few instances in one process the namespace is freed under the interpreter and the process
# crashes. Each FMU script calls hold_namespace(globals()) at module level: that line runs on import
# and again in each such re-run, before the release, so the count stays balanced.
_HELD_NAMESPACES = []


def hold_namespace(namespace: dict) -> None:
    _HELD_NAMESPACES.append(namespace)
