"""Terrain in 3D (issue 11) against a baseline commit: on extruded terrain this tree must give
the baseline's trajectories bit for bit, and a flat extruded scenario must cost at most 10 %
more wall time.

The baseline tree is unpacked with git archive and every run is a fresh standalone process,
alternating baseline and new (bench_plant_speed.py's runner). Compared: every column both
trajectories hold (the new tree adds y, yaw and gyro_yaw_rate); the table gives the largest
difference per case, then the medians of wall and CPU time of the flat case and their ratio,
with the load average before and after.

With --cases it runs instead the 3D cases of issue 11 with this tree's controller (standalone):
10 m straight on a 10 deg cross slope (with the heading hold; with it and the gyro's noise,
0.002 rad/s, and a 0.005 rad/s bias; and without the hold, its gains zero), a 0.30 m step at 20
and at 30 deg, a 0.10 m bump under the left wheels only (a heightmap), all at friction 0.5, and
prints outcome, lateral drift, final heading, the largest heading on the way, largest roll and
pitch.

    .venv/bin/python benchmarks/bench_terrain_3d.py [--repeats 5] [--baseline 244bf36]
    .venv/bin/python benchmarks/bench_terrain_3d.py --cases
    .venv/bin/python benchmarks/bench_terrain_3d.py --table   # step height x angle, x cross slope
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench_plant_speed import NEW_TREE, RUNNER, medians, run_once

from cosim.master.trajectory import read_trajectory

IDENTITY_CASES = (  # name, scenario file, end time [s] (None: the scenario's own)
    ("step 0.25 m", "scenarios/step_0.25.toml", 25.0),
    ("ditch 0.5 m", "scenarios/ditch_0.5.toml", 25.0),
    ("descent 0.25 m", "scenarios/descent_0.25.toml", 20.0),
    ("standard course", "scenarios/standard_course.toml", 40.0),
)
# flat.toml driven for 8 m (about 27 s simulated) instead of its 3 m (its ground ends at x = 12 m)
SPEED_CASE = ("flat, 8 m", "scenarios/flat.toml", {"goal_x": 8.0, "end_time": 60.0})
# bench_plant_speed's runner with the scenario's keys overridden (a JSON table in place of the end time)
SPEED_RUNNER = RUNNER.replace('if end_time != "None":\n    data["end_time"] = float(end_time)',
                              "data.update(json.loads(end_time))")
assert SPEED_RUNNER != RUNNER


def timed_run(tree: Path, scenario: str, overrides: dict, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", SPEED_RUNNER, str(tree), scenario, json.dumps(overrides), str(out)],
                          env=env, cwd=tree, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"run in {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def largest_difference(baseline: Path, new: Path) -> tuple[float, int, int]:
    """The largest absolute difference over the columns both hold, their number, and the rows
    of each (equal when both runs ended at the same time)."""
    old, now = read_trajectory(baseline / "trajectory.csv"), read_trajectory(new / "trajectory.csv")
    common = [name for name in old.dtype.names if name in now.dtype.names]
    rows = min(len(old), len(now))
    worst = max(float(np.max(np.abs(old[name][:rows] - now[name][:rows]))) for name in common)
    return worst, len(common), len(old) - len(now)


def left_bump_heightmap(height: float = 0.10, x0: float = 2.5, length: float = 0.6, spacing: float = 0.05) -> dict:
    """A smooth bump (sin^2 along x, flat-topped across) under the left wheels (y = +0.3 m) only."""
    xs = np.arange(x0 - 0.5, x0 + length + 0.5 + 1e-9, spacing)
    ys = np.arange(-0.2, 0.8 + 1e-9, spacing)
    along = np.where((xs >= x0) & (xs <= x0 + length), np.sin(np.pi * (xs - x0) / length) ** 2, 0.0)
    off = np.abs(ys - 0.3)
    across = np.where(off <= 0.12, 1.0, np.where(off < 0.22, np.cos(np.pi / 2 * (off - 0.12) / 0.1) ** 2, 0.0))
    return {"heights": np.round(height * across[:, None] * along[None, :], 5).tolist(), "spacing": spacing,
            "origin": [float(xs[0]), float(ys[0])]}


CROSS_SLOPE = {"cross_slope_deg": 10.0, "obstacles": []}
NOISY_GYRO = {"sensors": {"gyro_noise_std": 0.002, "gyro_bias": 0.005}}
NO_HOLD = {"controller": {"pid": {"heading": {"kp": 0.0, "ki": 0.0, "kd": 0.0}}}}
CASES_3D = (  # name, goal_x, end time, terrain (friction 0.5 added), more scenario tables
    ("10 m on a 10 deg cross slope", 10.0, 60.0, CROSS_SLOPE, {}),
    ("  gyro noise 0.002, bias 0.005", 10.0, 60.0, CROSS_SLOPE, NOISY_GYRO),
    ("  without the heading hold", 10.0, 60.0, CROSS_SLOPE, NO_HOLD),
    ("0.30 m step at 20 deg", 4.5, 90.0,
     {"obstacles": [{"type": "step", "x": 2.5, "height": 0.30, "angle_deg": 20.0}]}, {}),
    ("0.30 m step at 30 deg", 4.5, 90.0,
     {"obstacles": [{"type": "step", "x": 2.5, "height": 0.30, "angle_deg": 30.0}]}, {}),
    ("0.10 m bump, left wheels", 4.5, 60.0, {"obstacles": [], "heightmap": left_bump_heightmap()}, {}),
)


def run_3d_cases() -> None:
    from cosim.run import run_scenario

    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(f"{'case':<30} {'outcome':<15} {'time':>7} {'y end':>8} {'yaw end':>10} {'max|yaw|':>9} {'max|roll|':>9} "
          f"{'max|pitch|':>10} {'wall':>6}")
    with tempfile.TemporaryDirectory(prefix="terrain-3d-cases-") as tmp:
        for k, (name, goal_x, end_time, terrain, more) in enumerate(CASES_3D):
            scenario = {"name": f"case{k}", "end_time": end_time, "goal_x": goal_x, "speed": 0.3,
                        "terrain": {"friction": 0.5, **terrain}, **more}
            summary = run_scenario(scenario, coupling="standalone", plots=False, out_dir=Path(tmp) / f"case{k}")
            traj = read_trajectory(Path(tmp) / f"case{k}" / "trajectory.csv")
            print(f"{name:<30} {summary['outcome']:<15} {summary['sim_time']:>5.1f} s {traj['y'][-1]:>+6.3f} m "
                  f"{np.degrees(traj['yaw'][-1]):>+6.2f} deg {np.degrees(np.max(np.abs(traj['yaw']))):>5.2f} deg "
                  f"{np.degrees(summary['max_abs_roll']):>5.2f} deg "
                  f"{np.degrees(summary['max_abs_pitch']):>6.2f} deg {summary['wall_time']:>4.1f} s", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


TABLE_HEIGHTS = (0.10, 0.20, 0.30, 0.40)
TABLE_ANGLES = (0.0, 15.0, 30.0, 45.0)
TABLE_SLOPES = (5.0, 10.0, 15.0, 20.0)


def capability_table() -> None:
    """Step height x edge angle, and step height x cross slope (square edges), at friction 0.5
    with this tree's controller: outcome, largest |roll| and the heading it leaves with."""
    from cosim.run import run_scenario

    def run(terrain: dict, label: str, tmp: Path) -> str:
        scenario = {"name": "table", "end_time": 90.0, "goal_x": 4.5, "speed": 0.3,
                    "terrain": {"friction": 0.5, **terrain}}
        out = tmp / label
        summary = run_scenario(scenario, coupling="standalone", plots=False, out_dir=out)
        traj = read_trajectory(out / "trajectory.csv")
        return (f"{summary['outcome']} {np.degrees(summary['max_abs_roll']):.1f} deg, "
                f"yaw {np.degrees(traj['yaw'][-1]):+.1f} deg")

    print(f"load average before: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="terrain-3d-table-") as tmp:
        for name, values, terrain_of in (
                ("edge angle [deg]", TABLE_ANGLES,
                 lambda h, a: {"obstacles": [{"type": "step", "x": 2.5, "height": h, "angle_deg": a}]}),
                ("cross slope [deg]", TABLE_SLOPES,
                 lambda h, a: {"cross_slope_deg": a, "obstacles": [{"type": "step", "x": 2.5, "height": h}]})):
            print(f"\nstep height [m] x {name}: outcome, largest |roll|, final yaw")
            for height in TABLE_HEIGHTS:
                cells = [run(terrain_of(height, value), f"{name[:4]}-{height}-{value}", Path(tmp)) for value in values]
                print(f"  {height:.2f} m: " + " | ".join(f"{value:g}: {cell}" for value, cell in zip(values, cells)),
                      flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of the flat case per tree")
    parser.add_argument("--baseline", default="244bf36", help="commit of the baseline (default: 244bf36)")
    parser.add_argument("--skip-identity", action="store_true", help="time the flat case only")
    parser.add_argument("--cases", action="store_true", help="run the 3D cases of issue 11 instead")
    parser.add_argument("--table", action="store_true", help="the capability table in 3D instead")
    args = parser.parse_args()
    if args.cases:
        return run_3d_cases()
    if args.table:
        return capability_table()

    with tempfile.TemporaryDirectory(prefix="terrain-3d-") as tmp:
        baseline = Path(tmp) / "baseline"
        baseline.mkdir()
        archive = subprocess.run(["git", "-C", str(NEW_TREE), "archive", args.baseline], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(baseline)], input=archive, check=True)
        trees = (("baseline", baseline), ("new", NEW_TREE))
        identity = []
        for name, scenario, end_time in () if args.skip_identity else IDENTITY_CASES:
            outs = {}
            for label, tree in trees:
                outs[label] = Path(tmp) / f"{label}-{len(identity)}"
                result = run_once(tree, scenario, end_time, outs[label])
                print(f"  {name}: {label} {result['outcome']} at {result['sim_time']:.2f} s, "
                      f"x {result['final_x']:.6f}", flush=True)
            identity.append((name, *largest_difference(outs["baseline"], outs["new"])))
        load_before = os.getloadavg()
        timings = {"baseline": [], "new": []}
        name, scenario, overrides = SPEED_CASE
        for repeat in range(args.repeats):
            for label, tree in trees:
                result = timed_run(tree, scenario, overrides, Path(tmp) / f"speed-{label}-{repeat}")
                timings[label].append(result)
                print(f"  {name}: {label} {result['wall']:.2f} s wall, {result['cpu']:.2f} s CPU, "
                      f"{result['outcome']} at {result['sim_time']:.2f} s, load {os.getloadavg()[0]:.2f}", flush=True)
        load_after = os.getloadavg()
        identity.append((name, *largest_difference(Path(tmp) / "speed-baseline-0", Path(tmp) / "speed-new-0")))

    print(f"\nbaseline {args.baseline} against {NEW_TREE}")
    for case, worst, columns, row_difference in identity:
        verdict = "bit for bit" if worst == 0.0 and row_difference == 0 else f"max |difference| {worst:.3g}"
        print(f"  {case:<18} {columns} common columns: {verdict}"
              + (f", {row_difference:+d} rows" if row_difference else ""))
    wall, cpu = medians(timings, "wall"), medians(timings, "cpu")
    print(f"  {name}: medians of {args.repeats} alternating runs: wall {wall['baseline']:.2f} s baseline, "
          f"{wall['new']:.2f} s new (new/baseline {wall['new'] / wall['baseline']:.3f}); CPU "
          f"{cpu['baseline']:.2f} s, {cpu['new']:.2f} s ({cpu['new'] / cpu['baseline']:.3f})")
    print("  load average (1, 5, 15 min): before " + ", ".join(f"{x:.2f}" for x in load_before)
          + "; after " + ", ".join(f"{x:.2f}" for x in load_after))


if __name__ == "__main__":
    sys.exit(main())
