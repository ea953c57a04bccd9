"""Plant speed: 20 s over a 0.1 m step, stepped at 10 ms as a co-simulation does, side by side
with Exudyn's own uninterrupted solve of the same model and inputs.

The wheels are driven by the kinematic tree's built-in velocity law (D gain towards a target
wheel speed), so the inputs stay constant and no Python runs inside the solver in either case.

    .venv/bin/python benchmarks/bench_plant.py [--repeats 3] [--step-sizes 0.0025,0.01]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from interface.scenario import scenario_from_dict
from plant import Plant
from plant import model as plant_model
from plant.exudyn_build import BUILD

SIM_TIME = 20.0
EXCHANGE_STEP = 0.01
WHEEL_SPEED = 1.5       # rad/s target, 0.3 m/s
WHEEL_GAIN = 20.0       # N m s/rad: up to 30 N m per wheel when stalled at the step


def make_plant(step_size: float) -> Plant:
    scenario = scenario_from_dict({
        "name": "bench: step 0.1 m", "end_time": SIM_TIME, "goal_x": 8.0,
        "terrain": {"friction": 0.7, "obstacles": [{"type": "step", "x": 2.5, "height": 0.1}]},
        "solver": {"step_size": step_size}}, source="bench_plant")
    plant = Plant(scenario)
    links = list(plant_model.WHEELS)
    gains = np.asarray(plant._mbs.GetObjectParameter(plant._model.tree, "jointDControlVector"), dtype=float)
    targets = np.zeros_like(gains)
    gains[links], targets[links] = WHEEL_GAIN, WHEEL_SPEED
    plant._mbs.SetObjectParameter(plant._model.tree, "jointDControlVector", gains)
    plant._mbs.SetObjectParameter(plant._model.tree, "jointVelocityOffsetVector", targets)
    return plant


def stepped(step_size: float) -> tuple:
    """Wall time, simulated time, final x, the number of explicitly rescued exchange steps and
    of exchange steps with the body contact switched on, the wall time after each exchange step,
    the process's CPU time (what the run got of a core shared with others), and the CPU time
    after each exchange step."""
    plant = make_plant(step_size)
    body_steps = 0
    walls, cpus = [], []
    start, cpu_start = time.perf_counter(), time.process_time()
    for _ in range(round(SIM_TIME / EXCHANGE_STEP)):
        plant.set_inputs({})
        plant.advance(EXCHANGE_STEP)
        plant.outputs()
        body_steps += plant.body_contact_on
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu_start)
    result = (walls[-1], plant.time, plant.outputs()["x"], plant.rescued_steps, body_steps, walls, cpus[-1], cpus)
    plant.close()
    return result


def uninterrupted(step_size: float) -> tuple:
    """The same for one SolveSystem call; it stops where a Newton iteration fails for good
    (the stepped plant rescues those steps), so it reports how far it got. The body contact
    stays as the plant's gate sets it at the start: off, as the stepped run shows it may."""
    plant = make_plant(step_size)
    plant._gate_body_contact(EXCHANGE_STEP)
    settings = plant._settings
    settings.timeIntegration.endTime = SIM_TIME
    settings.timeIntegration.numberOfSteps = round(SIM_TIME / step_size)
    for contact in plant._model.contacts:
        contact.UpdateContacts(plant._mbs)
    start, cpu_start = time.perf_counter(), time.process_time()
    solver = plant_model.exu.MainSolverImplicitSecondOrder()
    solver.SolveSystem(plant._mbs, settings)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    x = float(plant._mbs.systemData.GetODE2Coordinates()[0])
    reached = solver.it.currentTime
    plant.close()
    return wall, reached, x, 0, 0, [], cpu, []


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--step-sizes", default="0.0025,0.01")
    args = parser.parse_args()
    print(f"plant benchmark: {SIM_TIME:.0f} s over a 0.1 m step, GeneralizedAlpha, medians of {args.repeats}, "
          f"Exudyn build {BUILD} (EXUDYN_MODULE=regular for the range-checked one)")
    print("RTF = simulated s per wall s over the whole run; 'same span' = RTF of the 10 ms stepping "
          "over the span the uninterrupted solve reached (it stops where Newton fails for good), "
          "and the overhead compares those two; 'CPU' columns are the same with the process's CPU time "
          "instead of the wall time (the machine's cores are shared: CPU/wall shows the share the run got)")
    print(f"{'step [s]':>9} {'RTF 10 ms':>10} {'same span':>10} {'RTF solve':>10} {'overhead':>9} "
          f"{'CPU 10 ms':>10} {'CPU span':>9} {'CPU solve':>10} {'CPU over':>9} {'CPU/wall':>9} "
          f"{'reached':>8} {'reached':>8} {'x 10 ms':>8} {'x solve':>8} {'rescued':>8} {'body on':>8}")
    for step_size in (float(s) for s in args.step_sizes.split(",")):
        chunked = [stepped(step_size) for _ in range(args.repeats)]
        whole = [uninterrupted(step_size) for _ in range(args.repeats)]
        rtf_chunked = statistics.median(r[1] / r[0] for r in chunked)
        rtf_whole = statistics.median(r[1] / r[0] for r in whole)
        span = min(r[1] for r in whole)
        index = max(0, min(round(span / EXCHANGE_STEP), len(chunked[0][5])) - 1)
        rtf_span = statistics.median((index + 1) * EXCHANGE_STEP / r[5][index] for r in chunked)
        cpu_chunked = statistics.median(r[1] / r[6] for r in chunked)
        cpu_whole = statistics.median(r[1] / r[6] for r in whole)
        cpu_share = statistics.median(r[6] / r[0] for r in chunked + whole)
        cpu_span = statistics.median((index + 1) * EXCHANGE_STEP / r[7][index] for r in chunked)
        print(f"{step_size:>9.4f} {rtf_chunked:>10.2f} {rtf_span:>10.2f} {rtf_whole:>10.2f} "
              f"{rtf_whole / rtf_span - 1:>+9.0%} {cpu_chunked:>10.2f} {cpu_span:>9.2f} {cpu_whole:>10.2f} "
              f"{cpu_whole / cpu_span - 1:>+9.0%} {cpu_share:>9.2f} "
              f"{chunked[0][1]:>8.2f} {whole[0][1]:>8.2f} {chunked[0][2]:>8.3f} {whole[0][2]:>8.3f} "
              f"{chunked[0][3]:>8d} {chunked[0][4]:>8d}")


if __name__ == "__main__":
    main()
