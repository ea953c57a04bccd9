"""Step descent (paper, Fig. 5 pos 6-8). Stages:
  0 counterweight, 1 to the edge (pos 6), 2 front lowered, 3 over the edge (pos 7),
  4 middle lowered on the soft bend (pos 8), 5 rear down.

The paper's literal sequence (both modules extended, bend passive) jams the front frame on the
step corner (feasibility study); this is the variant that works: rear extended, front rigid and
level to the edge, front lowered, over the edge, middle lowered on a soft bend."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..drives import Task, wheel_group_speed
from ..settings import Settings
from ..stage import (BRAKED, DITCH_CROSSING, EMERGENCY, STEP_CLIMB, Context, DitchObstacle, DropObstacle, Sensors, Stage,
                     StepObstacle, Switch, Watch, counterweight_rolling_forward, ended, watched)
from .selection import at_contact, classify_here, widest_ditch


@dataclass
class Approach:
    """What the stages before the edge watch for: a ditch, and a far wall rising from the lower level
    (floor: the lowest height rangefinder 1 has seen beyond the edge; foot: its last hit point
    (x, height) on the lower level, where a wall would rise from)."""
    ditch: Watch = field(default_factory=Watch)
    wall: Watch = field(default_factory=Watch)
    floor: float = math.inf
    foot: tuple[float, float] | None = None
    still_since: float | None = None  # to_edge: since when the middle wheels have stood still
    pushed: bool = False              # to_edge: the rear pair alone stalled, every wheel drives from then on


def narrowest_trench(settings: Settings, drop: DropObstacle) -> float:
    """The narrowest gap of this depth the descent can go down into and climb out of: at the end
    of the descent the front module lies level on the floor with its wheels short of the far
    wall, and the middle axle must be clear of the near wall by its wheel and the margin."""
    v, d = settings.vehicle, settings.descent
    return 2 * v.wheel_radius + v.axle_spacing + front_extension(settings, drop) + d["middle_past_edge"]


def approach_watch(c: Context, sensors: Sensors) -> Switch | None:
    """Before the edge. Fig. 3's far-wall test, kept running while the descent closes on the edge:
    rangefinder 1 first meets the far wall of a wide or deep ditch near its bottom, too low to
    tell from the bottom; closer, its hit point climbs the wall. Once the test finds a ditch for
    confirm_samples samples (rangefinder 1 above rangefinder 2's bottom by the wall threshold,
    within the extended wheel spacing of the near edge), the ditch crossing takes over. The
    paper decides once; it is silent on this case. A wall too far to bridge: trench_watch."""
    o, m = c.obstacle, c.memory
    e1, e2 = c.world_estimate(sensors, 1), c.world_estimate(sensors, 2)
    if watched(classify_here(c, e1, e2) == DITCH_CROSSING, m.ditch, c.settings):
        return Switch(DITCH_CROSSING, DitchObstacle(edge_x=o.edge_x, far_x=c.middle_x + e1.x))
    return trench_watch(c, sensors)


def trench_watch(c: Context, sensors: Sensors) -> Switch | None:
    """While the middle wheels are on the upper level (the reference of the estimates: over the
    edge, they leave it): a far wall rising from the lower level beyond the edge (rangefinder 1
    above it by the trench_wall threshold) is kept, the climb out of the trench starts there
    (rear_down). A trench too wide to bridge and narrower than the descent and the climb need
    (narrowest_trench) is the emergency stop, before the middle axle goes over the edge.
    The lower level is the drop's depth, or the floor rangefinder 1 has seen if that is higher:
    the depth comes from one sample of rangefinder 2 as the descent began, and a trench's floor
    read 2 cm above it once (dense course 352808bfce6a: 0.20 m measured, 0.18 m seen beyond the
    edge, taken for a wall 0.2 m past the edge: an emergency stop before a 1.47 m trench).
    A wall rises from the lower level more steeply than a ramp the vehicle drives (ramp_max) from
    the last hit point on that level: its hit points climb it where they stand. A ramp up beyond
    the drop rose 2 cm in 0.3 m and was taken for a wall 0.9 m past the edge (6870804b73a0)."""
    o, th, m = c.obstacle, c.settings.thresholds, c.memory
    e1 = c.world_estimate(sensors, 1)
    hit_x = c.middle_x + e1.x
    beyond = e1.hit and hit_x > o.edge_x + c.v.wheel_radius
    if beyond:
        m.floor = min(m.floor, e1.H)
    lower = max(-o.depth, m.floor)
    risen = beyond and e1.H > lower + th["trench_wall"]
    if beyond and not risen:
        m.foot = (hit_x, e1.H)
    steep = m.foot is not None and e1.H - m.foot[1] > math.tan(th["ramp_max"]) * (hit_x - m.foot[0])
    if o.far_x is None and watched(risen and steep, m.wall, c.settings):
        o.far_x = c.middle_x + e1.x
    if o.far_x is not None and widest_ditch(c.settings) < o.far_x - o.edge_x < narrowest_trench(c.settings, o):
        return EMERGENCY   # (a narrower one is a ditch: approach_watch's test takes it as its beam climbs the wall)
    return None


def descent_counterweight(c: Context, sensors: Sensors):
    """The rear module extends fully (the counterweight), its wheels held where they stand while
    the front and middle wheels roll forward by the extension's rate: the rear wheels may stand
    just past a gap the vehicle has crossed (a ditch 1.2 m before the drop: pushed back, they
    fell into it and the vehicle tipped over backwards)."""
    switch = approach_watch(c, sensors)
    if switch is not None:
        return None, switch
    return counterweight_rolling_forward(c, sensors, c.settings.speeds["creep"])


def to_edge(c: Context, sensors: Sensors):
    """Pos 6: to the edge with the front module held rigid and level; the middle wheels
    (passive) measure the travel. On a slope (the middle module pitched beyond the level
    tolerance) the middle wheels drive too, as in nominal: the rear pair alone, carrying little
    under the counterweight, let the vehicle roll 1.1 m back down a 5 deg ramp into the stage
    timeout (09b84e1b054a). Driven, they still measure the travel. Every wheel drives where the
    rear pair alone cannot move the vehicle: over a gap (rangefinder 3 sees none of the ground at
    the rear wheels' level: a69cbd089b19, the extended rear wheels in a 0.3 m pit just crossed), or
    once the middle wheels have stood still for push_time (2ca57dcca9b2, the front wheels on the
    far rim of a ditch just crossed): the rear pair spun there until the stage timed out."""
    switch = approach_watch(c, sensors)
    if switch is not None:
        return None, switch
    s, creep, m = c.settings, c.settings.speeds["creep"], c.memory
    sloped = abs(sensors["incl_rear_pitch"]) > s.tolerances["level"]
    middle_speed = wheel_group_speed(sensors, "middle") * c.v.wheel_radius
    if abs(middle_speed) > s.tolerances["still_speed"]:
        m.still_since = None
    elif m.still_since is None:
        m.still_since = c.t
    m.pushed = m.pushed or (m.still_since is not None and c.t - m.still_since >= s.descent["push_time"])
    wheels = {"middle": creep, "rear": creep} if sloped else {"rear": creep}
    if c.rear_over_gap(sensors) or m.pushed:
        wheels = {"front": creep, "middle": creep, "rear": creep}
    task = Task(wheels=wheels, bend=0.0, bend_rate=s.speeds["lower_rate"], ext_rear=c.v.extension_max)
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
    """Pos 6-7: the front module is lowered and extends until its wheels are just above the lower
    surface. The front reaches out over the edge only as far as the retracted front does level:
    extended while still nearly level, it would put the centre of mass over the middle wheels at
    the edge and tip the vehicle forward onto its nose (the rear counterweight alone holds it).
    The middle and rear wheels hold the middle axle where to_edge stopped it: braked, they crept
    on (the wheel regulator is a soft speed loop: about 1 N m against 0.25 rad/s), 0.1-0.2 m in
    the dense courses, and the middle wheels went over the edge with the front still up
    (ad28b1d1e3a5); past the stop by hold_slack, short of the edge, they drive back at the creep
    speed (past the edge, driving back pulled the fallen middle up again: b3efe1685c5f)."""
    switch = trench_watch(c, sensors)
    if switch is not None:
        return None, switch
    s, o = c.settings, c.obstacle
    goal, extension = front_goal(s, o), front_extension(s, o)
    spacing = c.v.axle_spacing
    reach_level = spacing / max(math.cos(sensors["bend_angle"]), spacing / c.v.spacing_max) - spacing
    crept = o.edge_x - s.descent["edge_gap"] + s.descent["hold_slack"] < c.middle_x < o.edge_x
    hold = -s.speeds["creep"] if crept else BRAKED
    task = Task(wheels={"middle": hold, "rear": hold}, bend=goal, bend_rate=s.speeds["lower_rate"],
                ext_front=min(extension, reach_level), ext_rear=c.v.extension_max, front_anchor=False)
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


def hanging_middle_load(c: Context, sensors: Sensors) -> float:
    """The bend torque that carries the middle module while it hangs between the rear wheels (on
    the upper level) and the front wheels (on the lower one), rolling free: a third of the
    vehicle's weight at the middle axle, the front module a lever to the front wheels' contact.
    With a and b the horizontal reaches from the middle axle to the front axle and from the rear
    axle to the middle one, the torque is -m g a b / (a + b) (< 0: it holds the middle up)."""
    v = c.v
    a = c.front_length(sensors) * math.cos(sensors["incl_front_pitch"])
    b = c.rear_length(sensors) * math.cos(sensors["incl_rear_pitch"])
    return -v.mass / 3.0 * v.gravity * a * b / (a + b)


def lower_middle(c: Context, sensors: Sensors):
    """Pos 8: the bend regulator's gain drops tenfold and the bend opens, so the middle axle
    sinks smoothly onto the lower surface; the rear wheels hold, front and middle roll. The
    middle's weight is fed forward on the bend (hanging_middle_load): the soft regulator then
    only has the motion to make, and the middle sinks at the bend's rate instead of falling.
    The stage ends when the middle wheels are down: the middle module pitched as the drop makes
    it, or the bend stopped short of that (the stall: the middle rests on ground higher than the
    drop's foot, a ramp down beyond it, or the whole vehicle already past the edge). Waiting on
    the pitch alone, a ramp down after the drop left the stage to its timeout."""
    s, o, tol = c.settings, c.obstacle, c.settings.tolerances
    pitch = math.asin(min(1.0, o.depth / c.rear_length(sensors)))
    task = Task(wheels={"rear": BRAKED}, bend=pitch + tol["level"], bend_rate=s.speeds["lower_rate"],
                bend_gain=s.descent["bend_gain_drop"], bend_torque=hanging_middle_load(c, sensors),
                ext_front=front_extension(s, o), ext_rear=c.v.extension_max)
    down = sensors["incl_rear_pitch"] <= -pitch + tol["level"]
    return task, ended(down or c.bend_settled(task.bend, sensors))


def rear_down(c: Context, sensors: Sensors):
    """Pos 8 to 1: the wheels drive on, the soft bend keeping the front level, until rangefinder 3
    sees ground under the rear wheels, level and retracted. The rear module stays extended until
    its wheels are down and the middle module level: retracted while its wheels are still up,
    it would pitch the vehicle nose down towards asin(depth / retracted spacing), 69 deg at
    0.56 m, instead of the extended frame's 44. Down means the middle module pitched as the front
    one (the bend straight within the level tolerance): on level ground that is the middle level,
    on a ramp beyond the drop the slope's pitch (waiting for a level middle there, the stage ran
    into its timeout)."""
    s, tol, th = c.settings, c.settings.tolerances, c.settings.thresholds
    creep = s.speeds["creep"]
    ground = abs(c.rear_estimate(sensors).H) <= th["ground"]
    level = abs(sensors["incl_rear_pitch"] - sensors["incl_front_pitch"]) <= tol["level"]
    task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=-sensors["incl_rear_pitch"],
                bend_rate=s.speeds["lower_rate"], bend_gain=s.descent["bend_gain_drop"],
                ext_front=front_extension(s, c.obstacle), ext_rear=0.0 if level else c.v.extension_max,
                front_anchor=False)
    o, e2 = c.obstacle, c.world_estimate(sensors, 2)
    # A trench shorter than the vehicle: the front meets the far wall before the rear is down.
    # The paper's Fig. 3 would pass through nominal, but nominal retracts the modules and drives
    # the rear wheels alone: the climb takes over here, the rear still up on the near side. The
    # wall is the one rangefinder 1 saw before the edge, once the front wheels reach it (close
    # to it, rangefinder 2's emitter can end inside the wall and see nothing), or a rise that
    # rangefinder 2 sees ahead of the front wheels (in the world's vertical), or its emitter at a wall
    # (at_contact: the front wheels in a pit beyond the drop, at its far wall, e7175527f539).
    if o.far_x is not None and c.front_axle_x(sensors) >= o.far_x - c.v.wheel_radius - th["ground"]:
        return None, Switch(STEP_CLIMB, StepObstacle(wall_x=o.far_x))
    if watched((e2.hit and e2.H > th["step"]) or at_contact(s, sensors, e2), c.memory, s):   # a rise, or the nose at a wall
        return None, Switch(STEP_CLIMB, StepObstacle(wall_x=c.middle_x + e2.x))
    return task, ended(ground and level and sensors["ext_rear"] <= tol["extension"])


STAGES = (
    Stage(descent_counterweight, memory=lambda c, s: Approach()),
    Stage(to_edge, memory=lambda c, s: Approach()),
    Stage(lower_front, memory=lambda c, s: Approach()),
    Stage(over_edge, odometry="rear"),
    Stage(lower_middle, odometry="rear"),
    Stage(rear_down, memory=lambda c, s: Watch()),
)
