"""Obstacle estimates from the rangefinders: formulas (1) and (2) of the paper."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from .settings import Vehicle


@dataclass(frozen=True)
class Estimate:
    H: float        # predicted height of the beam's hit point above the reference wheels' contact, formula (1)
    L: float        # predicted horizontal distance from the emission point to the hit point, formula (2)
    x: float        # horizontal distance from the reference axle to the hit point (l cos(alpha) + L)
    hit: bool       # False when the beam returned nothing (range_max)
    d: float = 0.0  # the measured range [m]


def estimate(r: float, l: float, d: float, alpha: float, theta: float, range_max: float = math.inf) -> Estimate:
    """r wheel radius, l from the reference axle to the emission point along the module axis,
    d the measured range, alpha the module's inclination, theta the beam's angle below the module axis."""
    H = r + l * math.sin(alpha) + d * math.sin(alpha - theta)   # (1)
    L = d * math.cos(alpha - theta)                              # (2)
    return Estimate(H=H, L=L, x=l * math.cos(alpha) + L, hit=d < 0.999 * range_max, d=d)


# The estimates the controller uses. The paper's alpha for the front beams is the front module's
# inclination relative to the rear one (the bend angle), which holds for a level rear module; with
# the front inclinometer's pitch as alpha they stay heights in the world's vertical when the
# vehicle is pitched (after a climb with the rear wheels still below, a bend-based H2 reads a false
# drop), and are the same on level ground. l runs from the middle axle. The rear beam's l runs
# from the rear axle.
def front_world_estimate(vehicle: Vehicle, sensors: Mapping[str, float], i: int) -> Estimate:
    """Front beam i (1 or 2) in the world's vertical: alpha is the front module's measured pitch, so
    H is the hit point's height above the middle wheels' contact and x its distance ahead of the
    middle axle, however the vehicle is pitched."""
    finder = vehicle.rangefinders[i - 1]
    l = vehicle.axle_spacing + sensors["ext_front"] + finder.mount_x
    return estimate(vehicle.wheel_radius, l, sensors[f"range_{i}"], sensors["incl_front_pitch"], finder.angle,
                    vehicle.range_max)


def rear_estimate(vehicle: Vehicle, sensors: Mapping[str, float]) -> Estimate:
    """The rear beam with its module as its own reference (alpha = 0)."""
    finder = vehicle.rangefinders[2]
    return estimate(vehicle.wheel_radius, finder.mount_x, sensors["range_3"], 0.0, finder.angle, vehicle.range_max)


def rear_world_estimate(vehicle: Vehicle, sensors: Mapping[str, float]) -> Estimate:
    """The rear beam in the world's vertical (alpha the rear module's measured pitch): H is the hit
    point's height above the rear wheels' lowest point."""
    finder = vehicle.rangefinders[2]
    return estimate(vehicle.wheel_radius, finder.mount_x, sensors["range_3"], sensors["incl_rear_pitch"],
                    finder.angle, vehicle.range_max)


def estimates(vehicle: Vehicle, sensors: Mapping[str, float]) -> tuple[Estimate, Estimate, Estimate]:
    """The three estimates the mode is selected from (and the diagnostics H_i, L_i)."""
    return (front_world_estimate(vehicle, sensors, 1), front_world_estimate(vehicle, sensors, 2),
            rear_estimate(vehicle, sensors))


def diagnostics(mode: int, stage: int, found: tuple[Estimate, Estimate, Estimate]) -> dict[str, float]:
    """The controller's DIAGNOSTICS (interface/signals.py): its mode and stage, and H_i, L_i of the
    three estimates."""
    values = {"mode": mode, "stage": stage}
    for i, e in enumerate(found, 1):
        values[f"H_{i}"], values[f"L_{i}"] = e.H, e.L
    return values
