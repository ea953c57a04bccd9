"""What the reference vehicle's geometry allows (docs/envelope.md; the scripted maneuvers of
docs/envelope_study.py): which obstacles a controller must cross, which must end in an emergency
stop with the front axle short of the edge, and which the study has not settled either way."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from interface.scenario import obstacle_end, ramp_angle_deg

# The limits of docs/envelope.md [m, deg], at friction 0.3 (the lowest of the paper's range).
STEP_MAX = 0.56              # climbed (scripted) up to here; 0.60 cannot be reached over
DESCENT_MAX = 0.56           # descended up to here; at 0.60 the front wheels cannot be set down
DITCH_WIDTH_MAX = 0.90       # bridged by the frame, the bottom never touched (any depth)
# Ditches wider than DITCH_WIDTH_MAX have a floor the wheels must use (trenches): crossed in
# these boxes (width min, max, depth max), unsettled elsewhere up to the drop limit.
TRENCH_BOXES = ((1.1, 1.5, 0.30),   # by today's controller, closed loop (1.1 x 0.2 and 1.5 x 0.3 m)
                (2.0, 2.0, 0.56))   # scripted: down the drop, across the floor, up the far wall
RAMP_MAX_DEG = 15.0          # driven up and down on all six wheels at friction 0.3 (20 deg: not up)
GAP_MIN = 0.30               # level ground between obstacles (see docs/envelope.md: not all settled)
# The reference vehicle (vehicles/reference.toml) axle to axle with both modules extended, and a
# wheel radius at either end [m]: level ground shorter than this is under the vehicle while it
# crosses what bounds it.
VEHICLE_LENGTH = 2 * (0.60 + 0.20) + 2 * 0.20


@dataclass(frozen=True)
class Verdict:
    inside: bool | None      # None: the study has not settled it (either ending is acceptable)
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
        inside = angle <= RAMP_MAX_DEG + 0.05  # a ramp drawn at 15 deg, its rise rounded to the mm
        return Verdict(inside, f"ramp {angle:.1f} deg {'<=' if inside else '>'} {RAMP_MAX_DEG} deg")
    w, d = obstacle["width"], obstacle["depth"]
    size = f"ditch {w:.2f} m x {d:.2f} m"
    if w <= DITCH_WIDTH_MAX:
        return Verdict(True, f"{size}: bridged (width <= {DITCH_WIDTH_MAX} m)")
    if d > DESCENT_MAX:
        return Verdict(False, f"{size}: a trench deeper than the drop limit {DESCENT_MAX} m")
    for low, high, deepest in TRENCH_BOXES:
        if low <= w <= high and d <= deepest:
            return Verdict(True, f"{size}: a trench within {low}-{high} m x {deepest} m")
    return Verdict(None, f"{size}: a trench the study has not settled")


def classify_course(obstacles: Sequence[Mapping[str, Any]]) -> list[Verdict]:
    """Each obstacle's verdict. A drop and a step back up (or a step and a drop) closer together
    than the vehicle is long are judged together as a trench (or a plateau, unsettled); the level
    ground before an obstacle shorter than GAP_MIN makes it outside; an obstacle that begins
    where a ramp ends stands on the slope and has no gap."""
    verdicts = []
    for i, obstacle in enumerate(obstacles):
        verdict = classify(obstacle)
        if i > 0:
            before = obstacles[i - 1]
            gap = obstacle["x"] - obstacle_end(before)
            on_slope = "ramp" in (before["type"], obstacle["type"]) and abs(gap) < 1e-6
            pair = (before["type"], obstacle["type"])
            if on_slope and obstacle["type"] != "ramp":  # a step or a drop where a ramp ends
                verdict = Verdict(None, f"{verdict.why}, on a slope: not settled")
            elif not on_slope and gap < GAP_MIN - 1e-9:
                verdict = Verdict(False, f"{verdict.why}; only {gap:.2f} m of level ground before it (< {GAP_MIN} m)")
            elif pair == ("descent", "step") and abs(before["depth"] - obstacle["height"]) < 1e-9 and gap < VEHICLE_LENGTH:
                verdict = classify({"type": "ditch", "x": before["x"], "width": gap, "depth": before["depth"]})
                verdict = Verdict(verdict.inside, f"pit: {verdict.why}")
            elif pair == ("step", "descent") and gap < VEHICLE_LENGTH and verdict.inside is not False:
                verdict = Verdict(None, f"plateau {before['height']:.2f} m high, {gap:.2f} m long: not settled")
        verdicts.append(verdict)
    return verdicts



def course_inside(verdicts: Sequence[Verdict]) -> bool | None:
    """A course is inside when every obstacle is, outside when one is, else unsettled."""
    if any(v.inside is False for v in verdicts):
        return False
    return True if all(v.inside for v in verdicts) else None
