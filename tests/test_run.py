"""One scenario, three ways: standalone, cosim under our master, and the cosim run's SSP directory
under libcosim; FMU swapping and a mismatched swap at the command line."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cosim.compare import compare_files
from cosim.master import CosimError, simulate_ssp
from cosim.compare import default_tolerances
from cosim.run import run_scenario
from cosim.master.trajectory import read_trajectory
from fmu.build import build_fmus
from interface.config import REPO_ROOT
from systems import run_libcosim

# A short climb: the front reaches the 0.10 m step after about 1.5 s; 8 s covers the lift.
SHORT_CLIMB = {"name": "short_climb", "end_time": 8.0, "goal_x": 4.0,
               "terrain": {"friction": 0.5, "obstacles": [{"type": "step", "x": 1.8, "height": 0.10}]}}
TUBE_SIGNALS = ("x", "z", "pitch", "bend_angle", "ext_front", "ext_rear")


@pytest.fixture(scope="module")
def both_couplings(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return {coupling: run_scenario(SHORT_CLIMB, coupling=coupling, out_dir=root / coupling, plots=False)
            for coupling in ("standalone", "cosim")}


def test_cosim_and_standalone_agree_within_tubes(both_couplings):
    standalone, cosim = both_couplings["standalone"], both_couplings["cosim"]
    assert standalone["outcome"] == cosim["outcome"] == "timeout"
    tolerances = {name: default_tolerances()[name] for name in TUBE_SIGNALS}
    comparison = compare_files(f"{cosim['out_dir']}/trajectory.csv", f"{standalone['out_dir']}/trajectory.csv",
                               tolerances)
    assert comparison.passed, comparison.report()
    run = read_trajectory(f"{cosim['out_dir']}/trajectory.csv")
    assert "step_climb" in cosim["modes_visited"] and np.ptp(run["bend_angle"]) > 0.1  # the frame did move


def test_cosim_rows_pair_sensors_with_the_commands_computed_from_them(both_couplings):
    standalone = read_trajectory(f"{both_couplings['standalone']['out_dir']}/trajectory.csv")
    cosim = read_trajectory(f"{both_couplings['cosim']['out_dir']}/trajectory.csv")
    assert len(cosim) == len(standalone)
    np.testing.assert_array_equal(cosim["range_2"], standalone["range_2"])
    for name in ("wheel_torque_5", "torque_bend", "mode", "H_2"):
        # the last row has no later controller step: it holds the commands of the one before
        np.testing.assert_allclose(cosim[name][:-1], standalone[name][:-1], rtol=0, atol=1e-9, err_msg=name)
        assert cosim[name][-1] == cosim[name][-2]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_standalone_coupling_gives_the_cosim_trajectory_of_the_same_order_bit_for_bit(algorithm, tmp_path):
    climb = {**SHORT_CLIMB, "end_time": 4.0, "terrain": {**SHORT_CLIMB["terrain"],
                                                          "obstacles": [{"type": "step", "x": 1.6, "height": 0.10}]}}
    runs = {coupling: run_scenario(climb, coupling=coupling, algorithm=algorithm, out_dir=tmp_path / coupling,
                                   plots=False) for coupling in ("standalone", "cosim")}
    assert {run["algorithm"] for run in runs.values()} == {algorithm}
    standalone, cosim = (read_trajectory(tmp_path / coupling / "trajectory.csv") for coupling in runs)
    assert standalone.dtype.names == cosim.dtype.names and len(standalone) == len(cosim) == 401
    assert "step_climb" in runs["cosim"]["modes_visited"]
    for name in standalone.dtype.names:  # the last cosim row holds the commands of the step before
        np.testing.assert_array_equal(standalone[name][:-1], cosim[name][:-1], err_msg=name)


def test_one_step_of_latency_changes_the_run(tmp_path):
    """Jacobi order is not Gauss-Seidel relabelled: the plant acts on commands one step older."""
    runs = {algorithm: read_trajectory(run_scenario(SHORT_CLIMB, coupling="standalone", algorithm=algorithm,
                                                    out_dir=tmp_path / algorithm, plots=False)["out_dir"]
                                       + "/trajectory.csv")
            for algorithm in ("gauss-seidel", "jacobi")}
    gauss_seidel, jacobi = runs["gauss-seidel"], runs["jacobi"]
    assert jacobi["x"][0] == gauss_seidel["x"][0]
    # over the first step the Gauss-Seidel plant already drives, the Jacobi plant has zero commands
    assert gauss_seidel["x"][1] > jacobi["x"][1] == pytest.approx(jacobi["x"][0], abs=1e-9)
    assert np.max(np.abs(jacobi["x"] - gauss_seidel["x"])) > 1e-4


def test_cosim_summary_names_its_ssp_and_fmus(both_couplings):
    cosim = both_couplings["cosim"]
    summary = json.loads((REPO_ROOT / cosim["out_dir"] / "summary.json").read_text())
    assert summary["coupling"] == "cosim"
    assert set(summary["fmus"]) == {"plant", "controller"}
    assert (REPO_ROOT / summary["ssp"] / "SystemStructure.ssd").is_file()


def test_the_cosim_runs_ssp_directory_runs_in_libcosim_as_in_our_jacobi(both_couplings, tmp_path):
    ssp = both_couplings["cosim"]["ssp"]
    watched = ["x", "z", "pitch", "bend_angle", "ext_front", "ext_rear"]
    theirs = run_libcosim(ssp, "plant", watched, 100)
    simulate_ssp(ssp, stop_time=1.0, algorithm="jacobi", out_dir=tmp_path / "ours")
    ours = read_trajectory(tmp_path / "ours" / "trajectory.csv")
    np.testing.assert_allclose(np.column_stack([ours[f"plant.{name}"] for name in watched])[1:], theirs,
                               rtol=1e-9, atol=1e-9)


def test_a_swapped_controller_fmu_drives_the_run(tmp_path):
    baseline = build_fmus(names=["BaselineController"])["BaselineController"]
    summary = run_scenario(SHORT_CLIMB, out_dir=tmp_path, plots=False, fmu_overrides={"controller": baseline})
    assert summary["fmus"]["controller"] == str(baseline)
    assert summary["modes_visited"] == ["nominal"]  # the baseline never leaves nominal mode
    x = read_trajectory(tmp_path / "trajectory.csv")["x"]
    assert x[-1] > x[0] + 0.3  # it drives, and stalls at the step: its front wheels stop at the wall
    assert x[-1] < 1.8 - 0.6 - 0.2 + 0.05


def test_a_mismatched_swap_is_refused_before_the_first_step_listing_every_mismatch(tmp_path):
    plant = build_fmus(names=["Plant"])["Plant"]
    with pytest.raises(CosimError) as caught:
        run_scenario(SHORT_CLIMB, out_dir=tmp_path, plots=False, fmu_overrides={"controller": plant})
    message = str(caught.value)
    assert "wheel_torque_1" in message and "torque_bend" in message and "mode" in message
    result = subprocess.run([sys.executable, "-m", "cosim", "run", str(REPO_ROOT / "scenarios" / "flat.toml"),
                             "--out", str(tmp_path / "cli"), "--fmu", f"controller={plant}"],
                            capture_output=True, text=True, cwd=REPO_ROOT)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "controller" in result.stderr and "wheel_torque_1" in result.stderr


# RK44 at 10 ms is far past its stability limit on this contact (exudyn-notes: it diverged at 3 ms).
DIVERGING = {**SHORT_CLIMB, "name": "diverging", "solver": {"integrator": "RK44", "step_size": 0.01}}


@pytest.mark.parametrize("coupling", ["standalone", "cosim"])
def test_a_solver_that_diverges_mid_run_is_a_fault_that_keeps_every_row(tmp_path, coupling):
    summary = run_scenario(DIVERGING, coupling=coupling, out_dir=tmp_path, plots=False)
    assert summary["outcome"] == "fault"
    assert "diverged" in summary["reason"] and "t = " in summary["reason"]
    if coupling == "cosim":
        assert "plant" in summary["reason"]
    rows = read_trajectory(tmp_path / "trajectory.csv")
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["outcome"] == "fault" and len(rows) >= 2
    assert rows["time"][-1] == pytest.approx(summary["sim_time"])
    assert np.all(np.abs(rows["x"]) < 100)  # the kept rows are the physical ones before the blow-up


def test_a_row_with_a_value_that_is_not_finite_names_it():
    from cosim.standalone import SignalFault, _check_finite
    _check_finite(0.0, {"a": 1e308, "b": 1e308, "mode": 3})  # a sum that overflows is no fault
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(SignalFault, match=r"at t = 1\.50 s: not a finite number: b$"):
            _check_finite(1.5, {"a": 1.0, "b": bad, "mode": 3})
