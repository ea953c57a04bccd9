"""The baseline controller (controller.baseline.BaselineController) behind the same FMU interface
as the situational one: a drop-in replacement for the controller component."""
from controller.baseline import BaselineController as BaselineLogic
from fmu.controller_fmu import Controller
from fmu.fmu_ports import hold_namespace

hold_namespace(globals())  # see fmu_ports


class BaselineController(Controller):
    description = "Baseline controller of the six-wheeled vehicle (same interface as Controller)"
    controller_class = BaselineLogic
