"""Random courses: the same seed draws the same course in any process; sizes, kinds and spacing
stay in their ranges; roughness keeps the start level and the walls; the command writes a
scenario file that loads."""
from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

from cosim.course import (BASE_SCENARIO, KINDS, add_course_command, generate_course, load_course_settings)
from interface.config import REPO_ROOT, ConfigError
from interface.scenario import load_scenario, obstacle_end, ramp_angle_deg, scenario_from_dict

SETTINGS = load_course_settings()
ROUGH = load_course_settings(overrides={"roughness": {"amplitude": 0.02}})


def as_json(course) -> str:
    return json.dumps({"kinds": course.kinds, "obstacles": course.obstacles, "goal_x": course.goal_x,
                       "profile": None if course.profile is None else course.profile.tolist()})


def test_same_seed_same_course_in_another_process():
    here = as_json(generate_course(42, ROUGH))
    code = ("from cosim.course import generate_course, load_course_settings; import json; "
            "c = generate_course(42, load_course_settings(overrides={'roughness': {'amplitude': 0.02}})); "
            "print(json.dumps({'kinds': c.kinds, 'obstacles': c.obstacles, 'goal_x': c.goal_x, "
            "'profile': c.profile.tolist()}))")
    there = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO_ROOT)
    assert json.loads(there.stdout) == json.loads(here)
    # numpy's global state plays no part
    np.random.seed(1)
    assert as_json(generate_course(42, ROUGH)) == here


def test_different_seeds_differ_and_every_kind_appears():
    courses = [generate_course(seed, SETTINGS) for seed in range(40)]
    assert len({as_json(c) for c in courses}) == 40
    assert {k for c in courses for k in c.kinds} == set(SETTINGS["kinds"])


def in_span(value, span, slack=1e-3):
    return span["min"] - slack <= value <= span["max"] + slack


def test_sizes_spacing_and_kinds_stay_in_their_ranges():
    for seed in range(60):
        course = generate_course(seed, SETTINGS)
        assert len(course.features) == SETTINGS["obstacle_count"]
        assert course.features[0].x == SETTINGS["first_x"]
        for feature in course.features:
            assert set(feature.sizes) == set(KINDS[feature.kind])
            for size, value in feature.sizes.items():
                assert in_span(value, SETTINGS[feature.kind][size]), (seed, feature)
        gaps = np.array([f.x for f in course.features[1:]]) - np.array([f.end for f in course.features[:-1]])
        assert np.all(gaps >= SETTINGS["gap"]["min"] - 2e-3) and np.all(gaps <= SETTINGS["gap"]["max"] + 2e-3)
        assert course.goal_x == pytest.approx(course.features[-1].end + SETTINGS["run_out"])
        scenario_from_dict(course.apply(BASE_SCENARIO))  # every course is a valid scenario


def features_of(kind, seeds=range(80)):
    found = [f for seed in seeds for f in generate_course(seed, SETTINGS).features if f.kind == kind]
    assert found, kind
    return found


def test_a_trench_is_a_wide_ditch_from_half_a_wheel_radius_to_the_stop_limit_deep():
    for trench in features_of("trench"):
        (ditch,) = trench.obstacles
        assert ditch["type"] == "ditch" and 0.8 <= ditch["width"] <= 2.0 and 0.1 <= ditch["depth"] <= 0.56


@pytest.mark.parametrize("kind, sign", [("ramp_up", 1), ("ramp_down", -1)])
def test_a_ramp_is_a_slope_of_the_drawn_angle_and_length(kind, sign):
    for feature in features_of(kind):
        (ramp,) = feature.obstacles
        assert ramp["type"] == "ramp" and ramp["length"] == feature.sizes["length"]
        assert sign * ramp_angle_deg(ramp) == pytest.approx(feature.sizes["angle_deg"], abs=0.1)
        assert 3.0 - 0.1 <= sign * ramp_angle_deg(ramp) <= 15.0 + 0.1


@pytest.mark.parametrize("kind, first, second, size", [("plateau", "step", "descent", "height"),
                                                       ("pit", "descent", "step", "depth")])
def test_plateaus_and_pits_are_shorter_than_the_vehicle_and_end_on_the_level_they_began(kind, first, second, size):
    vehicle_length = 2 * 0.6 + 2 * 0.2  # axle spacings and the wheels' radius at either end
    for feature in features_of(kind):
        up_or_down, back = feature.obstacles
        assert (up_or_down["type"], back["type"]) == (first, second)
        length = back["x"] - up_or_down["x"]
        assert length == pytest.approx(feature.sizes["length"], abs=1e-3) and length < vehicle_length
        assert up_or_down[size] == feature.sizes[size]
        assert back["height" if second == "step" else "depth"] == up_or_down[size]


def test_a_step_on_a_ramp_stands_half_way_up_one_slope():
    for feature in features_of("step_on_ramp"):
        below, step, above = feature.obstacles
        assert (below["type"], step["type"], above["type"]) == ("ramp", "step", "ramp")
        assert step["x"] == pytest.approx(obstacle_end(below), abs=1e-9) and above["x"] == step["x"]
        assert ramp_angle_deg(below) == pytest.approx(ramp_angle_deg(above), abs=1e-9)
        assert ramp_angle_deg(below) == pytest.approx(feature.sizes["angle_deg"], abs=0.2)
        assert step["height"] == feature.sizes["height"]
        # the terrain: sloped up to the step's foot, a wall, sloped on from its top
        profile = scenario_from_dict({**BASE_SCENARIO, "goal_x": obstacle_end(above) + 1,
                                      "terrain": {"friction": 0.5, "obstacles": list(feature.obstacles)}}).profile
        wall = np.flatnonzero(np.isclose(profile[:, 0], step["x"]))
        assert len(wall) == 2 and profile[wall[1], 1] - profile[wall[0], 1] == pytest.approx(step["height"])


def test_gaps_reach_down_to_a_third_of_a_metre():
    gaps = [b.x - a.end for seed in range(80) for c in [generate_course(seed, SETTINGS)]
            for a, b in zip(c.features[:-1], c.features[1:])]
    assert min(gaps) >= 0.3 - 1e-3 and min(gaps) < 0.5  # short gaps are drawn, none below the minimum


def test_a_course_makes_a_valid_scenario_and_keeps_friction_and_speed():
    course = generate_course(7, SETTINGS)
    base = {**BASE_SCENARIO, "speed": 0.25, "terrain": {"friction": 0.35}}
    scenario = scenario_from_dict(course.apply(base))
    assert scenario.friction == 0.35 and scenario.speed == 0.25
    assert scenario.goal_x == course.goal_x
    assert [o["x"] for o in scenario.obstacles] == [o["x"] for o in course.obstacles]
    # enough time to drive the course at the scenario's speed, with a margin
    assert scenario.end_time > course.goal_x / 0.25


def test_roughness_keeps_the_obstacles_and_bumps_only_beyond_the_start():
    plain, rough = generate_course(11, SETTINGS), generate_course(11, ROUGH)
    assert plain.obstacles == rough.obstacles
    scenario = scenario_from_dict(rough.apply(BASE_SCENARIO))  # validates the level start
    assert "profile" in rough.apply(BASE_SCENARIO)["terrain"]
    smooth = scenario_from_dict(plain.apply(BASE_SCENARIO)).profile
    # every corner of the plain course is still in the rough profile
    for corner in smooth[1:-1]:
        assert np.any(np.all(np.isclose(scenario.profile, corner, atol=1e-9), axis=1)), corner
    at_corner = np.isclose(scenario.profile[:, 0][:, None], smooth[:, 0][None, :], atol=1e-6).any(axis=1)
    inner = scenario.profile[~at_corner]
    bumps = inner[:, 1] - np.interp(inner[:, 0], smooth[:, 0], smooth[:, 1])
    assert np.max(np.abs(bumps)) <= 0.02 + 1e-9
    assert np.max(np.abs(bumps)) > 0.01
    assert inner[bumps != 0, 0].min() > 1.5  # the start (x up to 1.5 m, interface/scenario.py) stays level


def test_command_writes_a_scenario_file_of_the_seed(tmp_path):
    parser = argparse.ArgumentParser()
    add_course_command(parser.add_subparsers())
    out = tmp_path / "course.toml"
    args = parser.parse_args(["course", "--seed", "9", "--obstacles", "6", "--friction", "0.4", "--out", str(out)])
    assert args.handler(args) == 0
    scenario = load_scenario(out)
    course = generate_course(9, load_course_settings(overrides={"obstacle_count": 6}))
    assert scenario.obstacles == course.obstacles
    assert scenario.friction == 0.4 and scenario.name == "course-9"
    assert out.read_text().startswith("# Random course, seed 9; drawn again by: python -m cosim course --seed 9")
    assert "--obstacles 6" in out.read_text().splitlines()[0]


@pytest.mark.parametrize("overrides, key", [
    ({"kinds": ["step", "cliff"]}, "kinds"),
    ({"step": {"height": {"min": 0.5, "max": 0.1}}}, "step.height"),
    ({"gap": {"min": -1.0, "max": 2.0}}, "gap.min"),
    ({"roughness": {"amplitude": 0.5}}, "roughness.amplitude"),
    ({"obstacle_count": 0}, "obstacle_count"),
    ({"ramp_up": {"angle_deg": {"min": 5.0, "max": 40.0}}}, "ramp_up.angle_deg.max"),
    ({"slope": 3}, "slope"),
])
def test_bad_settings_name_the_key(overrides, key):
    with pytest.raises(ConfigError) as error:
        load_course_settings(overrides=overrides, overrides_source="my-settings")
    assert error.value.key == key and error.value.source == "my-settings"
