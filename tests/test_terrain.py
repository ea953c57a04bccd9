"""The terrain queries visit only the segments near the query: they must agree with a scan of
every segment (written here with numpy, as plain formulas) on a course with hundreds of them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from plant.terrain import Profile

RADIUS, STIFFNESS, DAMPING = 0.2, 1e5, 4e3


def rough_course():
    """Bumps every 5 cm, with a ditch and a step (vertical walls) among them."""
    rng = np.random.default_rng(3)
    xs = np.arange(-5.0, 20.0, 0.05)
    zs = 0.02 * rng.standard_normal(len(xs))
    zs[xs > 6.0] += 0.3  # a step up at x = 6
    points = np.stack([xs, zs], axis=1)
    wall_x = 3.0
    ditch = [[wall_x, 0.0], [wall_x, -0.4], [wall_x + 0.5, -0.4], [wall_x + 0.5, 0.0]]
    keep = (points[:, 0] < wall_x) | (points[:, 0] > wall_x + 0.5)
    points = np.concatenate([points[keep & (points[:, 0] < wall_x)], ditch, points[keep & (points[:, 0] > wall_x)]])
    step = np.flatnonzero(points[:, 0] > 6.0)[0]
    return np.insert(points, step, [points[step, 0], points[step - 1, 1]], axis=0)


def every_segment(profile):
    start, delta = profile[:-1], np.diff(profile, axis=0)
    return start, delta, np.einsum("ij,ij->i", delta, delta)


def closest(profile, points):
    start, delta, length_sq = every_segment(profile)
    rel_x = points[:, 0, None] - start[:, 0]
    rel_z = points[:, 1, None] - start[:, 1]
    s = np.clip((rel_x * delta[:, 0] + rel_z * delta[:, 1]) / length_sq, 0.0, 1.0)
    return s, rel_x - s * delta[:, 0], rel_z - s * delta[:, 1]


def scanned_ray_casts(profile, origins, directions, max_range):
    start, delta, _ = every_segment(profile)
    dx, dz = directions[:, 0, None], directions[:, 1, None]
    denom = dx * delta[:, 1] - dz * delta[:, 0]
    crossing = np.abs(denom) > 1e-14
    denom = np.where(crossing, denom, 1.0)
    rel_x, rel_z = start[:, 0] - origins[:, 0, None], start[:, 1] - origins[:, 1, None]
    t = (rel_x * delta[:, 1] - rel_z * delta[:, 0]) / denom
    s = (rel_x * dz - rel_z * dx) / denom
    hit = crossing & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.minimum(np.where(hit, t, np.inf).min(axis=1), max_range)


def scanned_normal_forces(profile, centres, velocities):
    s, offset_x, offset_z = closest(profile, centres)
    distance = np.hypot(offset_x, offset_z)
    touching = distance < RADIUS
    touching[:, 1:] &= ~(touching[:, :-1] & (s[:, 1:] == 0.0) & (s[:, :-1] == 1.0))
    rate = -(offset_x * velocities[:, 0, None] + offset_z * velocities[:, 1, None]) / np.maximum(distance, 1e-12)
    force = np.maximum(STIFFNESS * (RADIUS - distance) + DAMPING * rate, 0.0)
    return np.where(touching, force, 0.0).sum(axis=1)


@pytest.fixture(scope="module")
def course():
    points = rough_course()
    return points, Profile(points)


def test_ray_casts_find_the_first_crossing_in_either_direction(course):
    points, profile = course
    rng = np.random.default_rng(1)
    origins = np.stack([rng.uniform(-6.0, 21.0, 400), rng.uniform(-0.3, 1.0, 400)], axis=1)
    angles = rng.uniform(-math.pi, math.pi, 400)  # backwards, upwards and straight down too
    angles[:20] = -math.pi / 2
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    expected = scanned_ray_casts(points, origins, directions, 4.0)
    found = [profile.ray_cast(*origin, *direction, 4.0) for origin, direction in zip(origins, directions)]
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-12)
    assert 0.1 < np.mean(expected < 4.0) < 0.9  # both hits and misses were tried
    # straight down from 1 m above a bump: the range is the height above it
    x = points[100, 0]
    assert profile.ray_cast(x, points[100, 1] + 1.0, 0.0, -1.0, 4.0) == pytest.approx(1.0, abs=1e-12)


def test_distance_is_to_the_nearest_segment_anywhere(course):
    points, profile = course
    rng = np.random.default_rng(2)
    # groups of five points on a short line, as a module's body spheres lie, some above the ditch
    centres = np.stack([rng.uniform(-6.0, 21.0, 200), rng.uniform(-0.35, 1.5, 200)], axis=1)
    centres[:30, 0] = rng.uniform(3.0, 3.5, 30)
    along = np.linspace(-0.19, 0.19, 5)
    for centre, angle in zip(centres, rng.uniform(-1.0, 1.0, 200)):
        group = centre + along[:, None] * [math.cos(angle), math.sin(angle)]
        _, offset_x, offset_z = closest(points, group)
        expected = math.sqrt(float(np.min(offset_x * offset_x + offset_z * offset_z)))
        assert profile.distance([tuple(p) for p in group.tolist()]) == pytest.approx(expected, rel=0, abs=1e-15)


def test_normal_forces_count_every_overlapped_segment_once(course):
    points, profile = course
    rng = np.random.default_rng(4)
    x = rng.uniform(-6.0, 21.0, 600)
    x[:60] = rng.uniform(2.8, 3.7, 60)  # at the ditch's edges and walls
    ground = np.interp(x, points[:, 0], points[:, 1])
    centres = np.stack([x, ground + rng.uniform(0.1, 0.25, 600)], axis=1)
    velocities = rng.uniform(-1.0, 1.0, (600, 2))
    expected = scanned_normal_forces(points, centres, velocities)
    found = profile.normal_forces(centres.tolist(), velocities.tolist(), RADIUS, STIFFNESS, DAMPING)
    np.testing.assert_allclose(found, expected, rtol=1e-14, atol=1e-9)
    assert np.count_nonzero(expected) > 100
    # at rest on level ground, sunk 1 mm: the spring force alone
    level = Profile(np.array([[-5.0, 0.0], [5.0, 0.0]]))
    assert level.normal_forces([(0.0, RADIUS - 1e-3)], [(0.0, 0.0)], RADIUS, STIFFNESS, DAMPING) == [
        pytest.approx(STIFFNESS * 1e-3, rel=1e-9)]


def test_a_profile_running_backwards_is_refused():
    with pytest.raises(ValueError, match="never decrease"):
        Profile(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.1]]))


def test_smooth_contacts_tell_a_plain_segment_from_edges_corners_and_free_air():
    step = Profile(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.3], [4.0, 0.3]]))
    reach = 0.22
    on_flat, near_wall, near_corner, high, on_top = step.smooth_contacts(
        [(1.0, 0.199), (1.85, 0.199), (2.1, 0.45), (1.0, 0.5), (3.0, 0.45)], reach)
    assert on_flat == pytest.approx((1.0, 0.0, 0.0, 0.199))  # direction along +x, offset straight up
    assert near_wall is False  # the floor and the wall are both within reach
    assert near_corner is False  # the top and the upper end of the wall are both within reach
    assert high is None
    assert on_top == pytest.approx((1.0, 0.0, 0.0, 0.15))
    slope = Profile(np.array([[0.0, 0.0], [4.0, 3.0]]))
    (along_slope,) = slope.smooth_contacts([(2.0 - 0.6 * 0.2, 1.5 + 0.8 * 0.2)], reach)
    assert along_slope == pytest.approx((0.8, 0.6, -0.12, 0.16))


def test_max_height_is_the_highest_point_over_the_span(course):
    points, profile = course
    rng = np.random.default_rng(3)
    xs = np.linspace(points[0, 0], points[-1, 0], 200001)
    heights = np.interp(xs, points[:, 0], points[:, 1])  # a wall's upper end: its vertex, below
    for low in rng.uniform(points[0, 0] - 1.0, points[-1, 0], 50):
        high = low + rng.uniform(0.0, 2.0)
        inside = (xs >= low) & (xs <= high)
        vertices = points[(points[:, 0] >= low) & (points[:, 0] <= high), 1]
        expected = max([*heights[inside], *vertices], default=-math.inf)
        assert profile.max_height(low, high) == pytest.approx(expected, abs=1e-4)


def test_height_at_is_numpys_interp_bit_for_bit(course):
    points, profile = course
    rng = np.random.default_rng(5)
    xs = points[:, 0]
    # anywhere, exactly at the vertices (walls: two points at one x), a bit either side, beyond the ends
    queries = np.concatenate([rng.uniform(-6.0, 21.0, 20000), xs, np.nextafter(xs, np.inf), np.nextafter(xs, -np.inf),
                              [-np.inf, np.inf]])
    expected = np.interp(queries, xs, points[:, 1])
    assert [profile.height_at(x) for x in queries.tolist()] == expected.tolist()
