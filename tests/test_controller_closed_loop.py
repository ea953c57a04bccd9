"""The situational controller on the real plant (Exudyn), closed loop at 0.01 s: the capability
targets. A few short cases run always (among them the obstacles that once ended in a false
emergency stop); the whole table (every obstacle at friction 0.3, 0.5, 0.7) is slow."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from controller import Controller, load_settings
from cosim.outcome import OutcomeMonitor
from cosim.standalone import simulate_standalone
from interface.config import load_toml
from interface.scenario import scenario_from_dict
from interface.signals import MODES, SENSOR_NAMES

OBSTACLE_X = 2.0


def closed_loop(obstacle: dict, friction: float, end_time: float = 60.0, algorithm: str = "gauss-seidel",
                latency: float = 0.0, more: list[dict] = ()) -> dict:
    """One run over `obstacle` (and `more` after it) until it ends; the goal 1.5 m past the last."""
    far = max(o["x"] + o.get("width", o.get("length", 0.0)) for o in [obstacle, *more])
    scenario = scenario_from_dict({"name": "closed_loop", "end_time": end_time, "goal_x": far + 1.5, "speed": 0.3,
                                   "terrain": {"friction": friction, "obstacles": [obstacle, *more]},
                                   "sensors": {"latency": latency}}, source="test")
    settings = load_settings(scenario.params, scenario.speed)
    ctrl = Controller(settings)
    monitor = OutcomeMonitor(goal_x=scenario.goal_x, end_time=scenario.end_time)
    front_max = -math.inf

    def on_row(t, row):
        nonlocal front_max
        front_max = max(front_max, row["x_front"])
        monitor.update(t, row)

    simulate_standalone(scenario, ctrl, settings.period, on_row, should_stop=lambda: monitor.outcome is not None,
                        algorithm=algorithm)
    return {"outcome": monitor.outcome, "front_max": front_max, **monitor.summary()}


def check(result: dict, expected: str) -> None:
    assert result["outcome"] == expected, result
    assert result["max_abs_roll"] < math.radians(5)
    if expected == "emergency_stop":
        assert result["front_max"] < OBSTACLE_X  # the front axle never past the edge


def test_emergency_stop_before_a_070_step():
    check(closed_loop({"type": "step", "x": OBSTACLE_X, "height": 0.70}, friction=0.3, end_time=20.0),
          "emergency_stop")


def test_climbs_a_025_step_at_friction_03():
    check(closed_loop({"type": "step", "x": OBSTACLE_X, "height": 0.25}, friction=0.3), "completed")


def test_a_005_step_is_climbed_and_the_rear_wheels_follow_at_friction_03():
    # r/4, the smallest step the climb handles: pitched less than the level tolerance with its rear
    # wheels still below, the vehicle once left the climb too early and saw a false descent.
    check(closed_loop({"type": "step", "x": OBSTACLE_X, "height": 0.05}, friction=0.3), "completed")


def test_a_trench_shorter_than_the_vehicle_is_crossed_at_friction_03():
    # 1.1 m wide, 0.2 m deep: the front meets the far wall with the rear still up on the near
    # side, the middle module pitched down; the climb from there once took its rise as missed.
    check(closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.2, "width": 1.1}, friction=0.3), "completed")


def test_a_ditch_whose_far_wall_is_first_seen_at_its_bottom_is_crossed_at_friction_03():
    # 0.65 m wide, 0.3 m deep: rangefinder 1 first meets the far wall 1.4 cm above the bottom, no
    # wall yet; as the descent closes on the edge its hit point climbs the wall and the ditch
    # crossing takes over (the descent once drove into the ditch and timed out).
    check(closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.3, "width": 0.65}, friction=0.3), "completed")


def test_a_narrow_ditch_whose_far_wall_hides_its_bottom_is_crossed_at_friction_03():
    # 0.2 m wide, 0.34 m deep: rangefinder 2 meets the far wall at -0.19 m, above -r; as a descent
    # (the paper's ditch test wants deeper than r) the middle axle waited for a drop it never got.
    check(closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.34, "width": 0.2}, friction=0.3), "completed")


@pytest.mark.parametrize("friction", [0.3, 0.7])
def test_a_09_ditch_the_envelope_bridges_is_bridged(friction):
    # 0.9 m x 0.6 m (docs/envelope.md): bridged only to 0.85 m, it was a trench too narrow to go
    # down into, an emergency stop. Fully extended at the near edge the frame balances on its
    # middle wheels, the front wheels short of the far top: the front and rear wheels alone stalled
    # there at 0.5 and 0.7 (now the middle ones drive too); the rear wheels hang before the rear
    # retracts: retracted at the extension rate, the frame tipped back at 0.3 and the rear wheels
    # caught on the near wall
    result = closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.6, "width": 0.9}, friction=friction)
    check(result, "completed")
    assert result["modes_visited"] == ["nominal", "ditch_crossing"]


def test_a_ditch_1_1_m_behind_another_is_crossed():
    # dense courses: the rear wheels stood just past the first ditch when the second one's
    # crossing began; rolled back by the counterweight's extension they fell into the first one and
    # the middle axle never reached the second's edge (stage timeout)
    result = closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.6, "width": 0.45}, friction=0.6,
                         more=[{"type": "ditch", "x": OBSTACLE_X + 1.55, "depth": 0.5, "width": 0.65}])
    check(result, "completed")
    assert result["modes_visited"] == ["nominal", "ditch_crossing"]


def test_a_015_step_is_climbed_at_friction_03_in_jacobi_order_with_20_ms_of_latency():
    # 30 ms in the loop: with the zero-delay gains the wheels in the air oscillated, and the climb
    # went through all its stages without climbing, over and over (issue 10)
    check(closed_loop({"type": "step", "x": OBSTACLE_X, "height": 0.15}, friction=0.3, algorithm="jacobi",
                      latency=0.02), "completed")


# -- the descent and the trench (issue 10) ----------------------------------------------------------
def test_a_15_m_trench_is_crossed_at_friction_03():
    # 1.5 m x 0.3 m: on the softened bend alone (the paper's tenfold gain drop) the middle axle fell
    # instead of lowering, the front module tipped nose down and the climb out never began
    check(closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.3, "width": 1.5}, friction=0.3, end_time=70.0),
          "completed")


def test_a_15_m_trench_is_crossed_in_jacobi_order_with_20_ms_of_latency():
    check(closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.3, "width": 1.5}, friction=0.5, end_time=70.0,
                      algorithm="jacobi", latency=0.02), "completed")


def test_a_056_drop_is_descended_without_tipping_at_friction_03():
    # the deepest drop of the envelope, kept while the lowering changed for the trench: a stiffer
    # bend gain (0.4 instead of the tenfold drop) tipped it over at every friction; a rear module
    # retracted while its wheels are still up pitches the vehicle towards asin(0.56 / 0.6) = 69 deg
    result = closed_loop({"type": "descent", "x": OBSTACLE_X, "depth": 0.56}, friction=0.3)
    check(result, "completed")
    assert result["max_abs_pitch"] < math.radians(50)


def test_a_drop_onto_a_10_deg_ramp_down_is_descended():
    # a 0.47 m drop, a 10 deg ramp down 0.38 m past its foot, a 0.1 m step 1.1 m past the ramp
    # (dense course 63e632e8ffb6): the vehicle rolled down the slope while the middle was
    # lowered; the stage waited for the middle module's pitch of the drop, asin(0.47 / 0.8), that
    # the ramp never gives, and the stage timeout stopped it
    result = closed_loop({"type": "descent", "x": OBSTACLE_X, "depth": 0.47}, friction=0.41, end_time=60.0,
                         more=[{"type": "ramp", "x": OBSTACLE_X + 0.38, "length": 2.24, "rise": -0.39},
                               {"type": "step", "x": OBSTACLE_X + 3.5, "height": 0.1}])
    check(result, "completed")


def test_a_shallow_trench_whose_floor_reads_above_the_measured_depth_is_crossed():
    # a 0.23 m drop, then a 1.47 m x 0.175 m trench (dense course 352808bfce6a, 20 ms latency):
    # the trench's depth, one sample of rangefinder 2, measured 0.20 m; its floor, 2 cm higher,
    # was taken for the far wall 0.2 m past the edge and the descent stopped before it
    result = closed_loop({"type": "descent", "x": OBSTACLE_X, "depth": 0.227}, friction=0.51, end_time=70.0,
                         more=[{"type": "ramp", "x": OBSTACLE_X + 1.611, "length": 0.532, "rise": -0.028},
                               {"type": "ditch", "x": OBSTACLE_X + 2.718, "depth": 0.175, "width": 1.472}],
                         latency=0.02)
    check(result, "completed")


def test_a_10_m_trench_too_narrow_to_climb_out_of_is_an_emergency_stop_short_of_the_edge():
    # 1.0 m x 0.3 m: the front wheels meet the far wall before the middle axle is over the near
    # edge; driven into, it tipped over
    check(closed_loop({"type": "ditch", "x": OBSTACLE_X, "depth": 0.3, "width": 1.0}, friction=0.5, end_time=20.0),
          "emergency_stop")


# -- ramps (issue 10) ---------------------------------------------------------------------------------
@pytest.mark.parametrize("rise", [0.5359, -0.5359], ids=["up", "down"])
def test_a_15_deg_ramp_is_driven_in_nominal_mode_at_friction_03(rise):
    # 2 m along x: rangefinder 2's heights on the slope (0.05 m ahead of its foot, 0.27 m on it)
    # exceed the step and depression thresholds; the climb and the descent took it for a step and a
    # drop and ended in a timeout and an emergency stop
    result = closed_loop({"type": "ramp", "x": OBSTACLE_X, "length": 2.0, "rise": rise}, friction=0.3, end_time=40.0)
    check(result, "completed")
    assert result["modes_visited"] == ["nominal"]


@pytest.mark.parametrize("ditch_x,algorithm,latency", [(OBSTACLE_X, "gauss-seidel", 0.0), (2.5, "jacobi", 0.02)],
                         ids=["gs", "jacobi-20ms"])
def test_a_drop_close_behind_a_ditch_is_descended(ditch_x, algorithm, latency):
    # a 0.5 m x 0.6 m ditch, 1.2 m of level ground (the retracted vehicle's length), a 0.35 m drop:
    # the descent took the ditch's near edge for the drop's (the selection kept its edge only in
    # nominal), and its counterweight, pushed out, put the rear wheels back into the ditch; in Jacobi
    # order the ditch crossing ended with the front wheels at the drop's edge and rangefinder 2's
    # profile held only the lower level: taken for level ground, it was driven over in nominal
    # (scenarios/ditch_then_drop.toml, the ditch at 2.5 m)
    result = closed_loop({"type": "ditch", "x": ditch_x, "depth": 0.6, "width": 0.5}, friction=0.5,
                         end_time=70.0, more=[{"type": "descent", "x": ditch_x + 1.7, "depth": 0.35}],
                         algorithm=algorithm, latency=latency)
    check(result, "completed")


def level_sensors(settings, pitch: float, bend: float = 0.0, ext_front: float = 0.0, ext_rear: float = 0.0) -> dict:
    """The sensors of a still vehicle in this configuration, its middle module pitched by `pitch`,
    every beam reading the range it has on level ground."""
    v = settings.vehicle
    sensors = dict.fromkeys(SENSOR_NAMES, 0.0)
    for i, finder in enumerate(v.rangefinders, 1):
        sensors[f"range_{i}"] = v.wheel_radius / math.sin(finder.angle)
    sensors.update(incl_rear_pitch=pitch, incl_front_pitch=pitch + bend, bend_angle=bend, ext_front=ext_front,
                   ext_rear=ext_rear)
    return sensors


@pytest.mark.parametrize("pitch_deg,bend_deg,ext_front,ext_rear,stops", [
    (50.0, 0.0, 0.0, 0.0, False),    # straight and retracted: tips nose up at 71.6 deg
    (-50.0, 0.0, 0.0, 0.0, False),
    (60.0, 0.0, 0.0, 0.0, True),     # past 71.6 - 10 (margin) - 5 (guard)
    (-60.0, 0.0, 0.0, 0.0, True),
    (30.0, 90.0, 0.2, 0.0, True),    # the front raised and extended, the rear in: tips back at 40.6 deg
    (-30.0, -90.0, 0.2, 0.0, True),  # the front bent down and extended: tips forward at 15.3 deg
    (30.0, 90.0, 0.2, 0.2, False),   # the rear out as the counterweight: 48.8 deg
    # bent, the static angle is taken at most 75 deg: the bend drive turns the middle module
    (-62.0, 60.0, 0.0, 0.16, True),  # the front raised over front wheels on the ground: 107.9 deg (7a71e7ec628b)
    (-55.0, 60.0, 0.0, 0.16, False),
    (62.0, -48.0, 0.2, 0.07, True),  # hanging from the front wheels on a step's top: 89.8 deg (54bba1d9abcc)
])
def test_the_pitch_guard_stops_short_of_the_tipping_limit_of_the_frame_as_it_is(pitch_deg, bend_deg, ext_front,
                                                                                 ext_rear, stops):
    scenario = scenario_from_dict({"name": "guard", "end_time": 1.0, "goal_x": 5.0, "speed": 0.3,
                                   "terrain": {"friction": 0.5, "obstacles": []}}, source="test")
    settings = load_settings(scenario.params, scenario.speed)
    sensors = level_sensors(settings, math.radians(pitch_deg), math.radians(bend_deg), ext_front, ext_rear)
    mode = Controller(settings).step(0.0, sensors)["mode"]
    assert (MODES[mode] == "emergency_stop") == stops, MODES[mode]


@pytest.mark.parametrize("roll_deg,bend_deg,ext_front,stops", [
    (25.0, 0.0, 0.0, False),    # straight and retracted: tips over the side at 56.3 deg, guarded at 26.4
    (27.0, 0.0, 0.0, True),
    (-27.0, 0.0, 0.0, True),
    (12.0, 90.0, 0.2, False),   # the front raised and extended lifts the centre of mass: tips at 32.7, guarded at 13.8
    (-15.0, 90.0, 0.2, True),
])
def test_the_roll_guard_stops_short_of_the_tipping_limit_about_the_side(roll_deg, bend_deg, ext_front, stops):
    scenario = scenario_from_dict({"name": "guard", "end_time": 1.0, "goal_x": 5.0, "speed": 0.3,
                                   "terrain": {"friction": 0.5, "obstacles": []}}, source="test")
    settings = load_settings(scenario.params, scenario.speed)
    sensors = level_sensors(settings, 0.0, math.radians(bend_deg), ext_front, 0.0)
    sensors["incl_rear_roll"] = math.radians(roll_deg)
    mode = Controller(settings).step(0.0, sensors)["mode"]
    assert (MODES[mode] == "emergency_stop") == stops, MODES[mode]


TARGETS = [
    ({"type": "step", "height": 0.10}, "completed"),
    ({"type": "step", "height": 0.40}, "completed"),
    ({"type": "step", "height": 0.50}, "completed"),
    ({"type": "descent", "depth": 0.25}, "completed"),
    ({"type": "descent", "depth": 0.50}, "completed"),
    ({"type": "descent", "depth": 0.56}, "completed"),
    ({"type": "ditch", "depth": 0.6, "width": 0.3}, "completed"),
    ({"type": "ditch", "depth": 0.6, "width": 0.5}, "completed"),
    ({"type": "ditch", "depth": 0.6, "width": 0.7}, "completed"),
    ({"type": "ditch", "depth": 0.6, "width": 0.8}, "completed"),
    ({"type": "ditch", "depth": 0.6, "width": 0.9}, "completed"),
    ({"type": "ditch", "depth": 0.3, "width": 1.5}, "completed"),
    ({"type": "descent", "depth": 1.0}, "emergency_stop"),
]


@pytest.mark.slow
@pytest.mark.parametrize("friction", [0.3, 0.5, 0.7])
@pytest.mark.parametrize("obstacle,expected", TARGETS, ids=lambda v: "-".join(f"{x}" for x in v.values())
                         if isinstance(v, dict) else v)
def test_capability_targets(obstacle, expected, friction):
    check(closed_loop({**obstacle, "x": OBSTACLE_X}, friction, end_time=90.0), expected)


def movement_after_the_stop(scenario, algorithm: str) -> float:
    """How far the middle axle moves [m] over the 10 s from the step the mode becomes emergency
    stop (issue 10: less than 5 cm)."""
    settings = load_settings(scenario.params, scenario.speed)
    stop = {}

    def on_row(t, row):
        if row["mode"] == MODES.index("emergency_stop"):
            stop.setdefault("t", t)
            stop.setdefault("x", row["x"])
            stop["moved"] = max(stop.get("moved", 0.0), abs(row["x"] - stop["x"]))
            stop["last"] = t

    simulate_standalone(scenario, Controller(settings), settings.period, on_row,
                        should_stop=lambda: "t" in stop and stop["last"] >= stop["t"] + 10.0, algorithm=algorithm)
    assert stop["last"] >= stop["t"] + 10.0 - 1e-9, stop
    return stop["moved"]


@pytest.mark.parametrize("algorithm, latency", [("gauss-seidel", 0.0), ("jacobi", 0.02)])
def test_an_emergency_stop_on_a_10_deg_ramp_holds_the_vehicle(algorithm, latency):
    # a 0.70 m step stands on a 10 deg ramp: the vehicle stops on the slope at friction 0.3, rolling
    # back at 0.12 m/s (the climb's rear extension). The wheel regulators' integrals carry its
    # weight there (cleared at the halt, it rolled 0.62 m down); the halt feeds the braking forward
    # at what the slope leaves of the friction (left to the PI speed loops, it moved 6.4 cm, 6.7 cm
    # in Jacobi + 20 ms; now 4.6 and 4.5)
    rise = 2.5 * math.tan(math.radians(10.0))
    scenario = scenario_from_dict({"name": "stop_on_ramp", "end_time": 40.0, "goal_x": 8.0, "speed": 0.3,
                                   "terrain": {"friction": 0.3, "obstacles": [
                                       {"type": "ramp", "x": 1.5, "length": 2.5, "rise": rise},
                                       {"type": "step", "x": 4.0, "height": 0.70}]},
                                   "sensors": {"latency": latency}}, source="test")
    assert movement_after_the_stop(scenario, algorithm) < 0.05


def test_the_emergency_stop_holds_on_level_ground_in_jacobi_order_with_20_ms_of_latency():
    # issue 10: from the step the mode becomes emergency stop, the middle axle moves less than 5 cm
    # over the next 10 s (it once rolled 5 m backwards under latency)
    scenario = scenario_from_dict({"name": "stop_holds", "end_time": 20.0, "goal_x": 5.0, "speed": 0.3,
                                   "terrain": {"friction": 0.3,
                                               "obstacles": [{"type": "descent", "x": OBSTACLE_X, "depth": 1.0}]},
                                   "sensors": {"latency": 0.02}}, source="test")
    assert movement_after_the_stop(scenario, "jacobi") < 0.05


def test_the_stop_at_the_foot_of_a_ramp_holds_in_jacobi_order_with_20_ms_of_latency():
    # step_on_ramp (a 0.25 m step half way up a 10 deg ramp) in Jacobi order with 20 ms: the climb
    # stops at the ramp's foot with the middle wheels in the air (at 11.2 s). Halted and straight (13.1 s),
    # the frame bridging from its front to its rear wheels, the bend regulator at full gain swung
    # the bend torque to its limit from 16 s; the vehicle bounced, rolled 7.9 m back down the ramp
    # and tipped over at 38.8 s (emergency.retract). Now it stands: once straight the middle axle
    # moves 2.9 cm over 10 s (0.3 mm/s after that)
    data = load_toml(Path(__file__).parents[1] / "scenarios" / "step_on_ramp.toml")
    scenario = scenario_from_dict({**data, "sensors": {"latency": 0.02}}, source="test")
    settings = load_settings(scenario.params, scenario.speed)
    halted, pitch = {}, []

    def on_row(t, row):
        pitch.append(abs(row["pitch"]))
        if row["mode"] == MODES.index("emergency_stop") and row["stage"] >= 2:
            halted.setdefault("t", t)
            halted.setdefault("x", row["x"])
            halted["moved"] = max(halted.get("moved", 0.0), abs(row["x"] - halted["x"]))
            halted["last"] = t

    simulate_standalone(scenario, Controller(settings), settings.period, on_row, algorithm="jacobi",
                        should_stop=lambda: "t" in halted and halted["last"] >= halted["t"] + 10.0)
    assert halted["last"] >= halted["t"] + 10.0 - 1e-9, halted
    assert halted["moved"] < 0.05, halted
    assert max(pitch) < math.radians(20.0)


@pytest.mark.parametrize("bend_deg,ext_front,ranges,expected", [
    (-10.0, 0.0, (0.06, 0.05), "step_climb"),      # the front wheels dropped into a narrow pit, beam 2 on its far wall's top
    (0.0, 0.0, None, "nominal"),                    # level ground: beam 2 hits r ahead
    (-11.6, 0.2, (0.224, 0.179), "step_descent"),  # the front nosing into a depression (4906d2faf238): H2 -0.16 at 0.098 m
], ids=["pit", "level", "depression"])
def test_a_wall_right_ahead_is_a_step_whatever_height_it_reads(bend_deg, ext_front, ranges, expected):
    # 1ba807b181a2, 1e18c3e36e02, fcec112c6665 (dense courses): a maneuver ended with the front axle
    # past a narrow pit's edge, rangefinder 2 looking beyond the pit; the front wheels dropped in and
    # stood against the far wall, whose top the beam met at the middle wheels' level (H2 0.001 m at
    # 0.03 m): taken for level ground, nominal pushed until the run timed out. Now nominal pushes
    # for wall_time, then climbs
    scenario = scenario_from_dict({"name": "wall", "end_time": 1.0, "goal_x": 5.0, "speed": 0.3,
                                   "terrain": {"friction": 0.5, "obstacles": []}}, source="test")
    settings = load_settings(scenario.params, scenario.speed)
    sensors = level_sensors(settings, 0.0, math.radians(bend_deg), ext_front)
    if ranges is not None:
        sensors["range_1"], sensors["range_2"] = ranges
    controller = Controller(settings)
    standing = round(settings.thresholds["wall_time"] / settings.period)   # pushing for wall_time first
    modes = [controller.step(k * settings.period, sensors)["mode"] for k in range(standing + settings.confirm_samples)]
    assert MODES[modes[standing - 2]] == ("step_descent" if expected == "step_descent" else "nominal")
    assert MODES[modes[-1]] == expected, [MODES[m] for m in modes[-5:]]
