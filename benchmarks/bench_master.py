"""Master overhead per macro step, ours against libcosim and Ecos, on the same SSP directories.

Two systems, each one SSP directory that all three masters read:
- oscillator: the two-integrator oscillator of tests/test_master.py (trivial pythonfmu FMUs, one
  Real and one Integer output each, two connections);
- vehicle: the SSP a cosim run writes (scenarios/flat.toml): the plant and controller FMUs, 48
  outputs, 28 connections, the scenario bound as a String parameter.

Each figure is the median over interleaved repeats of the time per macro step of the stepping loop
alone (set-up and initialization excluded), in wall time and in CPU time of the whole process (all
its threads: Ecos steps on TBB threads); on a shared machine the CPU time moves less with the
other processes' load:
- ours, Jacobi and Gauss-Seidel, writing every output to trajectory.csv as a run does;
- libcosim (libcosimpy), its fixed-step (Jacobi) algorithm, with a last-value observer (which reads
  every variable each step, as our trajectory does) and with none;
- Ecos (ecospy), its fixed-step (Jacobi) algorithm, which steps the FMUs in parallel on TBB
  threads, with no observer;
- the floor: the FMI calls of each step (set the connected inputs, doStep, get every output, per
  FMU; the outputs copied to the inputs in Jacobi order) in a bare loop, statuses unchecked: what
  the FMUs themselves cost. A master's own overhead is its time above the floor. (Ecos reads only
  the connected outputs, and can come out below it.)
All are timed from the end of the first step (libcosim initializes in it) to the last.

Run: .venv/bin/python benchmarks/bench_master.py [--steps N] [--vehicle-steps N] [--repeats R]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

from cosim.master import Observer, read_ssp, simulate_ssp  # noqa: E402
from cosim.master.algorithm import connect  # noqa: E402
from cosim.master.slave import FmuLog, Slave  # noqa: E402
from cosim.master.ssp import ComponentSpec, write_ssp  # noqa: E402
from cosim.project_ssp import write_project_ssp  # noqa: E402
from ecos_peer import ecos_simulation  # noqa: E402
from fmus.catalog import build_test_fmus  # noqa: E402

STEP = 0.01
FLOOR = "floor: the FMI calls alone"


def oscillator_ssp(ssp_dir: Path, n_steps: int) -> Path:
    fmus = build_test_fmus(REPO / "fmu" / "build" / "test-fmus")
    real, integer = (lambda n: SimpleNamespace(name=n, type="Real")), (lambda n: SimpleNamespace(name=n, type="Integer"))
    components = [ComponentSpec(name, fmus["integrator"], [real("u")], [real("x"), integer("steps")],
                                {"gain": gain, "x0": x0}) for name, gain, x0 in (("a", 1.0, 1.0), ("b", -1.0, 0.0))]
    return write_ssp(ssp_dir, components, connections=[("a", "x", "b", "u"), ("b", "x", "a", "u")],
                     step_size=STEP, stop_time=n_steps * STEP)


def vehicle_ssp(ssp_dir: Path, n_steps: int) -> Path:
    return write_project_ssp(ssp_dir, (REPO / "scenarios" / "flat.toml").read_text(), stop_time=n_steps * STEP,
                             step_size=STEP)


def now() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def per_step(start: tuple[float, float], end: tuple[float, float], n_steps: int) -> tuple[float, float]:
    """Wall and CPU seconds per step between two `now()`."""
    return (end[0] - start[0]) / n_steps, (end[1] - start[1]) / n_steps


def ours(ssp: Path, out_dir: Path, n_steps: int, algorithm: str) -> tuple[float, float]:
    """From the end of the first step to the last, as for the peers (whose first step initializes)."""
    stamps = []

    class Stamps(Observer):  # told of the initial row and of every step
        def step_complete(self, t, values):
            stamps.append(now())

    summary = simulate_ssp(ssp, algorithm=algorithm, out_dir=out_dir, observers=(Stamps(),))
    assert summary["outcome"] == "completed" and len(stamps) == n_steps + 1, summary
    return per_step(stamps[1], stamps[-1], n_steps - 1)


def libcosim(ssp: Path, n_steps: int, observe: bool) -> tuple[float, float]:
    execution = CosimExecution.from_ssp_file(str(ssp))
    if observe:
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
    assert execution.step(1)  # initialization happens in the first step
    start = now()
    assert execution.step(n_steps - 1)
    end = now()
    del execution
    return per_step(start, end, n_steps - 1)


def ecos(ssp: Path, n_steps: int) -> tuple[float, float]:
    simulation = ecos_simulation(ssp)
    try:
        simulation.step(1)
        start = now()
        simulation.step(n_steps - 1)
        end = now()
        simulation.terminate()
    finally:
        simulation.free()
    return per_step(start, end, n_steps - 1)


def floor(ssp: Path, unzip_root: Path, n_steps: int) -> tuple[float, float]:
    """The FMI calls of the system's steps in Jacobi order, loaded and initialized as our master does
    (its Slave and connections), issued in a bare loop."""
    system = read_ssp(ssp)
    slaves = {c.name: Slave(c, c.source, FmuLog()) for c in system.components}
    for slave in slaves.values():
        slave.load(unzip_root)
    routes = [(r.source, r.source_index, r.target, r.target_index) for r in connect(system, slaves)]
    for component in system.components:
        slave = slaves[component.name]
        slave.fmu.setupExperiment(startTime=system.start_time)
        slave.set_parameters(component.parameters)
        slave.fmu.enterInitializationMode()
        slave.fmu.exitInitializationMode()
    calls = []  # per slave: (instance, its fmi2Set* calls, fmi2DoStep, its fmi2Get* calls)
    for slave in slaves.values():
        library = slave.fmu.dll
        sets = [(getattr(library, f"fmi2Set{kind}"), vrs, len(names), values)
                for kind, (names, vrs, values, _) in slave.inp.items()]
        gets = [(getattr(library, f"fmi2Get{kind}"), vrs, len(names), values)
                for kind, (names, vrs, values, _) in slave.out.items()]
        calls.append((slave.fmu.component, sets, library.fmi2DoStep, gets))
    for component, _, _, gets in calls:  # the initial outputs, which the first step's inputs copy
        for get, vrs, n, values in gets:
            get(component, vrs, n, values)
    t = system.start_time
    start = None
    for n in range(n_steps):
        if n == 1:  # timed from the end of the first step, as the masters are
            start = now()
        for source, i, target, j in routes:
            target[j] = source[i]
        for component, sets, do_step, _ in calls:
            for set_values, vrs, n, values in sets:
                set_values(component, vrs, n, values)
        for component, _, do_step, _ in calls:
            do_step(component, t, STEP, 1)
        for component, _, _, gets in calls:
            for get, vrs, n, values in gets:
                get(component, vrs, n, values)
        t += STEP
    end = now()
    for slave in slaves.values():
        slave.close()
    return per_step(start, end, n_steps - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help="macro steps of the oscillator")
    parser.add_argument("--vehicle-steps", type=int, default=300, help="macro steps of the vehicle")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory(prefix="bench-master-") as tmp:
        tmp = Path(tmp)
        os.environ["TMPDIR"] = str(tmp)  # Ecos unpacks its FMUs there
        systems = {"oscillator": (oscillator_ssp(tmp / "oscillator", args.steps), args.steps),
                   "vehicle": (vehicle_ssp(tmp / "vehicle", args.vehicle_steps), args.vehicle_steps)}
        runs = {
            "ours, jacobi (trajectory.csv written)": lambda ssp, n, i: ours(ssp, tmp / f"j{i}", n, "jacobi"),
            "ours, gauss-seidel (trajectory.csv written)": lambda ssp, n, i: ours(ssp, tmp / f"g{i}", n,
                                                                                  "gauss-seidel"),
            "libcosim, last-value observer": lambda ssp, n, i: libcosim(ssp, n, observe=True),
            "libcosim, no observer": lambda ssp, n, i: libcosim(ssp, n, observe=False),
            "Ecos, no observer": lambda ssp, n, i: ecos(ssp, n),
            FLOOR: lambda ssp, n, i: floor(ssp, tmp / f"floor{i}", n),
        }
        samples = {(system, name): [] for system in systems for name in runs}  # (wall, CPU) [us] per step
        for i in range(args.repeats):  # interleaved, so that machine load falls on all alike
            for system, (ssp, n_steps) in systems.items():
                for name, run in runs.items():
                    samples[system, name].append([t * 1e6 for t in run(ssp, n_steps, f"{system}-{i}")])
    print(f"macro steps of {STEP} s, median of {args.repeats} interleaved repeats, load {os.getloadavg()[0]:.1f}")
    for system, (_, n_steps) in systems.items():
        print(f"\n{system}, {n_steps} steps; us per step")
        print(f"{'':46s} {'wall':>8s} {'min':>8s} {'max':>8s} {'CPU':>8s} {'min':>8s} {'CPU above floor':>16s}")
        cpu = {name: statistics.median(c for _, c in samples[system, name]) for name in runs}
        for name in runs:
            walls, cpus = zip(*samples[system, name])
            print(f"{name:46s} {statistics.median(walls):8.1f} {min(walls):8.1f} {max(walls):8.1f} "
                  f"{cpu[name]:8.1f} {min(cpus):8.1f} {cpu[name] - cpu[FLOOR]:16.1f}")
        ours_jacobi = cpu["ours, jacobi (trajectory.csv written)"]
        for peer in ("libcosim, last-value observer", "libcosim, no observer", "Ecos, no observer"):
            above = cpu[peer] - cpu[FLOOR]
            print(f"CPU ratio ours (Jacobi) / {peer}: per step {ours_jacobi / cpu[peer]:.2f}, above the floor "
                  + (f"{(ours_jacobi - cpu[FLOOR]) / above:.2f}" if above > 0 else "n/a (the peer is below the floor)"))

if __name__ == "__main__":
    main()
