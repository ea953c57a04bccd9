"""The plant on a 3D terrain: the start on a cross slope, the new signals (y, yaw, the yaw-rate
gyro with its noise and bias), and a short closed loop across a slope that rolls the vehicle
and lets it drift."""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller import Controller, load_settings
from cosim.outcome import OutcomeMonitor
from cosim.standalone import simulate_standalone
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
