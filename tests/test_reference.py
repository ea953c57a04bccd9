"""The stored references (results/reference/, listed in cases.toml): each case runs again in its
coupling and must stay inside its tubes; the same case in the other coupling too; a perturbed
controller gain, friction or wheel radius must leave them. Cases whose scenario runs longer than
SLOW_END_TIME are slow tests (pytest -m slow).

The tests read whatever references are stored: after a deliberate change to the plant or the
controller, `python -m cosim reference update` makes them current again."""
from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from controller.settings import DEFAULT_SETTINGS
from cosim.compare import REFERENCE_DIR, Comparison, compare_run, file_sha256, plot_failures
from cosim.reference import load_cases, update_references
from cosim.run import run_scenario
from cosim.master.trajectory import read_trajectory
from interface.config import REPO_ROOT, load_toml
from interface.scenario import Scenario, load_scenario
from interface.signals import MODES

CASES = load_cases()
COMPARED = ("x", "z", "pitch", "bend_angle", "ext_front", "ext_rear", "mode")
SLOW_END_TIME = 60.0  # [s] a scenario allowed to run longer than this is a slow test
# The cheapest case (an emergency stop after about 3 s): the one regenerated in the tests.
CHEAPEST_CASE = "stop_descent_1.00"


def case_params(names=None):
    for name in names or CASES:
        slow = load_scenario(REPO_ROOT / CASES[name]["scenario"]).end_time > SLOW_END_TIME
        yield pytest.param(name, marks=[pytest.mark.slow] if slow else [], id=name)


def reference_meta(name: str) -> dict[str, Any]:
    path = REFERENCE_DIR / f"{name}.json"
    assert path.is_file(), f"no reference for case {name}: run `python -m cosim reference update {name}`"
    return json.loads(path.read_text())


def run_against(name: str, scenario: str | Path | dict, coupling: str, out: Path) -> tuple[Comparison, dict, str]:
    """Run, compare with reference `name`, draw the failing signals into out/compare/.
    Returns the comparison, the run's summary and a message for an assertion."""
    summary = run_scenario(scenario, coupling=coupling, out_dir=out / "run", plots=False)
    comparison = compare_run(out / "run", name)
    plots = plot_failures(comparison, out / "compare")
    message = "\n".join([f"{coupling} run of {name}: {summary['outcome']} after {summary['sim_time']:.2f} s",
                         comparison.report(), *(f"overlay plot: {p}" for p in plots)])
    return comparison, summary, message


# ---------------------------------------------------------------------------------------------
# What the stored references hold (no runs)

# The canonical cases of the brief: (obstacle type, its size key and value or None for any,
# friction or None for any, the mode the run must visit).
CANONICAL = [
    ("step", None, 0.3, "step_climb"), ("step", None, 0.7, "step_climb"),
    ("descent", None, 0.3, "step_descent"), ("descent", None, 0.7, "step_descent"),
    ("ditch", None, 0.3, "ditch_crossing"), ("ditch", None, 0.7, "ditch_crossing"),
    ("step", ("height", 0.70), None, "emergency_stop"), ("descent", ("depth", 1.0), None, "emergency_stop"),
]


def single_obstacle_cases():
    for name, case in CASES.items():
        scenario = load_scenario(REPO_ROOT / case["scenario"])
        if len(scenario.obstacles) == 1:
            yield name, scenario.obstacles[0], scenario.friction


@pytest.mark.parametrize("kind,size,friction,mode", CANONICAL,
                         ids=[f"{k}-{s[1] if s else ''}-{f or ''}-{m}" for k, s, f, m in CANONICAL])
def test_a_reference_covers_each_canonical_case_and_visits_its_mode(kind, size, friction, mode):
    matching = [name for name, obstacle, mu in single_obstacle_cases()
                if obstacle["type"] == kind and (friction is None or mu == friction)
                and (size is None or obstacle[size[0]] == pytest.approx(size[1]))]
    assert matching, f"no case in cases.toml for a {kind} {size or ''} at friction {friction or 'any'}"
    for name in matching:
        modes = {MODES[int(m)] for m in read_trajectory(REFERENCE_DIR / f"{name}.csv")["mode"]}
        assert mode in modes, f"reference {name} never enters {mode} (modes {sorted(modes)})"
        expected_outcome = "emergency_stop" if mode == "emergency_stop" else "completed"
        assert reference_meta(name)["outcome"] == expected_outcome


def test_the_standard_course_is_a_reference_and_both_couplings_are_used():
    assert any(c["scenario"] == "scenarios/standard_course.toml" for c in CASES.values())
    assert {c["coupling"] for c in CASES.values()} == {"cosim", "standalone"}


@pytest.mark.parametrize("name", list(CASES))
def test_reference_files_hold_what_made_them_and_nothing_machine_bound(name):
    meta = reference_meta(name)
    case = CASES[name]
    assert meta["scenario"] == case["scenario"] and meta["coupling"] == case["coupling"]
    assert meta["scenario_sha256"] == file_sha256(REPO_ROOT / case["scenario"]), (
        f"{case['scenario']} changed since reference {name} was made: `{meta['command']}`")
    assert meta["command"] == f"python -m cosim reference update {name}"
    assert meta["tolerances"] == case["tolerances"], f"cases.toml tolerances changed: `{meta['command']}`"
    assert set(COMPARED) <= set(meta["tolerances"])
    assert {"exudyn", "fmpy", "pythonfmu", "numpy"} <= set(meta["versions"])
    # no hash of the code: it was never checked, and it rewrote every reference on a comment edit
    assert "code" not in meta["versions"]
    assert read_trajectory(REFERENCE_DIR / f"{name}.csv").dtype.names == ("time", *meta["tolerances"])
    for path in (REFERENCE_DIR / f"{name}.csv", REFERENCE_DIR / f"{name}.json"):
        assert_not_machine_bound(path.read_text(), path)


def assert_not_machine_bound(text: str, path: Path) -> None:
    """No absolute path, no date or clock time, no wall time: a regenerated reference only differs
    where the trajectory does."""
    assert str(REPO_ROOT) not in text and "/tmp" not in text, f"{path} holds an absolute path"
    assert not re.search(r"\d{4}-\d\d-\d\d|\d\d:\d\d:\d\d", text), f"{path} holds a date or time"
    assert "wall" not in text and "real_time" not in text, f"{path} holds a wall time"


def test_regenerating_a_reference_twice_writes_the_same_two_files(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    for out in (first, second):
        out.mkdir()
        written, refused = update_references([CHEAPEST_CASE], out_dir=out)
        assert not refused and list(written) == [CHEAPEST_CASE]
    assert sorted(p.name for p in first.iterdir()) == [f"{CHEAPEST_CASE}.csv", f"{CHEAPEST_CASE}.json"]
    for name in (f"{CHEAPEST_CASE}.csv", f"{CHEAPEST_CASE}.json"):
        assert (first / name).read_bytes() == (second / name).read_bytes(), f"{name} differs between two updates"
        assert_not_machine_bound((first / name).read_text(), first / name)


# ---------------------------------------------------------------------------------------------
# Runs against the references

@pytest.mark.parametrize("name", list(case_params()))
def test_a_case_run_again_stays_inside_its_reference_tubes(name, tmp_path):
    case = CASES[name]
    comparison, summary, message = run_against(name, REPO_ROOT / case["scenario"], case["coupling"], tmp_path)
    assert comparison.passed and not comparison.warnings, message
    assert summary["outcome"] == reference_meta(name)["outcome"], message


# Same scenario, the other coupling: both exchange the same signals every 10 ms, so the tubes hold.
OTHER_COUPLING = {"cosim": "standalone", "standalone": "cosim"}


@pytest.mark.parametrize("name", ["step_mu0.3", "descent_mu0.3"])
def test_the_other_coupling_stays_inside_the_tubes(name, tmp_path):
    case = CASES[name]
    comparison, _, message = run_against(name, REPO_ROOT / case["scenario"], OTHER_COUPLING[case["coupling"]],
                                         tmp_path)
    assert comparison.passed, message


# ---------------------------------------------------------------------------------------------
# Perturbations that a regression suite must catch

def scale_bend_gain(data: dict, scenario: Scenario, factor: float = 1.2) -> None:
    """The bend PID's proportional gain: it sets how fast the front module is lifted and set down."""
    bend = data.setdefault("controller", {}).setdefault("pid", {}).setdefault("bend", {})
    bend["kp"] = bend.get("kp", load_toml(DEFAULT_SETTINGS)["pid"]["bend"]["kp"]) * factor


def raise_friction(data: dict, scenario: Scenario, amount: float = 0.1) -> None:
    data["terrain"]["friction"] = scenario.friction + amount


def scale_wheel_radius(data: dict, scenario: Scenario, factor: float = 1.05) -> None:
    data.setdefault("vehicle", {})["wheel_radius"] = scenario.params["vehicle"]["wheel_radius"] * factor


# name -> (case, change, signals of which at least one must leave its tube, why there)
PERTURBATIONS: dict[str, tuple[str, Callable[[dict, Scenario], None], set[str], str]] = {
    "bend_kp_x1.2": ("step_mu0.3", scale_bend_gain, {"bend_angle", "ext_front"},
                     "the gain sets how fast the bend settles, and the front module extends once it has: "
                     "with the delay-designed loop the angle follows its rate ramp inside the tube, the "
                     "extension's start moves"),
    "friction_plus_0.1": ("descent_mu0.3", raise_friction, {"x", "pitch", "bend_angle", "mode"},
                          "at 0.3 the wheels slip while the middle axle is lowered; at 0.4 less"),
    "wheel_radius_x1.05": ("step_mu0.3", scale_wheel_radius, {"z"},
                           "the body rides 10 mm higher on every surface, twice the z tube"),
}


@pytest.mark.parametrize("perturbation", list(PERTURBATIONS))
def test_a_perturbed_run_leaves_the_tubes_and_says_where(perturbation, tmp_path):
    name, change, expected, why = PERTURBATIONS[perturbation]
    case = CASES[name]
    scenario_path = REPO_ROOT / case["scenario"]
    data = load_toml(scenario_path)
    change(data, load_scenario(scenario_path))
    comparison, _, message = run_against(name, data, case["coupling"], tmp_path)
    assert not comparison.passed, f"{perturbation} on {name} went unnoticed\n{message}"
    failing = {s.name for s in comparison.signals if not s.inside}
    assert failing & expected, f"{perturbation} on {name}: expected {sorted(expected)} out ({why})\n{message}"
    # the report says which signal left, when and by how much; each has its overlay plot
    for result in comparison.signals:
        if not result.inside:
            assert f"{result.name:<12} LEFT ITS TUBE from t = {result.first_out:.2f} s" in message
            assert result.worst_excess > 0
            assert (tmp_path / "compare" / f"compare_{result.name}.png").is_file()
            assert f"overlay plot: {tmp_path / 'compare' / f'compare_{result.name}.png'}" in message
