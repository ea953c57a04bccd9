"""Plant speed (issue 13): the standalone closed loop of this tree side by side with a baseline
commit, on the standard course (160 s simulated) and a 20 s step climb.

The baseline is the tree of a fixed commit, unpacked with git archive into a temporary
directory (removed at the end) and run with PYTHONPATH pointing at it; every run is a fresh process that checks which
source tree it imported. Runs alternate (baseline, new, baseline, new, ...) so that the
machine's load falls on both alike; the table gives medians of the wall and CPU time of
run_scenario(..., coupling="standalone", plots=False) alone (no interpreter start), their
ratio, the simulated time of each and the ratio of the real-time factors (in wall and in CPU
time), and the load average before and after.

    .venv/bin/python benchmarks/bench_plant_speed.py [--repeats 3] [--baseline 04e1e17]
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

NEW_TREE = Path(__file__).resolve().parents[1]
CASES = (  # name, scenario file, end time [s] (None: the scenario's own)
    ("standard course", "scenarios/standard_course.toml", None),
    ("step climb 0.25 m, 20 s", "scenarios/step_0.25.toml", 20.0),
)
# One run in its own process: the tree it must import from, the scenario file, the end time.
RUNNER = """
import json, sys, time, tomllib
from pathlib import Path
tree, scenario, end_time, out = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
import cosim.run, plant
for module in (cosim.run, plant):
    if not Path(module.__file__).resolve().is_relative_to(tree):
        sys.exit(f"imported {module.__name__} from {module.__file__}, not from {tree}")
with open(tree / scenario, "rb") as file:
    data = tomllib.load(file)
if end_time != "None":
    data["end_time"] = float(end_time)
wall, cpu = time.perf_counter(), time.process_time()
summary = cosim.run.run_scenario(data, coupling="standalone", plots=False, out_dir=out)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
print(json.dumps({"wall": wall, "cpu": cpu, "outcome": summary["outcome"], "sim_time": summary["sim_time"],
                  "final_x": summary["final_x"], "tree": str(Path(plant.__file__).parents[1])}))
"""


def medians(runs: dict[str, list[dict]], key: str) -> dict[str, float]:
    """Per tree label, the median of `key` over its runs."""
    return {label: statistics.median(r[key] for r in results) for label, results in runs.items()}


def run_once(tree: Path, scenario: str, end_time: float | None, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", RUNNER, str(tree), scenario, str(end_time), str(out)],
                          env=env, cwd=tree, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"run in {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", default="04e1e17", help="commit of the baseline (default: 04e1e17)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="plant-speed-") as tmp:
        baseline = Path(tmp) / "baseline"
        baseline.mkdir()
        archive = subprocess.run(["git", "-C", str(NEW_TREE), "archive", args.baseline], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(baseline)], input=archive, check=True)
        load_before = os.getloadavg()
        rows = []
        for case, (name, scenario, end_time) in enumerate(CASES):
            runs = {"baseline": [], "new": []}
            for repeat in range(args.repeats):
                for label, tree in (("baseline", baseline), ("new", NEW_TREE)):
                    result = run_once(tree, scenario, end_time, Path(tmp) / f"{label}-{case}-{repeat}")
                    runs[label].append(result)
                    print(f"  {name}: {label} {result['wall']:.2f} s wall, {result['cpu']:.2f} s CPU, "
                          f"{result['outcome']} at {result['sim_time']:.2f} s, x {result['final_x']:.4f} "
                          f"({result['tree']}), load {os.getloadavg()[0]:.2f}", flush=True)
            rows.append((name, runs))
        load_after = os.getloadavg()

    print(f"\nbaseline {args.baseline} against {NEW_TREE}; medians of {args.repeats} alternating runs each")
    # the two trees' controllers may end a course at different times (an earlier emergency stop):
    # the real-time factor (simulated s per wall s) compares the plant's speed where they differ;
    # on a loaded machine the wall time is mostly waiting for a core, so the same ratio is also
    # given in CPU time
    print(f"{'case':<26} {'baseline wall':>13} {'new wall':>9} {'ratio':>6} {'baseline CPU':>13} {'new CPU':>8} "
          f"{'ratio':>6} {'simulated (baseline, new)':>26} {'RTF ratio':>9} {'CPU RTF ratio':>13}")
    for name, runs in rows:
        wall, cpu, simulated = medians(runs, "wall"), medians(runs, "cpu"), medians(runs, "sim_time")
        rtf_ratio = (simulated["new"] / wall["new"]) / (simulated["baseline"] / wall["baseline"])
        cpu_rtf_ratio = (simulated["new"] / cpu["new"]) / (simulated["baseline"] / cpu["baseline"])
        print(f"{name:<26} {wall['baseline']:>11.2f} s {wall['new']:>7.2f} s {wall['baseline'] / wall['new']:>6.2f} "
              f"{cpu['baseline']:>11.2f} s {cpu['new']:>6.2f} s {cpu['baseline'] / cpu['new']:>6.2f} "
              f"{simulated['baseline']:>14.2f} s, {simulated['new']:>6.2f} s {rtf_ratio:>9.2f} {cpu_rtf_ratio:>13.2f}")
    print("load average (1, 5, 15 min): before " + ", ".join(f"{x:.2f}" for x in load_before)
          + "; after " + ", ".join(f"{x:.2f}" for x in load_after))


if __name__ == "__main__":
    main()
