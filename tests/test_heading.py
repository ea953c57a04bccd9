"""The heading hold (controller/heading.py) and the roll guard on a side slope: the gyro's bias
learnt from the start, the skid steering's direction, and two short closed loops on the plant."""
from __future__ import annotations

import math

import pytest

from controller import Controller, load_settings
from controller.heading import crab_angle
from controller.stage import EMERGENCY_STOP
from cosim.outcome import OutcomeMonitor
from cosim.standalone import simulate_standalone
from interface.scenario import scenario_from_dict
from interface.signals import SENSOR_NAMES

BIAS = 0.005   # [rad/s]


def scenario(end_time: float, goal_x: float, cross_slope_deg: float = 0.0, sensors: dict | None = None):
    return scenario_from_dict({"name": "heading", "end_time": end_time, "goal_x": goal_x, "speed": 0.3,
                               "terrain": {"friction": 0.5, "cross_slope_deg": cross_slope_deg, "obstacles": []},
                               "sensors": sensors or {}}, source="test")


def rolling_sensors(settings, gyro: float) -> dict[str, float]:
    """Level ground, straight, every wheel rolling at the cruise speed, the gyro reading `gyro`."""
    v = settings.vehicle
    sensors = dict.fromkeys(SENSOR_NAMES, 0.0)
    for i, finder in enumerate(v.rangefinders, 1):
        sensors[f"range_{i}"] = v.wheel_radius / math.sin(finder.angle)
    for i in range(1, 7):
        sensors[f"wheel_speed_{i}"] = settings.cruise_speed / v.wheel_radius
    sensors["gyro_yaw_rate"] = gyro
    return sensors


def rear_torques(out: dict[str, float]) -> tuple[float, float]:
    return out["wheel_torque_5"], out["wheel_torque_6"]   # left, right


def test_a_biased_gyro_on_a_straight_run_steers_nothing_and_a_real_turn_is_steered_against():
    settings = load_settings(scenario(10.0, 5.0).params, 0.3)
    ctrl = Controller(settings)
    steps = int(round(3.0 / settings.period))
    for k in range(steps):   # the gyro reads only its bias: learnt in the first second, then kept
        left, right = rear_torques(ctrl.step(k * settings.period, rolling_sensors(settings, BIAS)))
    assert left == pytest.approx(right, abs=1e-9)
    for k in range(steps, steps + 20):   # the vehicle turns left at 0.02 rad/s: the hold steers right
        left, right = rear_torques(ctrl.step(k * settings.period, rolling_sensors(settings, BIAS + 0.02)))
    assert left - right > 0.03   # 0.06 N m after 0.2 s


def test_the_crab_angle_points_up_the_slope_and_vanishes_at_rest():
    settings = load_settings(scenario(10.0, 5.0).params, 0.3)
    roll = math.radians(10.0)   # right side down: the slope rises to the left
    up = crab_angle(settings, roll, 0.3)
    assert up > 0 and crab_angle(settings, -roll, 0.3) == pytest.approx(-up)
    # 0.04 m/s tan(10 deg) / 0.3 m/s: the creep of friction 0.5 cancelled
    assert math.degrees(up) == pytest.approx(1.34, abs=0.01)
    assert crab_angle(settings, roll, 0.0) == 0.0


def run(scn):
    settings = load_settings(scn.params, scn.speed)
    monitor = OutcomeMonitor(goal_x=scn.goal_x, end_time=scn.end_time)
    last = {}

    def on_row(t, row):
        last.update(row)
        monitor.update(t, row)

    simulate_standalone(scn, Controller(settings), settings.period, on_row,
                        should_stop=lambda: monitor.outcome is not None)
    return monitor, last


def test_on_a_10_deg_side_slope_the_vehicle_crabs_uphill_and_drifts_less_with_a_biased_noisy_gyro():
    # 3.4 m at friction 0.5; without the hold the vehicle drifts 0.08 m down the slope over it
    # (0.239 m over 10 m) and holds its heading within 0.1 deg
    monitor, last = run(scenario(30.0, 4.0, 10.0, {"gyro_noise_std": 0.002, "gyro_bias": BIAS}))
    assert monitor.outcome == "completed"
    assert last["y"] > -0.05
    assert math.radians(0.3) < last["yaw"] < math.radians(3.0)   # crabbed into the slope (1.3 deg asked)


def test_a_20_deg_side_slope_is_driven():
    # the fixed 15 deg roll limit stopped it at t = 0.01 s; the roll guard stops at 41.3 deg
    monitor, last = run(scenario(1.5, 5.0, 20.0))
    assert monitor.outcome == "timeout" and monitor.modes_visited == ["nominal"]
    assert monitor.max_abs_roll == pytest.approx(math.radians(20.0), abs=math.radians(0.5))
    assert last["x"] > 0.2


def test_turned_beyond_the_lost_heading_is_an_emergency_stop():
    settings = load_settings(scenario(10.0, 5.0).params, 0.3)
    ctrl = Controller(settings)
    modes = []
    for k in range(400):   # at rest for the bias, then turning left at 0.2 rad/s that the hold cannot stop
        gyro = 0.0 if k < 100 else 0.2
        modes.append(ctrl.step(k * settings.period, rolling_sensors(settings, gyro))["mode"])
    turned = [math.degrees(0.2 * (k - 99) * settings.period) for k in range(400)]
    first_stop = modes.index(EMERGENCY_STOP)
    assert 25.0 < turned[first_stop] < 25.5   # lost_heading 25 deg, a period later
