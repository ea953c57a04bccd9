"""Scenario files: the input of every run (see README, "Scenario files")."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError, check_name, check_range, coerce_like, load_toml, require
from .relief import HALF_WIDTH, Band, Heightmap, Relief, obstacle_band
from .resources import DEFAULT_VEHICLE
from .vehicle import SECTIONS as VEHICLE_SECTIONS, load_vehicle

TOP_KEYS = {"name", "end_time", "goal_x", "speed", "terrain", "vehicle", "sensors", "solver", "controller"}
TERRAIN_KEYS = {"friction", "profile", "obstacles", "cross_slope_deg", "heightmap"}
HEIGHTMAP_KEYS = {"file", "heights", "spacing", "origin"}
CROSS_SLOPE_MAX_DEG = 20.0
OBSTACLE_ANGLE_MAX_DEG = 45.0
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
    # the terrain in 3D (interface/relief.py) where it is more than the profile extruded across
    # the track (a cross slope, an angled obstacle or a heightmap); the profile is then its
    # section at y = 0 without the cross slope and the heightmap
    relief: Relief | None = None


def load_scenario(path: str | Path, vehicle_path: str | Path = DEFAULT_VEHICLE) -> Scenario:
    path = Path(path)
    return scenario_from_dict(load_toml(path), source=path, vehicle_path=vehicle_path)


def scenario_from_dict(data: Mapping[str, Any], source: str | Path = "<scenario>",
                       vehicle_path: str | Path = DEFAULT_VEHICLE) -> Scenario:
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(source, key, f"unknown key (expected {', '.join(sorted(TOP_KEYS))})")
    name = check_name(coerce_like("", require(data, "name", source), source, "name"), source)
    end_time = coerce_like(0.0, require(data, "end_time", source), source, "end_time")
    check_range(end_time, 0.01, 3600.0, source, "end_time")
    goal_x = coerce_like(0.0, require(data, "goal_x", source), source, "goal_x")
    if not goal_x > 0.0:
        raise ConfigError(source, "goal_x", f"the goal must lie ahead of the start (the rear axle starts at x = 0), "
                                            f"got {goal_x!r}")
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
        square = profile
    else:
        obstacles = _check_obstacles(terrain["obstacles"], source)
        profile = profile_from_obstacles(obstacles, end_x=goal_x)
        square = profile_from_obstacles(tuple(o for o in obstacles if not o.get("angle_deg")), end_x=goal_x)
    cross_slope_deg = coerce_like(0.0, terrain.get("cross_slope_deg", 0.0), source, "terrain.cross_slope_deg")
    check_range(cross_slope_deg, -CROSS_SLOPE_MAX_DEG, CROSS_SLOPE_MAX_DEG, source, "terrain.cross_slope_deg")
    heightmap = _check_heightmap(terrain["heightmap"], source) if "heightmap" in terrain else None
    angled = [(i, o) for i, o in enumerate(obstacles) if o.get("angle_deg")]
    relief = None
    if cross_slope_deg or angled or heightmap is not None:
        relief = Relief(bands=(Band(0.0, square), *(obstacle_band(o) for _, o in angled)),
                        cross_slope=float(np.tan(np.radians(cross_slope_deg))), heightmap=heightmap,
                        x_range=(float(profile[0, 0]), float(profile[-1, 0])))
    controller = data.get("controller", {})
    if not isinstance(controller, Mapping):
        raise ConfigError(source, "controller", "expected a table")
    _check_flat_start(profile, params["vehicle"], source)
    if relief is not None:
        _check_plane_start(relief, angled, params["vehicle"], source)
    return Scenario(name=name, end_time=end_time, goal_x=goal_x, speed=speed, friction=friction,
                    profile=profile, params=params, controller=dict(controller), source=str(source),
                    obstacles=obstacles, relief=relief)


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
        allowed = {"type", "x", "angle_deg"} | OBSTACLE_KEYS[kind]
        for field_name in obstacle:
            if field_name not in allowed:
                raise ConfigError(source, f"{key}.{field_name}",
                                  f"unknown key for a {kind} (expected {', '.join(sorted(allowed))})")
        entry: dict[str, Any] = {"type": kind}
        if "angle_deg" in obstacle:  # edges turned about the vertical; > 0: the left end is nearer
            angle = coerce_like(0.0, obstacle["angle_deg"], source, f"{key}.angle_deg")
            check_range(angle, -OBSTACLE_ANGLE_MAX_DEG, OBSTACLE_ANGLE_MAX_DEG, source, f"{key}.angle_deg")
            entry["angle_deg"] = angle
        for field_name in sorted(allowed - {"type", "angle_deg"}):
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


def _check_heightmap(raw: Any, source: str | Path) -> Heightmap:
    key = "terrain.heightmap"
    if not isinstance(raw, Mapping):
        raise ConfigError(source, key, 'expected a table { file = "relief.csv", spacing = ..., origin = [x0, y0] }')
    for field_name in raw:
        if field_name not in HEIGHTMAP_KEYS:
            raise ConfigError(source, f"{key}.{field_name}",
                              f"unknown key (expected {', '.join(sorted(HEIGHTMAP_KEYS))})")
    spacing = coerce_like(0.0, require(raw, "spacing", source, key + "."), source, f"{key}.spacing")
    check_range(spacing, 0.01, 10.0, source, f"{key}.spacing")
    origin = require(raw, "origin", source, key + ".")
    if (not isinstance(origin, list) or len(origin) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) for v in origin)):
        raise ConfigError(source, f"{key}.origin", f"expected [x0, y0] finite numbers, got {origin!r}")
    if ("file" in raw) == ("heights" in raw):
        raise ConfigError(source, key, "expected exactly one of 'file' (a CSV of heights) or 'heights' (rows of numbers)")
    if "file" in raw:
        name = raw["file"]
        if not isinstance(name, str) or not name:
            raise ConfigError(source, f"{key}.file", f"expected a file name, got {name!r}")
        base = Path(source).parent if Path(str(source)).is_file() else Path.cwd()
        path = base / name
        try:
            heights = np.loadtxt(path, delimiter=",", ndmin=2)
        except OSError as error:
            raise ConfigError(source, f"{key}.file", f"{path} cannot be read: {error.strerror or error}") from None
        except ValueError as error:
            raise ConfigError(source, f"{key}.file", f"{path} is not a CSV of numbers without a header: {error}") from None
        where, named = f"{key}.file", f"{path}: "
    else:
        rows = raw["heights"]
        if (not isinstance(rows, list) or not all(isinstance(row, list) for row in rows)
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for row in rows for v in row)
                or len({len(row) for row in rows}) > 1):
            raise ConfigError(source, f"{key}.heights", "expected rows of numbers, all of one length")
        heights = np.array(rows, dtype=float, ndmin=2)
        where, named = f"{key}.heights", ""
    if heights.shape[0] < 2 or heights.shape[1] < 2:
        raise ConfigError(source, where, f"{named}expected at least 2 rows (y) and 2 columns (x), got "
                                         f"{heights.shape[0]} x {heights.shape[1]}")
    if not np.all(np.isfinite(heights)) or np.abs(heights).max() > 20.0:
        raise ConfigError(source, where, f"{named}heights must be finite and within +-20 m")
    heightmap = Heightmap(heights=heights, spacing=spacing, origin=(float(origin[0]), float(origin[1])))
    _, _, y_low, y_high = heightmap.extent
    if y_low < -HALF_WIDTH or y_high > HALF_WIDTH:
        raise ConfigError(source, f"{key}.origin", f"the map spans y from {y_low:g} to {y_high:g} m; the terrain "
                                                   f"reaches y = +-{HALF_WIDTH:g} m")
    return heightmap


def heightmap_inline(data: Mapping[str, Any], scenario: Scenario) -> dict[str, Any] | None:
    """The scenario's table (as its file holds it) with a heightmap file's heights written in
    as terrain.heightmap.heights: what runs where the file is not (an FMU is given the text
    alone); None if the scenario reads no heightmap file."""
    heightmap = data.get("terrain", {}).get("heightmap", {})
    if "file" not in heightmap:
        return None
    inline = {key: value for key, value in heightmap.items() if key != "file"}
    inline["heights"] = scenario.relief.heightmap.heights.tolist()
    return {**data, "terrain": {**data["terrain"], "heightmap": inline}}


def _check_plane_start(relief: Relief, angled: list, vehicle: Mapping[str, Any], source: str | Path) -> None:
    """Under the vehicle's start the ground is a plane, level along x and tilted across by the
    cross slope alone: no angled obstacle's edge and no heightmap relief there."""
    r, spacing = vehicle["wheel_radius"], vehicle["axle_spacing"]
    low, high = -r - START_CLEARANCE, 2 * spacing + r + START_CLEARANCE
    across = vehicle["track"] / 2 + vehicle["wheel_width"] / 2 + START_CLEARANCE
    for i, obstacle in angled:
        band = obstacle_band(obstacle)
        reach = across * abs(band.tan_angle)
        if np.any((band.points[:, 0] > low - reach) & (band.points[:, 0] < high + reach)):
            raise ConfigError(source, f"terrain.obstacles[{i}]",
                              f"the obstacle at its angle reaches the start: the vehicle needs a plane from x = "
                              f"{low:.2f} to {high:.2f} m and y = +-{across:.2f} m")
    heightmap = relief.heightmap
    if heightmap is not None:
        rows, columns = heightmap.heights.shape
        xs = heightmap.origin[0] + heightmap.spacing * np.arange(columns)
        ys = heightmap.origin[1] + heightmap.spacing * np.arange(rows)
        s = heightmap.spacing
        near_x = (xs > low - s) & (xs < high + s)
        near_y = (ys > -across - s) & (ys < across + s)
        if np.any(heightmap.heights[np.ix_(near_y, near_x)] != 0.0):
            raise ConfigError(source, "terrain.heightmap",
                              f"the map is not zero under the start: the vehicle needs a plane from x = {low:.2f} "
                              f"to {high:.2f} m and y = +-{across:.2f} m")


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
