"""Our master against Ecos (ecospy) on the same SSP directories: Ecos's fixed-step algorithm steps
every FMU on the outputs of the step before, the Jacobi order, so our Jacobi order must give its
trajectories, on the test FMUs and on the project's plant and controller.

Both masters make the same FMI calls with the same values in the same order per FMU (set inputs,
doStep, get outputs), and our FMUs compute nothing else in between: the trajectories are equal
bit for bit, not merely close. Ecos runs in a subprocess (tests/ecos_peer.py), where its TBB
threads call into the FMUs, and with its temporary FMU folders in the test's tmp_path.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from cosim.master import simulate_ssp
from cosim.master.trajectory import read_trajectory
from systems import STEP, STOP, oscillator, plant_controller_ssp

PEER = Path(__file__).resolve().parent / "ecos_peer.py"


def run_ecos(ssp_dir: Path, n_steps: int, variables: list[str], tmp_path: Path) -> np.ndarray:
    """`variables` ("component::variable") after each of n_steps Ecos steps, run in a subprocess."""
    out = tmp_path / "ecos.npy"
    result = subprocess.run([sys.executable, str(PEER), str(ssp_dir), str(n_steps), str(out), *variables],
                            capture_output=True, text=True, env={**os.environ, "TMPDIR": str(tmp_path)})
    assert result.returncode == 0, f"Ecos exited with {result.returncode}: {result.stderr[-2000:]}"
    return np.load(out)


def our_jacobi(ssp_dir: Path, out_dir: Path, columns: list[str], **options) -> np.ndarray:
    """Our Jacobi run's `columns` after each step (the initial row left out, as Ecos gives none)."""
    summary = simulate_ssp(ssp_dir, algorithm="jacobi", out_dir=out_dir, **options)
    assert summary["outcome"] == "completed", summary["reason"]
    rows = read_trajectory(out_dir / "trajectory.csv")
    return np.column_stack([rows[name] for name in columns])[1:]


def test_ecos_and_our_jacobi_agree_on_the_oscillator(fmus, tmp_path):
    ssp = oscillator(fmus, tmp_path / "ssp")
    n_steps = int(round(STOP / STEP))
    theirs = run_ecos(ssp, n_steps, ["a::x", "b::x"], tmp_path)
    ours = our_jacobi(ssp, tmp_path / "ours", ["a.x", "b.x"])
    np.testing.assert_array_equal(ours, theirs)
    # the bindings were applied (x0 = 1 for a; unbound, both integrators would stay at 0)
    assert np.max(np.abs(theirs)) > 0.5


def test_ecos_and_our_jacobi_agree_on_the_plant_and_controller_fmus(project_fmus, tmp_path):
    """The vehicle's SSP as a cosim run writes it: the scenario TOML text bound as a String parameter."""
    ssp = plant_controller_ssp(project_fmus, tmp_path / "ssp")  # flat ground, 1 s
    watched = ["x", "z", "pitch", "bend_angle", "fn_5"]
    theirs = run_ecos(ssp, 100, [f"plant::{name}" for name in watched], tmp_path)
    ours = our_jacobi(ssp, tmp_path / "ours", [f"plant.{name}" for name in watched])
    np.testing.assert_array_equal(ours, theirs)
    assert ours[-1, 0] > ours[0, 0] + 0.01  # and it drove
