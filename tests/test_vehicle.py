"""The static tipping angle from the vehicle's geometry and masses."""
from __future__ import annotations

import math

import numpy as np
import pytest

from interface.vehicle import ROLL_LEVER_RESERVE, load_vehicle, roll_guard, tipping_pitch, tipping_roll

VEHICLE = load_vehicle()["vehicle"]


def centre_of_mass_and_contacts(bend, ext_front, ext_rear, pitch):
    """World x-z of the centre of mass (the modules and wheels as point masses at their axles)
    and of the rear and front wheel contacts, the middle module pitched by `pitch` (nose up > 0)
    on a slope of that angle."""
    s, r, m = VEHICLE["axle_spacing"], VEHICLE["wheel_radius"], VEHICLE["module_mass"] + 2 * VEHICLE["wheel_mass"]
    axles = np.array([[(s + ext_front) * math.cos(bend), (s + ext_front) * math.sin(bend)], [0, 0], [-(s + ext_rear), 0]])
    rotation = np.array([[math.cos(pitch), -math.sin(pitch)], [math.sin(pitch), math.cos(pitch)]])
    world = axles @ rotation.T
    down = rotation @ [0.0, -r]  # from an axle to its wheel's contact, normal to the slope
    com = (m * world).sum(axis=0) / (3 * m)
    return com, world[2] + down, world[0] + down


@pytest.mark.parametrize("bend_deg, ext_front, ext_rear", [(0, 0, 0), (0, 0.2, 0.2), (50, 0.1, 0.2), (90, 0.2, 0),
                                                           (-41, 0.2, 0.2)])
def test_at_the_tipping_angle_the_centre_of_mass_stands_over_the_last_wheel(bend_deg, ext_front, ext_rear):
    bend = math.radians(bend_deg)
    nose_up, nose_down = tipping_pitch(VEHICLE, bend, ext_front, ext_rear)
    com, rear, _ = centre_of_mass_and_contacts(bend, ext_front, ext_rear, nose_up)
    assert com[0] == pytest.approx(rear[0], abs=1e-12)
    com, _, front = centre_of_mass_and_contacts(bend, ext_front, ext_rear, -nose_down)
    assert com[0] == pytest.approx(front[0], abs=1e-12)
    # a degree short of it the centre of mass is still inside the support, a degree past it outside
    com, rear, _ = centre_of_mass_and_contacts(bend, ext_front, ext_rear, nose_up - math.radians(1))
    assert com[0] > rear[0]
    com, rear, _ = centre_of_mass_and_contacts(bend, ext_front, ext_rear, nose_up + math.radians(1))
    assert com[0] < rear[0]


def test_the_nominal_vehicle_tips_where_the_middle_axle_passes_over_the_rear_contact():
    nose_up, nose_down = tipping_pitch(VEHICLE)
    expected = math.atan2(VEHICLE["axle_spacing"], VEHICLE["wheel_radius"])  # 71.6 deg
    assert nose_up == pytest.approx(expected) and nose_down == pytest.approx(expected)


def test_a_raised_front_tips_sooner_and_an_extended_rear_later():
    nominal = tipping_pitch(VEHICLE)[0]
    raised = tipping_pitch(VEHICLE, math.radians(90), 0.2, 0.0)[0]
    counterweight = tipping_pitch(VEHICLE, math.radians(90), 0.2, 0.2)[0]
    assert raised < counterweight < nominal
    assert math.degrees(raised) == pytest.approx(40.6, abs=0.1)


@pytest.mark.parametrize("bend_deg, ext_front, ext_rear", [(0, 0, 0), (50, 0.1, 0.2), (90, 0.2, 0), (-41, 0.2, 0.2)])
def test_at_the_tipping_roll_the_centre_of_mass_stands_over_the_downhill_wheels(bend_deg, ext_front, ext_rear):
    # the vehicle's cross-section rolled by the angle: the contact half the track to the side and
    # a wheel radius below the axles, the centre of mass (masses at the axles) on the middle plane
    bend, r, half_track = math.radians(bend_deg), VEHICLE["wheel_radius"], VEHICLE["track"] / 2
    com_height = (VEHICLE["axle_spacing"] + ext_front) * math.sin(bend) / 3   # above the axles, normal to the module
    roll = tipping_roll(VEHICLE, bend, ext_front, ext_rear)

    def lateral(point, angle):  # y in the world of a point (y, z) of the cross-section rolled by angle
        return point[0] * math.cos(angle) - point[1] * math.sin(angle)
    com, contact = (0.0, com_height), (-half_track, -r)
    assert lateral(com, roll) == pytest.approx(lateral(contact, roll), abs=1e-12)
    assert lateral(com, roll - math.radians(1)) > lateral(contact, roll - math.radians(1))
    assert lateral(com, roll + math.radians(1)) < lateral(contact, roll + math.radians(1))
    if bend_deg == 0:
        assert math.degrees(roll) == pytest.approx(56.3, abs=0.05)
    # the guard: the centre of mass's lever about the downhill contact line at ROLL_LEVER_RESERVE of its level value
    guard = roll_guard(VEHICLE, bend, ext_front, ext_rear)
    assert lateral(com, guard) - lateral(contact, guard) == pytest.approx(ROLL_LEVER_RESERVE * half_track, abs=1e-12)
    assert 0.0 < guard < roll
