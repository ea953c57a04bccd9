"""A stand-in vehicle for the controller's unit tests: the drives integrate the torques and forces
the controller commands, with the reference vehicle's masses, inertias and drive friction, and
the sensors the controller reads come out of that motion -- so a test feeds the controller
nothing but sensor signals and judges it by its commands and what they do.

What it models (pure numpy, 1 ms steps inside each 10 ms period):
- the vehicle stands on the level ground z = 0 with its middle and rear modules at a fixed pitch
  (0 unless given) and rolls along x as one mass: the grounded wheels' torques over r drive it,
  the rolling wheels' spin inertia adds to it; a grounded wheel's speed is its axle's ground
  speed over r (the rear axle moves with the rear extension's rate, the front with the front's);
- the front module turns about the middle axle against its weight (its mass at its axle, as in
  the plant) and rests on its wheels when the ground under them stops it; off the ground its
  wheels spin free, against their inertia and drive friction;
- each extension moves its module (with its wheels) against the drive friction and, for a raised
  front, its weight along its axis, between hard stops at 0 and the vehicle's maximum;
- the rangefinders are rays from the modules onto the terrain's side profile (a polyline).
It does not climb: no wheel meets a wall, the middle module never lifts. Tests stop before."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from interface.signals import SENSOR_NAMES
from interface.vehicle import load_vehicle, outer_module_mass, vehicle_mass, wheel_spin_inertia

PARAMS = load_vehicle()
PERIOD = 0.01
SUBSTEPS = 10
FLAT = [(-10.0, 0.0), (20.0, 0.0)]


def step_profile(x: float, height: float) -> list[tuple[float, float]]:
    return [(-10.0, 0.0), (x, 0.0), (x, height), (20.0, height)]


def drop_profile(x: float, depth: float) -> list[tuple[float, float]]:
    return [(-10.0, 0.0), (x, 0.0), (x, -depth), (20.0, -depth)]


def ditch_profile(x: float, width: float, depth: float) -> list[tuple[float, float]]:
    return [(-10.0, 0.0), (x, 0.0), (x, -depth), (x + width, -depth), (x + width, 0.0), (20.0, 0.0)]


def ray_range(origin, angle: float, profile, range_max: float) -> float:
    """Distance along a ray from `origin` at `angle` (rad, from +x) to the terrain polyline."""
    p, u = np.asarray(origin, float), np.array([math.cos(angle), math.sin(angle)])
    best = range_max
    for a, b in zip(profile[:-1], profile[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        m = np.array([u, a - b]).T
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        t, s = np.linalg.solve(m, a - p)
        if t > 1e-9 and -1e-9 <= s <= 1 + 1e-9:
            best = min(best, t)
    return best


def ground_height(profile, x: float) -> float:
    """The terrain's height at x (the top of a wall standing there)."""
    heights = [max(za, zb) if xa == xb else za + (zb - za) * (x - xa) / (xb - xa)
               for (xa, za), (xb, zb) in zip(profile[:-1], profile[1:]) if min(xa, xb) <= x <= max(xa, xb)]
    return max(heights) if heights else 0.0


class StandInVehicle:
    def __init__(self, profile: Sequence[tuple[float, float]] = FLAT, x: float = 0.6, pitch: float = 0.0,
                 roll: float = 0.0, params: Mapping[str, Mapping] = PARAMS,
                 extension_damping: float | None = None):
        v, self.sensor_params = params["vehicle"], params["sensors"]
        self.profile, self.pitch, self.roll = profile, pitch, roll
        self.r, self.spacing, self.ext_max = v["wheel_radius"], v["axle_spacing"], v["extension_max"]
        self.bend_min, self.bend_max = math.radians(v["bend_min_deg"]), math.radians(v["bend_max_deg"])
        self.mass, self.outer_mass = vehicle_mass(v), outer_module_mass(v)
        self.wheel_inertia, self.wheel_damping = wheel_spin_inertia(v), v["wheel_damping"]
        self.bend_damping = v["bend_damping"]
        self.extension_damping = v["extension_damping"] if extension_damping is None else extension_damping
        self.module_pitch_inertia = v["module_mass"] * (v["module_length"] ** 2 + v["module_height"] ** 2) / 12.0
        self.g = params["solver"]["gravity"]
        self.x, self.speed = x, 0.0                   # middle axle [m], [m/s]
        self.bend, self.bend_rate = 0.0, 0.0
        self.ext = {"front": 0.0, "rear": 0.0}
        self.ext_rate = {"front": 0.0, "rear": 0.0}
        self.free_front_speed = 0.0                   # the front wheels' spin while off the ground [rad/s]

    # -- geometry ---------------------------------------------------------------------------
    def front_length(self) -> float:
        return self.spacing + self.ext["front"]

    @property
    def x_front(self) -> float:
        return self.x + self.front_length() * math.cos(self.pitch + self.bend)

    @property
    def x_rear(self) -> float:
        return self.x - (self.spacing + self.ext["rear"]) * math.cos(self.pitch)

    def front_rest_angle(self) -> float:
        """The bend at which the front wheels stand on the ground under them."""
        z_ground = ground_height(self.profile, self.x + self.front_length())   # the middle axle is r above z = 0
        return math.asin(max(-1.0, min(1.0, z_ground / self.front_length()))) - self.pitch

    def front_grounded(self) -> bool:
        return self.bend <= self.front_rest_angle() + 1e-9

    # -- the sensors ------------------------------------------------------------------------
    def sensors(self) -> dict[str, float]:
        sp, range_max = self.sensor_params, self.sensor_params["range_max"]
        s = dict.fromkeys(SENSOR_NAMES, 0.0)
        alpha = self.pitch + self.bend
        for i in (1, 2):
            l = self.front_length() + sp[f"range_{i}_mount_x"]
            origin = (self.x + l * math.cos(alpha), self.r + l * math.sin(alpha))
            s[f"range_{i}"] = ray_range(origin, alpha - math.radians(sp[f"range_{i}_angle_deg"]), self.profile,
                                        range_max)
        rear_axle = (self.x_rear, self.r - (self.spacing + self.ext["rear"]) * math.sin(self.pitch))
        mount = sp["range_3_mount_x"]
        origin = (rear_axle[0] + mount * math.cos(self.pitch), rear_axle[1] + mount * math.sin(self.pitch))
        s["range_3"] = ray_range(origin, self.pitch - math.radians(sp["range_3_angle_deg"]), self.profile, range_max)
        s.update(incl_front_pitch=alpha, incl_rear_pitch=self.pitch, incl_front_roll=self.roll,
                 incl_rear_roll=self.roll, bend_angle=self.bend, bend_rate=self.bend_rate,
                 ext_front=self.ext["front"], ext_rear=self.ext["rear"],
                 ext_front_rate=self.ext_rate["front"], ext_rear_rate=self.ext_rate["rear"])
        speeds = self.wheel_speeds()
        for i in range(6):
            s[f"wheel_speed_{i + 1}"] = speeds[i // 2]
        return s

    def wheel_speeds(self) -> tuple[float, float, float]:
        """Front, middle, rear wheel speed relative to the module [rad/s]."""
        front = (self.speed + self.ext_rate["front"]) / self.r if self.front_grounded() else self.free_front_speed
        return front, self.speed / self.r, (self.speed - self.ext_rate["rear"]) / self.r

    # -- the motion under the commands --------------------------------------------------------
    def apply(self, commands: Mapping[str, float], period: float = PERIOD) -> None:
        """Integrate one control period with these commands held."""
        dt = period / SUBSTEPS
        torques = [commands[f"wheel_torque_{i}"] for i in range(1, 7)]
        front_torque, middle_torque, rear_torque = (torques[0] + torques[1], torques[2] + torques[3],
                                                    torques[4] + torques[5])
        for _ in range(SUBSTEPS):
            grounded = self.front_grounded()
            # the front module about the middle axle, against its weight
            length = self.front_length()
            inertia = self.outer_mass * length ** 2 + self.module_pitch_inertia
            weight = self.outer_mass * self.g * length * math.cos(self.pitch + self.bend)
            net = commands["torque_bend"] - self.bend_damping * self.bend_rate - weight
            self.bend_rate += net / inertia * dt
            self.bend += self.bend_rate * dt
            rest = self.front_rest_angle()
            if self.bend < rest:                      # the ground holds the front wheels up
                self.bend, self.bend_rate = rest, max(self.bend_rate, 0.0)
            if self.bend > self.bend_max or self.bend < self.bend_min:
                self.bend, self.bend_rate = min(max(self.bend, self.bend_min), self.bend_max), 0.0
            # the extensions; a raised front's weight pulls it in along its axis
            for side in ("front", "rear"):
                load = (self.outer_mass * self.g * math.sin(self.pitch + self.bend)
                        if side == "front" and not grounded else 0.0)
                force = commands[f"force_ext_{side}"] - self.extension_damping * self.ext_rate[side] - load
                self.ext_rate[side] += force / self.outer_mass * dt
                self.ext[side] += self.ext_rate[side] * dt
                if not 0.0 <= self.ext[side] <= self.ext_max:
                    self.ext[side], self.ext_rate[side] = min(max(self.ext[side], 0.0), self.ext_max), 0.0
            # the vehicle rolling on its grounded wheels; the front pair spins free when raised
            drive = middle_torque + rear_torque + (front_torque if grounded else 0.0)
            rolling = 4 + (2 if grounded else 0)
            mass = self.mass + rolling * self.wheel_inertia / self.r ** 2
            self.speed += (drive / self.r - rolling * self.wheel_damping * self.speed / self.r ** 2) / mass * dt
            self.x += self.speed * dt
            if grounded:
                self.free_front_speed = (self.speed + self.ext_rate["front"]) / self.r
            else:
                spin = front_torque / 2 - self.wheel_damping * self.free_front_speed
                self.free_front_speed += spin / self.wheel_inertia * dt


def drive(controller, vehicle: StandInVehicle, seconds: float, t0: float = 0.0, until=None):
    """Step the controller on the stand-in vehicle's sensors and the vehicle with its commands for
    `seconds`, or until `until(outputs)`. Returns the last outputs, the time of the next step and
    every period's outputs."""
    outputs, history = None, []
    steps = int(round(seconds / PERIOD))
    for k in range(steps):
        outputs = controller.step(t0 + k * PERIOD, vehicle.sensors())
        vehicle.apply(outputs)
        history.append(outputs)
        if until is not None and until(outputs):
            return outputs, t0 + (k + 1) * PERIOD, history
    return outputs, t0 + steps * PERIOD, history
