"""The plant and controller variants of the project, each named once: what a user calls it
(`python -m cosim run --controller NAME`), the FMU built for it (its model name, and the file
fmu/build/<fmu>.fmu), the pythonfmu slave script it is built from (in fmu/), and the class the
standalone coupling steps in place of the FMU (where there is one). The command line, the SSP writer and the FMU
builder all read this table."""
from __future__ import annotations

import importlib
from dataclasses import dataclass

from .config import ConfigError


@dataclass(frozen=True)
class Variant:
    role: str            # "plant" or "controller"
    name: str
    fmu: str
    script: str
    implementation: str | None  # "module:Class" for the standalone coupling, imported only then
    description: str

    def load(self) -> type:
        if self.implementation is None:
            raise ConfigError("variants", self.role, f"the {self.role} {self.name!r} exists only as an FMU "
                                                     "(use the cosim coupling)")
        module, _, name = self.implementation.partition(":")
        return getattr(importlib.import_module(module), name)


PLANTS = {variant.name: variant for variant in (
    Variant("plant", "exudyn", "Plant", "plant_fmu.py", "plant:Plant",
            "the Exudyn plant with the solver of the vehicle file"),
    Variant("plant", "exudyn-fine", "PlantFine", "plant_fine_fmu.py", None,
            "the same plant, explicit midpoint at 0.5 ms (a reference for the default solver)"),
)}
CONTROLLERS = {variant.name: variant for variant in (
    Variant("controller", "situational", "Controller", "controller_fmu.py", "controller:Controller",
            "the situational controller: modes, stages, PID drives"),
    Variant("controller", "baseline", "BaselineController", "baseline_fmu.py", "controller.baseline:BaselineController",
            "nominal mode only: what the situational controller buys"),
)}
DEFAULT_PLANT, DEFAULT_CONTROLLER = "exudyn", "situational"
VARIANTS = (*PLANTS.values(), *CONTROLLERS.values())
FMU_VARIANTS = {variant.fmu: variant for variant in VARIANTS}


def variant(role: str, name: str) -> Variant:
    """The plant or controller variant `name`; a ConfigError lists the known ones."""
    table = PLANTS if role == "plant" else CONTROLLERS
    if name not in table:
        raise ConfigError("variants", role, f"unknown {role} {name!r} (expected one of {', '.join(table)})")
    return table[name]
