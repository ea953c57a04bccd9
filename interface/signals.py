"""The signal interface: the one definition of every signal the project's FMUs exchange.

Conventions (SI units throughout):
- x forward, y to the left, z up; the vehicle drives towards +x.
- pitch > 0 nose up (front higher than rear); roll > 0 right side down
  (a right-handed rotation about +x); yaw > 0 turned left (a right-handed rotation about +z).
- wheels 1, 2 front left and right; 3, 4 middle; 5, 6 rear.
- wheel speed and wheel torque > 0 roll the vehicle forward.
- bend angle > 0 lifts the front module; extensions grow from 0 (retracted) to the
  vehicle's maximum, and a positive extension force pushes the module outwards.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    name: str
    unit: str
    description: str
    type: str = "Real"  # FMI 2.0 type: "Real" or "Integer"


def _wheels(prefix: str, unit: str, what: str) -> list[Signal]:
    sides = ["front left", "front right", "middle left", "middle right", "rear left", "rear right"]
    return [Signal(f"{prefix}_{i}", unit, f"{what}, wheel {i} ({side})") for i, side in enumerate(sides, 1)]


SENSORS: tuple[Signal, ...] = (
    Signal("range_1", "m", "rangefinder 1, front module, beam 30 deg below the module axis"),
    Signal("range_2", "m", "rangefinder 2, front module, beam 45 deg below the module axis"),
    Signal("range_3", "m", "rangefinder 3, rear module, beam 45 deg below the module axis, at the rear wheels"),
    Signal("incl_front_pitch", "rad", "inclinometer on the front module: pitch, nose up > 0"),
    Signal("incl_front_roll", "rad", "inclinometer on the front module: roll, right side down > 0"),
    Signal("incl_rear_pitch", "rad", "inclinometer on the rear module: pitch, nose up > 0"),
    Signal("incl_rear_roll", "rad", "inclinometer on the rear module: roll, right side down > 0"),
    Signal("bend_angle", "rad", "bend joint angle, front module about the middle axle, > 0 lifts the front"),
    Signal("bend_rate", "rad/s", "bend joint angular speed"),
    Signal("ext_front", "m", "front module extension, 0 retracted"),
    Signal("ext_rear", "m", "rear module extension, 0 retracted"),
    Signal("ext_front_rate", "m/s", "front module extension speed"),
    Signal("ext_rear_rate", "m/s", "rear module extension speed"),
    *_wheels("wheel_speed", "rad/s", "wheel angular speed relative to its module, > 0 rolls forward"),
    # beyond the paper
    Signal("gyro_yaw_rate", "rad/s", "yaw-rate gyro on the middle module: angular speed about the module's "
                                     "own vertical axis, > 0 turns left; [sensors] gyro_noise_std, gyro_bias"),
)

COMMANDS: tuple[Signal, ...] = (
    *_wheels("wheel_torque", "N.m", "wheel motor torque, > 0 drives forward"),
    Signal("force_ext_front", "N", "front extension drive force, > 0 extends"),
    Signal("force_ext_rear", "N", "rear extension drive force, > 0 extends"),
    Signal("torque_bend", "N.m", "bend drive torque, > 0 lifts the front module"),
)

GROUND_TRUTH: tuple[Signal, ...] = (
    Signal("x", "m", "middle axle x (world)"),
    Signal("y", "m", "middle axle y (world), > 0 to the left of the start"),
    Signal("z", "m", "middle axle z (world)"),
    Signal("pitch", "rad", "middle module pitch, nose up > 0"),
    Signal("roll", "rad", "middle module roll, right side down > 0"),
    Signal("yaw", "rad", "middle module heading about +z from +x, > 0 turned left (not wrapped)"),
    Signal("x_front", "m", "front axle x (world)"),
    Signal("x_rear", "m", "rear axle x (world)"),
    *_wheels("fn", "N", "normal contact force between wheel and terrain"),
)

DIAGNOSTICS: tuple[Signal, ...] = (
    Signal("mode", "1", "movement mode: 0 nominal, 1 step climb, 2 step descent, 3 ditch crossing, 4 emergency stop", "Integer"),
    Signal("stage", "1", "stage within the mode", "Integer"),
    Signal("H_1", "m", "obstacle height predicted from rangefinder 1, formula (1)"),
    Signal("H_2", "m", "obstacle height predicted from rangefinder 2, formula (1)"),
    Signal("H_3", "m", "ground height predicted from rangefinder 3, formula (1)"),
    Signal("L_1", "m", "distance to the obstacle predicted from rangefinder 1, formula (2)"),
    Signal("L_2", "m", "distance to the obstacle predicted from rangefinder 2, formula (2)"),
    Signal("L_3", "m", "distance to the ground point predicted from rangefinder 3, formula (2)"),
)

MODES: tuple[str, ...] = ("nominal", "step_climb", "step_descent", "ditch_crossing", "emergency_stop")


def mode_name(mode: float) -> str:
    """The name of a `mode` signal's value (as a trajectory holds it, maybe a float)."""
    index = int(mode)
    return MODES[index] if 0 <= index < len(MODES) else f"mode_{index}"

PLANT_INPUTS = COMMANDS
PLANT_OUTPUTS = SENSORS + GROUND_TRUTH
CONTROLLER_INPUTS = SENSORS
CONTROLLER_OUTPUTS = COMMANDS + DIAGNOSTICS

SENSOR_NAMES = tuple(s.name for s in SENSORS)
COMMAND_NAMES = tuple(s.name for s in COMMANDS)
GROUND_TRUTH_NAMES = tuple(s.name for s in GROUND_TRUTH)
DIAGNOSTIC_NAMES = tuple(s.name for s in DIAGNOSTICS)
ALL_SIGNALS = {s.name: s for s in SENSORS + COMMANDS + GROUND_TRUTH + DIAGNOSTICS}
