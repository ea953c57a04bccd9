"""An FMU that goes wrong on purpose at a set time: the master's fault handling is tested on it.

failure: "raise" (an exception in do_step, which pythonfmu reports as fmi2Fatal),
"error" (do_step returns False: fmi2Error), "nan" or "inf" (a non-finite output), "none".
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String


class Faulty(Fmi2Slave):
    description = "follows its input until fail_at, then fails as 'failure' says"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.failure = "none"
        self.fail_at = 1.0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(String("failure", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        failing = current_time + step_size > self.fail_at + 1e-12
        if failing and self.failure == "raise":
            raise RuntimeError("deliberate failure in do_step")
        if failing and self.failure == "error":
            return False
        if failing and self.failure in ("nan", "inf"):
            self.y = math.nan if self.failure == "nan" else math.inf
        else:
            self.y = self.u + 1.0
        return True
