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
from dataclasses import dataclass

from ..drives import Task
from ..stage import (BRAKED, DITCH_CROSSING, EMERGENCY, NEXT_STAGE, NOMINAL, STAY, Context, Sensors, Stage, Switch,
                     counterweight, ended)
from .selection import classify_here


@dataclass
class Lift:
    height: float = 0.0              # the highest wall point the beams have met [m]
    goal: float | None = None        # the front module's pitch that clears it, once the top is seen
    bend: float | None = None        # that pitch as a bend angle, frozen when first known


def lift_front(c: Context, sensors: Sensors):
    """Pos 2: the front module rises until a beam passes the wall's top edge -- the sharp
    change of rangefinder readings: its hit point jumps from the wall to the top. That top
    gives the step height, and the bend angle that lifts the front wheels clear of it."""
    cl, th, m = c.settings.climb, c.settings.thresholds, c.memory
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
                below = (c.v.axle_spacing + sensors["ext_rear"]) * math.sin(sensors["incl_rear_pitch"])
                return None, Switch(NOMINAL) if below <= cl["nominal_step"] else EMERGENCY
            lift = min(1.0, (m.height + cl["lift_clearance"]) / c.front_length(sensors))
            m.goal = math.asin(lift)   # the front module's pitch, in the world's vertical
    if m.height > th["stop_height"] or sensors["incl_rear_pitch"] > cl["tip_pitch"]:
        return None, EMERGENCY          # too high to climb, or the vehicle starts tipping back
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
class OverEdge:
    start_pitch: float               # the middle module's pitch when the stage began, if nose down


def middle_over_edge(c: Context, sensors: Sensors):
    """Pos 4: rear and front wheels drive, the bend keeps the front module level (so the middle
    wheels ride just above the top), until the middle axle is past the edge. The middle module
    rises or levels here; pitching nose down it is going down the far side of something (the
    front wheels over a ditch or drop beyond the top, the rear wheels up): held level, the front
    gives it no support and it tipped over forwards: emergency stop."""
    o, cl, emax = c.obstacle, c.settings.climb, c.v.extension_max
    if sensors["incl_rear_pitch"] < c.memory.start_pitch - cl["middle_drop_pitch"]:
        return None, EMERGENCY
    bend = cl["front_level"] - sensors["incl_rear_pitch"]
    creep = cl["creep"]
    task = Task(wheels={"front": creep, "rear": creep}, bend=bend, bend_rate=cl["land_rate"],
                ext_front=emax, ext_rear=emax)
    return task, ended(c.middle_x >= o.wall_x + cl["middle_past_edge"])


@dataclass
class RearUp:
    at_edge: bool = False            # the front wheels have reached the edge of a depression ahead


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
    # The front extended reaches 0.8 m ahead of the middle axle: where a ditch deeper than a wheel
    # radius follows the step (Fig. 3's test: a depression with its far wall in reach), its wheels
    # must not roll over the near edge while the rear is still coming up (dense courses: they did,
    # the crossing began with them falling into a 0.55 m ditch, and the vehicle tipped in nose
    # first). From the edge on the wheels hold; the rear module still retracts. Onto a drop, a
    # ramp down or a shallow trench's floor they roll on (held there, dense courses that complete
    # ended in the stage's timeout).
    front_rim = c.front_axle_x(sensors) + c.v.wheel_radius
    e1, e2 = c.world_estimate(sensors, 1), c.world_estimate(sensors, 2)
    if (c.edge_seen_x is not None and front_rim >= c.edge_seen_x and e2.H < -c.v.wheel_radius
            and classify_here(c, e1, e2) == DITCH_CROSSING):
        c.memory.at_edge = True
    wheel = BRAKED if c.memory.at_edge else creep
    task = Task(wheels={"front": wheel, "middle": wheel, "rear": wheel}, bend=bend,
                bend_rate=cl["land_rate"], ext_front=c.v.extension_max, ext_rear=0.0, front_anchor=False,
                extension_rate=cl["extension_rate"], rear_carried=True)
    # Nor is the rear beam's ground: with the rear wheels on the corner the beam meets the wall a
    # few centimetres below the top, within the ground tolerance. The odometry says when the rear
    # axle is past the edge.
    rear_past = c.middle_x - c.rear_length(sensors) >= c.obstacle.wall_x + cl["rear_past_edge"]
    done = (abs(H3) <= th["ground"] and sensors["ext_rear"] <= tol["extension"]
            and sensors["incl_rear_pitch"] <= level and rear_past)
    return task, ended(done)


STAGES = (
    Stage(counterweight),
    Stage(lift_front, memory=lambda c, s: Lift()),
    Stage(approach),
    Stage(land_front, odometry="rear", memory=lambda c, s: Landing(start_pitch=s["incl_rear_pitch"])),
    Stage(middle_over_edge, odometry="rear",
          memory=lambda c, s: OverEdge(start_pitch=min(s["incl_rear_pitch"], 0.0))),
    Stage(pull_up_rear, memory=lambda c, s: RearUp()),
)
