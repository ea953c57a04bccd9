"""The terrain: a polyline in the vertical x-z plane, extruded across the track.

The contact mesh for Exudyn; exact ray casts for the rangefinders, the closest points that
give each wheel's normal force and the bodies' clearances, each visiting only the segments
near the query.
"""
from __future__ import annotations

import math
from bisect import bisect_left, bisect_right

import numpy as np

from interface.relief import HALF_WIDTH  # the extruded surface reaches this far to either side
# Segments this much [m] beyond the reach of a query are visited too, so that rounding cannot
# leave out one that counts.
SLACK = 1e-9


def contact_mesh(profile: np.ndarray, half_width: float = HALF_WIDTH) -> tuple[list, list]:
    """Points and triangles of the extruded profile, normals pointing out of the ground
    (up on level ground, towards -x on a rising wall, towards +x on a falling one)."""
    points, triangles = [], []
    for (x0, z0), (x1, z1) in zip(profile[:-1], profile[1:]):
        base = len(points)
        points += [[x0, -half_width, z0], [x1, -half_width, z1], [x1, half_width, z1], [x0, half_width, z0]]
        triangles += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return points, triangles


class Profile:
    """Segments of a polyline whose x never decreases, for exact geometry queries that visit
    only the segments near the query (a random course has hundreds)."""

    def __init__(self, points: np.ndarray):
        self.points = np.asarray(points, dtype=float)
        delta = self.points[1:] - self.points[:-1]
        length_sq = np.einsum("ij,ij->i", delta, delta)
        if np.any(delta[:, 0] < 0) or np.any(length_sq == 0):
            raise ValueError("the profile's x must never decrease, and no two consecutive points may coincide")
        self._xs = self.points[:, 0].tolist()  # vertex x, sorted: bisect finds a point's segments
        self._zs = self.points[:, 1].tolist()
        # per segment: start x, z, extent x, z, squared length, end x (floats: the queries are per point)
        self._segments = [tuple(segment) for segment in
                          np.column_stack([self.points[:-1], delta, length_sq, self.points[1:, 0]]).tolist()]

    def height_at(self, x: float) -> float:
        """Ground height at x (the upper level where a wall stands exactly at x): numpy's interp
        (the last of the points at x, constant beyond the ends) on floats, bit for bit, at a
        fifth of its cost on one value."""
        xs, zs = self._xs, self._zs
        if not x < xs[-1]:
            return zs[-1] if x == x else math.nan
        if x < xs[0]:
            return zs[0]
        j = bisect_right(xs, x) - 1
        if xs[j] == x:
            return zs[j]
        return (zs[j + 1] - zs[j]) / (xs[j + 1] - xs[j]) * (x - xs[j]) + zs[j]

    def _first_ending_after(self, x: float) -> int:
        """Index of the first segment that ends at or beyond x (the last segment if none does)."""
        return bisect_left(self._xs, x, 1, len(self._segments)) - 1

    def _last_starting_before(self, x: float) -> int:
        """Index of the last segment that starts at or before x (the first segment if none does)."""
        return bisect_right(self._xs, x, 1, len(self._segments)) - 1

    def ray_cast(self, origin_x: float, origin_z: float, direction_x: float, direction_z: float,
                 max_range: float) -> float:
        """Distance along the direction to the first crossing of the profile, or max_range
        when it crosses nothing closer. A direction that is the x-z projection of a 3D unit
        vector gives the 3D distance."""
        # x grows along the profile, so crossings further on in the ray's x direction are
        # further along the ray: walk the segments that way and stop past the nearest hit
        forward = direction_x >= 0.0
        if forward:
            indices = range(self._first_ending_after(origin_x - SLACK), len(self._segments))
        else:
            indices = range(self._last_starting_before(origin_x + SLACK), -1, -1)
        nearest = max_range
        for index in indices:
            start_x, start_z, extent_x, extent_z, _, end_x = self._segments[index]
            reached_x = origin_x + direction_x * nearest
            if (start_x > reached_x + SLACK) if forward else (end_x < reached_x - SLACK):
                break
            # origin + t*direction = start + s*extent, solved for t and s
            denom = direction_x * extent_z - direction_z * extent_x
            if abs(denom) <= 1e-14:  # parallel: no crossing
                continue
            rel_x, rel_z = start_x - origin_x, start_z - origin_z
            t = (rel_x * extent_z - rel_z * extent_x) / denom
            s = (rel_x * direction_z - rel_z * direction_x) / denom
            if 0.0 <= t < nearest and 0.0 <= s <= 1.0:
                nearest = t
        return nearest

    def distance(self, points: list) -> float:
        """Distance from the nearest of the points (x, z) to the profile."""
        segments = self._segments
        low, high = min(points)[0], max(points)[0]  # (x, z) tuples order by x first
        nearest_sq, reach = math.inf, math.inf
        # from the segments under the points outwards; a segment, or a point against it,
        # further apart along x alone than the nearest distance so far cannot be nearer
        first = self._first_ending_after(low)
        for indices in (range(first, len(segments)), range(first - 1, -1, -1)):
            for index in indices:
                start_x, start_z, extent_x, extent_z, length_sq, end_x = segments[index]
                if start_x - high > reach or low - end_x > reach:
                    break
                for x, z in points:
                    if start_x - x > reach or x - end_x > reach:
                        continue
                    rel_x, rel_z = x - start_x, z - start_z
                    s = (rel_x * extent_x + rel_z * extent_z) / length_sq
                    s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s  # the closest point on the segment
                    offset_x, offset_z = rel_x - s * extent_x, rel_z - s * extent_z
                    distance_sq = offset_x * offset_x + offset_z * offset_z
                    if distance_sq < nearest_sq:
                        nearest_sq, reach = distance_sq, math.sqrt(distance_sq) + SLACK
        return math.sqrt(nearest_sq)

    def normal_forces(self, centres: list, velocities: list, radius: float, stiffness: float,
                      damping: float) -> list:
        """Normal force on each circle (centres and velocities (x, z)) from a penalty contact
        with every segment it overlaps, stiffness * depth + damping * depth rate, never
        pulling; a vertex shared by two overlapped segments counts once."""
        xs, segments, count = self._xs, self._segments, len(self._segments)
        forces = []
        for (x, z), (velocity_x, velocity_z) in zip(centres, velocities):
            total = 0.0
            previous_touching, previous_s = False, 0.0
            # the segments within reach along x (_first_ending_after, _last_starting_before, inline)
            for index in range(bisect_left(xs, x - radius - SLACK, 1, count) - 1,
                               bisect_right(xs, x + radius + SLACK, 1, count)):
                start_x, start_z, extent_x, extent_z, length_sq, _ = segments[index]
                rel_x, rel_z = x - start_x, z - start_z
                s = (rel_x * extent_x + rel_z * extent_z) / length_sq
                s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s  # the closest point on the segment
                offset_x, offset_z = rel_x - s * extent_x, rel_z - s * extent_z
                distance = math.sqrt(offset_x * offset_x + offset_z * offset_z)
                touching = distance < radius
                # the end of the previous segment is the start of this one: keep the vertex once
                if touching and not (previous_touching and s == 0.0 and previous_s == 1.0):
                    rate = -(offset_x * velocity_x + offset_z * velocity_z) / (distance if distance > 1e-12 else 1e-12)
                    force = stiffness * (radius - distance) + damping * rate
                    if force > 0.0:
                        total += force
                previous_touching, previous_s = touching, s
            forces.append(total)
        return forces

    def max_height(self, low: float, high: float) -> float:
        """The highest point of the profile between x = low and x = high (-inf where the
        profile does not reach)."""
        xs, segments = self._xs, self._segments
        highest = -math.inf
        for x in (low, high):  # the profile's height at both ends of the span
            start_x, start_z, extent_x, extent_z, _, end_x = segments[self._first_ending_after(x)]
            if start_x <= x <= end_x and extent_x > 0.0:
                highest = max(highest, start_z + (x - start_x) / extent_x * extent_z)
        for index in range(bisect_left(xs, low), bisect_right(xs, high)):  # and its vertices within
            highest = max(highest, self._zs[index])
        return float(highest)

    def smooth_contacts(self, centres: list, reach: float) -> list:
        """What each circle centre (x, z) has within reach: None for nothing; False for more
        than one segment, or a segment whose closest point is one of its ends (an edge or a
        corner); else the one segment's unit direction (x, z) and the offset (x, z) from its
        closest point to the centre."""
        xs, segments, count = self._xs, self._segments, len(self._segments)
        reach_sq = reach * reach
        result = []
        for x, z in centres:
            found = None
            for index in range(bisect_left(xs, x - reach - SLACK, 1, count) - 1,
                               bisect_right(xs, x + reach + SLACK, 1, count)):
                start_x, start_z, extent_x, extent_z, length_sq, _ = segments[index]
                rel_x, rel_z = x - start_x, z - start_z
                s = (rel_x * extent_x + rel_z * extent_z) / length_sq
                clamped = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
                offset_x, offset_z = rel_x - clamped * extent_x, rel_z - clamped * extent_z
                if offset_x * offset_x + offset_z * offset_z >= reach_sq:
                    continue
                if found is not None or clamped != s or s in (0.0, 1.0):
                    found = False
                    break
                length = math.sqrt(length_sq)
                found = (extent_x / length, extent_z / length, offset_x, offset_z)
            result.append(found)
        return result

