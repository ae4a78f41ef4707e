"""Automatic segmentation settings from one frame (issue #17 item 4; ``parkour detect --auto``,
``POST /api/segmentation/auto``).

:func:`auto_segment` tries both gray polarities (objects darker or brighter than the
background) with both per-frame level finders, Otsu's and the triangle method, and keeps the
candidate whose object count is the most stable.  The criterion, in order:

1. **Objects are the minority.**  A candidate whose foreground covers more than
   :data:`MAX_FOREGROUND` of the frame has taken the background for the objects (the
   pipeline also ignores any blob larger than half the frame), and one that finds no object
   says nothing; both are refused.  This is what decides the polarity: thresholding at a
   level splits the pixels into the same two classes for both polarities, and only one of
   them is the smaller.
2. **The smallest object** is set from the area distribution: a blob under
   :data:`SPECK_FRACTION` of the median blob area is a speck of noise or dirt, not an
   object, so the smallest area kept is that fraction of the median (never below the
   caller's own).
3. **Count stability.**  The objects are counted again with the level moved by
   ±:data:`PROBE_LEVELS` gray levels; the candidate's stability is the smallest of the three
   counts over the largest (1: the count does not move).  A level inside a wide gap of the
   histogram, between the background and the objects, is stable; a level cutting through
   the background or through the objects is not, because blobs merge, split, appear and
   vanish as it moves.  The most stable candidate wins.
4. **Contrast** breaks ties (stabilities within :data:`STABILITY_TIE`): the separability η =
   σ_B² / σ² of the two classes at the level (Otsu's criterion; 1 for two spikes, 0 for no
   contrast), then Otsu before triangle.

The chosen settings keep the method (so the level follows the frame's brightness from then
on) and carry the level it found on this frame as ``threshold``, the starting point should
the operator switch to the fixed method; grid g is the caller's.  HSV polarity and the
adaptive method are never chosen: they need settings an image alone does not give.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from backend.vision.config import Polarity, SegmentConfig, ThresholdMethod
from backend.vision.segment import (
    check_image,
    find_blobs,
    foreground_mask,
    global_level,
    reduce,
    to_gray,
)
from backend.vision.tuning import MAX_MIN_AREA, SegmentationSettings

#: A candidate whose foreground covers more than this fraction of the frame is refused.
MAX_FOREGROUND = 0.5
#: Blobs under this fraction of the median blob area are specks, not objects.
SPECK_FRACTION = 0.1
#: The level is moved by this much either way to measure the count's stability [gray level].
PROBE_LEVELS = 8
#: Stabilities closer than this are a tie, broken by contrast.
STABILITY_TIE = 0.05
POLARITIES = (Polarity.DARK_ON_BRIGHT, Polarity.BRIGHT_ON_DARK)
METHODS = (ThresholdMethod.OTSU, ThresholdMethod.TRIANGLE)


@dataclass(frozen=True, slots=True)
class Candidate:
    """One (polarity, method) tried: its level [gray level], the foreground fraction, the
    smallest area it would keep [px²], the objects found, the counts at level − probe, level
    and level + probe, its stability and contrast η, and why it was refused (None: not)."""

    polarity: Polarity
    method: ThresholdMethod
    level: int
    foreground: float
    min_area: float
    objects: int
    counts: tuple[int, int, int]
    stability: float
    contrast: float
    refused: str | None = None

    def key(self) -> tuple[float, float, int]:
        """Sort key, best first (stability in steps of the tie, contrast, Otsu first)."""
        step = round(self.stability / STABILITY_TIE)
        return (-step, -self.contrast, METHODS.index(self.method))


@dataclass(frozen=True, slots=True)
class AutoResult:
    """The chosen settings, the candidate they came from and every candidate tried."""

    settings: SegmentationSettings
    chosen: Candidate
    candidates: tuple[Candidate, ...]


class NoSegmentation(ValueError):
    """No candidate found objects that are the minority of the frame."""


def auto_segment(image: NDArray[np.uint8], base: SegmentationSettings) -> AutoResult:
    """Settings for ``image`` (BGR or gray uint8) by the criterion of the module docstring;
    ``base`` gives the smallest area floor [px²] and grid g.  Raises :class:`NoSegmentation`
    when every candidate is refused (a blank or uniform frame)."""
    image = check_image(image)
    gray = to_gray(image)
    contrast = _separability(gray)
    tried = [
        _candidate(image, gray, polarity, method, base.min_area, contrast)
        for polarity in POLARITIES
        for method in METHODS
    ]
    usable = sorted((c for c in tried if c.refused is None), key=Candidate.key)
    if not usable:
        reasons = "; ".join(f"{c.polarity}/{c.method}: {c.refused}" for c in tried)
        raise NoSegmentation(f"no polarity and method finds objects in this frame ({reasons})")
    best = usable[0]
    settings = base.model_copy(
        update={
            "polarity": best.polarity,
            "method": best.method,
            "threshold": best.level,
            "min_area": best.min_area,
        }
    )
    return AutoResult(
        SegmentationSettings.model_validate(settings.model_dump()), best, tuple(tried)
    )


def _candidate(
    image: NDArray[np.uint8],
    gray: NDArray[np.uint8],
    polarity: Polarity,
    method: ThresholdMethod,
    floor: float,
    contrast: NDArray[np.float64],
) -> Candidate:
    cfg = SegmentConfig(polarity=polarity, method=method, min_area=floor)
    scale = cfg.scale_for((int(gray.shape[0]), int(gray.shape[1])))
    level = global_level(reduce(gray, scale), method, cfg.threshold)  # as the loop finds it
    fixed = cfg.model_copy(update={"method": ThresholdMethod.FIXED, "threshold": level})
    seg = foreground_mask(image, gray, fixed)
    foreground = float(np.count_nonzero(seg.mask)) / seg.mask.size
    blobs = find_blobs(seg, fixed, (int(gray.shape[0]), int(gray.shape[1])))
    median = float(np.median(blobs.areas)) if len(blobs) else 0.0
    min_area = min(MAX_MIN_AREA, max(floor, round(SPECK_FRACTION * median, 1)))
    kept = fixed.model_copy(update={"min_area": min_area})
    counts = tuple(_count(image, gray, kept, level + d) for d in (-PROBE_LEVELS, 0, PROBE_LEVELS))
    lo, mid, hi = counts
    stability = min(counts) / max(counts) if max(counts) else 0.0
    refused = None
    if foreground > MAX_FOREGROUND:
        refused = f"the foreground covers {foreground:.0%} of the frame: that is the background"
    elif mid == 0:
        refused = "no object"
    return Candidate(
        polarity, method, level, round(foreground, 4), min_area, mid, (lo, mid, hi),
        round(stability, 4), round(float(contrast[level]), 4), refused,
    )  # fmt: skip


def _count(
    image: NDArray[np.uint8], gray: NDArray[np.uint8], cfg: SegmentConfig, level: int
) -> int:
    probe = cfg.model_copy(update={"threshold": min(255, max(0, level))})
    seg = foreground_mask(image, gray, probe)
    return len(find_blobs(seg, probe, (int(gray.shape[0]), int(gray.shape[1]))))


def _separability(gray: NDArray[np.uint8]) -> NDArray[np.float64]:
    """η(t) = σ_B²(t) / σ² for every level t (pixels ≤ t against those above) [0..1]."""
    hist = np.bincount(gray[::2, ::2].ravel(), minlength=256).astype(np.float64)
    p = hist / max(hist.sum(), 1.0)
    levels = np.arange(256, dtype=np.float64)
    w0 = np.cumsum(p)
    m0 = np.cumsum(p * levels)
    mean = m0[-1]
    total = float(np.sum(p * (levels - mean) ** 2))
    w1 = 1.0 - w0
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (mean * w0 - m0) ** 2 / (w0 * w1)
    between = np.nan_to_num(between, nan=0.0, posinf=0.0, neginf=0.0)
    return between / total if total > 0 else np.zeros(256)
