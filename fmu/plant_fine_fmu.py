"""The same plant at another fidelity: explicit midpoint integration at a 0.5 ms step,
twenty times finer than the reference GeneralizedAlpha 10 ms (at 1 ms it diverged
after 0.07 s on flat ground). Only the defaults of the solver parameters differ."""
from fmu.fmu_ports import hold_namespace
from fmu.plant_fmu import Plant

hold_namespace(globals())  # see fmu_ports


class PlantFine(Plant):
    description = "The vehicle plant integrated by ExplicitMidpoint at 0.5 ms (a finer-step reference)"
    default_integrator = "ExplicitMidpoint"
    default_solver_step_size = 5e-4
