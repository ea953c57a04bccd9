"""The envelope of docs/envelope.md as code (cosim/envelope.py): its verdicts at and past each
limit, and no dense course of sweeps/dense_courses.toml outside it."""
from __future__ import annotations

import pytest

from cosim.batch import expand_runs, load_sweep
from cosim.envelope import (DESCENT_MAX, DITCH_WIDTH_MAX, RAMP_MAX_DEG, STEP_MAX, classify, classify_course,
                            course_inside)
from interface.resources import data_file


@pytest.mark.parametrize("obstacle, inside", [
    ({"type": "step", "x": 2.5, "height": STEP_MAX}, True),
    ({"type": "step", "x": 2.5, "height": STEP_MAX + 0.01}, False),
    ({"type": "descent", "x": 2.5, "depth": DESCENT_MAX}, True),
    ({"type": "descent", "x": 2.5, "depth": DESCENT_MAX + 0.01}, False),
    ({"type": "ditch", "x": 2.5, "width": DITCH_WIDTH_MAX, "depth": 0.6}, True),
    ({"type": "ditch", "x": 2.5, "width": 1.2, "depth": 0.25}, True),
    ({"type": "ditch", "x": 2.5, "width": 2.0, "depth": DESCENT_MAX}, True),
    ({"type": "ditch", "x": 2.5, "width": 1.2, "depth": DESCENT_MAX + 0.01}, False),
    ({"type": "ditch", "x": 2.5, "width": 1.0, "depth": 0.3}, None),     # not settled by the study
    ({"type": "ramp", "x": 2.5, "length": 1.0, "rise": 0.2679}, True),    # 15.0 deg
    ({"type": "ramp", "x": 2.5, "length": 1.0, "rise": -0.2679}, True),
    ({"type": "ramp", "x": 2.5, "length": 1.0, "rise": 0.30}, False),     # 16.7 deg
])
def test_each_limit_is_inside_and_just_past_it_is_outside(obstacle, inside):
    verdict = classify(obstacle)
    assert verdict.inside == inside, verdict.why


def test_a_pit_is_judged_as_the_trench_it_makes_and_a_short_plateau_is_unsettled():
    pit = [{"type": "descent", "x": 2.5, "depth": 0.4}, {"type": "step", "x": 3.3, "height": 0.4}]
    assert classify_course(pit)[1].inside is True  # 0.8 m wide: bridged
    deep = [{"type": "descent", "x": 2.5, "depth": 0.4}, {"type": "step", "x": 3.5, "height": 0.4}]
    assert classify_course(deep)[1].inside is None and course_inside(classify_course(deep)) is None
    plateau = [{"type": "step", "x": 2.5, "height": 0.25}, {"type": "descent", "x": 3.5, "depth": 0.25}]
    assert classify_course(plateau)[1].inside is None
    too_high = [{"type": "step", "x": 2.5, "height": 0.25}, {"type": "step", "x": 2.7, "height": 0.7}]
    assert course_inside(classify_course(too_high)) is False


def test_a_gap_shorter_than_the_least_level_ground_is_outside_and_a_step_on_a_ramp_is_unsettled():
    steps = [{"type": "step", "x": 2.5, "height": 0.2}, {"type": "step", "x": 2.7, "height": 0.2}]
    assert [v.inside for v in classify_course(steps)] == [True, False]
    on_ramp = [{"type": "ramp", "x": 2.5, "length": 1.0, "rise": 0.1}, {"type": "step", "x": 3.5, "height": 0.2},
               {"type": "ramp", "x": 3.5, "length": 1.0, "rise": 0.1}]
    assert [v.inside for v in classify_course(on_ramp)] == [True, None, True]  # a step on a slope: not settled
    past_ramp = [{"type": "ramp", "x": 2.5, "length": 1.5, "rise": 0.26}, {"type": "step", "x": 5.0, "height": 0.25}]
    assert all(v.inside for v in classify_course(past_ramp))
    assert RAMP_MAX_DEG == 15.0


def test_no_dense_course_leaves_the_envelope_and_the_delays_and_frictions_are_the_issues():
    runs = expand_runs(load_sweep(data_file("sweeps", "dense_courses.toml")))
    assert len(runs) == 200 and len({r.values["course.seed"] for r in runs}) == 200
    settled = 0
    for run in runs:
        verdicts = classify_course(run.obstacles)
        outside = [v.why for v in verdicts if v.inside is False]
        assert not outside, (run.values, outside)
        # what is not settled is a step and a later drop closer than the vehicle is long (a short plateau)
        assert all(v.why.startswith(("plateau", "pit")) for v in verdicts if v.inside is None)
        settled += course_inside(verdicts) is True
        assert 0.3 <= run.values["terrain.friction"] <= 0.7
        delay = run.values["sensors.latency"] + (0.01 if run.algorithm == "jacobi" else 0.0)
        assert 0.0 <= delay <= 0.03 + 1e-12
    gaps = [b["x"] - a["x"] - a.get("width", a.get("length", 0.0)) for r in runs
            for a, b in zip(r.obstacles[:-1], r.obstacles[1:]) if "ramp" not in (a["type"], b["type"])]
    assert min(gaps) < 0.4  # short gaps are there
    kinds = {o["type"] for r in runs for o in r.obstacles}
    assert kinds == {"step", "descent", "ditch", "ramp"}
    assert {r.algorithm for r in runs} == {"gauss-seidel", "jacobi"}
    assert settled >= 150  # 153 of 200: every obstacle inside; in the rest a step and a drop make a short plateau
