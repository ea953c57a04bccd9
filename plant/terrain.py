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
        denom = directions[:, None, 0] * self.delta[None, :, 1] - directions[:, None, 1] * self.delta[None, :, 0]
        rel = self.start[None, :, :] - origins[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (rel[..., 0] * self.delta[None, :, 1] - rel[..., 1] * self.delta[None, :, 0]) / denom
            s = (rel[..., 0] * directions[:, None, 1] - rel[..., 1] * directions[:, None, 0]) / denom
        hit = (np.abs(denom) > 1e-14) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
        return np.minimum(np.where(hit, t, np.inf).min(axis=1), max_range)

    def clearance(self, points: np.ndarray) -> float:
        """Smallest distance from any of the points (n, 2) to the profile."""
        rel = points[:, None, :] - self.start[None, :, :]
        s = np.clip(np.einsum("sj,nsj->ns", self.delta, rel) / self.length_sq, 0.0, 1.0)
        offset = rel - s[:, :, None] * self.delta[None, :, :]
        return float(np.sqrt(np.einsum("nsj,nsj->ns", offset, offset).min()))

    def normal_forces(self, centres: np.ndarray, velocities: np.ndarray, radius: float,
                      stiffness: float, damping: float) -> np.ndarray:
        """Normal force on each circle (centres and velocities (n, 2)) from a penalty
        contact with every segment it overlaps, stiffness * depth + damping * depth rate, never
        pulling; a vertex shared by two overlapped segments counts once."""
        rel = centres[:, None, :] - self.start[None, :, :]
        s = np.clip(np.einsum("sj,nsj->ns", self.delta, rel) / self.length_sq, 0.0, 1.0)
        offset = rel - s[:, :, None] * self.delta[None, :, :]
        distance = np.sqrt(np.einsum("nsj,nsj->ns", offset, offset))
        touching = distance < radius
        # the end of segment i is the start of segment i+1: keep the vertex once
        touching[:, 1:] &= ~(touching[:, :-1] & (s[:, 1:] == 0.0) & (s[:, :-1] == 1.0))
        normal = offset / np.maximum(distance, 1e-12)[:, :, None]
        rate = -np.einsum("nsj,nj->ns", normal, velocities)
        force = np.maximum(stiffness * (radius - distance) + damping * rate, 0.0)
        return np.where(touching, force, 0.0).sum(axis=1)
