"""Mode selection (paper, Fig. 3) and the nominal mode (Fig. 5 pos 1)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from interface.vehicle import TIPPING_MARGIN, roll_guard, tipping_pitch

from ..drives import Task
from ..estimates import Estimate
from ..settings import Settings
from ..stage import (DITCH_CROSSING, EMERGENCY, EMERGENCY_STOP, NOMINAL, STAY, STEP_CLIMB, STEP_DESCENT, Context,
                     DitchObstacle, DropObstacle, Sensors, Stage, StepObstacle, Switch)


@dataclass
class Selection:
    """What the selection keeps between periods: the mode the estimates ask for and for how many
    periods in a row (a switch needs confirm_samples), where rangefinder 2 last saw level
    ground (the near edge of a depression), and the terrain rangefinder 2 has swept ahead of the
    front wheels (track_terrain), and for how long the front has stood at a wall in nominal."""
    candidate: int = NOMINAL
    count: int = 0
    edge_seen_x: float | None = None
    terrain: list[tuple[float, float]] = field(default_factory=list)   # beam 2's hit points (x, height) [m]
    hit_from_front: tuple[float, float] | None = None   # beam 2's hit now, from the front wheels' contact (dx, dz) [m]
    height: float = 0.0               # the middle axle's height, dead-reckoned from the odometry and its pitch [m]
    travelled: float | None = None    # the odometry at the last period
    at_wall: int = 0                  # periods in a row rangefinder 2 has faced a wall (facing_wall) in nominal
    rear_low: int = 0                 # periods in a row the rear wheels have stood below a wall (rear_at_wall) in nominal
    middle_low: int = 0               # ... and the middle wheels (middle_at_wall)

    def reset(self) -> None:
        self.candidate, self.count, self.at_wall, self.rear_low, self.middle_low = NOMINAL, 0, 0, 0, 0


def track_terrain(settings: Settings, selection: Selection, middle_x: float, sensors: Sensors, e2: Estimate) -> None:
    """The profile rangefinder 2 sweeps ahead of the front wheels, every period, in every mode: its
    hit points in the odometry's frame, heights counted from a datum that the middle axle carries
    along by its travel and pitch. Points closer together than terrain_spacing are not kept (a
    slope between them would be noise); points the front wheels have passed are dropped. Where
    it last saw level ground is the near edge of a depression (kept in every mode: the descent
    after a ditch crossing once took the ditch's edge for the drop's)."""
    if selection.travelled is not None:
        selection.height += (middle_x - selection.travelled) * math.sin(sensors["incl_rear_pitch"])
    selection.travelled = middle_x
    terrain, spacing = selection.terrain, settings.thresholds["terrain_spacing"]
    reach = settings.vehicle.axle_spacing + sensors["ext_front"]
    front_x = middle_x + reach * math.cos(sensors["incl_front_pitch"])
    while terrain and terrain[0][0] < front_x:
        terrain.pop(0)
    selection.hit_from_front = hit_from_front_wheels(settings, sensors, e2) if e2.hit else None
    if not e2.hit:
        return
    if abs(e2.H) <= settings.thresholds["ground"]:   # kept in every mode: a drop can follow a maneuver
        selection.edge_seen_x = middle_x + e2.x
    point = (middle_x + e2.x, selection.height + e2.H)
    if not terrain or math.hypot(point[0] - terrain[-1][0], point[1] - terrain[-1][1]) >= spacing:
        terrain.append(point)


def hit_from_front_wheels(settings: Settings, sensors: Sensors, e2: Estimate) -> tuple[float, float]:
    """Rangefinder 2's hit point from the front wheels: dx ahead of their axle, dz above the ground
    under them (e2 is counted from the middle axle and the ground under its wheels; the front
    module reaches ahead of them by its length at its pitch)."""
    reach, pitch = settings.vehicle.axle_spacing + sensors["ext_front"], sensors["incl_front_pitch"]
    return e2.x - reach * math.cos(pitch), e2.H - reach * math.sin(pitch)


def drivable_ahead(settings: Settings, selection: Selection) -> bool:
    """The terrain between the front wheels and rangefinder 2's hit point rises and falls nowhere
    steeper than the steepest ramp the vehicle drives (ramp_max): level ground or a ramp, not the
    wall of a step nor the edge of a drop, where the hit point stays put while its height changes
    or jumps ahead and down. A ramp's heights (formula (1), in the world's vertical) exceed the
    step and depression thresholds; it is driven in nominal mode all the same.
    The ground from the front wheels to the hit point counts too, from this period's readings
    alone (the datum drifts): an edge the front wheels have just reached leaves only the lower
    level's points in the profile (ditch_then_drop in Jacobi order: 0.35 m below the wheels, a
    level profile, driven over the edge in nominal)."""
    steepest = math.tan(settings.thresholds["ramp_max"])
    terrain = selection.terrain
    if selection.hit_from_front is not None:
        dx, dz = selection.hit_from_front
        if abs(dz) > steepest * max(dx, 0.0):
            return False
    return len(terrain) >= 2 and all(abs(z1 - z0) <= steepest * abs(x1 - x0)
                                     for (x0, z0), (x1, z1) in zip(terrain, terrain[1:]))


def select(settings: Settings, selection: Selection, mode: int, time_in_stage: float, middle_x: float,
           sensors: Sensors, estimates: tuple[Estimate, Estimate, Estimate]) -> Switch | None:
    """Step 2 of the control step: the mode to switch to, or None to stay. From any mode: pitch
    or roll close to tipping (tipping), or a stage that has not ended within stage_timeout, is
    the emergency stop.
    From nominal: the obstacle mode the estimates ask for, confirmed, unless the terrain ahead is
    drivable (drivable_ahead: a ramp); the front standing at a wall (facing_wall) for wall_time, or
    its nose at one (at_contact), is a step to climb."""
    th = settings.thresholds
    track_terrain(settings, selection, middle_x, sensors, estimates[1])
    if mode != EMERGENCY_STOP and tipping(settings, sensors):
        return EMERGENCY
    if mode == EMERGENCY_STOP:
        return None
    if mode != NOMINAL:
        return EMERGENCY if time_in_stage > settings.stage_timeout else None   # a stage that cannot finish
    e1, e2, _ = estimates
    drivable = drivable_ahead(settings, selection)
    if e2.hit and drivable:
        selection.edge_seen_x = middle_x + e2.x
    selection.at_wall = selection.at_wall + 1 if facing_wall(settings, e2) else 0
    selection.rear_low = selection.rear_low + 1 if rear_at_wall(settings, sensors) else 0
    selection.middle_low = selection.middle_low + 1 if middle_at_wall(settings, sensors) else 0
    rear_stuck = selection.rear_low * settings.period >= th["stuck_time"]
    middle_stuck = selection.middle_low * settings.period >= th["stuck_time"]
    if (selection.at_wall * settings.period >= th["wall_time"] or at_contact(settings, sensors, e2)
            or rear_stuck or middle_stuck):
        wanted = STEP_CLIMB   # nominal's push has not taken the front over the wall, or the nose is at one
    else:
        wanted = NOMINAL if drivable else classify(settings, e1, e2,
                                                   ditch_width(settings, selection.edge_seen_x, middle_x, e1))
    selection.count = selection.count + 1 if wanted == selection.candidate else 1
    selection.candidate = wanted
    if wanted != NOMINAL and selection.count >= settings.confirm_samples:
        # the wall is behind the middle wheels' contact, or ahead of it, a wheel radius the nearest to their axle
        if rear_stuck:
            return Switch(STEP_CLIMB, StepObstacle(wall_x=middle_x - settings.vehicle.wheel_radius, rear_below=True))
        if middle_stuck:
            return Switch(STEP_CLIMB, StepObstacle(wall_x=middle_x + settings.vehicle.wheel_radius))
        return Switch(wanted, obstacle_found(wanted, selection.edge_seen_x, middle_x, e1, e2,
                                             pitch=sensors["incl_rear_pitch"]))
    return None


def rear_at_wall(settings: Settings, sensors: Sensors) -> bool:
    """The middle module pitched nose up beyond the level tolerance, and beyond the front module by
    as much: the front and middle wheels are up on something the rear ones are below -- a crest,
    crossed in 3-4 s, or a wall that nominal's push does not take the rear wheels up (6da546f18c97:
    a 0.084 m step at friction 0.38, pitched 8 deg with the front level; the wheels turned for the
    last 165 s of the run). Held for stuck_time, the climb pulls the rear up (pos 5)."""
    level, pitch = settings.tolerances["level"], sensors["incl_rear_pitch"]
    return pitch > level and pitch - sensors["incl_front_pitch"] > level


def middle_at_wall(settings: Settings, sensors: Sensors) -> bool:
    """The front module pitched nose up beyond the level tolerance, and beyond the middle module by
    as much: the front wheels are up on something the middle ones are below -- a ramp's foot, or a
    wall nominal does not push the middle wheels up (db82c78a29d5, 31ace835795f: a climb that ended
    with the middle wheels at the foot of a 0.13 or 0.2 m step, the front on its top, the level
    ground beyond drivable; the wheels turned until the run's time was out). Held for stuck_time,
    the selection climbs it, the wall a wheel radius ahead of the middle axle."""
    level, pitch = settings.tolerances["level"], sensors["incl_front_pitch"]
    return pitch > level and pitch - sensors["incl_rear_pitch"] > level


def facing_wall(settings: Settings, e2: Estimate) -> bool:
    """Rangefinder 2 reads ground at the middle wheels' level (|H2| <= ground) within wall_range of
    its sensor: on ground of any slope under the front wheels it hits about r ahead, so it meets a
    wall's top edge. With the front wheels dropped into a pit too narrow to be seen (a maneuver
    that ended with the front axle past the pit's edge, the beam looking beyond it) that is the far
    wall (1ba807b181a2, 1e18c3e36e02, fcec112c6665: the front wheels against it in nominal mode,
    H2 0.001 m at 0.03 m, until the run timed out). Held for wall_time, the climb lifts the front
    and measures the step (pos 2); sooner, it took a gap the six wheels push the front over on a
    slope (ad55c276cf16: a 0.34 m wide ditch at a ramp's top, 2.2 s at its far wall). A short hit
    below that level is the front module nosing into a depression (4906d2faf238: H2 -0.16 m at
    0.098 m after a climb): classify's."""
    th = settings.thresholds
    return e2.hit and abs(e2.H) <= th["ground"] and e2.L < th["wall_range"]


def at_contact(settings: Settings, sensors: Sensors, e: Estimate) -> bool:
    """Rangefinder 2's emitter is at a wall, or in it (a reading shorter than contact_range): the
    front module's nose is at a wall whose height the beam cannot measure, its H only the
    emitter's own height. In nominal mode that is a step to climb (the climb measures it, pos 2):
    classified by that H, the wall was a step above the stop height with the front pitched up
    22 deg on the far side of a ditch (4909e482abce, f7c07f1d7fe6: emergency stops), and no
    obstacle with the front wheels in a pit at its far wall, pitched 18 deg down (e7175527f539:
    pushed at it in nominal for 125 s, until the run timed out). Not with the emitter within
    `ground` of the level the front wheels stand on (steeper than 37 deg nose down): that is the
    nose on the ground (6465535193b1: the front pitched 44 deg down over the next drop)."""
    v, th = settings.vehicle, settings.thresholds
    nose = v.wheel_radius + v.rangefinders[1].mount_x * math.sin(sensors["incl_front_pitch"])
    return e.hit and e.d < th["contact_range"] and nose > th["ground"]


def tipping(settings: Settings, sensors: Sensors) -> bool:
    """The pitch and roll guards, for the frame's measured configuration, on the middle module's
    pitch and roll (the rear inclinometer; the rear module turns with it in both). Pitch: within
    tip_guard of the tipping limit, the static tipping angle (interface.vehicle.tipping_pitch)
    less TIPPING_MARGIN, in the direction it leans. Roll: beyond interface.vehicle.roll_guard,
    where the centre of mass keeps ROLL_LEVER_RESERVE of its lever against tipping over the side
    (the static tipping angle, tipping_roll, is where it keeps none): retracted and straight
    26.4 deg (tipping at 56.3), so every cross slope the terrain has (to 20 deg) is driven; a
    raised front lifts the centre of mass (30 deg: 19.9; 90 deg and extended: 13.8).
    The static angle is taken at most tip_pitch_max (75 deg): it holds for a frame held rigid on
    its outer wheels, but a bent frame is turned by its bend drive. Raising the front over front
    wheels that stay on the ground jacks the middle over them (7a71e7ec628b: the bend 60 deg up, its
    static angle over 100 deg); hanging from its front wheels on a step's top, a pull_up_rear
    bending the front down turned the middle module to 80 deg nose up (54bba1d9abcc, 89 deg)."""
    v, th = settings.vehicle, settings.thresholds
    geometry = {"axle_spacing": v.axle_spacing, "wheel_radius": v.wheel_radius, "track": v.track}
    configuration = (sensors["bend_angle"], sensors["ext_front"], sensors["ext_rear"])
    nose_up, nose_down = tipping_pitch(geometry, *configuration)
    pitch, roll = sensors["incl_rear_pitch"], sensors["incl_rear_roll"]
    limit = min(nose_up if pitch > 0 else nose_down, th["tip_pitch_max"])
    return (abs(pitch) > limit - TIPPING_MARGIN - th["tip_guard"]
            or abs(roll) > roll_guard(geometry, *configuration))


def classify(settings: Settings, e1: Estimate, e2: Estimate, width: float) -> int:
    """Fig. 3 from nominal. The paper tells ditch from descent for depressions deeper than r;
    here any depression below -r/2 whose far wall rangefinder 1 sees within reach is a ditch:
    into a narrow one rangefinder 2 meets the far wall before the bottom (0.2 m wide, 0.34 m
    deep: H2 -0.19), and bridging is safe at any depth. Other depressions between -r and -r/2
    (the paper leaves them open) are driven as descents: a controlled descent is safe at any
    depth. The +-0.56 m limit bounds steps and descents; a ditch is bridged whatever its depth.
    A beam that returns nothing is a drop beyond the stop height only where its end, range_max
    along it, lies that deep: pitched up, it ends above the ground (the front 40 deg nose up:
    H2 +0.40 m at range_max, taken for a step to climb; 60 deg: +1.97 m, a step too high).
    `width` is the ditch's width as far as rangefinder 1 sees it (ditch_width)."""
    th = settings.thresholds
    H2 = e2.H
    if not e2.hit:   # nothing within range_max: the ground lies somewhere below the beam's end, H2 at range_max
        return EMERGENCY_STOP if -H2 > th["stop_height"] else NOMINAL
    if H2 > th["step"]:
        return EMERGENCY_STOP if H2 > th["stop_height"] else STEP_CLIMB
    if H2 < th["depression"]:
        if e1.hit and e1.H - H2 > th["wall"] and width <= widest_ditch(settings):
            return DITCH_CROSSING
        return EMERGENCY_STOP if -H2 > th["stop_height"] else STEP_DESCENT
    return NOMINAL


def widest_ditch(settings: Settings) -> float:
    """The widest gap the frame bridges: the front axle fully extended ahead of the middle one at
    the near edge, and the front wheel's rim carrying it rim_reach beyond (docs/envelope.md bridges
    0.9 m; a 0.90 m ditch measures 0.901: the near edge is where rangefinder 2 last saw level
    ground, a sample before it)."""
    v = settings.vehicle
    return v.spacing_max + settings.ditch["rim_reach"]


def ditch_width(settings: Settings, edge_seen_x: float | None, middle_x: float, e1: Estimate) -> float:
    """The far wall's distance (rangefinder 1) from the near edge (where rangefinder 2 last saw
    level ground): the paper's L1 test, taken from the edge rather than the sensor."""
    if edge_seen_x is None:   # no level ground seen yet: the width is unknown
        return math.inf
    return middle_x + e1.x - edge_seen_x


def classify_here(c: Context, e1: Estimate, e2: Estimate) -> int:
    """classify() from inside a stage, with the edge the selection saw."""
    return classify(c.settings, e1, e2, ditch_width(c.settings, c.edge_seen_x, c.middle_x, e1))


def obstacle_found(mode: int, edge_seen_x: float | None, middle_x: float, e1: Estimate, e2: Estimate,
                   pitch: float | None = None):
    """What the estimates found of the obstacle the mode is for; `pitch`, the middle module's pitch
    now, is kept with a step (the slope the climb starts on)."""
    edge = edge_seen_x if edge_seen_x is not None else middle_x + e2.x
    if mode == STEP_DESCENT:
        return DropObstacle(edge_x=edge, depth=-e2.H)
    if mode == DITCH_CROSSING:
        return DitchObstacle(edge_x=edge, far_x=middle_x + e1.x)
    if mode == STEP_CLIMB:      # rangefinder 2 is on the wall
        return StepObstacle(wall_x=middle_x + e2.x, start_pitch=pitch)
    return None


def nominal(c: Context, sensors: Sensors):
    """Modules retracted, bend joint, front and middle wheels passive; the rear wheels drive. On a
    slope (either module pitched beyond the level tolerance) all six drive: on a 15 deg ramp at
    friction 0.3 the rear pair alone has a third of the traction it needs (docs/envelope.md). On a
    side slope (rolled beyond it) too: the heading hold steers by all six (controller/heading.py)."""
    speed, level = c.settings.cruise_speed, c.settings.tolerances["level"]
    if max(abs(sensors["incl_rear_pitch"]), abs(sensors["incl_front_pitch"]), abs(sensors["incl_rear_roll"])) > level:
        return Task(wheels={"front": speed, "middle": speed, "rear": speed}), STAY
    return Task(wheels={"rear": speed}), STAY


STAGES = (Stage(nominal),)
