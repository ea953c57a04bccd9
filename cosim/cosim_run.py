"""The cosim coupling of a vehicle run: plant and controller FMUs under the generic master.

Writes the run's SSP directory (the .ssd, the FMUs and the scenario inside it) to <out>/ssp and
the master's summary to <out>/cosim; hands the run's rows to `on_row` by plain signal names, as
the standalone run does. The master keeps no record of its own: the run's trajectory holds every
value (`python -m cosim simulate <out>/ssp` writes one, `component.variable` columns).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from .master import simulate_ssp

# The FMUs each controller choice of a run uses.
CONTROLLER_FMUS = {"situational": "Controller", "baseline": "BaselineController"}
PLANT_FMU = "Plant"


class CosimRunFault(RuntimeError):
    """The master ended the run with a fault: its reason names the component, signal and time."""


def simulate_cosim(scenario_toml: str, end_time: float, step_size: float, controller: str, out: Path,
                   on_row: Callable[[float, Mapping[str, float]], bool],
                   fmu_overrides: Mapping[str, str | Path] | None = None, algorithm: str = "gauss-seidel") -> dict:
    """Run the scenario (its TOML text) as a co-simulation in the master's `algorithm` order
    (Gauss-Seidel: the controller steps first, as in the paper's control step); returns the
    master's summary with the paths of the SSP directory and the FMUs used."""
    from fmu.project_ssp import write_project_ssp

    ssp_dir = write_project_ssp(out / "ssp", scenario_toml, plant=PLANT_FMU, controller=CONTROLLER_FMUS[controller],
                                stop_time=end_time, step_size=step_size)
    realign = _Realign(on_row)
    summary = simulate_ssp(ssp_dir, algorithm=algorithm, out_dir=out / "cosim", fmu_overrides=fmu_overrides,
                           on_row=realign, record=False)
    realign.flush()
    summary["ssp"] = str(ssp_dir)
    if summary["outcome"] == "fault":
        raise CosimRunFault(summary["reason"])
    return summary


class _Realign:
    """Rows by plain names, each pairing the plant's outputs at t with the commands the controller
    computed from them: the master shows those one macro step later (an FMU's outputs are those
    at the end of its step), so the plant's half of a row waits for the next one."""

    def __init__(self, on_row: Callable[[float, Mapping[str, float]], bool]):
        self.on_row = on_row
        self.pending: tuple[float, dict[str, float]] | None = None
        self.last_controller: dict[str, float] = {}
        self.stopped = False
        self._names: dict[str, tuple[bool, str]] = {}  # column -> (a controller's?, plain name)

    def __call__(self, t: float, values: Mapping[str, float]) -> bool:
        plant, controller = {}, {}
        names = self._names
        for column, value in values.items():
            if column not in names:
                component, name = column.split(".", 1)
                names[column] = (component == "controller", name)
            of_controller, name = names[column]
            (controller if of_controller else plant)[name] = value
        self.last_controller = controller
        if self.pending is not None:
            pending_t, pending_plant = self.pending
            self.stopped = self.on_row(pending_t, {**pending_plant, **controller})
        self.pending = (t, plant)
        return self.stopped

    def flush(self) -> None:
        """The last plant row, with the commands the controller gave last (nothing computed is lost)."""
        if self.pending is not None and not self.stopped:
            t, plant = self.pending
            self.on_row(t, {**plant, **self.last_controller})
        self.pending = None
