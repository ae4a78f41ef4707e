"""Collision veto: a last check on the heading the navigator is about to command.

Not part of the paper's controllers (it is off with ``NavConfig(safety_filter=False)``).  The
proposed heading θ is kept when the constant-velocity forecast over the next ``horizon``
frames — robot at m + t·v_m·ĥ(θ), obstacle i at c_i + t·v_i (static obstacles: the next frame
only, since the next decision can still turn) — keeps every obstacle at least
its *contact* radius (physical radius + R, :attr:`NavObservation.body_radii`) plus ``margin``
away.  Otherwise the candidate (``n_headings`` evenly spaced headings, or staying put) that is
safe and closest in angle to θ is chosen; if none is safe, the one with the largest forecast
clearance.  So the paper's decision stands whenever it does not drive into an obstacle within
the horizon, and the veto never steers into a collision it can see.  The proposal's forecast
is computed first and alone: when it is safe (most frames) the other candidates are not
forecast at all (each candidate's clearance is computed on its own, so it is the same alone
or among the others).  The forecast runs compiled (:mod:`planners.navigation.veto_kernel`).
"""

from __future__ import annotations

import math
from functools import cache
from types import ModuleType

import numpy as np

from planners.jit import AVAILABLE
from planners.types import FloatArray

HOLD = None


def forecast_clearance(
    robot: FloatArray,
    steps: FloatArray,
    centers: FloatArray,
    velocities: FloatArray,
    body: FloatArray,
    horizon: int,
    box: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Min over t = 1..horizon and obstacles of ‖m_t,k − c_i − t·v_i‖ − body_i per (K,)
    candidate step s_k [px/frame], with m_t,k = m + t·s_k clipped to ``box`` (lo, hi) — the
    image border stops the robot, so running into it is no escape.  Compiled
    (:mod:`planners.navigation.veto_kernel`) when Numba is installed, with the clearances of
    :func:`forecast_clearance_reference` to the bit."""
    if not AVAILABLE:  # pragma: no cover - numba is a pinned dependency
        return forecast_clearance_reference(robot, steps, centers, velocities, body, horizon, box)
    lo, hi = (_NO_BOX, _NO_BOX) if box is None else box
    return compiled_kernel().forecast(
        _f1(robot), _f2(steps), _f2(centers), _f2(velocities), _f1(body), horizon,
        box is not None, _f1(lo), _f1(hi),
    )  # fmt: skip


_NO_BOX = np.zeros(2)


def _f1(a: FloatArray) -> FloatArray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _f2(a: FloatArray) -> FloatArray:
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


@cache
def compiled_kernel() -> ModuleType:
    """:mod:`planners.navigation.veto_kernel`, imported (compiled, or loaded from Numba's
    cache) at its first use: :func:`load_kernel`."""
    from planners.navigation import veto_kernel

    return veto_kernel


def load_kernel() -> None:
    """Compile (or load from Numba's cache) the compiled forecast now, not in a frame (the
    navigator calls it when it is built); without Numba it does nothing."""
    if AVAILABLE:
        compiled_kernel()


def forecast_clearance_reference(
    robot: FloatArray,
    steps: FloatArray,
    centers: FloatArray,
    velocities: FloatArray,
    body: FloatArray,
    horizon: int,
    box: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """:func:`forecast_clearance` on numpy (the reference of the compiled forecast)."""
    t = np.arange(1, horizon + 1, dtype=np.float64)[:, None, None]  # (T, 1, 1)
    pos = robot[None, None, :] + t * steps[None, :, :]  # (T, K, 2)
    ahead = centers[None, :, :] + t * velocities[None, :, :]  # (T, N, 2)
    if box is not None:
        pos = np.clip(pos, box[0], box[1])
        ahead = _bounce(ahead, velocities, body, box)
    rel = pos[:, :, None, :] - ahead[:, None, :, :]  # (T, K, N, 2)
    dist = np.sqrt(np.einsum("tkni,tkni->tkn", rel, rel)) - body[None, None, :]
    # a static obstacle cannot come closer on its own: the next decision (one frame on) can
    # still turn away, so only t = 1 counts for it (else a bend in the plan looks unsafe)
    static = ~np.any(velocities != 0.0, axis=1)
    dist[1:, :, static] = np.inf
    return dist.min(axis=(0, 2))


def _bounce(
    ahead: FloatArray, velocities: FloatArray, body: FloatArray, box: tuple[FloatArray, FloatArray]
) -> FloatArray:
    """Moving obstacles' forecast centres reflected once at the border (they bounce
    elastically off it); the border for obstacle i is its physical radius body_i − R inside
    the image, with R = ``box[0]``."""
    moving = np.any(velocities != 0.0, axis=1)
    if not moving.any():
        return ahead
    r_phys = np.maximum(body - box[0][0], 0.0)[:, None]  # (N, 1)
    lo, hi = r_phys, (box[1] + box[0])[None, :] - r_phys  # image size = hi + R
    out = np.where(ahead < lo, 2.0 * lo - ahead, ahead)
    out = np.where(out > hi, 2.0 * hi - out, out)
    return np.where(moving[None, :, None], out, ahead)


def veto(
    robot: FloatArray,
    heading: float | None,
    speed: float,
    centers: FloatArray,
    velocities: FloatArray,
    body: FloatArray,
    *,
    horizon: int = 10,
    margin: float = 2.0,
    n_headings: int = 32,
    box: tuple[FloatArray, FloatArray] | None = None,
    comfort: float = 20.0,
    turn_cost: float = 2.0,
) -> tuple[float | None, bool]:
    """(heading to command or None for hold, whether the proposal was overridden)."""
    if len(centers) == 0:
        return heading, False
    proposed = None
    if heading is not None:  # most proposals are safe: their forecast alone decides
        proposed = speed * np.array([math.cos(heading), math.sin(heading)])
        ahead = forecast_clearance(
            robot, proposed[None, :], centers, velocities, body, horizon, box
        )
        if ahead[0] >= margin:
            return heading, False
    angles = np.arange(n_headings) * (2.0 * math.pi / n_headings)
    cand = [np.zeros(2)] + [speed * np.array([math.cos(a), math.sin(a)]) for a in angles]
    headings: list[float | None] = [HOLD, *angles.tolist()]
    if proposed is not None:
        cand.insert(0, proposed)
        headings.insert(0, heading)
    clear = forecast_clearance(robot, np.array(cand), centers, velocities, body, horizon, box)
    if heading is None and clear[0] >= margin:
        return heading, False
    ref = heading if heading is not None else 0.0
    off = np.array([_angle_off(h, ref) for h in headings])
    score = np.minimum(clear, comfort) - turn_cost * off
    return headings[int(np.argmax(score))], True


def _angle_off(candidate: float | None, heading: float) -> float:
    """Angular distance [rad]; staying put ranks behind every moving candidate."""
    if candidate is None:
        return math.pi + 1.0
    d = (candidate - heading + math.pi) % (2.0 * math.pi) - math.pi
    return abs(d)
