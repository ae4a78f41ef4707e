"""The collision veto's forecast compiled with Numba (issue 15: the navigator's per-frame cost).

:func:`forecast` is :func:`planners.navigation.veto.forecast_clearance_reference` as loops:
the same IEEE operations in the same order (no fast-math, so no fused multiply-add; the norm
as ``sqrt(x·x + y·y)``, which is what the reference's einsum sums), so every clearance is the
reference's to the bit (``tests/planners/navigation/test_navigator.py`` compares them on
crowded frames).  The reference made some 25 numpy calls per forecast (0.1–0.2 ms a frame);
this is one call.  Importing this module compiles it (or loads it from Numba's cache): import
it where it is first needed (:func:`planners.navigation.veto.load_kernel`).  Lengths [px].
"""

from __future__ import annotations

import math

import numpy as np

from planners.jit import compiled
from planners.types import FloatArray


@compiled("f8[::1](f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], i8, b1, f8[::1], f8[::1])")
def forecast(
    robot: FloatArray,
    steps: FloatArray,
    centers: FloatArray,
    velocities: FloatArray,
    body: FloatArray,
    horizon: int,
    boxed: bool,
    lo: FloatArray,
    hi: FloatArray,
) -> FloatArray:
    """Per candidate step k, the least ‖m_t,k − c_i(t)‖ − body_i over t = 1..horizon and the
    obstacles i (static ones at t = 1 only); with ``boxed`` the robot is clipped to [lo, hi]
    and moving obstacles bounce once at their border (physical radius body_i − lo[0] inside
    the image of size hi + lo)."""
    n = len(body)
    out = np.empty(len(steps))
    for k in range(len(steps)):
        best = math.inf
        for step in range(1, horizon + 1):
            t = float(step)
            px = robot[0] + t * steps[k, 0]
            py = robot[1] + t * steps[k, 1]
            if boxed:
                px = min(max(px, lo[0]), hi[0])
                py = min(max(py, lo[1]), hi[1])
            for i in range(n):
                moving = velocities[i, 0] != 0.0 or velocities[i, 1] != 0.0
                if step > 1 and not moving:
                    continue
                ax = centers[i, 0] + t * velocities[i, 0]
                ay = centers[i, 1] + t * velocities[i, 1]
                if boxed and moving:
                    r_phys = max(body[i] - lo[0], 0.0)
                    far_x = (hi[0] + lo[0]) - r_phys
                    far_y = (hi[1] + lo[1]) - r_phys
                    ax = 2.0 * r_phys - ax if ax < r_phys else ax
                    ax = 2.0 * far_x - ax if ax > far_x else ax
                    ay = 2.0 * r_phys - ay if ay < r_phys else ay
                    ay = 2.0 * far_y - ay if ay > far_y else ay
                rx, ry = px - ax, py - ay
                d = math.sqrt(rx * rx + ry * ry) - body[i]
                if d < best:
                    best = d
        out[k] = best
    return out
