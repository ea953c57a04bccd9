"""Heading hold by skid steering (issue 11): the heading the vehicle starts with (the course runs
along +x) is held by a turn rate task, the left wheels' ground speed task lowered by
turn * track / 2 and the right ones' raised by as much (controller/drives.py), on top of the
speed tasks and formula (3)'s correction.

The heading is the yaw-rate gyro integrated, less its bias. The bias is the running mean of the
gyro against the wheel odometry's yaw rate (r (omega_right - omega_left) / track, the mean over
the three pairs) over the first bias_time, while the vehicle starts from rest and runs straight
with the hold not yet steering; then it is kept. It is not learnt on: a complementary filter
that kept learning from the odometry was tried and took the wheels' skid for bias -- the
vehicle turns at about a sixteenth of the turn its wheel speeds say (see the design below; 0.0025
rad/s of false bias within 12 s on a 10 deg side slope), and in a maneuver the wheels climb walls
or hang in the air. With 0.002 rad/s of noise the mean of 100 samples is within about 0.0002
rad/s of the bias (measured, 10 m on the 10 deg side slope with a 0.005 rad/s bias: 0.079 m of
drift against 0.065 m with a perfect gyro).

A side slope: the wheels creep downhill sideways (the regularised friction lets a wheel that
holds a side load slide at about zone * tan(roll) / mu: 7 mm/s at 10 deg and mu 0.5). No sensor
observes that creep: there is no lateral sensor, the gyro and the odometry see only yaw, and the
creep is a translation. So it is fed forward: from the measured roll (the rear inclinometer), the
expected creep side_creep * tan(roll), and a crab angle into the slope that cancels it at the
measured forward speed, atan(creep / speed), held as the heading's set point. side_creep is the
creep per unit tan(roll) of the contact at the envelope's middle friction 0.5; at 0.3 the real
creep is 5/3 of it, at 0.7 5/7 (by the friction law; not measured here).

Angled obstacles are crossed at the angle, the heading held through the maneuver: the
rangefinders look along the vehicle's axis, each sees one point of the edge, so the edge's angle
is not observable before the wheels meet it, and squaring up would need it; the climb and
descent stages already work on one side meeting the edge first (the stall and level tests are
per module, not per wheel). The hold works against the wheel that meets the edge first turning
the vehicle, slowly (its authority is small): a 0.30 m step at 30 deg leaves the vehicle turned
4.6 deg (7.3 without the hold), at 20 deg 1.5 (2.9).

The loop is designed in controller/loop_design.py (design_heading): a PI on the heading error,
at least 45 deg of phase margin and 10 dB of gain margin at 30 ms of delay (80 deg, 10 dB) at a
skid steering efficiency of 0.1 (the vehicle turns at a tenth of the turn rate task; 0.06
measured on a side slope), stable from 0.05 to 0.3. In the emergency stop there is no turning.
Turned beyond lost_heading, the hold has lost: the emergency stop (HeadingHold.lost)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .drives import GROUP_WHEELS, WHEEL_SPEEDS
from .pid import PID
from .settings import Settings
from .stage import EMERGENCY_STOP, Sensors


def odometry_yaw_rate(settings: Settings, sensors: Sensors) -> float:
    """The yaw rate the wheel speeds give [rad/s], > 0 turning left: the mean over the three pairs
    of r (right - left) / track (the right wheel of a pair is its second)."""
    v = settings.vehicle
    differences = [sensors[WHEEL_SPEEDS[right]] - sensors[WHEEL_SPEEDS[left]] for left, right in GROUP_WHEELS.values()]
    return v.wheel_radius * sum(differences) / len(differences) / v.track


def forward_speed(settings: Settings, sensors: Sensors) -> float:
    """The mean ground speed of the six wheels [m/s] (the middle module's, on level ground)."""
    return settings.vehicle.wheel_radius * sum(sensors[name] for name in WHEEL_SPEEDS) / len(WHEEL_SPEEDS)


def crab_angle(settings: Settings, roll: float, speed: float) -> float:
    """The heading into a side slope [rad] that cancels the downhill creep at `speed` (> 0 left,
    uphill for roll > 0, right side down): none when the vehicle is (nearly) still, at most
    max_crab."""
    h = settings.heading
    if speed < settings.tolerances["still_speed"]:
        return 0.0
    angle = math.atan2(h["side_creep"] * math.tan(roll), speed)
    return min(max(angle, -h["max_crab"]), h["max_crab"])


@dataclass
class HeadingEstimate:
    heading: float = 0.0       # from the start [rad], > 0 turned left
    bias: float = 0.0          # the gyro's estimated bias [rad/s]
    samples: int = 0           # periods the bias has been learnt from


class HeadingHold:
    def __init__(self, settings: Settings):
        self.settings = settings
        self.estimate = HeadingEstimate()
        self.pid = PID(settings.heading_gains, settings.heading["max_turn_rate"], settings.period)

    @property
    def lost(self) -> bool:
        """Turned further from the start's heading than lost_heading: the hold cannot correct it
        (a vehicle stuck at a step on a 20 deg side slope slid round 40 deg and tipped, a 0.2 m
        step at 45 deg turned it 30 deg), and driving on across a slope at that angle ends on its
        side; the controller makes it the emergency stop. A 0.1 m step on a 10 deg side slope
        turns it 20 deg on the way, and the hold brings it back (1.8 deg at the goal)."""
        return abs(self.estimate.heading) > self.settings.heading["lost_heading"]

    def step(self, mode: int, sensors: Sensors) -> float:
        """The turn rate task [rad/s] for this period (> 0 turns left), from the sensors sampled now."""
        s, e = self.settings, self.estimate
        gyro = sensors["gyro_yaw_rate"]
        learning = e.samples * s.period < s.heading["bias_time"]
        if learning:
            e.samples += 1
            e.bias += (gyro - odometry_yaw_rate(s, sensors) - e.bias) / e.samples
        e.heading += (gyro - e.bias) * s.period
        if learning or mode == EMERGENCY_STOP:
            self.pid.reset()
            return 0.0
        goal = crab_angle(s, sensors["incl_rear_roll"], forward_speed(s, sensors))
        return self.pid.step(goal - e.heading)
