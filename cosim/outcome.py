"""How a vehicle run ends, judged from its signals step by step (the same for every coupling)."""
from __future__ import annotations

import math
from collections.abc import Mapping

from interface.signals import MODES, mode_name

EMERGENCY_STOP = MODES.index("emergency_stop")
# Past these the vehicle has tipped over: it cannot right itself with its drives.
TIP_ROLL = math.radians(30.0)
TIP_PITCH = math.radians(80.0)
# An emergency stop has ended once the vehicle stood still for this long.
STOP_SETTLE_TIME = 1.0
STOP_SPEED = 0.01  # m/s


class OutcomeMonitor:
    """Feed it every row; `outcome` becomes set when the run should end."""

    def __init__(self, goal_x: float, end_time: float):
        self.goal_x, self.end_time = goal_x, end_time
        self.outcome: str | None = None
        self.completion_time: float | None = None
        self.max_abs_pitch = 0.0
        self.max_abs_roll = 0.0
        self.modes_visited: list[str] = []
        self._still_since: float | None = None
        self._last: tuple[float, float] | None = None

    def update(self, t: float, signals: Mapping[str, float]) -> str | None:
        pitch, roll = signals["pitch"], signals["roll"]
        self.max_abs_pitch = max(self.max_abs_pitch, abs(pitch))
        self.max_abs_roll = max(self.max_abs_roll, abs(roll))
        mode = int(signals.get("mode", 0))
        name = mode_name(mode)
        if name not in self.modes_visited:
            self.modes_visited.append(name)
        speed = 0.0
        if self._last is not None and t > self._last[0]:
            speed = abs(signals["x"] - self._last[1]) / (t - self._last[0])
        self._last = (t, signals["x"])

        if abs(roll) > TIP_ROLL or abs(pitch) > TIP_PITCH:
            self.outcome = "tipped_over"
        elif signals["x_rear"] > self.goal_x:
            self.outcome = "completed"
            self.completion_time = t
        elif mode == EMERGENCY_STOP and speed < STOP_SPEED:
            self._still_since = t if self._still_since is None else self._still_since
            if t - self._still_since >= STOP_SETTLE_TIME:
                self.outcome = "emergency_stop"
        else:
            self._still_since = None
        if self.outcome is None and t >= self.end_time - 1e-9:
            self.outcome = "timeout"
        return self.outcome

    def summary(self) -> dict:
        return {"completion_time": self.completion_time, "max_abs_pitch": self.max_abs_pitch,
                "max_abs_roll": self.max_abs_roll, "modes_visited": list(self.modes_visited)}
