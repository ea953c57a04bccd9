"""The situational controller (controller.Controller) as an FMI 2.0 co-simulation FMU: inputs
SENSORS, outputs COMMANDS and DIAGNOSTICS (interface.signals; mode and stage are Integer). A thin
wrapper: the control logic is all in controller/.

Each step hands the controller the sensors sampled at the step's start and holds the commands it
returns over the next step. Parameters: the scenario (TOML text of a scenario file: the cruise speed and its
[controller] overrides), the vehicle file and the controller settings file (defaults: bundled).
"""
from pythonfmu import Fmi2Causality

from controller import Controller as SituationalController, load_settings
from fmu.fmu_ports import BUNDLED_VEHICLE, SignalSlave, bundled_or_given, hold_namespace
from interface.config import parse_toml
from interface.scenario import scenario_from_dict
from interface.signals import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS

BUNDLED_SETTINGS = "controllers/situational.toml"
SCENARIO_SOURCE = "controller FMU parameter 'scenario'"

hold_namespace(globals())  # see fmu_ports


class Controller(SignalSlave):
    description = "Situational controller of the six-wheeled vehicle: modes, stages, PID drives"
    controller_class = SituationalController

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.scenario = ""
        self.vehicle = ""
        self.settings = ""
        self.register_parameter("scenario", "the scenario: TOML text of a scenario file (required: cruise speed, [controller] overrides)")
        self.register_parameter("vehicle", f"vehicle TOML file; empty: the bundled {BUNDLED_VEHICLE}")
        self.register_parameter("settings", f"controller settings TOML; empty: the bundled {BUNDLED_SETTINGS}")
        self.inputs = self.register_signals(CONTROLLER_INPUTS, Fmi2Causality.input)
        self.outputs = self.register_signals(CONTROLLER_OUTPUTS, Fmi2Causality.output)
        self.controller = None

    def exit_initialization_mode(self):
        if not self.scenario:
            raise ValueError("parameter 'scenario' is not set")
        scenario = scenario_from_dict(parse_toml(self.scenario, SCENARIO_SOURCE), source=SCENARIO_SOURCE,
                                      vehicle_path=bundled_or_given(self.vehicle, self.resources, BUNDLED_VEHICLE))
        settings = load_settings(scenario.params, scenario.speed,
                                 path=bundled_or_given(self.settings, self.resources, BUNDLED_SETTINGS),
                                 overrides=scenario.controller, overrides_source=scenario.source)
        self.controller = self.controller_class(settings)

    def do_step(self, current_time, step_size):
        self.outputs.store(self.controller.step(current_time, dict(self.inputs)))
        return True
