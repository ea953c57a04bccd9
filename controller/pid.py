"""The regulators (paper, step 6) and the task generator's ramps (step 3)."""
from __future__ import annotations

from .settings import Gains


class PID:
    """u = kp e + ki integral(e) + kd de/dt, saturated at +-limit. The derivative comes from the
    measured rate (no kick when a task jumps). Anti-windup: the integral stops growing while the
    output is saturated in the direction it would grow, and never alone exceeds the limit."""

    def __init__(self, gains: Gains, limit: float, period: float):
        self.gains, self.limit, self.period = gains, limit, period
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def take_over(self, force: float) -> None:
        """The integral takes on `force`, a feedforward that ends, so the output does not jump."""
        if self.gains.ki > 0:
            bound = self.limit / self.gains.ki
            self.integral = min(max(self.integral + force / self.gains.ki, -bound), bound)

    def step(self, error: float, error_rate: float = 0.0, gain_scale: float = 1.0) -> float:
        gains = self.gains
        kp, ki, kd = gain_scale * gains.kp, gain_scale * gains.ki, gain_scale * gains.kd
        unsaturated = kp * error + ki * self.integral + kd * error_rate
        pushing_out = (unsaturated >= self.limit and error > 0) or (unsaturated <= -self.limit and error < 0)
        if ki > 0 and not pushing_out:
            self.integral += error * self.period
            bound = self.limit / ki
            self.integral = min(max(self.integral, -bound), bound)
        u = kp * error + ki * self.integral + kd * error_rate
        return min(max(u, -self.limit), self.limit)


class Ramp:
    """A task that moves towards its goal at a bounded rate: the time dependency the task
    generator forms for a drive over each control period."""

    def __init__(self, value: float, period: float):
        self.value, self.rate, self.period = value, 0.0, period

    def reset(self, value: float) -> None:
        self.value, self.rate = value, 0.0

    def toward(self, goal: float, max_rate: float) -> float:
        step = max_rate * self.period
        new = self.value + min(max(goal - self.value, -step), step)
        self.rate = (new - self.value) / self.period
        self.value = new
        return new
