"""Cosim against standalone: the real-time factor of the same scenario in both couplings.

Target (issue 4): cosim reaches at least 0.9 of the standalone real-time factor on the standard
course. Runs alternate (standalone, cosim, standalone, ...) so that the machine's load falls on
both alike; medians and the ratio of medians are printed. Beside the real-time factor (simulated
over wall time, set-up included), the same ratio in CPU time of the process's main thread, where
both couplings do all their work: on a shared machine it moves less with the other processes' load.

    .venv/bin/python benchmarks/bench_cosim.py [--scenario FILE] [--end-time T] [--repeats N]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim.run import run_scenario  # noqa: E402
from interface.config import REPO_ROOT, load_toml  # noqa: E402

TARGET = 0.9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default=str(REPO_ROOT / "scenarios" / "standard_course.toml"))
    parser.add_argument("--end-time", type=float, default=None, help="cut the scenario short [s]")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scenario = load_toml(args.scenario)
    if args.end_time is not None:
        scenario["end_time"] = args.end_time
    rtf: dict[str, list[float]] = {"standalone": [], "cosim": []}
    cpu_rtf: dict[str, list[float]] = {"standalone": [], "cosim": []}  # simulated time over CPU time
    outcome = {}
    with tempfile.TemporaryDirectory() as tmp:
        run_scenario(scenario, coupling="cosim", out_dir=Path(tmp) / "warmup", plots=False)  # builds the FMUs
        for k in range(args.repeats):
            for coupling in rtf:
                cpu_start = time.thread_time()
                summary = run_scenario(scenario, coupling=coupling, out_dir=Path(tmp) / f"{coupling}-{k}",
                                       plots=False)
                cpu_rtf[coupling].append(summary["sim_time"] / (time.thread_time() - cpu_start))
                rtf[coupling].append(summary["real_time_factor"])
                outcome[coupling] = (summary["outcome"], summary["sim_time"])
    load = os.getloadavg()[0]
    print(f"scenario {scenario['name']}, {args.repeats} repeats each, alternating, load {load:.1f}")
    print(f"{'coupling':<12}{'outcome':<16}{'sim time [s]':>14}{'RTF median':>12}{'CPU RTF median':>16}  {'RTF all'}")
    for coupling, values in rtf.items():
        print(f"{coupling:<12}{outcome[coupling][0]:<16}{outcome[coupling][1]:>14.2f}"
              f"{statistics.median(values):>12.2f}{statistics.median(cpu_rtf[coupling]):>16.2f}  "
              f"{'  '.join(f'{v:.2f}' for v in values)}")
    ratio = statistics.median(rtf["cosim"]) / statistics.median(rtf["standalone"])
    cpu_ratio = statistics.median(cpu_rtf["cosim"]) / statistics.median(cpu_rtf["standalone"])
    print(f"cosim / standalone real-time factor: {ratio:.3f} (target at least {TARGET}); in CPU time: {cpu_ratio:.3f}")

if __name__ == "__main__":
    main()
