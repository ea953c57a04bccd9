"""Master overhead per macro step, ours against libcosim, on the same SSP of trivial FMUs.

The system is the two-integrator oscillator of tests/test_master.py (pythonfmu FMUs, one Real and
one Integer output each, two connections). Each figure is the median over repeats of the wall time
per macro step of the stepping loop alone (set-up and initialization excluded):

- ours, Jacobi and Gauss-Seidel, writing every output to trajectory.csv as a run does;
- libcosim (libcosimpy), its fixed-step (Jacobi) algorithm, with a last-value observer (which reads
  every variable each step, as our trajectory does) and with no observer;
- the floor: the same FMI calls (set inputs, doStep, get outputs) issued in a bare loop, i.e. what
  the FMUs themselves cost; a master's overhead is its time above this.

Run: .venv/bin/python benchmarks/bench_master.py [--steps N] [--repeats R]
"""
from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

from cosim.master import Observer, simulate_ssp  # noqa: E402
from cosim.master.ssp import ComponentSpec, write_ssp  # noqa: E402
from fmus.catalog import build_test_fmus  # noqa: E402

STEP = 0.01


def oscillator_ssp(fmus: dict[str, Path], ssp_dir: Path, n_steps: int) -> Path:
    real, integer = (lambda n: SimpleNamespace(name=n, type="Real")), (lambda n: SimpleNamespace(name=n, type="Integer"))
    components = [ComponentSpec(name, fmus["integrator"], [real("u")], [real("x"), integer("steps")],
                                {"gain": gain, "x0": x0}) for name, gain, x0 in (("a", 1.0, 1.0), ("b", -1.0, 0.0))]
    return write_ssp(ssp_dir, components, connections=[("a", "x", "b", "u"), ("b", "x", "a", "u")],
                     step_size=STEP, stop_time=n_steps * STEP)


def ours(ssp: Path, out_dir: Path, n_steps: int, algorithm: str) -> float:
    """Seconds per step between the first and the last completed step."""
    stamps = []

    class Stamps(Observer):
        def step_complete(self, t, values):
            stamps.append(time.perf_counter())

    summary = simulate_ssp(ssp, algorithm=algorithm, out_dir=out_dir, observers=(Stamps(),))
    assert summary["outcome"] == "completed" and len(stamps) == n_steps, summary
    return (stamps[-1] - stamps[0]) / (n_steps - 1)


def libcosim(ssp: Path, n_steps: int, observe: bool) -> float:
    execution = CosimExecution.from_ssp_file(str(ssp))
    if observe:
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
    assert execution.step(1)  # initialization happens in the first step
    start = time.perf_counter()
    assert execution.step(n_steps - 1)
    elapsed = time.perf_counter() - start
    del execution
    return elapsed / (n_steps - 1)


def floor(fmu_path: Path, unzip_root: Path, n_steps: int) -> float:
    """The FMI calls of one macro step, two FMUs, no master: set u, doStep, get x and steps."""
    model = read_model_description(str(fmu_path))
    refs = {v.name: v.valueReference for v in model.modelVariables}
    slaves = []
    for name in ("a", "b"):
        slave = FMU2Slave(guid=model.guid, unzipDirectory=extract(str(fmu_path), str(unzip_root / name)),
                          modelIdentifier=model.coSimulation.modelIdentifier, instanceName=name)
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slaves.append(slave)
    f = slaves[0]._functions
    get_real, get_int, set_real, do_step = f["fmi2GetReal"], f["fmi2GetInteger"], f["fmi2SetReal"], f["fmi2DoStep"]
    u_ref, x_ref, steps_ref = ((ctypes.c_uint * 1)(refs[n]) for n in ("u", "x", "steps"))
    values = [(ctypes.c_double * 1)(), (ctypes.c_int * 1)()]
    t = 0.0
    start = time.perf_counter()
    for _ in range(n_steps):
        for slave in slaves:
            set_real(slave.component, u_ref, 1, values[0])
            do_step(slave.component, t, STEP, 1)
            get_real(slave.component, x_ref, 1, values[0])
            get_int(slave.component, steps_ref, 1, values[1])
        t += STEP
    elapsed = time.perf_counter() - start
    for slave in slaves:
        slave.terminate()
        slave.fmi2FreeInstance(slave.component)  # the library stays loaded, as in cosim.master
    return elapsed / n_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory(prefix="bench-master-") as tmp:
        tmp = Path(tmp)
        fmus = build_test_fmus(REPO / "fmu" / "build" / "test-fmus")
        ssp = oscillator_ssp(fmus, tmp / "ssp", args.steps)
        runs = {
            "ours, jacobi (trajectory.csv written)": lambda i: ours(ssp, tmp / f"j{i}", args.steps, "jacobi"),
            "ours, gauss-seidel (trajectory.csv written)": lambda i: ours(ssp, tmp / f"g{i}", args.steps,
                                                                         "gauss-seidel"),
            "libcosim, last-value observer": lambda i: libcosim(ssp, args.steps, observe=True),
            "libcosim, no observer": lambda i: libcosim(ssp, args.steps, observe=False),
            "floor: the FMI calls alone": lambda i: floor(fmus["integrator"], tmp / f"floor{i}", args.steps),
        }
        samples = {name: [] for name in runs}
        for i in range(args.repeats):  # interleaved, so that machine load falls on all alike
            for name, run in runs.items():
                samples[name].append(run(i) * 1e6)
    medians = {name: statistics.median(values) for name, values in samples.items()}
    base = medians["floor: the FMI calls alone"]
    print(f"2 trivial pythonfmu FMUs, {args.steps} macro steps of {STEP} s, median of {args.repeats} repeats")
    print(f"{'':46s} {'us/step':>9s} {'min':>8s} {'max':>8s} {'above floor':>12s}")
    for name, values in samples.items():
        print(f"{name:46s} {medians[name]:9.1f} {min(values):8.1f} {max(values):8.1f} {medians[name] - base:12.1f}")
    ours_jacobi = medians["ours, jacobi (trajectory.csv written)"]
    theirs = medians["libcosim, last-value observer"]
    print(f"ratio ours/libcosim, per step (Jacobi, all variables read): {ours_jacobi / theirs:.2f}")
    print(f"ratio ours/libcosim, overhead above the floor: {(ours_jacobi - base) / (theirs - base):.2f}")
    print(f"ratio ours/libcosim without observer, per step: {ours_jacobi / medians['libcosim, no observer']:.2f}")


if __name__ == "__main__":
    main()
