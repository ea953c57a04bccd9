"""The cosim coupling of a vehicle run: plant and controller FMUs under the generic master.

Writes the run's SSP directory (the .ssd, the FMUs and the scenario inside it) to <out>/ssp and
the master's summary to <out>/cosim; hands the run's rows to `on_row` by plain signal names, as
the standalone run does, and ends the run when `should_stop()` says so. The master keeps no record
of its own: the run's trajectory holds every value (`python -m cosim simulate <out>/ssp` writes
one, `component.variable` columns).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from .master import Execution, Observer, write_json
from .standalone import DEFAULT_ALGORITHM



class CosimRunFault(RuntimeError):
    """The master ended the run with a fault: its reason names the component, signal and time."""


def simulate_cosim(scenario_toml: str, end_time: float, step_size: float, plant: str, controller: str, out: Path,
                   on_row: Callable[[float, Mapping[str, float]], None], should_stop: Callable[[], bool],
                   fmu_overrides: Mapping[str, str | Path] | None = None, algorithm: str = DEFAULT_ALGORITHM) -> dict:
    """Run the scenario (its TOML text) as a co-simulation of the `plant` and `controller` variants
    (interface/variants.py) in the master's `algorithm` order
    (Gauss-Seidel: the controller steps first, as in the paper's control step); returns the
    master's summary with the paths of the SSP directory and the FMUs used."""
    from .project_ssp import write_project_ssp  # builds the FMUs: pythonfmu, only for a cosim run

    ssp_dir = write_project_ssp(out / "ssp", scenario_toml, plant=plant, controller=controller,
                                stop_time=end_time, step_size=step_size)
    execution = Execution(ssp_dir, algorithm=algorithm, fmu_overrides=fmu_overrides)
    realign = _Realign(on_row)
    execution.add_observer(realign)
    # the run's judge sees each row through on_row; the master stops on its word
    execution.stop_when(lambda t, values: should_stop())
    try:
        summary = execution.run()
    finally:
        (out / "cosim").mkdir(parents=True, exist_ok=True)
        write_json(out / "cosim" / "summary.json", execution.summary)
    if not should_stop():
        realign.flush()
    summary["ssp"] = str(ssp_dir)
    if summary["outcome"] == "fault":
        raise CosimRunFault(summary["reason"])
    return summary


class _Realign(Observer):
    """Rows by plain names, each pairing the plant's outputs at t with the commands the controller
    computed from them: the master shows those one macro step later (an FMU's outputs are those
    at the end of its step), so the plant's half of a row waits for the next one."""

    def __init__(self, on_row: Callable[[float, Mapping[str, float]], None]):
        self.on_row = on_row
        self.pending: tuple[float, dict[str, float]] | None = None
        self.last_controller: dict[str, float] = {}

    def simulation_initialized(self, columns, t, values):
        # each component's plain names, and their columns' places in a row
        split = [column.split(".", 1) for column in columns]
        self._plant = [(name, i) for i, (component, name) in enumerate(split) if component != "controller"]
        self._controller = [(name, i) for i, (component, name) in enumerate(split) if component == "controller"]
        self.step_complete(t, values)

    def step_complete(self, t: float, values: Mapping[str, float]) -> None:
        row = list(values.values())
        plant = {name: row[i] for name, i in self._plant}
        controller = {name: row[i] for name, i in self._controller}
        self.last_controller = controller
        if self.pending is not None:
            pending_t, pending_plant = self.pending
            self.on_row(pending_t, {**pending_plant, **controller})
        self.pending = (t, plant)

    def flush(self) -> None:
        """The last plant row, with the commands the controller gave last (nothing computed is lost)."""
        if self.pending is not None:
            t, plant = self.pending
            self.on_row(t, {**plant, **self.last_controller})
        self.pending = None
