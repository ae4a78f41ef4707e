"""The optical and sensor perturbations of the hard-camera suite (:mod:`hardware.sim.perturb`),
applied by :class:`hardware.sim.render.Renderer` to its gray frame before the sensor noise.

Per frame (:meth:`Optics.optical`): defocus, a Gaussian point-spread function of σ [px], which
multiplies a spatial frequency k [cycles/px] by exp(−2π²σ²k²); then the illumination, the
lamp's drift × the vignetting field (255 levels).  Extra sensor noise is the renderer's own
noise tile, drawn with σ = √(σ₀² + σ²) (:meth:`hardware.sim.render.Renderer`).

Per cell (:meth:`Optics.look`): out of focus, the cell's signal (its difference from the
background) spread by a Gaussian of ``OOF_SIGMA`` × r and scaled by ``OOF_CONTRAST``; or a red
blood cell, the Evans–Fung biconcave disc (Evans & Fung 1972, thickness
h(ρ) = √(1 − ρ²)(c₀ + c₂ρ² + c₄ρ⁴)) seen through absorption, I = I₀·``RBC_RIM``^(h/h_max),
so its rim is darker than its dimple.  Each red cell spins in the image plane and tumbles about
its diameter (its outline an ellipse of axis ratio cos φ, φ from 0 to ``RBC_TILT``); the
outline's long semi-axis is the cell's radius, so the world's disk always bounds it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import StrEnum

import cv2
import numpy as np
from numpy.typing import NDArray

from hardware.sim.perturb import OUT_OF_FOCUS, RBC, RBC_MOTION, Perturbations

U8 = NDArray[np.uint8]
F32 = NDArray[np.float32]

__all__ = ["Look", "Optics", "RbcPose", "biconcave", "draw_rbc", "out_of_focus"]

OOF_SIGMA = 0.35  # an out-of-focus cell's blur σ, × its radius
OOF_CONTRAST = 0.5  # the fraction of its signal it keeps
RBC_RIM = 0.4  # transmission at the red cell's thickest ring
RBC_TILT = math.radians(60.0)  # the largest tumbling angle φ
_EF = (0.81, 7.83, -4.39)  # Evans–Fung c₀, c₂, c₄ [µm] for a 7.82 µm cell


class Look(StrEnum):
    """How one cell is drawn."""

    PLAIN = "plain"
    OUT_OF_FOCUS = "out-of-focus"
    RBC = "rbc"


def _thickness(rho2: F32) -> F32:
    """Evans–Fung thickness at ρ² (0 outside the cell) [µm]."""
    c0, c2, c4 = _EF
    inside = np.clip(1.0 - rho2, 0.0, None)
    return np.asarray(np.sqrt(inside) * (c0 + c2 * rho2 + c4 * rho2 * rho2), np.float32)


_RHO = np.linspace(0.0, 1.0, 2001, dtype=np.float32)
_H_MAX = float(_thickness(_RHO * _RHO).max())


def biconcave(rho: F32) -> F32:
    """The red cell's thickness at radius fraction ρ (0 centre, 1 rim), over its maximum."""
    rho = np.asarray(rho, np.float32)
    return np.asarray(_thickness(rho * rho) / _H_MAX, np.float32)


class RbcPose:
    """A red cell's motion: in-plane angle θ(n) = θ₀ + ω·n [rad] and tumbling angle
    φ(n) = ½·``RBC_TILT``·(1 − cos(Ω·n + ψ)), drawn per cell from the seed."""

    def __init__(self, perturb: Perturbations, cell: int) -> None:
        rng = perturb.rng(RBC_MOTION, cell)
        theta0, spin, tumble, psi, sign = rng.random(5)
        self.theta0, self.psi = math.pi * theta0, 2.0 * math.pi * psi
        self.omega = (0.02 + 0.04 * spin) * (1.0 if sign < 0.5 else -1.0)
        self.tumble = 0.02 + 0.03 * tumble

    def at(self, frame: int) -> tuple[float, float]:
        """(θ [rad], axis ratio cos φ) at ``frame``."""
        phi = 0.5 * RBC_TILT * (1.0 - math.cos(self.tumble * frame + self.psi))
        return self.theta0 + self.omega * frame, math.cos(phi)


def _template(size: int = 257) -> F32:
    """The red cell's darkness 1 − ``RBC_RIM``^(h/h_max) on [−1, 1]², unit radius."""
    t = np.linspace(-1.0, 1.0, size, dtype=np.float32)
    rho2 = t[None, :] ** 2 + t[:, None] ** 2
    return np.asarray(1.0 - np.power(np.float32(RBC_RIM), biconcave(np.sqrt(rho2))), np.float32)


_TEMPLATE = _template()


def draw_rbc(img: U8, centre: tuple[float, float], radius: float, angle: float,
             aspect: float) -> None:  # fmt: skip
    """Darken ``img`` in place by a red cell at ``centre`` [px] (pixel centres at integers),
    long semi-axis ``radius`` [px] along ``angle`` [rad], short one ``aspect`` × radius."""
    box = _box(img, centre, radius + 1.0)
    if box is None:
        return
    x0, y0, x1, y1 = box
    k = (_TEMPLATE.shape[0] - 1) / 2.0  # template px per unit
    c, s = math.cos(angle), math.sin(angle)
    cx, cy = centre[0] - x0, centre[1] - y0
    a, b = k / radius, k / (aspect * radius)
    m = np.array([[c * a, s * a, k - (c * cx + s * cy) * a],
                  [-s * b, c * b, k - (-s * cx + c * cy) * b]])  # fmt: skip
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    dark = cv2.warpAffine(_TEMPLATE, m, (x1 - x0, y1 - y0), flags=flags,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)  # fmt: skip
    patch = img[y0:y1, x0:x1]
    patch[:] = np.clip(patch * (1.0 - dark) + 0.5, 0, 255).astype(np.uint8)


def out_of_focus(img: U8, centre: tuple[float, float], radius: float, sigma: float,
                 contrast: float, draw: Callable[[U8, float, float], None]) -> None:  # fmt: skip
    """Add a cell to ``img`` out of focus: ``draw(patch, cx, cy)`` draws it in focus at the
    patch-local centre; its signal is blurred by ``sigma`` [px] and scaled by ``contrast``,
    so its summed darkness is ``contrast`` × the in-focus one."""
    box = _box(img, centre, radius + 3.0 + 3.0 * sigma)
    if box is None:
        return
    x0, y0, x1, y1 = box
    patch = img[y0:y1, x0:x1]
    focused = patch.copy()
    draw(focused, centre[0] - x0, centre[1] - y0)
    signal = focused.astype(np.float32) - patch.astype(np.float32)
    patch[:] = np.clip(patch + contrast * _smooth(signal, sigma) + 0.5, 0, 255).astype(np.uint8)


def _smooth(signal: F32, sigma: float) -> F32:
    """Gaussian blur of σ [px] (zero outside), computed at 1/k resolution for a wide σ (k ≤ σ/3:
    within half a gray level of the full-resolution blur, at a tenth of its cost)."""
    k = max(1, int(sigma // 3))
    h, w = signal.shape
    small = signal if k == 1 else cv2.resize(signal, (max(1, w // k), max(1, h // k)),
                                             interpolation=cv2.INTER_AREA)  # fmt: skip
    small = cv2.GaussianBlur(small, (0, 0), sigma / k, borderType=cv2.BORDER_CONSTANT)
    if k == 1:
        return np.asarray(small, np.float32)
    return np.asarray(cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR), np.float32)


def _box(img: U8, centre: tuple[float, float], half: float) -> tuple[int, int, int, int] | None:
    h, w = img.shape[:2]
    x0, y0 = max(0, math.floor(centre[0] - half)), max(0, math.floor(centre[1] - half))
    x1, y1 = min(w, math.ceil(centre[0] + half) + 1), min(h, math.ceil(centre[1] + half) + 1)
    return None if x0 >= x1 or y0 >= y1 else (x0, y0, x1, y1)


class Optics:
    """The frame- and cell-level perturbations of one renderer's frames of ``size`` (W, H)."""

    def __init__(self, perturb: Perturbations, size: tuple[int, int]) -> None:
        self.perturb = p = perturb
        w, h = size
        self._vignette: U8 | None = None  # 255 × the field, for a uint8 multiply
        if p.vignette > 0.0:
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
            rho2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
            field = 1.0 - p.vignette * rho2 / 2.0
            self._vignette = np.round(255.0 * field).astype(np.uint8)
        self._poses: dict[int, RbcPose] = {}
        self._looks: dict[int, Look] = {}

    @staticmethod
    def needed(perturb: Perturbations) -> bool:
        """Whether ``perturb`` changes the rendered image at all."""
        p = perturb
        return any((p.defocus, p.drift, p.vignette, p.out_of_focus, p.rbc))

    def look(self, cell: int) -> Look:
        """How cell ``cell`` is drawn (out of focus wins over a red cell)."""
        if cell not in self._looks:
            p = self.perturb
            rbc = Look.RBC if p.chosen(p.rbc, cell, RBC) else Look.PLAIN
            oof = p.chosen(p.out_of_focus, cell, OUT_OF_FOCUS)
            self._looks[cell] = Look.OUT_OF_FOCUS if oof else rbc
        return self._looks[cell]

    def pose(self, cell: int, frame: int) -> tuple[float, float]:
        """Red cell ``cell``'s (angle [rad], axis ratio) at ``frame``."""
        if cell not in self._poses:
            self._poses[cell] = RbcPose(self.perturb, cell)
        return self._poses[cell].at(frame)

    def optical(self, gray: U8, frame: int) -> U8:
        """Defocus, then illumination drift × vignetting, of one gray frame (a new array)."""
        p = self.perturb
        side = 2 * math.ceil(4.0 * p.defocus) + 1  # ±4σ: the transfer function within 0.1 %
        out = gray if p.defocus == 0.0 else cv2.GaussianBlur(gray, (side, side), p.defocus)
        gain = p.illumination(frame)
        if self._vignette is not None:
            return np.asarray(cv2.multiply(out, self._vignette, scale=gain / 255.0), np.uint8)
        if gain == 1.0:
            return np.array(out, dtype=np.uint8)
        return np.asarray(cv2.convertScaleAbs(out, alpha=gain), np.uint8)
