"""Ecos (ecospy 0.7.2, a C++ co-simulation engine) as a peer of our master, for the tests and the
benchmarks: load it, run an SSP directory with its parameter bindings, read Real variables.

ecospy's library needs libtbb.so.12, which the pip package tbb installs into <prefix>/lib, a folder
the dynamic loader does not search. Loaded first by its path, it is in the process under its soname
and the loader resolves ecospy's dependency to it: what LD_LIBRARY_PATH=<prefix>/lib would do,
without having to be set before the process starts.

Ecos ignores the status its FMUs return and calls on after an fmi2Fatal, which pythonfmu answers
with a crash (docs/ecos.md): where that must not take the caller down, run this file as a script,
    python tests/ecos_peer.py SSP_DIR N_STEPS OUT.npy component::variable ...
which saves the variables after each of the N_STEPS steps as an (N_STEPS, variables) array.
"""
from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np

from cosim.master import read_ssp
from cosim.master.ssp import PARAMETER_SET

TBB = Path(sys.prefix) / "lib" / "libtbb.so.12"


def load_ecospy():
    """The ecospy module, its TBB dependency loaded first."""
    if not TBB.is_file():
        raise ImportError(f"Ecos needs {TBB}: install the pinned test extra (pip install -e '.[test]')")
    ctypes.CDLL(str(TBB), mode=ctypes.RTLD_GLOBAL)
    import ecospy
    return ecospy


def ecos_simulation(ssp_dir: str | Path):
    """An initialised EcosSimulation of the SSP directory at its own step size, every component's
    parameter binding applied; the caller frees it."""
    ecospy = load_ecospy()
    ecospy.EcosLib.set_log_level("warn")
    simulation = ecospy.EcosSimulation(step_size=read_ssp(ssp_dir).step_size, ssp_path=str(ssp_dir))
    simulation.init(parameter_set=PARAMETER_SET)
    return simulation


def run_ecos(ssp_dir: str | Path, n_steps: int, variables: list[str]) -> np.ndarray:
    """The Real `variables` ("component::variable") after each of `n_steps` Ecos steps."""
    simulation = ecos_simulation(ssp_dir)
    try:
        rows = []
        for _ in range(n_steps):
            simulation.step(1)
            rows.append([simulation.get_real(name) for name in variables])
        simulation.terminate()
        return np.array(rows)
    finally:
        simulation.free()


if __name__ == "__main__":
    ssp, steps, out, *names = sys.argv[1:]
    np.save(out, run_ecos(ssp, int(steps), names))
