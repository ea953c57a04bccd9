"""What the reference vehicle's geometry allows (docs/envelope.md, found by the scripted maneuvers
of docs/envelope_study.py): which obstacles a controller must cross, and which must end in an
emergency stop with the front axle short of the edge."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from interface.scenario import obstacle_end, ramp_angle_deg

# The limits of docs/envelope.md [m, deg]. A ditch is "narrow" when its width is at most
# DITCH_WIDTH_MAX (crossed bridged, its bottom never touched); wider ones are trenches (the
# wheels roll over the floor) and must be at least TRENCH_WIDTH_MIN wide.
STEP_MAX = 0.50
DESCENT_MAX = 0.50
DITCH_WIDTH_MAX = 0.70
TRENCH_WIDTH_MIN = 0.80
TRENCH_WIDTH_MAX = 2.00
TRENCH_DEPTH_MAX = 0.56
RAMP_MAX_DEG = 15.0
GAP_MIN = 0.30


@dataclass(frozen=True)
class Verdict:
    inside: bool
    why: str


def classify(obstacle: Mapping[str, Any]) -> Verdict:
    """Whether one scenario obstacle is inside the envelope, and the limit that says so."""
    kind = obstacle["type"]
    if kind == "step":
        h = obstacle["height"]
        return Verdict(h <= STEP_MAX, f"step {h:.2f} m {'<=' if h <= STEP_MAX else '>'} {STEP_MAX} m")
    if kind == "descent":
        d = obstacle["depth"]
        return Verdict(d <= DESCENT_MAX, f"drop {d:.2f} m {'<=' if d <= DESCENT_MAX else '>'} {DESCENT_MAX} m")
    if kind == "ramp":
        angle = abs(ramp_angle_deg(obstacle))
        return Verdict(angle <= RAMP_MAX_DEG + 1e-9,
                       f"ramp {angle:.1f} deg {'<=' if angle <= RAMP_MAX_DEG + 1e-9 else '>'} {RAMP_MAX_DEG} deg")
    w, d = obstacle["width"], obstacle["depth"]
    size = f"ditch {w:.2f} m x {d:.2f} m"
    if w <= DITCH_WIDTH_MAX:
        return Verdict(True, f"{size}: bridged (width <= {DITCH_WIDTH_MAX} m)")
    if w < TRENCH_WIDTH_MIN:
        return Verdict(False, f"{size}: too wide to bridge, too narrow to roll through "
                              f"({DITCH_WIDTH_MAX} < width < {TRENCH_WIDTH_MIN} m)")
    if w > TRENCH_WIDTH_MAX or d > TRENCH_DEPTH_MAX:
        return Verdict(False, f"{size}: trench beyond {TRENCH_WIDTH_MAX} m x {TRENCH_DEPTH_MAX} m")
    return Verdict(True, f"{size}: trench within {TRENCH_WIDTH_MIN}-{TRENCH_WIDTH_MAX} m x {TRENCH_DEPTH_MAX} m")


def classify_course(obstacles: Sequence[Mapping[str, Any]]) -> list[Verdict]:
    """Each obstacle's verdict, with the level ground before it (from the one before) too short
    when less than GAP_MIN; an obstacle that begins where a ramp ends (or a ramp where one ends)
    stands on the slope and has no gap."""
    verdicts = []
    for i, obstacle in enumerate(obstacles):
        verdict = classify(obstacle)
        if i > 0:
            before = obstacles[i - 1]
            gap = obstacle["x"] - obstacle_end(before)
            on_slope = "ramp" in (before["type"], obstacle["type"]) and abs(gap) < 1e-6
            if not on_slope and gap < GAP_MIN - 1e-9:
                verdict = Verdict(False, f"{verdict.why}; only {gap:.2f} m of level ground before it (< {GAP_MIN} m)")
        verdicts.append(verdict)
    return verdicts
