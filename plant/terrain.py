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

    def ray_casts(self, origins: np.ndarray, directions: np.ndarray, max_range: float) -> np.ndarray:
        """For each ray (origins and directions (n, 2)), the distance along its direction to
        the first crossing of the profile, or max_range when it crosses nothing closer. A
        direction that is the x-z projection of a 3D unit vector gives the 3D distance."""
        # origin + t*direction = start + s*delta, solved for t and s on every segment
        dx, dz = directions[:, 0, None], directions[:, 1, None]
        sx, sz = self.delta[:, 0], self.delta[:, 1]
        denom = dx * sz - dz * sx
        crossing = np.abs(denom) > 1e-14
        denom = np.where(crossing, denom, 1.0)  # parallel: no crossing, and no division by 0
        rel_x = self.start[:, 0] - origins[:, 0, None]
        rel_z = self.start[:, 1] - origins[:, 1, None]
        t = (rel_x * sz - rel_z * sx) / denom
        s = (rel_x * dz - rel_z * dx) / denom
        hit = crossing & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
        return np.minimum(np.where(hit, t, np.inf).min(axis=1), max_range)

    def _closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For each point (n, 2) and segment: the position s in [0, 1] of the closest point
        on the segment and the offset from it to the point (x, z), each (n, segments)."""
        rel_x = points[:, 0, None] - self.start[:, 0]
        rel_z = points[:, 1, None] - self.start[:, 1]
        s = np.clip((rel_x * self.delta[:, 0] + rel_z * self.delta[:, 1]) / self.length_sq, 0.0, 1.0)
        return s, rel_x - s * self.delta[:, 0], rel_z - s * self.delta[:, 1]

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point (n, 2) to the profile."""
        _, offset_x, offset_z = self._closest(points)
        return np.sqrt((offset_x * offset_x + offset_z * offset_z).min(axis=1))

    def normal_forces(self, centres: np.ndarray, velocities: np.ndarray, radius: float,
                      stiffness: float, damping: float) -> np.ndarray:
        """Normal force on each circle (centres and velocities (n, 2)) from a penalty
        contact with every segment it overlaps, stiffness * depth + damping * depth rate, never
        pulling; a vertex shared by two overlapped segments counts once."""
        s, offset_x, offset_z = self._closest(centres)
        distance = np.sqrt(offset_x * offset_x + offset_z * offset_z)
        touching = distance < radius
        # the end of segment i is the start of segment i+1: keep the vertex once
        touching[:, 1:] &= ~(touching[:, :-1] & (s[:, 1:] == 0.0) & (s[:, :-1] == 1.0))
        safe = np.maximum(distance, 1e-12)
        rate = -(offset_x * velocities[:, 0, None] + offset_z * velocities[:, 1, None]) / safe
        force = np.maximum(stiffness * (radius - distance) + damping * rate, 0.0)
        return np.where(touching, force, 0.0).sum(axis=1)
