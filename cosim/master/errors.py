"""What goes wrong in a co-simulation, each naming the component, the signal and the time."""
from __future__ import annotations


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
