"""The terrain in 3D (interface/relief.py, plant/surface.py): the mesh is the height field
exactly, the rangefinder ray casts hit it where geometry says, the wheel normal forces follow
the penalty law, and the 2D profile's queries agree with the mesh where both apply."""
from __future__ import annotations

import math

import numpy as np
import pytest

from interface.relief import Band, Heightmap, Relief
from interface.scenario import scenario_from_dict
from plant.surface import Surface, mesh_from_relief
from plant.terrain import Profile

RANGE_MAX = 4.0


def scenario_relief(terrain: dict, goal_x: float = 4.0) -> Relief:
    data = {"name": "relief", "end_time": 5.0, "goal_x": goal_x, "terrain": {"friction": 0.5, **terrain}}
    return scenario_from_dict(data).relief


def surface_of(relief: Relief) -> Surface:
    return Surface(*mesh_from_relief(relief))


def cast(surface: Surface, origin, direction) -> float:
    return surface.ray_casts([origin], [direction], RANGE_MAX)[0]


def unit(*components) -> np.ndarray:
    vector = np.array(components, dtype=float)
    return vector / np.linalg.norm(vector)


@pytest.mark.parametrize("angle_deg", [-20.0, -7.5, 10.0, 20.0])
def test_ray_casts_hit_a_cross_slope_where_the_plane_is(angle_deg):
    relief = scenario_relief({"cross_slope_deg": angle_deg, "obstacles": []})
    surface = surface_of(relief)
    slope = math.tan(math.radians(angle_deg))
    rng = np.random.default_rng(1)
    for _ in range(50):
        origin = np.array([rng.uniform(-2, 6), rng.uniform(-1, 1), rng.uniform(0.1, 1.0)])
        origin[2] += origin[1] * slope
        direction = unit(rng.uniform(-1, 1), rng.uniform(-1, 1), -rng.uniform(0.3, 1))
        # origin + t d on z = y tan A
        expected = (origin[2] - origin[1] * slope) / (direction[1] * slope - direction[2])
        reached = origin + min(expected, RANGE_MAX) * direction
        if abs(reached[1]) > relief.half_width or not relief.x_range[0] < reached[0] < relief.x_range[1]:
            continue  # beyond the terrain's side or end
        got = cast(surface, origin, direction)
        assert got == pytest.approx(min(expected, RANGE_MAX), abs=1e-12)


@pytest.mark.parametrize("angle_deg", [20.0, 30.0, -30.0, 45.0])
def test_ray_casts_hit_an_angled_step_on_its_wall_and_its_top(angle_deg):
    x_edge, height = 3.0, 0.3
    relief = scenario_relief({"obstacles": [{"type": "step", "x": x_edge, "height": height, "angle_deg": angle_deg}]})
    surface = surface_of(relief)
    tan = math.tan(math.radians(angle_deg))
    for y in (-1.0, -0.3, 0.0, 0.4, 1.2):
        wall_x = x_edge - y * tan  # > 0: the left end of the edge is nearer
        # a level beam towards +x, below the top: the wall
        origin = np.array([1.0, y, 0.15])
        assert cast(surface, origin, unit(1, 0, 0)) == pytest.approx(wall_x - 1.0, abs=1e-12)
        # a beam at 30 deg down, turned 20 deg to the left: the wall, where its line crosses the beam's
        direction = unit(math.cos(math.radians(20)), math.sin(math.radians(20)), -math.tan(math.radians(30)))
        origin = np.array([wall_x - 0.5, y, 0.25])
        # origin + t d on x + y tan B = x_edge
        t_wall = (x_edge - origin[0] - origin[1] * tan) / (direction[0] + direction[1] * tan)
        t_floor = origin[2] / -direction[2]
        assert cast(surface, origin, direction) == pytest.approx(min(t_wall, t_floor), abs=1e-12)
        # straight down onto the top, just past the edge
        origin = np.array([wall_x + 0.01, y, 1.0])
        assert cast(surface, origin, unit(0, 0, -1)) == pytest.approx(1.0 - height, abs=1e-12)


def test_an_angled_ditch_and_a_ramp_with_a_cross_slope_are_the_height_field_exactly():
    relief = scenario_relief({"cross_slope_deg": 8.0, "obstacles": [
        {"type": "ramp", "x": 2.0, "length": 1.0, "rise": 0.2, "angle_deg": -15.0},
        {"type": "ditch", "x": 4.0, "width": 0.6, "depth": 0.4, "angle_deg": 25.0}]}, goal_x=6.0)
    surface = surface_of(relief)
    rng = np.random.default_rng(2)
    xs, ys = rng.uniform(-3.5, 9.5, 400), rng.uniform(-1.9, 1.9, 400)
    for x, y in zip(xs, ys):
        z = float(relief.height(x, y))
        assert 1.0 + z - cast(surface, [x, y, 1.0 + z], [0, 0, -1]) == pytest.approx(z, abs=1e-12)
    # the walls are vertical: a point just above the ditch's floor, beside its near wall
    points, triangles = mesh_from_relief(relief)
    a, b, c = (points[triangles[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    walls = np.abs(normals[:, 2]) < 1e-12 * np.linalg.norm(normals, axis=1)
    assert walls.sum() >= 4
    # every face points up, every wall towards its lower side
    assert np.all(normals[~walls, 2] > 0)


def test_a_heightmap_adds_its_triangles_inside_the_map_and_nothing_outside():
    rng = np.random.default_rng(4)
    heights = rng.uniform(-0.05, 0.05, (9, 13))
    heightmap = Heightmap(heights=heights, spacing=0.1, origin=(2.0, -0.4))
    relief = Relief(bands=(Band(0.0, np.array([[-4.0, 0.0], [8.0, 0.0]])),), cross_slope=math.tan(math.radians(5)),
                    heightmap=heightmap, x_range=(-4.0, 8.0))
    surface = surface_of(relief)
    # at the grid nodes the map's own values (on its border the higher side of the wall that
    # closes it), between them the two triangles' planes
    for j in range(9):
        for i in range(13):
            x, y = 2.0 + 0.1 * i, -0.4 + 0.1 * j
            border = i in (0, 12) or j in (0, 8)
            expected = (max(heights[j, i], 0.0) if border else heights[j, i]) + y * relief.cross_slope
            assert 2.0 - cast(surface, [x, y, 2.0], [0, 0, -1]) == pytest.approx(expected, abs=1e-12)
    x, y = 2.0 + 0.1 * (4 + 0.7), -0.4 + 0.1 * (2 + 0.2)  # below the diagonal of cell (4, 2)
    z00, z10, z11 = heights[2, 4], heights[2, 5], heights[3, 5]
    expected = z00 + 0.7 * (z10 - z00) + 0.2 * (z11 - z10) + y * relief.cross_slope
    assert 2.0 - cast(surface, [x, y, 2.0], [0, 0, -1]) == pytest.approx(expected, abs=1e-12)
    # where the map's border stands above the ground around it, a wall closes the gap
    j = next(j for j in range(8) if min(heights[j, 0], heights[j + 1, 0]) > 0.005)
    y = -0.4 + 0.1 * (j + 0.5)
    assert cast(surface, [1.5, y, y * relief.cross_slope + 0.004], [1, 0, 0]) == pytest.approx(0.5)
    for x, y in [(1.5, 0.0), (3.5, 0.3), (2.5, 1.0), (2.5, -1.0)]:
        assert 2.0 - cast(surface, [x, y, 2.0], [0, 0, -1]) == pytest.approx(y * relief.cross_slope,
                                                                                              abs=1e-12)


def test_the_mesh_of_an_extruded_profile_answers_as_the_profile():
    """The 3D queries against the 2D ones, on a relief that is only the extruded profile
    (steps, a ditch, a ramp): ray casts in a vertical plane, circle normal forces on a face."""
    profile = np.array([[-4.0, 0.0], [2.0, 0.0], [2.0, 0.25], [3.0, 0.25], [3.0, -0.3], [3.5, -0.3], [3.5, 0.25],
                        [4.5, 0.45], [9.0, 0.45]])
    relief = Relief(bands=(Band(0.0, profile),), cross_slope=0.0, heightmap=None, x_range=(-4.0, 9.0))
    surface, flat = surface_of(relief), Profile(profile)
    rng = np.random.default_rng(5)
    for _ in range(300):
        x, z, y = rng.uniform(-1, 8), rng.uniform(0.3, 1.2), rng.uniform(-1.5, 1.5)
        angle = rng.uniform(-math.pi, 0.0)
        dx, dz = math.cos(angle), math.sin(angle)
        assert cast(surface, [x, y, z], [dx, 0.0, dz]) == pytest.approx(
            flat.ray_cast(x, z, dx, dz, RANGE_MAX), abs=1e-12)
    # a wheel sunk 1 mm into level ground, moving down at 1 cm/s
    radius, stiffness, damping = 0.2, 1e5, 4e3
    centres = [[0.5, 0.3, radius - 1e-3], [2.5, -0.3, 0.25 + radius - 2e-3]]
    velocities = [[0.3, 0.0, -0.01], [0.0, 0.0, 0.0]]
    forces = surface.normal_forces(centres, velocities, radius, stiffness, damping)
    assert forces == pytest.approx([stiffness * 1e-3 + damping * 0.01, stiffness * 2e-3], rel=1e-9)
    # against a step corner the force is the distance to the corner's line
    corner = [2.0 - 0.1, 0.0, 0.25 + 0.1]
    depth = radius - math.hypot(0.1, 0.1)
    assert surface.normal_forces([corner], [[0, 0, 0]], radius, stiffness, 0.0) == pytest.approx([stiffness * depth])
    assert surface.distances([[0.0, 0.0, 1.0], [2.2, 0.0, 0.4], [1.9, 0.0, 0.3]], reach=0.5) == pytest.approx(
        [0.5, 0.15, math.hypot(0.1, 0.05)])
