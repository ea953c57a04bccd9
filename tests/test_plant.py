"""The plant against physics: statics, friction, Newton's law, sensors, stops, convergence."""
from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from interface.config import REPO_ROOT, ConfigError
from interface.scenario import scenario_from_dict
from interface.signals import COMMAND_NAMES, GROUND_TRUTH_NAMES, PLANT_OUTPUTS, SENSOR_NAMES
from interface.vehicle import side_view, vehicle_mass
from plant import Plant

DT = 0.01
WHEEL_SPEEDS = [n for n in (s.name for s in PLANT_OUTPUTS) if n.startswith("wheel_speed_")]
WHEEL_TORQUES = [n for n in COMMAND_NAMES if n.startswith("wheel_torque_")]
NORMAL_FORCES = [n for n in (s.name for s in PLANT_OUTPUTS) if n.startswith("fn_")]
FORCE_EXT_FRONT, FORCE_EXT_REAR, TORQUE_BEND = COMMAND_NAMES[6:9]


def scenario(friction=0.5, obstacles=(), solver=None, vehicle=None, profile=None, sensors=None):
    data = {"name": "plant test", "end_time": 10.0, "goal_x": 3.0,
            "terrain": {"friction": friction, "obstacles": list(obstacles)}}
    if solver:
        data["solver"] = solver
    if vehicle:
        data["vehicle"] = vehicle
    if sensors:
        data["sensors"] = sensors
    result = scenario_from_dict(data)
    if profile is not None:  # terrain the scenario files do not allow (no flat start)
        result = dataclasses.replace(result, profile=np.asarray(profile, dtype=float))
    return result


def run(plant, seconds, inputs=None):
    for _ in range(round(seconds / DT)):
        if inputs:
            plant.set_inputs(inputs(plant.outputs()) if callable(inputs) else inputs)
        plant.advance(DT)
    return plant.outputs()


@pytest.fixture
def flat():
    plant = Plant(scenario())
    yield plant
    plant.close()


def test_outputs_every_signal_and_rejects_unknown_inputs(flat):
    out = flat.outputs()
    assert set(out) == {s.name for s in PLANT_OUTPUTS}
    assert all(isinstance(v, float) and math.isfinite(v) for v in out.values())
    with pytest.raises(KeyError):
        flat.set_inputs({"wheel_torque_7": 1.0})
    with pytest.raises(ValueError):
        flat.set_inputs({WHEEL_TORQUES[0]: float("nan")})
    # every command at once (the closed loop's call) is checked as well, and saturated
    commands = dict.fromkeys(COMMAND_NAMES, 1e300)
    with pytest.raises(ValueError, match=TORQUE_BEND):
        flat.set_inputs({**commands, TORQUE_BEND: float("inf")})
    flat.set_inputs({**commands, FORCE_EXT_REAR: -1e300})
    limits = flat._drive_limits
    assert flat._commands == [*limits[:7], -limits[7], limits[8]]
    flat.set_inputs(dict.fromkeys(COMMAND_NAMES, 0.0))
    view = drawn(flat)
    assert view["axles"].shape == (3, 2) and [m.shape for m in view["modules"]] == [(4, 2)] * 2
    # rear axle above x = 0, axles spaced as the parameters say, front to rear
    np.testing.assert_allclose(view["axles"][:, 0], [1.2, 0.6, 0.0], atol=1e-9)
    assert out["x_front"] == pytest.approx(1.2, abs=1e-9) and out["x_rear"] == pytest.approx(0.0, abs=1e-9)


def test_rest_on_flat_ground_carries_the_weight_without_sinking_or_drifting(flat):
    params = flat._params
    weight = vehicle_mass(params["vehicle"]) * params["solver"]["gravity"]
    start = flat.outputs()
    out = run(flat, 5.0)
    assert sum(out[n] for n in NORMAL_FORCES) == pytest.approx(weight, rel=0.01)
    sinkage = params["vehicle"]["wheel_radius"] - out["z"]
    assert 0.0 < sinkage < 0.002
    assert abs(out["x"] - start["x"]) < 1e-4
    assert abs(out["z"] - start["z"]) < 1e-4
    assert abs(out["pitch"]) < 1e-4
    assert not flat.body_contact_on  # the bodies are 0.14 m clear: their contact sets stay empty
    assert max(abs(out[n]) for n in WHEEL_SPEEDS) < 1e-3


def _slope_plant(angle_deg, friction):
    """On an inclined plane, wheels held by their motors: a stiff wheel-speed-zero law, as
    a drive damping of 1e4 N m s/rad (integrated implicitly with the model)."""
    slope = math.tan(math.radians(angle_deg))
    return Plant(scenario(friction=friction, vehicle={"wheel_damping": 1e4},
                          profile=[[-5.0, -5.0 * slope], [5.0, 5.0 * slope]]))


def _downhill(a, b):
    return math.hypot(b["x"] - a["x"], b["z"] - a["z"]) * (1.0 if b["x"] < a["x"] else -1.0)


def test_held_wheels_stay_on_10_deg_and_slide_on_20_deg_at_friction_0_3():
    friction, g = 0.3, 9.81
    standing = _slope_plant(10.0, friction)
    solver, vehicle = standing._params["solver"], standing._params["vehicle"]
    start = standing.outputs()
    run(standing, 1.0)
    settled = standing.outputs()
    run(standing, 10.0)
    end = standing.outputs()
    standing.close()
    # issue 10: a stop holds, less than 5 cm in 10 s on 10 deg at friction 0.3 (with the rolling
    # friction zone it crept 11.8 cm: zone * tan(a) / mu, 1.2 cm/s)
    assert 0.0 <= _downhill(settled, end) < 0.05
    # standing still, the wheels' friction has the holding zone: regularised Coulomb friction
    # creeps at zone * tan(a) / mu at most, plus what the held wheels turn through the finite
    # holding damping under their share of the downhill force, and does not speed up
    angle = math.radians(10.0)
    downhill_torque = vehicle_mass(vehicle) * g * math.sin(angle) * vehicle["wheel_radius"] / 6
    wheel_creep = downhill_torque / vehicle["wheel_damping"] * vehicle["wheel_radius"]
    creep_limit = solver["friction_holding_zone"] * math.tan(angle) / friction + wheel_creep
    assert _downhill(settled, end) < creep_limit * 10.0 * 1.02
    assert _downhill(settled, end) / 10.0 <= _downhill(start, settled) / 1.0 + 1e-4
    # facing uphill: nose up, as the inclinometers and the ground truth say
    for pitch in (end["pitch"], end["incl_front_pitch"], end["incl_rear_pitch"]):
        assert pitch == pytest.approx(angle, abs=2e-3)
    weight = vehicle_mass(vehicle) * g
    assert sum(end[n] for n in NORMAL_FORCES) == pytest.approx(weight * math.cos(angle), rel=0.01)

    sliding = _slope_plant(20.0, friction)
    run(sliding, 0.5)
    first = sliding.outputs()
    run(sliding, 1.0)
    second = sliding.outputs()
    sliding.close()
    angle = math.radians(20.0)
    acceleration = g * (math.sin(angle) - friction * math.cos(angle))
    # from rest: 0.5 s to the first position, 1 s more to the second
    predicted = acceleration * (1.5**2 - 0.5**2) / 2
    assert _downhill(first, second) == pytest.approx(predicted, rel=0.1)


def test_constant_wheel_torque_accelerates_as_newtons_law_predicts(flat):
    v = flat._params["vehicle"]
    torque, r = 3.0, v["wheel_radius"]
    inertia = 0.5 * v["wheel_mass"] * r**2
    effective_mass = vehicle_mass(v) + 6 * inertia / r**2
    run(flat, 0.5, dict.fromkeys(WHEEL_TORQUES, torque))
    first_x, first_t = flat.outputs()["x"], flat.time
    speeds_first = np.mean([flat.outputs()[n] for n in WHEEL_SPEEDS])
    run(flat, 1.0, dict.fromkeys(WHEEL_TORQUES, torque))
    out = flat.outputs()
    speeds_second = np.mean([out[n] for n in WHEEL_SPEEDS])
    # drive force less the viscous drive friction at the mean wheel speed
    mean_speed = 0.5 * (speeds_first + speeds_second)
    force = 6 * (torque - v["wheel_damping"] * mean_speed) / r
    predicted = force / effective_mass
    measured = (speeds_second - speeds_first) * r / (flat.time - first_t)
    assert measured == pytest.approx(predicted, rel=0.05)
    # and the body moves as the wheels roll
    travelled = out["x"] - first_x
    assert travelled == pytest.approx(0.5 * (speeds_first + speeds_second) * r * 1.0, rel=0.02)


def drawn(plant):
    """The vehicle as the pictures of a run draw it, from the plant's outputs alone."""
    out = plant.outputs()
    return side_view(plant._params["vehicle"], out["x"], out["z"], out["pitch"], out["bend_angle"],
                     out["ext_front"], out["ext_rear"])


def _beam_origin_and_angle(plant, module, mount, angle_deg):
    """Emission point and beam direction angle (x-z plane) from the drawn geometry (module 0 the
    front, 2 the rear)."""
    out = plant.outputs()
    axle = drawn(plant)["axles"][module]
    pitch = out["pitch"] + (out["bend_angle"] if module == 0 else 0.0)
    origin = axle + mount * np.array([math.cos(pitch), math.sin(pitch)])
    return origin, pitch - math.radians(angle_deg)


def test_rangefinders_match_the_analytic_beam_hit():
    step_x, height = 1.75, 0.1
    plant = Plant(scenario(obstacles=[{"type": "step", "x": step_x, "height": height}]))
    s = plant._params["sensors"]
    out = plant.outputs()
    beams = [("range_1", 0, s["range_1_mount_x"], s["range_1_angle_deg"]),
             ("range_2", 0, s["range_2_mount_x"], s["range_2_angle_deg"]),
             ("range_3", 2, s["range_3_mount_x"], s["range_3_angle_deg"])]
    hits_wall = 0
    for name, module, mount, angle in beams:
        origin, direction = _beam_origin_and_angle(plant, module, mount, angle)
        dx, dz = math.cos(direction), math.sin(direction)
        to_floor = -origin[1] / dz
        to_wall = (step_x - origin[0]) / dx
        if to_wall > 0 and origin[1] + to_wall * dz <= height and to_wall < to_floor:
            expected, hits_wall = to_wall, hits_wall + 1
        else:
            expected = to_floor
        assert out[name] == pytest.approx(expected, abs=1e-3), name
    plant.close()
    assert hits_wall == 1  # rangefinder 1 (30 deg) sees the wall, 2 and 3 the floor


def test_nothing_in_range_reads_range_max():
    plant = Plant(scenario(obstacles=[{"type": "descent", "x": 1.6, "depth": 5.0}]))
    assert plant.outputs()["range_1"] == plant._params["sensors"]["range_max"]
    plant.close()


@pytest.mark.parametrize("cross_slope_deg", [None, 2.0])   # the profile, and the 3D mesh
def test_an_emitter_pressed_into_a_wall_reads_the_shortest_range(cross_slope_deg):
    """Driven against a 0.5 m wall, the front module's nose stops with the rangefinders' emitter
    (0.25 m ahead of the axle) a few millimetres inside the wall: it reads 0, not range_max (an
    abyss, which stopped dense courses with the front against a pit's far wall)."""
    step_x = 1.75
    data = {"name": "wall", "end_time": 10.0, "goal_x": 3.0,
            "terrain": {"friction": 0.5, "obstacles": [{"type": "step", "x": step_x, "height": 0.5}]}}
    if cross_slope_deg is not None:
        data["terrain"]["cross_slope_deg"] = cross_slope_deg
    plant = Plant(scenario_from_dict(data))
    assert (plant._surface is None) == (cross_slope_deg is None)
    out = run(plant, 1.0, {name: 15.0 for name in WHEEL_TORQUES})
    mount = plant._params["sensors"]["range_1_mount_x"]
    emitter_x = drawn(plant)["axles"][0][0] + mount * math.cos(out["pitch"])
    plant.close()
    assert step_x < emitter_x < step_x + 0.02
    assert out["range_1"] == 0.0 and out["range_2"] == 0.0


@pytest.mark.parametrize("command, signal, limit_key, sign", [
    (FORCE_EXT_FRONT, "ext_front", "extension_max", 1.0),
    (FORCE_EXT_FRONT, "ext_front", None, -1.0),
    (FORCE_EXT_REAR, "ext_rear", "extension_max", 1.0),
    (FORCE_EXT_REAR, "ext_rear", None, -1.0),
])
def test_extension_stops_hold_when_commanded_beyond_them(command, signal, limit_key, sign):
    # ground behind x = 0 too: the rear wheels, above x = 0 at the start, roll back as the rear
    # module extends, and the terrain's end there would jolt the vehicle
    plant = Plant(scenario(profile=[[-2.0, 0.0], [10.0, 0.0]]))
    v = plant._params["vehicle"]
    stop = v[limit_key] if limit_key else 0.0
    # the other module is held retracted: free, it drifts off as the wheels roll and strikes
    # its own stop at an instant that depends on the integration error of the first impact
    other = FORCE_EXT_REAR if command == FORCE_EXT_FRONT else FORCE_EXT_FRONT
    plant.set_inputs({command: sign * 1e6, other: -200.0})  # saturates at extension_force_max
    out = run(plant, 1.0)
    plant.close()
    penetration = v["extension_force_max"] / v["stop_stiffness_linear"]
    assert out[signal] == pytest.approx(stop + sign * penetration, abs=2e-4)
    assert abs(out[signal + "_rate"]) < 1e-3


def test_bend_stop_holds_when_commanded_beyond_it(flat):
    v = flat._params["vehicle"]
    torque = 300.0  # lifts the front module against its stop, held there
    flat.set_inputs({TORQUE_BEND: torque})
    out = run(flat, 2.0)
    penetration = torque / v["stop_stiffness_angular"]
    assert out["bend_angle"] == pytest.approx(math.radians(v["bend_max_deg"]) + penetration, abs=5e-4)
    assert abs(out["bend_rate"]) < 1e-2
    # the front module stands up: its inclinometer sees it (the middle one as well pitched)
    assert out["incl_front_pitch"] - out["pitch"] == pytest.approx(out["bend_angle"], abs=1e-6)


OBSTACLES = {"step": {"type": "step", "x": 1.55, "height": 0.1},
             "descent": {"type": "descent", "x": 1.55, "depth": 0.2},
             "ditch": {"type": "ditch", "x": 1.55, "depth": 0.3, "width": 0.3}}


# Open-loop drives over each obstacle: the rear wheels push with 25 N m, far beyond their traction
# (they spin throughout), or all six wheels drive with 6 N m, within it (the vehicle rolls up to
# the obstacle at the coarse step).
DRIVES = {"spinning": (0.0, 25.0), "rolling": (6.0, 6.0)}


def _scripted_run(obstacle, drive, solver=None):
    """Open loop: the drive pushes the vehicle 0.7 s towards and over the obstacle, then it
    coasts for 0.2 s. Returns the trace and how many exchange steps were coarse, and how many
    at half the coarse step (near an edge)."""
    plant = Plant(scenario(friction=0.7, obstacles=[OBSTACLES[obstacle]], solver=solver))
    front_middle, rear = DRIVES[drive]
    on = {**dict.fromkeys(WHEEL_TORQUES[:4], front_middle), **dict.fromkeys(WHEEL_TORQUES[4:], rear)}
    trace = []
    for i in range(90):
        plant.set_inputs(on if i < 70 else dict.fromkeys(WHEEL_TORQUES, 0.0))
        plant.advance(DT)
        out = plant.outputs()
        trace.append([*drawn(plant)["axles"][0], out["x"], out["z"], out["incl_front_pitch"]])
    coarse, edge = plant.coarse_exchange_steps, plant.edge_exchange_steps
    plant.close()
    return np.array(trace), coarse, edge  # front axle x, z, middle axle x, z, the front module's pitch


@pytest.mark.parametrize("drive", DRIVES)
@pytest.mark.parametrize("obstacle", OBSTACLES)
def test_chosen_steps_agree_with_a_ten_times_finer_fixed_step_over_each_obstacle(obstacle, drive):
    chosen = Plant(scenario())._params["solver"]["step_size"]
    coarse, coarse_steps, edge_steps = _scripted_run(obstacle, drive)
    fine, *_ = _scripted_run(obstacle, drive, solver={"step_size": chosen / 10, "coarse_step_factor": 1})
    front_z = coarse[:, 1]
    if obstacle == "step":
        assert front_z[-1] > 0.29  # the front wheels are up on the step
    elif obstacle == "descent":
        assert front_z[-1] < 0.01  # down on the lower level
    else:
        assert front_z.min() < 0.16 and front_z[-1] > 0.19  # into the ditch and out again
    if drive == "spinning":
        assert coarse_steps == 0  # the rear torque beyond the traction, and its jumps at the start and end
        assert edge_steps >= 10  # the coast with the rear wheels still slipping (of its 20)
    else:
        assert coarse_steps >= 30  # the roll up to the obstacle and the coast (of 90)
        assert edge_steps >= 5  # rolling over the edge, or onto the step with slipping wheels
    # Tolerance: 5 mm in position and 0.01 rad in pitch over the whole run: small against the
    # obstacles and the controller's thresholds (r/4 = 50 mm); an open-loop run amplifies the
    # integration error at each impact, and a fixed 10 ms step is 10 to 38 mm off here.
    assert np.max(np.abs(coarse[:, :4] - fine[:, :4])) < 0.005
    assert np.max(np.abs(coarse[:, 4] - fine[:, 4])) < 0.01


def test_impossible_step_settings_raise_a_clear_error():
    plant = Plant(scenario(solver={"step_size": 0.004}))
    with pytest.raises(ConfigError, match="step_size"):
        plant.advance(DT)  # 0.01 is not a whole number of 0.004 s steps
    with pytest.raises(ConfigError, match="step_size"):
        plant.advance(0.002)  # shorter than one integrator step
    plant.close()
    for factor in (0, 2.5):  # the coarse step is a whole number (>= 1) of integrator steps
        with pytest.raises(ConfigError, match="coarse_step_factor"):
            scenario(solver={"coarse_step_factor": factor})


def test_module_bodies_touch_the_terrain():
    """A step higher than the frame's ground clearance: the front module's body end meets
    the wall's edge before the front wheels do, and stops the vehicle there."""
    wall, height = 1.8, 0.16
    plant = Plant(scenario(friction=0.7, obstacles=[{"type": "step", "x": wall, "height": height}]))
    v = plant._params["vehicle"]
    push = dict.fromkeys(WHEEL_TORQUES[4:], 6.0)
    before = run(plant, 1.5, push)
    out = run(plant, 0.5, push)
    body_contact_on = plant.body_contact_on
    plant.close()
    assert body_contact_on
    radius = v["module_height"] / 2  # the end sphere, centred on the axis at the wheel height
    end_centre = v["module_length"] / 2 - radius
    expected = wall - end_centre - math.sqrt(radius**2 - (v["wheel_radius"] - height) ** 2)
    wheel_at_edge = wall - math.sqrt(v["wheel_radius"] ** 2 - (v["wheel_radius"] - height) ** 2)
    assert out["x_front"] == pytest.approx(expected, abs=0.01)
    assert out["x_front"] < wheel_at_edge - 0.02
    assert abs(out["x_front"] - before["x_front"]) < 0.01  # held there (it rocks a little)


def test_sensor_noise_and_dropout_follow_the_seed():
    noisy = {"range_noise_std": 0.01, "range_dropout": 0.3, "inclinometer_noise_std": 0.001, "seed": 7}

    def readings(sensors):
        data = {"name": "noise", "end_time": 1.0, "goal_x": 3.0, "terrain": {"friction": 0.5, "obstacles": []},
                "sensors": sensors}
        plant = Plant(scenario_from_dict(data))
        rows = [list(run(plant, DT).values()) for _ in range(30)]
        plant.close()
        return np.array(rows)

    clean = readings({})
    first, again = readings(noisy), readings(noisy)
    np.testing.assert_array_equal(first, again)  # reproducible from the seed
    names = [s.name for s in PLANT_OUTPUTS]
    ranges = first[:, [names.index(n) for n in ("range_1", "range_2", "range_3")]]
    clean_ranges = clean[:, [names.index(n) for n in ("range_1", "range_2", "range_3")]]
    dropped = ranges == 4.0
    assert 0.1 < dropped.mean() < 0.5  # about 30 % of the readings lost
    deviation = (ranges - clean_ranges)[~dropped]
    assert 0.005 < deviation.std() < 0.015
    # ground truth carries no noise
    assert first[:, names.index("x")] == pytest.approx(clean[:, names.index("x")], abs=1e-9)


def test_a_step_input_reaches_the_sensors_exactly_the_latency_later_and_the_ground_truth_at_once():
    """Bend torque and rear wheel torque switched on at t = 0.1 s, with and without 30 ms of
    sensor latency: the delayed plant's sensors are the undelayed ones of three exchange steps
    before (the reading at rest before that), its ground truth is the undelayed one now."""
    latency_steps, switch_on = 3, 10

    def record(sensors):
        plant = Plant(scenario(sensors=sensors))
        rows = [plant.outputs()]
        for k in range(40):
            if k == switch_on:
                plant.set_inputs({TORQUE_BEND: 150.0, WHEEL_TORQUES[4]: 20.0, WHEEL_TORQUES[5]: 20.0})
            plant.advance(DT)
            rows.append(plant.outputs())
        plant.close()
        return (np.array([[row[n] for n in SENSOR_NAMES] for row in rows]),
                np.array([[row[n] for n in GROUND_TRUTH_NAMES] for row in rows]))

    sensors_now, truth_now = record({})
    sensors_late, truth_late = record({"latency": latency_steps * DT})
    np.testing.assert_array_equal(truth_late, truth_now)
    np.testing.assert_array_equal(sensors_late[latency_steps:], sensors_now[:-latency_steps])
    np.testing.assert_array_equal(sensors_late[:latency_steps + 1], np.repeat(sensors_now[:1], latency_steps + 1, 0))
    # the step: the bend rate leaves rest at the first sample after the switch, and the delayed
    # one exactly three samples later
    bend_rate = SENSOR_NAMES.index("bend_rate")

    def moves_from(column):
        return int(np.flatnonzero(np.abs(column) > 0.05)[0])

    assert moves_from(sensors_now[:, bend_rate]) == switch_on + 1
    assert moves_from(sensors_late[:, bend_rate]) == switch_on + 1 + latency_steps


def test_a_latency_that_the_exchange_step_does_not_divide_is_refused_when_stepped():
    plant = Plant(scenario(sensors={"latency": 0.01}))
    with pytest.raises(ConfigError, match="sensors.latency"):
        plant.advance(0.02)
    plant.close()


@pytest.mark.parametrize("integrator, step", [("ExplicitMidpoint", 2e-4), ("RK44", 5e-4)])
def test_explicit_integrators_carry_the_vehicle_at_rest(integrator, step):
    plant = Plant(scenario(solver={"integrator": integrator, "step_size": step}))
    params = plant._params
    out = run(plant, 0.3)
    plant.close()
    weight = vehicle_mass(params["vehicle"]) * params["solver"]["gravity"]
    assert sum(out[n] for n in NORMAL_FORCES) == pytest.approx(weight, rel=0.01)
    assert abs(out["z"] - (params["vehicle"]["wheel_radius"] - 0.00118)) < 2e-4


def test_a_wheel_driven_into_a_step_corner_is_rescued_and_climbs():
    """Driven hard into a 0.1 m step corner, the implicit Newton iteration fails even at the
    smallest step; that exchange step is integrated explicitly and the run goes on smoothly."""
    from plant import model as plant_model  # the tree's built-in wheel speed law drives here
    # at the fine step throughout: how the vehicle arrives at the corner decides whether Newton
    # fails there, and this corner was found for the fine step
    plant = Plant(scenario(friction=0.7, obstacles=[{"type": "step", "x": 1.9, "height": 0.1}],
                           solver={"coarse_step_factor": 1}))
    wheels = list(plant_model.WHEELS)
    gains = np.asarray(plant._mbs.GetObjectParameter(plant._model.tree, "jointDControlVector"), dtype=float)
    targets = np.zeros_like(gains)
    gains[wheels], targets[wheels] = 20.0, 1.5
    plant._mbs.SetObjectParameter(plant._model.tree, "jointDControlVector", gains)
    plant._mbs.SetObjectParameter(plant._model.tree, "jointVelocityOffsetVector", targets)
    xs = [run(plant, DT)["x"] for _ in range(350)]
    front = drawn(plant)["axles"][0]
    rescued = plant.rescued_steps
    plant.close()
    assert rescued >= 1  # if Newton stops failing here, this test needs a harder corner
    assert np.max(np.abs(np.diff(xs))) < 0.01  # no jump where the rescue took over
    assert front[0] > 1.95 and front[1] > 0.29  # the front wheels went up onto the step


def test_kinematics_of_the_outputs_match_exudyns_own(flat):
    """The numpy kinematics behind the sensors and the drawing against Exudyn's markers, in a
    bent, extended, pitched configuration."""
    run(flat, 0.6, {TORQUE_BEND: 200.0, FORCE_EXT_FRONT: 800.0, FORCE_EXT_REAR: 800.0})
    out = flat.outputs()
    assert out["bend_angle"] > 0.3 and out["ext_front"] > 0.05 and out["ext_rear"] > 0.05
    wheel_contact = flat._model.contacts[0]
    exudyn_centres = np.array([wheel_contact.GetSphereMarkerBased(i)["position"] for i in flat._model.wheel_spheres])
    # the drawing of a run, from its signals alone, puts the axles where Exudyn has the wheels
    view = drawn(flat)
    np.testing.assert_allclose(np.repeat(view["axles"], 2, axis=0), exudyn_centres[:, [0, 2]], atol=1e-6)
    # and the front module's outline along the front axle's direction from the middle axle
    axis = view["modules"][0][1] - view["modules"][0][0]
    arm = view["axles"][0] - view["axles"][1]
    assert abs(axis[0] * arm[1] - axis[1] * arm[0]) < 1e-9
    assert np.hypot(*arm) == pytest.approx(0.6 + out["ext_front"], abs=1e-9)


_BUILD_RUN = """
import json, sys
from plant import Plant
from plant.exudyn_build import BUILD
sys.path.insert(0, "tests")
from test_plant import _scripted_run
print(json.dumps({"build": BUILD, "fast_asked": getattr(sys, "exudynFast", None),
                  "trace": _scripted_run("step", "spinning")[0].tolist()}))
"""


def _run_in_build(module: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "EXUDYN_MODULE"}
    if module:
        env["EXUDYN_MODULE"] = module
    done = subprocess.run([sys.executable, "-c", _BUILD_RUN], cwd=REPO_ROOT, env=env, capture_output=True,
                          text=True, timeout=300, check=True)
    return json.loads(done.stdout.splitlines()[-1])  # the last line: Exudyn may print notes before it


def test_plant_runs_exudyns_unchecked_build_by_default_and_it_agrees_with_the_checked_one():
    default, regular = _run_in_build(None), _run_in_build("regular")
    assert default["fast_asked"] is True
    has_avx2 = "avx2" in Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else False
    assert default["build"] == ("exudynCPPfast" if has_avx2 else "exudynCPP")
    assert regular["build"] == "exudynCPP" and regular["fast_asked"] is None
    # a step climb with two impacts: only the rounding differs
    np.testing.assert_allclose(default["trace"], regular["trace"], rtol=0, atol=1e-9)
