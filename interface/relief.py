"""The terrain in three dimensions: a height field z(x, y) (x forward, y to the left, z up).

Its parts add up:
- bands: a polyline [u, z] extruded along a direction turned about the vertical, so that it
  is a function of u = x + y tan(angle) (angle > 0: the left end of an edge is nearer); the
  profile and the square obstacles are one band at angle 0, each angled obstacle is a band of
  its own that adds the change of level it makes; beyond its ends a band keeps its end value;
- a cross slope: z += y tan(A), rising to the left;
- a heightmap: heights on a square grid, each cell split into two triangles along its diagonal
  from (x0 + i s, y0 + j s) to (x0 + (i + 1) s, y0 + (j + 1) s), linear on each; zero outside.

Every part is linear on pieces bounded by straight lines, so the surface is exactly a triangle
mesh (plant/surface.py builds it); steps and ditch walls are vertical.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# The terrain reaches this far to either side of the start's centre line [m].
HALF_WIDTH = 2.0


@dataclass(frozen=True)
class Band:
    tan_angle: float
    points: np.ndarray  # (n, 2) [u, z], u never decreasing; a wall is two points at one u

    def branch(self, u: float) -> tuple[float, float]:
        """Slope and offset (z = offset + slope * u) of the piece that holds u, where u lies
        strictly inside a piece (on a wall's line the result is one of the two sides)."""
        us, zs = self.points[:, 0], self.points[:, 1]
        if u <= us[0]:
            return 0.0, float(zs[0])
        if u >= us[-1]:
            return 0.0, float(zs[-1])
        i = int(np.searchsorted(us, u, side="right")) - 1
        while us[i + 1] == us[i]:  # a wall: the piece after it
            i += 1
        slope = (zs[i + 1] - zs[i]) / (us[i + 1] - us[i])
        return float(slope), float(zs[i] - slope * us[i])

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.interp(x + y * self.tan_angle, self.points[:, 0], self.points[:, 1])


@dataclass(frozen=True)
class Heightmap:
    heights: np.ndarray  # (rows per y, columns per x) [m]
    spacing: float
    origin: tuple[float, float]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """x low, x high, y low, y high."""
        rows, columns = self.heights.shape
        x0, y0 = self.origin
        return x0, x0 + (columns - 1) * self.spacing, y0, y0 + (rows - 1) * self.spacing

    def plane(self, x: float, y: float) -> tuple[float, float, float]:
        """(a, b, c) of z = a + b x + c y on the triangle that holds (x, y) (inside the map),
        zeros outside."""
        x_low, x_high, y_low, y_high = self.extent
        if not (x_low <= x <= x_high and y_low <= y <= y_high):
            return 0.0, 0.0, 0.0
        rows, columns = self.heights.shape
        s, (x0, y0) = self.spacing, self.origin
        i = min(int((x - x0) / s), columns - 2)
        j = min(int((y - y0) / s), rows - 2)
        fx, fy = (x - x0) / s - i, (y - y0) / s - j
        h = self.heights
        z00, z10, z01, z11 = h[j, i], h[j, i + 1], h[j + 1, i], h[j + 1, i + 1]
        if fx >= fy:  # below the diagonal: corners 00, 10, 11
            dzdx, dzdy = (z10 - z00) / s, (z11 - z10) / s
        else:  # above: 00, 01, 11
            dzdx, dzdy = (z11 - z01) / s, (z01 - z00) / s
        cx, cy = x0 + i * s, y0 + j * s
        return float(z00 - dzdx * cx - dzdy * cy), float(dzdx), float(dzdy)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.array([a + b * px + c * py for px, py in zip(x.ravel(), y.ravel())
                         for a, b, c in [self.plane(px, py)]]).reshape(x.shape)


@dataclass(frozen=True)
class Relief:
    bands: tuple[Band, ...]
    cross_slope: float                 # tan A
    heightmap: Heightmap | None
    x_range: tuple[float, float]       # where the terrain is [m]
    half_width: float = HALF_WIDTH

    def height(self, x, y) -> np.ndarray:
        """z(x, y) [m]; on a wall's line one of its two sides."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        z = y * self.cross_slope + sum(band.height(x, y) for band in self.bands)
        if self.heightmap is not None:
            z = z + self.heightmap.height(x, y)
        return z

    def plane(self, x: float, y: float) -> tuple[float, float, float]:
        """(a, b, c) of the plane z = a + b x + c y of the piece that holds (x, y), a point
        strictly inside a piece: the surface there and its continuation."""
        a, b, c = 0.0, 0.0, self.cross_slope
        for band in self.bands:
            slope, offset = band.branch(x + y * band.tan_angle)
            a, b, c = a + offset, b + slope, c + slope * band.tan_angle
        if self.heightmap is not None:
            ha, hb, hc = self.heightmap.plane(x, y)
            a, b, c = a + ha, b + hb, c + hc
        return a, b, c


def obstacle_band(obstacle: dict) -> Band:
    """The change of level an angled obstacle makes, as a band of its own."""
    x, kind = obstacle["x"], obstacle["type"]
    if kind == "step":
        points = [[x, 0.0], [x, obstacle["height"]]]
    elif kind == "descent":
        points = [[x, 0.0], [x, -obstacle["depth"]]]
    elif kind == "ramp":
        points = [[x, 0.0], [x + obstacle["length"], obstacle["rise"]]]
    else:  # ditch
        far, depth = x + obstacle["width"], obstacle["depth"]
        points = [[x, 0.0], [x, -depth], [far, -depth], [far, 0.0]]
    return Band(math.tan(math.radians(obstacle.get("angle_deg", 0.0))), np.array(points, dtype=float))
