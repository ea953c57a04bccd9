"""Batch runs: sweep files are checked before anything runs; grid, random and course expansion;
faults (exception, hang, crash, dead worker) are recorded and never stop the other runs;
resume skips complete runs.

The execution tests use small runner functions defined here (loaded by file in each run's
process, the way a batch loads cosim.run:run_scenario): a probe that answers from the scenario
it was given, and runners that fail on purpose, one way each."""
from __future__ import annotations

import csv
import ctypes
import io
import json
import os
import signal
import time
from pathlib import Path

import pytest

from cosim.batch import (FAULT, RESULT_COLUMNS, BatchProgress, crossing_time, expand_runs, load_sweep,
                         run_batch)
from cosim.course import generate_course, load_course_settings
from interface.config import REPO_ROOT, ConfigError
from interface.scenario import scenario_from_dict

BASE = REPO_ROOT / "scenarios" / "step_0.25.toml"
HERE = Path(__file__).resolve()


def probe(scenario, coupling, out_dir, progress, plots, algorithm):
    """Answers from the scenario it was given, so the tests see what reached each run; logs each call."""
    out = Path(out_dir)
    with (out.parent / "calls.log").open("a") as log:
        log.write(json.dumps({"friction": scenario["terrain"]["friction"], "coupling": coupling,
                              "algorithm": algorithm}) + "\n")
    fail_once = out.parent / f"fail_once_{scenario['terrain']['friction']}"
    if fail_once.exists():
        fail_once.unlink()
        raise RuntimeError("failed on purpose, once")
    friction = scenario["terrain"]["friction"]
    return {"outcome": "completed" if friction >= 0.5 else "timeout", "sim_time": 10.0 * friction,
            "final_x": scenario["goal_x"] + friction, "max_abs_pitch": 0.1, "reason": None}


def misbehave(scenario, coupling, out_dir, progress, plots, algorithm):
    """One way of failing per friction value; 0.7 runs normally."""
    friction = scenario["terrain"]["friction"]
    if friction == 0.3:
        time.sleep(60)                              # hangs past the wall limit
    elif friction == 0.4:
        ctypes.string_at(0)                         # the run's process crashes in native code
    elif friction == 0.5:
        raise ValueError("bad number")              # the run raises
    elif friction == 0.6:
        os.kill(os.getppid(), signal.SIGKILL)       # the run kills its dask worker
        time.sleep(60)
    return probe(scenario, coupling, out_dir, progress, plots, algorithm)


def write_sweep(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'name = "test"\nbase = "{BASE}"\n' + text)
    return path


@pytest.mark.parametrize("text, key", [
    ('gird = 1\n', "gird"),
    ('[grid]\n"terrain.fricton" = [0.3]\n', "grid.terrain.fricton"),
    ('[grid]\n"terrain.obstacles.3.height" = [0.3]\n', "grid.terrain.obstacles.3.height"),
    ('[grid]\n"terrain.obstacles.0.width" = [0.3]\n', "grid.terrain.obstacles.0.width"),
    ('[grid]\n"vehicle.wheel_radious" = [0.3]\n', "grid.vehicle.wheel_radious"),
    ('[grid]\n"terrain.friction" = 0.3\n', "grid.terrain.friction"),
    ('[grid]\n"terrain.friction" = []\n', "grid.terrain.friction"),
    ('[random]\ncount = 3\nseed = 1\n"terrain.friction" = {min = 0.7, max = 0.3}\n', "random.terrain.friction"),
    ('[random]\nseed = 1\n"terrain.friction" = {min = 0.3, max = 0.7}\n', "random.count"),
    ('[random]\ncount = 3\nseed = 1\n"terrain.friction" = [0.3, 0.7]\n', "random.terrain.friction"),
    ('[random]\ncount = 3\nseed = 1\n[random.course]\nobstacle_cnt = 3\n', "obstacle_cnt"),
    ('coupling = "fmu"\n', "coupling"),
    ('[grid]\nalgorithm = ["jacobi", "seidel"]\n', "grid.algorithm"),
    ('[random]\ncount = 3\nseed = 1\nalgorithm = {min = 0, max = 1}\n', "random.algorithm"),
    ('[random]\ncount = 3\nseed = 1\n"sensors.latency" = {choice = []}\n', "random.sensors.latency.choice"),
    ('[plots]\nsuccess = ["a", "b"]\n', "plots.success"),
])
def test_sweep_errors_name_the_sweep_file_and_key(tmp_path, text, key):
    path = write_sweep(tmp_path, text)
    with pytest.raises(ConfigError) as error:
        expand_runs(load_sweep(path))
    assert error.value.key == key
    assert "sweep.toml" in error.value.source


def test_a_bad_value_fails_before_anything_runs(tmp_path):
    path = write_sweep(tmp_path, '[grid]\n"terrain.friction" = [0.5, 1.5]\n')
    with pytest.raises(ConfigError) as error:
        run_batch(path, out_dir=tmp_path / "out", serial=True, runner=f"{HERE}:probe")
    assert error.value.key == "terrain.friction" and "sweep.toml (run 1: terrain.friction = 1.5)" in error.value.source
    assert not (tmp_path / "out").exists()


def test_a_missing_base_is_named(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text('name = "x"\nbase = "nowhere.toml"\n')
    with pytest.raises(ConfigError, match=r"sweep.toml: base: scenario file .*nowhere.toml not found"):
        load_sweep(path)


def test_grid_is_every_combination_applied_to_the_base(tmp_path):
    path = write_sweep(tmp_path, '[grid]\n"terrain.friction" = [0.3, 0.5, 0.7]\n'
                                 '"terrain.obstacles.0.height" = [0.1, 0.4]\n"vehicle.wheel_radius" = [0.18]\n')
    runs = expand_runs(load_sweep(path))
    assert len(runs) == 6 and len({r.run_id for r in runs}) == 6
    assert {(r.values["terrain.friction"], r.values["terrain.obstacles.0.height"]) for r in runs} == {
        (f, h) for f in (0.3, 0.5, 0.7) for h in (0.1, 0.4)}
    for run in runs:
        scenario = scenario_from_dict(run.scenario)
        assert scenario.friction == run.values["terrain.friction"]
        assert scenario.obstacles[0]["height"] == run.values["terrain.obstacles.0.height"]
        assert scenario.params["vehicle"]["wheel_radius"] == 0.18 == run.wheel_radius
        assert scenario.goal_x == 4.0  # what is not swept stays as the base has it


def test_a_whole_obstacle_can_be_swept(tmp_path):
    path = write_sweep(tmp_path, '[grid]\n"terrain.obstacles.0" = [{type = "ditch", x = 2.5, depth = 0.6, '
                                 'width = 0.5}, {type = "descent", x = 2.5, depth = 0.3}]\n')
    runs = expand_runs(load_sweep(path))
    assert [r.obstacles[0]["type"] for r in runs] == ["ditch", "descent"]


def test_random_draws_are_in_range_seeded_and_combine_with_the_grid(tmp_path):
    text = ('[grid]\n"terrain.obstacles.0.height" = [0.1, 0.4]\n'
            '[random]\ncount = 5\nseed = {seed}\n"terrain.friction" = {{min = 0.3, max = 0.7}}\n'
            '"speed" = {{min = 0.2, max = 0.4}}\n')
    runs = expand_runs(load_sweep(write_sweep(tmp_path, text.format(seed=1))))
    assert len(runs) == 10
    frictions = [r.values["terrain.friction"] for r in runs]
    assert all(0.3 <= f <= 0.7 for f in frictions) and len(set(frictions)) == 5
    assert all(0.2 <= r.values["speed"] <= 0.4 for r in runs)
    assert all(r.scenario["speed"] == r.values["speed"] for r in runs)
    again = expand_runs(load_sweep(write_sweep(tmp_path, text.format(seed=1), "again.toml")))
    assert [r.values for r in again] == [r.values for r in runs]
    other = expand_runs(load_sweep(write_sweep(tmp_path, text.format(seed=2), "other.toml")))
    assert [r.values for r in other] != [r.values for r in runs]


def test_the_algorithm_and_drawn_choices_reach_each_run(tmp_path):
    path = write_sweep(tmp_path, '[grid]\nalgorithm = ["gauss-seidel", "jacobi"]\n'
                                 '[random]\ncount = 6\nseed = 4\n"terrain.friction" = {min = 0.3, max = 0.7}\n'
                                 '"sensors.latency" = {choice = [0.0, 0.01, 0.02]}\n')
    runs = expand_runs(load_sweep(path))
    assert [r.algorithm for r in runs] == ["gauss-seidel"] * 6 + ["jacobi"] * 6
    assert {r.values["sensors.latency"] for r in runs} <= {0.0, 0.01, 0.02}
    assert len({r.values["sensors.latency"] for r in runs}) > 1
    assert all(r.scenario["sensors"]["latency"] == r.values["sensors.latency"] for r in runs)
    assert all("algorithm" not in r.scenario for r in runs)  # not a scenario key
    assert len({r.run_id for r in runs}) == 12  # the same scenario in the other order is another run
    records = run_batch(path, out_dir=tmp_path / "out", serial=True, runner=f"{HERE}:probe",
                        progress_stream=io.StringIO())
    calls = [json.loads(line) for line in (tmp_path / "out" / "calls.log").read_text().splitlines()]
    assert sorted(c["algorithm"] for c in calls) == ["gauss-seidel"] * 6 + ["jacobi"] * 6
    rows = list(csv.DictReader((tmp_path / "out" / "summary.csv").open()))
    assert [row["algorithm"] for row in rows] == [r.algorithm for r in runs] and len(records) == 12


def test_random_courses_are_drawn_per_run_and_reproducible_from_their_seed(tmp_path):
    path = write_sweep(tmp_path, '[random]\ncount = 4\nseed = 3\n"terrain.friction" = {min = 0.3, max = 0.7}\n'
                                 '[random.course]\nobstacle_count = 2\nroughness = {amplitude = 0.01}\n')
    runs = expand_runs(load_sweep(path))
    settings = load_course_settings(overrides={"obstacle_count": 2, "roughness": {"amplitude": 0.01}})
    assert len({r.values["course.seed"] for r in runs}) == 4
    for run in runs:
        course = generate_course(run.values["course.seed"], settings)
        assert run.scenario["terrain"]["profile"] == course.terrain(run.values["terrain.friction"])["profile"]
        assert run.obstacles == course.obstacles and run.scenario["goal_x"] == course.goal_x


def test_run_ids_follow_the_scenario_and_the_coupling(tmp_path):
    grid = '[grid]\n"terrain.friction" = [0.3, 0.5]\n'
    first = expand_runs(load_sweep(write_sweep(tmp_path, grid)))
    same = expand_runs(load_sweep(write_sweep(tmp_path, 'coupling = "standalone"\n' + grid, "same.toml")))
    cosim = expand_runs(load_sweep(write_sweep(tmp_path, 'coupling = "cosim"\n' + grid, "cosim.toml")))
    assert [r.run_id for r in same] == [r.run_id for r in first]
    assert not {r.run_id for r in cosim} & {r.run_id for r in first}


def test_faults_are_recorded_and_never_stop_the_other_runs(tmp_path):
    path = write_sweep(tmp_path, 'wall_limit = 4.0\n[grid]\n"terrain.friction" = [0.3, 0.4, 0.5, 0.6, 0.7]\n')
    start = time.perf_counter()
    records = run_batch(path, out_dir=tmp_path / "out", workers=2, runner=f"{HERE}:misbehave",
                        progress_stream=io.StringIO())
    assert time.perf_counter() - start < 40
    by_friction = {r["values"]["terrain.friction"]: r for r in records}
    assert "hung: killed after the wall limit of 4.0 s" in by_friction[0.3]["error"]
    crash = by_friction[0.4]["error"]
    assert "signal SIGSEGV" in crash and "Segmentation fault" in crash and "in misbehave" in crash
    assert by_friction[0.5]["error"] == "ValueError: bad number"
    assert "KilledWorker" in by_friction[0.6]["error"]
    assert [by_friction[f]["outcome"] for f in (0.3, 0.4, 0.5, 0.6)] == [FAULT] * 4
    assert by_friction[0.7]["outcome"] == "completed" and by_friction[0.7]["error"] is None
    assert by_friction[0.7]["peak_rss_mb"] > 10
    rows = list(csv.DictReader((tmp_path / "out" / "summary.csv").open()))
    assert [row["outcome"] for row in rows] == [FAULT] * 4 + ["completed"]


def test_resume_skips_complete_runs_and_redoes_the_rest(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "fail_once_0.5").touch()
    path = write_sweep(tmp_path, '[grid]\n"terrain.friction" = [0.3, 0.5]\n"terrain.obstacles.0.height" = [0.1, 0.2]\n')
    calls = out / "calls.log"

    def batch():
        before = len(calls.read_text().splitlines()) if calls.exists() else 0
        records = run_batch(path, out_dir=out, serial=True, runner=f"{HERE}:probe", progress_stream=io.StringIO())
        ran = [json.loads(line)["friction"] for line in calls.read_text().splitlines()[before:]]
        return records, sorted(ran)

    records, ran = batch()
    assert ran == [0.3, 0.3, 0.5, 0.5]
    assert sum(r["outcome"] == FAULT for r in records) == 1          # the first 0.5 run failed once
    records, ran = batch()
    assert ran == [0.5] and not any(r["outcome"] == FAULT for r in records)
    assert batch()[1] == []                                          # everything complete
    path.write_text(path.read_text().replace("[0.3, 0.5]", "[0.3, 0.5, 0.7]"))
    records, ran = batch()
    assert ran == [0.7, 0.7] and len(records) == 6                   # only the new runs


def test_summary_csv_and_plots(tmp_path):
    path = write_sweep(tmp_path, '[grid]\n"terrain.friction" = [0.3, 0.5]\n"terrain.obstacles.0.height" = [0.1, 0.2]\n')
    run_batch(path, out_dir=tmp_path / "out", serial=True, runner=f"{HERE}:probe", progress_stream=io.StringIO())
    rows = list(csv.DictReader((tmp_path / "out" / "summary.csv").open()))
    assert list(rows[0]) == ["run_id", "terrain.friction", "terrain.obstacles.0.height", *RESULT_COLUMNS]
    assert [(row["terrain.friction"], row["outcome"]) for row in rows] == [
        ("0.3", "timeout"), ("0.3", "timeout"), ("0.5", "completed"), ("0.5", "completed")]
    assert all(float(row["final_x"]) == 4.0 + float(row["terrain.friction"]) for row in rows)
    assert {row["obstacle_type"] for row in rows} == {"step"}
    assert [float(row["obstacle_size"]) for row in rows] == [0.1, 0.2, 0.1, 0.2]
    for name in ("success_map.png", "crossing_time.png"):
        assert (tmp_path / "out" / name).stat().st_size > 10_000
    assert all((tmp_path / "out" / row["run_id"] / "batch.json").is_file() for row in rows)


def test_crossing_time_runs_from_front_wheels_at_the_obstacle_to_rear_wheels_past_it(tmp_path):
    trajectory = tmp_path / "trajectory.csv"
    lines = ["time,x_front,x_rear"] + [f"{t / 100},{1.2 + 0.3 * t / 100},{0.3 * t / 100}" for t in range(2001)]
    trajectory.write_text("\n".join(lines) + "\n")
    ditch = [{"type": "ditch", "x": 2.5, "depth": 0.5, "width": 0.5}]
    # front wheel rim at the near edge: x_front = 2.3 at t = 3.667 s; rear rim past the far one:
    # x_rear = 3.2 at t = 10.667 s
    assert crossing_time(trajectory, ditch, wheel_radius=0.2) == pytest.approx(7.0, abs=0.011)
    assert crossing_time(trajectory, [{"type": "step", "x": 9.0, "height": 0.1}], 0.2) is None  # never left


def test_progress_line_counts_and_estimates():
    stream = io.StringIO()
    bar = BatchProgress(total=5, skipped=1, stream=stream)
    bar.update({"outcome": "completed"})
    bar.update({"outcome": FAULT})
    line = stream.getvalue().splitlines()[-1]
    assert "3/5 done, 1 failed, 2 left, ETA 0m00s" in line


def test_shipped_sweeps_expand_to_valid_runs():
    capability = expand_runs(load_sweep(REPO_ROOT / "sweeps" / "capability.toml"))
    assert {r.obstacles[0]["type"] for r in capability} == {"step", "descent", "ditch"}
    assert {r.values["terrain.friction"] for r in capability} == {0.3, 0.5, 0.7}
    steps = [r.obstacles[0]["height"] for r in capability if r.obstacles[0]["type"] == "step"]
    assert max(steps) > 0.56  # past the emergency-stop limit of the brief
    courses = expand_runs(load_sweep(REPO_ROOT / "sweeps" / "random_courses.toml"))
    assert len(courses) == 50 and len({json.dumps(r.scenario["terrain"]) for r in courses}) == 50


def test_an_existing_cluster_takes_the_same_runs_by_its_address(tmp_path):
    from dask.distributed import LocalCluster

    path = write_sweep(tmp_path, '[grid]\n"terrain.friction" = [0.3, 0.7]\n')
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster:
        records = run_batch(path, out_dir=tmp_path / "out", scheduler=cluster.scheduler_address,
                            runner=f"{HERE}:probe", progress_stream=io.StringIO())
        assert len(cluster.scheduler.workers) == 1  # the batch left the cluster as it found it
    assert [r["outcome"] for r in records] == ["timeout", "completed"]


@pytest.mark.parametrize("coupling", ["standalone", "cosim"])
def test_real_runs_of_plant_and_controller(tmp_path, coupling):
    """Two short runs through run_scenario: the batch and the run agree on their files."""
    base = REPO_ROOT / "sweeps" / "bench_base.toml"
    path = tmp_path / "real.toml"
    path.write_text(f'name = "real"\nbase = "{base}"\ncoupling = "{coupling}"\nrun_plots = false\n'
                    '[grid]\n"end_time" = [1.0]\n"terrain.friction" = [0.3, 0.7]\n')
    records = run_batch(path, out_dir=tmp_path / "out", serial=True, progress_stream=io.StringIO())
    for record in records:
        assert record["outcome"] == "timeout" and record["error"] is None
        assert record["sim_time"] == pytest.approx(1.0, abs=0.011)
        assert 0.1 < record["final_x"] < 0.3   # it drove off towards 0.3 m/s, and no farther than that allows
        run_dir = tmp_path / "out" / record["run_id"]
        summary = json.loads((run_dir / "summary.json").read_text())
        assert summary["friction"] == record["values"]["terrain.friction"] and summary["coupling"] == coupling
        assert (run_dir / "trajectory.csv").stat().st_size > 1000


def test_controller_keys_are_checked_by_the_controller_before_anything_runs(tmp_path):
    good = write_sweep(tmp_path, '[grid]\n"controller.thresholds.step_r" = [0.2, 0.3]\n')
    runs = expand_runs(load_sweep(good))
    assert [r.scenario["controller"]["thresholds"]["step_r"] for r in runs] == [0.2, 0.3]
    bad = write_sweep(tmp_path, '[grid]\n"controller.thresholds.stepr" = [0.2]\n', "bad.toml")
    with pytest.raises(ConfigError) as error:
        expand_runs(load_sweep(bad))
    assert error.value.key == "thresholds.stepr" and "bad.toml (run 0" in error.value.source


def test_dry_run_lists_the_runs_and_runs_nothing(tmp_path, capsys):
    import argparse

    from cosim.batch import add_batch_command

    parser = argparse.ArgumentParser()
    add_batch_command(parser.add_subparsers())
    path = write_sweep(tmp_path, '[grid]\n"terrain.friction" = [0.3, 0.5, 0.7]\n')
    args = parser.parse_args(["batch", str(path), "--dry-run", "--out", str(tmp_path / "out")])
    assert args.handler(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "3 runs, all valid" and "terrain.friction = 0.7" in lines[2]
    assert not (tmp_path / "out").exists()
