"""Segmentation: BGR frame → binary mask → external contours → boxes (paper Eqs. 1–2).

Grayscale is computed for every frame; HSV only when the HSV-range mode is active (the
paper converts every frame to both, but HSV is unused by the gray modes and costs ~2 ms at
5 MP).  With ``downscale`` > 1 the mask is built on an INTER_AREA-reduced gray image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from backend.vision.config import Polarity, SegmentConfig, ThresholdMethod
from backend.vision.types import VisionError

Mask = NDArray[np.uint8]
MIN_SIDE = 8


@dataclass(frozen=True, slots=True)
class Blobs:
    """Detected blobs at full resolution [px].

    ``bbox`` (N, 4) int x, y, w, h; ``centers`` (N, 2) box centres; ``areas`` (N,) contour
    areas [px²]; ``border`` (N,) whether the box touches the frame edge; ``contours`` in
    mask coordinates (divide-by-``scale`` pixels); ``scale`` the mask's downscale factor.
    """

    bbox: NDArray[np.int64]
    centers: NDArray[np.float64]
    areas: NDArray[np.float64]
    border: NDArray[np.bool_]
    contours: tuple[NDArray[np.int32], ...]
    scale: int

    def __len__(self) -> int:
        return int(self.bbox.shape[0])

    @property
    def diameters(self) -> NDArray[np.float64]:
        """d_i = √(w² + h²) [px] (paper Eq. 1)."""
        wh = self.bbox[:, 2:4].astype(np.float64)
        return np.hypot(wh[:, 0], wh[:, 1])

    def without(self, index: int) -> Blobs:
        keep = np.arange(len(self)) != index
        contours = tuple(c for i, c in enumerate(self.contours) if keep[i])
        return Blobs(
            self.bbox[keep],
            self.centers[keep],
            self.areas[keep],
            self.border[keep],
            contours,
            self.scale,
        )


def u8(array: object) -> NDArray[np.uint8]:
    """View an OpenCV result as a typed uint8 array (no copy when it already is one)."""
    return np.asarray(array, dtype=np.uint8)


def check_image(image: object) -> NDArray[np.uint8]:
    """Validate a camera image: uint8, (H, W, 3) BGR or (H, W) gray, both sides ≥ 8 px."""
    if not isinstance(image, np.ndarray):
        raise VisionError(f"image must be a numpy array, not {type(image).__name__}")
    if image.dtype != np.uint8:
        raise VisionError(f"image dtype must be uint8, not {image.dtype}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise VisionError(f"image must be (H, W, 3) BGR or (H, W) gray, not {image.shape}")
    if min(image.shape[:2]) < MIN_SIDE:
        raise VisionError(f"image is empty or smaller than {MIN_SIDE}x{MIN_SIDE}: {image.shape}")
    return image


def to_gray(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """BGR → grayscale (a gray image is returned unchanged)."""
    if image.ndim == 2:
        return image
    return u8(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))


def reduce(img: NDArray[np.uint8], factor: int) -> NDArray[np.uint8]:
    """Downscale by an integer factor with area averaging (identity for factor 1)."""
    if factor == 1:
        return img
    h, w = img.shape[:2]
    size = (max(1, w // factor), max(1, h // factor))
    return u8(cv2.resize(img, size, interpolation=cv2.INTER_AREA))


@dataclass(frozen=True, slots=True)
class Segmentation:
    """A cleaned binary mask (255 = obstacle) at 1/``scale`` resolution, and the global gray
    ``level`` it was thresholded at (None for adaptive and HSV modes)."""

    mask: Mask
    scale: int
    level: int | None


def foreground_mask(
    image: NDArray[np.uint8], gray: NDArray[np.uint8], cfg: SegmentConfig
) -> Segmentation:
    """Threshold the frame's ``gray`` (:func:`flat_gray`; HSV is converted from ``image`` only
    in the HSV-range mode) and clean it up."""
    s = cfg.scale_for((int(gray.shape[0]), int(gray.shape[1])))
    level = None
    if cfg.polarity is Polarity.HSV_RANGE:
        if image.ndim != 3:
            raise VisionError("the HSV-range mode needs a BGR image")
        hsv = cv2.cvtColor(reduce(image, s), cv2.COLOR_BGR2HSV)
        mask = u8(cv2.inRange(hsv, np.array(cfg.hsv_low), np.array(cfg.hsv_high)))
    else:
        mask, level = _threshold(reduce(gray, s), cfg)
    return Segmentation(_morphology(mask, cfg), s, level)


#: the illumination is estimated on an image reduced to about this many px on its short side
_FLAT_SIDE = 160


def flat_gray(image: NDArray[np.uint8], cfg: SegmentConfig) -> NDArray[np.uint8]:
    """The frame's gray image, flat-fielded (:func:`flatten`) when ``cfg.flat_field_px`` > 0
    and the polarity is a gray level's: what the mask and the robot tracker both see."""
    gray = to_gray(image)
    if not cfg.flat_field_px or cfg.polarity is Polarity.HSV_RANGE:
        return gray
    return flatten(gray, cfg.flat_field_px, cfg.polarity)


def flatten(gray: NDArray[np.uint8], feature_px: float, polarity: Polarity) -> NDArray[np.uint8]:
    """Flat-field correction: ``gray`` divided by its illumination, scaled to the
    illumination's median [gray level].  The illumination is the image with every feature up
    to ``feature_px`` [px] across closed away (dark ones for dark-on-bright, bright ones
    otherwise), estimated on the image reduced to ≈ 160 px on its short side and smoothed
    there, so a vignette or a drift of the lamp divides out and a global threshold (and the
    robot tracker's windows) see the features as they would under an even lamp."""
    h, w = gray.shape
    f = max(1, min(h, w) // _FLAT_SIDE)
    small = reduce(gray, f)
    side = 2 * math.ceil(0.5 * feature_px / f) + 1
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (side, side))
    op = cv2.MORPH_CLOSE if polarity is Polarity.DARK_ON_BRIGHT else cv2.MORPH_OPEN
    smooth = (side // 2) | 1  # the closing leaves plateaus of its element's shape
    light = np.maximum(cv2.blur(cv2.morphologyEx(small, op, k), (smooth, smooth)), 1)
    level = float(np.median(light))
    light = cv2.resize(light, (w, h), interpolation=cv2.INTER_LINEAR)
    return u8(cv2.divide(gray, light, scale=level))


def _threshold(gray: NDArray[np.uint8], cfg: SegmentConfig) -> tuple[Mask, int | None]:
    kind = cv2.THRESH_BINARY_INV if cfg.polarity is Polarity.DARK_ON_BRIGHT else cv2.THRESH_BINARY
    if cfg.method is ThresholdMethod.ADAPTIVE:
        c = cfg.adaptive_c if cfg.polarity is Polarity.DARK_ON_BRIGHT else -cfg.adaptive_c
        block = cfg.adaptive_block
        mask = cv2.adaptiveThreshold(gray, 255, cv2.ADAPTIVE_THRESH_MEAN_C, kind, block, c)
        return u8(mask), None
    level = global_level(gray, cfg.method, cfg.threshold)
    return u8(cv2.threshold(gray, level, 255, kind)[1]), level


def global_level(gray: NDArray[np.uint8], method: ThresholdMethod, threshold: int) -> int:
    """The frame's global threshold [gray level]: ``threshold`` for the fixed method, else
    Otsu's or the triangle method's on ``gray``."""
    if method is ThresholdMethod.OTSU:
        return otsu_level(gray)
    if method is ThresholdMethod.TRIANGLE:
        return triangle_level(gray)
    return threshold


def otsu_level(gray: NDArray[np.uint8]) -> int:
    """Otsu's threshold from a subsampled histogram (every 4th row and column) [gray level]."""
    return _auto_level(gray, cv2.THRESH_OTSU)


def triangle_level(gray: NDArray[np.uint8]) -> int:
    """The triangle method's threshold (Zack et al. 1977) from the same subsampled histogram
    [gray level]: the level farthest from the line joining the histogram's peak to its far
    end, which suits a large background peak with a small tail of objects."""
    return _auto_level(gray, cv2.THRESH_TRIANGLE)


def _auto_level(gray: NDArray[np.uint8], flag: int) -> int:
    sample = np.ascontiguousarray(gray[::4, ::4])
    level, _ = cv2.threshold(sample, 0, 255, cv2.THRESH_BINARY + flag)
    return int(level)


def _morphology(mask: Mask, cfg: SegmentConfig) -> Mask:
    if cfg.open_px:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.open_px + 1,) * 2)
        mask = u8(cv2.morphologyEx(mask, cv2.MORPH_OPEN, k))
    if cfg.close_px:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.close_px + 1,) * 2)
        mask = u8(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k))
    return mask


def find_blobs(seg: Segmentation, cfg: SegmentConfig, frame_shape: tuple[int, int]) -> Blobs:
    """External contours of the mask (holes ignored), filtered by area, boxes at full res."""
    s = seg.scale
    contours, _ = cv2.findContours(seg.mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return empty_blobs(s)
    rects = np.array([cv2.boundingRect(c) for c in contours], dtype=np.int64).reshape(-1, 4)
    areas = np.array([cv2.contourArea(c) for c in contours], dtype=np.float64) * s * s
    # contourArea of a thin contour can be ~0; never let it fall below the pixel count bound
    areas = np.maximum(areas, rects[:, 2] * rects[:, 3] * (s * s) * 0.25)
    max_area = cfg.max_area_fraction * frame_shape[0] * frame_shape[1]
    keep = (areas >= cfg.min_area) & (areas <= max_area)
    idx = np.flatnonzero(keep)
    return _blobs_from(
        rects[idx] * s,
        areas[idx],
        tuple(np.asarray(contours[int(i)], np.int32) for i in idx),
        s,
        frame_shape,
    )


def _blobs_from(
    bbox: NDArray[np.int64],
    areas: NDArray[np.float64],
    contours: tuple[NDArray[np.int32], ...],
    scale: int,
    frame_shape: tuple[int, int],
) -> Blobs:
    h, w = frame_shape
    x0, y0, bw, bh = bbox.T
    centers = np.stack([x0 + (bw - 1) / 2.0, y0 + (bh - 1) / 2.0], axis=1).astype(np.float64)
    border = (x0 <= 0) | (y0 <= 0) | (x0 + bw >= w - scale + 1) | (y0 + bh >= h - scale + 1)
    return Blobs(bbox, centers, areas, border, contours, scale)


def empty_blobs(scale: int = 1) -> Blobs:
    return Blobs(
        np.zeros((0, 4), np.int64),
        np.zeros((0, 2)),
        np.zeros(0),
        np.zeros(0, np.bool_),
        (),
        scale,
    )
