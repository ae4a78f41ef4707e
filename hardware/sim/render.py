"""Simulated bright-field microscope: world snapshot → BGR uint8 frame.

The look follows the paper's bright-field frames (Figs. 7, 8F, S5): a bright, slightly
uneven, slightly blurred background; cells as dark discs with a thin bright halo (phase
ring) and a lighter centre; vessel walls as dark bands; the Janus bead half dark (Ni cap)
and half bright (silica), the cap facing the rotation axis azimuth α.  Additive Gaussian
sensor noise is drawn from a precomputed seeded tile at a per-frame offset derived from
(seed, frame), so a frame is a pure function of (snapshot, config), and of the previous
snapshot when a long exposure smears motion (:class:`Sensor`).

Speed: the static part (illumination, walls, outside of the vessel) is rendered and blurred
once; per frame we copy it, draw ~3 anti-aliased circles per object with OpenCV, blur 3×3,
add the noise slice and expand gray → BGR.  A rectangular obstacle (Fig. S9B) has the cells'
look in its own shape: a bright halo band of ``halo_px``, the dark body and a lighter core of
0.45 × its sides, each an anti-aliased filled polygon, under the same blur, optics and noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from hardware.sim.optics import OOF_CONTRAST, OOF_SIGMA, Look, Optics, draw_rbc, out_of_focus
from hardware.sim.perturb import Perturbations
from hardware.sim.rects import Rects
from hardware.sim.world import World, WorldSnapshot

U8 = NDArray[np.uint8]

__all__ = ["NOMINAL_EXPOSURE_MS", "RenderConfig", "Renderer", "Sensor"]

_SHIFT = 4  # cv2 fixed-point sub-pixel bits
_ONE = 1 << _SHIFT


@dataclass(frozen=True, slots=True)
class RenderConfig:
    """Renderer settings.  ``scale`` = image px per world px; intensities are 8-bit gray;
    ``perturb``: the hard-camera suite's perturbations (:mod:`hardware.sim.perturb`)."""

    scale: float = 1.0
    seed: int = 0
    background: int = 205
    vignette: float = 0.10
    outside: int = 170
    wall: int = 55
    cell: int = 70
    cell_centre: int = 110
    halo: int = 245
    halo_px: float = 2.0
    robot_dark: int = 30
    robot_bright: int = 235
    noise_sigma: float = 4.0
    blur_sigma: float = 1.2
    perturb: Perturbations = field(default_factory=Perturbations)


#: The exposure the renderer's intensities stand for [ms]: short enough to freeze motion (a
#: cell at 4 px/frame of 40 ms smears 0.2 px).
NOMINAL_EXPOSURE_MS = 2.0


@dataclass(frozen=True, slots=True)
class Sensor:
    """The simulated camera's settings for one frame: exposure [ms], gain [dB], and the frame
    period Δ [ms] (the world's time step) over which motion smears."""

    exposure_ms: float = NOMINAL_EXPOSURE_MS
    gain_db: float = 0.0
    period_ms: float = 40.0

    @property
    def nominal(self) -> bool:
        return self.exposure_ms == NOMINAL_EXPOSURE_MS and self.gain_db == 0.0

    @property
    def gain(self) -> float:
        """The gain as a factor (20 dB per decade of amplitude)."""
        return float(10.0 ** (self.gain_db / 20.0))

    @property
    def smear(self) -> float:
        """The previous frame's weight in this one, 0..½."""
        return min(0.5, max(0.0, (self.exposure_ms - NOMINAL_EXPOSURE_MS) / (2 * self.period_ms)))


class Renderer:
    """Renders :class:`WorldSnapshot` s of a world of ``world_size`` (W, H) [world px]."""

    def __init__(
        self,
        world_size: tuple[int, int],
        config: RenderConfig | None = None,
        *,
        wall: U8 | None = None,
        lumen: U8 | None = None,
    ) -> None:
        self.config = cfg = config or RenderConfig()
        self.size = (
            max(1, round(world_size[0] * cfg.scale)),
            max(1, round(world_size[1] * cfg.scale)),
        )
        self._static = self._build_static(wall, lumen)
        self._noise = self._build_noise()
        self._optics = Optics(cfg.perturb, self.size) if Optics.needed(cfg.perturb) else None
        self._previous: U8 | None = None  # the last frame's signal, for motion smear

    @classmethod
    def for_world(cls, world: World, config: RenderConfig | None = None) -> Renderer:
        """Renderer for ``world`` (walls and lumen taken from its phantom, if any)."""
        ph = world.phantom
        if ph is None:
            return cls(world.size, config)
        return cls(world.size, config, wall=ph.wall, lumen=ph.lumen)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.size[1], self.size[0], 3)

    def render(self, snap: WorldSnapshot, sensor: Sensor | None = None) -> U8:
        """BGR uint8 image (H, W, 3) of ``snap``, taken with ``sensor`` (None: the nominal
        one, :data:`NOMINAL_EXPOSURE_MS` at 0 dB, which the intensities above stand for).

        The sensor model: the signal scales with exposure × gain and saturates at 255; the
        noise scales with the gain; motion smears over the exposure, modelled as the blend
        of this frame with the previous one (weight (e − e₀) / 2Δ, at most ½: an exposure of
        the whole frame period Δ averages the object's positions between the two frames)."""
        img = self._static.copy()
        for i, ((x, y), r) in enumerate(zip(snap.obstacle_pos, snap.obstacle_radius, strict=True)):
            self._draw_cell(img, i, x, y, r, snap.frame)
        if snap.rects.n:
            self._rects(img, snap.rects, len(snap.obstacle_pos), snap.frame)
        self._robot(img, snap)
        blurred = cv2.GaussianBlur(img, (3, 3), 0.7, dst=img)
        noise = self._noise_slice(snap.frame)
        if self._optics is not None:  # the hard-camera suite: optics before the sensor
            blurred = img = self._optics.optical(np.asarray(blurred, np.uint8), snap.frame)
        previous, smear = self._previous, 0.0 if sensor is None else sensor.smear
        self._previous = (
            np.array(blurred, dtype=np.uint8) if smear > 0.0 else None
        )  # while it smears
        if sensor is None or sensor.nominal:
            cv2.add(blurred, noise, dst=img, dtype=cv2.CV_8U)
            return np.asarray(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
        signal = blurred.astype(np.float32)
        if previous is not None:
            signal = (1.0 - smear) * signal + smear * previous.astype(np.float32)
        gain = sensor.gain
        out = signal * np.float32(gain * sensor.exposure_ms / NOMINAL_EXPOSURE_MS)
        out += noise.astype(np.float32) * np.float32(gain)
        gray = np.clip(out, 0.0, 255.0).astype(np.uint8)
        return np.asarray(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR), dtype=np.uint8)

    def _pt(self, x: float, y: float) -> tuple[int, int]:
        s = self.config.scale * _ONE
        return (round(x * s), round(y * s))

    def _rad(self, r: float) -> int:
        return max(1, round(r * self.config.scale * _ONE))

    def _draw_cell(self, img: U8, i: int, x: float, y: float, r: float, frame: int) -> None:
        """Cell ``i`` in its look: plain, or (with perturbations) out of focus or a red cell."""
        optics = self._optics
        look = Look.PLAIN if optics is None else optics.look(i)
        if optics is None or look is Look.PLAIN:
            self._cell(img, x, y, r)
            return
        s = self.config.scale
        centre, radius = (x * s, y * s), r * s
        if look is Look.RBC:
            draw_rbc(img, centre, radius, *optics.pose(i, frame))
            return

        def draw(patch: U8, cx: float, cy: float) -> None:
            self._cell(patch, cx / s, cy / s, r)

        out_of_focus(img, centre, radius, OOF_SIGMA * radius, OOF_CONTRAST, draw)

    def _cell(self, img: U8, x: float, y: float, r: float) -> None:
        cfg, c = self.config, self._pt(x, y)
        aa = cv2.LINE_AA
        cv2.circle(img, c, self._rad(r + cfg.halo_px / cfg.scale), cfg.halo, -1, aa, _SHIFT)
        cv2.circle(img, c, self._rad(r), cfg.cell, -1, aa, _SHIFT)
        cv2.circle(img, c, self._rad(0.45 * r), cfg.cell_centre, -1, aa, _SHIFT)

    def _rects(self, img: U8, rects: Rects, first: int, frame: int) -> None:
        """The rectangles, obstacle indices ``first``…; out of focus in the hard-camera suite
        (a red-cell look does not apply to a rectangle: it is drawn plain)."""
        cfg, optics = self.config, self._optics
        s = cfg.scale
        for k in range(rects.n):
            one = rects.pick(k)
            if optics is None or optics.look(first + k) is not Look.OUT_OF_FOCUS:
                self._rect(img, one, 0.0, 0.0)
                continue
            x, y = rects.pos[k]
            radius = float(rects.circumradius[k]) * s

            def draw(patch: U8, cx: float, cy: float, one: Rects = one, x: float = x,
                     y: float = y) -> None:  # fmt: skip
                self._rect(patch, one, cx / s - x, cy / s - y)

            out_of_focus(img, (x * s, y * s), radius, OOF_SIGMA * radius, OOF_CONTRAST, draw)

    def _rect(self, img: U8, one: Rects, dx: float, dy: float) -> None:
        """One rectangle (a one-element :class:`Rects`) shifted by (dx, dy) [world px]."""
        cfg = self.config
        aa, shift = cv2.LINE_AA, np.array([dx, dy])
        halo = cfg.halo_px / cfg.scale
        for grow, scale, shade in ((halo, 1.0, cfg.halo), (0.0, 1.0, cfg.cell),
                                   (0.0, 0.45, cfg.cell_centre)):  # fmt: skip
            part = Rects(one.pos + shift, one.vel, scale * one.half + grow, one.angle, one.static)
            pts = np.round(part.corners()[0] * cfg.scale * _ONE).astype(np.int32)
            cv2.fillConvexPoly(img, pts, shade, aa, _SHIFT)

    def _robot(self, img: U8, snap: WorldSnapshot) -> None:
        cfg = self.config
        c, rad = self._pt(*snap.robot_pos), self._rad(snap.robot_radius)
        cap = math.degrees(snap.command.alpha)  # Ni cap faces the rotation-axis azimuth
        axes = (rad, rad)
        aa = cv2.LINE_AA
        cv2.ellipse(img, c, axes, cap, -90, 90, cfg.robot_dark, -1, aa, _SHIFT)
        cv2.ellipse(img, c, axes, cap, 90, 270, cfg.robot_bright, -1, aa, _SHIFT)
        cv2.circle(img, c, rad, cfg.robot_dark, max(1, round(cfg.scale)), aa, _SHIFT)

    def _build_static(self, wall: U8 | None, lumen: U8 | None) -> U8:
        """Illumination with vignetting; tissue outside the vessel; dark wall band; blurred."""
        cfg = self.config
        w, h = self.size
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
        img = cfg.background * (1.0 - cfg.vignette * r2 / 2.0)
        band = self._resize_mask(wall)
        inside = self._resize_mask(lumen)
        if band is not None and inside is not None:
            outside = ~band & ~inside
            img[outside] *= cfg.outside / cfg.background
        if band is not None:
            img[band] = cfg.wall
        img = cv2.GaussianBlur(img, (0, 0), cfg.blur_sigma)
        return np.clip(img, 0, 255).astype(np.uint8)

    def _resize_mask(self, mask: U8 | None) -> NDArray[np.bool_] | None:
        if mask is None:
            return None
        return cv2.resize(mask, self.size, interpolation=cv2.INTER_NEAREST) > 0

    def _build_noise(self) -> NDArray[np.int16]:
        """The noise tile: σ₀ = ``noise_sigma``, or √(σ₀² + σ²) with the perturbations' extra
        sensor noise σ (the same pattern, scaled)."""
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        w, h = self.size
        sigma = math.hypot(cfg.noise_sigma, cfg.perturb.noise)
        tile = rng.normal(0.0, sigma, size=(h + 64, w + 64))
        return np.round(tile).astype(np.int16)

    def _noise_slice(self, frame: int) -> NDArray[np.int16]:
        w, h = self.size
        ox, oy = np.random.default_rng([self.config.seed, frame]).integers(0, 64, size=2)
        return self._noise[oy : oy + h, ox : ox + w]
