"""The FMU builder and the project's FMUs: clean validation, reuse of unchanged builds, the signal
interface exactly, each FMU alone in fmpy, and plant with controller under the master."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from pythonfmu import FmuBuilder

from cosim.master import simulate_ssp
from cosim.master.trajectory import read_trajectory
from fmu.build import PROJECT_FMUS, build_fmu, build_fmus
from fmu.project_ssp import write_project_ssp
from fmus.catalog import PORTS, SOURCES, build_test_fmus
from interface.config import REPO_ROOT, parse_toml
from interface.signals import (COMMANDS, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS,
                               SENSORS)
from interface.vehicle import load_vehicle

FLAT = REPO_ROOT / "scenarios" / "flat.toml"
INTERFACES = {"Plant": (PLANT_INPUTS, PLANT_OUTPUTS), "PlantFine": (PLANT_INPUTS, PLANT_OUTPUTS),
              "Controller": (CONTROLLER_INPUTS, CONTROLLER_OUTPUTS),
              "BaselineController": (CONTROLLER_INPUTS, CONTROLLER_OUTPUTS)}
PARAMETERS = {"Plant": {"scenario", "vehicle", "integrator", "solver_step_size"},
              "Controller": {"scenario", "vehicle", "settings"}}
PARAMETERS["PlantFine"], PARAMETERS["BaselineController"] = PARAMETERS["Plant"], PARAMETERS["Controller"]


class _BuiltOnDemand(dict):
    """name -> FMU path, each built (or reused) the first time it is asked for."""

    def __init__(self, out_dir):
        super().__init__()
        self.out_dir = out_dir

    def __missing__(self, name):
        self[name] = build_fmus(self.out_dir, [name])[name]
        return self[name]


@pytest.fixture(scope="session")
def project_fmus(request):
    return _BuiltOnDemand(request.config.cache.mkdir("project-fmus"))


def test_raw_pythonfmu_output_fails_validation_and_ours_passes(tmp_path):
    build_test_fmus(tmp_path)  # puts fmu_ports where the builder can import it
    raw = FmuBuilder.build_FMU(SOURCES / "integrator.py", dest=tmp_path / "raw.fmu", project_files=[PORTS])
    assert any("InitialUnknowns" in problem for problem in validate_fmu(str(raw)))
    ours = build_fmu(SOURCES / "integrator.py", tmp_path / "ours.fmu", [PORTS])
    assert validate_fmu(str(ours)) == []


def test_a_build_is_reused_until_a_source_changes(tmp_path):
    script = tmp_path / "integrator.py"
    shutil.copy(SOURCES / "integrator.py", script)
    fmu_path = build_fmu(script, tmp_path / "out" / "Integrator.fmu", [PORTS])
    built = fmu_path.stat().st_mtime_ns
    assert build_fmu(script, fmu_path, [PORTS]).stat().st_mtime_ns == built
    script.write_text(script.read_text().replace('description = "', 'description = "changed: '))
    assert build_fmu(script, fmu_path, [PORTS]).stat().st_mtime_ns != built
    assert "changed: " in zipfile.ZipFile(fmu_path).read("modelDescription.xml").decode()


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_project_fmus_validate_and_expose_exactly_the_signal_interface(project_fmus, name):
    path = project_fmus[name]
    assert validate_fmu(str(path)) == []
    variables = fmpy.read_model_description(str(path)).modelVariables
    inputs, outputs = INTERFACES[name]
    by = {kind: [(v.name, v.type) for v in variables if v.causality == kind] for kind in ("input", "output")}
    assert by["input"] == [(s.name, s.type) for s in inputs]
    assert by["output"] == [(s.name, s.type) for s in outputs]
    assert {v.name for v in variables if v.causality == "parameter"} == PARAMETERS[name]
    # the project packages travel inside, so the FMU runs away from this repository
    files = zipfile.ZipFile(path).namelist()
    assert "resources/interface/signals.py" in files and "resources/vehicles/reference.toml" in files


def test_plant_fmu_runs_alone_in_fmpy_and_stands_on_its_wheels(project_fmus):
    result = fmpy.simulate_fmu(str(project_fmus["Plant"]), stop_time=0.3, step_size=0.01, output_interval=0.01,
                               start_values={"scenario": FLAT.read_text()},
                               output=["z", "pitch", *[f"fn_{i}" for i in range(1, 7)]])
    vehicle = load_vehicle()["vehicle"]
    weight = 9.81 * (3 * vehicle["module_mass"] + 6 * vehicle["wheel_mass"])
    last = result[-1]
    total_normal_force = sum(last[f"fn_{i}"] for i in range(1, 7))
    assert total_normal_force == pytest.approx(weight, rel=0.05)
    assert abs(last["pitch"]) < 0.01


def test_controller_fmu_runs_alone_in_fmpy_and_stays_nominal_on_flat_readings(project_fmus):
    r = load_vehicle()["vehicle"]["wheel_radius"]
    # On flat ground a beam at angle theta below a level module axis at wheel-centre height meets
    # the ground after r / sin(theta).
    flat_ranges = {"range_1": r / np.sin(np.radians(30)), "range_2": r / np.sin(np.radians(45)),
                   "range_3": r / np.sin(np.radians(45))}
    for name in ("Controller", "BaselineController"):
        result = fmpy.simulate_fmu(str(project_fmus[name]), stop_time=0.2, step_size=0.01, output_interval=0.01,
                                   start_values={"scenario": FLAT.read_text(), **flat_ranges},
                                   output=["mode", "stage", *[s.name for s in COMMANDS]])
        assert np.all(result["mode"] == 0), name
        for command in COMMANDS:
            assert np.all(np.isfinite(result[command.name])), (name, command.name)


def plant_controller_ssp(project_fmus, ssp_dir, plant="exudyn", controller="situational", scenario_text=None):
    return write_project_ssp(ssp_dir, scenario_text or FLAT.read_text(), plant, controller,
                             fmu_dir=project_fmus.out_dir, stop_time=1.0)


def test_plant_and_controller_fmus_drive_under_the_master(project_fmus, tmp_path):
    ssp = plant_controller_ssp(project_fmus, tmp_path / "ssp")
    summary = simulate_ssp(ssp, out_dir=tmp_path / "run")
    assert summary["outcome"] == "completed", summary["reason"]
    rows = read_trajectory(tmp_path / "run" / "trajectory.csv")
    assert len(rows) == 101
    assert rows["plant.x"][-1] > rows["plant.x"][0] + 0.02  # the controller drives it forward
    assert set(np.unique(rows["controller.mode"])) == {0}
    for sensor in SENSORS:  # the controller saw what the plant measured, a step later (Jacobi)
        assert f"plant.{sensor.name}" in rows.dtype.names


@pytest.mark.parametrize("swap", [{"plant": "PlantFine"}, {"controller": "BaselineController"}])
def test_the_variants_swap_in_by_fmu_override(project_fmus, tmp_path, swap):
    ssp = plant_controller_ssp(project_fmus, tmp_path / "ssp")
    overrides = {component: project_fmus[name] for component, name in swap.items()}
    summary = simulate_ssp(ssp, stop_time=0.3, out_dir=tmp_path / "run", fmu_overrides=overrides)
    assert summary["outcome"] == "completed", summary["reason"]
    assert summary["components"][next(iter(swap))] == str(next(iter(overrides.values())))


@pytest.mark.parametrize("sensors", ["", "[sensors]\nlatency = 0.02\n"], ids=["no latency", "20 ms latency"])
def test_gauss_seidel_through_the_fmus_equals_the_in_process_loop(project_fmus, tmp_path, sensors):
    """Controller first, then plant, each macro step: the order of cosim.standalone's loop. The FMU
    layer must change nothing: every plant output agrees exactly (with a sensor latency too: the
    FMU's plant reads it from the same scenario)."""
    from controller import Controller, load_settings
    from cosim.standalone import simulate_standalone
    from interface.scenario import scenario_from_dict

    text = FLAT.read_text() + sensors
    scenario = scenario_from_dict(parse_toml(text, FLAT), source=FLAT)
    settings = load_settings(scenario.params, scenario.speed, overrides=scenario.controller,
                             overrides_source=scenario.source)
    direct = []

    def keep(t, row):
        direct.append([t, *(row[s.name] for s in PLANT_OUTPUTS)])

    simulate_standalone(scenario, Controller(settings), 0.01, keep, should_stop=lambda: len(direct) > 100)
    ssp = plant_controller_ssp(project_fmus, tmp_path / "ssp", scenario_text=text)
    assert simulate_ssp(ssp, algorithm="gauss-seidel", out_dir=tmp_path / "run")["outcome"] == "completed"
    rows = read_trajectory(tmp_path / "run" / "trajectory.csv")
    direct = np.array(direct)
    np.testing.assert_allclose(rows["time"], direct[:, 0], rtol=0, atol=1e-12)
    through_fmus = np.column_stack([rows[f"plant.{s.name}"] for s in PLANT_OUTPUTS])
    np.testing.assert_array_equal(through_fmus, direct[:, 1:])
    assert rows["plant.x"][-1] > rows["plant.x"][0] + 0.01  # and something happened: it drove


HIDE_REPOSITORY_AND_RUN = """
import sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
sys.path[:] = [p for p in sys.path if not p.startswith(sys.argv[1]) or "site-packages" in p]
try:
    import interface
    raise SystemExit("the repository is still importable")
except ImportError:
    pass
import fmpy
result = fmpy.simulate_fmu(sys.argv[2], stop_time=0.1, step_size=0.01, output_interval=0.01,
                           start_values={"scenario": open(sys.argv[3]).read()}, output=[sys.argv[4]])
print(result[-1][sys.argv[4]], sys.modules["interface"].__file__)
"""


@pytest.mark.parametrize("name, output", [("Plant", "z"), ("Controller", "mode")])
def test_fmus_run_where_the_repository_cannot_be_imported(project_fmus, tmp_path, name, output):
    """The project packages travel in the FMU: with the repository hidden, they load from there."""
    result = subprocess.run([sys.executable, "-c", HIDE_REPOSITORY_AND_RUN, str(REPO_ROOT), str(project_fmus[name]),
                             str(FLAT), output], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    value, interface_file = result.stdout.split()
    assert np.isfinite(float(value))
    assert "/resources/interface/" in interface_file and not interface_file.startswith(str(REPO_ROOT))


REPEATED_INSTANCES = """
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
model = read_model_description(sys.argv[1])
for i in range(6):
    fmu = FMU2Slave(guid=model.guid, unzipDirectory=extract(sys.argv[1]),
                    modelIdentifier=model.coSimulation.modelIdentifier, instanceName=f"i{i}")
    fmu.instantiate()
    fmu.fmi2FreeInstance(fmu.component)
    gc.collect()
print("ok")
"""


@pytest.mark.parametrize("name", ["PlantFine", "BaselineController"])
def test_many_instances_in_one_process_survive(project_fmus, name):
    """pythonfmu 0.7.0 drops a reference to the slave module's namespace per instance; without
    fmu_ports.hold_namespace the second instance of these crashed the process."""
    result = subprocess.run([sys.executable, "-c", REPEATED_INSTANCES, str(project_fmus[name])],
                            capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-2000:]


def test_the_project_ssp_runs_from_the_command_line_in_a_fresh_process(project_fmus, tmp_path):
    """There the FMUs import the project packages from their own resources, first come first
    served: each FMU must carry what any of them may look up through the shared `interface`."""
    ssp = plant_controller_ssp(project_fmus, tmp_path / "ssp")
    code = ("import argparse, sys; from cosim.master.cli import add_simulate_command;"
            "p = argparse.ArgumentParser(); add_simulate_command(p.add_subparsers());"
            "a = p.parse_args(sys.argv[1:]); raise SystemExit(a.handler(a))")
    result = subprocess.run([sys.executable, "-c", code, "simulate", str(ssp), "--stop-time", "0.2",
                             "--out", str(tmp_path / "run")], capture_output=True, text=True, cwd=REPO_ROOT)
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads(result.stdout)["outcome"] == "completed"


SIMULATE_CONTROLLER = """
import sys
import fmpy
result = fmpy.simulate_fmu(sys.argv[1], stop_time=1.0, step_size=0.01, output_interval=0.01,
                           start_values={"scenario": open(sys.argv[2]).read()})
import fmu_ports  # the copy the FMU imported
print(len(result), len(fmu_ports.loaded_fmu_libraries()))
"""


def test_processes_that_hosted_the_fmus_exit_normally(project_fmus, tmp_path):
    """pythonfmu 0.7.0's library releases its freed interpreter guard again at exit (see
    fmu_ports.reset_pythonfmu_guards); the heap it wrote into aborted such processes with exit
    code 134 in up to 6 runs of 10. Every run here, fmpy alone and our master's command line, must
    end with its own exit code after a full interpreter teardown."""
    for _ in range(10):
        result = subprocess.run([sys.executable, "-c", SIMULATE_CONTROLLER, str(project_fmus["Controller"]),
                                 str(FLAT)], capture_output=True, text=True, cwd=tmp_path)
        assert result.returncode == 0, result.stderr[-2000:]
        assert result.stdout.split() == ["101", "1"]  # all rows, and the one FMU library found at exit
    ssp = plant_controller_ssp(project_fmus, tmp_path / "ssp")
    for i in range(3):
        result = subprocess.run([sys.executable, "-m", "cosim", "simulate", str(ssp), "--stop-time", "0.2",
                                 "--out", str(tmp_path / f"run{i}")], capture_output=True, text=True, cwd=REPO_ROOT)
        assert result.returncode == 0, result.stderr[-2000:]
        assert json.loads(result.stdout)["outcome"] == "completed"
        assert len(read_trajectory(tmp_path / f"run{i}" / "trajectory.csv")) == 21


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_no_fmu_library_touches_freed_memory_at_exit(project_fmus, tmp_path):
    """The exact fault behind those aborts, caught every time rather than by chance: without
    fmu_ports.reset_pythonfmu_guards, valgrind sees finalizePythonInterpreter (the library's
    destructor) read the guard that a C++ static destructor had freed a moment before."""
    log = tmp_path / "valgrind.log"
    result = subprocess.run(["valgrind", "--undef-value-errors=no", "--num-callers=12", f"--log-file={log}",
                             sys.executable, "-c", SIMULATE_CONTROLLER.replace("stop_time=1.0", "stop_time=0.05"),
                             str(project_fmus["Controller"]), str(FLAT)],
                            capture_output=True, text=True, cwd=tmp_path, env={**os.environ, "PYTHONMALLOC": "malloc"})
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == ["6", "1"]
    lines = [line.partition("== ")[2] for line in log.read_text().splitlines()]  # "==pid== " cut off
    reports = "\n".join(lines).split("\n\n")  # valgrind separates its reports by empty lines
    assert any("ERROR SUMMARY:" in report for report in reports)  # it did check the run
    assert [r for r in reports if r.startswith("Invalid") and "/binaries/linux64/" in r] == []


def test_the_kept_accessors_give_what_pythonfmu_gives_and_keep_its_type_check(monkeypatch, request):
    monkeypatch.syspath_prepend(str(REPO_ROOT / "fmu"))
    imported_here = [module for module in ("controller_fmu", "fmu_ports") if module not in sys.modules]
    # FMUs loaded later in the session import their own bundled copies
    request.addfinalizer(lambda: [sys.modules.pop(module, None) for module in imported_here])
    from pythonfmu import Fmi2Slave, Integer, Real

    from controller_fmu import Controller

    slave = Controller(instance_name="accessors", resources=str(REPO_ROOT))
    reals = [vr for vr, v in slave.vars.items() if isinstance(v, Real) and v.getter is not None]
    integers = [vr for vr, v in slave.vars.items() if isinstance(v, Integer)]
    inputs = [vr for vr, v in slave.vars.items() if isinstance(v, Real) and v.setter is not None]
    assert reals and integers and inputs
    for _ in range(2):  # the first call checks and keeps, the second uses what it kept
        slave.set_real(inputs, [0.5 + i for i in range(len(inputs))])
        assert slave.get_real(reals) == Fmi2Slave.get_real(slave, reals)
        assert slave.get_integer(integers) == Fmi2Slave.get_integer(slave, integers)
    assert [slave.vars[vr].getter() for vr in inputs] == [0.5 + i for i in range(len(inputs))]
    with pytest.raises(TypeError):
        slave.get_real(integers[:1])
    with pytest.raises(TypeError):
        slave.get_integer(reals[:1])
