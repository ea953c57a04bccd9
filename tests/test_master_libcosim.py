"""Our master against libcosim (libcosimpy) on the same SSP directory: its fixed-step algorithm is
Jacobi, so our Jacobi ordering must give the same trajectory."""
from __future__ import annotations

import numpy as np

from cosim.master import simulate_ssp
from cosim.trajectory import read_trajectory

from test_master import STEP, STOP, fmus, oscillator  # noqa: F401  (fmus is a fixture)

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver


def run_libcosim(ssp_dir, n_steps):
    """a.x and b.x after each of n_steps steps."""
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp_dir))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    reference = {v.name.decode(): v.reference for v in execution.slave_variables(index["a"])}["x"]
    rows = []
    for _ in range(n_steps):
        assert execution.step(1)
        rows.append([observer.last_real_values(index[name], [reference])[0] for name in ("a", "b")])
    return np.array(rows)


def test_libcosim_and_our_jacobi_agree_on_the_same_ssp(fmus, tmp_path):  # noqa: F811
    ssp = oscillator(fmus, tmp_path / "ssp")
    n_steps = int(round(STOP / STEP))
    theirs = run_libcosim(ssp, n_steps)
    simulate_ssp(ssp, algorithm="jacobi", out_dir=tmp_path / "ours")
    ours = read_trajectory(tmp_path / "ours" / "trajectory.csv")
    np.testing.assert_allclose(np.c_[ours["a.x"], ours["b.x"]][1:], theirs, rtol=0, atol=1e-12)
    # and Gauss-Seidel is a different answer, well beyond round-off
    simulate_ssp(ssp, algorithm="gauss-seidel", out_dir=tmp_path / "gs")
    gauss_seidel = read_trajectory(tmp_path / "gs" / "trajectory.csv")
    assert np.max(np.abs(gauss_seidel["b.x"][1:] - theirs[:, 1])) > 1e-3
