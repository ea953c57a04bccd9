"""Issue 10's climb time (cosim/climb_timing.py): a step at x = 2.5 m, from the front wheels at
the edge until the rear wheels are up, with each stage's duration, for each exchange order,
sensor latency and friction asked for; also whether the run ended as the envelope says (a step up
to 0.56 m completed, a higher one stopped with the front axle short of the wall).

    .venv/bin/python benchmarks/bench_climb.py [--heights 0.40] [--frictions 0.3,0.5,0.7]
        [--cases gauss-seidel:0,jacobi:0.02] [--stages] [--controller JSON]

Standalone coupling, in this process, one run after another (a climb takes 2-3 s of CPU); not
part of the test suite, which runs one case (tests/test_climb_timing.py)."""
from __future__ import annotations

import argparse
import json
import time

from cosim.climb_timing import run_step_climb


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--heights", default="0.40")
    parser.add_argument("--frictions", default="0.3,0.5,0.7")
    parser.add_argument("--cases", default="gauss-seidel:0,jacobi:0.02", help="order:latency, comma separated")
    parser.add_argument("--stages", action="store_true", help="print each stage's duration")
    parser.add_argument("--controller", type=json.loads, default=None,
                        help='settings overrides as JSON, e.g. \'{"speeds": {"creep": 0.2}}\'')
    args = parser.parse_args()
    for case in args.cases.split(","):
        algorithm, latency = case.split(":")
        for height in map(float, args.heights.split(",")):
            for friction in map(float, args.frictions.split(",")):
                started = time.process_time()
                r = run_step_climb(height, friction, algorithm, float(latency), controller=args.controller)
                cpu = time.process_time() - started
                shown = "-" if r["climb_time"] is None else f"{r['climb_time']:.2f} s"
                mode = sum(d for m, _, _, d in r["stages"] if m == "step_climb")
                print(f"{algorithm:12s} latency {float(latency) * 1000:3.0f} ms  step {height:.2f} m  mu {friction}: "
                      f"{r['outcome']:15s} {'ok ' if r['as_expected'] else 'BAD'} climb {shown:8s} (mode {mode:5.2f} s) "
                      f"pitch {r['max_pitch_deg']:4.1f} deg  front max {r['front_max']:.2f} m  cpu {cpu:.0f} s",
                      flush=True)
                if args.stages:
                    for mode, stage, start, duration in r["stages"]:
                        print(f"    {mode:15s} {stage}  from {start:6.2f} s  {duration:6.2f} s")


if __name__ == "__main__":
    main()
