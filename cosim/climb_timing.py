"""How long a step climb takes, from a run's trajectory (ground truth and the controller's
diagnostics): the time from the front wheels at the wall until the rear wheels are up (issue 10's
measure), and how long each stage of each mode lasted on the way."""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from interface.signals import mode_name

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
