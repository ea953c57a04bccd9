"""What the reference vehicle's geometry allows: scripted maneuvers on the plant (plant.Plant), no
controller. Joint targets are tracked by PD loops and wheel speeds by PI loops on the joint
sensors; every stage switch is taken from the ground truth (axle positions, normal forces), as in
../shared/feasibility.md. The table it prints is docs/envelope.md's (about 10 minutes of CPU).

    .venv/bin/python docs/envelope_study.py [--only step,descent,ditch,trench,ramp,"step on ramp",spacing,overlap]
        [--match TEXT] [--friction 0.3] [--verbose]

Each maneuver is a list of stages; a stage holds its targets until its end condition holds, and
fails the maneuver when it takes longer than its time limit. A maneuver succeeds when the rear
axle is past the obstacle with all six wheels on the ground; it records the largest body pitch
and the smallest margin to the static tipping angle of the frame's configuration
(interface.vehicle.tipping_pitch).
"""
from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from interface.scenario import obstacle_end, scenario_from_dict
from interface.vehicle import TIPPING_MARGIN, tipping_pitch
from plant import Plant, PlantError

DT = 0.01
CRUISE = 0.2             # m/s, wheel speed target while driving
# The tracking loops (continuous PD at the 10 ms exchange step: well inside their stable range
# for the front module's 9 kg m^2 about the bend and 24 kg on a prismatic drive).
BEND_KP, BEND_KD = 4000.0, 400.0
EXT_KP, EXT_KD = 20000.0, 1500.0
# Wheel speed PI: K * dt / J stays below 2 for a wheel in the air (J = 0.04 kg m^2), so a lifted
# wheel does not oscillate; the integral gives the torque a loaded wheel needs.
WHEEL_K, WHEEL_KI, WHEEL_I_MAX = 7.0, 40.0, 60.0
TOUCH = 40.0             # N: a wheel pair carries load
VERBOSE = False          # trace every stage switch (--verbose)
# how far past a step's wall the middle axle is set down when the front cannot go further (the
# corner behind the wheel's contact pushes it onto the top)
MIDDLE_PAST_WALL = 0.03
# how much longer one outer module's horizontal lever about the middle wheels is kept than the
# other's when the vehicle stands on the middle wheels and that one (step_then_drop_stages)
LEVER_MARGIN = 0.05


@dataclass
class Targets:
    """What a stage asks for: joint positions (None: that drive passive) and wheel speeds per
    axle [rad/s] (None: free wheeling; 0: braked)."""
    bend: float | None = 0.0
    ext_front: float | None = 0.0
    ext_rear: float | None = 0.0
    wheels: tuple[float | None, float | None, float | None] = (None, None, None)


@dataclass
class Stage:
    name: str
    targets: Callable[[dict, dict], Targets]      # (outputs now, outputs when the stage began)
    done: Callable[[dict, dict], bool]
    limit: float = 20.0                           # s
    # what must hold while the stage runs (a wheel pair still on the level it stands on): the
    # reason the maneuver failed when it does not, None while it holds
    guard: Callable[[dict], str | None] | None = None


@dataclass
class Outcome:
    crossed: bool
    failed_stage: str | None
    time: float
    max_pitch: float
    tipping_margin: float
    peak_bend_torque: float


class Rig:
    """The plant with tracking loops: targets in, ground truth and sensors out."""

    def __init__(self, obstacles: list[dict], friction: float, goal_x: float):
        self.scenario = scenario_from_dict({"name": "envelope study", "end_time": 600.0, "goal_x": goal_x,
                                            "terrain": {"friction": friction, "obstacles": obstacles}})
        self.vehicle = self.scenario.params["vehicle"]
        self.r = self.vehicle["wheel_radius"]
        self.friction = friction
        self.plant = Plant(self.scenario)
        self.out = self.plant.outputs()
        self.max_pitch = 0.0
        self.margin = math.inf
        self.peak_bend_torque = 0.0
        self.verbose = VERBOSE
        self.wheel_integral = dict.fromkeys(range(1, 7), 0.0)

    def step(self, t: Targets) -> dict:
        o = self.out
        commands = {}
        for target, angle, rate, name, kp, kd in (
                (t.bend, o["bend_angle"], o["bend_rate"], "torque_bend", BEND_KP, BEND_KD),
                (t.ext_front, o["ext_front"], o["ext_front_rate"], "force_ext_front", EXT_KP, EXT_KD),
                (t.ext_rear, o["ext_rear"], o["ext_rear_rate"], "force_ext_rear", EXT_KP, EXT_KD)):
            commands[name] = 0.0 if target is None else kp * (target - angle) - kd * rate
        for axle, speed in enumerate(t.wheels):
            for wheel in (2 * axle + 1, 2 * axle + 2):
                if speed is None:
                    self.wheel_integral[wheel] = 0.0
                    commands[f"wheel_torque_{wheel}"] = 0.0
                    continue
                error = speed - o[f"wheel_speed_{wheel}"]
                self.wheel_integral[wheel] = max(-WHEEL_I_MAX, min(WHEEL_I_MAX, self.wheel_integral[wheel]
                                                                     + WHEEL_KI * error * DT))
                commands[f"wheel_torque_{wheel}"] = WHEEL_K * error + self.wheel_integral[wheel]
        self.plant.set_inputs(commands)
        self.plant.advance(DT)
        self.out = o = self.plant.outputs()
        self.peak_bend_torque = max(self.peak_bend_torque, min(abs(commands["torque_bend"]), 800.0))
        self.max_pitch = max(self.max_pitch, abs(o["pitch"]), key=abs)
        nose_up, nose_down = tipping_pitch(self.vehicle, o["bend_angle"], o["ext_front"], o["ext_rear"])
        self.margin = min(self.margin, (nose_up if o["pitch"] >= 0 else nose_down) - TIPPING_MARGIN - abs(o["pitch"]))
        return o

    def run(self, stages: list[Stage]) -> Outcome:
        try:
            for stage in stages:
                entry, start = dict(self.out), self.plant.time
                entry["_start"] = start
                if self.verbose:
                    self.trace(stage.name)
                while not stage.done(self.out, entry):
                    if self.plant.time - start > stage.limit:
                        return self._outcome(False, stage.name)
                    if abs(self.out["pitch"]) > math.radians(80) or abs(self.out["roll"]) > math.radians(30):
                        return self._outcome(False, f"{stage.name} (tipped over)")
                    broken = stage.guard(self.out) if stage.guard else None
                    if broken:
                        return self._outcome(False, f"{stage.name} ({broken})")
                    self.step(stage.targets(self.out, entry))
                    if self.verbose and round(self.plant.time / DT) % 100 == 0:
                        self.trace(f"  ({stage.name})")
            return self._outcome(True, None)
        except PlantError as error:
            return self._outcome(False, f"plant: {error}")
        finally:
            self.plant.close()

    def trace(self, what: str) -> None:
        o = self.out
        print(f"  {self.plant.time:6.2f} s {what:<24} x_front {o['x_front']:5.2f} x {o['x']:5.2f} x_rear "
              f"{o['x_rear']:5.2f} z {o['z']:5.2f} pitch {math.degrees(o['pitch']):6.1f} bend "
              f"{math.degrees(o['bend_angle']):6.1f} ext {o['ext_front']:.2f}/{o['ext_rear']:.2f} fn "
              + "/".join(f"{o[f'fn_{2 * a + 1}'] + o[f'fn_{2 * a + 2}']:.0f}" for a in range(3)))

    def _outcome(self, crossed: bool, failed: str | None) -> Outcome:
        if self.verbose:
            self.trace("end" if crossed else f"FAILED in {failed}")
        return Outcome(crossed, failed, self.plant.time, self.max_pitch, self.margin, self.peak_bend_torque)

    # ground truth the stages use
    def front_z(self, o: dict) -> float:
        return o["z"] + (self.vehicle["axle_spacing"] + o["ext_front"]) * math.sin(o["pitch"] + o["bend_angle"])

    def rear_z(self, o: dict) -> float:
        return o["z"] - (self.vehicle["axle_spacing"] + o["ext_rear"]) * math.sin(o["pitch"])


def loaded(o: dict, axle: int) -> bool:
    return o[f"fn_{2 * axle + 1}"] + o[f"fn_{2 * axle + 2}"] > TOUCH


def drive(rig: Rig, until: Callable[[dict], bool], name: str, wheels=None, bend=0.0, ext_front=0.0, ext_rear=0.2,
          limit: float = 30.0) -> Stage:
    w = CRUISE / rig.r
    return Stage(name, lambda o, e: Targets(bend=bend, ext_front=ext_front, ext_rear=ext_rear,
                                           wheels=wheels if wheels is not None else (w, w, w)),
                 lambda o, e: until(o), limit)


def ramp_to(start: float, end: float, rate: float, elapsed: float) -> float:
    """From start towards end at rate [per s]."""
    step = rate * elapsed
    return end if abs(end - start) <= step else start + math.copysign(step, end - start)


# -- the maneuvers ------------------------------------------------------------------------------

def moving(start_key: str, end: float, rate: float, rig: "Rig"):
    """A joint target that moves from its value when the stage began towards `end` at `rate`."""
    return lambda o, e: ramp_to(e[start_key], end, rate, rig.plant.time - e["_start"])


def climb_stages(rig: Rig, wall: float, height: float, base: float = 0.0) -> list[Stage]:
    """Climb a step of `height` whose wall stands at `wall`, from ground at `base`: feasibility.md's
    sequence. The rear module extended (the counterweight); the front raised and extended over the
    top and set down; the middle lifted by bending down against the braked rear; carried over the
    edge and set down; the rear lifted by bending up about the middle axle and carried over."""
    r, w = rig.r, CRUISE / rig.r
    top = base + height
    lift = math.asin(min(0.97, (height + 0.10) / 0.6))           # front wheel bottom clears the top
    reach = math.asin(min(0.97, (height + 0.06) / 0.8))          # the same, extended
    down = moving("bend_angle", math.radians(-85), 0.15, rig)
    up = moving("bend_angle", math.radians(85), 0.15, rig)
    held = lambda o, e: e["bend_angle"]  # noqa: E731
    body_reach = rig.vehicle["module_length"] / 2 + 0.04  # the middle module's nose stays off the wall
    return [
        drive(rig, lambda o: o["x_front"] >= wall - r - 0.12, "approach"),
        Stage("raise the front", lambda o, e: Targets(bend=ramp_to(e["bend_angle"], lift, 0.6, rig.plant.time - e["_start"]),
                                                       ext_rear=0.2, wheels=(0.0, 0.0, 0.0)),
              lambda o, e: o["bend_angle"] > lift - 0.06 and o["ext_rear"] > 0.18, 10.0),
        Stage("extend the front", lambda o, e: Targets(bend=lift, ext_front=0.2, ext_rear=0.2, wheels=(None, 0.0, 0.0)),
              lambda o, e: o["ext_front"] > 0.18, 10.0),
        Stage("reach over the top", lambda o, e: Targets(bend=ramp_to(lift, reach, 0.3, rig.plant.time - e["_start"]),
                                                          ext_front=0.2, ext_rear=0.2, wheels=(None, w, w)),
              lambda o, e: o["x_front"] >= wall + r + 0.15
              or (o["x"] >= wall - body_reach and o["x_front"] >= wall + r + 0.03), 20.0),
        Stage("set the front down", lambda o, e: Targets(bend=down(o, e), ext_front=0.2, ext_rear=0.2,
                                                          wheels=(0.0, 0.0, 0.0)),
              lambda o, e: loaded(o, 0), 10.0),
        Stage("lift the middle", lambda o, e: Targets(bend=down(o, e), ext_front=0.2, ext_rear=0.2,
                                                       wheels=(0.0, None, None)),
              lambda o, e: o["z"] - r > top + 0.04, 15.0),
        Stage("carry the middle over", lambda o, e: Targets(bend=held(o, e), ext_front=0.2, ext_rear=0.2,
                                                             wheels=(w, None, w)),
              lambda o, e: o["x"] >= wall + 0.15, 20.0),
        Stage("set the middle down", lambda o, e: Targets(bend=up(o, e), ext_front=0.2, ext_rear=0.2,
                                                           wheels=(None, None, 0.0)),
              lambda o, e: loaded(o, 1), 10.0),
        Stage("retract the rear", lambda o, e: Targets(bend=held(o, e), ext_front=0.2, ext_rear=0.0,
                                                        wheels=(0.0, 0.0, None)),
              lambda o, e: o["ext_rear"] < 0.01, 10.0),
        Stage("rear to the wall", lambda o, e: Targets(bend=held(o, e), ext_front=0.2, ext_rear=0.0, wheels=(w, w, None)),
              lambda o, e: o["x_rear"] >= wall - r - 0.03, 20.0),
        Stage("lift the rear", lambda o, e: Targets(bend=up(o, e), ext_front=0.2, ext_rear=0.0, wheels=(w / 2, None, None)),
              lambda o, e: rig.rear_z(o) - r > top + 0.04, 20.0),
        Stage("carry the rear over", lambda o, e: Targets(bend=held(o, e), ext_front=0.2, ext_rear=0.0,
                                                           wheels=(w, w, None)),
              lambda o, e: o["x_rear"] >= wall + 0.15, 20.0),
        Stage("level out", lambda o, e: Targets(bend=moving("bend_angle", 0.0, 0.15, rig)(o, e), ext_front=0.0,
                                                 ext_rear=0.0, wheels=(0.0, 0.0, None)),
              lambda o, e: abs(o["bend_angle"]) < 0.03 and all(loaded(o, a) for a in range(3))
              and o["ext_front"] < 0.02 and o["ext_rear"] < 0.02, 15.0),
    ]


def descent_stages(rig: Rig, edge: float, depth: float) -> list[Stage]:
    """Down a drop of `depth` at `edge`: feasibility.md's variant. The rear extended, the front
    retracted and level up to the edge; the front lowered with the bend and extended onto the lower
    ground; the middle carried over the edge hanging and lowered by bending back; the rear rolled
    off with a soft (passive) bend."""
    w = CRUISE / rig.r
    down = moving("bend_angle", math.radians(-85), 0.2, rig)
    up = moving("bend_angle", math.radians(85), 0.12, rig)
    held = lambda o, e: e["bend_angle"]  # noqa: E731
    return [
        drive(rig, lambda o: o["x"] >= edge - 0.05 - rig.vehicle["axle_spacing"], "to the edge"),
        Stage("extend the rear", lambda o, e: Targets(bend=0.0, ext_front=0.0, ext_rear=0.2, wheels=(0.0, 0.0, 0.0)),
              lambda o, e: o["ext_rear"] > 0.18, 10.0),
        drive(rig, lambda o: o["x"] >= edge - 0.05, "front over the edge", wheels=(None, w, w)),
        Stage("lower the front", lambda o, e: Targets(bend=down(o, e), ext_front=0.2, ext_rear=0.2,
                                                       wheels=(None, 0.0, 0.0)),
              lambda o, e: loaded(o, 0), 15.0),
        Stage("carry the middle over", lambda o, e: Targets(bend=held(o, e), ext_front=0.2, ext_rear=0.2,
                                                             wheels=(w, None, w)),
              lambda o, e: o["x"] >= edge + 0.25, 20.0),
        Stage("lower the middle", lambda o, e: Targets(bend=up(o, e), ext_front=0.2, ext_rear=0.2,
                                                        wheels=(None, None, 0.0)),
              lambda o, e: loaded(o, 1), 15.0),
    ] + rear_off_stages(rig, edge)


def rear_off_stages(rig: Rig, edge: float) -> list[Stage]:
    """The descent's end, the front on the lower ground: the rear rolled off the edge with a passive
    bend, then the frame straightened and retracted on all three axles."""
    w = CRUISE / rig.r
    return [
        Stage("roll the rear off", lambda o, e: Targets(bend=None, ext_front=0.2, ext_rear=0.0, wheels=(w, w, w)),
              lambda o, e: o["x_rear"] >= edge + rig.r and loaded(o, 2), 30.0),
        Stage("level out", lambda o, e: Targets(bend=moving("bend_angle", 0.0, 0.3, rig)(o, e), ext_front=0.0,
                                                 ext_rear=0.0, wheels=(0.0, 0.0, 0.0)),
              lambda o, e: abs(o["bend_angle"]) < 0.03 and all(loaded(o, a) for a in range(3)), 15.0),
    ]


def roll_through_stages(rig: Rig, far_x: float) -> list[Stage]:
    """Drive through with all six wheels at the cruise speed, frame retracted, the bend passive
    (the wheels follow the ground), until the rear axle is past `far_x`."""
    w = CRUISE / rig.r
    return [Stage("roll through", lambda o, e: Targets(bend=None, ext_front=0.0, ext_rear=0.0, wheels=(w, w, w)),
                  lambda o, e: o["x_rear"] >= far_x + 0.3, 60.0)]


def hold_stage(rig: Rig, seconds: float, drift: dict) -> Stage:
    """Every wheel braked for `seconds`; records how far the middle axle moved (drift['m'])."""
    def done(o, e):
        drift["m"] = abs(o["x"] - e["x"])
        return rig.plant.time - e["_start"] >= seconds
    return Stage("hold", lambda o, e: Targets(bend=0.0, ext_front=0.0, ext_rear=0.0, wheels=(0.0, 0.0, 0.0)),
                 done, seconds + 1.0)


def ditch_stages(rig: Rig, edge: float, width: float) -> list[Stage]:
    """Across a ditch bridged by the frame, its bottom never touched: feasibility.md's sequence.
    The rear extended and the bend held straight; the middle axle at the near edge; the front
    extended onto the far side; carried over with the middle wheels hanging; the rear retracted
    and carried over hanging."""
    r, w = rig.r, CRUISE / rig.r
    far = edge + width
    straight = lambda o, e: 0.0  # noqa: E731
    return [
        drive(rig, lambda o: o["x_front"] >= edge - r - 0.3, "approach", ext_rear=0.0),
        Stage("extend the rear", lambda o, e: Targets(bend=0.0, ext_front=0.0, ext_rear=0.2, wheels=(0.0, 0.0, 0.0)),
              lambda o, e: o["ext_rear"] > 0.18, 10.0),
        drive(rig, lambda o: o["x"] >= edge - 0.08, "middle to the edge", wheels=(None, w, w)),
        Stage("extend the front", lambda o, e: Targets(bend=straight(o, e), ext_front=0.2, ext_rear=0.2,
                                                        wheels=(None, 0.0, 0.0)),
              lambda o, e: o["ext_front"] > 0.18, 10.0),
        Stage("carry the middle over", lambda o, e: Targets(bend=0.0, ext_front=0.2, ext_rear=0.2, wheels=(w, None, w)),
              lambda o, e: o["x"] >= far + 0.1, 20.0),
        Stage("retract the rear", lambda o, e: Targets(bend=0.0, ext_front=0.2, ext_rear=0.0, wheels=(0.0, 0.0, None)),
              lambda o, e: o["ext_rear"] < 0.02, 10.0),
        Stage("carry the rear over", lambda o, e: Targets(bend=0.0, ext_front=0.2, ext_rear=0.0, wheels=(w, w, None)),
              lambda o, e: o["x_rear"] >= far + 0.1, 20.0),
        Stage("level out", lambda o, e: Targets(bend=0.0, ext_front=0.0, ext_rear=0.0, wheels=(0.0, 0.0, 0.0)),
              lambda o, e: all(loaded(o, a) for a in range(3)) and o["ext_front"] < 0.02, 15.0),
    ]


def step_then_drop_stages(rig: Rig, wall: float, height: float, edge: float, depth: float,
                          rear_first: bool = False) -> list[Stage]:
    """A step of `height` at `wall` and a drop of `depth` at `edge` closer than the sequences one
    after the other need (a plateau shorter than about 1.5 m): overlapped. The climb's first half
    as climb_stages, but the front wheels stop at the drop's edge and the middle is pulled onto the
    top by retracting the front; with the rear still below the step, the front goes over the drop's
    edge held level and is lowered onto the lower ground, extended only as far as the rear's
    horizontal lever (shorter with the rear below) keeps the centre of mass behind the middle
    wheels; the rear is lifted onto the top about the middle axle with the front on the lower
    ground; then the middle is carried over the drop hanging between front and rear, as in
    descent_stages. `rear_first`: the rear is lifted onto the top while the front still stands
    there, both outer modules retracted, and the front lowered after it (a longer plateau)."""
    r, w = rig.r, CRUISE / rig.r
    spacing = rig.vehicle["axle_spacing"]
    top = height
    up = moving("bend_angle", math.radians(85), 0.15, rig)
    quick_up = moving("bend_angle", math.radians(85), 0.3, rig)   # braked, the front wheels creep
    down = moving("bend_angle", math.radians(-85), 0.2, rig)
    held = lambda o, e: e["bend_angle"]  # noqa: E731
    stop_front = edge - 0.02                     # front wheel centre: still on the top

    def carry_middle(o, e):
        at_edge = o["x_front"] >= stop_front - 0.03
        return Targets(bend=e["bend_angle"], ext_front=0.0 if at_edge else 0.2, ext_rear=0.2,
                       wheels=(0.0 if at_edge else w, None, w))

    def front_lever_limit(o) -> float:
        """Front extension that keeps the front axle's horizontal lever about the middle wheels
        short of the rear axle's (the three equal masses at the axles) by LEVER_MARGIN."""
        rear_lever = o["x"] - o["x_rear"]
        angle = o["pitch"] + o["bend_angle"]
        return max(0.0, min(0.2, (rear_lever - LEVER_MARGIN) / max(math.cos(angle), 0.2) - spacing))

    def lower_front(o, e):
        return Targets(bend=down(o, e), ext_front=front_lever_limit(o), ext_rear=0.2, wheels=(None, 0.0, 0.0))

    # a braked wheel stands on the drop's corner while the contact's normal is within the
    # friction cone of the vertical: its centre at most r sin(atan mu) past the edge
    corner = r * math.sin(math.atan(rig.friction))

    def on_top(key: str, what: str):
        return lambda o: f"the {what} wheels ran off the edge" if o[key] > edge + corner else None
    front_on_top, middle_on_top = on_top("x_front", "front"), on_top("x", "middle")
    climb = [replace(stage, guard=front_on_top) if stage.name in ("set the front down", "lift the middle") else stage
             for stage in climb_stages(rig, wall, height)[:6]]   # approach .. lift the middle
    head = climb + [
        Stage("carry the middle over", carry_middle, lambda o, e: o["x"] >= wall + MIDDLE_PAST_WALL, 20.0),
        Stage("set the middle down", lambda o, e: Targets(bend=quick_up(o, e), ext_front=e["ext_front"], ext_rear=0.2,
                                                           wheels=(0.0, None, None)),
              lambda o, e: loaded(o, 1), 10.0),
    ]
    rear_ext = 0.0 if rear_first else 0.2       # on the top a rear pushed out would leave it backwards
    front_down = [
        # the front held level (its absolute angle 0), retracted, over the drop's edge
        Stage("front over the drop's edge", lambda o, e: Targets(bend=-o["pitch"], ext_front=0.0, ext_rear=rear_ext,
                                                                  wheels=(None, w, w)),
              # (the rear still below: its module's body meets the step's corner with the rear
              # axle 0.24 m short of the wall)
              lambda o, e: o["x"] >= edge - 0.28 or (not rear_first and o["x_rear"] >= wall - r - 0.05), 20.0),
        Stage("lower the front", lambda o, e: replace(lower_front(o, e), ext_rear=rear_ext),
              lambda o, e: loaded(o, 0) and rig.front_z(o) < top - depth + r + 0.05, 15.0),
    ]
    rear_up = [
        # the rear lifted about the middle axle needs the front's lever (on the lower ground) longer
        # than the rear's: the rear retracted as far as that needs, the front extended by as much so
        # that it keeps its place when the middle moves back (the rear wheels stand at the wall)
        Stage("retract the rear", lambda o, e: Targets(bend=held(o, e), ext_rear=0.0,
                                                        ext_front=min(0.2, e["ext_front"] + e["ext_rear"] - o["ext_rear"]),
                                                        wheels=(0.0, 0.0, None)),
              lambda o, e: o["ext_rear"] < 0.01 or o["x_front"] - o["x"] >= o["x"] - o["x_rear"] + LEVER_MARGIN, 10.0),
        Stage("rear to the wall", lambda o, e: Targets(bend=held(o, e), ext_front=e["ext_front"], ext_rear=e["ext_rear"],
                                                        wheels=(w, w, None)),
              lambda o, e: o["x_rear"] >= wall - r - 0.05, 20.0),
        Stage("lift the rear", lambda o, e: Targets(bend=up(o, e), ext_front=e["ext_front"], ext_rear=e["ext_rear"],
                                                     wheels=(w / 2, None, None)),
              lambda o, e: rig.rear_z(o) - r > top + 0.04, 20.0),
        # in the air the rear is pulled in: over the top sooner, the middle short of the drop's edge
        Stage("carry the rear over", lambda o, e: Targets(bend=held(o, e), ext_front=e["ext_front"], ext_rear=0.0,
                                                           wheels=(w, w, None)),
              lambda o, e: o["x_rear"] >= wall + 0.06, 20.0),
        Stage("set the rear down", lambda o, e: Targets(bend=down(o, e), ext_front=e["ext_front"], ext_rear=0.0,
                                                         wheels=(0.0, 0.0, None)),
              lambda o, e: loaded(o, 2), 10.0),
    ]
    # the rear onto the top with the front still on it, both retracted (the front's lever on the
    # same level is its whole length: no need for the rear's to be shorter)
    rear_up_first = [
        Stage("retract the rear, front on the top", lambda o, e: Targets(bend=held(o, e), ext_front=e["ext_front"],
                                                                          ext_rear=0.0, wheels=(0.0, 0.0, None)),
              lambda o, e: o["ext_rear"] < 0.01, 10.0),
        Stage("retract the front", lambda o, e: Targets(bend=held(o, e), ext_front=0.0, ext_rear=0.0,
                                                         wheels=(None, 0.0, None)),
              lambda o, e: o["ext_front"] < 0.01, 10.0),
        Stage("rear to the wall, front on the top", lambda o, e: Targets(
            bend=held(o, e), ext_front=0.0, ext_rear=0.0,
            wheels=(0.0 if o["x_front"] >= stop_front else w, w, None)),
              lambda o, e: o["x_rear"] >= wall - r - 0.05, 20.0),
        Stage("lift the rear, front on the top", lambda o, e: Targets(bend=up(o, e), ext_front=0.0, ext_rear=0.0,
                                                                       wheels=(0.0, None, None)),
              lambda o, e: rig.rear_z(o) - r > top + 0.04, 20.0),
        Stage("carry the rear over, front on the top", lambda o, e: Targets(bend=held(o, e), ext_front=0.0,
                                                                             ext_rear=0.0, wheels=(w, w, None)),
              lambda o, e: o["x_rear"] >= wall + 0.06, 20.0),
        Stage("set the rear down, front on the top", lambda o, e: Targets(bend=down(o, e), ext_front=0.0,
                                                                           ext_rear=0.0, wheels=(0.0, 0.0, None)),
              lambda o, e: loaded(o, 2), 10.0),
    ]
    tail = [
        # front on the lower ground, rear on the top: the middle hangs between them (descent_stages)
        Stage("carry the middle over the drop", lambda o, e: Targets(bend=held(o, e), ext_front=0.2, ext_rear=0.0,
                                                                      wheels=(w, None, w)),
              lambda o, e: o["x"] >= edge + 0.25, 20.0),
        Stage("lower the middle", lambda o, e: Targets(bend=moving("bend_angle", math.radians(85), 0.12, rig)(o, e),
                                                        ext_front=0.2, ext_rear=0.0, wheels=(None, None, 0.0)),
              lambda o, e: loaded(o, 1), 15.0),
    ] + rear_off_stages(rig, edge)
    stages = head + (rear_up_first + front_down if rear_first else front_down + rear_up) + tail
    guards = {"carry the middle over": front_on_top, "set the middle down": front_on_top}
    guards.update({stage.name: front_on_top for stage in rear_up_first})
    guards.update(dict.fromkeys(("front over the drop's edge", "lower the front", "retract the rear", "rear to the wall",
                                 "lift the rear", "carry the rear over", "set the rear down"), middle_on_top))
    return [replace(stage, guard=guards[stage.name]) if stage.name in guards else stage for stage in stages]


def step_then_ditch_stages(rig: Rig, wall: float, height: float, ditch: float, width: float) -> list[Stage]:
    """A step of `height` at `wall` and a ditch `width` wide at `ditch` on its top, closer than the
    sequences one after the other need: step_then_drop_stages's first half with the front wheels
    stopped at the ditch's near edge; with the rear still below, the front held level and extended
    across the ditch as far as the lever rule lets it, set down on the far side; the rear lifted
    onto the top as there, the middle wheels held while it stands on them; then ditch_stages's
    second half (the middle carried over hanging, then the rear), the rear retracted throughout."""
    r, w = rig.r, CRUISE / rig.r
    far = ditch + width
    corner = r * math.sin(math.atan(rig.friction))
    drop = {stage.name: stage for stage in step_then_drop_stages(rig, wall, height, ditch, 0.0)}
    held = lambda o, e: e["bend_angle"]  # noqa: E731
    near_side = lambda o: "the middle wheels ran into the ditch" if o["x"] > ditch + corner else None  # noqa: E731
    on_top = lambda o: ("the rear wheels left the top" if not wall < o["x_rear"] < ditch + corner  # noqa: E731
                        else None)
    lever = drop["lower the front"].targets   # its ext_front: the lever rule

    def across(o, e):
        return Targets(bend=-o["pitch"], ext_front=lever(o, e).ext_front, ext_rear=0.2, wheels=(None, 0.0, 0.0))
    names = [stage.name for stage in step_then_drop_stages(rig, wall, height, ditch, 0.0)]
    head = [drop[n] for n in names[:names.index("set the middle down") + 1]]
    rear_up = [replace(drop[n], guard=near_side) for n in
               ("retract the rear", "rear to the wall", "lift the rear", "carry the rear over", "set the rear down")]
    # the front on the far side stands no lower than the middle: nothing stops the vehicle rolling
    # back while it stands on the middle wheels, so those are held while the rear is lifted
    lift = rear_up[2]
    rear_up[2] = replace(lift, targets=lambda o, e, t=lift.targets: replace(t(o, e), wheels=(0.0, 0.0, None)))
    return head + [
        Stage("middle to the ditch's edge", lambda o, e: Targets(bend=-o["pitch"], ext_front=0.0, ext_rear=0.2,
                                                                  wheels=(None, w, w)),
              lambda o, e: o["x"] >= ditch - 0.08 or o["x_rear"] >= wall - r - 0.05, 20.0, near_side),
        Stage("front across the ditch", across, lambda o, e: o["x_front"] >= far + 0.01, 10.0, near_side),
        Stage("set the front down beyond", lambda o, e: Targets(bend=moving("bend_angle", math.radians(-85), 0.1, rig)(o, e),
                                                                 ext_front=e["ext_front"], ext_rear=0.2,
                                                                 wheels=(0.0, 0.0, 0.0)),
              lambda o, e: loaded(o, 0), 10.0, near_side),
    ] + rear_up + [
        # (the rear is not pushed out here: on the top just past the wall it would leave it backwards)
        Stage("carry the middle over the ditch", lambda o, e: Targets(bend=held(o, e), ext_front=e["ext_front"],
                                                                       ext_rear=0.0, wheels=(w, None, w)),
              lambda o, e: o["x"] >= far + 0.1, 20.0, on_top),
        Stage("retract the rear", lambda o, e: Targets(bend=held(o, e), ext_front=e["ext_front"], ext_rear=0.0,
                                                        wheels=(0.0, 0.0, None)),
              lambda o, e: o["ext_rear"] < 0.02, 10.0),
        Stage("carry the rear over the ditch", lambda o, e: Targets(bend=held(o, e), ext_front=e["ext_front"],
                                                                     ext_rear=0.0, wheels=(w, w, None)),
              lambda o, e: o["x_rear"] >= far + 0.1, 20.0),
        Stage("level out", lambda o, e: Targets(bend=moving("bend_angle", 0.0, 0.3, rig)(o, e), ext_front=0.0,
                                                 ext_rear=0.0, wheels=(0.0, 0.0, 0.0)),
              lambda o, e: abs(o["bend_angle"]) < 0.03 and all(loaded(o, a) for a in range(3))
              and o["ext_front"] < 0.02, 15.0),
    ]


def two_steps_stages(rig: Rig, wall: float, height: float, wall2: float, height2: float) -> list[Stage]:
    """Two steps closer than the sequences one after the other need, overlapped: the first step's
    front and middle as step_then_drop_stages (the front wheels stopped at the second wall); with
    the rear still below, the front raised, extended by the lever rule and set down on the second
    step; the rear lifted onto the first step (the middle wheels held); then climb_stages's second
    half on the second step."""
    r, w = rig.r, CRUISE / rig.r
    first = step_then_drop_stages(rig, wall, height, wall2 - r - 0.01, 0.0)
    drop = {stage.name: stage for stage in first}
    names = [stage.name for stage in first]
    head = [drop[n] for n in names[:names.index("set the middle down") + 1]]
    lever = drop["lower the front"].targets
    lift = math.asin(min(0.97, (height2 + 0.10) / 0.6))    # absolute angles of the front
    reach = math.asin(min(0.97, (height2 + 0.06) / 0.8))
    nose = rig.vehicle["module_length"] / 2 + 0.01
    body_reach = rig.vehicle["module_length"] / 2 + 0.04
    clear_of_wall2 = lambda o: ("the middle's nose at the second wall" if o["x"] > wall2 - nose  # noqa: E731
                                else None)
    over = lambda o: "the front wheels short of the second step" if o["x_front"] < wall2 + r else None  # noqa: E731

    def raised(o, e, angle):
        return Targets(bend=angle - o["pitch"], ext_front=lever(o, e).ext_front, ext_rear=0.2, wheels=(None, 0.0, 0.0))
    rear_up = [replace(drop[n], guard=clear_of_wall2) for n in
               ("retract the rear", "rear to the wall", "lift the rear", "carry the rear over", "set the rear down")]
    hold = rear_up[2]
    rear_up[2] = replace(hold, targets=lambda o, e, t=hold.targets: replace(t(o, e), wheels=(0.0, 0.0, None)))
    second = climb_stages(rig, wall2, height2, base=height)
    # climb_stages keeps the rear pushed out until the middle is up: on the first step just past
    # its wall that would push the rear off it backwards
    pushed_out = ("lift the middle", "carry the middle over", "set the middle down")
    on_first = lambda o: "the rear wheels left the first step" if o["x_rear"] < wall else None  # noqa: E731
    return head + [
        Stage("raise the front over the second step", lambda o, e: Targets(
            bend=ramp_to(e["bend_angle"], lift - o["pitch"], 0.6, rig.plant.time - e["_start"]), ext_front=0.0,
            ext_rear=0.2, wheels=(0.0, 0.0, 0.0)),
              lambda o, e: o["pitch"] + o["bend_angle"] > lift - 0.06, 10.0),
        Stage("extend the front over it", lambda o, e: raised(o, e, lift),
              lambda o, e: o["ext_front"] > min(0.18, lever(o, e).ext_front - 0.01), 10.0),
        Stage("reach over the second step", lambda o, e: replace(
            raised(o, e, ramp_to(lift, reach, 0.3, rig.plant.time - e["_start"])), wheels=(None, w, w)),
              lambda o, e: o["x_front"] >= wall2 + r + 0.15 or (o["x"] >= wall2 - body_reach
                                                                and o["x_front"] >= wall2 + r + 0.03)
              or o["x_rear"] >= wall - r - 0.05, 20.0, clear_of_wall2),
        Stage("set the front down on the second step", lambda o, e: Targets(
            bend=moving("bend_angle", math.radians(-85), 0.15, rig)(o, e), ext_front=e["ext_front"], ext_rear=0.2,
            wheels=(0.0, 0.0, 0.0)),
              lambda o, e: loaded(o, 0), 10.0, over),
    ] + rear_up + [replace(stage, guard=on_first, targets=lambda o, e, t=stage.targets: replace(t(o, e), ext_rear=0.0))
                   if stage.name in pushed_out else stage for stage in second[5:]]


def trial(obstacles: list[dict], stages_of: Callable[[Rig], list[Stage]], friction: float) -> Outcome:
    last = obstacles[-1]
    rig = Rig(obstacles, friction, goal_x=obstacle_end(last) + 3.0)
    return rig.run(stages_of(rig))


def ramp(x: float, angle_deg: float, length: float) -> dict:
    return {"type": "ramp", "x": x, "length": length, "rise": round(length * math.tan(math.radians(angle_deg)), 4)}


def cases(friction: float) -> list[tuple[str, str, list[dict], Callable[[Rig], list[Stage]]]]:
    """(group, label, obstacles, stages) of every maneuver of the study."""
    X = 2.5
    found = []
    found.append(("step", "step 0.10 m, rolled over (all six wheels driven)", [{"type": "step", "x": X, "height": 0.1}],
                  lambda rig: roll_through_stages(rig, X)))
    for h in (0.05, 0.10, 0.25, 0.40, 0.50, 0.56, 0.60, 0.65, 0.70):
        found.append(("step", f"step {h:.2f} m", [{"type": "step", "x": X, "height": h}],
                      lambda rig, h=h: climb_stages(rig, X, h)))
    for d in (0.25, 0.40, 0.50, 0.56, 0.60, 0.70):
        found.append(("descent", f"drop {d:.2f} m", [{"type": "descent", "x": X, "depth": d}],
                      lambda rig, d=d: descent_stages(rig, X, d)))
    for width in (0.3, 0.5, 0.7, 0.75, 0.8, 0.9):
        found.append(("ditch", f"ditch {width:.2f} m x 0.60 m", [{"type": "ditch", "x": X, "depth": 0.6, "width": width}],
                      lambda rig, width=width: ditch_stages(rig, X, width)))
    for width, depth in ((1.2, 0.3), (1.8, 0.3), (2.0, 0.4), (2.0, 0.56)):
        found.append(("trench", f"trench {width:.1f} m x {depth:.2f} m, down then up",
                      [{"type": "descent", "x": X, "depth": depth}, {"type": "step", "x": X + width, "height": depth}],
                      lambda rig, width=width, depth=depth: descent_stages(rig, X, depth)
                      + climb_stages(rig, X + width, depth, base=-depth)))
    for angle in (10.0, 15.0, 20.0):
        for sign, way in ((1, "up"), (-1, "down")):
            drift: dict = {}
            found.append(("ramp", f"ramp {way} {angle:.0f} deg, then held 10 s on it",
                          [ramp(X, sign * angle, 3.0)],
                          lambda rig, drift=drift: [drive(rig, lambda o: o["x_rear"] >= X + 0.3, "onto the ramp",
                                                          ext_rear=0.0, bend=None),
                                                    hold_stage(rig, 10.0, drift)]))
            HOLD_DRIFT[found[-1][1]] = drift
    for angle, h in ((10.0, 0.25), (15.0, 0.25), (10.0, 0.40)):
        half = 1.5
        rise = round(half * math.tan(math.radians(angle)), 4)
        found.append(("step on ramp", f"step {h:.2f} m half way up a {angle:.0f} deg ramp",
                      [ramp(X, angle, half), {"type": "step", "x": X + half, "height": h}, ramp(X + half, angle, half)],
                      lambda rig, h=h, rise=rise: climb_stages(rig, X + half, h, base=rise)))
    found.append(("step on ramp", "step 0.25 m 1 m past the top of a 10 deg ramp",
                  [ramp(X, 10.0, 1.5), {"type": "step", "x": X + 2.5, "height": 0.25}],
                  lambda rig: climb_stages(rig, X + 2.5, 0.25, base=round(1.5 * math.tan(math.radians(10)), 4))))
    for gap in (0.3, 0.8, 1.5):
        found.append(("spacing", f"two 0.20 m steps {gap} m apart",
                      [{"type": "step", "x": X, "height": 0.2}, {"type": "step", "x": X + gap, "height": 0.2}],
                      lambda rig, gap=gap: climb_stages(rig, X, 0.2) + climb_stages(rig, X + gap, 0.2, base=0.2)))
    found.append(("spacing", "ditch 0.50 m, drop 0.35 m 1.2 m later",
                  [{"type": "ditch", "x": X, "depth": 0.6, "width": 0.5}, {"type": "descent", "x": X + 1.7, "depth": 0.35}],
                  lambda rig: ditch_stages(rig, X, 0.5) + descent_stages(rig, X + 1.7, 0.35)))
    for h, gap in OVERLAP_CASES:
        found.append(("overlap", f"step {h:.2f} m, drop {h:.2f} m {gap} m past its top edge, overlapped",
                      [{"type": "step", "x": X, "height": h}, {"type": "descent", "x": X + gap, "depth": h}],
                      lambda rig, h=h, gap=gap: step_then_drop_stages(rig, X, h, X + gap, h)))
    for h, gap in REAR_FIRST_CASES:
        found.append(("overlap", f"step {h:.2f} m, drop {h:.2f} m {gap} m past its top edge, rear up first",
                      [{"type": "step", "x": X, "height": h}, {"type": "descent", "x": X + gap, "depth": h}],
                      lambda rig, h=h, gap=gap: step_then_drop_stages(rig, X, h, X + gap, h, rear_first=True)))
    for h, gap, width in DITCH_CASES:
        found.append(("overlap", f"step {h:.2f} m, ditch {width} m x 0.5 m {gap} m past its top edge, overlapped",
                      [{"type": "step", "x": X, "height": h}, {"type": "ditch", "x": X + gap, "depth": 0.5, "width": width}],
                      lambda rig, h=h, gap=gap, width=width: step_then_ditch_stages(rig, X, h, X + gap, width)))
    for h, gap in TWO_STEP_CASES:
        found.append(("overlap", f"steps {h:.2f} m and 0.20 m, {gap} m apart, overlapped",
                      [{"type": "step", "x": X, "height": h}, {"type": "step", "x": X + gap, "height": 0.2}],
                      lambda rig, h=h, gap=gap: two_steps_stages(rig, X, h, X + gap, 0.2)))
    for h, gap in TWO_STEP_SEQUENTIAL_CASES:
        found.append(("overlap", f"steps {h:.2f} m and 0.20 m, {gap} m apart, one after the other",
                      [{"type": "step", "x": X, "height": h}, {"type": "step", "x": X + gap, "height": 0.2}],
                      lambda rig, h=h, gap=gap: climb_stages(rig, X, h) + climb_stages(rig, X + gap, 0.2, base=h)))
    for h, gap in SEQUENTIAL_CASES:
        found.append(("overlap", f"step {h:.2f} m, drop {h:.2f} m {gap} m past its top edge, one after the other",
                      [{"type": "step", "x": X, "height": h}, {"type": "descent", "x": X + gap, "depth": h}],
                      lambda rig, h=h, gap=gap: climb_stages(rig, X, h) + descent_stages(rig, X + gap, h)))
    return found


HOLD_DRIFT: dict[str, dict] = {}
REAR_FIRST_CASES = [(0.25, 1.1), (0.25, 1.2), (0.25, 1.3), (0.25, 1.5), (0.40, 0.9), (0.40, 1.1), (0.40, 1.3)]
DITCH_CASES = [(0.25, 0.6, 0.4), (0.25, 0.65, 0.4), (0.25, 0.8, 0.4), (0.25, 0.65, 0.5), (0.25, 0.7, 0.5), (0.25, 0.8, 0.5)]
TWO_STEP_CASES = [(0.25, 0.8), (0.25, 0.9), (0.25, 0.95), (0.25, 1.0), (0.25, 1.1), (0.25, 1.2)]
TWO_STEP_SEQUENTIAL_CASES = [(0.25, 1.2), (0.25, 1.5), (0.25, 1.8)]
SEQUENTIAL_CASES = [(0.25, 1.0), (0.25, 1.2), (0.25, 1.5)]
OVERLAP_CASES = [(0.25, 0.5), (0.25, 0.6), (0.25, 0.65), (0.25, 0.7), (0.25, 0.8), (0.25, 1.0), (0.25, 1.1), (0.25, 1.2),
                 (0.40, 0.7), (0.40, 0.8), (0.40, 0.9)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--friction", type=float, default=0.3)
    parser.add_argument("--only", help="comma-separated groups: step, descent, ditch, trench, ramp, step on ramp, "
                                       "spacing, overlap")
    parser.add_argument("--match", help="only the cases whose label contains this")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    global VERBOSE
    VERBOSE = args.verbose
    groups = set(args.only.split(",")) if args.only else None
    print(f"friction {args.friction}; pitch and the margin to the static tipping angle (less "
          f"{math.degrees(TIPPING_MARGIN):.0f} deg) in deg")
    print(f"{'group':<13} {'case':<46} {'result':<34} {'time':>6} {'pitch':>6} {'margin':>6} {'bend N m':>8}")
    for group, label, obstacles, stages_of in cases(args.friction):
        if (groups and group not in groups) or (args.match and args.match not in label):
            continue
        outcome = trial(obstacles, stages_of, args.friction)
        result = "crossed" if outcome.crossed else f"failed: {outcome.failed_stage}"
        if label in HOLD_DRIFT and outcome.crossed:
            result = f"held, moved {100 * HOLD_DRIFT[label]['m']:.1f} cm in 10 s"
        print(f"{group:<13} {label:<46} {result:<34} {outcome.time:6.1f} {math.degrees(outcome.max_pitch):6.1f} "
              f"{math.degrees(outcome.tipping_margin):6.1f} {outcome.peak_bend_torque:8.0f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
