"""The baseline: nominal mode only, to show what the situational controller buys. The rear wheels
drive at the cruise speed, the frame is held straight and retracted; nothing is ever detected."""
from __future__ import annotations

from collections.abc import Mapping

from interface.signals import DIAGNOSTIC_NAMES

from .drives import Drives, Task
from .estimates import estimates
from .settings import Settings
from .stage import NOMINAL


class BaselineController:
    def __init__(self, settings: Settings):
        self.s = settings
        self.drives = Drives(settings)

    def step(self, t: float, sensors: Mapping[str, float]) -> dict[str, float]:
        task = Task(wheels={"rear": self.s.cruise_speed}, bend=0.0, bend_rate=self.s.speeds["lower_rate"])
        commands = self.drives.step(task, sensors)
        diagnostics = {"mode": NOMINAL, "stage": 0}
        for i, e in enumerate(estimates(self.s.vehicle, sensors), 1):  # (1), (2): the same diagnostics
            diagnostics[f"H_{i}"], diagnostics[f"L_{i}"] = e.H, e.L
        return {**commands, **{name: diagnostics[name] for name in DIAGNOSTIC_NAMES}}
