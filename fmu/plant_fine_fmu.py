"""The same plant at another fidelity: explicit midpoint integration at a 1 ms step, ten times
finer than the reference GeneralizedAlpha 10 ms. Only the defaults of the solver parameters differ."""
from plant_fmu import Plant


class PlantFine(Plant):
    description = "The vehicle plant integrated by ExplicitMidpoint at 1 ms (a finer-step reference)"
    default_integrator = "ExplicitMidpoint"
    default_solver_step_size = 1e-3
