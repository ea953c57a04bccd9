"""Child processes the tests send real signals to: a long run, started with the default SIGINT
handling, its rows watched as they come."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from cosim.run import COLUMNS
from interface.config import REPO_ROOT

LONG_RUN = """name = "long"
end_time = 120.0
goal_x = 40.0

[terrain]
friction = 0.5
obstacles = [{ type = "step", x = 2.5, height = 0.25 }]
"""


def start(args: list[str], **kwargs) -> subprocess.Popen:
    """A child process with the default SIGINT handling, whatever this test process was started
    with (a background job of a script ignores SIGINT, and its children inherit that)."""
    return subprocess.Popen([sys.executable, *args], cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kwargs)


def wait_for_rows(trajectory: Path, rows: int, child: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert child.poll() is None, child.communicate()
        if trajectory.is_file() and trajectory.read_text().count("\n") > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"no {rows} rows in {trajectory} after {timeout} s")


def stop_with(child: subprocess.Popen, signum: int) -> tuple[float, float]:
    """Send the signal; (the wall-clock time it was sent, the seconds until the child exited)."""
    sent, start = time.time(), time.perf_counter()
    child.send_signal(signum)
    child.wait(timeout=10)
    return sent, time.perf_counter() - start


def whole_rows(trajectory: Path) -> list[list[str]]:
    lines = trajectory.read_text().splitlines()
    assert trajectory.read_text().endswith("\n")
    rows = [line.split(",") for line in lines[1:]]
    assert all(len(row) == len(COLUMNS) + 1 for row in rows), "a row is cut"
    return rows
