"""Random courses in 3D: the options draw only when they are on (a course without them is the
one its seed always drew), and what they draw is a terrain the scenario loads: a cross slope
and edge angles in their ranges, a heightmap that is zero under the start and on its border."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.course import BASE_SCENARIO, generate_course, load_course_settings
from interface.config import ConfigError
from interface.scenario import scenario_from_dict

THREE_D = {"cross_slope_deg": {"min": -12.0, "max": 12.0}, "obstacle_angle_deg": {"min": -40.0, "max": 40.0},
           "roughness_2d": {"amplitude": 0.03}}


def test_the_3d_options_off_draw_the_course_the_seed_always_drew():
    plain = load_course_settings()
    zero = load_course_settings(overrides={"cross_slope_deg": {"min": 0.0, "max": 0.0},
                                           "obstacle_angle_deg": {"min": 0.0, "max": 0.0},
                                           "roughness_2d": {"amplitude": 0.0}})
    for seed in range(5):
        a, b = generate_course(seed, plain), generate_course(seed, zero)
        assert a.obstacles == b.obstacles and a.goal_x == b.goal_x
        assert a.cross_slope_deg == 0.0 and a.heightmap is None
        assert all("angle_deg" not in o for o in a.obstacles)


@pytest.mark.parametrize("seed", range(6))
def test_a_3d_course_loads_with_its_slope_angles_and_map_in_range(seed):
    course = generate_course(seed, load_course_settings(overrides=THREE_D))
    assert -12.0 <= course.cross_slope_deg <= 12.0 and course.cross_slope_deg != 0.0
    for feature in course.features:  # one angle for all edges of a feature
        angles = {o["angle_deg"] for o in feature.obstacles}
        assert len(angles) == 1 and -40.0 <= angles.pop() <= 40.0
    heights = np.array(course.heightmap["heights"])
    assert np.abs(heights).max() <= 0.03 and np.abs(heights).max() > 0.0
    assert not heights[[0, -1], :].any() and not heights[:, [0, -1]].any()  # no wall around the map
    scenario = scenario_from_dict(course.apply(BASE_SCENARIO), source="the course")
    relief = scenario.relief
    assert relief.cross_slope == pytest.approx(np.tan(np.radians(course.cross_slope_deg)))
    assert relief.heightmap.extent[1] >= course.goal_x - 0.1  # the map runs to the goal
    assert len(relief.bands) == 1 + sum(1 for o in course.obstacles if o["angle_deg"])  # each angled one its own


def test_roughness_along_and_across_the_track_exclude_each_other():
    with pytest.raises(ConfigError, match="exclude each other") as caught:
        load_course_settings(overrides={"roughness": {"amplitude": 0.02}, "roughness_2d": {"amplitude": 0.02}})
    assert caught.value.key == "roughness_2d"
