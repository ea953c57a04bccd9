"""Ditch crossing (paper, Fig. 5 pos 9-11). Stages:
  0 counterweight, 1 to the edge, 2 front extended across (pos 9), 3 middle across (pos 10),
  4 rear retracted, 5 rear across (pos 11)."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..drives import Task
from ..stage import (BRAKED, STEP_CLIMB, Context, Sensors, Stage, Switch, Watch, counterweight,
                     counterweight_rolling_forward, ended, watched)
from .selection import classify_here, obstacle_found


def ditch_counterweight(c: Context, sensors: Sensors):
    """The rear module extends fully (the counterweight). Its wheels may stand just past a ditch
    the vehicle has crossed (two ditches 1.1 m apart: rolled back by the extension, they fell into
    the first one and the middle axle never reached the second's edge): where the near edge
    leaves room for it, the rear wheels hold where they stand and the front and middle wheels roll
    forward by the extension's rate; closer to the edge, every wheel holds (counterweight).
    Both hold the front module as the shared counterweights do (stage.held_front_bend: level,
    pitched nose down no further up than the bend the stage began with)."""
    v, s = c.v, c.settings
    room = c.obstacle.edge_x - s.ditch["edge_gap"] - c.middle_x
    held = counterweight if room < v.extension_max - sensors["ext_rear"] else counterweight_rolling_forward
    return held(c, sensors)


def to_edge(c: Context, sensors: Sensors):
    """To the near edge, the frame held straight. The rear wheels drive, and the middle and front
    ones too where the rear pair carries little under the extended counterweight: over a gap
    (rangefinder 3 sees none of the ground at their level: the ditch just crossed, 0.9-1.6 m
    before this one, 62311a115155, ee889349e381, 0-50 N on them against the middle's 300 N, the
    middle axle stood still until the stage timed out) or uphill (the middle module pitched nose
    up beyond the ditch's slope: a6ed727501e8 rolled 1.5 m back down a 12 deg ramp, 8a5e22e14c00
    to and fro on a 5 deg one; a shallow pit just crossed as a ditch pitches the vehicle so too,
    f344da6f8845). On level ground and downhill the rear pair suffices, and the passive middle
    wheels measure the travel exactly (driven downhill they held the vehicle back, skidding, and
    measured short: 5e17cc56f979 stopped 0.13 m past the edge instead of 0.02 m before it)."""
    s, creep = c.settings, c.settings.speeds["creep"]
    sloped = sensors["incl_rear_pitch"] > s.ditch["slope"]
    wheels = {"front": creep, "middle": creep, "rear": creep} if sloped or c.rear_over_gap(sensors) else {"rear": creep}
    task = Task(wheels=wheels, bend=0.0, bend_rate=s.speeds["lower_rate"], ext_rear=c.v.extension_max)
    return task, ended(c.middle_x >= c.obstacle.edge_x - s.ditch["edge_gap"])


@dataclass
class Reach:
    goal: float                      # the front extension that spans the ditch [m]


def front_reach(c: Context, sensors: Sensors) -> Reach:
    reach = c.obstacle.far_x + c.settings.ditch["front_margin"] - c.middle_x - c.v.axle_spacing
    return Reach(goal=min(max(reach, 0.0), c.v.extension_max))


def extend_front(c: Context, sensors: Sensors):
    """Pos 9: the front module extends across the ditch, until the front-middle support
    distance spans it and the front wheels stand on the far side: the rangefinders see ground
    ahead of them, or the front axle has reached front_margin past the far wall rangefinder 1 saw
    (its wheels on the wall's top, whatever lies beyond: on the dense courses rangefinder 2, 0.4 m
    ahead of the front wheels, often sees the next obstacle there and the stage never ended)."""
    s, goal = c.settings, c.memory.goal
    task = Task(wheels={"middle": BRAKED, "rear": BRAKED, "front": BRAKED}, bend=0.0,
                bend_rate=s.speeds["lower_rate"], ext_front=goal, ext_rear=c.v.extension_max, front_anchor=False)
    ground_ahead = abs(c.world_estimate(sensors, 2).H) <= s.thresholds["ground"]
    across = (c.middle_x + c.front_length(sensors)
              >= c.obstacle.far_x + s.ditch["front_margin"] - s.tolerances["extension"])
    c.obstacle.front_extension = goal
    return task, ended(c.extension_settled("front", goal, sensors) and (ground_ahead or across))


def middle_across(c: Context, sensors: Sensors):
    """Pos 10: the frame drives hold, the wheels drive: the middle module moves across over the
    ditch, the weight shifting to the front. The middle wheels drive too: over a ditch as wide as
    the extended frame (0.85-0.9 m) the frame, fully extended at the near edge, balances on them
    with the front wheels short of the far top and the rear ones unloaded (the front and rear
    wheels alone stalled there at friction 0.5 and 0.7)."""
    s, o = c.settings, c.obstacle
    creep = s.speeds["creep"]
    task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=0.0, bend_rate=s.speeds["lower_rate"],
                ext_front=o.front_extension, ext_rear=c.v.extension_max)
    return task, ended(c.middle_x >= o.far_x + s.ditch["middle_past_edge"])


def pull_in_rear(c: Context, sensors: Sensors):
    """The rear module retracts (the front stays extended, longer than the rear, so the
    vehicle cannot tip back when the rear wheels hang). Until it is in, a frame whose rear wheels
    hang (a ditch wider than 0.7 m) is balanced on the middle wheels: it retracts at retract_rate
    (at the extension rate, 0.84 m and 0.9 m ditches at friction 0.3 tipped back, the rear wheels
    caught on the near wall and dragged the middle wheels back onto the far corner; on main too).
    The front and middle wheels hold against the retraction's pull (rear_reaction_held): with the
    rear module's body resting on the near corner, the held wheels' speed loops gave way, and at
    friction 0.7 a 0.9 m ditch's crossing ended with the middle wheels dragged 0.19 m back onto the
    far corner, wedged there until the stage timed out (capability matrix, 10 ms of delay)."""
    s = c.settings
    task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED}, bend=0.0,
                bend_rate=s.speeds["lower_rate"], ext_front=c.obstacle.front_extension, ext_rear=0.0,
                extension_rate=s.ditch["retract_rate"], rear_reaction_held=True)
    return task, ended(c.extension_settled("rear", 0.0, sensors))


@dataclass
class RearAcross:
    """What rear_across keeps: whether rangefinder 3 has seen the gap under the rear wheels, and
    for how many periods in a row rangefinders 1 and 2 have asked for a climb ahead."""
    seen: bool = False
    climb: Watch = field(default_factory=Watch)


def rear_across(c: Context, sensors: Sensors):
    """Pos 11: drive on until rangefinder 3 sees ground under the rear wheels (their contact)
    after it has seen the gap, the middle module not pitched nose up beyond the level tolerance
    (the paper; in a shallow pit crossed as a ditch the rear wheels reach its floor and the beam
    sees ground at their level there, the rear wheels below the middle ones: f344da6f8845 ended
    the crossing with them 0.4 m short of the pit's far wall, and nominal's rear pair could not
    pull them out; nose down, on a ramp down past the ditch, it ends as before: waiting for the
    odometry there, 9cc8f36d53f9 began its descent 0.8 m further down the ramp and pitched to
    62 deg), or once the rear axle is past the far wall by rear_past_edge (odometry): on
    the dense courses the next obstacle is often under the vehicle by then, rangefinder 3 never
    saw the gap and the stage never ended. With the rear
    wheels on the far side, a step that the front meets (classify_here, confirmed) is handed
    to the climb at once, as the descent's rear_down does (the frame still extended, the climb's
    counterweight ready). Any other mode waits for nominal's selection: handed the descent here
    directly, a 0.35 m drop 1.2 m past a 0.5 m ditch timed out lowering the middle (Jacobi, 20 ms)."""
    s, o = c.settings, c.obstacle
    creep = s.speeds["creep"]
    rear_x = c.middle_x - c.rear_length(sensors)
    across = rear_x >= o.far_x + s.ditch["rear_past_edge"]
    H3, m = c.rear_estimate(sensors).H, c.memory
    m.seen = m.seen or H3 < s.thresholds["depression"]
    contact = abs(H3) <= s.thresholds["ground"]
    e1, e2 = c.world_estimate(sensors, 1), c.world_estimate(sensors, 2)
    if watched(classify_here(c, e1, e2) == STEP_CLIMB, m.climb, s) and across and contact:
        return None, Switch(STEP_CLIMB, obstacle_found(STEP_CLIMB, c.edge_seen_x, c.middle_x, e1, e2))
    task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=0.0,
                bend_rate=s.speeds["lower_rate"], ext_front=o.front_extension, ext_rear=0.0)
    rear_below = sensors["incl_rear_pitch"] > s.tolerances["level"]
    return task, ended(contact and ((m.seen and not rear_below) or across))


STAGES = (
    Stage(ditch_counterweight),
    Stage(to_edge),
    Stage(extend_front, memory=front_reach),
    Stage(middle_across, odometry="rear"),
    Stage(pull_in_rear),
    Stage(rear_across, memory=lambda c, s: RearAcross()),
)
