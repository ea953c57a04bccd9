"""The co-simulation master on small real FMUs (tests/fmus/): orderings against their exact answer,
fault handling, interface checks, SSP reading and the command line."""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.master import (CosimError, CsvRecorder, Execution, InterfaceMismatchError, LastValues, Observer, SspError,
                          read_ssp, simulate_ssp)
from cosim.master.cli import add_simulate_command
from cosim.master.ssp import ComponentSpec, write_ssp
from cosim.master.trajectory import read_trajectory
from fmus.catalog import build_test_fmus

REPO = Path(__file__).resolve().parents[1]
STEP = 0.1
STOP = 2.0


def real(name):
    return SimpleNamespace(name=name, type="Real")


def integer(name):
    return SimpleNamespace(name=name, type="Integer")


@pytest.fixture(scope="session")
def fmus(request):
    return build_test_fmus(request.config.cache.mkdir("test-fmus"))


def oscillator(fmus, ssp_dir, **ssp_options):
    """x_a' = x_b, x_b' = -x_a split across two integrator FMUs: a harmonic oscillator."""
    def integrator(name, gain, x0):
        return ComponentSpec(name, fmus["integrator"], [real("u")], [real("x"), integer("steps")],
                             {"gain": gain, "x0": x0})
    return write_ssp(ssp_dir, [integrator("a", 1.0, 1.0), integrator("b", -1.0, 0.0)],
                     connections=[("a", "x", "b", "u"), ("b", "x", "a", "u")],
                     step_size=STEP, stop_time=STOP, **ssp_options)


def follower(fmus, ssp_dir, failure, fail_at=0.5):
    """An integrator fed by a Faulty FMU that follows it and fails at `fail_at`."""
    return write_ssp(ssp_dir, [
        ComponentSpec("a", fmus["integrator"], [real("u")], [real("x"), integer("steps")], {"gain": 1.0}),
        ComponentSpec("bad", fmus["faulty"], [real("u")], [real("y")], {"failure": failure, "fail_at": fail_at}),
    ], connections=[("a", "x", "bad", "u"), ("bad", "y", "a", "u")], step_size=STEP, stop_time=STOP)


@pytest.fixture(scope="module")
def oscillator_ssp(fmus, tmp_path_factory):
    return oscillator(fmus, tmp_path_factory.mktemp("oscillator"))


def expected_oscillator(update: np.ndarray, n_steps: int) -> np.ndarray:
    states = [np.array([1.0, 0.0])]
    for _ in range(n_steps):
        states.append(update @ states[-1])
    return np.array(states)


def test_read_ssp_gives_components_connections_parameters_and_experiment(oscillator_ssp):
    system = read_ssp(oscillator_ssp)
    assert [c.name for c in system.components] == ["a", "b"]
    assert system.components[1].parameters == {"gain": ("Real", "-1.0"), "x0": ("Real", "0.0")}
    assert [str(c) for c in system.connections] == ["a.x -> b.u", "b.x -> a.u"]
    assert (system.start_time, system.stop_time, system.step_size) == (0.0, STOP, STEP)
    assert {c.name: c.kind for c in system.components[0].connectors} == {"u": "input", "x": "output",
                                                                         "steps": "output"}


@pytest.mark.parametrize("algorithm, update", [
    # Jacobi: both step on the start-of-step values; the explicit Euler map, amplitude grows.
    ("jacobi", np.array([[1.0, STEP], [-STEP, 1.0]])),
    # Gauss-Seidel, a first: b steps on a's new x; the symplectic Euler map.
    ("gauss-seidel", np.array([[1.0, STEP], [-STEP, 1.0 - STEP ** 2]])),
])
def test_orderings_match_their_exact_discrete_answer(oscillator_ssp, tmp_path, algorithm, update):
    summary = simulate_ssp(oscillator_ssp, algorithm=algorithm, out_dir=tmp_path)
    assert summary["outcome"] == "completed" and summary["steps"] == 20 and summary["sim_time"] == STOP
    rows = read_trajectory(tmp_path / "trajectory.csv")
    np.testing.assert_allclose(rows["time"], np.arange(21) * STEP, atol=1e-12)
    expected = expected_oscillator(update, 20)
    np.testing.assert_allclose(np.c_[rows["a.x"], rows["b.x"]], expected, atol=1e-12)
    np.testing.assert_array_equal(rows["a.steps"], np.arange(21))
    assert json.loads((tmp_path / "summary.json").read_text())["outcome"] == "completed"


def test_jacobi_gains_energy_and_gauss_seidel_keeps_it_bounded(oscillator_ssp, tmp_path):
    radius = {}
    for algorithm in ("jacobi", "gauss-seidel"):
        simulate_ssp(oscillator_ssp, algorithm=algorithm, out_dir=tmp_path / algorithm)
        rows = read_trajectory(tmp_path / algorithm / "trajectory.csv")
        radius[algorithm] = np.hypot(rows["a.x"], rows["b.x"])
    # Jacobi's map has |eigenvalue| = sqrt(1 + h^2): the amplitude grows exactly so.
    np.testing.assert_allclose(radius["jacobi"], (1 + STEP ** 2) ** (np.arange(21) / 2), rtol=1e-12)
    # Gauss-Seidel's has determinant 1: the amplitude only wobbles, by about h/2.
    assert np.all(np.abs(radius["gauss-seidel"] - 1.0) < STEP)


def test_stop_time_and_step_override_the_default_experiment(oscillator_ssp, tmp_path):
    summary = simulate_ssp(oscillator_ssp, stop_time=0.5, step_size=0.05, out_dir=tmp_path)
    assert summary["steps"] == 10 and summary["sim_time"] == 0.5 and summary["step_size"] == 0.05
    assert len(read_trajectory(tmp_path / "trajectory.csv")) == 11


def test_observers_see_every_row_and_a_stop_condition_ends_the_run(oscillator_ssp, tmp_path):
    seen = []

    class Watch(Observer):
        def step_complete(self, t, values):
            seen.append((t, values["b.x"]))

    execution = Execution(oscillator_ssp)
    execution.add_observer(CsvRecorder(tmp_path / "trajectory.csv"))
    execution.add_observer(Watch())
    last = LastValues()
    execution.add_observer(last)
    execution.stop_when(lambda t, values: values["b.x"] < -0.5)  # stop once b has swung below -0.5
    summary = execution.run()
    rows = read_trajectory(tmp_path / "trajectory.csv")
    assert summary["outcome"] == "stopped" and summary["sim_time"] == rows["time"][-1] < STOP
    assert seen == list(zip(rows["time"], rows["b.x"]))
    assert rows["b.x"][-1] < -0.5 <= rows["b.x"][-2]
    assert last.time == rows["time"][-1] and last.values["b.x"] == rows["b.x"][-1]


def test_an_execution_runs_once_and_observing_alone_never_stops_it(oscillator_ssp):
    execution = Execution(oscillator_ssp)
    execution.add_observer(LastValues())
    assert execution.run()["outcome"] == "completed"
    with pytest.raises(CosimError, match="runs once"):
        execution.run()


def test_inline_parameter_values_are_read_too(oscillator_ssp, tmp_path):
    """SSP allows parameter values inside the .ssd: same system, same answer."""
    ssp = tmp_path / "inline"
    shutil.copytree(oscillator_ssp, ssp)
    ssd = (ssp / "SystemStructure.ssd").read_text()
    for name in ("a", "b"):
        ssv = (ssp / "resources" / f"{name}.ssv").read_text().split("?>", 1)[1]
        ssd = ssd.replace(f'<ssd:ParameterBinding source="resources/{name}.ssv"/>',
                          f"<ssd:ParameterBinding><ssd:ParameterValues>{ssv}</ssd:ParameterValues>"
                          "</ssd:ParameterBinding>")
        (ssp / "resources" / f"{name}.ssv").unlink()
    (ssp / "SystemStructure.ssd").write_text(ssd)
    simulate_ssp(ssp, out_dir=tmp_path / "inline-run")
    simulate_ssp(oscillator_ssp, out_dir=tmp_path / "ssv-run")
    inline = read_trajectory(tmp_path / "inline-run" / "trajectory.csv")
    ssv_run = read_trajectory(tmp_path / "ssv-run" / "trajectory.csv")
    np.testing.assert_array_equal(inline["b.x"], ssv_run["b.x"])
    assert inline["b.x"][-1] != 0.0


# ---------------------------------------------------------------------------------------------
# Faults: the run stops, names component, signal and time, and keeps every row before

@pytest.mark.parametrize("failure, status, signal, fault_time", [
    ("raise", "fmi2Fatal", None, 0.5),            # exception in do_step
    ("refuse", "fmi2Discard", None, 0.5),         # do_step returns False
    ("read", "fmi2Fatal", None, 0.6),             # the output cannot be read after the step
    ("nan", "is nan", "y", 0.6),
    ("inf", "is inf", "y", 0.6),
])
def test_a_failing_fmu_ends_the_run_keeping_every_row_before(fmus, tmp_path, failure, status, signal, fault_time):
    ssp = follower(fmus, tmp_path / "ssp", failure)
    summary = simulate_ssp(ssp, out_dir=tmp_path / "run")
    reason = summary["reason"]
    assert summary["outcome"] == "fault"
    assert "component 'bad'" in reason and status in reason and f"t = {fault_time:g} s" in reason
    if signal:
        assert f"signal '{signal}'" in reason
    if failure in ("raise", "read"):
        assert "deliberate failure" in reason  # the FMU's own message is passed on
    rows = read_trajectory(tmp_path / "run" / "trajectory.csv")
    np.testing.assert_allclose(rows["time"], np.arange(6) * STEP, atol=1e-12)  # 0 .. 0.5 s, all kept
    assert np.all(np.isfinite(rows["bad.y"]))
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert saved["outcome"] == "fault" and saved["reason"] == reason and saved["sim_time"] == 0.5


def status_follower(fmus, ssp_dir, status):
    """An integrator fed by the C FMU whose step returns `status` from t = 0.5 s on."""
    return write_ssp(ssp_dir, [
        ComponentSpec("a", fmus["integrator"], [real("u")], [real("x")], {"gain": 1.0}),
        ComponentSpec("c", fmus["status"], [real("u")], [real("y")], {"status": status, "fail_at": 0.5}),
    ], connections=[("a", "x", "c", "u"), ("c", "y", "a", "u")], step_size=STEP, stop_time=STOP)


@pytest.mark.parametrize("status, name", [(2, "fmi2Discard"), (3, "fmi2Error"), (4, "fmi2Fatal")])
def test_a_step_returning_discard_error_or_fatal_ends_the_run(fmus, tmp_path, status, name):
    summary = simulate_ssp(status_follower(fmus, tmp_path / "ssp", status), out_dir=tmp_path / "run")
    assert summary["outcome"] == "fault"
    assert summary["reason"] == (f"component 'c', at t = 0.5 s: fmi2DoStep returned {name} "
                                 "(FMU says: returning the status it was set to)")
    assert len(read_trajectory(tmp_path / "run" / "trajectory.csv")) == 6


def test_a_step_returning_warning_goes_on(fmus, tmp_path):
    summary = simulate_ssp(status_follower(fmus, tmp_path / "ssp", 1), out_dir=tmp_path / "run")
    assert summary["outcome"] == "completed" and summary["steps"] == 20


def test_a_missing_fmu_file_is_named(oscillator_ssp, tmp_path):
    with pytest.raises(CosimError, match=r"component 'b': FMU file .*nowhere\.fmu does not exist"):
        simulate_ssp(oscillator_ssp, out_dir=tmp_path, fmu_overrides={"b": tmp_path / "nowhere.fmu"})
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["outcome"] == "fault" and "nowhere.fmu" in saved["reason"]


def test_a_broken_fmu_file_is_named(oscillator_ssp, tmp_path):
    broken = tmp_path / "broken.fmu"
    broken.write_bytes(b"this is not a zip archive")
    with pytest.raises(CosimError, match=r"component 'a': .*broken\.fmu is not a readable FMU"):
        simulate_ssp(oscillator_ssp, out_dir=tmp_path, fmu_overrides={"a": broken})


@pytest.mark.parametrize("damage, message", [
    (lambda ssd: ssd[: len(ssd) // 2], "not well-formed XML"),
    (lambda ssd: ssd.replace('version="1.0" ', "", 1), "Failed to validate"),  # required attribute
    (lambda ssd: ssd.replace("<ssd:Elements>", "<ssd:Elementz>").replace("</ssd:Elements>", "</ssd:Elementz>"),
     "Failed to validate"),
])
def test_a_malformed_ssd_is_reported_with_its_path(oscillator_ssp, tmp_path, damage, message):
    ssp = tmp_path / "ssp"
    shutil.copytree(oscillator_ssp, ssp)
    (ssp / "SystemStructure.ssd").write_text(damage((ssp / "SystemStructure.ssd").read_text()))
    with pytest.raises(SspError, match=message) as caught:
        simulate_ssp(ssp, out_dir=tmp_path / "run")
    assert str(ssp / "SystemStructure.ssd") in str(caught.value)
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["outcome"] == "fault"


def test_a_missing_ssp_directory_is_reported(tmp_path):
    with pytest.raises(SspError, match="not an SSP directory"):
        simulate_ssp(tmp_path / "none", out_dir=tmp_path / "run")


@pytest.mark.parametrize("edit, mismatch", [
    (('startConnector="x" endElement="b"', 'startConnector="speed" endElement="b"'),
     "connection a.speed -> b.u: start a.speed: FMU a.fmu has no variable 'speed'"),
    (('endElement="b"', 'endElement="c"'),
     "connection a.x -> c.u: end c.u: there is no component 'c'"),
])
def test_a_connection_to_a_signal_that_does_not_exist_is_named(oscillator_ssp, tmp_path, edit, mismatch):
    ssp = tmp_path / "ssp"
    shutil.copytree(oscillator_ssp, ssp)
    ssd = ssp / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace(*edit))
    with pytest.raises(InterfaceMismatchError) as caught:
        simulate_ssp(ssp, out_dir=tmp_path / "run")
    assert caught.value.mismatches == [mismatch]


def test_swapping_in_an_fmu_with_another_interface_lists_every_mismatch_at_once(fmus, oscillator_ssp, tmp_path):
    with pytest.raises(InterfaceMismatchError) as caught:
        simulate_ssp(oscillator_ssp, out_dir=tmp_path, fmu_overrides={"b": fmus["faulty"]})
    mismatches = caught.value.mismatches
    # Faulty has u (input) and y (output): b's declared x and steps, its gain and x0 bindings,
    # and the connection from b.x are all missing.
    for expected in ["connector (output) b.x: FMU faulty.fmu has no variable 'x'",
                     "connector (output) b.steps: FMU faulty.fmu has no variable 'steps'",
                     "parameter binding b.gain: FMU faulty.fmu has no variable 'gain'",
                     "parameter binding b.x0: FMU faulty.fmu has no variable 'x0'",
                     "connection b.x -> a.u: start b.x: FMU faulty.fmu has no variable 'x'"]:
        assert expected in mismatches
    assert len(mismatches) == 5
    assert "5 interface mismatch(es)" in str(caught.value)


def test_type_and_causality_mismatches_are_listed(fmus, tmp_path):
    ssp = write_ssp(tmp_path / "ssp", [
        ComponentSpec("a", fmus["integrator"], [real("u")], [real("x"), integer("steps")]),
        ComponentSpec("b", fmus["integrator"], [real("u")], [real("x")]),
    ], connections=[("a", "steps", "b", "u"), ("b", "u", "a", "u")], step_size=STEP, stop_time=STOP)
    with pytest.raises(InterfaceMismatchError) as caught:
        simulate_ssp(ssp, out_dir=tmp_path / "run")
    assert caught.value.mismatches == [
        "connection a.steps -> b.u: type Integer -> Real",
        "connection b.u -> a.u: start u has causality input, expected output",
    ]


def test_an_override_for_an_unknown_component_is_refused(oscillator_ssp, tmp_path, fmus):
    with pytest.raises(CosimError, match=r"unknown component\(s\) c \(components: a, b\)"):
        simulate_ssp(oscillator_ssp, out_dir=tmp_path, fmu_overrides={"c": fmus["faulty"]})


def test_swapping_in_a_compatible_fmu_runs(fmus, tmp_path):
    """The Faulty FMU set to never fail stands in for the follower."""
    ssp = follower(fmus, tmp_path / "ssp", failure="none")
    summary = simulate_ssp(ssp, out_dir=tmp_path / "run", fmu_overrides={"bad": fmus["faulty"]})
    assert summary["outcome"] == "completed"
    rows = read_trajectory(tmp_path / "run" / "trajectory.csv")
    # x' = x + 1 by Jacobi steps: bad.y lags one step behind a.x + 1.
    np.testing.assert_allclose(rows["bad.y"][1:], rows["a.x"][:-1] + 1.0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# The command line

def run_cli(argv):
    parser = argparse.ArgumentParser()
    add_simulate_command(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


def test_cli_runs_and_exits_zero(oscillator_ssp, tmp_path, capsys):
    assert run_cli(["simulate", str(oscillator_ssp), "--stop-time", "1", "--algorithm", "gauss-seidel",
                    "--out", str(tmp_path)]) == 0
    assert json.loads(capsys.readouterr().out)["outcome"] == "completed"
    assert json.loads((tmp_path / "summary.json").read_text())["algorithm"] == "gauss-seidel"


def run_cli_process(*argv):
    """The simulate command in a fresh process, as a user runs it."""
    code = ("import argparse, sys; from cosim.master.cli import add_simulate_command;"
            "p = argparse.ArgumentParser(); add_simulate_command(p.add_subparsers());"
            "a = p.parse_args(sys.argv[1:]); raise SystemExit(a.handler(a))")
    return subprocess.run([sys.executable, "-c", code, "simulate", *map(str, argv)], capture_output=True, text=True,
                          cwd=REPO)


def test_cli_fault_exits_nonzero_with_the_reason(fmus, tmp_path):
    """An exception inside an FMU: exit code 2 and the reason, and the process ends cleanly."""
    result = run_cli_process(follower(fmus, tmp_path / "ssp", "raise"), "--out", tmp_path / "run")
    assert result.returncode == 2, result.stderr
    assert "fault: component 'bad', at t = 0.5 s: fmi2DoStep returned fmi2Fatal" in result.stderr
    assert "deliberate failure in do_step" in result.stderr
    assert json.loads(result.stdout)["outcome"] == "fault"


def test_cli_user_mistake_prints_one_line_without_traceback(oscillator_ssp, fmus, tmp_path):
    result = run_cli_process(oscillator_ssp, "--out", tmp_path, "--fmu", f"b={fmus['faulty']}")
    assert result.returncode == 2
    assert result.stderr.startswith("error: 5 interface mismatch(es)")
    assert "Traceback" not in result.stderr
