"""How a run's end is judged, and that its trajectory reaches the disk as it goes."""
import math

import numpy as np
import pytest

from cosim.outcome import OutcomeMonitor
from cosim.master.trajectory import FLUSH_EVERY, TrajectoryWriter, read_trajectory


def row(x=0.0, x_rear=-1.2, pitch=0.0, roll=0.0, mode=0):
    return {"x": x, "x_rear": x_rear, "pitch": pitch, "roll": roll, "mode": mode}


def test_completed_when_rear_axle_passes_goal():
    monitor = OutcomeMonitor(goal_x=4.0, end_time=60.0)
    assert monitor.update(1.0, row(x_rear=3.99)) is None
    assert monitor.update(1.01, row(x_rear=4.01)) == "completed"
    assert monitor.completion_time == 1.01


def test_timeout_at_end_time():
    monitor = OutcomeMonitor(goal_x=4.0, end_time=2.0)
    assert monitor.update(1.99, row()) is None
    assert monitor.update(2.0, row()) == "timeout"


@pytest.mark.parametrize("pitch, roll", [(math.radians(85), 0.0), (0.0, math.radians(-35))])
def test_tipped_over(pitch, roll):
    monitor = OutcomeMonitor(goal_x=4.0, end_time=60.0)
    assert monitor.update(0.5, row(pitch=pitch, roll=roll)) == "tipped_over"


def test_emergency_stop_needs_the_vehicle_to_stand_still():
    monitor = OutcomeMonitor(goal_x=4.0, end_time=60.0)
    t, x = 0.0, 0.0
    for _ in range(300):  # mode 4 while still rolling at 0.1 m/s: not over
        t, x = t + 0.01, x + 0.001
        assert monitor.update(t, row(x=x, mode=4)) is None
    outcomes = [monitor.update(t + 0.01 * k, row(x=x, mode=4)) for k in range(1, 120)]
    assert outcomes[90] is None and outcomes[-1] == "emergency_stop"
    assert monitor.modes_visited == ["emergency_stop"]


def test_trajectory_rows_reach_the_disk_before_close(tmp_path):
    path = tmp_path / "trajectory.csv"
    writer = TrajectoryWriter(path, ["x", "mode"])
    for k in range(FLUSH_EVERY * 3):
        writer.write(k * 0.01, {"x": k * 0.1, "mode": np.int64(1)})
    on_disk = read_trajectory(path)  # still open, as during a run
    assert len(on_disk) == FLUSH_EVERY * 3
    writer.close()
    np.testing.assert_allclose(on_disk["x"], np.arange(FLUSH_EVERY * 3) * 0.1)
    assert path.read_text().splitlines()[1] == "0.0,0.0,1"


def test_trajectory_rows_are_the_text_csv_writes_of_each_value(tmp_path):
    """A row of floats and ints is formatted in one go: the same text as csv.writer writing
    repr of each; bools and numpy numbers as before (a bool as 1.0, numpy's int as an int)."""
    path = tmp_path / "trajectory.csv"
    values = [0.1, -2.5e-17, 1e16, 123456789.123, 3, float("nan"), float("inf")]
    columns = [f"c{k}" for k in range(len(values))]
    with TrajectoryWriter(path, columns) as writer:
        writer.write(0.01, dict(zip(columns, values)))
        writer.write(0.02, dict(zip(columns, [True, np.int64(7), np.float64(0.3), 1, 2.0, -0.0, 5])))
    rows = path.read_bytes().split(b"\r\n")
    assert rows[1] == b"0.01," + b",".join(repr(v).encode() for v in values)
    assert rows[2] == b"0.02,1.0,7,0.3,1,2.0,-0.0,5" and rows[3] == b""
