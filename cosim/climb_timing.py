"""How long a step climb takes, from a run's trajectory (ground truth and the controller's
diagnostics): the time from the front wheels at the wall until the rear wheels are up (issue 10's
measure), and how long each stage of each mode lasted on the way; and a step climbed in the
standalone coupling, measured so."""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from interface.scenario import scenario_from_dict
from interface.signals import mode_name

from .envelope import STEP_MAX

STEP_X = 2.5    # [m] where run_step_climb puts the step (as sweeps/capability.toml does)

def column(trajectory, name: str) -> np.ndarray:
    """One signal of a trajectory: a structured array (read_trajectory) or a mapping of sequences."""
    return np.asarray(trajectory[name], dtype=float)


def climb_time(trajectory, step_x: float, wheel_radius: float) -> float | None:
    """Seconds from the front wheels at the edge (their leading point, front axle x + r, at step_x:
    the controller stops them about 0.2 m short and lifts them, so they get there raised) until
    the rear wheels are up (the rear axle past step_x: its wheel stands on the top). None when
    either never happens. The whole maneuver, from the step seen, is the climb mode's stages
    (stage_durations)."""
    t, front, rear = column(trajectory, "time"), column(trajectory, "x_front"), column(trajectory, "x_rear")
    at_wall = np.flatnonzero(front + wheel_radius >= step_x)
    up = np.flatnonzero(rear >= step_x)
    if at_wall.size == 0 or up.size == 0:
        return None
    return float(t[up[0]] - t[at_wall[0]])


def stage_durations(trajectory) -> list[tuple[str, int, float, float]]:
    """Each stretch of one (mode, stage): (mode name, stage, start time, duration [s]), in order."""
    t, mode, stage = column(trajectory, "time"), column(trajectory, "mode"), column(trajectory, "stage")
    if t.size == 0:
        return []
    change = np.flatnonzero((np.diff(mode) != 0) | (np.diff(stage) != 0)) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [t.size - 1]))
    return [(mode_name(mode[a]), int(stage[a]), float(t[a]), float(t[b] - t[a])) for a, b in zip(starts, ends)]


def run_step_climb(height: float, friction: float, algorithm: str = "gauss-seidel", latency: float = 0.0,
                   controller: Mapping[str, Any] | None = None, end_time: float = 60.0) -> dict[str, Any]:
    """A step of `height` at STEP_X on level ground, driven up at 0.3 m/s by the situational
    controller (its settings overridden by `controller`, a scenario's [controller] table), in the
    standalone coupling in `algorithm`'s order with `latency` of sensor delay, until the outcome.
    Returns the outcome, whether it is the envelope's (a step up to STEP_MAX completed, a higher
    one stopped with the front axle short of the wall), the climb time, the largest pitch [deg],
    the front axle's furthest x and the stage durations."""
    from controller import Controller
    from .outcome import OutcomeMonitor
    from .run import controller_settings
    from .standalone import simulate_standalone

    scenario = scenario_from_dict({"name": "step_climb", "end_time": end_time, "goal_x": STEP_X + 1.5, "speed": 0.3,
                                   "controller": dict(controller or {}),
                                   "terrain": {"friction": friction,
                                               "obstacles": [{"type": "step", "x": STEP_X, "height": height}]},
                                   "sensors": {"latency": latency}}, source="run_step_climb")
    settings = controller_settings(scenario)
    monitor = OutcomeMonitor(goal_x=scenario.goal_x, end_time=scenario.end_time)
    rows: dict[str, list[float]] = {name: [] for name in ("time", "x_front", "x_rear", "mode", "stage", "pitch")}

    def on_row(t, row):
        rows["time"].append(t)
        for name in tuple(rows)[1:]:
            rows[name].append(row[name])
        monitor.update(t, row)

    simulate_standalone(scenario, Controller(settings), settings.period, on_row,
                        should_stop=lambda: monitor.outcome is not None, algorithm=algorithm)
    expected = "completed" if height <= STEP_MAX else "emergency_stop"
    front_max = max(rows["x_front"])
    return {"outcome": monitor.outcome,
            "as_expected": monitor.outcome == expected and (expected == "completed" or front_max < STEP_X),
            "climb_time": climb_time(rows, STEP_X, scenario.params["vehicle"]["wheel_radius"]),
            "max_pitch_deg": math.degrees(max(abs(p) for p in rows["pitch"])), "front_max": front_max,
            "stages": stage_durations(rows)}
