"""The situational controller of the paper: estimates (1)-(2), mode selection (Fig. 3), the stages
of each mode (Fig. 5, pos 1-11; controller/modes/), the speed correction (3) and the PID
regulators, at the period it declares (settings: 0.01 s, the paper's 100 Hz).

Every stage ends from sensor signals only: rangefinders, inclinometers, joint sensors and the
wheel odometry (the middle axle's travel integrated from a wheel pair's speed). A stage that has
not ended after stage_timeout seconds ends in the emergency stop. The `stage` diagnostic counts
from 0 within each mode (the stage lists in controller/modes/)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from .drives import Drives, Task, wheel_group_speed
from .estimates import diagnostics, estimates
from .heading import HeadingHold
from .modes import STAGES
from .modes.selection import Selection, select
from .settings import Settings, Vehicle
from .stage import EMERGENCY, EMERGENCY_STOP, NOMINAL, Context, NextStage, Sensors, Switch

# How far a step's time may differ from the period (the masters add steps in floating point).
PERIOD_TOLERANCE = 1e-9


class PeriodError(ValueError):
    """The controller was stepped at another period than the one it declares."""


@dataclass
class State:
    """Everything the controller carries from one period to the next (besides its drives)."""
    mode: int = NOMINAL
    stage: int = 0
    stage_start: float = 0.0
    memory: Any = None                 # the current stage's memory, made on its first period
    memory_made: bool = False
    start: dict[str, float] | None = None   # the sensors of the current stage's first period
    stalls: dict[str, float] = field(default_factory=dict)
    obstacle: Any = None               # what the estimates found, for the current mode
    selection: Selection = field(default_factory=Selection)
    middle_x: float = 0.0              # odometry: the middle axle's travel [m]
    odometry: str = "middle"           # the wheel pair it is measured from (the last stage's)
    previous: dict[str, float] | None = None
    time: float | None = None


class Controller:
    def __init__(self, settings: Settings):
        self.settings = settings
        self.period = settings.period       # the controller's declared period [s]
        self.drives = Drives(settings)
        self.heading = HeadingHold(settings)
        self.state = State()

    # -- the control step --------------------------------------------------------------------
    def step(self, t: float, sensors: Sensors) -> dict[str, float]:
        """One control period at time t [s] on the sensors sampled then. Raises PeriodError
        unless t is one period after the previous step's."""
        st = self.state
        if st.time is not None and abs(t - st.time - self.period) > PERIOD_TOLERANCE:
            raise PeriodError(f"the controller runs at a period of {self.period} s, but was stepped after "
                              f"{t - st.time:.6g} s (at t = {t:.6g} s)")
        st.time = t
        found = estimates(self.settings.vehicle, sensors)          # step 1: H and L, formulas (1), (2)
        if st.previous is not None:
            st.middle_x += middle_axle_travel(self.settings.vehicle, self.period, st.odometry, st.previous, sensors)
        switch = select(self.settings, st.selection, st.mode, t - st.stage_start, st.middle_x, sensors,
                        found)                                     # step 2
        if st.mode != EMERGENCY_STOP and self.heading.lost:        # turned beyond what the hold corrects
            switch = EMERGENCY
        if switch is not None:
            self.enter(switch, t)
        task = self.stage_task(t, sensors)                         # step 3
        turn = self.heading.step(st.mode, sensors)                 # the heading hold's skid steering
        commands = self.drives.step(task, sensors, turn)           # steps 4-6: (3), errors, PID
        st.previous = dict(sensors)
        return {**commands, **diagnostics(st.mode, st.stage, found)}

    @property
    def mode(self) -> int:
        return self.state.mode

    # -- modes and stages --------------------------------------------------------------------
    def enter(self, switch: Switch, t: float) -> None:
        st = self.state
        st.mode, st.stage, st.obstacle = switch.mode, 0, switch.obstacle
        self.begin_stage(t)
        st.selection.reset()

    def begin_stage(self, t: float) -> None:
        st = self.state
        st.stage_start, st.memory, st.memory_made, st.stalls, st.start = t, None, False, {}, None

    def stage_task(self, t: float, sensors: Sensors) -> Task:
        """Run the current stage; a switch to another mode runs that mode's first stage at once."""
        st = self.state
        for _ in range(len(STAGES)):   # each switch enters another mode: a bounded chain
            stage = STAGES[st.mode][st.stage]
            context = Context(self.settings, t, st.middle_x, st.obstacle, st.memory, st.stalls,
                              st.selection.edge_seen_x, st.start)
            if not st.memory_made:
                st.memory, st.memory_made, st.start = stage.memory(context, sensors), True, dict(sensors)
                context.memory, context.start = st.memory, st.start
            task, next_ = stage.run(context, sensors)
            if isinstance(next_, Switch):
                self.enter(next_, t)
                continue
            st.odometry = stage.odometry
            if isinstance(next_, NextStage):
                if st.stage + 1 < len(STAGES[st.mode]):
                    st.stage += 1
                    self.begin_stage(t)
                else:          # the last stage of an obstacle mode: back to nominal (Fig. 3)
                    self.enter(Switch(NOMINAL), t)
            return task
        raise RuntimeError(f"mode switches without end at t = {t} s")


def middle_axle_travel(v: Vehicle, period: float, group: str, previous: Sensors, sensors: Sensors) -> float:
    """The middle axle's travel over one period from one wheel pair that rolls on the ground (the
    stage says which): a wheel's speed is relative to its module, so the module's pitch change is
    taken off; from the rear or front pair the axle spacing's horizontal change is added."""
    r, prev = v.wheel_radius, previous
    rolled = 0.5 * (wheel_group_speed(sensors, group) + wheel_group_speed(prev, group)) * period
    if group == "front":
        pitch, spacing = "incl_front_pitch", "ext_front"
    else:
        pitch, spacing = "incl_rear_pitch", "ext_rear"
    travel = r * (rolled - (sensors[pitch] - prev[pitch]))

    def reach(s: Sensors) -> float:
        return (v.axle_spacing + s[spacing]) * math.cos(s[pitch])
    if group == "rear":
        travel += reach(sensors) - reach(prev)
    elif group == "front":
        travel -= reach(sensors) - reach(prev)
    return travel
