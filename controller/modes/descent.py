"""Step descent (paper, Fig. 5 pos 6-8). Stages:
  0 counterweight, 1 to the edge (pos 6), 2 front lowered, 3 over the edge (pos 7),
  4 middle lowered on the soft bend (pos 8), 5 rear down.

The paper's literal sequence (both modules extended, bend passive) jams the front frame on the
step corner (feasibility study); this is the variant that works: rear extended, front rigid and
level to the edge, front lowered, over the edge, middle lowered on a soft bend."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..drives import Task
from ..settings import Settings
from ..stage import (BRAKED, DITCH_CROSSING, STEP_CLIMB, Context, DitchObstacle, DropObstacle, Sensors, Stage,
                     StepObstacle, Switch, counterweight, ended)
from .selection import classify_here


@dataclass
class Watch:
    """Periods in a row a stage has seen what would make it hand over to another mode."""
    count: int = 0


def watched(seen: bool, watch: Watch, settings: Settings) -> bool:
    watch.count = watch.count + 1 if seen else 0
    return watch.count >= settings.confirm_samples


def far_wall_seen(c: Context, sensors: Sensors) -> Switch | None:
    """Fig. 3's far-wall test, kept running while the descent closes on the edge: rangefinder 1
    first meets the far wall of a wide or deep ditch near its bottom, too low to tell from the
    bottom; closer, its hit point climbs the wall. Once the test finds a ditch for
    confirm_samples samples (rangefinder 1 above rangefinder 2's bottom by the wall threshold,
    within the extended wheel spacing of the near edge), the ditch crossing takes over.
    The paper decides once; it is silent on this case."""
    e1, e2 = c.world_estimate(sensors, 1), c.world_estimate(sensors, 2)
    if not watched(classify_here(c, e1, e2) == DITCH_CROSSING, c.memory, c.settings):
        return None
    return Switch(DITCH_CROSSING, DitchObstacle(edge_x=c.obstacle.edge_x, far_x=c.middle_x + e1.x))


def descent_counterweight(c: Context, sensors: Sensors):
    switch = far_wall_seen(c, sensors)
    if switch is not None:
        return None, switch
    return counterweight(c, sensors)


def to_edge(c: Context, sensors: Sensors):
    """Pos 6: to the edge with the front module held rigid and level; the middle wheels
    (passive) measure the travel."""
    switch = far_wall_seen(c, sensors)
    if switch is not None:
        return None, switch
    s = c.settings
    task = Task(wheels={"rear": s.speeds["creep"]}, bend=0.0, bend_rate=s.speeds["lower_rate"],
                ext_rear=c.v.extension_max)
    return task, ended(c.middle_x >= c.obstacle.edge_x - s.descent["edge_gap"])


def front_extension(settings: Settings, drop: DropObstacle) -> float:
    """Lowered steeply, the front module's nose (its body reaches half its length ahead of the
    axle) comes below its wheels and drags on the lower surface. The front extends (paper,
    pos 6) just enough to keep the lowering angle within that limit."""
    v, d = settings.vehicle, settings.descent
    half_length, half_height = v.module_length / 2, v.module_height / 2
    steepest = (math.asin(min(1.0, v.wheel_radius / math.hypot(half_length, half_height)))
                - math.atan2(half_height, half_length))
    reach = (drop.depth - d["front_clearance"]) / math.sin(steepest)
    return min(max(reach - v.axle_spacing, 0.0), v.extension_max)


def front_goal(settings: Settings, drop: DropObstacle) -> float:
    """The bend that puts the front wheels just above the lower surface."""
    d = settings.descent
    drop_ratio = (drop.depth - d["front_clearance"]) / (settings.vehicle.axle_spacing
                                                          + front_extension(settings, drop))
    return -math.asin(min(1.0, max(0.0, drop_ratio)))


def lower_front(c: Context, sensors: Sensors):
    """Pos 6-7: the front module extends and is lowered until its wheels are just above the
    lower surface."""
    goal, extension = front_goal(c.settings, c.obstacle), front_extension(c.settings, c.obstacle)
    task = Task(wheels={"middle": BRAKED, "rear": BRAKED}, bend=goal, bend_rate=c.settings.speeds["lower_rate"],
                ext_front=extension, ext_rear=c.v.extension_max, front_anchor=False)
    extended = c.extension_settled("front", extension, sensors)
    return task, ended(extended and c.bend_settled(goal, sensors))


def over_edge(c: Context, sensors: Sensors):
    """Pos 7: front and middle wheel drives switch on too; over the edge until the middle axle
    will land clear of the wall (beyond it by its wheel radius, the margin, and the rearward
    shift that lowering it brings)."""
    s, o = c.settings, c.obstacle
    creep = s.speeds["creep"]
    rear = c.rear_length(sensors)
    shift = rear * (1.0 - math.cos(math.asin(min(1.0, o.depth / rear))))
    task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=front_goal(s, o),
                bend_rate=s.speeds["lower_rate"], ext_front=front_extension(s, o), ext_rear=c.v.extension_max)
    past = o.edge_x + c.v.wheel_radius + s.descent["middle_past_edge"] + shift
    return task, ended(c.middle_x >= past)


def lower_middle(c: Context, sensors: Sensors):
    """Pos 8: the bend regulator's gain drops tenfold and the bend opens, so the middle axle
    sinks smoothly onto the lower surface; the rear wheels hold, front and middle roll."""
    s, o, tol = c.settings, c.obstacle, c.settings.tolerances
    pitch = math.asin(min(1.0, o.depth / c.rear_length(sensors)))
    task = Task(wheels={"rear": BRAKED}, bend=pitch + tol["level"], bend_rate=s.speeds["lower_rate"],
                bend_gain=s.descent["bend_gain_drop"], ext_front=front_extension(s, o), ext_rear=c.v.extension_max)
    return task, ended(sensors["incl_rear_pitch"] <= -pitch + tol["level"])


def rear_down(c: Context, sensors: Sensors):
    """Pos 8 to 1: the rear module retracts and the wheels drive on, the soft bend keeping the
    front level, until rangefinder 3 sees ground under the rear wheels, level and retracted."""
    s, tol, th = c.settings, c.settings.tolerances, c.settings.thresholds
    creep = s.speeds["creep"]
    task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=-sensors["incl_rear_pitch"],
                bend_rate=s.speeds["lower_rate"], bend_gain=s.descent["bend_gain_drop"],
                ext_front=front_extension(s, c.obstacle), ext_rear=0.0, front_anchor=False)
    ground = abs(c.rear_estimate(sensors).H) <= th["ground"]
    level = abs(sensors["incl_rear_pitch"]) <= tol["level"]
    e2 = c.world_estimate(sensors, 2)
    if watched(e2.hit and e2.H > th["step"], c.memory, s):
        # A rise ahead of the front wheels (rangefinder 2, in the world's vertical): a trench
        # shorter than the vehicle, the front meets the far wall before the rear is down. The
        # paper's Fig. 3 would pass through nominal, but nominal retracts the modules and drives
        # the rear wheels alone: the climb takes over here, the rear still up on the near side.
        return None, Switch(STEP_CLIMB, StepObstacle(wall_x=c.middle_x + e2.x))
    return task, ended(ground and level and sensors["ext_rear"] <= tol["extension"])


STAGES = (
    Stage(descent_counterweight, memory=lambda c, s: Watch()),
    Stage(to_edge, memory=lambda c, s: Watch()),
    Stage(lower_front),
    Stage(over_edge, odometry="rear"),
    Stage(lower_middle, odometry="rear"),
    Stage(rear_down, memory=lambda c, s: Watch()),
)
