"""Issue 10's climb time: a step at x = 2.5 m, from the front wheels at the wall until the rear
wheels are up (cosim/climb_timing.py), with each stage's duration, for each exchange order and
sensor latency and friction asked for; also whether the run ended as it must (a step up to 0.56 m
completed, a higher one stopped with the front axle short of the wall).

    .venv/bin/python benchmarks/bench_climb.py [--heights 0.40] [--frictions 0.3,0.5,0.7]
        [--cases gauss-seidel:0,jacobi:0.02] [--stages]

Standalone coupling, in this process, one run after another; not part of the test suite (a climb
takes 10-40 s of CPU)."""
from __future__ import annotations

import argparse
import math
import time

import json

from controller import Controller
from cosim.climb_timing import climb_time, stage_durations
from cosim.envelope import STEP_MAX
from cosim.outcome import OutcomeMonitor
from cosim.run import controller_settings
from cosim.standalone import simulate_standalone
from interface.scenario import scenario_from_dict

STEP_X = 2.5


def climb(height: float, friction: float, algorithm: str, latency: float, end_time: float = 60.0,
          controller: dict | None = None) -> dict:
    """One run; `controller` overrides the controller's settings (a scenario's [controller] table)."""
    scenario = scenario_from_dict({"name": "climb", "end_time": end_time, "goal_x": STEP_X + 1.5, "speed": 0.3,
                                   "controller": controller or {},
                                   "terrain": {"friction": friction,
                                               "obstacles": [{"type": "step", "x": STEP_X, "height": height}]},
                                   "sensors": {"latency": latency}}, source="bench_climb")
    settings = controller_settings(scenario)
    monitor = OutcomeMonitor(goal_x=scenario.goal_x, end_time=scenario.end_time)
    rows: dict[str, list[float]] = {name: [] for name in ("time", "x_front", "x_rear", "mode", "stage", "pitch")}

    def on_row(t, row):
        rows["time"].append(t)
        for name in tuple(rows)[1:]:
            rows[name].append(row[name])
        monitor.update(t, row)

    started = time.process_time()
    simulate_standalone(scenario, Controller(settings), settings.period, on_row,
                        should_stop=lambda: monitor.outcome is not None, algorithm=algorithm)
    expected = "completed" if height <= STEP_MAX else "emergency_stop"
    front_max = max(rows["x_front"])
    as_expected = monitor.outcome == expected and (expected == "completed" or front_max < STEP_X)
    return {"outcome": monitor.outcome, "as_expected": as_expected, "front_max": front_max,
            "climb_time": climb_time(rows, STEP_X, scenario.params["vehicle"]["wheel_radius"]),
            "max_pitch_deg": math.degrees(max(abs(p) for p in rows["pitch"])),
            "stages": stage_durations(rows), "cpu": time.process_time() - started}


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
                r = climb(height, friction, algorithm, float(latency), controller=args.controller)
                shown = "-" if r["climb_time"] is None else f"{r['climb_time']:.2f} s"
                mode = sum(d for m, _, _, d in r["stages"] if m == "step_climb")
                print(f"{algorithm:12s} latency {float(latency) * 1000:3.0f} ms  step {height:.2f} m  mu {friction}: "
                      f"{r['outcome']:15s} {'ok ' if r['as_expected'] else 'BAD'} climb {shown:8s} (mode {mode:5.2f} s) "
                      f"pitch {r['max_pitch_deg']:4.1f} deg  front max {r['front_max']:.2f} m  cpu {r['cpu']:.0f} s",
                      flush=True)
                if args.stages:
                    for mode, stage, start, duration in r["stages"]:
                        print(f"    {mode:15s} {stage}  from {start:6.2f} s  {duration:6.2f} s")


if __name__ == "__main__":
    main()
