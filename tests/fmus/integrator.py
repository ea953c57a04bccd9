"""Integrator: x' = gain * u, one explicit Euler update per communication step.

Two of them, gains +1 and -1, wired output to input make a harmonic oscillator whose
co-simulated trajectory is known exactly for either ordering of the master.
Also counts its steps (an Integer output) so Integer exchange is exercised.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

# A generic FMU, free of the project's packages, with the one workaround every pythonfmu 0.7.0
# script needs (fmu/fmu_ports.py, hold_namespace): its library releases a reference to this
# namespace per instance after running this code again in it, so the code takes one each time.
globals().setdefault("_held_namespaces", []).append(globals())


class Integrator(Fmi2Slave):
    description = "x' = gain * u, explicit Euler per step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 1.0
        self.x0 = 0.0
        self.u = 0.0
        self.x = 0.0
        self.steps = 0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Integer("steps", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def exit_initialization_mode(self):
        self.x = self.x0

    def do_step(self, current_time, step_size):
        self.x += step_size * self.gain * self.u
        self.steps += 1
        return True
