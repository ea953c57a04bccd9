"""Steps 3-6 of the paper's control step for the nine drives: the task turned into smooth
set points, the wheel speed correction of formula (3), the errors, the PID regulators."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from interface.signals import COMMAND_NAMES, SENSOR_NAMES

from .pid import PID, Ramp
from .settings import Settings

# Wheels 1, 2 front; 3, 4 middle; 5, 6 rear (interface/signals.py).
WHEEL_SPEEDS = tuple(name for name in SENSOR_NAMES if name.startswith("wheel_speed_"))
WHEEL_TORQUES = tuple(name for name in COMMAND_NAMES if name.startswith("wheel_torque_"))
GROUPS = ("front", "middle", "rear")
GROUP_WHEELS = {group: (2 * i, 2 * i + 1) for i, group in enumerate(GROUPS)}


def wheel_group_speed(sensors: Mapping[str, float], group: str) -> float:
    """Mean angular speed of a wheel pair [rad/s]."""
    left, right = GROUP_WHEELS[group]
    return 0.5 * (sensors[WHEEL_SPEEDS[left]] + sensors[WHEEL_SPEEDS[right]])


@dataclass
class Task:
    """What the task generator asks of the drives for one control period."""
    wheels: dict[str, float | None] = field(default_factory=dict)  # group -> ground speed [m/s]; None: passive
    bend: float | None = None          # bend angle goal [rad]; None: passive
    bend_rate: float = 0.0             # [rad/s] the goal is approached at this rate
    bend_gain: float = 1.0             # scale of the bend regulator's gains (the descent drops it tenfold)
    bend_load_kept: bool = False       # a change of bend_gain keeps the torque the integral holds (the load carried)
    bend_torque: float = 0.0           # [N m] fed forward on the bend regulator (a load known from the geometry)
    ext_front: float = 0.0             # extension goals [m]
    ext_rear: float = 0.0
    front_anchor: bool = True          # formula (3): the front wheels keep their speed while the front slides
    rear_speedup: float = 0.0          # pos 3: rear wheel task raised by this times |bend rate| [1]
    wheel_acceleration: float | None = None   # [m/s^2] ramp of the wheel speed tasks; None: speeds.acceleration
    extension_rate: float | None = None       # [m/s] ramp of the extension tasks; None: speeds.extension_rate
    front_carried: bool = False        # the front wheels are off the ground: the frame carries the front module
    rear_carried: bool = False         # the bend lifts the rear module (the front wheels on the ground ahead)
    rear_reaction_held: bool = False   # the front and middle wheels hold the middle module against the rear
                                       # extension drive's force (fed forward: their speed loops alone give way)
    wheels_from_measured: bool = False # when this turns on, the wheel speed tasks restart from the measured
                                       # speeds (a stop: the deceleration to zero is then fed forward)


def corrected_wheel_speeds(omega0: Mapping[str, float], v_front: float, v_rear: float, r: float,
                           front_anchor: bool = True) -> dict[str, float]:
    """Formula (3), omega = omega0 +- v / r_w, for each wheel pair. v_front, v_rear: extension rates
    (> 0 extending). Extending the rear module, the rear wheels roll back along it; extending the
    front one, the middle and rear wheels brake (paper) -- or, with the front wheels off the ground
    (front_anchor False), the front wheels roll forward with it instead."""
    if front_anchor:
        return {"front": omega0["front"],
                "middle": omega0["middle"] - v_front / r,
                "rear": omega0["rear"] - v_front / r - v_rear / r}
    return {"front": omega0["front"] + v_front / r,
            "middle": omega0["middle"],
            "rear": omega0["rear"] - v_rear / r}


class Drives:
    """The regulators of the six wheels, the bend joint and the two extensions."""

    def __init__(self, settings: Settings, sensors: Mapping[str, float] | None = None):
        s, v = settings, settings.vehicle
        self.settings = s
        self.wheel_pids = [PID(s.wheel_gains, v.wheel_torque_max, s.period) for _ in WHEEL_TORQUES]
        self.bend_pid = PID(s.bend_gains, v.bend_torque_max, s.period)
        self.ext_pids = {"front": PID(s.extension_gains, v.extension_force_max, s.period),
                         "rear": PID(s.extension_gains, v.extension_force_max, s.period)}
        self.speed_ramps = {group: Ramp(0.0, s.period) for group in GROUPS}
        self.bend_ramp = Ramp(0.0, s.period)
        self.ext_ramps = {"front": Ramp(0.0, s.period), "rear": Ramp(0.0, s.period)}
        self.bend_active = False
        self.bend_gain = 1.0           # the bend regulator's gain scale at the last period
        # the weights the drives carry, fed forward while a task says so [N, N m]; when one ends,
        # its last value goes into its regulator's integral, so that the drive's output does not
        # jump while the load is still there (an emergency stop with the front raised)
        self.carried = {"front": 0.0, "rear": 0.0}
        self.started = False
        self.wheels_from_measured = False

    def step(self, task: Task, sensors: Mapping[str, float], turn: float = 0.0) -> dict[str, float]:
        """The commands for one period; `turn` [rad/s] > 0 turns left by skid steering (the heading
        hold, controller/heading.py): every driven left wheel's speed task lowered by turn track / 2,
        every right one's raised."""
        s, v = self.settings, self.settings.vehicle
        r = v.wheel_radius
        if not self.started:  # set points start where the drives are
            self.bend_ramp.reset(sensors["bend_angle"])
            self.ext_ramps["front"].reset(sensors["ext_front"])
            self.ext_ramps["rear"].reset(sensors["ext_rear"])
            self.started = True
        commands: dict[str, float] = {}

        # The weights the frame carries, fed forward (the regulators alone took their integral's
        # time to pick them up, and lagged the climb's extension and lift by a second or two):
        # the front module's along its axis on the front extension, the rear module's about the
        # middle axle on the bend (the masses sit at the axles, as in the plant).
        weight = v.outer_mass * v.gravity
        front = self.feedforward("front", task.front_carried, weight * math.sin(sensors["incl_front_pitch"]),
                                 self.ext_pids["front"])
        rear = self.feedforward("rear", task.rear_carried and task.bend is not None,
                                weight * (v.axle_spacing + sensors["ext_rear"]) * math.cos(sensors["incl_rear_pitch"]),
                                self.bend_pid)
        ahead = {"front": front, "rear": 0.0}
        for side, goal in (("front", task.ext_front), ("rear", task.ext_rear)):
            ramp = self.ext_ramps[side]
            ramp.toward(min(max(goal, 0.0), v.extension_max), task.extension_rate or s.speeds["extension_rate"])
            position, rate = sensors[f"ext_{side}"], sensors[f"ext_{side}_rate"]
            force = self.ext_pids[side].step(ramp.value - position, ramp.rate - rate) + ahead[side]
            commands[f"force_ext_{side}"] = min(max(force, -v.extension_force_max), v.extension_force_max)

        # Bend: a position regulator, or passive (no torque).
        if task.bend is None:
            self.bend_active = False
            self.bend_pid.reset()
            self.bend_ramp.reset(sensors["bend_angle"])
            commands["torque_bend"] = 0.0
        else:
            if not self.bend_active:
                self.bend_ramp.reset(sensors["bend_angle"])
                self.bend_active = True
            # Raised, a gain would multiply the torque the integral holds: after the descent's
            # rear_down, at a tenth of the gain, the climb's counterweight began with 562 N m on
            # the bend, flung the front up and jacked the vehicle over its nose (98a3846b27a7).
            raised = task.bend_gain > self.bend_gain
            if (task.bend_load_kept or raised) and task.bend_gain != self.bend_gain and task.bend_gain > 0:
                self.bend_pid.integral *= self.bend_gain / task.bend_gain
            self.bend_gain = task.bend_gain
            goal = min(max(task.bend, v.bend_min), v.bend_max)
            self.bend_ramp.toward(goal, task.bend_rate)
            torque = self.bend_pid.step(self.bend_ramp.value - sensors["bend_angle"],
                                        self.bend_ramp.rate - sensors["bend_rate"], gain_scale=task.bend_gain)
            torque += rear + task.bend_torque
            commands["torque_bend"] = min(max(torque, -v.bend_torque_max), v.bend_torque_max)

        # Wheels: ground speed tasks ramped, corrected by formula (3) for the modules' sliding.
        omega0 = {}
        if task.wheels_from_measured and not self.wheels_from_measured:
            # each pair's own speed, without what formula (3) adds for the modules' sliding
            sliding = corrected_wheel_speeds(dict.fromkeys(GROUPS, 0.0), sensors["ext_front_rate"],
                                             sensors["ext_rear_rate"], r, task.front_anchor)
            for group in GROUPS:
                self.speed_ramps[group].reset((wheel_group_speed(sensors, group) - sliding[group]) * r)
        self.wheels_from_measured = task.wheels_from_measured
        for group in GROUPS:
            speed = task.wheels.get(group)
            ramp = self.speed_ramps[group]
            if speed is None:
                ramp.reset(wheel_group_speed(sensors, group) * r)
            else:
                ramp.toward(speed, task.wheel_acceleration or s.speeds["acceleration"])
            omega0[group] = ramp.value / r
        omega0["rear"] += task.rear_speedup * abs(sensors["bend_rate"])
        # (3) with the measured extension rates: the wheels follow what the modules really do.
        omega = corrected_wheel_speeds(omega0, sensors["ext_front_rate"], sensors["ext_rear_rate"], r,
                                       task.front_anchor)
        # The task's acceleration as a torque fed forward (outside the loop, so the margins hold):
        # the driven wheels share the vehicle's mass.
        driven = [group for group in GROUPS if task.wheels.get(group) is not None]
        share = v.wheel_inertia + v.mass / (2 * len(driven)) * r ** 2 if driven else 0.0
        # The rear extension drive pushes the middle module forward by its force (back when it pulls
        # the rear in); the four front and middle wheels hold it with the opposite traction.
        held = -commands["force_ext_rear"] * r / 4 if task.rear_reaction_held else 0.0
        steer = turn * v.track / 2 / r
        for group in GROUPS:
            for i, side in zip(GROUP_WHEELS[group], (-1.0, 1.0)):   # left, right
                pid = self.wheel_pids[i]
                if task.wheels.get(group) is None:
                    pid.reset()
                    commands[WHEEL_TORQUES[i]] = 0.0
                else:
                    ahead = share * self.speed_ramps[group].rate / r + (held if group != "rear" else 0.0)
                    torque = pid.step(omega[group] + side * steer - sensors[WHEEL_SPEEDS[i]]) + ahead
                    commands[WHEEL_TORQUES[i]] = min(max(torque, -v.wheel_torque_max), v.wheel_torque_max)
        return {name: commands[name] for name in COMMAND_NAMES}

    def feedforward(self, load: str, active: bool, value: float, pid: PID) -> float:
        """The carried load's feedforward this period: `value` while `active`; at its end, the
        last value is handed to `pid`'s integral."""
        if not active:
            if self.carried[load]:
                pid.take_over(self.carried[load])
            self.carried[load] = 0.0
            return 0.0
        self.carried[load] = value
        return value
