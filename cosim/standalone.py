"""The standalone run: plant and controller coupled in one process, no FMU layer."""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from interface.scenario import Scenario
from interface.signals import COMMAND_NAMES, SENSOR_NAMES


class SignalFault(RuntimeError):
    """A part produced a value that is not a finite number."""


def simulate_standalone(scenario: Scenario, controller, step_size: float,
                        on_row: Callable[[float, Mapping[str, float]], bool]) -> float:
    """Step plant and controller at `step_size` until `on_row(t, signals)` says stop (True)
    or the scenario's end time passes. Returns the last simulated time."""
    from plant import Plant  # Exudyn is imported only by the run that needs it

    plant = Plant(scenario)
    try:
        t = plant.time
        while True:
            outputs = plant.outputs()
            commands = controller.step(t, {name: outputs[name] for name in SENSOR_NAMES})
            row = {**outputs, **commands}
            _check_finite(t, row)
            if on_row(t, row) or t >= scenario.end_time - 1e-9:
                return t
            plant.set_inputs({name: commands[name] for name in COMMAND_NAMES})
            plant.advance(step_size)
            t = plant.time
    finally:
        plant.close()


def _check_finite(t: float, row: Mapping[str, float]) -> None:
    bad = [name for name, value in row.items() if not math.isfinite(value)]
    if bad:
        raise SignalFault(f"at t = {t:.2f} s: not a finite number: {', '.join(bad)}")
