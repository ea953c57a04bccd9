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
from interface.scenario import load_scenario, scenario_from_dict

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


def test_sizes_spacing_and_kinds_stay_in_their_ranges():
    for seed in range(40):
        course = generate_course(seed, SETTINGS)
        assert len(course.obstacles) == SETTINGS["obstacle_count"]
        assert course.obstacles[0]["x"] == SETTINGS["first_x"]
        for kind, obstacle in zip(course.kinds, course.obstacles):
            scenario_type, sizes = KINDS[kind]
            assert obstacle["type"] == scenario_type
            for size in sizes:
                span = SETTINGS[kind][size]
                assert span["min"] - 1e-3 <= obstacle[size] <= span["max"] + 1e-3
        ends = [o["x"] + o.get("width", 0.0) for o in course.obstacles]
        gaps = np.array([o["x"] for o in course.obstacles[1:]]) - np.array(ends[:-1])
        assert np.all(gaps >= SETTINGS["gap"]["min"] - 2e-3) and np.all(gaps <= SETTINGS["gap"]["max"] + 2e-3)
        assert course.goal_x == pytest.approx(ends[-1] + SETTINGS["run_out"])


def test_a_trench_is_a_wide_shallow_ditch():
    trenches = [o for seed in range(40) for k, o in zip(*(lambda c: (c.kinds, c.obstacles))(generate_course(seed)))
                if k == "trench"]
    assert trenches
    assert all(o["type"] == "ditch" and o["width"] >= 1.0 and o["depth"] <= 0.3 for o in trenches)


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
    ({"slope": 3}, "slope"),
])
def test_bad_settings_name_the_key(overrides, key):
    with pytest.raises(ConfigError) as error:
        load_course_settings(overrides=overrides, overrides_source="my-settings")
    assert error.value.key == key and error.value.source == "my-settings"
