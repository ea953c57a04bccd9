"""Scenario files: the input of every run (see README, "Scenario files")."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import DEFAULT_VEHICLE, ConfigError, check_range, coerce_like, load_toml, require
from .vehicle import SECTIONS as VEHICLE_SECTIONS, load_vehicle

TOP_KEYS = {"name", "end_time", "goal_x", "speed", "terrain", "vehicle", "sensors", "solver", "controller"}
TERRAIN_KEYS = {"friction", "profile", "obstacles"}
OBSTACLE_KEYS = {"step": {"height"}, "descent": {"depth"}, "ditch": {"depth", "width"}, "ramp": {"length", "rise"}}
# A ramp steeper than this is a wall, not a slope to drive on [deg].
RAMP_MAX_DEG = 30.0
# An obstacle that begins this close [m] to where the one before ends begins right there
# (x + length in floating point is not the rounded x of the next one).
TOUCHING = 1e-9
FRICTION_RANGE = (0.1, 1.0)
DEFAULT_SPEED = 0.3
# The terrain runs this far behind the start and beyond the goal or the last obstacle.
TERRAIN_MARGIN = 4.0
# Flat ground needed around the start: this far beyond the outer wheels' rims.
START_CLEARANCE = 0.1


@dataclass(frozen=True)
class Scenario:
    name: str
    end_time: float
    goal_x: float
    speed: float
    friction: float
    profile: np.ndarray                        # (n, 2) terrain polyline [[x, z], ...]
    params: dict[str, dict[str, Any]]          # vehicle, sensors, solver tables, overrides applied
    controller: dict[str, Any] = field(default_factory=dict)  # overrides for the controller file
    source: str = "<scenario>"
    obstacles: tuple[dict[str, Any], ...] = ()


def load_scenario(path: str | Path, vehicle_path: str | Path = DEFAULT_VEHICLE) -> Scenario:
    path = Path(path)
    return scenario_from_dict(load_toml(path), source=path, vehicle_path=vehicle_path)


def scenario_from_dict(data: Mapping[str, Any], source: str | Path = "<scenario>",
                       vehicle_path: str | Path = DEFAULT_VEHICLE) -> Scenario:
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(source, key, f"unknown key (expected {', '.join(sorted(TOP_KEYS))})")
    name = coerce_like("", require(data, "name", source), source, "name")
    end_time = coerce_like(0.0, require(data, "end_time", source), source, "end_time")
    check_range(end_time, 0.01, 3600.0, source, "end_time")
    goal_x = coerce_like(0.0, require(data, "goal_x", source), source, "goal_x")
    check_range(goal_x, 0.0, None, source, "goal_x")
    speed = coerce_like(0.0, data.get("speed", DEFAULT_SPEED), source, "speed")
    check_range(speed, 0.0, 2.0, source, "speed")

    terrain = require(data, "terrain", source)
    if not isinstance(terrain, Mapping):
        raise ConfigError(source, "terrain", "expected a table")
    for key in terrain:
        if key not in TERRAIN_KEYS:
            raise ConfigError(source, f"terrain.{key}", f"unknown key (expected {', '.join(sorted(TERRAIN_KEYS))})")
    friction = coerce_like(0.0, require(terrain, "friction", source, "terrain."), source, "terrain.friction")
    check_range(friction, *FRICTION_RANGE, source, "terrain.friction")

    params = load_vehicle(vehicle_path, overrides={k: v for k, v in data.items() if k in VEHICLE_SECTIONS},
                          overrides_source=source)
    obstacles: tuple[dict[str, Any], ...] = ()
    if ("profile" in terrain) == ("obstacles" in terrain):
        raise ConfigError(source, "terrain", "expected exactly one of 'profile' or 'obstacles'")
    if "profile" in terrain:
        profile = _check_profile(terrain["profile"], source)
    else:
        obstacles = _check_obstacles(terrain["obstacles"], source)
        profile = profile_from_obstacles(obstacles, end_x=goal_x)
    controller = data.get("controller", {})
    if not isinstance(controller, Mapping):
        raise ConfigError(source, "controller", "expected a table")
    _check_flat_start(profile, params["vehicle"], source)
    return Scenario(name=name, end_time=end_time, goal_x=goal_x, speed=speed, friction=friction,
                    profile=profile, params=params, controller=dict(controller), source=str(source),
                    obstacles=obstacles)


def _check_profile(raw: Any, source: str | Path) -> np.ndarray:
    key = "terrain.profile"
    if not isinstance(raw, list) or len(raw) < 2:
        raise ConfigError(source, key, "expected a list of at least two [x, z] points")
    points = []
    for i, point in enumerate(raw):
        if (not isinstance(point, list) or len(point) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in point)):
            raise ConfigError(source, f"{key}[{i}]", f"expected [x, z] numbers, got {point!r}")
        points.append([float(point[0]), float(point[1])])
    profile = np.array(points)
    if not np.all(np.isfinite(profile)):
        raise ConfigError(source, key, "points must be finite")
    dx = np.diff(profile[:, 0])
    for i in np.flatnonzero(dx < 0):
        raise ConfigError(source, f"{key}[{i + 1}]",
                          f"x runs backwards ({profile[i + 1, 0]} after {profile[i, 0]}); x must never decrease")
    for i in np.flatnonzero((dx == 0) & (np.diff(profile[:, 1]) == 0)):
        raise ConfigError(source, f"{key}[{i + 1}]", f"the same point twice ({profile[i].tolist()}); "
                          "a wall takes two points at one x with different heights")
    for i in range(len(dx) - 1):
        if dx[i] == 0 and dx[i + 1] == 0:
            raise ConfigError(source, f"{key}[{i + 2}]", "three points at one x; a wall takes two")
    if dx[0] == 0 or dx[-1] == 0:
        raise ConfigError(source, key, "the profile must not begin or end with a vertical wall")
    return profile


def _check_obstacles(raw: Any, source: str | Path) -> tuple[dict[str, Any], ...]:
    if not isinstance(raw, list):
        raise ConfigError(source, "terrain.obstacles", "expected a list of tables")
    checked = []
    last_end = -np.inf
    for i, obstacle in enumerate(raw):
        key = f"terrain.obstacles[{i}]"
        if not isinstance(obstacle, Mapping):
            raise ConfigError(source, key, "expected a table {type = ..., x = ..., ...}")
        kind = obstacle.get("type")
        if kind not in OBSTACLE_KEYS:
            raise ConfigError(source, f"{key}.type", f"expected one of {', '.join(OBSTACLE_KEYS)}, got {kind!r}")
        allowed = {"type", "x"} | OBSTACLE_KEYS[kind]
        for field_name in obstacle:
            if field_name not in allowed:
                raise ConfigError(source, f"{key}.{field_name}",
                                  f"unknown key for a {kind} (expected {', '.join(sorted(allowed))})")
        entry: dict[str, Any] = {"type": kind}
        for field_name in sorted(allowed - {"type"}):
            value = coerce_like(0.0, require(obstacle, field_name, source, key + "."), source, f"{key}.{field_name}")
            if field_name == "rise":  # signed: < 0 runs down
                check_range(value, -20.0, 20.0, source, f"{key}.rise")
                if value == 0:
                    raise ConfigError(source, f"{key}.rise", "a ramp must rise (> 0) or fall (< 0), got 0")
            elif field_name != "x":
                check_range(value, 0.001, 20.0, source, f"{key}.{field_name}")
            entry[field_name] = value
        if kind == "ramp" and abs(ramp_angle_deg(entry)) > RAMP_MAX_DEG:
            raise ConfigError(source, f"{key}.rise", f"the ramp is {abs(ramp_angle_deg(entry)):.1f} deg steep; "
                                                     f"at most {RAMP_MAX_DEG:g} deg (a steeper one is a step)")
        # an obstacle may begin where a ramp ends, or a ramp where an obstacle ends (a step on a slope)
        touching = kind == "ramp" or bool(checked and checked[-1]["type"] == "ramp")
        if entry["x"] < last_end - TOUCHING or (entry["x"] <= last_end + TOUCHING and not touching):
            raise ConfigError(source, f"{key}.x", f"obstacles must be in order of x and not overlap "
                                                  f"({entry['x']} is not beyond {last_end})")
        last_end = obstacle_end(entry)
        checked.append(entry)
    return tuple(checked)


def obstacle_end(obstacle: Mapping[str, Any]) -> float:
    """The x where an obstacle ends (its far edge): a ditch's far wall, a ramp's foot or top."""
    return obstacle["x"] + obstacle.get("width", obstacle.get("length", 0.0))


def ramp_angle_deg(ramp: Mapping[str, Any]) -> float:
    """A ramp's slope, > 0 up."""
    return float(np.degrees(np.arctan2(ramp["rise"], ramp["length"])))


def profile_from_obstacles(obstacles: tuple[dict[str, Any], ...], end_x: float) -> np.ndarray:
    """The terrain polyline of a list of obstacles; each one changes the level it finds."""
    z = 0.0
    points = [[-TERRAIN_MARGIN, 0.0]]
    for obstacle in obstacles:
        x = obstacle["x"]
        if abs(x - points[-1][0]) <= TOUCHING:
            x = points[-1][0]
        if obstacle["type"] == "step":
            points += [[x, z], [x, z + obstacle["height"]]]
            z += obstacle["height"]
        elif obstacle["type"] == "descent":
            points += [[x, z], [x, z - obstacle["depth"]]]
            z -= obstacle["depth"]
        elif obstacle["type"] == "ramp":
            points += [[x, z], [x + obstacle["length"], z + obstacle["rise"]]]
            z += obstacle["rise"]
        else:  # ditch: down, across the floor, up the far wall to the same level
            far = x + obstacle["width"]
            bottom = z - obstacle["depth"]
            points += [[x, z], [x, bottom], [far, bottom], [far, z]]
    last = max([end_x] + [p[0] for p in points])
    points.append([last + TERRAIN_MARGIN, z])
    # an obstacle that begins where a ramp ends repeats the ramp's end point: keep one
    points = [p for i, p in enumerate(points) if i == 0 or p != points[i - 1]]
    return np.array(points, dtype=float)


def _check_flat_start(profile: np.ndarray, vehicle: Mapping[str, Any], source: str | Path) -> None:
    """The vehicle starts at rest in nominal configuration, rear axle above x = 0."""
    r, spacing = vehicle["wheel_radius"], vehicle["axle_spacing"]
    low, high = -r - START_CLEARANCE, 2 * spacing + r + START_CLEARANCE
    xs, zs = profile[:, 0], profile[:, 1]
    if xs[0] > low or xs[-1] < high:
        raise ConfigError(source, "terrain", f"the terrain must cover the start, x from {low:.2f} to {high:.2f} m")
    inside = (xs >= low) & (xs <= high)
    level = np.interp([low, high], xs, zs)
    if np.ptp(np.concatenate([zs[inside], level])) > 1e-9:
        raise ConfigError(source, "terrain", f"the start is not on flat ground: the vehicle needs level terrain "
                                             f"from x = {low:.2f} to {high:.2f} m (rear axle above x = 0)")
