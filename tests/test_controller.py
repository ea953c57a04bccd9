"""The situational controller against synthetic sensor sequences: formulas (1)-(2), every mode
transition of Fig. 3, the stages' sensor-based ends, a stage timeout ending in the safe state."""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller import Controller, load_settings
from controller.estimates import estimate
from controller.estimates import rear_estimate
from controller.modes import STAGES, descent
from controller.stage import (DITCH_CROSSING, EMERGENCY_STOP, NOMINAL, STEP_CLIMB, STEP_DESCENT, DitchObstacle,
                              DropObstacle, StepObstacle, Switch)
from interface.signals import COMMAND_NAMES, DIAGNOSTIC_NAMES, MODES, SENSOR_NAMES
from interface.vehicle import load_vehicle

PARAMS = load_vehicle()
R = PARAMS["vehicle"]["wheel_radius"]
SPACING = PARAMS["vehicle"]["axle_spacing"]
EXT_MAX = PARAMS["vehicle"]["extension_max"]
SENSORS = PARAMS["sensors"]
RANGE_MAX = SENSORS["range_max"]
PERIOD = 0.01


def settings(**overrides):
    return load_settings(PARAMS, 0.3, overrides=overrides or None, overrides_source="test")


def ray_range(origin, angle, profile) -> float:
    """Distance along a ray from `origin` at `angle` (rad, from +x) to the terrain polyline."""
    p, u = np.asarray(origin, float), np.array([math.cos(angle), math.sin(angle)])
    best = RANGE_MAX
    for a, b in zip(profile[:-1], profile[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        edge = b - a
        m = np.array([u, -edge]).T
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        t, s = np.linalg.solve(m, a - p)
        if t > 1e-9 and -1e-9 <= s <= 1 + 1e-9:
            best = min(best, t)
    return best


class LevelVehicle:
    """Synthetic sensors of the reference vehicle standing level on the ground z = 0, its middle
    axle at `x`, on terrain `profile`; the joints follow the controller's set points exactly and
    the wheels roll at the speed the controller asks of them."""

    def __init__(self, profile, x=0.6):
        self.profile, self.x = profile, x
        self.bend = self.ext_front = self.ext_rear = 0.0
        self.rates = {"bend": 0.0, "front": 0.0, "rear": 0.0}
        self.wheel_speed = 0.0
        self.pitch = 0.0

    def sensors(self) -> dict[str, float]:
        s = {name: 0.0 for name in SENSOR_NAMES}
        front_length = SPACING + self.ext_front
        for i in (1, 2):
            l = front_length + SENSORS[f"range_{i}_mount_x"]
            alpha = self.bend + self.pitch
            origin = (self.x + l * math.cos(alpha), R + l * math.sin(alpha))
            s[f"range_{i}"] = ray_range(origin, alpha - math.radians(SENSORS[f"range_{i}_angle_deg"]), self.profile)
        rear_axle = self.x - (SPACING + self.ext_rear)
        s["range_3"] = ray_range((rear_axle + SENSORS["range_3_mount_x"], R),
                                 -math.radians(SENSORS["range_3_angle_deg"]), self.profile)
        s.update(bend_angle=self.bend, bend_rate=self.rates["bend"], ext_front=self.ext_front, ext_rear=self.ext_rear,
                 ext_front_rate=self.rates["front"], ext_rear_rate=self.rates["rear"],
                 incl_front_pitch=self.bend + self.pitch, incl_rear_pitch=self.pitch)
        for i in range(1, 7):
            s[f"wheel_speed_{i}"] = self.wheel_speed
        return s

    def follow(self, ctrl: Controller) -> None:
        """The drives reach the set points; the middle wheels roll at the middle or rear task."""
        d = ctrl.drives
        self.rates = {"bend": d.bend_ramp.rate if d.bend_active else 0.0,
                      "front": d.ext_ramps["front"].rate, "rear": d.ext_ramps["rear"].rate}
        if d.bend_active:
            self.bend = d.bend_ramp.value
        self.ext_front, self.ext_rear = d.ext_ramps["front"].value, d.ext_ramps["rear"].value
        self.wheel_speed = d.speed_ramps["rear"].value / R
        self.x += self.wheel_speed * R * PERIOD


def run(ctrl, vehicle, steps, t0=0.0, until=None):
    out = None
    for k in range(steps):
        out = ctrl.step(t0 + k * PERIOD, vehicle.sensors())
        vehicle.follow(ctrl)
        if until is not None and until(out):
            return out, t0 + (k + 1) * PERIOD   # the time of the next step
    return out, t0 + steps * PERIOD


FLAT = [(-10.0, 0.0), (20.0, 0.0)]


def step_profile(x, h):
    return [(-10.0, 0.0), (x, 0.0), (x, h), (20.0, h)]


def drop_profile(x, depth):
    return [(-10.0, 0.0), (x, 0.0), (x, -depth), (20.0, -depth)]


def ditch_profile(x, width, depth):
    return [(-10.0, 0.0), (x, 0.0), (x, -depth), (x + width, -depth), (x + width, 0.0), (20.0, 0.0)]


# -- formulas (1) and (2) ------------------------------------------------------------------------
def test_estimate_level_module_on_flat_ground_is_zero_height():
    # beam 45 deg from the axis at height r: it meets the ground r ahead, at range r*sqrt(2)
    e = estimate(0.2, 0.85, 0.2 * math.sqrt(2), 0.0, math.radians(45))
    assert e.H == pytest.approx(0.0, abs=1e-12)
    assert e.L == pytest.approx(0.2)
    assert e.x == pytest.approx(1.05)


def test_estimate_hand_computed_values():
    # alpha 30 deg, theta 30 deg: a horizontal beam from 0.2 + 0.85 * sin 30 = 0.625 m
    e = estimate(0.2, 0.85, 1.0, math.radians(30), math.radians(30))
    assert (e.H, e.L) == pytest.approx((0.625, 1.0))
    # alpha 0, theta 30 deg, range 0.5: H = 0.2 - 0.5 sin 30 = -0.05, L = 0.5 cos 30
    e = estimate(0.2, 0.85, 0.5, 0.0, math.radians(30))
    assert (e.H, e.L) == pytest.approx((-0.05, 0.4330127))
    # front raised 20 deg, beam 45 deg: H = 0.2 + 1.05 sin 20 + 0.4 sin(-25) = 0.390074
    e = estimate(0.2, 1.05, 0.4, math.radians(20), math.radians(45))
    assert (e.H, e.L) == pytest.approx((0.2 + 0.359121 - 0.169047, 0.362523), abs=1e-6)
    assert not estimate(0.2, 0.85, RANGE_MAX, 0.0, 0.5, RANGE_MAX).hit


def test_controller_estimates_use_each_rangefinders_geometry():
    ctrl = Controller(settings())
    vehicle = LevelVehicle(FLAT)
    vehicle.ext_front = 0.2
    out = ctrl.step(0.0, vehicle.sensors())
    for name in DIAGNOSTIC_NAMES[2:5]:  # H_1..H_3 zero on flat ground, whatever the extension
        assert out[name] == pytest.approx(0.0, abs=1e-9)
    assert out["L_1"] == pytest.approx(R / math.tan(math.radians(30)))
    assert out["L_2"] == pytest.approx(R)
    assert out["L_3"] == pytest.approx(-SENSORS["range_3_mount_x"])  # the rear beam meets the ground under its axle
    # the drop ahead of rangefinder 2 seen at its true depth
    vehicle = LevelVehicle(drop_profile(1.6, 0.3))
    out = Controller(settings()).step(0.0, vehicle.sensors())
    assert out["H_2"] == pytest.approx(-0.3)
    assert set(out) == set(COMMAND_NAMES) | set(DIAGNOSTIC_NAMES)


# -- Fig. 3: leaving nominal -------------------------------------------------------------------
def drive_to_mode(profile, steps=400, **overrides):
    ctrl = Controller(settings(**overrides))
    vehicle = LevelVehicle(profile)
    out, t = run(ctrl, vehicle, steps, until=lambda o: o["mode"] != NOMINAL)
    return ctrl, vehicle, out, t


def test_flat_ground_stays_nominal_with_only_the_rear_wheels_driven():
    ctrl, vehicle, out, _ = drive_to_mode(FLAT, steps=300)
    assert out["mode"] == NOMINAL
    assert vehicle.x > 0.6 + 0.5  # it drove
    assert all(out[f"wheel_torque_{i}"] == 0.0 for i in (1, 2, 3, 4))
    assert out["torque_bend"] == 0.0  # bend passive in nominal


@pytest.mark.parametrize("height", [0.06, 0.10, 0.25, 0.50, 0.70])
def test_a_step_starts_the_step_climb_with_the_front_wheels_short_of_it(height):
    wall = 2.0
    ctrl, vehicle, out, _ = drive_to_mode(step_profile(wall, height))
    assert out["mode"] == STEP_CLIMB  # even 0.70 m: its height only shows once the front is raised
    assert out["H_2"] > R / 4
    front_rim = vehicle.x + SPACING + R
    assert 0.1 < wall - front_rim < 0.3


@pytest.mark.parametrize("pitch_deg", [6.0, -6.0])
def test_a_pitched_vehicle_with_its_front_level_on_flat_ground_stays_nominal(pitch_deg):
    # rear wheels still below a step behind it (pitched up) or still on the corner of a drop
    # (down), the front module level: measured against the bend alone, this level ground read as
    # a drop or a step
    ctrl = Controller(settings())
    vehicle = LevelVehicle(FLAT)
    vehicle.pitch, vehicle.bend = math.radians(pitch_deg), math.radians(-pitch_deg)
    for k in range(10):
        out = ctrl.step(k * PERIOD, vehicle.sensors())
        assert out["mode"] == NOMINAL
    assert out["H_2"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("depth,mode", [(0.15, STEP_DESCENT), (0.25, STEP_DESCENT), (0.50, STEP_DESCENT),
                                        (1.00, EMERGENCY_STOP)])
def test_a_drop_starts_the_descent_or_the_emergency_stop_beyond_056(depth, mode):
    edge = 2.0
    ctrl, vehicle, out, _ = drive_to_mode(drop_profile(edge, depth))
    assert out["mode"] == mode
    assert vehicle.x + SPACING < edge  # the front axle never past the edge
    if mode == STEP_DESCENT:
        assert ctrl.state.obstacle.depth == pytest.approx(depth, abs=1e-6)
        assert ctrl.state.obstacle.edge_x == pytest.approx(edge - 0.6, abs=0.02)  # odometry frame: middle axle from 0


@pytest.mark.parametrize("width", [0.3, 0.5, 0.7])
def test_a_ditch_seen_by_both_rangefinders_starts_the_ditch_crossing(width):
    edge = 2.0
    ctrl, vehicle, out, _ = drive_to_mode(ditch_profile(edge, width, 0.6))
    assert out["mode"] == DITCH_CROSSING  # 0.6 m deep, beyond the 0.56 limit: a ditch is bridged
    assert ctrl.state.obstacle.far_x - ctrl.state.obstacle.edge_x == pytest.approx(width, abs=0.02)


def test_a_narrow_ditch_is_a_ditch_though_rangefinder_2_meets_its_far_wall_above_minus_r():
    ctrl, vehicle, out, _ = drive_to_mode(ditch_profile(2.0, 0.2, 0.34))
    assert out["mode"] == DITCH_CROSSING
    assert -R < out["H_2"] < -R / 2
    assert ctrl.state.obstacle.far_x - ctrl.state.obstacle.edge_x == pytest.approx(0.2, abs=0.02)


def test_a_far_wall_seen_only_while_the_descent_closes_on_the_edge_makes_it_a_ditch():
    edge, width = 2.0, 0.65
    ctrl, vehicle, out, t = drive_to_mode(ditch_profile(edge, width, 0.3))
    assert out["mode"] == STEP_DESCENT   # rangefinder 1 met the far wall at the bottom's level
    out, _ = run(ctrl, vehicle, 2000, t0=t, until=lambda o: o["mode"] != STEP_DESCENT)
    assert out["mode"] == DITCH_CROSSING
    assert ctrl.state.obstacle.far_x - ctrl.state.obstacle.edge_x == pytest.approx(width, abs=0.02)
    assert vehicle.x < edge


def test_a_ditch_wider_than_the_extended_spacing_is_a_descent():
    ctrl, vehicle, out, t = drive_to_mode(ditch_profile(2.0, 1.5, 0.3))
    assert out["mode"] == STEP_DESCENT
    out, _ = run(ctrl, vehicle, 2000, t0=t, until=lambda o: o["stage"] >= 2)   # on to the edge
    assert (out["mode"], out["stage"]) == (STEP_DESCENT, 2)
    ctrl, vehicle, out, _ = drive_to_mode(ditch_profile(2.0, 0.95, 0.6))
    assert out["mode"] == EMERGENCY_STOP  # a 0.6 m descent


def test_a_single_lost_reading_does_not_switch_the_mode():
    ctrl = Controller(settings())
    vehicle = LevelVehicle(FLAT)
    for k in range(50):
        sensors = vehicle.sensors()
        if k % 10 == 5:
            sensors["range_2"] = RANGE_MAX  # a dropout looks like a bottomless drop
        out = ctrl.step(k * PERIOD, sensors)
        vehicle.follow(ctrl)
        assert out["mode"] == NOMINAL


@pytest.mark.parametrize("roll_deg,stops", [(20.0, False), (-25.0, False), (27.0, True), (-27.0, True)])
def test_roll_past_the_roll_guard_is_an_emergency_stop(roll_deg, stops):
    # retracted and straight the vehicle tips about its side at atan(0.3 / 0.2) = 56.3 deg; the
    # guard stops where the centre of mass keeps 60 % of its lever, at 26.4 deg
    ctrl = Controller(settings())
    sensors = LevelVehicle(FLAT).sensors()
    sensors["incl_rear_roll"] = math.radians(roll_deg)
    assert (ctrl.step(0.0, sensors)["mode"] == EMERGENCY_STOP) == stops


# -- the step climb's first stages from the rangefinders ---------------------------------------------
@pytest.mark.parametrize("height", [0.10, 0.25, 0.40, 0.50])
def test_lifting_the_front_measures_the_step_and_sets_the_lift_angle(height):
    ctrl, vehicle, out, t = drive_to_mode(step_profile(2.0, height))
    out, t = run(ctrl, vehicle, 3000, t0=t, until=lambda o: o["stage"] >= 2 or o["mode"] != STEP_CLIMB)
    assert (out["mode"], out["stage"]) == (STEP_CLIMB, 2)
    assert vehicle.ext_rear == pytest.approx(EXT_MAX, abs=0.011)  # the counterweight came first
    assert ctrl.state.obstacle.height == pytest.approx(height, abs=0.01)
    assert ctrl.state.obstacle.wall_x + 0.6 == pytest.approx(2.0, abs=0.01)  # odometry frame
    clearance = ctrl.settings.climb["lift_clearance"]
    lifted = min(height + clearance, SPACING * math.sin(math.radians(75)))
    assert math.sin(vehicle.bend) * SPACING == pytest.approx(lifted, abs=0.02)


def test_a_step_too_high_ends_in_emergency_stop_while_lifting():
    ctrl, vehicle, out, t = drive_to_mode(step_profile(2.0, 0.70))
    x_at_detection = vehicle.x
    out, t = run(ctrl, vehicle, 3000, t0=t, until=lambda o: o["mode"] != STEP_CLIMB)
    assert out["mode"] == EMERGENCY_STOP
    assert STAGES[EMERGENCY_STOP][ctrl.state.stage].name in ("halt", "straighten")
    # stopped, and back to nominal configuration: bend straight, modules retracted
    out, t = run(ctrl, vehicle, 2000, t0=t)
    assert out["mode"] == EMERGENCY_STOP
    assert vehicle.bend == pytest.approx(0.0, abs=1e-6)
    assert vehicle.ext_rear == pytest.approx(0.0, abs=1e-6) and vehicle.ext_front == pytest.approx(0.0, abs=1e-6)
    assert vehicle.x - x_at_detection < 0.1
    assert all(ramp.value == 0.0 for ramp in ctrl.drives.speed_ramps.values())  # every wheel held


@pytest.mark.parametrize("start_pitch_deg,mode", [(0.0, EMERGENCY_STOP), (-14.0, STEP_CLIMB)])
def test_landing_the_front_judges_the_middle_axles_rise_from_where_the_stage_began(start_pitch_deg, mode):
    # a 0.2 m wall: the middle module, rear extended, should pitch up about 14 deg as it rises; 3 deg
    # from level is a missed top, 3 deg from 14 deg nose down (out of a trench) is the rise
    ctrl = Controller(settings())
    ctrl.enter(Switch(STEP_CLIMB, StepObstacle(wall_x=1.0, height=0.2, lift=0.6)), 0.0)
    ctrl.state.stage = [stage.name for stage in STAGES[STEP_CLIMB]].index("land_front")
    vehicle = LevelVehicle(FLAT)
    vehicle.ext_front = vehicle.ext_rear = EXT_MAX
    vehicle.pitch, vehicle.bend = math.radians(start_pitch_deg), math.radians(40)
    ctrl.step(0.0, vehicle.sensors())
    vehicle.pitch, vehicle.bend = math.radians(3), math.radians(-8)  # front module level again
    assert ctrl.step(0.01, vehicle.sensors())["mode"] == mode


# -- Fig. 3: back to nominal after each mode's last stage -------------------------------------------
def in_last_stage(mode, obstacle):
    ctrl = Controller(settings())
    ctrl.enter(Switch(mode, obstacle), 0.0)
    ctrl.state.stage = len(STAGES[mode]) - 1
    return ctrl


def test_climb_ends_in_nominal_once_the_rear_module_is_up_and_retracted():
    ctrl = in_last_stage(STEP_CLIMB, StepObstacle(wall_x=-1.0, height=0.25, lift=0.5))  # rear axle past it
    sensors = LevelVehicle(FLAT).sensors()
    sensors.update(ext_rear=0.2, incl_rear_pitch=math.radians(20))
    assert ctrl.step(0.0, sensors)["mode"] == STEP_CLIMB
    # level and retracted, but the rear wheels held in the air short of the wall: not yet
    hanging = LevelVehicle([(-10.0, -0.25), (0.2, -0.25), (0.2, 0.0), (20.0, 0.0)]).sensors()  # wall 0.2 m ahead
    hanging.update(incl_rear_pitch=math.radians(1))
    assert abs(rear_estimate(ctrl.settings.vehicle, hanging).H) > R / 4
    assert ctrl.step(0.01, hanging)["mode"] == STEP_CLIMB
    sensors.update(ext_rear=0.0, incl_rear_pitch=math.radians(1))
    ctrl.step(0.02, sensors)
    assert ctrl.step(0.03, sensors)["mode"] == NOMINAL


def test_after_a_small_step_the_climb_waits_until_the_rear_wheels_are_up():
    # 0.05 m: with the rear wheels below it the retracted vehicle is pitched 4.8 deg, less once
    # they press on its corner; 3 deg is inside the 4 deg level tolerance, but not level here
    ctrl = in_last_stage(STEP_CLIMB, StepObstacle(wall_x=-1.0, height=0.05, lift=0.2))
    sensors = LevelVehicle(FLAT).sensors()
    sensors.update(incl_rear_pitch=math.radians(3))
    for k in range(5):
        assert ctrl.step(k * 0.01, sensors)["mode"] == STEP_CLIMB
    sensors.update(incl_rear_pitch=math.radians(0.5))
    ctrl.step(0.05, sensors)
    assert ctrl.step(0.06, sensors)["mode"] == NOMINAL


def test_descent_ends_in_nominal_when_rangefinder_3_sees_ground_under_the_level_rear_wheels():
    ctrl = in_last_stage(STEP_DESCENT, DropObstacle(edge_x=1.0, depth=0.5))
    sensors = LevelVehicle(drop_profile(-0.4, 0.3)).sensors()  # rear wheels over the edge
    assert sensors["range_3"] > 0.5
    sensors["incl_rear_pitch"] = 0.0
    assert ctrl.step(0.0, sensors)["mode"] == STEP_DESCENT
    sensors = LevelVehicle(FLAT).sensors()
    ctrl.step(0.01, sensors)
    assert ctrl.step(0.02, sensors)["mode"] == NOMINAL


def test_descent_hands_over_to_the_climb_when_the_front_meets_a_wall_before_the_rear_is_down():
    ctrl = in_last_stage(STEP_DESCENT, DropObstacle(edge_x=0.0, depth=0.3))
    floor = LevelVehicle(FLAT).sensors()
    floor.update(incl_rear_pitch=math.radians(-22), bend_angle=math.radians(22))  # rear still up on the near side
    for k in range(5):
        assert ctrl.step(k * 0.01, floor)["mode"] == STEP_DESCENT
    wall = LevelVehicle(step_profile(1.55, 0.3)).sensors()  # far wall 0.15 m ahead of the front wheels
    wall.update(incl_rear_pitch=math.radians(-22), bend_angle=math.radians(22))
    modes = [ctrl.step(0.05 + k * 0.01, wall)["mode"] for k in range(5)]
    assert modes[0] == STEP_DESCENT and modes[-1] == STEP_CLIMB
    assert ctrl.state.obstacle.wall_x - ctrl.state.middle_x == pytest.approx(0.95, abs=0.01)


def test_ditch_ends_in_nominal_after_rangefinder_3_saw_the_gap_and_then_ground():
    ctrl = in_last_stage(DITCH_CROSSING, DitchObstacle(edge_x=1.0, far_x=1.5, front_extension=0.2))
    level = LevelVehicle(FLAT).sensors()
    ctrl.step(0.0, level)
    assert ctrl.step(0.01, level)["mode"] == DITCH_CROSSING  # ground alone is not enough: the gap must pass first
    over_gap = LevelVehicle(ditch_profile(-0.5, 0.7, 0.6)).sensors()
    assert ctrl.step(0.02, over_gap)["mode"] == DITCH_CROSSING
    ctrl.step(0.03, level)
    assert ctrl.step(0.04, level)["mode"] == NOMINAL


# -- the safe state -------------------------------------------------------------------------
def test_a_stage_that_cannot_finish_times_out_into_emergency_stop():
    ctrl = Controller(settings(stage_timeout=2.0))
    ctrl.enter(Switch(STEP_DESCENT, DropObstacle(edge_x=1.0, depth=0.3)), 0.0)
    sensors = LevelVehicle(FLAT).sensors()
    sensors["ext_rear_rate"] = 0.05  # the rear module creeps but never gets there (not stalled)
    for k in range(190):
        out = ctrl.step(k * PERIOD, sensors)
    assert (out["mode"], out["stage"]) == (STEP_DESCENT, 0)
    for k in range(190, 230):
        out = ctrl.step(k * PERIOD, sensors)
    assert out["mode"] == EMERGENCY_STOP
    assert MODES[out["mode"]] == "emergency_stop"
    # the safe state holds every wheel: a wheel rolling forward is braked
    sensors["wheel_speed_5"] = 1.0
    out = ctrl.step(2.3, sensors)
    assert out["wheel_torque_5"] < 0.0


def test_emergency_stop_is_final():
    ctrl = Controller(settings())
    ctrl.enter(Switch(EMERGENCY_STOP), 0.0)
    vehicle = LevelVehicle(FLAT)
    out, _ = run(ctrl, vehicle, 500)
    assert out["mode"] == EMERGENCY_STOP
    assert vehicle.x == pytest.approx(0.6)


@pytest.mark.parametrize("depth,extension", [(0.25, 0.0), (0.30, 0.0), (0.50, 0.1708), (0.56, 0.2)])
def test_descent_extends_the_front_only_as_far_as_its_nose_needs(depth, extension):
    drop = DropObstacle(edge_x=1.0, depth=depth)
    assert descent.front_extension(settings(), drop) == pytest.approx(extension, abs=1e-3)
    # lowered to the goal, the nose (half a module ahead of the axle, half its thickness below
    # the axis) stays above the wheels' lowest point, as far as the extension allows
    alpha = -descent.front_goal(settings(), drop)
    v = PARAMS["vehicle"]
    nose_below_axle = v["module_length"] / 2 * math.sin(alpha) + v["module_height"] / 2 * math.cos(alpha)
    assert nose_below_axle <= R + 1e-9 or extension == pytest.approx(EXT_MAX)
