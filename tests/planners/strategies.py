"""Hypothesis strategies for 2D planning scenes (issue 2 §5 property distribution).

0–80 circles of mixed safety radii, overlaps allowed; start and goal in every direction,
with exactly vertical, exactly horizontal and right-to-left pairs drawn explicitly.
Circles that contain an endpoint are dropped so that the endpoints are free.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from planners.types import Problem

SIZE = 2000.0
coord = st.floats(50.0, SIZE - 50.0, allow_nan=False, allow_infinity=False)
radius = st.floats(5.0, 160.0, allow_nan=False, allow_infinity=False)
circle = st.tuples(coord, coord, radius)


@st.composite
def endpoints(draw: st.DrawFn) -> tuple[tuple[float, float], tuple[float, float]]:
    """A start/goal pair: general, vertical, horizontal or right-to-left."""
    sx, sy, gx, gy = draw(coord), draw(coord), draw(coord), draw(coord)
    kind = draw(st.sampled_from(["any", "vertical", "horizontal", "right-to-left"]))
    if kind == "vertical":
        gx = sx
    elif kind == "horizontal":
        gy = sy
    elif kind == "right-to-left" and gx > sx:
        sx, gx = gx, sx
    return (sx, sy), (gx, gy)


@st.composite
def problems(draw: st.DrawFn, max_circles: int = 80) -> Problem:
    """A free-endpoint problem from the property distribution."""
    (s, g) = draw(endpoints())
    n = draw(st.integers(0, max_circles))
    circles = draw(st.lists(circle, min_size=n, max_size=n))
    c = np.array([(x, y) for x, y, _ in circles]).reshape(-1, 2)
    r = np.array([rr for _, _, rr in circles])
    ends = np.array([s, g])
    if len(c):
        dist = np.linalg.norm(c[:, None, :] - ends[None, :, :], axis=2).min(axis=1)
        keep = dist > r + 1e-3
        c, r = c[keep], r[keep]
    return Problem.create(s, g, c, r, bounds=(SIZE, SIZE))
