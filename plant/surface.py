"""The terrain in 3D (interface/relief.py) as a triangle mesh, and the exact queries the plant
makes against that mesh: rangefinder ray casts, the wheels' penalty normal forces, the bodies'
clearances. (An extruded terrain without a cross slope, angled obstacles or a heightmap keeps
plant/terrain.py's 2D mesh and queries.)

The mesh: the plan of the terrain is cut into convex pieces by every line along which a part of
the relief has a kink or a jump (a band's breakpoints at its angle, the heightmap's grid and
diagonals); each piece is a plane, triangulated as a fan; where the two sides of a piece's edge
differ in height, a vertical wall closes the gap. Normals point out of the ground.
"""
from __future__ import annotations

import math

import numpy as np

from interface.relief import Relief

# Heights closer than this [m] are one (no wall between them).
WALL_MIN = 1e-9
# How far across an edge its other side is probed [m] (far below any piece's size).
PROBE = 1e-7


def _split(polygon: np.ndarray, normal: tuple[float, float], offset: float) -> list[np.ndarray]:
    """A convex polygon (k, 2), counter-clockwise, cut by the line normal . p = offset."""
    side = polygon @ np.asarray(normal) - offset
    scale = 1e-12 * max(1.0, abs(offset))
    if side.min() >= -scale or side.max() <= scale:
        return [polygon]
    parts: tuple[list, list] = ([], [])
    count = len(polygon)
    for k in range(count):
        p, q = polygon[k], polygon[(k + 1) % count]
        sp, sq = side[k], side[(k + 1) % count]
        if sp >= -scale:
            parts[0].append(p)
        if sp <= scale:
            parts[1].append(p)
        if (sp > scale and sq < -scale) or (sp < -scale and sq > scale):
            crossing = p + (q - p) * (sp / (sp - sq))
            parts[0].append(crossing)
            parts[1].append(crossing)
    return [np.array(part) for part in parts if len(part) >= 3]


def _base_pieces(relief: Relief) -> list[np.ndarray]:
    """The plan as rectangles around the heightmap and the heightmap's cell triangles."""
    x_low, x_high = relief.x_range
    y_low, y_high = -relief.half_width, relief.half_width
    heightmap = relief.heightmap
    if heightmap is None:
        return [np.array([[x_low, y_low], [x_high, y_low], [x_high, y_high], [x_low, y_high]])]
    mx_low, mx_high, my_low, my_high = heightmap.extent
    mx_low, mx_high = max(mx_low, x_low), min(mx_high, x_high)
    pieces = []

    def rectangle(a, b, c, d):
        if b > a and d > c:
            pieces.append(np.array([[a, c], [b, c], [b, d], [a, d]]))

    rectangle(x_low, mx_low, y_low, y_high)
    rectangle(mx_high, x_high, y_low, y_high)
    rectangle(mx_low, mx_high, y_low, my_low)
    rectangle(mx_low, mx_high, my_high, y_high)
    s, (x0, y0) = heightmap.spacing, heightmap.origin
    rows, columns = heightmap.heights.shape
    for j in range(rows - 1):
        for i in range(columns - 1):
            a, b = x0 + i * s, x0 + (i + 1) * s
            if a < mx_low - 1e-12 or b > mx_high + 1e-12:
                continue
            c, d = y0 + j * s, y0 + (j + 1) * s
            pieces.append(np.array([[a, c], [b, c], [b, d]]))  # below the diagonal
            pieces.append(np.array([[a, c], [b, d], [a, d]]))
    return pieces


def _cut_lines(relief: Relief) -> list[tuple[tuple[float, float], float]]:
    """Every line (normal, offset) along which a band has a kink or a jump."""
    lines = []
    for band in relief.bands:
        length = math.hypot(1.0, band.tan_angle)
        for u in np.unique(band.points[:, 0]).tolist():
            lines.append(((1.0 / length, band.tan_angle / length), u / length))
    return lines


def _pieces(relief: Relief) -> list[np.ndarray]:
    pieces = _base_pieces(relief)
    boxes = np.array([[p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()] for p in pieces])
    for normal, offset in _cut_lines(relief):
        # the line's x over the pieces' y range: cut only the pieces whose box it may cross
        nx, ny = normal
        x_at_low = (offset - ny * boxes[:, 2]) / nx
        x_at_high = (offset - ny * boxes[:, 3]) / nx
        near = np.flatnonzero((np.minimum(x_at_low, x_at_high) <= boxes[:, 1] + 1e-9)
                              & (np.maximum(x_at_low, x_at_high) >= boxes[:, 0] - 1e-9))
        if len(near) == 0:
            continue
        kept = np.ones(len(pieces), dtype=bool)
        added = []
        for index in near.tolist():
            parts = _split(pieces[index], normal, offset)
            if len(parts) > 1:
                kept[index] = False
                added += parts
        if added:
            pieces = [p for p, keep in zip(pieces, kept) if keep] + added
            boxes = np.concatenate([boxes[kept], [[p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()]
                                                  for p in added]])
    return pieces


def mesh_from_relief(relief: Relief) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 3) and triangles (m, 3) of the relief's surface and its walls."""
    x_low, x_high = relief.x_range
    y_low, y_high = -relief.half_width, relief.half_width
    points, triangles = [], []

    def add(corners, out):
        """A convex planar polygon (k, 3) as a fan, each triangle's normal along out."""
        base = len(points)
        points.extend(corners)
        for k in range(1, len(corners) - 1):
            a, b, c = corners[0], corners[k], corners[k + 1]
            if np.dot(np.cross(b - a, c - a), out) >= 0:
                triangles.append([base, base + k, base + k + 1])
            else:
                triangles.append([base, base + k + 1, base + k])

    for piece in _pieces(relief):
        centre = piece.mean(axis=0)
        a, b, c = relief.plane(*centre)
        z = a + b * piece[:, 0] + c * piece[:, 1]
        add(np.column_stack([piece, z]), np.array([-b, -c, 1.0]))
        for k in range(len(piece)):
            p, q = piece[k], piece[(k + 1) % len(piece)]
            edge = q - p
            length = math.hypot(*edge)
            if length == 0.0:
                continue
            outward = np.array([edge[1], -edge[0]]) / length  # counter-clockwise pieces
            probe = (p + q) / 2 + PROBE * outward
            if not (x_low < probe[0] < x_high and y_low < probe[1] < y_high):
                continue
            oa, ob, oc = relief.plane(*probe)
            zp, zq = a + b * p[0] + c * p[1], a + b * q[0] + c * q[1]
            top_p, top_q = oa + ob * p[0] + oc * p[1], oa + ob * q[0] + oc * q[1]
            # the lower side closes the gap up to the higher one, facing itself (-outward)
            if top_p > zp + WALL_MIN or top_q > zq + WALL_MIN:
                add(np.array([[*p, zp], [*q, zq], [*q, max(top_q, zq)], [*p, max(top_p, zp)]]),
                    np.array([-outward[0], -outward[1], 0.0]))
    points_array = np.array(points, dtype=float)
    triangles_array = np.array(triangles, dtype=np.int64)
    # drop degenerate triangles (a wall's corner where the gap closes)
    a, b, c = (points_array[triangles_array[:, k]] for k in range(3))
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    return points_array, triangles_array[area > 1e-14]


def _closest_points(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point on each triangle (a, b, c: (m, 3)) to the point p (m, 3) and whether it
    lies inside the triangle's face (not on an edge or a corner); Ericson's regions, vectorised."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v_face, w_face = vb * denom, vc * denom
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    result = a + ab * v_face[:, None] + ac * w_face[:, None]
    face = np.ones(len(p), dtype=bool)
    # the regions, from the last to the first so that the first that holds wins
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + (c - b) * t_bc[:, None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[:, None]),
        ((d6 >= 0) & (d5 <= d6), c),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[:, None]),
        ((d3 >= 0) & (d4 <= d3), b),
        ((d1 <= 0) & (d2 <= 0), a),
    ]
    for mask, point in regions:
        result = np.where(mask[:, None], point, result)
        face &= ~mask
    return result, face


class Surface:
    """The mesh, with each triangle's box in the plan for finding those near a query."""

    def __init__(self, points: np.ndarray, triangles: np.ndarray):
        self.points, self.triangles = points, triangles
        self.a, self.b, self.c = (points[triangles[:, k]] for k in range(3))
        corners = np.stack([self.a, self.b, self.c])
        self._low, self._high = corners.min(axis=0)[:, :2].T.copy(), corners.max(axis=0)[:, :2].T.copy()
        self.z_range = (float(corners[:, :, 2].min()), float(corners[:, :, 2].max()))

    def near(self, low, high) -> np.ndarray:
        """Indices of the triangles whose plan box overlaps the box from low to high (x, y)."""
        return np.flatnonzero((self._low[0] <= high[0]) & (self._high[0] >= low[0])
                              & (self._low[1] <= high[1]) & (self._high[1] >= low[1]))

    def ray_casts(self, origins, directions, max_range: float) -> list:
        """Distance along each unit direction from its origin to the first triangle it
        crosses, or max_range."""
        origins, directions = np.asarray(origins, dtype=float), np.asarray(directions, dtype=float)
        ends = origins + max_range * directions
        index = self.near(np.minimum(origins, ends).min(axis=0), np.maximum(origins, ends).max(axis=0))
        if len(index) == 0:
            return [max_range] * len(origins)
        rays, count = len(origins), len(index)
        # every ray against every triangle near any of them (Moeller-Trumbore)
        a = np.tile(self.a[index], (rays, 1))
        e1, e2 = np.tile(self.b[index], (rays, 1)) - a, np.tile(self.c[index], (rays, 1)) - a
        origin, direction = np.repeat(origins, count, axis=0), np.repeat(directions, count, axis=0)
        h = np.cross(direction, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-14
        inverse = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = origin - a
        u = inverse * np.einsum("ij,ij->i", s, h)
        qv = np.cross(s, e1)
        v = inverse * np.einsum("ij,ij->i", direction, qv)
        t = inverse * np.einsum("ij,ij->i", e2, qv)
        hit = ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t >= 0.0) & (t < max_range)
        return np.where(hit, t, max_range).reshape(rays, count).min(axis=1).tolist()

    def _closest(self, centres: np.ndarray, reach: float) -> tuple[np.ndarray, ...]:
        """For every centre and every triangle within reach of any centre (flattened, centre
        by centre): which centre, the closest point, its distance and whether it lies inside
        the triangle's face."""
        index = self.near(centres[:, :2].min(axis=0) - reach, centres[:, :2].max(axis=0) + reach)
        count = len(index)
        which = np.repeat(np.arange(len(centres)), count)
        points = np.repeat(centres, count, axis=0)
        closest, face = _closest_points(points, np.tile(self.a[index], (len(centres), 1)),
                                        np.tile(self.b[index], (len(centres), 1)),
                                        np.tile(self.c[index], (len(centres), 1)))
        offset = points - closest
        return which, closest, offset, np.sqrt(np.einsum("ij,ij->i", offset, offset)), face

    def normal_forces(self, centres: list, velocities: list, radius: float, stiffness: float,
                      damping: float) -> list:
        """Normal force on each sphere (centres and velocities [x, y, z]): stiffness * depth +
        damping * depth rate, never pulling, per triangle it overlaps; a contact on an edge or
        a corner counts once, and not at all where the sphere also touches a face (the
        contact points GeneralContact keeps on a closed mesh)."""
        centres, velocities = np.asarray(centres, dtype=float), np.asarray(velocities, dtype=float)
        which, closest, offset, distance, face = self._closest(centres, radius)
        touching = distance < radius
        forces = []
        for sphere in range(len(centres)):
            mine = touching & (which == sphere)
            if not mine.any():
                forces.append(0.0)
                continue
            faces = mine & face
            if faces.any():
                chosen = np.flatnonzero(faces)
            else:  # edges and corners only: each contact point once
                candidates = np.flatnonzero(mine)
                _, first = np.unique(np.round(closest[candidates], 9), axis=0, return_index=True)
                chosen = candidates[first]
            depth_rate = -(offset[chosen] @ velocities[sphere]) / np.maximum(distance[chosen], 1e-12)
            force = stiffness * (radius - distance[chosen]) + damping * depth_rate
            forces.append(float(force[force > 0.0].sum()))
        return forces

    def smooth_contacts(self, centres: list, reach: float) -> list:
        """What each sphere centre [x, y, z] has within reach: None for nothing; False for more
        than one triangle, or a closest point on an edge or a corner of the one; else that
        triangle's unit normal and the offset from its closest point to the centre (as
        plant/terrain.py's Profile.smooth_contacts in the vertical plane)."""
        centres = np.asarray(centres, dtype=float)
        which, _, offset, distance, face = self._closest(centres, reach)
        within = distance < reach
        index = self.near(centres[:, :2].min(axis=0) - reach, centres[:, :2].max(axis=0) + reach)
        triangle = np.tile(index, len(centres))
        result = []
        for sphere in range(len(centres)):
            mine = np.flatnonzero(within & (which == sphere))
            if len(mine) == 0:
                result.append(None)
            elif len(mine) > 1 or not face[mine[0]]:
                result.append(False)
            else:
                k = triangle[mine[0]]
                normal = np.cross(self.b[k] - self.a[k], self.c[k] - self.a[k])
                result.append((normal / np.linalg.norm(normal), offset[mine[0]]))
        return result

    def distances(self, points: list, reach: float) -> list:
        """The distance from each point [x, y, z] to the mesh, or reach where that is nearer."""
        points = np.asarray(points, dtype=float)
        which, _, _, distance, _ = self._closest(points, reach)
        per_point = np.full(len(points), reach)
        np.minimum.at(per_point, which, np.minimum(distance, reach))
        return per_point.tolist()
