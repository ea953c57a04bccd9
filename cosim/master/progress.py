"""A one-line progress display on the terminal for runs longer than a few seconds."""
from __future__ import annotations

import sys
import time
from collections.abc import Callable

# Runs shorter than this (wall time) print nothing.
QUIET_SECONDS = 3.0
REFRESH_SECONDS = 0.5


class ProgressLine:
    def __init__(self, end_time: float, enabled: bool = True, stream=sys.stderr):
        self.end_time, self.enabled, self.stream = end_time, enabled, stream
        self.start = time.perf_counter()
        self._last = self.start
        self._shown = False

    def update(self, t: float, describe: Callable[[], str] | None = None) -> None:
        """Redraw the line at most every REFRESH_SECONDS; `describe()` adds to it."""
        now = time.perf_counter()
        if not self.enabled or now - self.start < QUIET_SECONDS or now - self._last < REFRESH_SECONDS:
            return
        self._last = now
        rtf = t / (now - self.start)
        eta = (self.end_time - t) / rtf if rtf > 0 else float("inf")
        text = describe() if describe is not None else ""
        line = f"t = {t:7.2f} / {self.end_time:.0f} s  {text}  RTF {rtf:5.1f}  at most {eta:5.0f} s left"
        self.stream.write("\r" + line[:110].ljust(110))
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
