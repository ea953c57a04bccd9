"""The standalone run: plant and controller coupled in one process, no FMU layer, in either of the
master's orders, with the same trajectory as the co-simulation of that order:

- "gauss-seidel": the controller steps on the sensors of time t, the plant then integrates over
  [t, t + h] with those commands (the paper's control step);
- "jacobi": both step from the values of time t, so the plant integrates over [t, t + h] with the
  commands the controller computed from the sensors of t - h (one step of latency, as in any real
  sampled loop and in libcosim); over the first step it has the FMU's initial commands, zero.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from interface.scenario import Scenario
from interface.signals import COMMAND_NAMES, SENSOR_NAMES

from .master.interrupts import deferred
from .master import ALGORITHMS, time_grid

# The orders are the master's; a vehicle run takes the paper's control step unless told otherwise.
DEFAULT_ALGORITHM = "gauss-seidel"


class SignalFault(RuntimeError):
    """A part produced a value that is not a finite number."""


def simulate_standalone(scenario: Scenario, controller, step_size: float,
                        on_row: Callable[[float, Mapping[str, float]], None],
                        should_stop: Callable[[], bool] = lambda: False, algorithm: str = DEFAULT_ALGORITHM) -> float:
    """Step plant and controller at `step_size` in `algorithm`'s order, handing every row to
    `on_row(t, signals)`, until `should_stop()` or the scenario's end time. Each row holds the
    sensors of t and the commands computed from them; t runs on the master's time grid, so that a
    row is the cosim row of the same order bit for bit. Returns the last simulated time."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r} (expected {' or '.join(ALGORITHMS)})")
    from plant import Plant  # Exudyn is imported only by the run that needs it

    plant = Plant(scenario)
    delayed = algorithm == "jacobi"
    applied = dict.fromkeys(COMMAND_NAMES, 0.0)
    n_steps = int(round((scenario.end_time - plant.time) / step_size))
    grid = time_grid(plant.time, n_steps, step_size)
    try:
        for n, t in enumerate(grid):
            outputs = plant.outputs()
            commands = controller.step(t, {name: outputs[name] for name in SENSOR_NAMES})
            row = {**outputs, **commands}
            _check_finite(t, row)
            on_row(t, row)
            if should_stop() or n == n_steps:
                return t
            current = {name: commands[name] for name in COMMAND_NAMES}
            plant.set_inputs(applied if delayed else current)
            applied = current
            with deferred:  # an interrupt ends the run between steps, never inside Exudyn's
                plant.advance(step_size)
    finally:
        plant.close()


def _check_finite(t: float, row: Mapping[str, float]) -> None:
    # the sum of finite numbers is finite unless it overflows: one test per row, the names only
    # when it fails
    if math.isfinite(sum(row.values())):
        return
    bad = [name for name, value in row.items() if not math.isfinite(value)]
    if bad:
        raise SignalFault(f"at t = {t:.2f} s: not a finite number: {', '.join(bad)}")
