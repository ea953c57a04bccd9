"""Obstacle estimates from the rangefinders: formulas (1) and (2) of the paper."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Estimate:
    H: float        # predicted height of the beam's hit point above the reference wheels' contact, formula (1)
    L: float        # predicted horizontal distance from the emission point to the hit point, formula (2)
    x: float        # horizontal distance from the reference axle to the hit point (l cos(alpha) + L)
    hit: bool       # False when the beam returned nothing (range_max)


def estimate(r: float, l: float, d: float, alpha: float, theta: float, range_max: float = math.inf) -> Estimate:
    """r wheel radius, l from the reference axle to the emission point along the module axis,
    d the measured range, alpha the module's inclination, theta the beam's angle below the module axis."""
    H = r + l * math.sin(alpha) + d * math.sin(alpha - theta)   # (1)
    L = d * math.cos(alpha - theta)                              # (2)
    return Estimate(H=H, L=L, x=l * math.cos(alpha) + L, hit=d < 0.999 * range_max)
