"""The climb time of issue 10 and the stage durations, from a trajectory's columns."""
from __future__ import annotations

import pytest

from cosim.climb_timing import climb_time, run_step_climb, stage_durations


def test_climb_time_runs_from_the_front_wheels_at_the_edge_to_the_rear_axle_past_it():
    # the front rim (axle + 0.2 m) reaches the step at x = 2.5 at t = 2; the rear axle passes it at t = 5
    trajectory = {"time": [0, 1, 2, 3, 4, 5, 6], "x_front": [2.0, 2.2, 2.3, 2.6, 2.9, 3.1, 3.3],
                  "x_rear": [0.8, 1.0, 1.1, 1.6, 2.2, 2.5, 2.7]}
    assert climb_time(trajectory, step_x=2.5, wheel_radius=0.2) == pytest.approx(3.0)
    # the rear wheels never got up: no time
    assert climb_time({**trajectory, "x_rear": [0.8] * 7}, step_x=2.5, wheel_radius=0.2) is None


def test_stage_durations_split_the_run_where_mode_or_stage_changes():
    trajectory = {"time": [0.0, 0.5, 1.0, 1.5, 2.0, 2.5], "mode": [0, 0, 1, 1, 1, 0], "stage": [0, 0, 0, 1, 1, 0]}
    assert stage_durations(trajectory) == [("nominal", 0, 0.0, 1.0), ("step_climb", 0, 1.0, 0.5),
                                           ("step_climb", 1, 1.5, 1.0), ("nominal", 0, 2.5, 0.0)]


def test_a_040_step_at_friction_05_is_climbed_within_10_s_in_jacobi_order_with_20_ms_of_latency():
    # issue 10: from the front wheels at the edge until the rear wheels are up in at most 10 s
    # (16.6 s, then 19.4 s, before the climb's own speeds and the carried weights fed forward)
    result = run_step_climb(0.40, friction=0.5, algorithm="jacobi", latency=0.02)
    assert result["outcome"] == "completed" and result["as_expected"]
    assert result["climb_time"] <= 10.0
