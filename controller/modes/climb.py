"""Step climb (paper, Fig. 5 pos 1-5). Stages:
  0 rear extended (counterweight), 1 front raised until the top is seen (pos 2), 2 approach with
  the front extending, 3 front set down, middle lifted (pos 3), 4 middle over the edge (pos 4),
  5 rear pulled up (pos 5).

The climb's speeds are its own ([climb] in the settings): faster than the other modes' (the
drives have the torque and force for it, and the loops, designed for 30 ms of delay, follow).
The counterweight, shared with the descent, keeps the common extension rate: extended faster,
the rear wheels rolling back with it left the vehicle rocking on its soft wheel loops."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..drives import Task
from ..stage import (BRAKED, DITCH_CROSSING, EMERGENCY, NEXT_STAGE, NOMINAL, STAY, Context, Sensors, Stage,
                     StepObstacle, Switch, counterweight, ended)
from .selection import classify, hit_from_front_wheels


@dataclass
class Lift:
    rear_first: StepObstacle | None = None   # the wall the rear wheels are still below, to pull them up first
    slope: float = 0.0               # the pitch the tipping-back check counts from (the slope stood on)
    height: float = 0.0              # the highest wall point the beams have met [m]
    goal: float | None = None        # the front module's pitch that clears it, once the top is seen
    bend: float | None = None        # that pitch as a bend angle, frozen when first known
    start_bend: float = 0.0          # the bend and the front module's pitch when the lift began
    start_front_pitch: float = 0.0


def lift_memory(c: Context, sensors: Sensors) -> Lift:
    """Pitched up beyond the steepest ramp the vehicle drives (ramp_max), the middle module is not on
    a slope: its wheels are up on a wall its rear ones are still below, the last obstacle's (a pit
    or a ditch just crossed, 0f49a6f0df41, fca246c79605, 80556cfa2318: 25-31 deg, the rear wheels
    in the pit, once balanced on the middle wheels). Lifting the front there tips the vehicle back
    (the lift's tipping check stopped it at once); the rear is pulled up first (pos 5), as where the
    selection found the rear wheels below a wall (selection.rear_at_wall). The wall lies behind the
    middle wheels' contact, and a wheel radius is the nearest it can be to their axle."""
    pitch, th, o = sensors["incl_rear_pitch"], c.settings.thresholds, c.obstacle
    if pitch <= th["ramp_max"] and not o.rear_below:
        # On a slope with all six wheels on it (the counterweight has not pitched the middle module
        # further up: that is the front pressed down, the middle wheels lifted and the rear ones alone
        # on the slope, and a stop as from level ground is kept: 10 deg ramp, 10 -> 16 deg) the
        # tipping-back check counts from that slope (db82c78a29d5, 31ace835795f: a step 0.2-0.3 m
        # past a 13-14 deg ramp's top, the lift began at 10.5 deg and stopped at once).
        on_slope = o.start_pitch is not None and 0.0 < pitch <= o.start_pitch + c.settings.climb["slope_rise"]
        return Lift(slope=pitch if on_slope else 0.0, start_bend=sensors["bend_angle"],
                    start_front_pitch=sensors["incl_front_pitch"])
    return Lift(rear_first=StepObstacle(wall_x=c.middle_x - c.v.wheel_radius,
                                        height=c.rear_length(sensors) * math.sin(pitch)))


def lift_front(c: Context, sensors: Sensors):
    """Pos 2: the front module rises until a beam passes the wall's top edge -- the sharp
    change of rangefinder readings: its hit point jumps from the wall to the top. That top
    gives the step height, and the bend angle that lifts the front wheels clear of it."""
    cl, th, m = c.settings.climb, c.settings.thresholds, c.memory
    if m.rear_first is not None:
        task, next_ = pull_up_rear(replace(c, obstacle=m.rear_first), sensors)
        # the rear up, the selection decides again what is ahead (Fig. 3)
        return task, Switch(NOMINAL) if next_ == NEXT_STAGE else next_
    wall = c.obstacle.wall_x - c.middle_x
    for i in (1, 2):
        e = c.world_estimate(sensors, i)
        if not e.hit:
            continue
        if e.x <= wall + cl["wall_tolerance"]:
            m.height = max(m.height, e.H)
        elif e.x >= wall + cl["top_margin"] and m.goal is None:
            m.height = max(m.height, e.H)
            if m.height < cl["no_step_height"]:
                # No wall rose there: the step was a false one (a descent's far-wall watch once took
                # the next drop's lower level for it; climbed, the vehicle went over that drop's edge
                # balanced on its middle wheels and tipped over). Fig. 3 decides again from nominal,
                # unless the middle module's pitch puts the rear wheels below the middle ones by more
                # than nominal drives up: the front wheels are up on a wall the rear ones are still
                # below (it stood there until the run's time was out). Less is a small step the front
                # wheels have rolled up in nominal, or the wheels sagging into a narrow gap (dense
                # courses: 0.06-0.08 m steps under the front wheels pitched the middle 4-5.5 deg,
                # beyond the level tolerance, and stopped the climb: 3d2f29ae16e0, c53a0205c682).
                below = c.rear_length(sensors) * math.sin(sensors["incl_rear_pitch"])
                return None, Switch(NOMINAL) if below <= cl["nominal_step"] else EMERGENCY
            lift = min(1.0, (m.height + cl["lift_clearance"]) / c.front_length(sensors))
            m.goal = math.asin(lift)   # the front module's pitch, in the world's vertical
    if m.height > th["stop_height"] or sensors["incl_rear_pitch"] - m.slope > cl["tip_pitch"]:
        return None, EMERGENCY          # too high to climb, or the vehicle starts tipping back
    raised = sensors["bend_angle"] - m.start_bend
    followed = sensors["incl_front_pitch"] - m.start_front_pitch
    if raised > cl["lift_stall"] and followed < cl["lift_stall_follow"] * raised:
        # the front wheels stay down and the bend turns the middle module over them: begun 14 deg
        # nose down with the front wheels in a pit, the middle pitched on to 78 deg (1094296642)
        return None, EMERGENCY
    if m.goal is not None and m.bend is None:
        # Frozen once: a goal that kept following the middle module's pitch would, through the
        # bend's reaction, tilt the middle further (a runaway when the rear loses its support).
        # The middle module need not be level: a climb can start at the bottom of a descent.
        m.bend = min(m.goal - sensors["incl_rear_pitch"], cl["lift_max"])
    bend = m.bend if m.bend is not None else cl["lift_max"]
    task = Task(wheels={"middle": BRAKED, "rear": BRAKED}, bend=bend, bend_rate=cl["lift_rate"],
                ext_rear=c.v.extension_max, extension_rate=cl["extension_rate"])
    if sensors["bend_angle"] >= cl["lift_max"] - c.settings.tolerances["angle"] and m.goal is None:
        return None, EMERGENCY          # raised as far as allowed and the top is still not seen
    if m.goal is not None and sensors["bend_angle"] >= bend - c.settings.tolerances["angle"]:
        c.obstacle.height, c.obstacle.lift = m.height, m.bend
        return task, NEXT_STAGE
    return task, STAY


def approach(c: Context, sensors: Sensors):
    """Pos 2, continued: drive on with the front raised while it extends (its wheels, clear of the
    top, reach further over it), until the front wheels, set down, would land the landing margin
    beyond the edge, with the front fully extended. The middle wheels carry most of the weight
    now: they drive too; the front wheels roll out with their module (formula (3))."""
    o, cl, emax = c.obstacle, c.settings.climb, c.v.extension_max
    reach = c.front_length(sensors)
    landing = reach * math.cos(math.asin(min(1.0, o.height / reach)))
    task = Task(wheels={"middle": cl["creep"], "rear": cl["creep"]}, bend=o.lift, bend_rate=cl["lift_rate"],
                ext_front=emax, ext_rear=emax, front_anchor=False, extension_rate=cl["extension_rate"],
                front_carried=True)
    far_enough = c.middle_x + landing - o.wall_x >= cl["landing_margin"]
    return task, ended(far_enough and c.extension_settled("front", emax, sensors))


@dataclass
class Landing:
    start_pitch: float               # the middle module's pitch when the stage began


def land_front(c: Context, sensors: Sensors):
    """Pos 3: the frame straightens; the front wheels land on the top and the bend, pressing
    them down, lifts the middle axle. The rear wheel task is raised by the bend's angular
    speed (paper). Ends when the front module lies level; if the middle module has not risen
    then, the front wheels missed the top: emergency stop. The rise counts from the middle
    module's pitch when the stage began: a climb out of a trench starts pitched down, its rear
    wheels still up on the near side."""
    o, cl, tol, emax = c.obstacle, c.settings.climb, c.settings.tolerances, c.v.extension_max
    task = Task(wheels={"rear": BRAKED}, bend=c.v.bend_min, bend_rate=cl["land_rate"],
                ext_front=emax, ext_rear=emax, rear_speedup=cl["straighten_speedup"], front_carried=True)
    if sensors["incl_front_pitch"] > cl["front_level"]:
        return task, STAY
    risen = math.asin(min(1.0, o.height / c.rear_length(sensors)))
    if sensors["incl_rear_pitch"] - c.memory.start_pitch < 0.5 * risen - tol["level"]:
        return None, EMERGENCY
    return task, NEXT_STAGE


@dataclass
class FrontHold:
    """The front wheels kept from rolling over the near edge of a ditch beyond the step, from
    the middle wheels' crossing of the edge (pos 4) to the end of the climb (pos 5)."""
    edge_x: float | None = None      # where rangefinder 2 last saw level ground before the ditch
    below_x: float | None = None     # without that: the front axle's x when it first saw below its wheels
    deep: bool = False               # it has seen the ditch
    at_edge: bool = False            # the front rims have reached the edge: held from then on
    at_wall: bool = False            # the front rims have met the wall of the next step: held from then on


@dataclass
class OverEdge:
    start_pitch: float               # the middle module's pitch when the stage began, if nose down


def front_at_edge(c: Context, sensors: Sensors) -> bool:
    """The front rims have reached the near edge of a ditch deeper than a wheel radius ahead:
    the front extended reaches 0.8 m ahead of the middle axle, and on the dense courses the next
    obstacle lies 0.3 to 1.6 m past the step; rolled over its edge while the middle or rear was
    still coming up, the front wheels fell in and the middle module went nose down on its middle
    wheels (dfb43108f078, 0c31654dc34a, 1dcc65f67be2: 36 to 60 deg, the last one tipped over).
    The edge is where rangefinder 2 last saw level ground (from the front wheels) before it saw
    the ditch, in these two stages: the selection's dates from the front raised over the
    step (0c31654dc34a: 0.5 m beyond the true edge), and over a pit narrower than the beam's reach
    the beam soon sees level ground again on the far side (8cc6d4601cf8: 0.43 m wide, the front
    wheels fell in)."""
    o, th = c.obstacle, c.settings.thresholds
    e1, e2 = c.world_estimate(sensors, 1), c.world_estimate(sensors, 2)
    if o.front_hold is None:
        o.front_hold = FrontHold()
    hold = o.front_hold
    if hold.at_edge or not e2.hit:
        return hold.at_edge
    # the hit from the front wheels' contact: level, or deeper than a
    # wheel radius below them and steeper than a ramp the vehicle drives down (drivable_ahead's
    # test), a ditch by Fig. 3's test (its far wall in rangefinder 1's view, the width from this
    # edge or the rims). Onto a drop or a wide trench's floor the front rolls on: held there, the
    # stage never ended (b0258bad87f0: a 0.25 m deep, 1.46 m wide trench 1 m past the step).
    dx, dz = hit_from_front_wheels(c.settings, sensors, e2)
    front_axle = c.front_axle_x(sensors)
    if not hold.deep and abs(dz) <= th["ground"]:
        hold.edge_x = c.middle_x + e2.x
    if hold.edge_x is None and hold.below_x is None and dz < -th["ground"]:
        hold.below_x = front_axle
    front_rim = front_axle + c.v.wheel_radius
    width = c.middle_x + e1.x - (front_rim if hold.edge_x is None else hold.edge_x)
    hold.deep = hold.deep or (dz < -c.v.wheel_radius and -dz > math.tan(th["ramp_max"]) * max(dx, 0.0)
                              and classify(c.settings, e1, e2, width) == DITCH_CROSSING)
    # Seen only with the front axle past the edge, the front wheels are down it already: held there,
    # the vehicle stood on its middle wheels nose down (8e82d93761a3: a 0.29 m drop, a ditch to
    # Fig. 3's test once rangefinder 1 saw the far wall of the ditch beyond it, the front 0.36 m
    # on). In view from the start, the edge lies from the front wheels to the beam's reach: they
    # hold unless they have gone a wheel radius on since.
    if hold.edge_x is not None:
        near = front_rim >= hold.edge_x > front_axle
    else:
        near = hold.below_x is not None and front_axle < hold.below_x + c.v.wheel_radius
    hold.at_edge = hold.deep and near
    return hold.at_edge


def front_at_wall(c: Context, sensors: Sensors) -> bool:
    """The front rims have met a wall beyond the step (the next step, 0.3 to 1.5 m on): rangefinder
    2's hit, from the front wheels, within front_at_wall of their rims, higher than the ground
    tolerance and steeper than a ramp. Driven on against it the front wheels spun there while the
    rear, the vehicle too long for the top between the walls with the front extended, stayed short
    of the step (a3aeb3e3f844: 1.53 m between them, the rear axle 0.11 m short; df80ed2b4527:
    1.46 m, 0.17 m short): held, the middle and rear inch on by the front's stroke (inchworm).
    Latched: the beam, mounted 1.25 r ahead of the front axle, no longer meets a wall nearer. Not
    with the front wheels down in something beyond the top (the front axle below the middle one
    by more than the ground tolerance): the wall is that pit's far side, which they climb (held
    there, 4ff18263fdac stood until the stage timeout in a 0.41 m wide trench 0.6 m past the step)."""
    if c.obstacle.front_hold is None:
        c.obstacle.front_hold = FrontHold()
    hold, th = c.obstacle.front_hold, c.settings.thresholds
    e2 = c.world_estimate(sensors, 2)
    down = c.front_length(sensors) * math.sin(sensors["incl_front_pitch"]) < -th["ground"]
    if not hold.at_wall and e2.hit and not down:
        dx, dz = hit_from_front_wheels(c.settings, sensors, e2)
        hold.at_wall = (dx <= c.v.wheel_radius + c.settings.climb["front_at_wall"] and dz > th["ground"]
                        and dz > math.tan(th["ramp_max"]) * max(dx - c.v.wheel_radius, 0.0))
    return hold.at_wall


def inchworm(c: Context, task: Task) -> Task:
    """The front wheels held at the edge: the front module retracts while the middle and rear wheels
    hold their speed task of zero, so by formula (3) (the front wheels anchored) they roll forward
    at its rate: the middle and rear axles advance up to the stroke while the front wheels stay."""
    task.wheels = {"front": BRAKED, "middle": BRAKED, "rear": BRAKED}
    task.ext_front, task.front_anchor, task.extension_rate = 0.0, True, c.settings.climb["inchworm_rate"]
    return task


def middle_over_edge(c: Context, sensors: Sensors):
    """Pos 4: rear and front wheels drive, the bend keeps the front module level (so the middle
    wheels ride just above the top), until the middle axle is past the edge. The middle module
    rises or levels here; pitching nose down it is going down the far side of something (the
    front wheels over a ditch or drop beyond the top, the rear wheels up): held level, the front
    gives it no support and it tipped over forwards: emergency stop. With the front wheels at the
    edge of a ditch (front_at_edge) the middle goes on by the inchworm."""
    o, cl, emax = c.obstacle, c.settings.climb, c.v.extension_max
    if sensors["incl_rear_pitch"] < c.memory.start_pitch - cl["middle_drop_pitch"]:
        return None, EMERGENCY
    bend = cl["front_level"] - sensors["incl_rear_pitch"]
    creep = cl["creep"]
    task = Task(wheels={"front": creep, "rear": creep}, bend=bend, bend_rate=cl["land_rate"],
                ext_front=emax, ext_rear=emax)
    if front_at_edge(c, sensors):
        task = inchworm(c, task)
    return task, ended(c.middle_x >= o.wall_x + cl["middle_past_edge"])


def pull_up_rear(c: Context, sensors: Sensors):
    """Pos 5: the rear module retracts while the bend turns the front slightly up: with the
    front wheels on the top, its reaction lifts the rear module, whose wheels clear the edge
    as the wheels drive on. The bend goal is bounded (front module at most rear_lift above the
    middle one) or the reaction would swing the rear up and over. Once rangefinder 3 sees the
    top just under the rear wheels, with the middle module level, the bend goes passive and the
    wheels settle. Ends with the middle module level, the rear module retracted and ground
    under the rear wheels (level alone is not enough: the reaction can hold the rear wheels in
    the air short of the wall). Pitched nose down is level enough: the rear wheels are then
    higher than the middle ones, which have met what follows the step (a ditch or a drop 0.3 to
    2 m on: the stage waited for a level that never came, 30 s, then the emergency stop)."""
    cl, tol, th = c.settings.climb, c.settings.tolerances, c.settings.thresholds
    creep = cl["creep"]
    H3 = c.rear_world_estimate(sensors).H
    # Level must mean the rear wheels are up: a small step (0.05 m) pitches the retracted
    # vehicle, rear wheels still below, less than the level tolerance, so the tolerance here is
    # at most a fraction of the pitch the measured step gives then (all six wheels keep driving
    # until then; in nominal the rear pair alone could not climb it at low friction). The bend
    # keeps lifting until then too: passive with the rear wheels on the corner of a 0.1 m step,
    # pitched 3-4 deg, it let them fall back, lifted them again, over and over.
    below = math.asin(min(1.0, c.obstacle.height / c.v.axle_spacing))
    level = min(tol["level"], cl["rear_up_level_fraction"] * below)
    middle_level = sensors["incl_rear_pitch"] <= level
    rear_over_top = middle_level and H3 >= -2 * th["ground"]
    bend = None if rear_over_top else cl["rear_lift_pitch"] - max(sensors["incl_rear_pitch"], 0.0)
    task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=bend,
                bend_rate=cl["land_rate"], ext_front=c.v.extension_max, ext_rear=0.0, front_anchor=False,
                extension_rate=cl["extension_rate"], rear_carried=True)
    # From the edge of a ditch on (front_at_edge: a ditch or pit deeper than a wheel radius; onto a
    # drop or a ramp down they roll on) the front wheels hold and the middle and rear go on by the
    # inchworm, the rear module still retracting. Held with all wheels, the stage never ended: the
    # rear axle 0.05 to 0.1 m short of where the odometry counts it past the wall (55ede0cdec88,
    # 24275163138b: 30 s, then the emergency stop).
    held = front_at_edge(c, sensors) or front_at_wall(c, sensors)
    if held:
        task = inchworm(c, task)
    # Nor is the rear beam's ground: with the rear wheels on the corner the beam meets the wall a
    # few centimetres below the top, within the ground tolerance. The odometry says when the rear
    # axle is past the edge.
    rear_past = c.middle_x - c.rear_length(sensors) >= c.obstacle.wall_x + cl["rear_past_edge"]
    up = (abs(H3) <= th["ground"] and sensors["ext_rear"] <= tol["extension"]
          and sensors["incl_rear_pitch"] <= level)
    # Held at the edge with the stroke spent, the rear wheels are as far as they go: up by the rear
    # beam's ground and the level alone, for the stall time (24275163138b: the rear axle 0.07 m past
    # the wall, all six wheels loaded and level, not counted past by the odometry and the wall's
    # estimate; the next ditch's edge 1.46 m beyond the wall leaves no more room). Not at one
    # instant: rocking on the middle wheels, the rear short of the wall, the vehicle passed level.
    settled = False
    if up and held and sensors["ext_front"] <= tol["extension"]:
        settled = c.t - c.stalls.setdefault("rear_up", c.t) >= tol["stall_time"]
    else:
        c.stalls.pop("rear_up", None)
    return task, ended(up and (rear_past or settled))


STAGES = (
    Stage(counterweight),
    Stage(lift_front, memory=lift_memory),
    Stage(approach),
    Stage(land_front, odometry="rear", memory=lambda c, s: Landing(start_pitch=s["incl_rear_pitch"])),
    Stage(middle_over_edge, odometry="rear",
          memory=lambda c, s: OverEdge(start_pitch=min(s["incl_rear_pitch"], 0.0))),
    Stage(pull_up_rear),
)
