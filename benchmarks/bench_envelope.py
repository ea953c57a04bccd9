"""The targets of issue 10 on today's controller: the capability matrix (sweeps/capability.toml) x
exchange order {gauss-seidel, jacobi} x sensor latency {0, 10, 20 ms} x friction {0.3, 0.5, 0.7},
and the dense courses (sweeps/dense_courses.toml). Prints, per case, whether it ended as the
envelope (cosim/envelope.py, docs/envelope.md) says it must: completed inside it, an emergency
stop with the front axle short of the edge outside it; the largest body pitch against the static
tipping angle of the frame's configuration at that moment (interface.vehicle.tipping_pitch, less
its margin); and for each emergency stop the obstacle it stopped at, inside or outside the envelope.
Where the study has not settled an obstacle, either ending (completed, or a stop short of the
edge) counts as expected.

    .venv/bin/python benchmarks/bench_envelope.py [--part capability|dense|both] [--workers 2]
        [--out ./results/batch/envelope] [--obstacles 0,3,12] [--frictions 0.3,0.5,0.7]
        [--latencies 0,0.01,0.02] [--algorithms gauss-seidel,jacobi] [--dense-count 200] [--report-only]

Not part of the test suite: 342 capability runs and 200 courses take hours of CPU. The runs go
through cosim.batch into --out: a second call skips the runs already complete (the same code),
so a subset can be run first and the rest later; the table is printed from what is there.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from cosim.batch import RECORD_FILE, Run, expand_runs, load_sweep, run_batch
from cosim.envelope import classify_course, course_inside
from controller.modes import STAGES
from controller.settings import DEFAULT_SETTINGS
from cosim.master.trajectory import read_trajectory
from interface.config import load_toml
from interface.resources import data_file
from interface.scenario import obstacle_end
from interface.signals import MODES
from interface.vehicle import TIPPING_MARGIN, load_vehicle, tipping_pitch

CAPABILITY = data_file("sweeps", "capability.toml")
DENSE = data_file("sweeps", "dense_courses.toml")
EMERGENCY_STOP = MODES.index("emergency_stop")
PLACE = {True: "inside the envelope", False: "outside the envelope", None: "not settled by the study"}
# One letter per run in the capability table.
LETTERS = {"as expected": ".", "completed": "C", "emergency_stop": "S", "stop past the edge": "E",
           "timeout": "T", "tipped_over": "X", "fault": "F"}


@dataclasses.dataclass
class Result:
    run: Run
    outcome: str
    verdict: str                 # as expected, or what happened instead (a key of LETTERS)
    max_pitch: float             # [rad], either sign
    tipping_margin: float        # [rad] smallest (static tipping angle - margin - |pitch|) over the run
    stop: str | None             # for an emergency stop: where, at which obstacle, inside or outside
    stage: str | None            # for a run that did not complete: the stage it failed in (failed_stage)


def tipping_margins(rows, vehicle) -> np.ndarray:
    """Per row: the static tipping angle of the frame's configuration in the direction it leans,
    less TIPPING_MARGIN, less the body pitch; < 0 where the pitch passed the limit."""
    margins = np.empty(len(rows))
    for i, (pitch, bend, front, rear) in enumerate(zip(rows["pitch"], rows["bend_angle"], rows["ext_front"],
                                                      rows["ext_rear"])):
        nose_up, nose_down = tipping_pitch(vehicle, bend, front, rear)
        margins[i] = (nose_up if pitch >= 0 else nose_down) - TIPPING_MARGIN - abs(pitch)
    return margins


def failed_stage(rows, end: int, stage_timeout: float) -> str:
    """The controller's mode and stage at row `end` (the last before the emergency stop, or the
    run's last) and how long it had run: a stage that ran its stage_timeout never saw its end
    condition; a shorter one decided the stop itself (or the vehicle tipped or stalled in it)."""
    mode, stage = int(rows["mode"][end]), int(rows["stage"][end])
    elsewhere = np.flatnonzero((rows["mode"][:end + 1] != mode) | (rows["stage"][:end + 1] != stage))
    start = int(elsewhere[-1]) + 1 if len(elsewhere) else 0
    duration = float(rows["time"][end] - rows["time"][start])
    stages = STAGES.get(mode, ())
    name = f"{MODES[mode]}/{stages[stage].name}" if 0 <= stage < len(stages) else f"mode {mode} stage {stage}"
    timed_out = MODES[mode] not in ("nominal", "emergency_stop") and duration >= stage_timeout - 0.05
    return f"in {name} after {duration:.1f} s" + (" (its stage timeout)" if timed_out else "")


def judge(run: Run, record: dict, out: Path, vehicle: dict) -> Result:
    outcome = record["outcome"] or "fault"
    verdicts = classify_course(run.obstacles)
    inside = course_inside(verdicts)
    try:
        rows = read_trajectory(out / run.run_id / "trajectory.csv")
    except (OSError, ValueError):  # the run left no rows (a fault before its first step)
        return Result(run, outcome, "fault", math.nan, math.nan, None, None)
    margins = tipping_margins(rows, vehicle)
    max_pitch = float(rows["pitch"][np.argmax(np.abs(rows["pitch"]))])
    stop = stage = None
    front_short = True
    stage_timeout = {**load_toml(DEFAULT_SETTINGS), **run.scenario.get("controller", {})}["stage_timeout"]
    if outcome != "completed":
        stops = np.flatnonzero(rows["mode"] == EMERGENCY_STOP)
        stage = failed_stage(rows, max(int(stops[0]) - 1, 0) if len(stops) else len(rows["time"]) - 1, stage_timeout)
    if outcome == "emergency_stop":
        first = int(np.flatnonzero(rows["mode"] == EMERGENCY_STOP)[0])
        x_front = float(rows["x_front"][first])
        r = run.wheel_radius
        ahead = [i for i, o in enumerate(run.obstacles) if obstacle_end(o) > x_front - r]
        index = ahead[0] if ahead else len(run.obstacles) - 1
        obstacle, verdict = run.obstacles[index], verdicts[index]
        front_short = float(rows["x_front"][first:].max()) < obstacle["x"]
        stop = (f"stopped at t = {rows['time'][first]:.1f} s, front axle at x = {x_front:.2f} m "
                f"({'short of' if front_short else 'past'} the edge at {obstacle['x']:.2f} m), obstacle {index}: "
                f"{verdict.why} -> {PLACE[verdict.inside]}")
    if outcome == "completed":
        verdict_text = "as expected" if inside is not False else outcome
    elif outcome == "emergency_stop":
        verdict_text = "stop past the edge" if not front_short else "as expected" if inside is not True else outcome
    else:
        verdict_text = outcome
    return Result(run, outcome, verdict_text, max_pitch, float(margins.min()), stop, stage)


def capability_sweep(args) -> object:
    sweep = load_sweep(CAPABILITY)
    obstacles = sweep.grid["terrain.obstacles.0"]
    if args.obstacles:
        obstacles = [obstacles[int(i)] for i in args.obstacles.split(",")]
    grid = {"terrain.obstacles.0": obstacles, "terrain.friction": floats(args.frictions),
            "sensors.latency": floats(args.latencies), "algorithm": args.algorithms.split(",")}
    return dataclasses.replace(sweep, name="envelope_capability", grid=grid, run_plots=False)


def dense_sweep(args) -> object:
    sweep = load_sweep(DENSE)
    return dataclasses.replace(sweep, random_count=args.dense_count, run_plots=False)


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def run_part(sweep, out: Path, workers: int, vehicle: dict, report_only: bool) -> list[Result]:
    runs = expand_runs(sweep)
    if report_only:  # the runs complete in `out` so far (their batch.json), none started
        saved = [(run, out / run.run_id / RECORD_FILE) for run in runs]
        done = [(run, json.loads(path.read_text())) for run, path in saved if path.is_file()]
        print(f"{sweep.name}: {len(done)} of {len(runs)} runs complete in {out} (a run's id includes the code's"
              " version: runs of other code are not counted)", file=sys.stderr)
        return [judge(run, record, out, vehicle) for run, record in done]
    print(f"{sweep.name}: {len(runs)} runs into {out}", file=sys.stderr, flush=True)
    records = run_batch(sweep, out_dir=out, workers=workers)
    return [judge(run, record, out, vehicle) for run, record in zip(runs, records)]


def describe(obstacle: dict) -> str:
    sizes = ", ".join(f"{k} {v}" for k, v in obstacle.items() if k not in ("type", "x"))
    return f"{obstacle['type']} {sizes}"


def print_capability(results: list[Result], args) -> None:
    frictions, latencies, algorithms = floats(args.frictions), floats(args.latencies), args.algorithms.split(",")
    columns = [(a, lat) for a in algorithms for lat in latencies]
    by_case = {}
    for result in results:
        values = result.run.values
        key = (values["algorithm"], values["sensors.latency"])
        case = describe(values["terrain.obstacles.0"])
        by_case.setdefault(case, {}).setdefault(key, {})[values["terrain.friction"]] = result
    print("\nCapability matrix: one letter per friction " + "/".join(f"{f}" for f in frictions)
          + "; . as the envelope expects, C completed (expected a stop), S emergency stop, E stop with the front"
          " axle past the edge, T timeout, X tipped over, F fault")
    header = f"{'case':<34} {'envelope':<8} " + " ".join(f"{a[:5]}+{lat * 1000:.0f}ms".ljust(max(8, len(frictions)))
                                                       for a, lat in columns) + "  max pitch  tip margin"
    print(header)
    for case, cells in by_case.items():
        sample = next(iter(next(iter(cells.values())).values()))
        inside = {True: "inside", False: "outside", None: "open"}[course_inside(classify_course(sample.run.obstacles))]
        letters = []
        for column in columns:
            by_friction = cells.get(column, {})
            letters.append("".join(LETTERS[by_friction[f].verdict] if f in by_friction else " " for f in frictions)
                           .ljust(max(8, len(frictions))))
        all_results = [r for c in cells.values() for r in c.values()]
        pitch = max(abs(r.max_pitch) for r in all_results)
        margin = min(r.tipping_margin for r in all_results)
        print(f"{case:<34} {inside:<8} {' '.join(letters)}  {math.degrees(pitch):6.1f} deg"
              f"  {math.degrees(margin):6.1f} deg")
    print_totals(results)


def print_totals(results: list[Result]) -> None:
    expected = sum(r.verdict == "as expected" for r in results)
    print(f"\n{expected} of {len(results)} as expected ({100 * expected / max(len(results), 1):.1f} %); "
          + ", ".join(f"{n} {v}" for v, n in Counter(r.verdict for r in results).items() if v != "as expected"))
    by_column = Counter()
    totals = Counter()
    for r in results:
        key = (r.run.algorithm, r.run.scenario.get("sensors", {}).get("latency", 0.0))
        totals[key] += 1
        by_column[key] += r.verdict == "as expected"
    for key in sorted(totals):
        print(f"  {key[0]:<12} latency {key[1] * 1000:4.0f} ms: {by_column[key]:3d} of {totals[key]:3d} as expected")
    if not results:  # --report-only before any run of this code has finished
        return
    worst = min(results, key=lambda r: r.tipping_margin)
    print(f"largest |pitch| {math.degrees(max(abs(r.max_pitch) for r in results)):.1f} deg; smallest margin to the "
          f"static tipping angle less {math.degrees(TIPPING_MARGIN):.0f} deg: {math.degrees(worst.tipping_margin):.1f} deg "
          f"(run {worst.run.run_id}); {sum(r.tipping_margin < 0 for r in results)} runs below it")
    stops = [r for r in results if r.stop]
    if stops:
        print("\nEmergency stops:")
        for r in stops:
            print(f"  {r.run.run_id} {values_text(r.run)}: {r.stop}; {r.stage}")


def values_text(run: Run) -> str:
    parts = []
    for key, value in run.values.items():
        if key == "terrain.obstacles.0":
            continue
        parts.append(f"{key.split('.')[-1]}={value}")
    return " ".join(parts)


def print_dense(results: list[Result]) -> None:
    print("\nDense courses: completed, emergency stops, others")
    completed = sum(r.outcome == "completed" for r in results)
    print(f"{completed} of {len(results)} completed ({100 * completed / max(len(results), 1):.1f} %), "
          + ", ".join(f"{n} {o}" for o, n in Counter(r.outcome for r in results).items()))
    for r in results:
        if r.verdict != "as expected" and not r.stop:
            print(f"  {r.run.run_id} {values_text(r.run)}: {r.outcome} {r.stage or ''}")
    failed = Counter(r.stage.split(" after ")[0] + (" (stage timeout)" if "timeout)" in r.stage else "")
                     for r in results if r.stage)
    print("Where the runs that did not complete failed (the stage before the emergency stop, or the last): "
          + "; ".join(f"{stage} {n}" for stage, n in failed.most_common()))
    print_totals(results)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("capability", "dense", "both"), default="both")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=str(Path.cwd() / "results" / "batch" / "envelope"))
    parser.add_argument("--obstacles", help="indices into capability.toml's obstacle list (default: all 19)")
    parser.add_argument("--frictions", default="0.3,0.5,0.7")
    parser.add_argument("--latencies", default="0,0.01,0.02", help="sensors.latency values [s]")
    parser.add_argument("--algorithms", default="gauss-seidel,jacobi")
    parser.add_argument("--dense-count", type=int, default=200)
    parser.add_argument("--report-only", action="store_true", help="print the table of the runs complete so far")
    args = parser.parse_args()
    vehicle = load_vehicle()["vehicle"]
    out = Path(args.out)
    if args.part in ("capability", "both"):
        print_capability(run_part(capability_sweep(args), out / "capability", args.workers, vehicle,
                                  args.report_only), args)
    if args.part in ("dense", "both"):
        print_dense(run_part(dense_sweep(args), out / "dense", args.workers, vehicle, args.report_only))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
