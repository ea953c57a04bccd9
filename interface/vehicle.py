"""The vehicle parameter file: defaults from vehicles/reference.toml, overrides from a scenario."""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError, check_range, load_toml, merge_overrides
from .resources import DEFAULT_VEHICLE

SECTIONS = ("vehicle", "sensors", "solver")
INTEGRATORS = ("GeneralizedAlpha", "ExplicitMidpoint", "RK44")
# The exchange step of every run (plant and controller exchange signals this often: the
# controller's period, the SSP's macro step); [sensors] latency is a whole number of them.
EXCHANGE_STEP = 0.01
LATENCY_MAX = 0.05

# Physical ranges; every key not listed here must be a finite number >= 0.
_RANGES: dict[str, tuple[float | None, float | None]] = {
    "vehicle.wheel_radius": (0.02, 1.0),
    "vehicle.axle_spacing": (0.1, 5.0),
    "vehicle.track": (0.1, 5.0),
    "vehicle.bend_min_deg": (-180.0, 0.0),
    "vehicle.bend_max_deg": (0.0, 180.0),
    "sensors.range_1_mount_x": (None, None),
    "sensors.range_2_mount_x": (None, None),
    "sensors.range_3_mount_x": (None, None),
    "sensors.range_1_angle_deg": (0.0, 90.0),
    "sensors.range_2_angle_deg": (0.0, 90.0),
    "sensors.range_3_angle_deg": (0.0, 90.0),
    "sensors.range_max": (0.1, 100.0),
    "sensors.range_dropout": (0.0, 1.0),
    "sensors.gyro_bias": (-1.0, 1.0),
    "sensors.latency": (0.0, LATENCY_MAX),
    "solver.step_size": (1e-5, 0.01),
    "solver.spectral_radius": (0.0, 1.0),
    "solver.contact_stiffness": (1e3, 1e9),
    "solver.friction_proportional_zone": (1e-5, 1.0),
    "solver.friction_holding_zone": (1e-5, 1.0),
    "solver.newton_relative_tolerance": (1e-12, 1e-2),
    "solver.coarse_newton_relative_tolerance": (1e-12, 1e-1),
    "solver.rescue_step_size": (1e-6, 1e-3),
    "solver.coarse_step_factor": (1, 100),
}
_POSITIVE = {"vehicle.wheel_radius", "vehicle.wheel_width", "vehicle.wheel_mass", "vehicle.module_mass",
             "vehicle.module_length", "vehicle.module_height", "vehicle.module_width", "vehicle.extension_max"}


def vehicle_mass(vehicle: Mapping[str, Any]) -> float:
    """The whole vehicle [kg]: three modules and six wheels."""
    return 3 * vehicle["module_mass"] + 6 * vehicle["wheel_mass"]


def outer_module_mass(vehicle: Mapping[str, Any]) -> float:
    """An outer (front or rear) module with its two wheels [kg]: what its extension drive moves."""
    return vehicle["module_mass"] + 2 * vehicle["wheel_mass"]


def wheel_spin_inertia(vehicle: Mapping[str, Any]) -> float:
    """A wheel's inertia about its axle [kg m^2]: a uniform disc."""
    return 0.5 * vehicle["wheel_mass"] * vehicle["wheel_radius"] ** 2


def side_view(vehicle: Mapping[str, Any], x: float, z: float, pitch: float, bend: float,
              ext_front: float, ext_rear: float) -> dict[str, np.ndarray]:
    """Axle centres (front, middle, rear) and the outlines of the front and rear modules in the
    x-z plane, from the middle axle's pose and the joints: what the pictures of a run draw, from
    its signals alone."""
    spacing = vehicle["axle_spacing"]
    middle = np.array([x, z])
    rear_dir = -np.array([np.cos(pitch), np.sin(pitch)])
    front_dir = np.array([np.cos(pitch + bend), np.sin(pitch + bend)])
    rear = middle + (spacing + ext_rear) * rear_dir
    front = middle + (spacing + ext_front) * front_dir
    half_h = vehicle["module_height"] / 2

    def bar(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        n = np.array([-d[1], d[0]]) * half_h
        return np.array([a + n, b + n, b - n, a - n])

    return {"axles": np.array([front, middle, rear]),
            "modules": [bar(middle, front), bar(rear, middle)]}


def top_view(vehicle: Mapping[str, Any], x: float, y: float, yaw: float, pitch: float, bend: float,
             ext_front: float, ext_rear: float) -> dict[str, Any]:
    """Axle centres (front, middle, rear) and the outlines of the front and rear modules and of
    the six wheels in the x-y plane, seen from above: the middle module's heading (yaw, > 0
    turned left) with the modules' lengths as the pitch and bend shorten them."""
    spacing, half_track = vehicle["axle_spacing"], vehicle["track"] / 2
    heading = np.array([np.cos(yaw), np.sin(yaw)])
    across = np.array([-heading[1], heading[0]])  # to the left
    middle = np.array([x, y])
    rear = middle - (spacing + ext_rear) * np.cos(pitch) * heading
    front = middle + (spacing + ext_front) * np.cos(pitch + bend) * heading

    def box(a: np.ndarray, b: np.ndarray, half_width: float) -> np.ndarray:
        return np.array([a + half_width * across, b + half_width * across, b - half_width * across,
                         a - half_width * across])

    r, half_wheel = vehicle["wheel_radius"], vehicle["wheel_width"] / 2
    wheels = [box(axle + side * half_track * across - r * heading, axle + side * half_track * across + r * heading,
                  half_wheel) for axle in (front, middle, rear) for side in (1, -1)]
    half_width = vehicle["module_width"] / 2
    return {"axles": np.array([front, middle, rear]),
            "modules": [box(middle, front, half_width), box(rear, middle, half_width)], "wheels": wheels}


def rear_view(vehicle: Mapping[str, Any], y: float, z: float, roll: float) -> dict[str, Any]:
    """The middle module's cross-section and its two wheel centres (left, right) in the y-z
    plane, seen from behind, from the middle axle's position and roll (> 0 right side down)."""
    up = np.array([-np.sin(roll), np.cos(roll)])
    left = np.array([np.cos(roll), np.sin(roll)])  # +y turned by the roll: a right-handed rotation about +x
    centre = np.array([y, z])
    half_w, half_h = vehicle["module_width"] / 2, vehicle["module_height"] / 2
    section = np.array([centre + half_w * left + half_h * up, centre - half_w * left + half_h * up,
                        centre - half_w * left - half_h * up, centre + half_w * left - half_h * up])
    half_track = vehicle["track"] / 2
    return {"section": section, "wheels": np.array([centre + half_track * left, centre - half_track * left])}


def load_vehicle(path: str | Path = DEFAULT_VEHICLE, overrides: Mapping[str, Any] | None = None,
                 overrides_source: str | Path = "<overrides>") -> dict[str, dict[str, Any]]:
    """The parameter tables {'vehicle', 'sensors', 'solver'} of `path`, with `overrides`
    (tables of the same names, as a scenario holds them) applied and checked."""
    raw = load_toml(path)
    for section in raw:
        if section not in SECTIONS:
            raise ConfigError(path, section, f"unknown table (expected {', '.join(SECTIONS)})")
    for section in SECTIONS:
        if section not in raw:
            raise ConfigError(path, section, "missing table")
    params = raw
    if overrides:
        present = {k: v for k, v in overrides.items() if k in SECTIONS}
        params = merge_overrides(raw, present, overrides_source)
        validate_vehicle(params, overrides_source)
    validate_vehicle(params, path)
    return params


def validate_vehicle(params: Mapping[str, Mapping[str, Any]], source: str | Path) -> None:
    for section in SECTIONS:
        for key, value in params[section].items():
            dotted = f"{section}.{key}"
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            low, high = _RANGES.get(dotted, (0.0, None))
            check_range(value, low, high, source, dotted)
            if dotted in _POSITIVE and value <= 0:
                raise ConfigError(source, dotted, f"must be > 0, got {value!r}")
    latency = params["sensors"]["latency"]
    steps = latency / EXCHANGE_STEP
    if abs(steps - round(steps)) > 1e-9:
        raise ConfigError(source, "sensors.latency",
                          f"expected a whole multiple of the exchange step {EXCHANGE_STEP} s, got {latency!r}")
    integrator = params["solver"].get("integrator")
    if integrator not in INTEGRATORS:
        raise ConfigError(source, "solver.integrator", f"expected one of {', '.join(INTEGRATORS)}, got {integrator!r}")


def tipping_pitch(vehicle: Mapping[str, Any], bend: float = 0.0, ext_front: float = 0.0,
                  ext_rear: float = 0.0) -> tuple[float, float]:
    """The static tipping angles [rad] of the vehicle held rigid in a configuration (bend angle
    [rad], extensions [m]): the middle module's pitch, nose up and nose down, at which the centre
    of mass passes over the contact of the rear (nose up) or the front (nose down) wheels, the
    last support, as on a slope the vehicle stands on (the contact one wheel radius below the
    axle, normal to the middle module). The masses sit at the axles (plant/model.py): each
    module with its two wheels. Below zero when the centre of mass is already beyond that axle."""
    spacing, r = vehicle["axle_spacing"], vehicle["wheel_radius"]
    front_reach = spacing + ext_front
    # axle centres in the middle module's frame (x along it, forward; z normal to it, up)
    front = (front_reach * math.cos(bend), front_reach * math.sin(bend))
    rear = (-(spacing + ext_rear), 0.0)
    # three equal masses (a module and its wheels), the middle one at the origin
    com_x, com_z = (front[0] + rear[0]) / 3.0, (front[1] + rear[1]) / 3.0
    nose_up = math.atan2(com_x - rear[0], com_z - rear[1] + r)
    nose_down = math.atan2(front[0] - com_x, com_z - front[1] + r)
    return nose_up, nose_down


def tipping_roll(vehicle: Mapping[str, Any], bend: float = 0.0, ext_front: float = 0.0,
                 ext_rear: float = 0.0) -> float:
    """The static tipping angle about the side [rad] of the vehicle held rigid in a configuration
    (as tipping_pitch): the middle module's roll, either way, at which the centre of mass passes
    over the line through the downhill wheels' contacts, half the track to the side and one wheel
    radius below the axles, normal to the middle module. The masses sit at the axles, so the
    centre of mass lies on the vehicle's middle plane at the height tipping_pitch takes; a raised
    front lifts it (90 deg and extended: 32.7 deg instead of 56.3)."""
    spacing, r = vehicle["axle_spacing"], vehicle["wheel_radius"]
    com_z = (spacing + ext_front) * math.sin(bend) / 3.0   # the front axle's height above the middle's, a third
    return math.atan2(vehicle["track"] / 2.0, com_z + r)


def roll_guard(vehicle: Mapping[str, Any], bend: float = 0.0, ext_front: float = 0.0, ext_rear: float = 0.0) -> float:
    """The roll [rad], either way, at which the centre of mass's horizontal distance inside the
    downhill wheels' contact line (its lever against tipping) has shrunk to ROLL_LEVER_RESERVE of
    its value on level ground: half_track cos(roll) - h sin(roll) = reserve half_track, h the
    centre of mass's height above the contacts; the lever is zero at tipping_roll. Straight and
    retracted 26.4 deg (tipping at 56.3); the front raised 30 deg 19.9; raised 90 deg and extended 13.8."""
    k = 1.0 / math.tan(tipping_roll(vehicle, bend, ext_front, ext_rear))   # h / half_track
    return math.acos(ROLL_LEVER_RESERVE / math.hypot(1.0, k)) - math.atan(k)


# The roll guard keeps this fraction of the centre of mass's lever against tipping over the side. Not
# an angle less the pitch's 10 + 5 deg (41.3 deg straight): a wheel that climbs or drops an edge on a
# side slope swings the roll far past the slope's (a 0.1 m step on 20 deg: 30.6 deg, where the
# outcome counts the vehicle tipped over, cosim/outcome.py), and a raised front lifts the centre of
# mass, so the reserve is kept in the lever, which scales with the configuration.
ROLL_LEVER_RESERVE = 0.6

# Dynamics (a drive's reaction, an impact, the contacts' give) take some of the static angle: a
# run's pitch must stay this far short of the static tipping angle of its configuration.
TIPPING_MARGIN = math.radians(10.0)
