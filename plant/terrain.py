"""The terrain: a polyline in the vertical x-z plane, extruded across the track.

Pure numpy: the contact mesh for Exudyn, exact ray casts for the rangefinders and the
closest points that give each wheel's normal force.
"""
from __future__ import annotations

import numpy as np

# The extruded surface reaches this far to either side of the vehicle's centre line [m].
HALF_WIDTH = 2.0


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
    """Segment arrays of a polyline, for vectorised geometry queries."""

    def __init__(self, points: np.ndarray):
        self.points = np.asarray(points, dtype=float)
        self.start = self.points[:-1]
        self.delta = self.points[1:] - self.points[:-1]
        self.length_sq = np.einsum("ij,ij->i", self.delta, self.delta)

    def height_at(self, x: float) -> float:
        """Ground height at x (the upper level where a wall stands exactly at x)."""
        xs, zs = self.points[:, 0], self.points[:, 1]
        return float(np.interp(x, xs, zs))

    def ray_cast(self, origin: np.ndarray, direction: np.ndarray, max_range: float) -> float:
        """Distance along the unit x-z direction to the first crossing of the profile,
        or max_range when it crosses nothing closer."""
        # origin + t*direction = start + s*delta, solved for t and s on every segment
        denom = direction[0] * self.delta[:, 1] - direction[1] * self.delta[:, 0]
        rel = self.start - origin
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (rel[:, 0] * self.delta[:, 1] - rel[:, 1] * self.delta[:, 0]) / denom
            s = (rel[:, 0] * direction[1] - rel[:, 1] * direction[0]) / denom
        hit = (np.abs(denom) > 1e-14) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
        if not np.any(hit):
            return max_range
        return float(min(t[hit].min(), max_range))

    def contacts(self, centre: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Penetration depths and outward unit normals of a circle against every segment it
        overlaps; a vertex shared by two overlapped segments counts once."""
        rel = centre - self.start
        s = np.clip(np.einsum("ij,ij->i", self.delta, rel) / self.length_sq, 0.0, 1.0)
        closest = self.start + s[:, None] * self.delta
        offset = centre - closest
        distance = np.hypot(offset[:, 0], offset[:, 1])
        touching = distance < radius
        # the end of segment i is the start of segment i+1: keep the vertex once
        duplicate = np.zeros_like(touching)
        duplicate[1:] = touching[1:] & touching[:-1] & (s[1:] == 0.0) & (s[:-1] == 1.0)
        keep = touching & ~duplicate
        depth = radius - distance[keep]
        normal = offset[keep] / np.maximum(distance[keep], 1e-12)[:, None]
        return depth, normal
