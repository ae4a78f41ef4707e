"""Tangent geometry for AGP 2D (paper Eq. 8, Fig. 2C) in vector form, without slopes.

Sides: ``side = +1`` means the circle lies on the *left* of the travel direction, where
"left" is defined by the cross product ``cross(w, c - p) > 0`` (so it is orientation-free
and works the same in image coordinates).  All lengths in [px], angles in [rad].
"""

from __future__ import annotations

import math

import numpy as np

from planners.types import FloatArray


def cross(ax: float, ay: float, bx: float, by: float) -> float:
    """z-component of the 2D cross product a × b."""
    return ax * by - ay * bx


def tangent_directions(
    px: float, py: float, cx: float, cy: float, r: float
) -> list[tuple[float, float, float]]:
    """Unit directions (wx, wy, L) of the two tangents from p to circle (c, r).

    ``L`` is the distance from p to the tangent point.  Empty if p is inside or on the
    circle (no proper tangent, feasibility condition d_i > r_i of the paper).
    """
    dx, dy = cx - px, cy - py
    d = math.hypot(dx, dy)
    if d <= r or d == 0.0:
        return []
    ux, uy = dx / d, dy / d
    sb = r / d
    cb = math.sqrt(max(0.0, 1.0 - sb * sb))
    length = math.sqrt(max(0.0, d * d - r * r))
    # rotate u by ±β (β = arcsin(r/d)), paper Eq. 8 written as a rotation
    return [
        (ux * cb - uy * sb, ux * sb + uy * cb, length),
        (ux * cb + uy * sb, -ux * sb + uy * cb, length),
    ]


def point_tangent(p: FloatArray, c: FloatArray, r: float, side: int) -> FloatArray | None:
    """Tangent point on circle (c, r) seen from p with the circle on ``side`` of travel."""
    for wx, wy, length in tangent_directions(float(p[0]), float(p[1]), float(c[0]), c[1], r):
        if side * cross(wx, wy, float(c[0] - p[0]), float(c[1] - p[1])) > 0.0:
            return np.array([p[0] + length * wx, p[1] + length * wy])
    return None


def circle_tangent(
    c1: FloatArray, r1: float, s1: int, c2: FloatArray, r2: float, s2: int
) -> tuple[FloatArray, FloatArray] | None:
    """Tangent segment T1→T2 leaving circle 1 (on side s1) towards circle 2 (on side s2).

    With left normal n of the travel direction w: T_k = c_k − s_k r_k n and n·(c2−c1) = k,
    k = s2 r2 − s1 r1.  None when the circles admit no such tangent (|k| > |c2 − c1|).
    """
    dx, dy = float(c2[0] - c1[0]), float(c2[1] - c1[1])
    dist = math.hypot(dx, dy)
    k = s2 * r2 - s1 * r1
    if dist == 0.0 or abs(k) > dist:
        return None
    a = k / dist
    b = math.sqrt(max(0.0, 1.0 - a * a))
    ux, uy = dx / dist, dy / dist
    nx, ny = a * ux - b * uy, a * uy + b * ux
    t1 = np.array([c1[0] - s1 * r1 * nx, c1[1] - s1 * r1 * ny])
    t2 = np.array([c2[0] - s2 * r2 * nx, c2[1] - s2 * r2 * ny])
    return t1, t2


def arc_points(
    c: FloatArray, r: float, side: int, p_in: FloatArray, p_out: FloatArray, max_step: float
) -> tuple[FloatArray, float]:
    """Circumscribed-polygon samples of the arc p_in→p_out around c, and its sweep [rad].

    Travelling with the circle on the left (side +1) sweeps with positive cross product.
    Vertices sit at radius r / cos(θ/2), so every chord stays outside the circle.
    """
    a_in = math.atan2(float(p_in[1] - c[1]), float(p_in[0] - c[0]))
    a_out = math.atan2(float(p_out[1] - c[1]), float(p_out[0] - c[0]))
    sweep = ((a_out - a_in) * side) % (2.0 * math.pi)
    if sweep < 1e-9 or sweep > 2.0 * math.pi - 1e-9:
        return np.vstack([p_in, p_out]), 0.0
    n = max(1, math.ceil(sweep / max_step))
    theta = sweep / n
    rho = r / math.cos(theta / 2.0)
    ang = a_in + side * (np.arange(n) + 0.5) * theta
    mid = np.column_stack([c[0] + rho * np.cos(ang), c[1] + rho * np.sin(ang)])
    return np.vstack([p_in, mid, p_out]), sweep
