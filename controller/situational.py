"""The situational controller of the paper: estimates (1)-(2), mode selection (Fig. 3), the stages
of each mode (Fig. 5, pos 1-11), the speed correction (3) and the PID regulators, at 100 Hz.

Every stage ends from sensor signals only: rangefinders, inclinometers, joint sensors and the
wheel odometry (the middle axle's travel integrated from a wheel pair's speed). A stage that has
not ended after stage_timeout seconds ends in the emergency stop.

The `stage` diagnostic counts from 0 within each mode:
  step climb    0 rear extended (counterweight), 1 front raised until the top is seen (pos 2),
                2 front extended, 3 approach, 4 front set down, middle lifted (pos 3),
                5 middle over the edge (pos 4), 6 rear pulled up (pos 5)
  step descent  0 counterweight, 1 to the edge (pos 6), 2 front lowered, 3 over the edge (pos 7),
                4 middle lowered on the soft bend (pos 8), 5 rear down
  ditch         0 counterweight, 1 to the edge, 2 front extended across (pos 9),
                3 middle across (pos 10), 4 rear retracted, 5 rear across (pos 11)
  emergency     0 halt, 1 bend straightened, 2 modules retracted (final)"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from interface.signals import DIAGNOSTIC_NAMES, MODES

from .drives import Drives, Task, wheel_group_speed
from .estimates import Estimate, estimate
from .settings import Settings

NOMINAL, STEP_CLIMB, STEP_DESCENT, DITCH_CROSSING, EMERGENCY_STOP = (
    MODES.index(name) for name in ("nominal", "step_climb", "step_descent", "ditch_crossing", "emergency_stop"))
BRAKED = 0.0  # a wheel speed task of zero: the wheel regulator holds the wheel


class Controller:
    def __init__(self, settings: Settings):
        self.s = settings
        self.v = settings.vehicle
        self.drives = Drives(settings)
        self.mode, self.stage = NOMINAL, 0
        self.stage_start = 0.0
        self.stage_memory: dict[str, float] = {}     # what a stage measured or decided on entry
        self.obstacle: dict[str, float] = {}         # what the estimates found, odometry frame [m]
        self.candidate, self.candidate_count = NOMINAL, 0
        self.middle_x = 0.0                          # odometry: middle axle travel [m]
        self.previous: Mapping[str, float] | None = None
        self.last_ground_x2: float | None = None     # where rangefinder 2 last saw level ground
        self.odometry = "middle"
        self.stall_since: dict[str, float] = {}
        self.gap_seen = False
        self.stages: dict[int, tuple[Callable[[float, Mapping[str, float]], tuple[Task, bool]], ...]] = {
            NOMINAL: (self.nominal,),
            STEP_CLIMB: (self.climb_counterweight, self.climb_lift_front, self.climb_extend_front,
                         self.climb_approach, self.climb_land_front, self.climb_middle_over_edge,
                         self.climb_pull_up_rear),
            STEP_DESCENT: (self.descent_counterweight, self.descent_to_edge, self.descent_lower_front,
                           self.descent_over_edge, self.descent_lower_middle, self.descent_rear_down),
            DITCH_CROSSING: (self.ditch_counterweight, self.ditch_to_edge, self.ditch_extend_front,
                             self.ditch_middle_across, self.ditch_pull_in_rear, self.ditch_rear_across),
            EMERGENCY_STOP: (self.emergency_halt, self.emergency_straighten, self.emergency_retract),
        }

    # -- the control step --------------------------------------------------------------------
    def step(self, t: float, sensors: Mapping[str, float]) -> dict[str, float]:
        estimates = self.estimates(sensors)                      # step 1: H and L, formulas (1), (2)
        self.update_odometry(sensors)
        self.select_mode(t, sensors, estimates)                  # step 2
        task = self.stage_task(t, sensors)                       # step 3
        commands = self.drives.step(task, sensors)               # steps 4-6: (3), errors, PID
        self.previous = dict(sensors)
        diagnostics = {"mode": self.mode, "stage": self.stage}
        for i, e in enumerate(estimates, 1):
            diagnostics[f"H_{i}"], diagnostics[f"L_{i}"] = e.H, e.L
        return {**commands, **{name: diagnostics[name] for name in DIAGNOSTIC_NAMES}}

    # -- step 1: estimates -------------------------------------------------------------------
    def estimates(self, sensors: Mapping[str, float]) -> tuple[Estimate, Estimate, Estimate]:
        """The estimates the mode is selected from. The paper's alpha for the front beams is the
        front module's inclination relative to the rear one (the bend angle), which holds for a
        level rear module; with the front inclinometer's pitch as alpha they stay heights in the
        world's vertical when the vehicle is pitched (after a climb with the rear wheels still
        below, a bend-based H2 reads a false drop), and are the same on level ground. l runs from
        the middle axle. The rear beam's l runs from the rear axle, and its module is its own
        reference (alpha = 0)."""
        return self.world_estimate(sensors, 1), self.world_estimate(sensors, 2), self.rear_estimate(sensors)

    def front_estimate(self, sensors: Mapping[str, float], i: int, alpha: float) -> Estimate:
        finder = self.v.rangefinders[i - 1]
        l = self.v.axle_spacing + sensors["ext_front"] + finder.mount_x
        return estimate(self.v.wheel_radius, l, sensors[f"range_{i}"], alpha, finder.angle, self.v.range_max)

    def rear_estimate(self, sensors: Mapping[str, float]) -> Estimate:
        finder = self.v.rangefinders[2]
        return estimate(self.v.wheel_radius, finder.mount_x, sensors["range_3"], 0.0, finder.angle,
                        self.v.range_max)

    def rear_world_estimate(self, sensors: Mapping[str, float]) -> Estimate:
        """The rear beam in the world's vertical (alpha the rear module's measured pitch): H is
        the hit point's height above the rear wheels' lowest point."""
        finder = self.v.rangefinders[2]
        return estimate(self.v.wheel_radius, finder.mount_x, sensors["range_3"], sensors["incl_rear_pitch"],
                        finder.angle, self.v.range_max)

    def world_estimate(self, sensors: Mapping[str, float], i: int) -> Estimate:
        """A front beam in the world's vertical: alpha is the front module's measured pitch, so H
        is the hit point's height above the middle wheels' contact and x its distance ahead of
        the middle axle, however the vehicle is pitched."""
        return self.front_estimate(sensors, i, sensors["incl_front_pitch"])

    # -- odometry ----------------------------------------------------------------------------
    def update_odometry(self, sensors: Mapping[str, float]) -> None:
        """The middle axle's travel from one wheel pair that rolls on the ground (the stage says
        which): a wheel's speed is relative to its module, so the module's pitch change is taken
        off; from the rear or front pair the axle spacing's horizontal change is added."""
        if self.previous is None:
            return
        r, dt, prev = self.v.wheel_radius, self.s.period, self.previous
        group = self.odometry
        rolled = 0.5 * (wheel_group_speed(sensors, group) + wheel_group_speed(prev, group)) * dt
        if group == "front":
            pitch, spacing = "incl_front_pitch", "ext_front"
        else:
            pitch, spacing = "incl_rear_pitch", "ext_rear"
        travel = r * (rolled - (sensors[pitch] - prev[pitch]))

        def reach(s: Mapping[str, float]) -> float:
            return (self.v.axle_spacing + s[spacing]) * math.cos(s[pitch])
        if group == "rear":
            travel += reach(sensors) - reach(prev)
        elif group == "front":
            travel -= reach(sensors) - reach(prev)
        self.middle_x += travel

    # -- step 2: mode selection (Fig. 3) -----------------------------------------------------
    def select_mode(self, t: float, sensors: Mapping[str, float], estimates) -> None:
        th = self.s.thresholds
        if self.mode != EMERGENCY_STOP and max(abs(sensors["incl_front_roll"]),
                                               abs(sensors["incl_rear_roll"])) > th["roll_limit"]:
            self.enter(EMERGENCY_STOP, t)
            return
        if self.mode == EMERGENCY_STOP:
            return
        if self.mode != NOMINAL:
            if t - self.stage_start > self.s.stage_timeout:  # a stage that cannot finish: the safe state
                self.enter(EMERGENCY_STOP, t)
            return
        e1, e2, _ = estimates
        if e2.hit and abs(e2.H) <= th["ground"]:
            self.last_ground_x2 = self.middle_x + e2.x
        wanted = self.classify(e1, e2)
        self.candidate_count = self.candidate_count + 1 if wanted == self.candidate else 1
        self.candidate = wanted
        if wanted != NOMINAL and self.candidate_count >= self.s.confirm_samples:
            self.record_obstacle(wanted, e1, e2)
            self.enter(wanted, t)

    def classify(self, e1: Estimate, e2: Estimate) -> int:
        """Fig. 3 from nominal. The paper tells ditch from descent for depressions deeper than r;
        here any depression below -r/2 whose far wall rangefinder 1 sees within reach is a ditch:
        into a narrow one rangefinder 2 meets the far wall before the bottom (0.2 m wide, 0.34 m
        deep: H2 -0.19), and bridging is safe at any depth. Other depressions between -r and -r/2
        (the paper leaves them open) are driven as descents: a controlled descent is safe at any
        depth. The +-0.56 m limit bounds steps and descents; a ditch is bridged whatever its depth."""
        th = self.s.thresholds
        H2 = e2.H
        if H2 > th["step"]:
            return EMERGENCY_STOP if H2 > th["stop_height"] else STEP_CLIMB
        if H2 < th["depression"]:
            if e1.hit and e1.H - H2 > th["wall"] and self.ditch_width(e1) <= self.v.spacing_max:
                return DITCH_CROSSING
            return EMERGENCY_STOP if -H2 > th["stop_height"] else STEP_DESCENT
        return NOMINAL

    def ditch_width(self, e1: Estimate) -> float:
        """The far wall's distance (rangefinder 1) from the near edge (where rangefinder 2 last
        saw level ground): the paper's L1 test, taken from the edge rather than the sensor."""
        if self.last_ground_x2 is None:   # no level ground seen yet: the width is unknown
            return math.inf
        return self.middle_x + e1.x - self.last_ground_x2

    def record_obstacle(self, mode: int, e1: Estimate, e2: Estimate) -> None:
        edge = self.last_ground_x2 if self.last_ground_x2 is not None else self.middle_x + e2.x
        if mode == STEP_DESCENT:
            self.obstacle = {"edge_x": edge, "depth": -e2.H}
        elif mode == DITCH_CROSSING:
            self.obstacle = {"edge_x": edge, "far_x": self.middle_x + e1.x}
        else:  # rangefinder 2 is on the wall
            self.obstacle = {"wall_x": self.middle_x + e2.x}

    def enter(self, mode: int, t: float) -> None:
        self.mode, self.stage = mode, 0
        self.begin_stage(t)
        self.candidate, self.candidate_count = NOMINAL, 0

    def begin_stage(self, t: float) -> None:
        self.stage_start = t
        self.stage_memory = {}
        self.stall_since = {}
        self.gap_seen = False

    # -- step 3: the task of the current stage ---------------------------------------------------
    def stage_task(self, t: float, sensors: Mapping[str, float]) -> Task:
        stages = self.stages[self.mode]
        task, done = stages[self.stage](t, sensors)
        if done:
            if self.stage + 1 < len(stages):
                self.stage += 1
                self.begin_stage(t)
            elif self.mode != EMERGENCY_STOP:   # the last stage of an obstacle mode: back to nominal
                self.enter(NOMINAL, t)
        return task

    # helpers of the stages
    def first_call(self) -> bool:
        if "entered" in self.stage_memory:
            return False
        self.stage_memory["entered"] = 1.0
        return True

    def settled(self, name: str, t: float, error: float, rate: float, tolerance: float) -> bool:
        """A drive has reached its goal, or has stopped short of it (a hard stop or the terrain)
        for longer than the stall time."""
        if abs(error) <= tolerance:
            return True
        if abs(rate) > self.s.tolerances["stall_rate"]:
            self.stall_since.pop(name, None)
            return False
        since = self.stall_since.setdefault(name, t)
        return t - since >= self.s.tolerances["stall_time"]

    def extension_settled(self, side: str, goal: float, t: float, sensors: Mapping[str, float]) -> bool:
        return self.settled(f"ext_{side}", t, sensors[f"ext_{side}"] - goal, sensors[f"ext_{side}_rate"],
                            self.s.tolerances["extension"])

    def bend_settled(self, goal: float, t: float, sensors: Mapping[str, float]) -> bool:
        return self.settled("bend", t, sensors["bend_angle"] - goal, sensors["bend_rate"],
                            self.s.tolerances["angle"])

    def front_length(self, sensors: Mapping[str, float]) -> float:
        return self.v.axle_spacing + sensors["ext_front"]

    def rear_length(self, sensors: Mapping[str, float]) -> float:
        return self.v.axle_spacing + sensors["ext_rear"]

    def counterweight(self, t: float, sensors: Mapping[str, float]) -> tuple[Task, bool]:
        """The rear module extends fully first: it is the counterweight of every maneuver
        (feasibility study). The wheels hold; formula (3) rolls the rear ones back with it; the
        front module is held level."""
        self.odometry = "middle"
        task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED}, bend=-sensors["incl_rear_pitch"],
                    bend_rate=self.s.speeds["lift_rate"], ext_rear=self.v.extension_max)
        return task, self.extension_settled("rear", self.v.extension_max, t, sensors)

    # -- nominal (Fig. 5 pos 1) ------------------------------------------------------------------
    def nominal(self, t: float, sensors: Mapping[str, float]) -> tuple[Task, bool]:
        """Modules retracted, bend joint, front and middle wheels passive; the rear wheels drive."""
        self.odometry = "middle"
        return Task(wheels={"rear": self.s.cruise_speed}), False

    # -- step climb (Fig. 5 pos 1-5) -------------------------------------------------------------
    def climb_counterweight(self, t, sensors):
        return self.counterweight(t, sensors)

    def climb_lift_front(self, t, sensors):
        """Pos 2: the front module rises until a beam passes the wall's top edge -- the sharp
        change of the readings: its hit point jumps from the wall onto the top surface. That
        gives the step height, and the bend angle that lifts the front wheels clear of it."""
        c, th = self.s.climb, self.s.thresholds
        m = self.stage_memory
        if self.first_call():
            m["height"] = 0.0
        wall = self.obstacle["wall_x"] - self.middle_x
        for i in (1, 2):
            e = self.world_estimate(sensors, i)
            if not e.hit:
                continue
            if e.x <= wall + c["wall_tolerance"]:
                m["height"] = max(m["height"], e.H)
            elif e.x >= wall + c["top_margin"] and "goal" not in m:
                m["height"] = max(m["height"], e.H)
                lift = min(1.0, (m["height"] + c["lift_clearance"]) / self.front_length(sensors))
                m["goal"] = math.asin(lift)   # the front module's pitch, in the world's vertical
        if m["height"] > th["stop_height"] or sensors["incl_rear_pitch"] > c["tip_pitch"]:
            self.enter(EMERGENCY_STOP, t)    # too high to climb, or the vehicle starts tipping back
            return self.emergency_halt(t, sensors)
        self.odometry = "middle"
        if "goal" in m and "bend" not in m:
            # Frozen once: a goal that kept following the middle module's pitch would, through the
            # bend's reaction, tilt the middle further (a runaway when the rear loses its support).
            m["bend"] = min(self.lift_bend(sensors, m["goal"]), c["lift_max"])
        bend = m.get("bend", c["lift_max"])
        task = Task(wheels={"middle": BRAKED, "rear": BRAKED}, bend=bend, bend_rate=self.s.speeds["lift_rate"],
                    ext_rear=self.v.extension_max)
        if sensors["bend_angle"] >= c["lift_max"] - self.s.tolerances["angle"] and "goal" not in m:
            self.enter(EMERGENCY_STOP, t)    # raised as far as allowed and the top is still not seen
            return self.emergency_halt(t, sensors)
        if "goal" in m and sensors["bend_angle"] >= bend - self.s.tolerances["angle"]:
            self.obstacle.update(height=m["height"], lift=m["bend"])
            return task, True
        return task, False

    def lift_bend(self, sensors, front_pitch: float) -> float:
        """The bend angle that gives the front module `front_pitch` in the world (the middle
        module need not be level: a climb can start at the bottom of a descent)."""
        return front_pitch - sensors["incl_rear_pitch"]

    def climb_extend_front(self, t, sensors):
        """Pos 2, continued: the raised front module extends (the front wheels reach further)."""
        self.odometry = "middle"
        task = Task(wheels={"middle": BRAKED, "rear": BRAKED}, bend=self.obstacle["lift"],
                    bend_rate=self.s.speeds["lift_rate"], ext_front=self.v.extension_max,
                    ext_rear=self.v.extension_max, front_anchor=False)
        return task, self.extension_settled("front", self.v.extension_max, t, sensors)

    def climb_approach(self, t, sensors):
        """Drive on with the front raised until the front wheels, set down, would land the
        landing margin beyond the edge."""
        o, c = self.obstacle, self.s.climb
        self.odometry = "middle"
        reach = self.front_length(sensors)
        landing = reach * math.cos(math.asin(min(1.0, o["height"] / reach)))
        creep = self.s.speeds["creep"]   # the middle wheels carry most of the weight now: they drive too
        task = Task(wheels={"middle": creep, "rear": creep}, bend=o["lift"],
                    bend_rate=self.s.speeds["lift_rate"], ext_front=self.v.extension_max,
                    ext_rear=self.v.extension_max)
        return task, self.middle_x + landing - o["wall_x"] >= c["landing_margin"]

    def climb_land_front(self, t, sensors):
        """Pos 3: the frame straightens; the front wheels land on the top and the bend, pressing
        them down, lifts the middle axle. The rear wheel task is raised by the bend's angular
        speed (paper). Ends when the front module lies level; if the middle module has not risen
        then, the front wheels missed the top: emergency stop. The rise counts from the middle
        module's pitch when the stage began: a climb out of a trench starts pitched down, its rear
        wheels still up on the near side."""
        o, c, tol = self.obstacle, self.s.climb, self.s.tolerances
        self.odometry = "rear"
        if self.first_call():
            self.stage_memory["start_pitch"] = sensors["incl_rear_pitch"]
        task = Task(wheels={"rear": BRAKED}, bend=self.v.bend_min, bend_rate=self.s.speeds["land_rate"],
                    ext_front=self.v.extension_max, ext_rear=self.v.extension_max,
                    rear_speedup=c["straighten_speedup"])
        if sensors["incl_front_pitch"] > c["front_level"]:
            return task, False
        risen = math.asin(min(1.0, o["height"] / self.rear_length(sensors)))
        if sensors["incl_rear_pitch"] - self.stage_memory["start_pitch"] < 0.5 * risen - tol["level"]:
            self.enter(EMERGENCY_STOP, t)
            return self.emergency_halt(t, sensors)
        return task, True

    def climb_middle_over_edge(self, t, sensors):
        """Pos 4: rear and front wheels drive, the bend keeps the front module level (so the middle
        wheels ride just above the top), until the middle axle is past the edge."""
        o, c = self.obstacle, self.s.climb
        self.odometry = "rear"
        bend = c["front_level"] - sensors["incl_rear_pitch"]
        task = Task(wheels={"front": self.s.speeds["creep"], "rear": self.s.speeds["creep"]}, bend=bend,
                    bend_rate=self.s.speeds["land_rate"], ext_front=self.v.extension_max,
                    ext_rear=self.v.extension_max)
        return task, self.middle_x >= o["wall_x"] + c["middle_past_edge"]

    def climb_pull_up_rear(self, t, sensors):
        """Pos 5: the rear module retracts while the bend turns the front slightly up: with the
        front wheels on the top, its reaction lifts the rear module, whose wheels clear the edge
        as the wheels drive on. The bend goal is bounded (front module at most rear_lift above the
        middle one) or the reaction would swing the rear up and over. Once rangefinder 3 sees the
        top just under the rear wheels, with the middle module level, the bend goes passive and the
        wheels settle. Ends with the middle module level, the rear module retracted and ground
        under the rear wheels (level alone is not enough: the reaction can hold the rear wheels in
        the air short of the wall)."""
        c, tol, th = self.s.climb, self.s.tolerances, self.s.thresholds
        self.odometry = "middle"
        creep = self.s.speeds["creep"]
        H3 = self.rear_world_estimate(sensors).H
        middle_level = sensors["incl_rear_pitch"] <= tol["level"]
        rear_over_top = middle_level and H3 >= -2 * th["ground"]
        bend = None if rear_over_top else c["rear_lift_pitch"] - max(sensors["incl_rear_pitch"], 0.0)
        task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=bend,
                    bend_rate=self.s.speeds["land_rate"], ext_front=self.v.extension_max, ext_rear=0.0,
                    front_anchor=False)
        # Level must mean the rear wheels are up: a small step (0.05 m) pitches the retracted
        # vehicle, rear wheels still below, less than the level tolerance, so the tolerance here is
        # at most a fraction of the pitch the measured step gives then (all six wheels keep driving
        # until then; in nominal the rear pair alone could not climb it at low friction).
        below = math.asin(min(1.0, self.obstacle["height"] / self.v.axle_spacing))
        level = min(tol["level"], c["rear_up_level_fraction"] * below)
        done = (abs(H3) <= th["ground"] and sensors["ext_rear"] <= tol["extension"]
                and abs(sensors["incl_rear_pitch"]) <= level)
        return task, done

    # -- step descent (Fig. 5 pos 6-8) -----------------------------------------------------------
    # The paper's literal sequence (both modules extended, bend passive) jams the front frame on
    # the step corner (feasibility study); this is the variant that works: rear extended, front
    # rigid and level to the edge, front lowered, over the edge, middle lowered on a soft bend.
    def descent_counterweight(self, t, sensors):
        if self.far_wall_seen(t, sensors):
            return self.ditch_counterweight(t, sensors)
        return self.counterweight(t, sensors)

    def descent_to_edge(self, t, sensors):
        """Pos 6: to the edge with the front module held rigid and level; the middle wheels
        (passive) measure the travel."""
        self.odometry = "middle"
        if self.far_wall_seen(t, sensors):
            return self.ditch_counterweight(t, sensors)
        task = Task(wheels={"rear": self.s.speeds["creep"]}, bend=0.0, bend_rate=self.s.speeds["lower_rate"],
                    ext_rear=self.v.extension_max)
        return task, self.middle_x >= self.obstacle["edge_x"] - self.s.descent["edge_gap"]

    def far_wall_seen(self, t, sensors) -> bool:
        """Fig. 3's far-wall test, kept running while the descent closes on the edge: rangefinder 1
        first meets the far wall of a wide or deep ditch near its bottom, too low to tell from the
        bottom; closer, its hit point climbs the wall. Once the test finds a ditch for
        confirm_samples samples (rangefinder 1 above rangefinder 2's bottom by the wall threshold,
        within the extended wheel spacing of the near edge), the ditch crossing takes over (True).
        The paper decides once; it is silent on this case."""
        e1, e2 = self.world_estimate(sensors, 1), self.world_estimate(sensors, 2)
        seen = self.classify(e1, e2) == DITCH_CROSSING
        count = self.stage_memory.get("wall_count", 0.0) + 1.0 if seen else 0.0
        self.stage_memory["wall_count"] = count
        if count < self.s.confirm_samples:
            return False
        edge_x = self.obstacle["edge_x"]
        self.enter(DITCH_CROSSING, t)
        self.obstacle = {"edge_x": edge_x, "far_x": self.middle_x + e1.x}
        return True

    def descent_front_extension(self) -> float:
        """Lowered steeply, the front module's nose (its body reaches half its length ahead of the
        axle) comes below its wheels and drags on the lower surface. The front extends (paper,
        pos 6) just enough to keep the lowering angle within that limit."""
        v, d = self.v, self.s.descent
        half_length, half_height = v.module_length / 2, v.module_height / 2
        steepest = (math.asin(min(1.0, v.wheel_radius / math.hypot(half_length, half_height)))
                    - math.atan2(half_height, half_length))
        reach = (self.obstacle["depth"] - d["front_clearance"]) / math.sin(steepest)
        return min(max(reach - v.axle_spacing, 0.0), v.extension_max)

    def descent_front_goal(self) -> float:
        """The bend that puts the front wheels just above the lower surface."""
        d = self.s.descent
        drop = (self.obstacle["depth"] - d["front_clearance"]) / (self.v.axle_spacing + self.descent_front_extension())
        return -math.asin(min(1.0, max(0.0, drop)))

    def descent_lower_front(self, t, sensors):
        """Pos 6-7: the front module extends and is lowered until its wheels are just above the
        lower surface."""
        self.odometry = "middle"
        goal, extension = self.descent_front_goal(), self.descent_front_extension()
        task = Task(wheels={"middle": BRAKED, "rear": BRAKED}, bend=goal, bend_rate=self.s.speeds["lower_rate"],
                    ext_front=extension, ext_rear=self.v.extension_max, front_anchor=False)
        extended = self.extension_settled("front", extension, t, sensors)
        return task, extended and self.bend_settled(goal, t, sensors)

    def descent_over_edge(self, t, sensors):
        """Pos 7: front and middle wheel drives switch on too; over the edge until the middle axle
        will land clear of the wall (beyond it by its wheel radius, the margin, and the rearward
        shift that lowering it brings)."""
        d, o = self.s.descent, self.obstacle
        self.odometry = "rear"
        creep = self.s.speeds["creep"]
        rear = self.rear_length(sensors)
        shift = rear * (1.0 - math.cos(math.asin(min(1.0, o["depth"] / rear))))
        task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=self.descent_front_goal(),
                    bend_rate=self.s.speeds["lower_rate"], ext_front=self.descent_front_extension(),
                    ext_rear=self.v.extension_max)
        past = o["edge_x"] + self.v.wheel_radius + d["middle_past_edge"] + shift
        return task, self.middle_x >= past

    def descent_lower_middle(self, t, sensors):
        """Pos 8: the bend regulator's gain drops tenfold and the bend opens, so the middle axle
        sinks smoothly onto the lower surface; the rear wheels hold, front and middle roll."""
        d, o, tol = self.s.descent, self.obstacle, self.s.tolerances
        self.odometry = "rear"
        pitch = math.asin(min(1.0, o["depth"] / self.rear_length(sensors)))
        task = Task(wheels={"rear": BRAKED}, bend=pitch + tol["level"], bend_rate=self.s.speeds["lower_rate"],
                    bend_gain=d["bend_gain_drop"], ext_front=self.descent_front_extension(),
                    ext_rear=self.v.extension_max)
        return task, sensors["incl_rear_pitch"] <= -pitch + tol["level"]

    def descent_rear_down(self, t, sensors):
        """Pos 8 to 1: the rear module retracts and the wheels drive on, the soft bend keeping the
        front level, until rangefinder 3 sees ground under the rear wheels, level and retracted."""
        d, tol, th = self.s.descent, self.s.tolerances, self.s.thresholds
        self.odometry = "middle"
        creep = self.s.speeds["creep"]
        task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=-sensors["incl_rear_pitch"],
                    bend_rate=self.s.speeds["lower_rate"], bend_gain=d["bend_gain_drop"],
                    ext_front=self.descent_front_extension(), ext_rear=0.0,
                    front_anchor=False)
        ground = abs(self.rear_estimate(sensors).H) <= th["ground"]
        level = abs(sensors["incl_rear_pitch"]) <= tol["level"]
        if self.rise_ahead(sensors):
            # A trench shorter than the vehicle: the front meets the far wall before the rear is
            # down. The paper's Fig. 3 would pass through nominal, but nominal retracts the modules
            # and drives the rear wheels alone: the climb takes over here, the rear still up on the
            # near side.
            self.enter(STEP_CLIMB, t)
            self.obstacle = {"wall_x": self.middle_x + self.world_estimate(sensors, 2).x}
            return self.climb_counterweight(t, sensors)
        return task, ground and level and sensors["ext_rear"] <= tol["extension"]

    def rise_ahead(self, sensors) -> bool:
        """Rangefinder 2, in the world's vertical, has seen a rise ahead of the front wheels for
        confirm_samples samples (the step threshold above the middle wheels' contact)."""
        e2 = self.world_estimate(sensors, 2)
        seen = e2.hit and e2.H > self.s.thresholds["step"]
        count = self.stage_memory.get("rise_count", 0.0) + 1.0 if seen else 0.0
        self.stage_memory["rise_count"] = count
        return count >= self.s.confirm_samples

    # -- ditch crossing (Fig. 5 pos 9-11) --------------------------------------------------------
    def ditch_counterweight(self, t, sensors):
        return self.counterweight(t, sensors)

    def ditch_to_edge(self, t, sensors):
        """To the near edge, the frame held straight."""
        self.odometry = "middle"
        task = Task(wheels={"rear": self.s.speeds["creep"]}, bend=0.0, bend_rate=self.s.speeds["lower_rate"],
                    ext_rear=self.v.extension_max)
        return task, self.middle_x >= self.obstacle["edge_x"] - self.s.ditch["edge_gap"]

    def ditch_front_goal(self) -> float:
        reach = self.obstacle["far_x"] + self.s.ditch["front_margin"] - self.middle_x - self.v.axle_spacing
        return min(max(reach, 0.0), self.v.extension_max)

    def ditch_extend_front(self, t, sensors):
        """Pos 9: the front module extends across the ditch, until the front-middle support
        distance spans it and the rangefinders see ground ahead of the front wheels."""
        th = self.s.thresholds
        self.odometry = "middle"
        if self.first_call():
            self.stage_memory["goal"] = self.ditch_front_goal()
        goal = self.stage_memory["goal"]
        task = Task(wheels={"middle": BRAKED, "rear": BRAKED, "front": BRAKED}, bend=0.0,
                    bend_rate=self.s.speeds["lower_rate"], ext_front=goal, ext_rear=self.v.extension_max,
                    front_anchor=False)
        ground_ahead = abs(self.world_estimate(sensors, 2).H) <= th["ground"]
        self.obstacle["front_extension"] = goal
        return task, self.extension_settled("front", goal, t, sensors) and ground_ahead

    def ditch_middle_across(self, t, sensors):
        """Pos 10: the frame drives hold, the rear (and front) wheels drive: the middle module
        moves across over the ditch, the weight shifting to the front."""
        o, dt = self.obstacle, self.s.ditch
        self.odometry = "rear"
        creep = self.s.speeds["creep"]
        task = Task(wheels={"front": creep, "rear": creep}, bend=0.0, bend_rate=self.s.speeds["lower_rate"],
                    ext_front=o["front_extension"], ext_rear=self.v.extension_max)
        return task, self.middle_x >= o["far_x"] + dt["middle_past_edge"]

    def ditch_pull_in_rear(self, t, sensors):
        """The rear module retracts (the front stays extended, longer than the rear, so the
        vehicle cannot tip back when the rear wheels hang)."""
        self.odometry = "middle"
        task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED}, bend=0.0,
                    bend_rate=self.s.speeds["lower_rate"], ext_front=self.obstacle["front_extension"], ext_rear=0.0)
        return task, self.extension_settled("rear", 0.0, t, sensors)

    def ditch_rear_across(self, t, sensors):
        """Pos 11: drive on until rangefinder 3 has seen the gap and then ground under the rear
        wheels."""
        th = self.s.thresholds
        self.odometry = "middle"
        creep = self.s.speeds["creep"]
        H3 = self.rear_estimate(sensors).H
        if H3 < th["depression"]:
            self.gap_seen = True
        task = Task(wheels={"front": creep, "middle": creep, "rear": creep}, bend=0.0,
                    bend_rate=self.s.speeds["lower_rate"], ext_front=self.obstacle["front_extension"], ext_rear=0.0)
        return task, self.gap_seen and abs(H3) <= th["ground"]

    # -- emergency stop ------------------------------------------------------------------------
    def emergency_halt(self, t, sensors):
        """Stop: every wheel held, the frame held where it is."""
        self.odometry = "middle"
        if self.first_call():
            self.stage_memory.update(bend=sensors["bend_angle"], front=sensors["ext_front"],
                                     rear=sensors["ext_rear"])
        m = self.stage_memory
        task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED}, bend=m["bend"],
                    bend_rate=self.s.speeds["land_rate"], ext_front=m["front"], ext_rear=m["rear"])
        still = max(abs(wheel_group_speed(sensors, g)) for g in ("front", "middle", "rear"))
        return task, still * self.v.wheel_radius < self.s.tolerances["still_speed"]

    def emergency_straighten(self, t, sensors):
        """Back to nominal configuration, the bend first (lowering a raised front before the
        counterweight comes in keeps the vehicle from tipping back)."""
        if self.first_call():
            self.stage_memory.update(front=sensors["ext_front"], rear=sensors["ext_rear"])
        m = self.stage_memory
        task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED}, bend=0.0,
                    bend_rate=self.s.speeds["land_rate"], ext_front=m["front"], ext_rear=m["rear"])
        return task, self.bend_settled(0.0, t, sensors)

    def emergency_retract(self, t, sensors):
        """Then the modules retract; the vehicle stays stopped (Fig. 3: no way out)."""
        task = Task(wheels={"front": BRAKED, "middle": BRAKED, "rear": BRAKED}, bend=0.0,
                    bend_rate=self.s.speeds["land_rate"])
        return task, False
