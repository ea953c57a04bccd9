"""The baseline: nominal mode only, to show what the situational controller buys. The rear wheels
drive at the cruise speed, the frame is held straight and retracted; nothing is ever detected."""
from __future__ import annotations

from collections.abc import Mapping

from .drives import Drives, Task
from .estimates import diagnostics, estimates
from .settings import Settings
from .stage import NOMINAL


class BaselineController:
    def __init__(self, settings: Settings):
        self.s = settings
        self.drives = Drives(settings)

    def step(self, t: float, sensors: Mapping[str, float]) -> dict[str, float]:
        task = Task(wheels={"rear": self.s.cruise_speed}, bend=0.0, bend_rate=self.s.speeds["lower_rate"])
        commands = self.drives.step(task, sensors)
        return {**commands, **diagnostics(NOMINAL, 0, estimates(self.s.vehicle, sensors))}  # (1), (2)
