"""SIGINT (Ctrl-C) and SIGTERM stop a run: they raise `Interrupted` in the main thread, at once
in Python code, and at the end of the current step inside foreign code (an FMU's doStep, an
Exudyn solve), which would otherwise take the exception for its own failure: a pythonfmu FMU
reports it as fmi2Fatal, Exudyn's SolveSteps as a SystemError.

`stopped_by_signals()` installs the handlers (the command line does, for every command);
`deferred` marks the foreign calls:

    with deferred:
        slave.step(t, h)
"""
from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived. A KeyboardInterrupt, so that code which lets those through
    (the plant's solve, `except Exception`) lets this through too."""

    def __init__(self, signum: int):
        self.signum = signum
        self.note = ""  # what the interrupted command kept, for its message
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a process ended by it: 130, 143."""
        return 128 + self.signum


class _Deferred:
    """Reentrant: while any `with deferred:` is open a signal is only noted; leaving the
    outermost raises it."""

    def __init__(self):
        self.depth = 0
        self.pending: int | None = None

    def __enter__(self) -> None:
        self.depth += 1

    def __exit__(self, *exc) -> None:
        self.depth -= 1
        if self.depth == 0 and self.pending is not None:
            signum, self.pending = self.pending, None
            raise Interrupted(signum)


deferred = _Deferred()


def _handler(signum: int, _frame) -> None:
    if deferred.depth:
        deferred.pending = signum
        return
    raise Interrupted(signum)


@contextlib.contextmanager
def stopped_by_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise Interrupted while inside. A SIGINT the process was started to
    ignore (`nohup`, a background job of a script) stays ignored, as Python itself does."""
    previous = {}
    for signum in SIGNALS:
        if signum == signal.SIGINT and signal.getsignal(signum) == signal.SIG_IGN:
            continue
        previous[signum] = signal.signal(signum, _handler)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
