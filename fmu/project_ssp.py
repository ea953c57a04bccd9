"""The project's co-simulation system as an SSP directory: the plant and controller FMUs wired by the
signal interface, their file parameters bound, a 10 ms macro step."""
from __future__ import annotations

from pathlib import Path

from cosim.master.ssp import DEFAULT_STEP_SIZE, ComponentSpec, write_ssp
from interface.signals import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS

from interface.variants import DEFAULT_CONTROLLER, DEFAULT_PLANT, variant

from .build import DEFAULT_OUT_DIR, build_fmus


def write_project_ssp(ssp_dir: str | Path, scenario_toml: str, plant: str = DEFAULT_PLANT,
                      controller: str = DEFAULT_CONTROLLER, fmu_dir: str | Path = DEFAULT_OUT_DIR,
                      stop_time: float | None = None, step_size: float = DEFAULT_STEP_SIZE) -> Path:
    """Write an SSP directory with components "plant" and "controller" (the FMUs of the named
    variants of interface/variants.py, built or reused in `fmu_dir`), both given the scenario (the
    TOML text of a scenario file, so that the directory runs anywhere); returns the directory."""
    plant_fmu, controller_fmu = variant("plant", plant).fmu, variant("controller", controller).fmu
    fmus = build_fmus(fmu_dir, [plant_fmu, controller_fmu])
    files = {"scenario": scenario_toml}
    return write_ssp(ssp_dir, [
        ComponentSpec("plant", fmus[plant_fmu], PLANT_INPUTS, PLANT_OUTPUTS, files),
        ComponentSpec("controller", fmus[controller_fmu], CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, files),
    ], step_size=step_size, stop_time=stop_time, name="sixwheel")
