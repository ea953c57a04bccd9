"""Emergency stop (paper, Fig. 3: no way out). Stages: 0 halt, 1 bend straightened,
2 modules retracted (final)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..drives import Task, wheel_group_speed
from ..stage import BRAKED, STAY, Context, Sensors, Stage, ended

HELD = {"front": BRAKED, "middle": BRAKED, "rear": BRAKED}


@dataclass
class Frame:
    """The frame's configuration to hold [rad, m]."""
    bend: float
    front: float
    rear: float


def where_it_is(c: Context, sensors: Sensors) -> Frame:
    return Frame(bend=sensors["bend_angle"], front=sensors["ext_front"], rear=sensors["ext_rear"])


def stop_deceleration(c: Context, sensors: Sensors) -> float:
    """The deceleration the ground allows [m/s^2]: the stop deceleration (what the friction gives on
    level ground) less what the slope takes, a = a_0 cos(theta) - g sin|theta|, the slope as the
    rear module's pitch (its wheels are on the ground in every stage that can end in a stop).
    Braking harder on a 10 deg ramp at friction 0.3 slipped the wheels, which then lost hold."""
    a0, slope = c.settings.speeds["stop_deceleration"], abs(sensors["incl_rear_pitch"])
    least = a0 * c.settings.emergency["min_deceleration_fraction"]   # on slopes steeper than the friction holds
    return max(a0 * math.cos(slope) - c.v.gravity * math.sin(slope), least)


def halt(c: Context, sensors: Sensors):
    """Stop: every wheel held, the wheel speed tasks brought from the measured speeds to zero at the
    deceleration the ground allows (so that it is fed forward: the wheel speed loops alone, tuned
    for delay, took 0.7 s to stop a vehicle rolling back at 0.12 m/s), the frame held where it is.
    The wheel regulators keep their integrals: on a slope they carry the vehicle's weight (cleared,
    the vehicle rolled 0.6 m down a 10 deg ramp before they took it up)."""
    m = c.memory
    task = Task(wheels=dict(HELD), wheels_from_measured=True, bend=m.bend, bend_rate=c.settings.speeds["land_rate"],
                ext_front=m.front, ext_rear=m.rear, wheel_acceleration=stop_deceleration(c, sensors))
    still = max(abs(wheel_group_speed(sensors, g)) for g in ("front", "middle", "rear"))
    return task, ended(still * c.v.wheel_radius < c.settings.tolerances["still_speed"])


def straighten(c: Context, sensors: Sensors):
    """Back to nominal configuration, the bend first (lowering a raised front before the
    counterweight comes in keeps the vehicle from tipping back)."""
    m = c.memory
    task = Task(wheels=dict(HELD), wheels_from_measured=True, bend=0.0, bend_rate=c.settings.speeds["land_rate"],
                ext_front=m.front, ext_rear=m.rear)
    return task, ended(c.bend_settled(0.0, sensors))


@dataclass
class Retraction:
    """What the retract stage keeps: the extensions it holds [m] (0: pulled in)."""
    front: float
    rear: float


def retraction(c: Context, sensors: Sensors) -> Retraction:
    """Pitched nose down beyond the level tolerance the front wheels are the lower support (in a
    pit or over a drop beyond the edge): pulling the front module in draws the middle and rear
    ones towards them and over the edge (dense course 4c072d5e314e, stopped at 44 deg nose down:
    the middle axle moved 0.25 m forward and the vehicle tipped over onto its nose). The front
    extension is then kept. Where rangefinder 3 sees no ground at the rear wheels' level (below
    the depression threshold) they hang, over a gap or behind the edge the vehicle stands on, and
    the extended rear is the counterweight that keeps the vehicle from tipping forward over its
    middle wheels: pulled in, it balanced there with both ends over a gap and tipped over onto its
    nose (dbb662335847, the middle wheels at a 0.48 m drop's edge, the rear over a ditch). The rear
    extension is then kept."""
    nose_down = sensors["incl_rear_pitch"] < -c.settings.tolerances["level"]
    return Retraction(front=sensors["ext_front"] if nose_down else 0.0,
                      rear=sensors["ext_rear"] if c.rear_over_gap(sensors) else 0.0)


def retract(c: Context, sensors: Sensors):
    """Then the modules retract (the front one kept where the vehicle is pitched nose down, the
    rear one where its wheels hang: retraction); the vehicle stays stopped. The frame is straight and stands on its
    front and rear wheels at least, so the bend regulator no longer swings the front module (what
    its gains are designed on, 9.1 kg m^2) but bridges between the two: with the middle wheels in
    the air (a stop at a ramp's foot, the middle axle raised by the climb) bending it moves the
    middle axle up and down, the front module turning about its wheels and the middle and rear
    ones about theirs, about a third of that inertia, where the designed gains have no phase
    margin left at 30 ms of delay (step_on_ramp in Jacobi order and 20 ms: the bend torque swung to
    its limit, the vehicle bounced off the ground, rolled 7.9 m back down the ramp and tipped). At
    rest_bend_gain (0.3) the loop keeps 51 deg there and 26 deg on the free front module; the
    load the integral holds is kept through the change."""
    return (Task(wheels=dict(HELD), wheels_from_measured=True, bend=0.0, bend_rate=c.settings.speeds["land_rate"],
                 bend_gain=c.settings.emergency["rest_bend_gain"], bend_load_kept=True,
                 ext_front=c.memory.front, ext_rear=c.memory.rear), STAY)


STAGES = (
    Stage(halt, memory=where_it_is),
    Stage(straighten, memory=where_it_is),
    Stage(retract, memory=retraction),
)
