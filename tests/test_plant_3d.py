"""The plant on a 3D terrain: the start on a cross slope, the new signals (y, yaw, the yaw-rate
gyro with its noise and bias), and a short closed loop across a slope that rolls the vehicle
and lets it drift."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller import Controller, load_settings
from cosim.outcome import OutcomeMonitor
from cosim.standalone import simulate_standalone
from interface.relief import Band, Relief
from interface.scenario import scenario_from_dict
from interface.vehicle import vehicle_mass
from plant import Plant

SLOPE_DEG = 10.0


def scenario(cross_slope_deg: float = SLOPE_DEG, sensors: dict | None = None, end_time: float = 5.0,
             goal_x: float = 3.0):
    terrain = {"friction": 0.5, "obstacles": []}
    if cross_slope_deg:
        terrain["cross_slope_deg"] = cross_slope_deg
    return scenario_from_dict({"name": "slope", "end_time": end_time, "goal_x": goal_x, "terrain": terrain,
                               "sensors": sensors or {}}, source="test")


def test_the_vehicle_starts_at_rest_on_a_cross_slope_rolled_with_it():
    slope, level = Plant(scenario()), Plant(scenario(0.0))
    try:
        start, flat = slope.outputs(), level.outputs()
        roll = math.radians(SLOPE_DEG)
        for name in ("roll", "incl_front_roll", "incl_rear_roll"):
            assert start[name] == pytest.approx(roll, abs=1e-12)  # left side up: right side down > 0
        assert start["y"] == 0.0 and start["yaw"] == 0.0 and start["gyro_yaw_rate"] == 0.0
        # the beams lie in the rolled modules' planes, so they see the slope as the level ground
        for i in (1, 2, 3):
            assert start[f"range_{i}"] == pytest.approx(flat[f"range_{i}"], abs=2e-4)
        for _ in range(50):
            slope.advance(0.01)
        rested = slope.outputs()
        weight = vehicle_mass(slope._vehicle) * slope._solver_params["gravity"]
        loads = [rested[f"fn_{i}"] for i in range(1, 7)]
        assert sum(loads) == pytest.approx(weight * math.cos(roll), rel=0.02)
        # the downhill (right) wheels carry more
        assert all(right > left for left, right in zip(loads[::2], loads[1::2]))
        assert rested["roll"] == pytest.approx(roll, abs=2e-3)
    finally:
        slope.close()
        level.close()


def test_the_gyro_reads_the_yaw_rate_with_its_bias_and_seeded_noise():
    def readings(sensors):
        plant = Plant(scenario(sensors=sensors))
        values = []
        try:
            for _ in range(60):
                plant.advance(0.01)
                out = plant.outputs()
                values.append((out["gyro_yaw_rate"], out["range_1"]))
        finally:
            plant.close()
        return np.array(values)

    plain = readings({})
    biased = readings({"gyro_bias": 0.005})
    noisy = readings({"gyro_noise_std": 0.01, "range_noise_std": 0.002, "seed": 7})
    assert np.allclose(biased[:, 0] - plain[:, 0], 0.005, atol=1e-12)
    assert np.all(np.abs(plain[:, 0]) < 1e-3)  # at rest, no turning
    assert np.std(noisy[:, 0] - plain[:, 0]) == pytest.approx(0.01, rel=0.35)
    assert np.array_equal(noisy, readings({"gyro_noise_std": 0.01, "range_noise_std": 0.002, "seed": 7}))
    # the gyro draws from its own stream: the range noise is what it was without the gyro's
    ranges_only = readings({"range_noise_std": 0.002, "seed": 7})
    assert np.array_equal(noisy[:, 1], ranges_only[:, 1])


def test_driving_across_a_slope_rolls_the_vehicle_and_it_drifts_down():
    scn = scenario(end_time=4.0, goal_x=10.0)
    settings = load_settings(scn.params, scn.speed)
    monitor = OutcomeMonitor(goal_x=scn.goal_x, end_time=scn.end_time)
    rows = []

    def on_row(t, row):
        rows.append((row["x"], row["y"], row["yaw"], row["roll"], row["incl_front_roll"]))
        monitor.update(t, row)

    simulate_standalone(scn, Controller(settings), settings.period, on_row,
                        should_stop=lambda: monitor.outcome is not None)
    x, y, yaw, roll, front_roll = np.array(rows).T
    assert monitor.outcome == "timeout"  # still driving
    assert x[-1] - x[0] > 0.8
    assert monitor.max_abs_roll == pytest.approx(math.radians(SLOPE_DEG), abs=math.radians(0.5))
    assert np.all(np.abs(front_roll[50:] - math.radians(SLOPE_DEG)) < math.radians(0.5))
    # down the slope (to the right), at a few mm per second: the baseline a heading hold must beat
    assert y[-1] < -0.01 and np.all(np.diff(y[100:]) < 0)
    assert abs(yaw[-1]) < math.radians(1.0)


WHEEL_TORQUES = [f"wheel_torque_{i}" for i in range(1, 7)]
# Open loop, as tests/test_plant.py drives the profile: all six wheels within their traction
# (the coarse step is taken), or the rear ones spinning (it is not).
DRIVES = {"rolling": (6.0, 6.0), "spinning": (0.0, 25.0)}


# Gentle enough that the wheels' sideways creep stays within the coarse step's slip limit
# (on 10 deg it does not: half the friction's proportional zone).
COARSE_SLOPE_DEG = 4.0


def _scripted_run(drive: str, solver: dict | None = None):
    """On a 4 deg cross slope, the drive pushes 0.7 s towards and onto a 0.1 m step at 20 deg,
    then the vehicle coasts for 0.2 s; the trace of x, y, z, x_front, pitch, roll, yaw and how
    many exchange steps were coarse."""
    scn = scenario_from_dict({"name": "coarse", "end_time": 5.0, "goal_x": 3.0, "terrain": {
        "friction": 0.7, "cross_slope_deg": COARSE_SLOPE_DEG,
        "obstacles": [{"type": "step", "x": 1.7, "height": 0.1, "angle_deg": 20.0}]}, "solver": solver or {}},
        source="test")
    plant = Plant(scn)
    front_middle, rear = DRIVES[drive]
    on = {**dict.fromkeys(WHEEL_TORQUES[:4], front_middle), **dict.fromkeys(WHEEL_TORQUES[4:], rear)}
    trace = []
    try:
        for i in range(90):
            plant.set_inputs(on if i < 70 else dict.fromkeys(WHEEL_TORQUES, 0.0))
            plant.advance(0.01)
            out = plant.outputs()
            trace.append([out[name] for name in ("x", "y", "z", "x_front", "pitch", "roll", "yaw")])
        return np.array(trace), plant.coarse_exchange_steps
    finally:
        plant.close()


@pytest.mark.parametrize("drive", DRIVES)
def test_the_coarse_step_on_a_3d_terrain_changes_little(drive):
    chosen = Plant(scenario())._params["solver"]["step_size"]
    coarse, coarse_steps = _scripted_run(drive)
    plain, _ = _scripted_run(drive, solver={"coarse_step_factor": 1})
    fine, _ = _scripted_run(drive, solver={"step_size": chosen / 10, "coarse_step_factor": 1})
    assert coarse[-1, 3] > 1.7  # the front axle beyond the step's edge line
    if drive == "spinning":
        assert coarse_steps == 0
    else:
        assert coarse_steps >= 20
    # what the coarse step adds to the chosen step's error: 0.4 mm measured
    assert np.max(np.abs(coarse[:, :4] - plain[:, :4])) < 0.001
    assert np.max(np.abs(coarse[:, 4:] - plain[:, 4:])) < 0.001
    # the chosen step itself: 4.6 (spinning) and 5.8 mm (rolling, 0.57 m/s into the angled
    # edge) off a ten times finer one, against 5 mm on the profile (tests/test_plant.py)
    assert np.max(np.abs(coarse[:, :4] - fine[:, :4])) < 0.0075
    assert np.max(np.abs(coarse[:, 4:] - fine[:, 4:])) < 0.01


def test_the_mesh_path_on_an_extruded_step_drives_as_the_profile_path():
    """The same extruded terrain as the profile (2D queries) and as its relief (the 3D mesh,
    its queries, its coarse-step rule): an open-loop drive up a 0.1 m step agrees."""
    scn = scenario_from_dict({"name": "same", "end_time": 5.0, "goal_x": 3.0, "terrain": {
        "friction": 0.7, "obstacles": [{"type": "step", "x": 1.55, "height": 0.1}]}}, source="test")
    as_mesh = dataclasses.replace(scn, relief=Relief(bands=(Band(0.0, scn.profile),), cross_slope=0.0, heightmap=None,
                                                     x_range=(float(scn.profile[0, 0]), float(scn.profile[-1, 0]))))
    traces = []
    for terrain in (scn, as_mesh):
        plant = Plant(terrain)
        trace = []
        try:
            for i in range(90):
                plant.set_inputs(dict.fromkeys(WHEEL_TORQUES, 6.0 if i < 70 else 0.0))
                plant.advance(0.01)
                out = plant.outputs()
                trace.append([out[name] for name in ("x", "z", "x_front", "pitch", "range_1", "range_2", "range_3",
                                                     *(f"fn_{i}" for i in range(1, 7)))])
        finally:
            plant.close()
        traces.append(np.array(trace))
    profile, mesh = traces
    assert profile[-1, 2] > 1.55  # the front axle up the step
    assert np.max(np.abs(profile[:, :4] - mesh[:, :4])) < 1e-4  # 5 um measured
    assert np.max(np.abs(profile[:, 4:7] - mesh[:, 4:7])) < 1e-4
    # the normal forces' sums (contact by contact they differ where a wheel meets the edge)
    assert np.sum(profile[-20:, 7:], axis=1) == pytest.approx(np.sum(mesh[-20:, 7:], axis=1), rel=0.02)


def test_a_step_at_30_deg_is_climbed_and_its_angle_shows_in_roll_and_heading():
    """The controller over a 0.1 m step whose left end is nearer: the left wheels meet it first,
    the frame rolls and the vehicle leaves it turned left (the heading hold turns it back over
    seconds: its skid steering turns the vehicle at about a tenth of its task)."""
    scn = scenario_from_dict({"name": "angled", "end_time": 40.0, "goal_x": 2.6, "terrain": {
        "friction": 0.5, "obstacles": [{"type": "step", "x": 2.0, "height": 0.1, "angle_deg": 30.0}]}},
        source="test")
    settings = load_settings(scn.params, scn.speed)
    monitor = OutcomeMonitor(goal_x=scn.goal_x, end_time=scn.end_time)
    last, yaw = {}, []

    def on_row(t, row):
        last.update(row)
        yaw.append(row["yaw"])
        monitor.update(t, row)

    simulate_standalone(scn, Controller(settings), settings.period, on_row,
                        should_stop=lambda: monitor.outcome is not None)
    assert monitor.outcome == "completed"
    assert "step_climb" in monitor.modes_visited
    assert math.radians(0.02) < monitor.max_abs_roll < math.radians(5)  # on the extruded step: below 1e-4 rad
    # turned towards the nearer (left) end on the way (the extruded step turns it by nothing)
    assert max(yaw) > math.radians(1.0) and last["y"] > 0.0
