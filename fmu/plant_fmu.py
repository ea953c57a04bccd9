"""The plant (plant.Plant) as an FMI 2.0 co-simulation FMU: inputs COMMANDS, outputs SENSORS and
GROUND_TRUTH (interface.signals). A thin wrapper: the physics is all in plant/.

Parameters: the scenario (required; the TOML text of a scenario file, so that an SSP directory
carries it wherever it goes), the vehicle file (default: the bundled reference
vehicle), and solver settings that override the files' [solver] table when set.
"""
from pythonfmu import Fmi2Causality, Real

from fmu.fmu_ports import BUNDLED_VEHICLE, SignalSlave, bundled_or_given, hold_namespace
from interface.config import parse_toml
from interface.scenario import scenario_from_dict
from interface.signals import PLANT_INPUTS, PLANT_OUTPUTS
from plant import Plant as VehiclePlant

SCENARIO_SOURCE = "plant FMU parameter 'scenario'"

hold_namespace(globals())  # see fmu_ports


class Plant(SignalSlave):
    description = "Six-wheeled vehicle with a transformable frame on the scenario's terrain (Exudyn)"
    # Solver settings of this FMU when its parameters are left unset ("" and 0: as the files say).
    default_integrator = ""
    default_solver_step_size = 0.0

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.scenario = ""
        self.vehicle = ""
        self.integrator = self.default_integrator
        self.solver_step_size = self.default_solver_step_size
        self.register_parameter("scenario", "the scenario: TOML text of a scenario file (required)")
        self.register_parameter("vehicle", f"vehicle TOML file; empty: the bundled {BUNDLED_VEHICLE}")
        self.register_parameter("integrator", "GeneralizedAlpha, ExplicitMidpoint or RK44; empty: as the files say")
        self.register_parameter("solver_step_size", "integrator step [s]; 0: as the files say", kind=Real)
        self.inputs = self.register_signals(PLANT_INPUTS, Fmi2Causality.input)
        self.outputs = self.register_signals(PLANT_OUTPUTS, Fmi2Causality.output)
        self.plant = None

    def exit_initialization_mode(self):
        if not self.scenario:
            raise ValueError("parameter 'scenario' is not set")
        data = parse_toml(self.scenario, SCENARIO_SOURCE)
        solver = dict(data.get("solver", {}))
        if self.integrator:
            solver["integrator"] = self.integrator
        if self.solver_step_size > 0:
            solver["step_size"] = self.solver_step_size
        if solver:
            data["solver"] = solver
        scenario = scenario_from_dict(data, source=SCENARIO_SOURCE,
                                      vehicle_path=bundled_or_given(self.vehicle, self.resources, BUNDLED_VEHICLE))
        self.plant = VehiclePlant(scenario)
        self.outputs.store(self.plant.outputs())

    def do_step(self, current_time, step_size):
        self.plant.set_inputs(self.inputs)
        self.plant.advance(step_size)
        self.outputs.store(self.plant.outputs())
        return True

    def terminate(self):
        if self.plant is not None:
            self.plant.close()
