"""SIGINT and SIGTERM, sent for real to a child process, stop a run within a second wherever they
land: the run keeps every whole row, says `interrupted` in summary.json, exits 130 or 143 and
leaves no extracted FMUs behind. The plant never takes an interrupt for a failed solver step."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from interface.config import REPO_ROOT

from processes import LONG_RUN, start, stop_with, wait_for_rows, whole_rows

@pytest.mark.parametrize("coupling, signum", [("standalone", signal.SIGINT), ("standalone", signal.SIGTERM),
                                              ("cosim", signal.SIGINT), ("cosim", signal.SIGTERM)])
def test_a_signal_stops_a_run_within_a_second_keeping_every_row(tmp_path, coupling, signum):
    scenario = tmp_path / "long.toml"
    scenario.write_text(LONG_RUN)
    out = tmp_path / "out"
    child = start(["-m", "cosim", "run", str(scenario), "--out", str(out), "--no-plots",
                   *(["--standalone"] if coupling == "standalone" else [])])
    # in the cosim coupling nearly all of a step's time is spent inside the plant FMU's doStep
    wait_for_rows(out / "trajectory.csv", 150, child)
    sent, took = stop_with(child, signum)
    stderr = child.stderr.read()
    assert child.returncode == 128 + signum, stderr
    # the run stops at once (tens of ms); the interpreter's own exit takes some 0.3 to 0.8 s more
    # on a loaded machine
    assert (out / "summary.json").stat().st_mtime - sent < 1.0 and took < 2.0
    assert f"interrupted by {signal.Signals(signum).name}" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["reason"] == f"interrupted by {signal.Signals(signum).name}"
    rows = whole_rows(out / "trajectory.csv")
    assert float(rows[-1][0]) == pytest.approx(summary["sim_time"]) and summary["sim_time"] > 1.0
    assert not (out / "run.lock").exists()  # the run ended: the folder is free and finished
    leftovers = list(Path(tempfile.gettempdir()).glob(f"cosim-fmus-{child.pid}-*"))
    assert leftovers == []
    if coupling == "cosim":
        master = json.loads((out / "cosim" / "summary.json").read_text())
        assert master["outcome"] == "interrupted"


def test_the_plant_hands_an_interrupt_back_and_never_rescues_it(tmp_path):
    """With Python's own Ctrl-C handling (no handler of ours), a KeyboardInterrupt raised while
    Exudyn solves comes back as a SystemError; the plant must raise it, not rescue the step."""
    script = tmp_path / "plant_loop.py"
    script.write_text(f"""
import sys
from interface.scenario import load_scenario
from plant import Plant
plant = Plant(load_scenario({str(REPO_ROOT / 'scenarios' / 'step_0.25.toml')!r}))
print("stepping", flush=True)
try:
    while plant.time < 3000:
        plant.advance(0.01)
except KeyboardInterrupt:
    print("interrupted at", plant.time, "rescued", plant.rescued_steps, flush=True)
    sys.exit(3)
""")
    child = start([str(script)])
    assert child.stdout.readline() == "stepping\n"
    time.sleep(1.0)
    _, took = stop_with(child, signal.SIGINT)
    out = child.stdout.read()
    assert child.returncode == 3, child.stderr.read()
    assert took < 2.0 and out.startswith("interrupted at") and out.split()[-1] == "0"


def test_a_killed_run_leaves_its_lock_and_no_summary_and_its_fmus_go_with_the_next_run(tmp_path):
    scenario = tmp_path / "long.toml"
    scenario.write_text(LONG_RUN)
    out = tmp_path / "out"
    child = start(["-m", "cosim", "run", str(scenario), "--out", str(out), "--no-plots"])
    wait_for_rows(out / "trajectory.csv", 20, child)
    stop_with(child, signal.SIGKILL)
    assert (out / "run.lock").read_text().strip() == str(child.pid)     # unfinished: its lock is left
    assert not (out / "summary.json").exists()
    whole_rows(out / "trajectory.csv")
    left = list(Path(tempfile.gettempdir()).glob(f"cosim-fmus-{child.pid}-*"))
    assert len(left) == 1                                                 # nothing ran its exit handlers
    again = subprocess.run([sys.executable, "-m", "cosim", "run", str(scenario), "--out", str(out)],
                           cwd=REPO_ROOT, capture_output=True, text=True)
    assert again.returncode == 2 and f"output folder {out}: holds a killed run" in again.stderr
    assert "--overwrite" in again.stderr and "Traceback" not in again.stderr
    short = tmp_path / "short.toml"
    short.write_text(LONG_RUN.replace("end_time = 120.0", "end_time = 0.1"))
    next_run = subprocess.run([sys.executable, "-m", "cosim", "run", str(short), "--out", str(tmp_path / "next"),
                               "--no-plots"], cwd=REPO_ROOT, capture_output=True, text=True)
    assert next_run.returncode == 1, next_run.stderr                      # a timeout at 0.1 s
    assert not left[0].exists()                                           # the killed run's FMUs went with it
