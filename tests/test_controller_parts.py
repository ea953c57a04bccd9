"""The controller's parts: PID saturation and anti-windup, the ramps, the speed correction of
formula (3), the settings file and its errors, the baseline controller."""
from __future__ import annotations

import math

import pytest

from controller import Controller, load_settings
from controller.baseline import BaselineController
from controller.drives import Drives, Task, corrected_wheel_speeds
from controller.pid import PID, Ramp
from controller.settings import DEFAULT_SETTINGS, Gains
from interface.config import ConfigError
from interface.signals import COMMAND_NAMES, DIAGNOSTIC_NAMES, SENSOR_NAMES
from interface.vehicle import load_vehicle

PARAMS = load_vehicle()
R = PARAMS["vehicle"]["wheel_radius"]


def at_rest() -> dict[str, float]:
    return {name: 0.0 for name in SENSOR_NAMES}


# -- PID -------------------------------------------------------------------------------------
def test_pid_output_saturates_at_the_actuator_limit():
    pid = PID(Gains(kp=100.0, ki=10.0, kd=0.0), limit=60.0, period=0.01)
    assert pid.step(10.0) == 60.0
    assert pid.step(-10.0) == -60.0


def test_pid_anti_windup_recovers_at_once_when_the_error_reverses():
    gains, limit = Gains(kp=10.0, ki=50.0, kd=0.0), 60.0
    guarded = PID(gains, limit, 0.01)
    for _ in range(1000):            # 10 s saturated by a large error
        assert guarded.step(20.0) == limit
    # a plain integrator would hold 200 rad s of error (10000 N m of integral) and stay saturated for seconds
    steps = 0
    while guarded.step(-2.0) > 0.0:
        steps += 1
    assert steps < 100


def test_pid_derivative_from_the_rate_and_the_gain_scale():
    pid = PID(Gains(kp=2.0, ki=0.0, kd=0.5), limit=1e6, period=0.01)
    assert pid.step(1.0, error_rate=-4.0) == pytest.approx(2.0 - 2.0)
    assert pid.step(1.0, error_rate=0.0, gain_scale=0.1) == pytest.approx(0.2)  # the tenfold drop


def test_ramp_moves_at_its_rate_and_stops_on_the_goal():
    ramp = Ramp(0.0, 0.01)
    for _ in range(50):
        ramp.toward(1.0, 0.5)
    assert ramp.value == pytest.approx(0.25)
    assert ramp.rate == pytest.approx(0.5)
    for _ in range(1000):
        ramp.toward(1.0, 0.5)
    assert ramp.value == 1.0 and ramp.rate == 0.0


# -- formula (3) ----------------------------------------------------------------------------
def test_speed_correction_rear_extension_rolls_the_rear_wheels_along():
    omega0 = {"front": 1.0, "middle": 1.0, "rear": 1.0}
    out = corrected_wheel_speeds(omega0, v_front=0.0, v_rear=0.1, r=0.2)
    assert out == pytest.approx({"front": 1.0, "middle": 1.0, "rear": 0.5})
    out = corrected_wheel_speeds(omega0, v_front=0.0, v_rear=-0.1, r=0.2)  # retracting: they speed up
    assert out["rear"] == pytest.approx(1.5)


def test_speed_correction_front_extension_brakes_middle_and_rear_wheels():
    omega0 = {"front": 1.0, "middle": 1.0, "rear": 1.0}
    out = corrected_wheel_speeds(omega0, v_front=0.1, v_rear=0.0, r=0.2)
    assert out == pytest.approx({"front": 1.0, "middle": 0.5, "rear": 0.5})
    out = corrected_wheel_speeds(omega0, v_front=-0.1, v_rear=0.0, r=0.2)
    assert out == pytest.approx({"front": 1.0, "middle": 1.5, "rear": 1.5})
    # front wheels off the ground: they roll out with the module, the others keep their task
    out = corrected_wheel_speeds(omega0, v_front=0.1, v_rear=0.0, r=0.2, front_anchor=False)
    assert out == pytest.approx({"front": 1.5, "middle": 1.0, "rear": 1.0})


def test_drives_apply_the_correction_to_the_wheel_regulators():
    settings = load_settings(PARAMS, 0.3)
    drives = Drives(settings)
    sensors = at_rest()
    sensors["ext_rear_rate"] = 0.1   # the rear module extends while the wheels should hold
    commands = drives.step(Task(wheels={"front": 0.0, "middle": 0.0, "rear": 0.0}), sensors)
    assert commands["wheel_torque_5"] < 0.0 and commands["wheel_torque_6"] < 0.0  # rolled back along
    assert commands["wheel_torque_3"] == 0.0 and commands["wheel_torque_1"] == 0.0
    passive = drives.step(Task(wheels={"rear": 0.0}), sensors)
    assert passive["wheel_torque_1"] == passive["wheel_torque_3"] == 0.0


def test_held_wheels_take_the_rear_extensions_pull_when_the_task_says_so():
    # pulling in the rear, its body on a ditch's near corner, the held front and middle wheels gave
    # way (their speed loops give 0.7 N m per rad/s): the middle dragged 0.19 m back onto the far corner
    settings = load_settings(PARAMS, 0.3)
    r = settings.vehicle.wheel_radius
    sensors = at_rest()
    sensors["ext_rear"] = 0.2
    held = {"front": 0.0, "middle": 0.0, "rear": 0.0}
    pull = Task(wheels=held, ext_rear=0.0, rear_reaction_held=True)
    commands = Drives(settings).step(pull, sensors)
    force = commands["force_ext_rear"]
    assert force < 0.0                                  # the drive pulls the rear module in
    for front_or_middle in ("wheel_torque_1", "wheel_torque_2", "wheel_torque_3", "wheel_torque_4"):
        assert commands[front_or_middle] == pytest.approx(-force * r / 4)
    assert commands["wheel_torque_5"] == commands["wheel_torque_6"] == 0.0
    plain = Drives(settings).step(Task(wheels=held, ext_rear=0.0), sensors)
    assert plain["force_ext_rear"] == force and plain["wheel_torque_3"] == 0.0


def test_bend_regulator_holds_against_a_deviation_and_is_passive_on_request():
    drives = Drives(load_settings(PARAMS, 0.3))
    sensors = at_rest()
    drives.step(Task(bend=0.0, bend_rate=1.0), sensors)
    sensors["bend_angle"] = -0.1     # the front module sags
    assert drives.step(Task(bend=0.0, bend_rate=1.0), sensors)["torque_bend"] > 0.0
    assert drives.step(Task(bend=None), sensors)["torque_bend"] == 0.0


def test_a_raised_bend_gain_keeps_the_torque_its_integral_holds():
    # 98a3846b27a7: the descent's rear_down holds the bend at a tenth of the gain; its integral,
    # wound up there, took the climb's full gain at the counterweight's first period: 562 N m, the
    # front flung up and the vehicle jacked over its nose
    settings = load_settings(PARAMS, 0.3)
    drives, sensors = Drives(settings), at_rest()
    soft = Task(bend=0.0, bend_rate=1.0, bend_gain=0.1)
    sensors["bend_angle"] = -0.05                    # held against a load: the integral carries it
    for _ in range(300):
        held = drives.step(soft, sensors)["torque_bend"]
    assert held > 0.0
    sensors["bend_angle"] = 0.0                      # the goal reached: only the integral's torque is left
    before = drives.step(soft, sensors)["torque_bend"]
    after = drives.step(Task(bend=0.0, bend_rate=1.0), sensors)["torque_bend"]
    assert after == pytest.approx(before, rel=0.02)


def test_a_carried_front_modules_weight_is_fed_forward_and_handed_over_without_a_jump():
    settings = load_settings(PARAMS, 0.3)
    drives, v = Drives(settings), settings.vehicle
    sensors = at_rest()
    sensors["incl_front_pitch"] = math.radians(50)    # raised, its extension where the task wants it
    weight = v.outer_mass * v.gravity * math.sin(math.radians(50))
    carried = drives.step(Task(bend=math.radians(50), front_carried=True), sensors)["force_ext_front"]
    assert carried == pytest.approx(weight)           # no error, and the drive already pushes
    # the task no longer says it is carried (another stage, the emergency stop): the force stays
    for _ in range(10):
        assert drives.step(Task(bend=math.radians(50)), sensors)["force_ext_front"] == pytest.approx(weight)
    assert Drives(settings).step(Task(bend=math.radians(50)), sensors)["force_ext_front"] == pytest.approx(0.0)


def test_the_bend_carries_the_rear_module_while_it_pulls_the_rear_up():
    settings = load_settings(PARAMS, 0.3)
    v = settings.vehicle
    sensors = at_rest()
    sensors.update(incl_rear_pitch=math.radians(30), ext_rear=0.2, incl_front_pitch=math.radians(30),
                   bend_angle=-math.radians(30))
    task = Task(bend=-math.radians(30), ext_rear=0.2, rear_carried=True)
    torque = Drives(settings).step(task, sensors)["torque_bend"]
    assert torque == pytest.approx(v.outer_mass * v.gravity * (v.axle_spacing + 0.2) * math.cos(math.radians(30)))
    assert Drives(settings).step(Task(bend=None, rear_carried=True), sensors)["torque_bend"] == 0.0   # passive


def test_every_command_within_the_actuator_limits():
    settings = load_settings(PARAMS, 0.3)
    drives = Drives(settings)
    sensors = at_rest()
    sensors.update(bend_angle=-1.5, ext_front=0.0, ext_rear=0.0)
    for _ in range(1000):
        commands = drives.step(Task(wheels={"front": 2.0, "middle": 2.0, "rear": 2.0}, bend=1.5, bend_rate=10.0,
                                    ext_front=0.2, ext_rear=0.2), sensors)
    v = PARAMS["vehicle"]
    assert max(abs(commands[f"wheel_torque_{i}"]) for i in range(1, 7)) == pytest.approx(v["wheel_torque_max"])
    assert commands["torque_bend"] == pytest.approx(v["bend_torque_max"])
    assert commands["force_ext_front"] == pytest.approx(v["extension_force_max"])


# -- settings ---------------------------------------------------------------------------------
def test_settings_scale_with_the_vehicle():
    s = load_settings(PARAMS, 0.25)
    assert s.period == 0.01 and s.cruise_speed == 0.25
    assert s.thresholds["step"] == pytest.approx(R / 4)
    assert s.thresholds["depression"] == pytest.approx(-R / 2)
    assert s.thresholds["stop_height"] == pytest.approx(0.565)  # the paper's 560 mm and 5 mm for the estimate
    assert s.vehicle.spacing_max == pytest.approx(0.8)
    big = load_vehicle(overrides={"vehicle": {"wheel_radius": 0.3}}, overrides_source="test")
    assert load_settings(big, 0.3).thresholds["step"] == pytest.approx(0.075)


def test_overrides_apply_and_unknown_keys_name_source_and_key():
    s = load_settings(PARAMS, 0.3, overrides={"stage_timeout": 5, "pid": {"bend": {"kp": 10.0}}},
                      overrides_source="scenarios/x.toml")
    assert s.stage_timeout == 5.0 and s.bend_gains.kp == 10.0
    with pytest.raises(ConfigError) as error:
        load_settings(PARAMS, 0.3, overrides={"climb": {"lift_clarance_r": 0.3}}, overrides_source="scenarios/x.toml")
    assert error.value.source == "scenarios/x.toml" and error.value.key == "climb.lift_clarance_r"
    with pytest.raises(ConfigError, match="expected a number"):
        load_settings(PARAMS, 0.3, overrides={"period": "fast"}, overrides_source="s")
    with pytest.raises(ConfigError) as error:
        load_settings(PARAMS, 0.3, overrides={"period": -0.01}, overrides_source="s")
    assert error.value.key == "period"
    with pytest.raises(ConfigError) as error:
        load_settings(PARAMS, 0.3, overrides={"pid": {"wheel": {"ki": -1.0}}}, overrides_source="s")
    assert error.value.key == "pid.wheel.ki"
    with pytest.raises(ConfigError) as error:
        load_settings(PARAMS, 0.3, overrides={"emergency": {"min_deceleration_fraction": 1.5}}, overrides_source="s")
    assert error.value.key == "emergency.min_deceleration_fraction"


def test_broken_settings_files(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_settings(PARAMS, 0.3, path=tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("period = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_settings(PARAMS, 0.3, path=bad)
    text = DEFAULT_SETTINGS.read_text().replace("creep = 0.12", 'creep = "slow"')
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_settings(PARAMS, 0.3, path=wrong)
    assert error.value.key == "speeds.creep" and error.value.source == str(wrong)
    missing = tmp_path / "missing_key.toml"
    missing.write_text(DEFAULT_SETTINGS.read_text().replace("stage_timeout = 30.0", ""))
    with pytest.raises(ConfigError) as error:
        load_settings(PARAMS, 0.3, path=missing)
    assert error.value.key == "stage_timeout" and "missing" in str(error.value)
    extra = tmp_path / "extra_key.toml"
    extra.write_text(DEFAULT_SETTINGS.read_text().replace("[climb]", "[climb]\nclimb_faster = 1.0"))
    with pytest.raises(ConfigError) as error:
        load_settings(PARAMS, 0.3, path=extra)
    assert error.value.key == "climb.climb_faster"


# -- the baseline -----------------------------------------------------------------------------
def test_baseline_drives_the_rear_wheels_and_holds_the_frame_straight_and_retracted():
    settings = load_settings(PARAMS, 0.3)
    base = BaselineController(settings)
    sensors = at_rest()
    sensors.update(range_1=R / math.sin(math.radians(30)), range_2=R * math.sqrt(2), range_3=R * math.sqrt(2))
    out = base.step(0.0, sensors)
    assert set(out) == set(COMMAND_NAMES) | set(DIAGNOSTIC_NAMES)
    assert out["wheel_torque_5"] > 0.0 and out["wheel_torque_1"] == out["wheel_torque_3"] == 0.0
    sensors.update(bend_angle=0.2, ext_front=0.05, range_2=0.1)  # a step right ahead: the baseline ignores it
    for k in range(1, 20):
        out = base.step(k * 0.01, sensors)
    assert out["mode"] == 0 and out["torque_bend"] < 0.0 and out["force_ext_front"] < 0.0
    assert Controller(settings).step(0.0, sensors)["H_2"] == pytest.approx(out["H_2"])


# -- the declared period ---------------------------------------------------------------------------
def test_the_controller_refuses_to_be_stepped_at_another_period_than_its_own():
    from controller import PeriodError
    ctrl = Controller(load_settings(PARAMS, 0.3))
    assert ctrl.period == 0.01
    ctrl.step(0.0, at_rest())
    ctrl.step(0.01, at_rest())
    with pytest.raises(PeriodError, match=r"period of 0\.01 s, but was stepped after 0\.02 s"):
        ctrl.step(0.03, at_rest())   # a 20 ms macro step would run the PIDs and ramps at the wrong dt
    with pytest.raises(PeriodError):
        ctrl.step(0.01, at_rest())   # nor twice at the same time
