"""The situational controller driven through its inputs and outputs: it reads the sensors of a
stand-in vehicle (tests/standin.py: the drives integrate the commanded torques and forces) and is
judged by its commands, what they make the stand-in do, and the mode and stage it reports. The
stages are judged the same way, as functions of the sensors that return their task and what
comes next (Fig. 3 and 5 of the paper). Formulas (1)-(2) are checked by hand."""
from __future__ import annotations

import math

import pytest

from controller import Controller, load_settings
from controller.estimates import estimate, estimates
from controller.modes import STAGES, descent
from controller.modes.climb import FrontHold, Landing, Lift
from controller.modes.ditch import RearAcross
from controller.modes.selection import Selection, classify, drivable_ahead, select
from controller.stage import (DITCH_CROSSING, EMERGENCY_STOP, NOMINAL, STEP_CLIMB, STEP_DESCENT, Context,
                              DitchObstacle, DropObstacle, NextStage, Stay, StepObstacle, Switch, Watch)
from interface.signals import COMMAND_NAMES, DIAGNOSTIC_NAMES
from standin import FLAT, PARAMS, PERIOD, StandInVehicle, ditch_profile, drive, drop_profile, step_profile

R = PARAMS["vehicle"]["wheel_radius"]
SPACING = PARAMS["vehicle"]["axle_spacing"]
EXT_MAX = PARAMS["vehicle"]["extension_max"]
SENSORS = PARAMS["sensors"]
RANGE_MAX = SENSORS["range_max"]
WHEELS = [f"wheel_torque_{i}" for i in range(1, 7)]


def settings(**overrides):
    return load_settings(PARAMS, 0.3, overrides=overrides or None, overrides_source="test")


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


def test_the_estimate_outputs_use_each_rangefinders_geometry():
    vehicle = StandInVehicle(FLAT)
    vehicle.ext["front"] = 0.2
    out = Controller(settings()).step(0.0, vehicle.sensors())
    assert set(out) == set(COMMAND_NAMES) | set(DIAGNOSTIC_NAMES)
    for name in ("H_1", "H_2", "H_3"):  # zero on flat ground, whatever the extension
        assert out[name] == pytest.approx(0.0, abs=1e-9)
    assert out["L_1"] == pytest.approx(R / math.tan(math.radians(30)))
    assert out["L_2"] == pytest.approx(R)
    assert out["L_3"] == pytest.approx(-SENSORS["range_3_mount_x"])  # the rear beam meets the ground under its axle
    out = Controller(settings()).step(0.0, StandInVehicle(drop_profile(1.6, 0.3)).sensors())
    assert out["H_2"] == pytest.approx(-0.3)   # the drop ahead of rangefinder 2 at its true depth


# -- nominal (Fig. 5 pos 1) and leaving it (Fig. 3) ---------------------------------------------------
def until_mode_changes(profile, seconds=6.0, vehicle=None, **overrides):
    ctrl = Controller(settings(**overrides))
    vehicle = vehicle or StandInVehicle(profile)
    out, t, history = drive(ctrl, vehicle, seconds, until=lambda o: o["mode"] != NOMINAL)
    return ctrl, vehicle, out, t, history


def test_on_level_ground_the_rear_wheels_alone_drive_the_vehicle_to_the_cruise_speed():
    ctrl, vehicle, out, _, history = until_mode_changes(FLAT, seconds=4.0)
    assert all(o["mode"] == NOMINAL for o in history)
    first = history[0]
    assert first["wheel_torque_5"] > 0.0 and first["wheel_torque_6"] > 0.0   # from rest, forward
    for o in history:
        assert all(o[name] == 0.0 for name in WHEELS[:4])   # front and middle wheels passive
        assert o["torque_bend"] == 0.0                      # the bend passive
    assert vehicle.speed == pytest.approx(0.3, rel=0.05)
    assert vehicle.x > 0.6 + 0.8


@pytest.mark.parametrize("height", [0.06, 0.10, 0.25, 0.50, 0.70])
def test_a_step_starts_the_step_climb_with_the_front_wheels_short_of_it(height):
    wall = 2.0
    ctrl, vehicle, out, _, _ = until_mode_changes(step_profile(wall, height))
    assert out["mode"] == STEP_CLIMB   # even 0.70 m: its height only shows once the front is raised
    assert out["H_2"] > R / 4
    assert 0.1 < wall - (vehicle.x_front + R) < 0.3


def test_the_climb_extends_the_rear_then_its_bend_torque_raises_the_front():
    ctrl, vehicle, out, t, _ = until_mode_changes(step_profile(2.0, 0.25))
    out, t, history = drive(ctrl, vehicle, 3.0, t0=t, until=lambda o: o["stage"] >= 2)
    lifting = [o for o in history if o["stage"] == 1]
    assert lifting and all(o["mode"] == STEP_CLIMB for o in history)
    assert history[0]["force_ext_rear"] > 0.0                  # the counterweight first
    assert max(o["torque_bend"] for o in lifting) > 0.0        # then the front goes up
    assert vehicle.bend > math.radians(20)


@pytest.mark.parametrize("pitch_deg", [6.0, -6.0])
def test_a_pitched_vehicle_with_its_front_level_on_flat_ground_stays_nominal(pitch_deg):
    # rear wheels still below a step behind it (pitched up) or still on the corner of a drop
    # (down), the front module level: measured against the bend alone, this level ground read as
    # a drop or a step
    vehicle = StandInVehicle(FLAT, pitch=math.radians(pitch_deg))
    vehicle.bend = vehicle.front_rest_angle()
    ctrl = Controller(settings())
    out, _, history = drive(ctrl, vehicle, 0.5)
    assert all(o["mode"] == NOMINAL for o in history)
    assert out["H_2"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("depth,mode", [(0.15, STEP_DESCENT), (0.25, STEP_DESCENT), (0.50, STEP_DESCENT),
                                        (1.00, EMERGENCY_STOP)])
def test_a_drop_starts_the_descent_or_the_emergency_stop_beyond_056(depth, mode):
    edge = 2.0
    ctrl, vehicle, out, t, _ = until_mode_changes(drop_profile(edge, depth))
    assert out["mode"] == mode
    assert vehicle.x_front < edge          # the front axle never past the edge
    assert out["H_2"] == pytest.approx(-depth, abs=1e-6)


def far_wall_x(vehicle: StandInVehicle, out) -> float:
    """Where rangefinder 1's hit point is, from the controller's L_1 output and the level front."""
    return vehicle.x + vehicle.front_length() + SENSORS["range_1_mount_x"] + out["L_1"]


@pytest.mark.parametrize("width", [0.3, 0.5, 0.7, 0.9])
def test_a_ditch_seen_by_both_rangefinders_starts_the_ditch_crossing(width):
    edge = 2.0
    ctrl, vehicle, out, _, _ = until_mode_changes(ditch_profile(edge, width, 0.6))
    assert out["mode"] == DITCH_CROSSING   # 0.6 m deep, beyond the 0.56 limit: a ditch is bridged
    assert out["H_1"] - out["H_2"] > R / 4           # rangefinder 1 on the far wall, above the bottom
    assert far_wall_x(vehicle, out) == pytest.approx(edge + width, abs=0.03)
    assert vehicle.x_front < edge


def test_a_narrow_ditch_is_a_ditch_though_rangefinder_2_meets_its_far_wall_above_minus_r():
    ctrl, vehicle, out, _, _ = until_mode_changes(ditch_profile(2.0, 0.2, 0.34))
    assert out["mode"] == DITCH_CROSSING
    assert -R < out["H_2"] < -R / 2


def test_a_far_wall_seen_only_while_the_descent_closes_on_the_edge_makes_it_a_ditch():
    edge, width = 2.0, 0.65
    ctrl, vehicle, out, t, _ = until_mode_changes(ditch_profile(edge, width, 0.3))
    assert out["mode"] == STEP_DESCENT   # rangefinder 1 met the far wall at the bottom's level
    out, _, _ = drive(ctrl, vehicle, 20.0, t0=t, until=lambda o: o["mode"] != STEP_DESCENT)
    assert out["mode"] == DITCH_CROSSING
    assert vehicle.x < edge


def test_a_ditch_wider_than_the_extended_spacing_is_a_descent():
    ctrl, vehicle, out, t, _ = until_mode_changes(ditch_profile(2.0, 1.5, 0.3))
    assert out["mode"] == STEP_DESCENT
    out, _, _ = drive(ctrl, vehicle, 20.0, t0=t, until=lambda o: o["stage"] >= 2)   # on to the edge
    assert (out["mode"], out["stage"]) == (STEP_DESCENT, 2)
    ctrl, vehicle, out, _, _ = until_mode_changes(ditch_profile(2.0, 0.95, 0.6))
    assert out["mode"] == EMERGENCY_STOP  # a 0.6 m descent


class LosingReadings(StandInVehicle):
    """Rangefinder 2 loses every tenth reading (returns range_max: a bottomless drop)."""
    count = 0

    def sensors(self):
        s = super().sensors()
        self.count += 1
        if self.count % 10 == 5:
            s["range_2"] = RANGE_MAX
        return s


@pytest.mark.parametrize("lower,drivable", [(0.0, True), (-0.35, False)])
def test_the_terrain_ahead_is_judged_from_where_the_front_wheels_stand(lower, drivable):
    # the front wheels at an edge whose upper side rangefinder 2 no longer sweeps: a profile
    # level in itself, `lower` below the wheels
    selection = Selection(terrain=[(1.25 + 0.02 * i, lower) for i in range(10)], hit_from_front=(0.05, lower))
    assert drivable_ahead(settings(), selection) == drivable


@pytest.mark.parametrize("front_pitch_deg,mode", [(0.0, EMERGENCY_STOP), (-20.0, EMERGENCY_STOP),
                                                  (40.0, NOMINAL), (60.0, NOMINAL)])
def test_no_hit_is_a_drop_beyond_the_stop_height_only_where_the_beam_would_have_reached_one(front_pitch_deg, mode):
    # nothing within range_max: level or nose down the beam ends 2.6 m or more below the wheels, an
    # abyss; pitched up it ends above the ground (40 deg: H2 at range_max +0.40 m, read as a step to
    # climb; 60 deg: 1.9 m, a step too high, an emergency stop)
    finder = settings().vehicle.rangefinders[1]
    l, pitch = SPACING + finder.mount_x, math.radians(front_pitch_deg)
    nothing = estimate(R, l, RANGE_MAX, pitch, finder.angle, RANGE_MAX)
    assert not nothing.hit
    assert classify(settings(), nothing, nothing, math.inf) == mode


@pytest.mark.parametrize("pitch_deg,bend_deg,ext_front", [(0.0, 22.0, EXT_MAX), (0.0, -18.0, 0.0), (-10.0, 0.0, 0.0)])
def test_the_front_modules_nose_at_a_wall_is_a_step_to_climb(pitch_deg, bend_deg, ext_front):
    # rangefinder 2's emitter at a wall (0.01 m): its H is the emitter's own height, 0.59 m above
    # the middle wheels with the front up 22 deg beyond a ditch (was: a step too high, an emergency
    # stop), -0.07 m with the front wheels in a pit at its far wall (was: nothing, nominal pushed on)
    s, selection = settings(), Selection()
    at_wall = {**sensors_of(pitch_deg=pitch_deg, bend_deg=bend_deg, ext_front=ext_front), "range_1": 0.01,
               "range_2": 0.01}
    found = estimates(s.vehicle, at_wall)
    switches = [select(s, selection, NOMINAL, 0.0, 0.6, at_wall, found) for _ in range(s.confirm_samples)]
    assert switches[:-1] == [None] * (s.confirm_samples - 1)
    assert switches[-1].mode == STEP_CLIMB
    assert switches[-1].obstacle.wall_x == pytest.approx(0.6 + found[1].x)


def test_the_rear_wheels_standing_below_a_wall_in_nominal_are_pulled_up_by_the_climb():
    # 6da546f18c97: the front and middle wheels up a 0.084 m step, the rear ones against it, pitched
    # 8 deg with the front level; nominal's wheels turned for 165 s. A crest is crossed in 3-4 s
    s, selection = settings(), Selection()
    stuck = sensors_of(pitch_deg=8.0, bend_deg=-8.0)
    found = estimates(s.vehicle, stuck)
    waited = round(s.thresholds["stuck_time"] / s.period)
    switches = [select(s, selection, NOMINAL, 0.0, 0.6, stuck, found) for _ in range(waited + s.confirm_samples)]
    assert switches[:waited - 1] == [None] * (waited - 1)
    assert switches[-1].mode == STEP_CLIMB and switches[-1].obstacle.rear_below
    # the climb's first lift pulls the rear up (pos 5) instead of raising the front
    task, next_ = run_stage(STEP_CLIMB, "lift_front", switches[-1].obstacle, {**stuck, "ext_rear": EXT_MAX})
    assert next_ == Stay() and task.ext_rear == 0.0 and task.wheels["rear"] > 0.0
    # on a ramp the middle and front modules pitch alike: nothing
    selection = Selection()
    on_ramp = sensors_of(pitch_deg=8.0)
    assert all(select(s, selection, NOMINAL, 0.0, 0.6, on_ramp, estimates(s.vehicle, on_ramp)) is None
               for _ in range(waited + s.confirm_samples))


@pytest.mark.parametrize("start_pitch_deg,expected", [(None, Switch(EMERGENCY_STOP)), (13.3, Stay()), (9.0, Switch(EMERGENCY_STOP))])
def test_the_lifts_tipping_check_counts_from_the_slope_the_climb_began_on(start_pitch_deg, expected):
    # db82c78a29d5: a step 0.22 m past a 14 deg ramp's top, the climb found it pitched 13.3 deg and
    # the lift began at 10.5 deg with all six wheels on the slope: not tipping back. Pitched up by
    # the counterweight (9 -> 10.5 deg: the front pressed down, the middle wheels lifted; the 10 deg
    # ramp-stop case, 10 -> 16 deg), or found by another mode's hand-over (None), it counts from level
    step = StepObstacle(wall_x=1.1, start_pitch=None if start_pitch_deg is None else math.radians(start_pitch_deg))
    lifting = sensors_of(step_profile(1.1, 0.25), pitch_deg=10.5, bend_deg=-10.5, ext_rear=EXT_MAX)
    assert run_stage(STEP_CLIMB, "lift_front", step, lifting)[1] == expected


def test_the_middle_wheels_standing_below_a_wall_in_nominal_are_climbed():
    # db82c78a29d5: a climb ended with the middle wheels at the foot of a 0.13 m step, the front up
    # on it (pitched 12 deg, the middle level) and level ground beyond: nominal turned the wheels
    # until the run's time was out
    s, selection = settings(), Selection()
    stuck = sensors_of(bend_deg=12.0)
    found = estimates(s.vehicle, stuck)
    waited = round(s.thresholds["stuck_time"] / s.period)
    switches = [select(s, selection, NOMINAL, 0.0, 0.6, stuck, found) for _ in range(waited + s.confirm_samples)]
    assert switches[:waited - 1] == [None] * (waited - 1)
    assert switches[-1].mode == STEP_CLIMB and not switches[-1].obstacle.rear_below
    assert switches[-1].obstacle.wall_x == pytest.approx(0.6 + R)


def test_the_nose_on_the_ground_it_is_lowered_to_is_no_wall():
    # 6465535193b1: the front module pitched 44 deg down over the next drop, its emitter 0.02 m
    # above the lower level (within r/4 of the level its wheels reach): no step to climb
    s, selection, watch = settings(), Selection(), Watch()
    nose_down = {**sensors_of(bend_deg=-44.0), "range_1": 0.02, "range_2": 0.02}
    found = estimates(s.vehicle, nose_down)
    switches = [select(s, selection, NOMINAL, 0.0, 0.6, nose_down, found) for _ in range(s.confirm_samples)]
    assert all(switch is None or switch.mode != STEP_CLIMB for switch in switches)
    drop = DropObstacle(edge_x=0.0, depth=0.13)
    nexts = [run_stage(STEP_DESCENT, "rear_down", drop, nose_down, memory=watch, middle_x=1.0)[1]
             for _ in range(s.confirm_samples)]
    assert all(next_ == Stay() for next_ in nexts)


def test_descent_hands_over_to_the_climb_when_the_nose_is_at_a_wall_in_a_pit():
    # e7175527f539: the rear still up on the near side, the front wheels in a pit beyond the drop,
    # at its far wall; the emitter in the wall reads 0.00 (H2 -0.07 m: no rise)
    drop, s, watch = DropObstacle(edge_x=0.0, depth=0.19), settings(), Watch()
    pit = {**sensors_of(pitch_deg=-3.0, bend_deg=-15.0), "range_1": 0.0, "range_2": 0.0}
    nexts = [run_stage(STEP_DESCENT, "rear_down", drop, pit, memory=watch, middle_x=5.0)[1]
             for _ in range(s.confirm_samples)]
    assert nexts[0] == Stay() and nexts[-1].mode == STEP_CLIMB


def test_a_single_lost_reading_does_not_switch_the_mode():
    _, vehicle, out, _, history = until_mode_changes(FLAT, seconds=1.0, vehicle=LosingReadings(FLAT))
    assert vehicle.count == 100 and all(o["mode"] == NOMINAL for o in history)


@pytest.mark.parametrize("roll_deg,stops", [(20.0, False), (-25.0, False), (27.0, True), (-27.0, True)])
def test_roll_past_the_roll_guard_is_an_emergency_stop(roll_deg, stops):
    # retracted and straight the vehicle tips about its side at atan(0.3 / 0.2) = 56.3 deg; the
    # guard stops where the centre of mass keeps 60 % of its lever, at 26.4 deg
    ctrl = Controller(settings())
    sensors = StandInVehicle(FLAT).sensors()
    sensors["incl_rear_roll"] = math.radians(roll_deg)
    assert (ctrl.step(0.0, sensors)["mode"] == EMERGENCY_STOP) == stops


# -- the step climb from the rangefinders --------------------------------------------------------
@pytest.mark.parametrize("height", [0.10, 0.25, 0.40, 0.50])
def test_lifting_the_front_measures_the_step_and_lifts_its_wheels_clear_of_it(height):
    ctrl, vehicle, out, t, _ = until_mode_changes(step_profile(2.0, height))
    out, t, _ = drive(ctrl, vehicle, 6.0, t0=t, until=lambda o: o["stage"] >= 2 or o["mode"] != STEP_CLIMB)
    assert (out["mode"], out["stage"]) == (STEP_CLIMB, 2)
    assert vehicle.ext["rear"] == pytest.approx(EXT_MAX, abs=0.011)   # the counterweight came first
    clearance = settings().climb["lift_clearance"]
    lifted = min(height + clearance, SPACING * math.sin(math.radians(75)))
    assert math.sin(vehicle.bend) * SPACING == pytest.approx(lifted, abs=0.02)


def test_a_step_too_high_ends_in_an_emergency_stop_and_the_frame_back_in_nominal_configuration():
    ctrl, vehicle, out, t, _ = until_mode_changes(step_profile(2.0, 0.70))
    x_at_detection = vehicle.x
    out, t, _ = drive(ctrl, vehicle, 6.0, t0=t, until=lambda o: o["mode"] != STEP_CLIMB)
    assert out["mode"] == EMERGENCY_STOP
    out, t, history = drive(ctrl, vehicle, 10.0, t0=t)
    assert all(o["mode"] == EMERGENCY_STOP for o in history)
    assert vehicle.bend == pytest.approx(0.0, abs=1e-6)      # the front down on its wheels
    assert vehicle.ext["rear"] == pytest.approx(0.0, abs=0.005) and vehicle.ext["front"] == pytest.approx(0.0, abs=0.005)
    assert abs(vehicle.x - x_at_detection) < 0.1
    assert abs(vehicle.speed) < 0.01


# -- the safe state -------------------------------------------------------------------------
def test_the_emergency_stop_brakes_every_wheel_to_a_hold_and_keeps_it():
    # cruising, then the vehicle rolls beyond the limit: every wheel brakes and then holds; the
    # mode stays the emergency stop when the roll is gone
    ctrl, vehicle = Controller(settings()), StandInVehicle(FLAT)
    _, t, _ = drive(ctrl, vehicle, 3.0)
    vehicle.roll = math.radians(30)  # past the roll guard (26.4 deg straight and retracted)
    out = ctrl.step(t, vehicle.sensors())
    vehicle.apply(out)
    assert out["mode"] == EMERGENCY_STOP
    assert all(out[name] < 0.0 for name in WHEELS)   # all six wheels brake the forward roll
    vehicle.roll = 0.0
    _, t, history = drive(ctrl, vehicle, 8.0, t0=t + PERIOD)
    assert all(o["mode"] == EMERGENCY_STOP for o in history)
    assert max(abs(o[name]) for o in history for name in WHEELS) <= PARAMS["vehicle"]["wheel_torque_max"]
    assert abs(vehicle.speed) < 1e-3
    x_stopped = vehicle.x
    drive(ctrl, vehicle, 5.0, t0=t)
    assert abs(vehicle.x - x_stopped) < 1e-3


def test_the_emergency_stop_ramps_the_wheels_down_at_its_deceleration():
    s = settings()
    ctrl, vehicle = Controller(s), StandInVehicle(FLAT)
    _, t, _ = drive(ctrl, vehicle, 3.0)
    x0, v0 = vehicle.x, vehicle.speed
    vehicle.roll = math.radians(30)  # past the roll guard (26.4 deg straight and retracted)
    _, t, history = drive(ctrl, vehicle, 3.0, t0=t)
    assert history[0]["mode"] == EMERGENCY_STOP
    # from v0 at the stop deceleration it takes v0^2 / 2a to stop, no less; the loops add their lag
    braking = v0 ** 2 / (2 * s.speeds["stop_deceleration"])
    assert braking - 1e-3 <= vehicle.x - x0 < braking + 0.01


def test_a_stage_that_cannot_finish_times_out_into_an_emergency_stop():
    # a rear extension drive so stiff that the counterweight moves out at under 0.3 m/s (not
    # stalled), and takes about a second where the stage timeout is 0.6 s
    vehicle = StandInVehicle(step_profile(2.0, 0.25), extension_damping=5.0e3)
    ctrl, vehicle, out, t, _ = until_mode_changes(None, vehicle=vehicle, stage_timeout=0.6)
    assert (out["mode"], out["stage"]) == (STEP_CLIMB, 0)
    out, t_stop, _ = drive(ctrl, vehicle, 3.0, t0=t, until=lambda o: o["mode"] != STEP_CLIMB)
    assert out["mode"] == EMERGENCY_STOP
    assert t_stop - t == pytest.approx(0.6, abs=0.05)
    assert 0.01 < vehicle.ext["rear"] < EXT_MAX - 0.02   # moving, short of its goal


# -- the stages, as functions of the sensors -------------------------------------------------------
def stage_of(mode: int, name: str):
    return next(stage for stage in STAGES[mode] if stage.name == name)


def run_stage(mode, name, obstacle, sensors, memory=None, middle_x=0.0):
    """One period of a stage: its task and what comes next. Without `memory`, the stage makes
    its own from these sensors, as on its first period."""
    stage = stage_of(mode, name)
    context = Context(settings(), 0.0, middle_x, obstacle, memory)
    if memory is None:
        context.memory = stage.memory(context, sensors)
    return stage.run(context, sensors)


def sensors_of(profile=FLAT, pitch_deg=0.0, bend_deg=0.0, ext_front=0.0, ext_rear=0.0, x=0.6):
    vehicle = StandInVehicle(profile, x=x, pitch=math.radians(pitch_deg))
    vehicle.bend = math.radians(bend_deg)
    vehicle.ext.update(front=ext_front, rear=ext_rear)
    return vehicle.sensors()


@pytest.mark.parametrize("pitch_deg,expected", [(-14.0, Stay()), (-39.0, Switch(EMERGENCY_STOP))])
def test_a_lift_whose_bend_turns_the_middle_instead_of_the_front_is_an_emergency_stop(pitch_deg, expected):
    # 1094296642: the lift began 14 deg nose down, straight, the front wheels in a pit before the
    # wall; the bend rose 25 deg. Lifting, the front module pitches up with it (-14 -> 11 deg);
    # here its wheels stayed down and the middle module turned over them (on to 78 deg)
    lift = Lift(start_bend=0.0, start_front_pitch=math.radians(-14.0))
    raised = sensors_of(step_profile(1.1, 0.25), pitch_deg=pitch_deg, bend_deg=25.0, ext_rear=EXT_MAX)
    assert run_stage(STEP_CLIMB, "lift_front", StepObstacle(wall_x=1.1), raised, memory=lift)[1] == expected


@pytest.mark.parametrize("start_pitch_deg,expected", [(0.0, Switch(EMERGENCY_STOP)), (-14.0, NextStage())])
def test_landing_the_front_judges_the_middle_axles_rise_from_where_the_stage_began(start_pitch_deg, expected):
    # a 0.2 m wall: the middle module, rear extended, should pitch up about 14 deg as it rises; 3 deg
    # from level is a missed top, 3 deg from 14 deg nose down (out of a trench) is the rise
    level_front = sensors_of(pitch_deg=3.0, bend_deg=-8.0, ext_front=EXT_MAX, ext_rear=EXT_MAX)
    _, next_ = run_stage(STEP_CLIMB, "land_front", StepObstacle(wall_x=1.0, height=0.2, lift=0.6),
                              level_front, memory=Landing(start_pitch=math.radians(start_pitch_deg)))
    assert next_ == expected
    raised = sensors_of(pitch_deg=0.0, bend_deg=40.0, ext_front=EXT_MAX, ext_rear=EXT_MAX)
    task, next_ = run_stage(STEP_CLIMB, "land_front", StepObstacle(wall_x=1.0, height=0.2, lift=0.6),
                                 raised, memory=Landing(start_pitch=0.0))
    assert next_ == Stay() and task.bend < 0.0 and task.wheels["rear"] == 0.0   # pressing down, rear held


def test_the_climb_ends_once_the_rear_module_is_up_retracted_and_over_the_top():
    step = StepObstacle(wall_x=-1.0, height=0.25, lift=0.5)   # the rear axle past it
    task, next_ = run_stage(STEP_CLIMB, "pull_up_rear", step, sensors_of(pitch_deg=20.0, ext_rear=0.2))
    assert next_ == Stay() and task.ext_rear == 0.0 and task.bend is not None    # still pulling up
    # level and retracted, but the rear wheels held in the air short of the wall: not yet
    hanging = sensors_of([(-10.0, -0.25), (0.2, -0.25), (0.2, 0.0), (20.0, 0.0)], pitch_deg=1.0)
    assert run_stage(STEP_CLIMB, "pull_up_rear", step, hanging)[1] == Stay()
    task, next_ = run_stage(STEP_CLIMB, "pull_up_rear", step, sensors_of(pitch_deg=1.0))
    assert next_ == NextStage() and task.bend is None    # over the top: the bend lets go


def test_after_a_small_step_the_climb_waits_until_the_rear_wheels_are_up():
    # 0.05 m: with the rear wheels below it the retracted vehicle is pitched 4.8 deg, less once
    # they press on its corner; 3 deg is inside the 4 deg level tolerance, but not level here
    step = StepObstacle(wall_x=-1.0, height=0.05, lift=0.2)
    task, next_ = run_stage(STEP_CLIMB, "pull_up_rear", step, sensors_of(pitch_deg=3.0))
    assert next_ == Stay() and task.bend is not None      # the bend still lifts the rear
    assert run_stage(STEP_CLIMB, "pull_up_rear", step, sensors_of(pitch_deg=0.5))[1] == NextStage()


def test_a_top_seen_below_the_wheels_is_no_step_and_the_selection_decides_again():
    # the "wall" the climb was given is a drop's edge (a false far wall): the beams pass beyond it
    # onto the lower level; climbing it sent the vehicle over that edge on its middle wheels
    _, next_ = run_stage(STEP_CLIMB, "lift_front", StepObstacle(wall_x=0.0), sensors_of(drop_profile(1.0, 0.4)))
    assert next_ == Switch(NOMINAL)
    # pitched up 12 deg, the front wheels are already up on a wall the rear ones are 0.12 m below:
    # not nominal's
    _, next_ = run_stage(STEP_CLIMB, "lift_front", StepObstacle(wall_x=0.0), sensors_of(pitch_deg=12.0, bend_deg=-12.0))
    assert next_ == Switch(EMERGENCY_STOP)
    # 4.9 deg with the rear extended: a 0.07 m step the front wheels have rolled up in nominal, the
    # others 0.068 m below (c53a0205c682 stopped there); back to nominal, which drives it
    _, next_ = run_stage(STEP_CLIMB, "lift_front", StepObstacle(wall_x=0.0),
                         sensors_of(pitch_deg=4.9, bend_deg=-4.9, ext_rear=EXT_MAX))
    assert next_ == Switch(NOMINAL)
    _, next_ = run_stage(STEP_CLIMB, "lift_front", StepObstacle(wall_x=1.1), sensors_of(step_profile(1.1, 0.25)))
    assert next_ == Stay()


def test_pitched_beyond_a_ramp_at_the_lift_the_rear_wheels_are_pulled_up_first():
    # 25 deg nose up, the front level: the middle wheels are up on the wall of a pit whose floor
    # the rear ones stand on (0f49a6f0df41). No ramp the vehicle drives is that steep; lifting the
    # front there tipped it back (the lift stopped at once): the rear is pulled up first (pos 5)
    up_pit = sensors_of(pitch_deg=25.0, bend_deg=-25.0, ext_rear=EXT_MAX)
    task, next_ = run_stage(STEP_CLIMB, "lift_front", StepObstacle(wall_x=1.5), up_pit)
    assert next_ == Stay()
    assert task.ext_rear == 0.0 and task.bend is not None and task.wheels["rear"] > 0.0
    # a 12 deg pitch may be a ramp's: not this way (the lift's tipping check decides)
    _, next_ = run_stage(STEP_CLIMB, "lift_front", StepObstacle(wall_x=0.0), sensors_of(pitch_deg=12.0, bend_deg=-12.0))
    assert next_ == Switch(EMERGENCY_STOP)
    # the rear up, level and retracted, well past the wall: the selection decides again
    stage = stage_of(STEP_CLIMB, "lift_front")
    context = Context(settings(), 0.0, 0.0, StepObstacle(wall_x=1.5), None)
    context.memory = stage.memory(context, up_pit)
    context.middle_x = 1.2
    assert stage.run(context, sensors_of())[1] == Switch(NOMINAL)


def ramp_profile(x: float, slope_deg: float) -> list[tuple[float, float]]:
    return [(-10.0, 0.0), (x, 0.0), (x + 3.0, -3.0 * math.tan(math.radians(slope_deg))), (20.0, -1.0)]


HELD = {"front": 0.0, "middle": 0.0, "rear": 0.0}


@pytest.mark.parametrize("profile,holds", [(ditch_profile(1.62, 0.6, 0.55), True), (drop_profile(1.62, 0.3), False),
                                           (ramp_profile(1.62, 15.0), False), (ditch_profile(2.0, 0.6, 0.55), False)],
                         ids=["ditch at the rims", "drop at the rims", "ramp down at the rims", "rims short of the ditch"])
@pytest.mark.parametrize("stage_name", ["middle_over_edge", "pull_up_rear"])
def test_the_front_wheels_hold_at_the_edge_of_a_ditch_and_the_middle_and_rear_inch_on(profile, holds, stage_name):
    # the front extended reaches 0.8 m ahead of the middle axle (the front rims at 1.6 m here):
    # rolled on over the edge of a ditch while the middle or rear was still coming up, the front
    # wheels fell in and the middle module went nose down on its middle wheels, 36 to 60 deg
    # (dense courses; one tipped over). Held, the front module retracts with the front wheels
    # anchored (formula (3)): the middle and rear wheels roll on at its rate. Down a drop or a ramp
    # they roll on (held there, dense courses that complete ended in the stage's timeout).
    s, step = settings(), StepObstacle(wall_x=0.0, height=0.25, lift=0.5)
    ahead = sensors_of(profile, ext_front=EXT_MAX, ext_rear=EXT_MAX)
    stage = stage_of(STEP_CLIMB, stage_name)
    # the selection's edge dates from the front raised over the step, well beyond: not used
    context = Context(s, 0.0, 0.6, step, None, {}, 3.0)
    memory = context.memory = stage.memory(context, ahead)
    task, _ = stage.run(context, ahead)
    if not holds:
        assert task.wheels["front"] == s.climb["creep"] and task.ext_front == EXT_MAX
        return
    assert task.wheels == HELD and task.ext_front == 0.0 and task.front_anchor
    assert task.extension_rate == s.climb["inchworm_rate"]
    # held once at the edge, the front wheels stay held though the beams then see level ground
    task, _ = stage.run(Context(s, 0.01, 0.6, step, memory, {}, 3.0), sensors_of(ext_front=EXT_MAX, ext_rear=EXT_MAX))
    assert task.wheels == HELD and task.ext_front == 0.0


def test_the_front_holds_where_rangefinder_2_last_saw_level_ground_before_the_depression():
    # level ground ahead of the rims, then the beam over a ditch (at 2.0 m): the rims go on to
    # where it last saw level ground, and hold there
    s, step = settings(), StepObstacle(wall_x=0.0, height=0.25, lift=0.5)
    stage, profile = stage_of(STEP_CLIMB, "pull_up_rear"), ditch_profile(2.0, 0.7, 0.55)

    def held_at(x: float) -> bool:
        task, _ = stage.run(Context(s, 0.0, x, step, None, {}), sensors_of(profile, ext_front=EXT_MAX, x=x))
        return task.wheels == HELD
    assert not held_at(0.6)
    edge_x = step.front_hold.edge_x
    assert edge_x is not None and 1.7 < edge_x < 2.0
    rims = SPACING + EXT_MAX + R                     # ahead of the middle axle
    assert not held_at(edge_x - rims - 0.03) and step.front_hold.edge_x == edge_x   # the beam over the ditch
    assert held_at(edge_x - rims + 0.01)
    # the ditch seen only once the front axle is past that edge: its wheels are down already
    step.front_hold = FrontHold(edge_x=edge_x)
    assert not held_at(edge_x - SPACING - EXT_MAX + 0.05)
    # no level ground seen: below the wheels first seen with the axle a wheel radius back, a drop
    # then, they are down it already; seen just now, they hold
    x = edge_x - SPACING - EXT_MAX + 0.05
    step.front_hold = FrontHold(below_x=x + SPACING + EXT_MAX - R - 0.01)
    assert not held_at(x)
    step.front_hold = FrontHold(below_x=x + SPACING + EXT_MAX - 0.05)
    assert held_at(x)


def rising_ramp_profile(x: float, slope_deg: float) -> list[tuple[float, float]]:
    return [(-10.0, 0.0), (x, 0.0), (x + 3.0, 3.0 * math.tan(math.radians(slope_deg))), (20.0, 1.0)]


@pytest.mark.parametrize("profile,holds", [(step_profile(1.68, 0.3), True), (step_profile(1.68, 0.03), False),
                                           (rising_ramp_profile(1.68, 15.0), False), (step_profile(1.9, 0.3), False)],
                         ids=["wall at the rims", "bump at the rims", "ramp up at the rims", "rims short of the wall"])
def test_the_front_wheels_hold_at_the_wall_of_the_next_step_and_the_middle_and_rear_inch_on(profile, holds):
    # the next step 1.5 m past the step climbed: driven on against its wall, the front wheels spun
    # there with the rear axle 0.11 to 0.17 m short of the top (a3aeb3e3f844, df80ed2b4527)
    s, step = settings(), StepObstacle(wall_x=0.0, height=0.25, lift=0.5)
    stage = stage_of(STEP_CLIMB, "pull_up_rear")
    ahead = sensors_of(profile, pitch_deg=10.0, bend_deg=-10.0, ext_front=EXT_MAX, ext_rear=EXT_MAX)
    task, _ = stage.run(Context(s, 0.0, 0.6, step, None, {}), ahead)
    assert (task.wheels == HELD and task.ext_front == 0.0 and task.front_anchor) == holds
    if holds:   # held from then on
        task, _ = stage.run(Context(s, 0.01, 0.6, step, None, {}), sensors_of(ext_front=EXT_MAX))
        assert task.wheels == HELD


def test_the_front_wheels_down_in_a_pit_beyond_the_step_are_not_held_at_its_far_wall():
    # 4ff18263fdac: the front wheels down in a 0.41 m wide trench 0.6 m past the step, pitched
    # 10 deg nose down, the beam on its far wall 0.26 m ahead: they climb it (held, the stage timed out)
    s, step = settings(), StepObstacle(wall_x=0.0, height=0.25, lift=0.5)
    trench = [(-10.0, 0.0), (1.0, 0.0), (1.0, -0.3), (1.65, -0.3), (1.65, 0.0), (20.0, 0.0)]
    down = sensors_of(trench, bend_deg=-10.0, ext_front=EXT_MAX, ext_rear=EXT_MAX)
    task, _ = stage_of(STEP_CLIMB, "pull_up_rear").run(Context(s, 0.0, 0.6, step, None, {}), down)
    assert task.wheels["front"] == s.climb["creep"] and task.ext_front == EXT_MAX


def test_held_at_the_edge_with_the_stroke_spent_the_rear_is_up_on_ground_and_level():
    # the odometry, adrift after a few obstacles, does not count the rear axle past the wall
    # (24275163138b: 0.07 m past it, all six wheels loaded, the next ditch's edge 1.46 m beyond the
    # wall): level and on the rear beam's ground, the climb ends there
    s, stage = settings(), stage_of(STEP_CLIMB, "pull_up_rear")

    def step(held: bool) -> StepObstacle:
        return StepObstacle(wall_x=0.5, height=0.12, lift=0.3, front_hold=FrontHold(at_edge=held))
    level, held, stalls = sensors_of(ext_front=0.0), step(True), {}
    assert stage.run(Context(s, 0.0, 0.6, held, None, stalls), level)[1] == Stay()      # not at one instant
    assert stage.run(Context(s, 0.6, 0.6, held, None, stalls), level)[1] == NextStage()  # for the stall time
    assert stage.run(Context(s, 0.0, 0.6, step(False), None, {}), level)[1] == Stay()   # not held: drive on
    stroke_left = sensors_of(ext_front=0.1)
    assert stage.run(Context(s, 0.0, 0.6, step(True), None, {}), stroke_left)[1] == Stay()
    hanging = sensors_of([(-10.0, -0.12), (0.2, -0.12), (0.2, 0.0), (20.0, 0.0)], pitch_deg=1.0)
    assert stage.run(Context(s, 0.0, 0.6, step(True), None, {}), hanging)[1] == Stay()


def test_the_climb_ends_with_the_rear_up_though_the_middle_wheels_are_down_in_what_follows():
    # the next ditch or drop under the middle wheels pitches the middle module nose down: the rear
    # wheels are up (higher than the middle ones), retracted, on ground and past the edge
    step = StepObstacle(wall_x=-1.0, height=0.25, lift=0.5)
    top = SPACING * math.sin(math.radians(20.0))   # the rear wheels on it, the middle ones at 0
    on_top = [(-10.0, top), (0.3, top), (0.3, 0.0), (20.0, 0.0)]
    assert run_stage(STEP_CLIMB, "pull_up_rear", step, sensors_of(on_top, pitch_deg=-20.0))[1] == NextStage()
    # the same pitch with the rear wheels in the air over the top: not yet
    assert run_stage(STEP_CLIMB, "pull_up_rear", step, sensors_of(pitch_deg=-20.0))[1] == Stay()


@pytest.mark.parametrize("start_pitch_deg,pitch_deg,stops", [(15.0, 2.0, False), (15.0, -9.0, True),
                                                             (-9.0, -15.0, False), (-9.0, -18.0, True)])
def test_the_middle_module_going_nose_down_over_the_edge_is_an_emergency_stop(start_pitch_deg, pitch_deg, stops):
    # it levels from where it began (nose up on the wall, or nose down out of a trench), but nose
    # down by more than the limit it goes down the far side of what follows, on its middle wheels
    step = StepObstacle(wall_x=5.0, height=0.25, lift=0.5)
    start = sensors_of(pitch_deg=start_pitch_deg, ext_front=EXT_MAX, ext_rear=EXT_MAX)
    memory = stage_of(STEP_CLIMB, "middle_over_edge").memory(Context(settings(), 0.0, 0.0, step), start)
    now = sensors_of(pitch_deg=pitch_deg, ext_front=EXT_MAX, ext_rear=EXT_MAX)
    _, next_ = run_stage(STEP_CLIMB, "middle_over_edge", step, now, memory=memory)
    assert (next_ == Switch(EMERGENCY_STOP)) == stops


def test_descent_ends_when_rangefinder_3_sees_ground_under_the_level_rear_wheels():
    drop = DropObstacle(edge_x=1.0, depth=0.5)
    over_edge = sensors_of(drop_profile(-0.4, 0.3))      # rear wheels over the edge
    assert run_stage(STEP_DESCENT, "rear_down", drop, over_edge)[1] == Stay()
    assert run_stage(STEP_DESCENT, "rear_down", drop, sensors_of())[1] == NextStage()


def test_descent_hands_over_to_the_climb_when_the_front_meets_a_wall_before_the_rear_is_down():
    drop, s = DropObstacle(edge_x=0.0, depth=0.3), settings()
    watch = Watch()
    floor = sensors_of(pitch_deg=-22.0, bend_deg=22.0)    # rear still up on the near side
    for _ in range(5):
        assert run_stage(STEP_DESCENT, "rear_down", drop, floor, memory=watch)[1] == Stay()
    wall = sensors_of(step_profile(1.55, 0.3), pitch_deg=-22.0, bend_deg=22.0)   # 0.15 m ahead of the front wheels
    nexts = [run_stage(STEP_DESCENT, "rear_down", drop, wall, memory=watch, middle_x=0.6)[1] for _ in range(5)]
    assert nexts[0] == Stay()
    switch = nexts[s.confirm_samples - 1]
    assert switch.mode == STEP_CLIMB and switch.obstacle.wall_x - 0.6 == pytest.approx(0.95, abs=0.01)


def test_while_the_front_is_lowered_the_wheels_drive_the_middle_axle_back_to_where_it_stopped():
    # braked, the soft wheel regulator let the middle axle creep 0.17 m on and over the edge with the
    # front still up (dense course ad28b1d1e3a5); past the edge it is not driven back
    s, drop = settings(), DropObstacle(edge_x=1.0, depth=0.3)
    stop, slack = drop.edge_x - s.descent["edge_gap"], s.descent["hold_slack"]
    at_edge = sensors_of(drop_profile(1.0 - stop + 0.6, 0.3), ext_rear=EXT_MAX)
    for middle_x, speed in ((stop, 0.0), (stop + slack / 2, 0.0), (stop + 2 * slack, -s.speeds["creep"]),
                            (drop.edge_x + slack, 0.0)):
        task, _ = run_stage(STEP_DESCENT, "lower_front", drop, at_edge, middle_x=middle_x)
        assert task.wheels["middle"] == task.wheels["rear"] == pytest.approx(speed), middle_x


@pytest.mark.parametrize("pitch_deg,driven", [(0.0, {"rear"}), (5.0, {"middle", "rear"}), (-5.0, {"middle", "rear"})])
def test_on_a_slope_the_middle_wheels_drive_to_the_edge_too(pitch_deg, driven):
    # on a 5 deg ramp up the rear pair alone, light under the counterweight, let the vehicle roll
    # back down it into the stage timeout (dense course 09b84e1b054a)
    drop = DropObstacle(edge_x=5.0, depth=0.3)
    task, _ = run_stage(STEP_DESCENT, "to_edge", drop, sensors_of(pitch_deg=pitch_deg, ext_rear=EXT_MAX))
    assert {group for group, speed in task.wheels.items() if speed} == driven


def test_lowering_the_middle_ends_when_the_bend_stops_short_of_the_drops_pitch():
    # on a ramp down beyond the drop the middle module rests at the slope's pitch, never at
    # asin(depth / rear length): the stage waited into its timeout (dense course 63e632e8ffb6)
    s, drop = settings(), DropObstacle(edge_x=0.0, depth=0.47)
    resting = sensors_of(pitch_deg=-10.0, bend_deg=2.0, ext_rear=EXT_MAX)
    stage, stalls = stage_of(STEP_DESCENT, "lower_middle"), {}
    for t, expected in ((0.0, Stay()), (s.tolerances["stall_time"] / 2, Stay()), (s.tolerances["stall_time"], NextStage())):
        assert stage.run(Context(s, t, 1.0, drop, None, stalls), resting)[1] == expected, t
    sinking = {**resting, "bend_rate": math.radians(10.0)}
    assert stage.run(Context(s, 2 * s.tolerances["stall_time"], 1.0, drop, None, {}), sinking)[1] == Stay()


@pytest.mark.parametrize("rise_deg,stops", [(90.0, True), (15.0, False)], ids=["wall", "ramp"])
def test_a_far_wall_rises_steeply_from_the_lower_level_a_ramp_does_not(rise_deg, stops):
    # 0.95 m past a 0.3 m drop: a wall makes a trench too wide to bridge (0.91 m) and too narrow to
    # climb out of (the emergency stop before the edge); a 15 deg ramp up is terrain the vehicle
    # drives (6870804b73a0)
    s, drop = settings(), DropObstacle(edge_x=1.0, depth=0.3)
    foot = drop.edge_x + 0.95
    run = 0.3 / math.tan(math.radians(rise_deg))
    profile = [(-10.0, 0.0), (drop.edge_x, 0.0), (drop.edge_x, -0.3), (foot, -0.3), (foot + run, 0.0), (20.0, 0.0)]
    memory, nexts = descent.Approach(), []
    for i in range(400):   # the middle axle closes on the edge, 1 mm a period
        x = drop.edge_x - s.descent["edge_gap"] - 0.4 + 0.001 * i
        nexts.append(run_stage(STEP_DESCENT, "to_edge", drop, sensors_of(profile, ext_rear=EXT_MAX, x=x),
                               memory=memory, middle_x=x)[1])
    assert (Switch(EMERGENCY_STOP) in nexts) == stops
    assert (drop.far_x is not None) == stops


def test_ditch_ends_on_ground_under_the_rear_wheels_after_the_gap_or_with_them_across():
    # the paper: rangefinder 3 sees the gap and then ground under the rear wheels. On the dense
    # courses it often never saw the gap (the next obstacle under the vehicle): then the rear axle
    # (middle_x - 0.6 retracted) past the far wall by rear_past_edge, and ground under it
    ditch = DitchObstacle(edge_x=1.0, far_x=1.5, front_extension=0.2)
    over_gap = sensors_of(ditch_profile(-0.5, 0.7, 0.6))   # rangefinder 3 over a gap: no contact
    memory = RearAcross()
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, sensors_of(), memory=memory)[1] == Stay()  # gap first
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, over_gap, memory=memory)[1] == Stay()
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, sensors_of(), memory=memory)[1] == NextStage()
    short = 1.5 + SPACING + settings().ditch["rear_past_edge"] - 0.02
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, sensors_of(), middle_x=short)[1] == Stay()
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, over_gap, middle_x=short + 0.04)[1] == Stay()
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, sensors_of(), middle_x=short + 0.04)[1] == NextStage()
    # the gap seen, then ground at the rear wheels' level with the middle pitched nose up: the
    # rear wheels on a shallow pit's floor, short of its far wall (f344da6f8845)
    in_pit = {**sensors_of(), "incl_rear_pitch": math.radians(8.0)}   # rangefinder 3 as on level ground
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, in_pit, memory=RearAcross(seen=True))[1] == Stay()
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, in_pit, memory=RearAcross(seen=True),
                     middle_x=short + 0.04)[1] == NextStage()
    # nose down (a ramp down past the ditch): ground under the rear wheels after the gap ends it
    ramp_down = {**sensors_of(), "incl_rear_pitch": math.radians(-8.0)}
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, ramp_down, memory=RearAcross(seen=True))[1] == NextStage()


def test_the_descent_approach_drives_every_wheel_once_the_rear_pair_alone_stalls():
    # a69cbd089b19: the extended rear wheels in a 0.3 m pit behind, 2ca57dcca9b2: the front wheels
    # on a ditch's far rim; the rear pair alone spun there until the stage timed out
    s, stage, drop = settings(), stage_of(STEP_DESCENT, "to_edge"), DropObstacle(edge_x=3.0, depth=0.3)
    still, rolling = sensors_of(), {**sensors_of(), "wheel_speed_3": 0.6, "wheel_speed_4": 0.6}
    memory = None

    def driven(t, sensors):
        nonlocal memory
        context = Context(s, t, 1.0, drop, memory)
        if memory is None:
            memory = context.memory = stage.memory(context, sensors)
        task, nxt = stage.run(context, sensors)
        assert nxt == Stay()
        return {group for group, speed in task.wheels.items() if speed}

    assert driven(0.0, still) == {"rear"}
    assert driven(1.5, rolling) == {"rear"}         # the middle wheels rolled: the clock starts again
    assert driven(1.6, still) == {"rear"}
    assert driven(1.6 + s.descent["push_time"] - 0.1, still) == {"rear"}
    assert driven(1.6 + s.descent["push_time"], still) == {"front", "middle", "rear"}
    assert driven(5.0, rolling) == {"front", "middle", "rear"}   # and from then on
    # the rear wheels over a gap (rangefinder 3 at their axle sees the pit's floor): at once
    memory = None
    assert driven(0.0, sensors_of(ditch_profile(0.0, 0.5, 0.5), ext_rear=EXT_MAX, x=1.0)) == {"front", "middle", "rear"}


def test_ditch_hands_a_step_the_front_met_to_the_climb_once_the_rear_wheels_are_across():
    ditch, s = DitchObstacle(edge_x=1.0, far_x=1.5, front_extension=0.0), settings()
    wall = sensors_of(step_profile(1.55, 0.3))   # 0.15 m ahead of the front wheels
    # the rear wheels still over the ditch: the crossing goes on (the climb would lift the front
    # wheels off the ground with the rear ones hanging)
    ahead = RearAcross()
    assert all(run_stage(DITCH_CROSSING, "rear_across", ditch, wall, memory=ahead, middle_x=2.0)[1] == Stay()
               for _ in range(5))
    across = 1.5 + SPACING + s.ditch["rear_past_edge"] + 0.05
    switch = run_stage(DITCH_CROSSING, "rear_across", ditch, wall, memory=ahead, middle_x=across)[1]
    assert switch.mode == STEP_CLIMB and switch.obstacle.wall_x - across == pytest.approx(0.95, abs=0.01)
    # met only now: the crossing ends and the selection confirms it from nominal
    assert run_stage(DITCH_CROSSING, "rear_across", ditch, wall, middle_x=across)[1] == NextStage()


def test_the_front_extension_ends_on_the_far_top_though_rangefinder_2_sees_the_next_obstacle():
    # a 0.5 m ditch with a drop 0.5 m past it: rangefinder 2, 0.45 m ahead of the front wheels,
    # sees the drop's floor; the front axle has reached front_margin past the far wall
    s = settings()
    next_drop = sensors_of(drop_profile(1.5, 0.3))    # front axle at 1.2 m, no extension needed
    ditch = DitchObstacle(edge_x=0.6, far_x=1.2 - s.ditch["front_margin"])
    assert run_stage(DITCH_CROSSING, "extend_front", ditch, next_drop, middle_x=0.6)[1] == NextStage()
    # a ditch too wide for the front axle to reach past it: the stage waits for ground ahead
    wide = DitchObstacle(edge_x=0.6, far_x=1.5)
    extended = sensors_of(drop_profile(1.8, 0.3), ext_front=EXT_MAX)
    assert run_stage(DITCH_CROSSING, "extend_front", wide, extended, middle_x=0.6)[1] == Stay()


def test_the_ditch_counterweight_keeps_the_rear_wheels_where_they_stand():
    # two ditches 1.1 m apart: rolled back by the rear extension, the rear wheels fell into the
    # first one; the front and middle wheels roll forward instead while the near edge leaves room
    ctrl, vehicle, out, t, _ = until_mode_changes(ditch_profile(2.0, 0.5, 0.6))
    assert (out["mode"], out["stage"]) == (DITCH_CROSSING, 0)
    x_rear, x = vehicle.x_rear, vehicle.x
    out, t, _ = drive(ctrl, vehicle, 5.0, t0=t, until=lambda o: o["stage"] >= 1)
    assert (out["mode"], out["stage"]) == (DITCH_CROSSING, 1)
    assert vehicle.ext["rear"] == pytest.approx(EXT_MAX, abs=0.011)
    assert vehicle.x_rear == pytest.approx(x_rear, abs=0.03)
    assert vehicle.x - x == pytest.approx(EXT_MAX, abs=0.03)
    # too close to the edge for that: every wheel holds
    task, _ = run_stage(DITCH_CROSSING, "ditch_counterweight", DitchObstacle(edge_x=0.7, far_x=1.2), sensors_of(),
                        middle_x=0.6)
    assert all(speed == 0.0 for speed in task.wheels.values())


@pytest.mark.parametrize("pitch_deg,kept", [(-44.0, True), (-2.0, False), (10.0, False)])
def test_the_stop_keeps_the_front_extended_when_pitched_nose_down(pitch_deg, kept):
    # 4c072d5e314e: stopped 44 deg nose down on its front wheels, pulling the front in drew the
    # middle 0.25 m forward over the edge and the vehicle tipped onto its nose
    task, _ = run_stage(EMERGENCY_STOP, "retract", None, sensors_of(pitch_deg=pitch_deg, ext_front=EXT_MAX, ext_rear=EXT_MAX))
    assert task.ext_front == (pytest.approx(EXT_MAX) if kept else 0.0)   # the rear: the next test


@pytest.mark.parametrize("over_gap", [True, False], ids=["rear wheels over a ditch", "on the ground"])
def test_the_stop_keeps_the_rear_extended_where_its_wheels_hang(over_gap):
    # dbb662335847: stopped balanced on its middle wheels at a 0.48 m drop's edge, the rear wheels
    # over a ditch; the rear module pulled in, nothing held it from tipping forward over the middle
    # wheels and it tipped over onto its nose
    x = 1.5
    rear_axle = x - SPACING - EXT_MAX
    profile = ditch_profile(rear_axle - 0.6, 0.9, 0.15) if over_gap else FLAT
    sensors = sensors_of(profile, ext_rear=EXT_MAX, x=x)
    assert (estimates(settings().vehicle, sensors)[2].H < settings().thresholds["depression"]) == over_gap
    task, _ = run_stage(EMERGENCY_STOP, "retract", None, sensors)
    assert task.ext_rear == (pytest.approx(EXT_MAX) if over_gap else 0.0)
    assert task.ext_front == 0.0


@pytest.mark.parametrize("mode,name,obstacle", [(STEP_DESCENT, "descent_counterweight", DropObstacle(edge_x=3.0, depth=0.3))])
def test_the_rolling_counterweight_levels_the_front_from_the_pitch_it_started_at(mode, name, obstacle):
    # where the front cannot be levelled (its nose on a pit's far rim), a bend goal that followed
    # the middle module's pitch turned the middle on instead: 2 to 79 deg nose down, tipped over
    stage = stage_of(mode, name)
    first, now = sensors_of(pitch_deg=-2.0, bend_deg=-15.0), sensors_of(pitch_deg=10.0, bend_deg=13.0)
    context = Context(settings(), 1.0, 0.6, obstacle, None, {}, None, first)
    context.memory = stage.memory(context, first)
    task, _ = stage.run(context, now)
    assert task.bend == pytest.approx(math.radians(2.0), abs=1e-9)


COUNTERWEIGHTS = [(STEP_CLIMB, "counterweight", StepObstacle(wall_x=1.5)),
                  (STEP_DESCENT, "descent_counterweight", DropObstacle(edge_x=3.0, depth=0.3)),
                  (DITCH_CROSSING, "ditch_counterweight", DitchObstacle(edge_x=0.6, far_x=2.0)),
                  (DITCH_CROSSING, "ditch_counterweight", DitchObstacle(edge_x=1.6, far_x=3.0))]


@pytest.mark.parametrize("mode,name,obstacle", COUNTERWEIGHTS,
                         ids=["climb", "descent", "ditch at the edge", "ditch, room to roll forward"])
@pytest.mark.parametrize("pitch_deg,bend_deg", [(-15.0, 0.0), (-2.0, 2.0), (14.0, -14.0)],
                         ids=["nose down", "nearly level", "nose up"])
def test_every_counterweight_holds_the_front_level_unless_pitched_nose_down(mode, name, obstacle, pitch_deg, bend_deg):
    # Nose down, bending the front module up to level jacked the vehicle up over its front wheels,
    # the pitch and the bend feeding each other: the ditch's counterweight (0576de8a4b0a, 15 to
    # 70 deg nose down), the climb's at a trench's floor (7a71e7ec628b, 19 to 80 deg) and after a
    # descent (98a3846b27a7); straight, it is held (within the level tolerance the front is held
    # level, as before). 699cc57fb002: tipped back 14 deg by the rear reaching over the ditch just
    # crossed, the front held level stays on the ground (held straight, it rose with the tip to 47 deg)
    task, _ = run_stage(mode, name, obstacle, sensors_of(pitch_deg=pitch_deg), middle_x=0.6)
    assert math.degrees(task.bend) == pytest.approx(bend_deg)


@pytest.mark.parametrize("profile,pitch_deg,all_six", [(FLAT, 0.0, False), (FLAT, 3.0, True), (FLAT, 12.0, True),
                                                        (FLAT, -6.0, False), (ditch_profile(0.8, 0.5, 0.5), 0.0, True)],
                         ids=["level", "3 deg up", "12 deg up", "6 deg down", "rear over the last ditch"])
def test_the_ditch_approach_drives_every_wheel_pair_where_the_rear_carries_little(profile, pitch_deg, all_six):
    # the rear wheels, light under the extended counterweight, hung over the ditch just crossed
    # (62311a115155, ee889349e381: 0-50 N against the middle's 300 N) or stood on a ramp's slope
    # (a6ed727501e8: rolled 1.5 m back; 8a5e22e14c00: to and fro on a 5 deg one, pitched less
    # than the level tolerance): driven alone they left the middle axle short of the edge. Downhill
    # the rear pair holds the vehicle and the passive middle wheels measure the travel
    # (5e17cc56f979: driven, they skidded and the middle axle stopped 0.13 m past the edge)
    ditch = DitchObstacle(edge_x=2.0, far_x=2.6)
    sensors = sensors_of(profile, pitch_deg=pitch_deg, ext_rear=EXT_MAX, x=1.0 + SPACING + EXT_MAX)
    task, nxt = run_stage(DITCH_CROSSING, "to_edge", ditch, sensors, middle_x=1.0)
    assert nxt == Stay()
    driven = {group for group, speed in task.wheels.items() if speed}
    assert driven == ({"front", "middle", "rear"} if all_six else {"rear"})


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
