"""Ditch crossing (paper, Fig. 5 pos 9-11). Stages:
  0 counterweight, 1 to the edge, 2 front extended across (pos 9), 3 middle across (pos 10),
  4 rear retracted, 5 rear across (pos 11)."""
from __future__ import annotations

from dataclasses import dataclass

from ..drives import Task
from ..stage import BRAKED, Context, Sensors, Stage, counterweight, ended


def to_edge(c: Context, sensors: Sensors):
    """To the near edge, the frame held straight."""
    s = c.settings
    task = Task(wheels={"rear": s.speeds["creep"]}, bend=0.0, bend_rate=s.speeds["lower_rate"],
                ext_rear=c.v.extension_max)
    return task, ended(c.middle_x >= c.obstacle.edge_x - s.ditch["edge_gap"])


@dataclass
class Reach:
    goal: float                      # the front extension that spans the ditch [m]


def front_reach(c: Context, sensors: Sensors) -> Reach:
    reach = c.obstacle.far_x + c.settings.ditch["front_margin"] - c.middle_x - c.v.axle_spacing
    return Reach(goal=min(max(reach, 0.0), c.v.extension_max))


def extend_front(c: Context, sensors: Sensors):
    """Pos 9: the front module extends across the ditch, until the front-middle support
    distance spans it and the rangefinders see ground ahead of the front wheels."""
    s, goal = c.settings, c.memory.goal
    task = Task(wheels={"middle": BRAKED, "rear": BRAKED, "front": BRAKED}, bend=0.0,
                bend_rate=s.speeds["lower_rate"], ext_front=goal, ext_rear=c.v.extension_max, front_anchor=False)
    ground_ahead = abs(c.world_estimate(sensors, 2).H) <= s.thresholds["ground"]
    c.obstacle.front_extension = goal
    return task, ended(c.extension_settled("front", goal, sensors) and ground_ahead)


def middle_across(c: Context, sensors: Sensors):
    """Pos 10: the frame drives hold, the rear (and front) wheels drive: the middle module
    moves across over the ditch, the weight shifting to the front."""
    s, o = c.settings, c.obstacle
    creep = s.speeds["creep"]
    task = Task(wheels={"front": creep, "rear": creep}, bend=0.0, bend_rate=s.speeds["lower_rate"],
                ext_front=o.front_extension, ext_rear=c.v.extension_max)
    return task, ended(c.middle_x >= o.far_x + s.ditch["middle_past_edge"])


def pull_in_rear(c: Context, sensors: Sensors):
    """The rear module retracts (the front stays extended, longer than the rear, so the
    vehicle cannot tip back when the rear wheels hang)."""
    task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED}, bend=0.0,
                bend_rate=c.settings.speeds["lower_rate"], ext_front=c.obstacle.front_extension, ext_rear=0.0)
    return task, ended(c.extension_settled("rear", 0.0, sensors))


@dataclass
class Gap:
    seen: bool = False               # rangefinder 3 has seen the ditch under the rear wheels


def rear_across(c: Context, sensors: Sensors):
    """Pos 11: drive on until rangefinder 3 has seen the gap and then ground under the rear
    wheels."""
    s = c.settings
    creep = s.speeds["creep"]
    H3 = c.rear_estimate(sensors).H
    if H3 < s.thresholds["depression"]:
        c.memory.seen = True
    task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=0.0,
                bend_rate=s.speeds["lower_rate"], ext_front=c.obstacle.front_extension, ext_rear=0.0)
    return task, ended(c.memory.seen and abs(H3) <= s.thresholds["ground"])


STAGES = (
    Stage(counterweight),
    Stage(to_edge),
    Stage(extend_front, memory=front_reach),
    Stage(middle_across, odometry="rear"),
    Stage(pull_in_rear),
    Stage(rear_across, memory=lambda c, s: Gap()),
)
