"""The controller's settings: controllers/situational.toml, checked, scaled to the vehicle at hand."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from interface.config import ConfigError, check_range, load_toml, merge_overrides
from interface.resources import data_file
from interface.vehicle import outer_module_mass, vehicle_mass, wheel_spin_inertia

DEFAULT_SETTINGS = data_file("controllers", "situational.toml")


@dataclass(frozen=True)
class Rangefinder:
    mount_x: float      # along its module's axis from the module's own axle, > 0 forward
    angle: float        # beam angle below the module axis [rad] (theta of formula (1))


@dataclass(frozen=True)
class Vehicle:
    """What the controller knows of the vehicle: its geometry and its actuator limits."""
    wheel_radius: float
    axle_spacing: float
    extension_max: float
    bend_min: float
    bend_max: float
    wheel_torque_max: float
    extension_force_max: float
    bend_torque_max: float
    range_max: float
    rangefinders: tuple[Rangefinder, Rangefinder, Rangefinder]
    module_length: float    # frame body of a module, centred on its axle
    module_height: float
    mass: float             # the whole vehicle [kg]
    outer_mass: float       # an outer module with its wheels [kg]
    gravity: float          # [m/s^2]
    wheel_inertia: float    # a wheel's spin inertia [kg m^2]
    track: float            # left to right wheel centre distance [m]

    @property
    def spacing_max(self) -> float:
        """Axle spacing with a module fully extended (the widest gap the frame can bridge)."""
        return self.axle_spacing + self.extension_max


@dataclass(frozen=True)
class Gains:
    kp: float
    ki: float
    kd: float


@dataclass(frozen=True)
class Settings:
    period: float
    cruise_speed: float                 # [m/s] the scenario's speed
    confirm_samples: int
    stage_timeout: float
    vehicle: Vehicle
    thresholds: dict[str, float]        # [m] or [rad], scaled
    speeds: dict[str, float]            # [m/s], [rad/s], [m/s^2]
    tolerances: dict[str, float]
    climb: dict[str, float]
    descent: dict[str, float]
    ditch: dict[str, float]
    emergency: dict[str, float]
    heading: dict[str, float]
    wheel_gains: Gains
    bend_gains: Gains
    extension_gains: Gains
    heading_gains: Gains
    source: str


def load_settings(vehicle_params: Mapping[str, Mapping[str, Any]], speed: float,
                  path: str | Path = DEFAULT_SETTINGS, overrides: Mapping[str, Any] | None = None,
                  overrides_source: str | Path = "<overrides>") -> Settings:
    """The settings of `path` with `overrides` (a scenario's [controller] table) applied, scaled to
    `vehicle_params` (the tables of interface.vehicle.load_vehicle). Bad input raises ConfigError."""
    raw = load_toml(path)
    if Path(path).resolve() != DEFAULT_SETTINGS.resolve():  # another file must hold exactly the default's keys
        _check_keys(raw, load_toml(DEFAULT_SETTINGS), path)
    _validate(raw, path)
    merged = raw
    if overrides:  # the file is sound, so what fails now is the override's fault
        merged = merge_overrides(raw, overrides, overrides_source)
        _validate(merged, overrides_source)
    source = overrides_source if overrides else path

    vehicle = _vehicle(vehicle_params)
    r = vehicle.wheel_radius
    return Settings(
        period=merged["period"], cruise_speed=float(speed), confirm_samples=merged["confirm_samples"],
        stage_timeout=merged["stage_timeout"], vehicle=vehicle,
        thresholds=_scaled(merged["thresholds"], r), speeds=_scaled(merged["speeds"], r),
        tolerances=_scaled(merged["tolerances"], r), climb=_scaled(merged["climb"], r),
        descent=_scaled(merged["descent"], r), ditch=_scaled(merged["ditch"], r),
        emergency=_scaled(merged["emergency"], r), heading=_scaled(merged["heading"], r),
        wheel_gains=Gains(**merged["pid"]["wheel"]), bend_gains=Gains(**merged["pid"]["bend"]),
        extension_gains=Gains(**merged["pid"]["extension"]), heading_gains=Gains(**merged["pid"]["heading"]),
        source=str(source))


def _validate(table: Mapping[str, Any], source: str | Path) -> None:
    _check_numbers(table, source)
    check_range(table["period"], 1e-4, 0.1, source, "period")
    check_range(table["confirm_samples"], 1, 100, source, "confirm_samples")
    if not isinstance(table["confirm_samples"], int):
        raise ConfigError(source, "confirm_samples", "expected an integer")
    check_range(table["stage_timeout"], 0.1, 3600.0, source, "stage_timeout")
    for name in ("wheel", "bend", "extension", "heading"):
        for key in ("kp", "ki", "kd"):
            check_range(table["pid"][name][key], 0.0, None, source, f"pid.{name}.{key}")
    check_range(table["thresholds"]["stop_height"], 0.0, None, source, "thresholds.stop_height")
    check_range(table["descent"]["bend_gain_drop"], 0.0, 1.0, source, "descent.bend_gain_drop")
    check_range(table["descent"]["push_time"], 0.0, None, source, "descent.push_time")
    check_range(table["thresholds"]["wall_time"], 0.0, None, source, "thresholds.wall_time")
    check_range(table["thresholds"]["stuck_time"], 0.0, None, source, "thresholds.stuck_time")
    check_range(table["thresholds"]["contact_range_r"], 0.0, None, source, "thresholds.contact_range_r")
    check_range(table["emergency"]["rest_bend_gain"], 0.0, 1.0, source, "emergency.rest_bend_gain")
    check_range(table["emergency"]["min_deceleration_fraction"], 0.0, 1.0, source, "emergency.min_deceleration_fraction")
    check_range(table["climb"]["rear_up_level_fraction"], 0.0, 1.0, source, "climb.rear_up_level_fraction")
    check_range(table["ditch"]["slope_deg"], 0.0, 90.0, source, "ditch.slope_deg")
    check_range(table["climb"]["inchworm_rate"], 1e-6, None, source, "climb.inchworm_rate")
    check_range(table["climb"]["front_at_wall_r"], 0.0, None, source, "climb.front_at_wall_r")
    check_range(table["climb"]["lift_stall_deg"], 1e-6, 90.0, source, "climb.lift_stall_deg")
    check_range(table["climb"]["lift_stall_follow"], 0.0, 1.0, source, "climb.lift_stall_follow")
    for key, value in table["speeds"].items():
        check_range(value, 1e-6, None, source, f"speeds.{key}")


def _vehicle(params: Mapping[str, Mapping[str, Any]]) -> Vehicle:
    v, s = params["vehicle"], params["sensors"]
    return Vehicle(
        wheel_radius=v["wheel_radius"], axle_spacing=v["axle_spacing"], extension_max=v["extension_max"],
        bend_min=math.radians(v["bend_min_deg"]), bend_max=math.radians(v["bend_max_deg"]),
        wheel_torque_max=v["wheel_torque_max"], extension_force_max=v["extension_force_max"],
        bend_torque_max=v["bend_torque_max"], range_max=s["range_max"],
        rangefinders=tuple(Rangefinder(s[f"range_{i}_mount_x"], math.radians(s[f"range_{i}_angle_deg"]))
                           for i in (1, 2, 3)),
        module_length=v["module_length"], module_height=v["module_height"],
        mass=vehicle_mass(v), outer_mass=outer_module_mass(v), gravity=params["solver"]["gravity"],
        wheel_inertia=wheel_spin_inertia(v), track=v["track"])


def _scaled(table: Mapping[str, float], r: float) -> dict[str, float]:
    """Keys ending in _r become metres (times r), _deg become radians; the suffix is dropped."""
    out = {}
    for key, value in table.items():
        if key.endswith("_r"):
            out[key[:-2]] = value * r
        elif key.endswith("_deg"):
            out[key[:-4]] = math.radians(value)
        else:
            out[key] = value
    return out


def _check_keys(table: Mapping[str, Any], template: Mapping[str, Any], source: str | Path, prefix: str = "") -> None:
    for key in template:
        if key not in table:
            raise ConfigError(source, prefix + key, "missing required key")
        if isinstance(template[key], Mapping):
            if not isinstance(table[key], Mapping):
                raise ConfigError(source, prefix + key, "expected a table")
            _check_keys(table[key], template[key], source, prefix + key + ".")
    for key in table:
        if key not in template:
            raise ConfigError(source, prefix + key, f"unknown key (known here: {', '.join(sorted(template))})")


def _check_numbers(table: Mapping[str, Any], source: str | Path, prefix: str = "") -> None:
    """Every leaf is a finite number (the file holds nothing else)."""
    for key, value in table.items():
        dotted = prefix + key
        if isinstance(value, Mapping):
            _check_numbers(value, source, dotted + ".")
        elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(source, dotted, f"expected a finite number, got {value!r}")
