"""Grid discretisation of noncircular obstacles and boundaries (paper Fig. 2D).

The bounding box is cut into g×g cells; cells holding contour pixels are kept, connected
cells (8-neighbourhood) form sub-contours, and each cell gets the safety radius
r_cell = ½·√2·g + R (+ δ_i for an inflated obstacle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from backend.vision.config import CellConfig
from backend.vision.segment import Blobs


@dataclass(frozen=True, slots=True)
class Cells:
    """Kept cells of one contour: centres (K, 2) [px], group labels (K,), side ``g`` [px]."""

    centers: NDArray[np.float64]
    groups: NDArray[np.int32]
    g: int

    def radius(self, robot_radius: float, inflation: float = 0.0) -> float:
        """r_cell = ½·√2·g + R + δ [px]."""
        return 0.5 * math.sqrt(2.0) * self.g + robot_radius + inflation


def select_for_cells(blobs: Blobs, cfg: CellConfig) -> NDArray[np.bool_]:
    """Which blobs to discretise: elongated, large or touching the frame border."""
    wh = blobs.bbox[:, 2:4].astype(np.float64)
    aspect = wh.max(axis=1) / np.maximum(wh.min(axis=1), 1.0)
    pick = np.zeros(len(blobs), np.bool_)
    if cfg.elongated:
        pick |= aspect >= cfg.min_aspect
    if cfg.large:
        pick |= blobs.areas >= cfg.min_area
    if cfg.border:
        pick |= blobs.border
    return pick


def discretise(contour: NDArray[np.int32], scale: int, cfg: CellConfig) -> Cells:
    """Cells of side ≈ ``cfg.g`` [px] covering ``contour`` (given in 1/``scale`` mask pixels).

    The grid side is rounded to whole mask pixels, so the effective g is a multiple of scale.
    """
    gs = max(1, round(cfg.g / scale))
    xs, ys, ws, hs = cv2.boundingRect(contour)
    rows, cols = -(-hs // gs), -(-ws // gs)
    canvas = np.zeros((rows * gs, cols * gs), np.uint8)
    thickness = cv2.FILLED if cfg.filled else 1
    cv2.drawContours(canvas, [contour - np.array([xs, ys], np.int32)], -1, 1, thickness)
    occupied = canvas.reshape(rows, gs, cols, gs).any(axis=(1, 3))
    _, labels = cv2.connectedComponents(np.asarray(occupied, np.uint8), connectivity=8)
    r, c = np.nonzero(occupied)
    g_full = gs * scale
    half = (g_full - 1) / 2.0
    centers = np.stack([(xs + c * gs) * scale + half, (ys + r * gs) * scale + half], axis=1).astype(
        np.float64
    )
    groups = (labels[r, c] - 1).astype(np.int32)
    return Cells(centers, groups, g_full)
