"""Random courses ("non-deterministic relief"): from a seed, a scenario terrain of obstacles drawn
from steps, drops, ditches, trenches, ramps up and down, plateaus, pits and steps on ramps,
optionally with small roughness along the track, and in 3D: a cross slope, obstacles turned
about the vertical, roughness across the track too (a heightmap).

The same seed and settings give the same course on every machine: every draw comes from one
numpy Generator seeded explicitly, never from global state.
"""
from __future__ import annotations

import argparse
import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from interface.config import ConfigError, check_range, coerce_like, load_toml, merge_overrides
from interface.resources import data_file
from interface.scenario import (CROSS_SLOPE_MAX_DEG, OBSTACLE_ANGLE_MAX_DEG, RAMP_MAX_DEG, START_CLEARANCE,
                                obstacle_end, profile_from_obstacles, scenario_from_dict)
from interface.vehicle import load_vehicle

DEFAULT_SETTINGS = data_file("sweeps", "course_defaults.toml")
# The course's kinds and the sizes each draws. A kind becomes one or more scenario obstacles
# (see _obstacles_of): a plateau is a step and a descent, a pit a descent and a step, a step on
# a ramp a ramp, a step and a ramp.
KINDS: dict[str, tuple[str, ...]] = {
    "step": ("height",),
    "drop": ("depth",),
    "ditch": ("depth", "width"),
    "trench": ("depth", "width"),
    "ramp_up": ("angle_deg", "length"),
    "ramp_down": ("angle_deg", "length"),
    "plateau": ("height", "length"),
    "pit": ("depth", "length"),
    "step_on_ramp": ("angle_deg", "length", "height"),
}
# Obstacle sizes interface/scenario.py accepts; a ramp's angle [deg].
SIZE_LIMITS = (0.001, 20.0)
ANGLE_LIMITS = (0.0, RAMP_MAX_DEG)


def load_course_settings(path: str | Path = DEFAULT_SETTINGS, overrides: Mapping[str, Any] | None = None,
                         overrides_source: str | Path = "<overrides>") -> dict[str, Any]:
    """The course settings of `path` with `overrides` (same keys) applied, checked."""
    settings = load_toml(path)
    source: str | Path = path
    if overrides:
        settings = merge_overrides(settings, overrides, overrides_source)
        source = overrides_source
    _check_settings(settings, source)
    return settings


def _check_settings(settings: Mapping[str, Any], source: str | Path) -> None:
    count = coerce_like(0, settings["obstacle_count"], source, "obstacle_count")
    check_range(count, 1, 1000, source, "obstacle_count")
    kinds = settings["kinds"]
    if not kinds or any(kind not in KINDS for kind in kinds):
        raise ConfigError(source, "kinds", f"expected a non-empty list of {', '.join(KINDS)}, got {kinds!r}")
    for key in ("first_x", "run_out", "time_factor", "time_per_obstacle"):
        check_range(coerce_like(0.0, settings[key], source, key), 0.0, None, source, key)
    _check_span(settings["gap"], source, "gap", low=0.0)
    check_range(settings["roughness"]["amplitude"], 0.0, 0.1, source, "roughness.amplitude")
    check_range(settings["roughness"]["spacing"], 0.02, None, source, "roughness.spacing")
    _check_span(settings["cross_slope_deg"], source, "cross_slope_deg", -CROSS_SLOPE_MAX_DEG, CROSS_SLOPE_MAX_DEG)
    _check_span(settings["obstacle_angle_deg"], source, "obstacle_angle_deg", -OBSTACLE_ANGLE_MAX_DEG,
                OBSTACLE_ANGLE_MAX_DEG)
    rough = settings["roughness_2d"]
    check_range(rough["amplitude"], 0.0, 0.1, source, "roughness_2d.amplitude")
    check_range(rough["spacing"], 0.02, None, source, "roughness_2d.spacing")
    check_range(rough["half_width"], 0.0, 2.0, source, "roughness_2d.half_width")
    if rough["amplitude"] > 0 and settings["roughness"]["amplitude"] > 0:
        raise ConfigError(source, "roughness_2d", "roughness along the track ([roughness]) and across it "
                                                  "([roughness_2d]) exclude each other")
    for kind in set(kinds):
        for size in KINDS[kind]:
            key = f"{kind}.{size}"
            if kind not in settings or size not in settings[kind]:
                raise ConfigError(source, key, "missing range {min = ..., max = ...}")
            _check_span(settings[kind][size], source, key, *(ANGLE_LIMITS if size == "angle_deg" else SIZE_LIMITS))


def _check_span(span: Any, source: str | Path, key: str, low: float | None = None, high: float | None = None) -> None:
    if not isinstance(span, Mapping) or set(span) != {"min", "max"}:
        raise ConfigError(source, key, f"expected {{min = ..., max = ...}}, got {span!r}")
    for end in ("min", "max"):
        check_range(coerce_like(0.0, span[end], source, f"{key}.{end}"), low, high, source, f"{key}.{end}")
    if span["min"] > span["max"]:
        raise ConfigError(source, key, f"min {span['min']} is above max {span['max']}")


@dataclass(frozen=True)
class Feature:
    """One drawn obstacle of a course: its kind, the sizes drawn, the scenario obstacles it became."""
    kind: str
    sizes: dict[str, float]
    obstacles: tuple[dict[str, Any], ...]

    @property
    def x(self) -> float:
        return self.obstacles[0]["x"]

    @property
    def end(self) -> float:
        return obstacle_end(self.obstacles[-1])


@dataclass(frozen=True)
class Course:
    seed: int
    features: tuple[Feature, ...]                # the drawn obstacles in order of x
    profile: np.ndarray | None                   # the rough polyline, or None for a plain course
    goal_x: float
    end_time_margin: tuple[float, float]         # (time_factor, time_per_obstacle)
    cross_slope_deg: float = 0.0
    heightmap: dict[str, Any] | None = None      # as terrain.heightmap holds it (heights inline)

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(feature.kind for feature in self.features)

    @property
    def obstacles(self) -> tuple[dict[str, Any], ...]:
        """As a scenario's terrain.obstacles holds them."""
        return tuple(obstacle for feature in self.features for obstacle in feature.obstacles)

    def terrain(self, friction: float) -> dict[str, Any]:
        if self.profile is None:
            terrain = {"friction": friction, "obstacles": [dict(o) for o in self.obstacles]}
        else:
            terrain = {"friction": friction, "profile": [[float(x), float(z)] for x, z in self.profile]}
        if self.cross_slope_deg:
            terrain["cross_slope_deg"] = self.cross_slope_deg
        if self.heightmap is not None:
            terrain["heightmap"] = copy.deepcopy(self.heightmap)
        return terrain

    def end_time(self, speed: float) -> float:
        factor, per_obstacle = self.end_time_margin
        return round(self.goal_x / max(speed, 1e-3) * factor + per_obstacle * len(self.features), 1)

    def apply(self, scenario: Mapping[str, Any]) -> dict[str, Any]:
        """`scenario` (a dict as a scenario file holds it) with this course as its terrain,
        its goal and end time; friction, speed, vehicle and controller are kept."""
        out = copy.deepcopy(dict(scenario))
        out["name"] = f"{scenario['name']}-course{self.seed}"
        out["terrain"] = self.terrain(scenario["terrain"]["friction"])
        out["goal_x"] = self.goal_x
        out["end_time"] = self.end_time(scenario.get("speed", 0.3))
        return out


def generate_course(seed: int, settings: Mapping[str, Any] | None = None,
                    vehicle: Mapping[str, Any] | None = None) -> Course:
    """The course of `seed`; `vehicle` (the vehicle table) says how much level ground the start needs."""
    settings = load_course_settings() if settings is None else settings
    vehicle = load_vehicle()["vehicle"] if vehicle is None else vehicle
    rng = np.random.default_rng(seed)
    kinds = tuple(str(k) for k in rng.choice(settings["kinds"], size=settings["obstacle_count"]))
    features = []
    x = float(settings["first_x"])
    # the 3D options draw only where they are on, so that a course without them stays the same
    angles = settings["obstacle_angle_deg"]
    for kind in kinds:
        sizes = {size: round(_draw(rng, settings[kind][size]), 3) for size in KINDS[kind]}
        obstacles = _obstacles_of(kind, round(x, 3), sizes)
        if angles["min"] or angles["max"]:  # every edge of a feature at one angle
            angle = round(_draw(rng, angles), 1)
            obstacles = tuple({**o, "angle_deg": angle} for o in obstacles)
        features.append(Feature(kind=kind, sizes=sizes, obstacles=obstacles))
        x = features[-1].end + _draw(rng, settings["gap"])
    goal_x = round(features[-1].end + settings["run_out"], 3)
    profile = None
    obstacles = tuple(o for feature in features for o in feature.obstacles)
    if settings["roughness"]["amplitude"] > 0:
        flat_until = 2 * vehicle["axle_spacing"] + vehicle["wheel_radius"] + START_CLEARANCE
        profile = _roughen(profile_from_obstacles(obstacles, end_x=goal_x), rng,
                           settings["roughness"]["amplitude"], settings["roughness"]["spacing"], flat_until)
    slopes = settings["cross_slope_deg"]
    cross_slope = round(_draw(rng, slopes), 1) if slopes["min"] or slopes["max"] else 0.0
    heightmap = None
    if settings["roughness_2d"]["amplitude"] > 0:
        flat_until = 2 * vehicle["axle_spacing"] + vehicle["wheel_radius"] + START_CLEARANCE
        heightmap = _rough_heightmap(rng, settings["roughness_2d"], flat_until, goal_x)
    return Course(seed=seed, features=tuple(features), profile=profile, goal_x=goal_x,
                  end_time_margin=(settings["time_factor"], settings["time_per_obstacle"]),
                  cross_slope_deg=cross_slope, heightmap=heightmap)


def _rough_heightmap(rng: np.random.Generator, rough: Mapping[str, float], flat_until: float,
                     goal_x: float) -> dict[str, Any]:
    """Bumps on a grid from the start's end to the goal, across the track to +-half_width;
    the nodes under the start and on the map's border stay at zero (no wall around it)."""
    spacing, half_width = rough["spacing"], rough["half_width"]
    columns = int(math.ceil((goal_x - flat_until) / spacing)) + 2
    rows = max(2, int(round(2 * half_width / spacing)) + 1)
    heights = np.round(rng.uniform(-rough["amplitude"], rough["amplitude"], size=(rows, columns)), 4)
    heights[[0, -1], :] = 0.0
    heights[:, [0, -1]] = 0.0
    return {"heights": heights.tolist(), "spacing": spacing,
            "origin": [round(flat_until + spacing, 3), round(-(rows - 1) * spacing / 2, 6)]}


def _obstacles_of(kind: str, x: float, sizes: Mapping[str, float]) -> tuple[dict[str, Any], ...]:
    """The scenario obstacles of one drawn kind at x."""
    if kind == "step":
        return ({"type": "step", "x": x, "height": sizes["height"]},)
    if kind == "drop":
        return ({"type": "descent", "x": x, "depth": sizes["depth"]},)
    if kind in ("ditch", "trench"):
        return ({"type": "ditch", "x": x, "depth": sizes["depth"], "width": sizes["width"]},)
    if kind in ("ramp_up", "ramp_down"):
        rise = round(sizes["length"] * math.tan(math.radians(sizes["angle_deg"])), 3)
        return ({"type": "ramp", "x": x, "length": sizes["length"], "rise": rise if kind == "ramp_up" else -rise},)
    if kind == "plateau":  # up, a level top shorter than the vehicle, down by as much
        return ({"type": "step", "x": x, "height": sizes["height"]},
                {"type": "descent", "x": round(x + sizes["length"], 3), "depth": sizes["height"]})
    if kind == "pit":  # down, a level floor shorter than the vehicle, up by as much
        return ({"type": "descent", "x": x, "depth": sizes["depth"]},
                {"type": "step", "x": round(x + sizes["length"], 3), "height": sizes["depth"]})
    # step_on_ramp: a ramp up with a step half way along it
    half = round(sizes["length"] / 2, 3)
    rise = round(half * math.tan(math.radians(sizes["angle_deg"])), 3)
    middle = round(x + half, 3)
    return ({"type": "ramp", "x": x, "length": half, "rise": rise},
            {"type": "step", "x": middle, "height": sizes["height"]},
            {"type": "ramp", "x": middle, "length": half, "rise": rise})


def _draw(rng: np.random.Generator, span: Mapping[str, float]) -> float:
    return float(rng.uniform(span["min"], span["max"]))


def _roughen(profile: np.ndarray, rng: np.random.Generator, amplitude: float, spacing: float,
             flat_until: float) -> np.ndarray:
    """Bumps on the inner points of every level stretch beyond `flat_until`; walls and corners stay."""
    points = [profile[0]]
    for (x0, z0), (x1, z1) in zip(profile[:-1], profile[1:]):
        if x1 > x0 and z1 == z0:
            start = max(x0, flat_until)
            if x0 < start < x1:  # the start stays level up to flat_until
                points.append(np.array([start, z0]))
            inner = np.arange(start + spacing, x1 - spacing / 2, spacing)
            bumps = rng.uniform(-amplitude, amplitude, size=inner.size)
            points += [np.array([xi, z0 + dz]) for xi, dz in zip(inner, bumps)]
        points.append(np.array([x1, z1]))
    return np.round(np.array(points), 4)


def course_scenario_text(scenario: Mapping[str, Any], course: Course, command: str) -> str:
    """A scenario TOML file for `scenario` (a course applied), headed by what was drawn and
    the `command` that draws it again."""
    header = [f"# Random course, seed {course.seed}; drawn again by: {command}"]
    for feature in course.features:
        sizes = ", ".join(f"{k.removesuffix('_deg')} {v} {'deg' if k.endswith('_deg') else 'm'}"
                          for k, v in feature.sizes.items())
        if "angle_deg" in feature.obstacles[0]:
            sizes += f", edges turned {feature.obstacles[0]['angle_deg']} deg"
        header.append(f"#   {feature.kind} at x = {feature.x} m: {sizes}")
    if course.profile is not None:
        header.append("#   with roughness: the terrain is the profile below")
    if course.cross_slope_deg:
        header.append(f"#   on a cross slope of {course.cross_slope_deg} deg (rising to the left)")
    if course.heightmap is not None:
        header.append("#   with roughness across the track: the heightmap below")
    return "\n".join(header) + "\n" + tomli_w.dumps(scenario)


BASE_SCENARIO = {"name": "course", "end_time": 60.0, "goal_x": 0.0, "speed": 0.3, "terrain": {"friction": 0.5}}


def add_course_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("course", help="draw a random course and write it as a scenario file")
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--out", required=True, help="scenario TOML file to write")
    parser.add_argument("--settings", default=str(DEFAULT_SETTINGS), help="course settings file")
    parser.add_argument("--obstacles", type=int, help="number of obstacles (overrides obstacle_count)")
    parser.add_argument("--roughness", type=float, help="bump amplitude [m] (overrides roughness.amplitude)")
    parser.add_argument("--cross-slope", type=float, metavar="DEG",
                        help="cross slope [deg], rising to the left (overrides cross_slope_deg)")
    parser.add_argument("--angles", type=float, metavar="DEG",
                        help="obstacle edges turned by up to +-DEG (overrides obstacle_angle_deg)")
    parser.add_argument("--roughness-2d", type=float, metavar="M",
                        help="bump amplitude across the track too [m] (overrides roughness_2d.amplitude)")
    parser.add_argument("--friction", type=float, default=BASE_SCENARIO["terrain"]["friction"])
    parser.add_argument("--speed", type=float, default=BASE_SCENARIO["speed"])
    parser.add_argument("--name", help="scenario name (default course-<seed>)")
    parser.set_defaults(handler=course_command)
    return parser


def _shown(path: str) -> str:
    """A path as a command in the working directory would give it."""
    resolved, here = Path(path).resolve(), Path.cwd()
    return str(resolved.relative_to(here)) if resolved.is_relative_to(here) else path


def course_command(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ConfigError("command line", "--seed", f"expected a seed of 0 or more, got {args.seed}")
    out = Path(args.out)
    if out.is_dir():
        raise ConfigError("command line", "--out", f"{out} is a folder; expected the scenario file to write")
    overrides: dict[str, Any] = {}
    if args.obstacles is not None:
        overrides["obstacle_count"] = args.obstacles
    if args.roughness is not None:
        overrides["roughness"] = {"amplitude": args.roughness}
    if args.cross_slope is not None:
        overrides["cross_slope_deg"] = {"min": args.cross_slope, "max": args.cross_slope}
    if args.angles is not None:
        overrides["obstacle_angle_deg"] = {"min": -args.angles, "max": args.angles}
    if args.roughness_2d is not None:
        overrides["roughness_2d"] = {"amplitude": args.roughness_2d}
    settings = load_course_settings(args.settings, overrides, overrides_source="command line")
    course = generate_course(args.seed, settings)
    base = copy.deepcopy(BASE_SCENARIO)
    base["terrain"]["friction"], base["speed"] = args.friction, args.speed
    scenario = course.apply(base)
    scenario["name"] = args.name or f"course-{args.seed}"
    try:  # the file must load as a scenario
        scenario_from_dict(scenario, source="the course drawn")
    except ConfigError as error:
        raise ConfigError(f"the course drawn (nothing written to {out})", error.key,
                          f"{error.problem}; fewer obstacles or a higher speed make a shorter course") from None
    command = " ".join(["python -m cosim course", f"--seed {args.seed}", f"--settings {_shown(args.settings)}",
                        *([f"--obstacles {args.obstacles}"] if args.obstacles is not None else []),
                        *([f"--roughness {args.roughness}"] if args.roughness is not None else []),
                        *([f"--cross-slope {args.cross_slope}"] if args.cross_slope is not None else []),
                        *([f"--angles {args.angles}"] if args.angles is not None else []),
                        *([f"--roughness-2d {args.roughness_2d}"] if args.roughness_2d is not None else []),
                        f"--friction {args.friction}", f"--speed {args.speed}", f"--out {args.out}"])
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(course_scenario_text(scenario, course, command))
    except OSError as error:
        raise ConfigError("command line", "--out", f"cannot write {out}: {error.strerror}") from None
    count = len(course.features)
    print(f"wrote {out}: {count} obstacle{'' if count == 1 else 's'}, goal at x = {course.goal_x} m")
    return 0
