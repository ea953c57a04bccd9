"""What a stage is: a function of the context and the sensors that returns its task for the drives
and what comes next -- the same stage, the next one, or another mode (Fig. 3 and 5 of the paper).

A mode change is never made inside a stage: a stage returns `Switch(mode, obstacle)` and the
controller enters that mode. A switch takes effect at once (the new mode's first stage gives this
period's task, as the safe state must); the end of a stage takes effect at the next period (this
period's task is the ending stage's). After an obstacle mode's last stage comes nominal."""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Union

from interface.signals import MODES

from .drives import Task
from .estimates import Estimate, front_world_estimate, rear_estimate, rear_world_estimate
from .settings import Settings, Vehicle

NOMINAL, STEP_CLIMB, STEP_DESCENT, DITCH_CROSSING, EMERGENCY_STOP = (
    MODES.index(name) for name in ("nominal", "step_climb", "step_descent", "ditch_crossing", "emergency_stop"))
BRAKED = 0.0  # a wheel speed task of zero: the wheel regulator holds the wheel

Sensors = Mapping[str, float]


# -- what comes after a stage's period -------------------------------------------------------------
@dataclass(frozen=True)
class Stay:
    """The stage goes on."""


@dataclass(frozen=True)
class NextStage:
    """The stage has ended: the mode's next stage, or nominal after the last."""


@dataclass(frozen=True)
class Switch:
    """Another mode, at once, with what is known of its obstacle (None: nothing)."""
    mode: int
    obstacle: Any = None


Next = Union[Stay, NextStage, Switch]
STAY, NEXT_STAGE = Stay(), NextStage()
EMERGENCY = Switch(EMERGENCY_STOP)


# -- the obstacles, as the estimates found them (odometry frame: the middle axle's travel, m) ------
@dataclass
class StepObstacle:
    wall_x: float                    # where rangefinder 2 met the wall
    height: float | None = None      # measured while the front rises (pos 2)
    lift: float | None = None        # the bend angle that lifts the front wheels clear of it
    front_hold: Any = None           # pos 4-5: the front wheels kept from a ditch beyond it (climb.FrontHold)
    rear_below: bool = False         # the front and middle wheels are up on it, the rear ones below: pulled up first
    start_pitch: float | None = None # the middle module's pitch when the selection found it (the slope stood on)


@dataclass
class DropObstacle:
    edge_x: float                    # where rangefinder 2 last saw the upper level
    depth: float                     # > 0
    far_x: float | None = None       # a far wall rising from the lower level (rangefinder 1), if seen


@dataclass
class DitchObstacle:
    edge_x: float                    # near edge
    far_x: float                     # far wall (rangefinder 1)
    front_extension: float | None = None   # chosen when the front reaches across (pos 9)


@dataclass
class Context:
    """What a stage sees besides the sensors: the settings, the time, the odometry, its mode's
    obstacle, its own memory (made from the sensors of its first period) and its stall timers."""
    settings: Settings
    t: float
    middle_x: float
    obstacle: Any
    memory: Any = None
    stalls: dict[str, float] = field(default_factory=dict)
    edge_seen_x: float | None = None   # where rangefinder 2 last saw level ground (in nominal)
    start: Sensors | None = None       # the sensors of the stage's first period (None: this is it)

    @property
    def v(self) -> Vehicle:
        return self.settings.vehicle

    # the estimates (formulas (1), (2)) in the frames the stages need
    def world_estimate(self, sensors: Sensors, i: int) -> Estimate:
        return front_world_estimate(self.v, sensors, i)

    def rear_estimate(self, sensors: Sensors) -> Estimate:
        return rear_estimate(self.v, sensors)

    def rear_over_gap(self, sensors: Sensors) -> bool:
        """Rangefinder 3 sees no ground at the rear wheels' level (below the depression threshold):
        they hang over a gap, or behind an edge the vehicle stands on."""
        return self.rear_estimate(sensors).H < self.settings.thresholds["depression"]

    def first(self, sensors: Sensors) -> Sensors:
        """The sensors of the stage's first period (`sensors` on that period itself)."""
        return self.start if self.start is not None else sensors

    def rear_world_estimate(self, sensors: Sensors) -> Estimate:
        return rear_world_estimate(self.v, sensors)

    def front_length(self, sensors: Sensors) -> float:
        return self.v.axle_spacing + sensors["ext_front"]

    def rear_length(self, sensors: Sensors) -> float:
        return self.v.axle_spacing + sensors["ext_rear"]

    def front_axle_x(self, sensors: Sensors) -> float:
        """The front axle's x by the odometry: the middle axle's and the front module's reach."""
        return self.middle_x + self.front_length(sensors) * math.cos(sensors["incl_front_pitch"])

    # a drive's goal reached
    def settled(self, name: str, error: float, rate: float, tolerance: float) -> bool:
        """A drive has reached its goal, or has stopped short of it (a hard stop or the terrain)
        for longer than the stall time."""
        tol = self.settings.tolerances
        if abs(error) <= tolerance:
            return True
        if abs(rate) > tol["stall_rate"]:
            self.stalls.pop(name, None)
            return False
        since = self.stalls.setdefault(name, self.t)
        return self.t - since >= tol["stall_time"]

    def extension_settled(self, side: str, goal: float, sensors: Sensors) -> bool:
        return self.settled(f"ext_{side}", sensors[f"ext_{side}"] - goal, sensors[f"ext_{side}_rate"],
                            self.settings.tolerances["extension"])

    def bend_settled(self, goal: float, sensors: Sensors) -> bool:
        return self.settled("bend", sensors["bend_angle"] - goal, sensors["bend_rate"],
                            self.settings.tolerances["angle"])


# A stage returns its task and what comes next; a Switch carries no task (None): the new mode's
# first stage gives it.
StageFunction = Callable[[Context, Sensors], "tuple[Task | None, Next]"]


def no_memory(c: Context, sensors: Sensors) -> None:
    return None


@dataclass(frozen=True)
class Stage:
    """One stage: its function, the wheel pair whose rolling measures the middle axle's travel
    while it runs, and the memory it starts with."""
    run: StageFunction
    odometry: str = "middle"
    memory: Callable[[Context, Sensors], Any] = no_memory

    @property
    def name(self) -> str:
        return self.run.__name__


def held_front_bend(c: Context, sensors: Sensors, level: float) -> float:
    """The bend the counterweights hold the front module at: `level`, the bend that levels it,
    but pitched nose down beyond the level tolerance no more than the bend the stage began with.
    Nose down, the front wheels are the lower support (in a pit, down a drop, on a trench's floor
    ahead): bending the front module up to level presses them into the ground and jacks the middle
    and rear modules up over them, the pitch and the bend goal feeding each other. So it went in
    every mode: the ditch's counterweight (0576de8a4b0a, 15 to 70 deg nose down), the climb's at a
    trench's floor (7a71e7ec628b, 19 to 80 deg in 2.7 s) and after a descent's rear_down
    (98a3846b27a7, 17 to 80 deg). Nose up the level front stays on the ground ahead: held straight,
    it rose with the tip (699cc57fb002, 14 deg back, reaching over the ditch just crossed)."""
    if sensors["incl_rear_pitch"] >= -c.settings.tolerances["level"]:
        return level
    return min(level, c.first(sensors)["bend_angle"])


def counterweight(c: Context, sensors: Sensors) -> tuple[Task, Next]:
    """The rear module extends fully first: it is the counterweight of every maneuver
    (feasibility study). The wheels hold; formula (3) rolls the rear ones back with it; the
    front module is held level (held_front_bend)."""
    v = c.v
    task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED},
                bend=held_front_bend(c, sensors, -sensors["incl_rear_pitch"]),
                bend_rate=c.settings.speeds["lift_rate"], ext_rear=v.extension_max)
    return task, NEXT_STAGE if c.extension_settled("rear", v.extension_max, sensors) else STAY


def front_level_bend(c: Context, sensors: Sensors) -> float:
    """The bend that levels the front module while the wheels roll, from the middle module's pitch
    on the stage's first period, not its pitch now: where the front cannot be levelled (its nose on
    a pit's far rim, its wheels hanging in the pit) a bend that followed the middle's pitch turned
    the middle instead, which raised the goal again; balanced on its middle wheels the vehicle
    pitched from 2 to 79 deg nose down in 3 s and tipped over (dense course 0576de8a4b0a, the
    ditch's counterweight). The held counterweight keeps the pitch now: on a 10 deg ramp its front,
    levelled less from the first pitch, stood 5 deg nose up when a stop came, and the stop moved
    5.06 cm instead of 4.59 (the limit is 5)."""
    return -c.first(sensors)["incl_rear_pitch"]


def counterweight_rolling_forward(c: Context, sensors: Sensors, speed: float = 0.0) -> tuple[Task, Next]:
    """The counterweight with the rear wheels held where they stand (they may stand just past a
    gap the vehicle has crossed): the front and middle wheels roll forward by the extension's
    rate, plus `speed`. The front module is held as in counterweight."""
    v, rate = c.v, max(sensors["ext_rear_rate"], 0.0) + speed
    task = Task(wheels={"front": rate, "middle": rate, "rear": rate},
                bend=held_front_bend(c, sensors, front_level_bend(c, sensors)),
                bend_rate=c.settings.speeds["lift_rate"], ext_rear=v.extension_max)
    return task, ended(c.extension_settled("rear", v.extension_max, sensors))


def ended(done: bool) -> Next:
    return NEXT_STAGE if done else STAY


@dataclass
class Watch:
    """Periods in a row a stage has seen what would make it hand over to another mode."""
    count: int = 0


def watched(seen: bool, watch: Watch, settings: Settings) -> bool:
    watch.count = watch.count + 1 if seen else 0
    return watch.count >= settings.confirm_samples
