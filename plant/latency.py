"""The sensors' latency: every sensor reading the plant outputs is the one of `latency` ago."""
from __future__ import annotations

from collections import deque

from interface.config import ConfigError


class SensorDelay:
    """A delay line over the plant's sensor samples, counted in integrator steps (whole numbers,
    so the lookup is exact). `delayed(step, sample)` records the sample taken at integrator step
    `step` and returns the one taken `latency` earlier; until that much time has passed, the
    first sample (the vehicle at rest) repeats."""

    def __init__(self, latency: float, integrator_step: float, source: str):
        self._latency, self._source = latency, source
        self._delay_steps = round(latency / integrator_step)
        self._samples: deque[tuple[int, dict[str, float]]] = deque()

    @property
    def active(self) -> bool:
        return self._delay_steps > 0

    def delayed(self, step: int, sample: dict[str, float]) -> dict[str, float]:
        self._samples.append((step, sample))
        wanted = step - self._delay_steps
        # drop what is older than the sample wanted (the oldest one left is the one returned)
        while len(self._samples) > 1 and self._samples[1][0] <= wanted:
            self._samples.popleft()
        taken_at, value = self._samples[0]
        if wanted > 0 and taken_at != wanted:
            raise ConfigError(self._source, "sensors.latency",
                              f"{self._latency!r} s is not a whole number of the exchange steps the plant is "
                              f"advanced by: there is no sample taken {self._latency!r} s before t = "
                              f"{step * self._latency / self._delay_steps:.4f} s")
        return value
