"""An FMU that goes wrong on purpose at a set time: the master's fault handling is tested on it.

failure (what happens in the step that ends after fail_at):
  "raise"  an exception in do_step (pythonfmu reports fmi2Fatal),
  "refuse" do_step returns False (pythonfmu reports fmi2Discard),
  "read"   reading the output raises (pythonfmu reports fmi2Error from fmi2GetReal),
  "nan", "inf"  the output becomes non-finite,
  "none"   never fails: y = u + 1.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String

# A generic FMU, free of the project's packages, with the one workaround every pythonfmu 0.7.0
# script needs (fmu/fmu_ports.py, hold_namespace): its library releases a reference to this
# namespace per instance after running this code again in it, so the code takes one each time.
globals().setdefault("_held_namespaces", []).append(globals())


class Faulty(Fmi2Slave):
    description = "y = u + 1 until fail_at, then fails as 'failure' says"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.failure = "none"
        self.fail_at = 1.0
        self.u = 0.0
        self.y = 0.0
        self.failed = False
        self.register_variable(String("failure", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=self.read_y))

    def read_y(self):
        if self.failed and self.failure == "read":
            raise RuntimeError("deliberate failure reading y")
        return self.y

    def do_step(self, current_time, step_size):
        self.failed = current_time + step_size > self.fail_at + 1e-9
        if self.failed and self.failure == "raise":
            raise RuntimeError("deliberate failure in do_step")
        if self.failed and self.failure == "refuse":
            return False
        if self.failed and self.failure in ("nan", "inf"):
            self.y = math.nan if self.failure == "nan" else math.inf
        else:
            self.y = self.u + 1.0
        return True
