"""Our master against libcosim (libcosimpy) on the same SSP directories: its fixed-step algorithm
is Jacobi, so our Jacobi ordering must give the same trajectories, on the test FMUs and on the
project's plant and controller."""
from __future__ import annotations

import gc

import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

from cosim.master import simulate_ssp
from cosim.master.trajectory import read_trajectory
from test_fmu import plant_controller_ssp, project_fmus  # noqa: F401  (project_fmus is a fixture)
from test_master import STEP, STOP, fmus, oscillator  # noqa: F401  (fmus is a fixture)


def run_libcosim(ssp_dir, component, variables, n_steps):
    """The values of `variables` of `component` after each of n_steps libcosim steps."""
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp_dir))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    try:
        index = {info.name.decode(): info.index for info in execution.slave_infos()}[component]
        references = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        watched = [references[name] for name in variables]
        rows = []
        for _ in range(n_steps):
            assert execution.step(1)
            rows.append(observer.last_real_values(index, watched))
        return np.array(rows)
    finally:
        # freed now, while the interpreter that its pythonfmu instances call back into is whole
        del execution, observer
        gc.collect()


def test_libcosim_and_our_jacobi_agree_on_the_same_ssp(fmus, tmp_path):  # noqa: F811
    ssp = oscillator(fmus, tmp_path / "ssp")
    n_steps = int(round(STOP / STEP))
    theirs = np.c_[run_libcosim(ssp, "a", ["x"], n_steps), run_libcosim(ssp, "b", ["x"], n_steps)]
    simulate_ssp(ssp, algorithm="jacobi", out_dir=tmp_path / "ours")
    ours = read_trajectory(tmp_path / "ours" / "trajectory.csv")
    np.testing.assert_allclose(np.c_[ours["a.x"], ours["b.x"]][1:], theirs, rtol=0, atol=1e-12)
    # and Gauss-Seidel is a different answer, well beyond round-off
    simulate_ssp(ssp, algorithm="gauss-seidel", out_dir=tmp_path / "gs")
    gauss_seidel = read_trajectory(tmp_path / "gs" / "trajectory.csv")
    assert np.max(np.abs(gauss_seidel["b.x"][1:] - theirs[:, 1])) > 1e-3


def test_libcosim_and_our_jacobi_agree_on_the_plant_and_controller_fmus(project_fmus, tmp_path):  # noqa: F811
    ssp = plant_controller_ssp(project_fmus, tmp_path / "ssp")
    watched = ["x", "z", "pitch", "fn_5"]
    theirs = run_libcosim(ssp, "plant", watched, 50)
    simulate_ssp(ssp, stop_time=0.5, algorithm="jacobi", out_dir=tmp_path / "ours")
    ours = read_trajectory(tmp_path / "ours" / "trajectory.csv")
    np.testing.assert_allclose(np.column_stack([ours[f"plant.{name}"] for name in watched])[1:], theirs,
                               rtol=1e-9, atol=1e-9)
    assert ours["plant.x"][-1] > ours["plant.x"][0] + 0.01
