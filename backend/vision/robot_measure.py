"""Appearance measurement of a Janus bead (half dark Ni cap, half bright silica) in a window.

In bright-field the cap is far darker than cells, so ``gray < threshold`` isolates it even
when a cell touches or overlaps the bead (the shared mask merges them).  The cap is a half
disc of the known radius R [px]; its centroid lies 4R/(3π) from the bead centre along the
cap axis (the minor principal axis), on the side of the round edge, which is farther from
the centroid (R − 4R/(3π)) than the flat edge (4R/(3π)).  Threshold shrinkage of the edges
is corrected with the effective radius √(2A/π) of the measured area A [px²].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

_HALF_DISC = 4.0 / (3.0 * math.pi)  # centroid offset of a half disc / its radius
DARK_MARGIN = 20.0  # gray levels above the cap's dark level (≈ 5σ of the sensor noise)
BRIGHT_MARGIN = 10.0  # the silica half must exceed the window's median by this [gray]


@dataclass(frozen=True, slots=True)
class CapCandidate:
    """A dark half-disc component: bead centre [px], cap area [px²], cap unit axis."""

    center: tuple[float, float]
    area: float
    axis: tuple[float, float]


@dataclass(frozen=True, slots=True)
class JanusModel:
    """What selection learned: cap threshold [gray], cap area [px²] and bead radius R [px]."""

    threshold: float
    area: float
    radius: float


def cap_candidates(
    gray: NDArray[np.uint8],
    origin: tuple[int, int],
    threshold: float,
    radius: float,
    area_range: tuple[float, float],
) -> list[CapCandidate]:
    """Half-disc caps in the window ``gray`` (top-left at ``origin`` [px] in the frame)."""
    dark = (gray < threshold).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    out: list[CapCandidate] = []
    lo, hi = area_range
    for i in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[i])
        if not lo <= area <= hi:
            continue
        sub = (labels[y : y + h, x : x + w] == i).astype(np.uint8)
        cand = _half_disc_centre(sub, float(area), radius)
        if cand is not None:
            cx, cy = cand.center
            out.append(CapCandidate((cx + x + origin[0], cy + y + origin[1]), area, cand.axis))
    return out


def _half_disc_centre(sub: NDArray[np.uint8], area: float, radius: float) -> CapCandidate | None:
    """Bead centre from a half-disc component ``sub`` (coordinates local to ``sub``)."""
    m = cv2.moments(sub, binaryImage=True)
    if m["m00"] <= 0:
        return None
    gx, gy = m["m10"] / m["m00"], m["m01"] / m["m00"]
    # minor principal axis of the second central moments = cap axis
    theta = 0.5 * math.atan2(2.0 * m["mu11"], m["mu20"] - m["mu02"]) + 0.5 * math.pi
    ux, uy = math.cos(theta), math.sin(theta)
    ys, xs = np.nonzero(sub)
    t = (xs - gx) * ux + (ys - gy) * uy
    if float(t.max()) < -float(t.min()):  # point u at the round edge (the farther extent)
        ux, uy = -ux, -uy
    r_eff = math.sqrt(2.0 * area / math.pi)
    offset = _HALF_DISC * r_eff + max(0.0, radius - r_eff)
    return CapCandidate((gx - offset * ux, gy - offset * uy), area, (ux, uy))


def learn(
    gray: NDArray[np.uint8], origin: tuple[int, int], near: tuple[float, float], radius: float
) -> JanusModel | None:
    """Learn the cap of a Janus bead of radius R near ``near`` [px] in the window ``gray``,
    or None when the bead there is not a dark half disc beside a bright half."""
    h, w = gray.shape
    yy, xx = np.mgrid[0:h, 0:w]
    disc = np.hypot(xx + origin[0] - near[0], yy + origin[1] - near[1]) <= radius
    if int(disc.sum()) < 8:
        return None
    threshold = float(np.percentile(gray[disc], 10)) + DARK_MARGIN
    full = math.pi * radius * radius
    cands = cap_candidates(gray, origin, threshold, radius, (0.3 * full, 0.7 * full))
    if not cands:
        return None
    best = min(cands, key=lambda c: math.hypot(c.center[0] - near[0], c.center[1] - near[1]))
    if math.hypot(best.center[0] - near[0], best.center[1] - near[1]) > radius:
        return None
    bx = best.center[0] - 0.5 * radius * best.axis[0] - origin[0]
    by = best.center[1] - 0.5 * radius * best.axis[1] - origin[1]
    r = max(1, round(0.2 * radius))
    ix, iy = round(bx), round(by)
    patch = gray[max(0, iy - r) : iy + r + 1, max(0, ix - r) : ix + r + 1]
    if patch.size == 0 or float(patch.mean()) < float(np.median(gray)) + BRIGHT_MARGIN:
        return None
    return JanusModel(threshold, best.area, radius)
