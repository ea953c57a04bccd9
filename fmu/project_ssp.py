"""The project's co-simulation system as an SSP directory: the plant and controller FMUs wired by the
signal interface, their file parameters bound, a 10 ms macro step."""
from __future__ import annotations

from pathlib import Path

from cosim.ssp import DEFAULT_STEP_SIZE, ComponentSpec, write_ssp
from interface.signals import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS

from .build import DEFAULT_OUT_DIR, build_fmus

PLANTS = ("Plant", "PlantFine")
CONTROLLERS = ("Controller", "BaselineController")


def write_project_ssp(ssp_dir: str | Path, scenario_toml: str, plant: str = "Plant",
                      controller: str = "Controller", fmu_dir: str | Path = DEFAULT_OUT_DIR,
                      stop_time: float | None = None, step_size: float = DEFAULT_STEP_SIZE) -> Path:
    """Write an SSP directory with components "plant" and "controller" (the named FMUs, built or
    reused in `fmu_dir`), both given the scenario (the TOML text of a scenario file, so that the
    directory runs anywhere); returns the directory."""
    if plant not in PLANTS or controller not in CONTROLLERS:
        raise ValueError(f"expected a plant of {PLANTS} and a controller of {CONTROLLERS}, "
                         f"got {plant!r} and {controller!r}")
    fmus = build_fmus(fmu_dir, [plant, controller])
    files = {"scenario": scenario_toml}
    return write_ssp(ssp_dir, [
        ComponentSpec("plant", fmus[plant], PLANT_INPUTS, PLANT_OUTPUTS, files),
        ComponentSpec("controller", fmus[controller], CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, files),
    ], step_size=step_size, stop_time=stop_time, name="sixwheel")
