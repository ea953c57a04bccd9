"""Terrain in 3D (issue 11) against a baseline commit: on extruded terrain this tree must give
the baseline's trajectories bit for bit, and a flat extruded scenario must cost at most 10 %
more wall time.

The baseline tree is unpacked with git archive and every run is a fresh standalone process,
alternating baseline and new (bench_plant_speed.py's runner). Compared: every column both
trajectories hold (the new tree adds y, yaw and gyro_yaw_rate); the table gives the largest
difference per case, then the medians of wall and CPU time of the flat case and their ratio,
with the load average before and after.

    .venv/bin/python benchmarks/bench_terrain_3d.py [--repeats 5] [--baseline 244bf36]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench_plant_speed import NEW_TREE, RUNNER, run_once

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of the flat case per tree")
    parser.add_argument("--baseline", default="244bf36", help="commit of the baseline (default: 244bf36)")
    parser.add_argument("--skip-identity", action="store_true", help="time the flat case only")
    args = parser.parse_args()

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
    wall = {label: statistics.median(r["wall"] for r in runs) for label, runs in timings.items()}
    cpu = {label: statistics.median(r["cpu"] for r in runs) for label, runs in timings.items()}
    print(f"  {name}: medians of {args.repeats} alternating runs: wall {wall['baseline']:.2f} s baseline, "
          f"{wall['new']:.2f} s new (new/baseline {wall['new'] / wall['baseline']:.3f}); CPU "
          f"{cpu['baseline']:.2f} s, {cpu['new']:.2f} s ({cpu['new'] / cpu['baseline']:.3f})")
    print("  load average (1, 5, 15 min): before " + ", ".join(f"{x:.2f}" for x in load_before)
          + "; after " + ", ".join(f"{x:.2f}" for x in load_after))


if __name__ == "__main__":
    sys.exit(main())
