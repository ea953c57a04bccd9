"""Systems and peers the tests share: the two-FMU oscillator, the plant and controller SSP, and
a run of an SSP under libcosim."""
from __future__ import annotations

import gc
from types import SimpleNamespace

import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

from cosim.master.ssp import ComponentSpec, write_ssp
from cosim.project_ssp import write_project_ssp
from interface.resources import data_file

STEP = 0.1
STOP = 2.0
FLAT = data_file("scenarios", "flat.toml")


def real(name):
    return SimpleNamespace(name=name, type="Real")


def integer(name):
    return SimpleNamespace(name=name, type="Integer")


def oscillator(fmus, ssp_dir, **ssp_options):
    """x_a' = x_b, x_b' = -x_a split across two integrator FMUs: a harmonic oscillator."""
    def integrator(name, gain, x0):
        return ComponentSpec(name, fmus["integrator"], [real("u")], [real("x"), integer("steps")],
                             {"gain": gain, "x0": x0})
    return write_ssp(ssp_dir, [integrator("a", 1.0, 1.0), integrator("b", -1.0, 0.0)],
                     connections=[("a", "x", "b", "u"), ("b", "x", "a", "u")],
                     step_size=STEP, stop_time=STOP, **ssp_options)


def plant_controller_ssp(project_fmus, ssp_dir, plant="exudyn", controller="situational", scenario_text=None):
    """The project SSP of plant and controller on flat ground (or the scenario `scenario_text`)."""
    return write_project_ssp(ssp_dir, scenario_text or FLAT.read_text(), plant, controller,
                             fmu_dir=project_fmus.out_dir, stop_time=1.0)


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
