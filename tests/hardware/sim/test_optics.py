"""The hard-camera suite's optics on known answers: defocus attenuates a grating of k cycles/px
by exp(−2π²σ²k²), vignetting darkens the corners by the stated fraction, the lamp's drift scales
the mean, extra noise adds in quadrature, an out-of-focus cell keeps the stated share of its
darkness, red cells are biconcave and spin and tumble as their pose says; the same seed renders
the same frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.sim.optics import (
    OOF_CONTRAST,
    RBC_TILT,
    Look,
    Optics,
    RbcPose,
    biconcave,
    draw_rbc,
    out_of_focus,
)
from hardware.sim.perturb import Perturbations
from hardware.sim.render import RenderConfig, Renderer
from hardware.sim.scenes import open_field
from hardware.sim.world import World


def _world(seed: int = 0) -> World:
    return open_field(seed, size=(400, 300), n_dynamic=6, n_static=1, radius_range=(12, 20),
                      robot_radius=10.0, robot_speed=4.0).world  # fmt: skip


def _gray(image: np.ndarray) -> np.ndarray:
    return image[..., 0].astype(np.float64)


@pytest.mark.parametrize("sigma", [1.5, 2.5, 4.0])
def test_defocus_attenuates_a_grating_by_the_gaussian_transfer_function(sigma: float) -> None:
    k = 1 / 16  # cycles/px
    x = np.arange(512)
    grating = np.round(128 + 100 * np.sin(2 * np.pi * k * x)).astype(np.uint8)[None, :]
    image = np.repeat(grating, 64, axis=0)
    out = Optics(Perturbations(defocus=sigma), (512, 64)).optical(image, 0)

    def amplitude(a: np.ndarray) -> float:
        row = a[32, 64:448].astype(np.float64)  # 24 whole periods, away from the borders
        return float(np.abs(np.fft.rfft(row - row.mean()))[24])

    expected = math.exp(-2 * math.pi**2 * sigma**2 * k**2)
    assert amplitude(out) / amplitude(image) == pytest.approx(expected, abs=0.006)


def test_a_defocused_render_is_the_clean_render_blurred_and_loses_high_frequencies() -> None:
    """Without sensor noise, defocus σ = 2 px is the clean frame through the Gaussian PSF, and
    its energy at 0.08 cycles/px falls by exp(−4π²σ²k²) ≈ 0.36."""
    import cv2

    world = _world()
    snap = world.step()
    quiet = RenderConfig(noise_sigma=0.0)
    clean = _gray(Renderer.for_world(world, quiet).render(snap))
    defocused = RenderConfig(noise_sigma=0.0, perturb=Perturbations(defocus=2.0))
    blurred = Renderer.for_world(world, defocused)
    out = _gray(blurred.render(snap))
    ref = cv2.GaussianBlur(clean.astype(np.uint8), (17, 17), 2.0)  # ±4σ
    assert np.array_equal(out.astype(np.uint8), ref)
    f_clean, f_out = np.fft.fft2(clean - clean.mean()), np.fft.fft2(out - out.mean())
    ky, kx = np.meshgrid(np.fft.fftfreq(300), np.fft.fftfreq(400), indexing="ij")
    band = np.abs(np.hypot(kx, ky) - 0.08) < 0.005
    ratio = (np.abs(f_out[band]) ** 2).sum() / (np.abs(f_clean[band]) ** 2).sum()
    assert ratio == pytest.approx(math.exp(-4 * math.pi**2 * 4.0 * 0.08**2), rel=0.1)


@pytest.mark.parametrize("v", [0.1, 0.4, 0.8])
def test_vignetting_darkens_the_corners_by_the_stated_fraction(v: float) -> None:
    image = np.full((300, 400), 200, np.uint8)
    out = Optics(Perturbations(vignette=v), (400, 300)).optical(image, 0).astype(np.float64)
    for corner in (out[0, 0], out[0, -1], out[-1, 0], out[-1, -1]):
        assert corner / 200 == pytest.approx(1 - v, abs=0.015)  # the last pixel is ρ² < 2
    assert out[150, 200] == 200
    assert out[0, 200] / 200 == pytest.approx(1 - v / 2, abs=0.01)  # ρ² = 1 on an edge's middle


def test_the_lamp_drift_scales_the_whole_frame() -> None:
    p = Perturbations(drift=0.3, drift_period=40.0, seed=2)
    optics = Optics(p, (40, 30))
    for frame in range(0, 40, 5):
        out = optics.optical(np.full((30, 40), 100, np.uint8), frame)
        assert out.mean() == pytest.approx(100 * p.illumination(frame), abs=0.51)


def test_extra_sensor_noise_adds_in_quadrature_to_the_renderers_own() -> None:
    world = _world()
    snap = world.step()
    quiet = _gray(Renderer.for_world(world, RenderConfig(noise_sigma=0.0)).render(snap))
    noisy = _gray(
        Renderer.for_world(world, RenderConfig(perturb=Perturbations(noise=12.0))).render(snap)
    )
    background = (quiet > 150) & (quiet < 215)  # no clipping at 0 or 255
    assert (noisy - quiet)[background].std() == pytest.approx(math.hypot(4.0, 12.0), rel=0.05)


def test_an_out_of_focus_cell_keeps_the_stated_share_of_its_darkness_spread_out() -> None:
    import cv2

    def draw(patch: np.ndarray, cx: float, cy: float) -> None:
        cv2.circle(patch, (round(cx), round(cy)), 20, 60, -1)

    focused = np.full((200, 200), 200, np.uint8)
    draw(focused, 100, 100)
    blurred = np.full((200, 200), 200, np.uint8)
    out_of_focus(blurred, (100.0, 100.0), 20.0, 7.0, 0.5, draw)
    dark_focused = (200.0 - focused).sum()
    assert (200.0 - blurred).sum() == pytest.approx(0.5 * dark_focused, rel=0.01)
    assert 200 - int(blurred.min()) < 0.5 * (200 - 60)  # the peak is spread, not just halved


def test_out_of_focus_cells_in_a_render_are_fainter() -> None:
    world = _world()
    snap = world.step()
    clean = _gray(Renderer.for_world(world).render(snap))
    blurry = RenderConfig(perturb=Perturbations(out_of_focus=1.0))
    faint = _gray(Renderer.for_world(world, blurry).render(snap))
    for (x, y), r in zip(snap.obstacle_pos, snap.obstacle_radius, strict=True):
        ix, iy = round(x), round(y)
        if r + 2 < x < 398 - r and r + 2 < y < 298 - r:
            darkness = 205 - clean[iy, ix - round(0.7 * r)]  # on the dark ring
            assert 205 - faint[iy, ix - round(0.7 * r)] < OOF_CONTRAST * darkness + 12


def test_a_red_cell_is_biconcave_darkest_on_its_ring() -> None:
    assert biconcave(np.array([0.0], np.float32))[0] == pytest.approx(0.313, abs=0.01)
    assert biconcave(np.array([1.0], np.float32))[0] == 0.0
    image = np.full((121, 121), 200, np.uint8)
    draw_rbc(image, (60.0, 60.0), 50.0, 0.3, 1.0)
    profile = image[60, 60:112].astype(np.float64)  # centre to beyond the rim
    ring = int(np.argmin(profile))
    rho = np.linspace(0, 1, 1001, dtype=np.float32)
    assert ring / 50 == pytest.approx(float(rho[np.argmax(biconcave(rho))]), abs=0.03)
    assert profile[0] > profile[ring] + 40  # the dimple is lighter than the ring
    assert profile[0] == pytest.approx(
        200 * 0.4 ** float(biconcave(np.array([0], np.float32))[0]), abs=1
    )
    assert profile[51] == 200  # outside the cell


def _orientation(image: np.ndarray) -> tuple[float, float]:
    """(long-axis angle mod π, axis ratio) of the image's darkness, from its second moments."""
    w = 200.0 - image.astype(np.float64)
    yy, xx = np.mgrid[0 : image.shape[0], 0 : image.shape[1]]
    m = w.sum()
    cx, cy = (w * xx).sum() / m, (w * yy).sum() / m
    cov = np.cov(np.stack([(xx - cx).ravel(), (yy - cy).ravel()]), aweights=w.ravel())
    values, vectors = np.linalg.eigh(cov)
    angle = math.atan2(vectors[1, 1], vectors[0, 1]) % math.pi
    return angle, math.sqrt(values[0] / values[1])


def test_red_cells_spin_and_tumble_as_their_pose_says() -> None:
    pose = RbcPose(Perturbations(rbc=1.0, seed=4), cell=3)
    angles, ratios = [], []
    for frame in (0, 30, 60, 90):
        angle, ratio = pose.at(frame)
        image = np.full((141, 141), 200, np.uint8)
        draw_rbc(image, (70.0, 70.0), 50.0, angle, ratio)
        measured, measured_ratio = _orientation(image)
        diff = (measured - angle % math.pi + math.pi / 2) % math.pi - math.pi / 2
        if ratio < 0.95:  # a near-circle has no long axis to measure
            assert abs(diff) < math.radians(2)
        assert measured_ratio == pytest.approx(ratio, abs=0.03)
        angles.append(angle)
        ratios.append(ratio)
    spin = abs(angles[1] - angles[0])
    assert spin == pytest.approx(30 * abs(pose.omega), rel=1e-9) and spin > 0.5
    over_time = [pose.at(k)[1] for k in range(400)]
    assert min(over_time) == pytest.approx(math.cos(RBC_TILT), abs=0.01) and max(over_time) > 0.99


def test_looks_follow_the_fractions_and_out_of_focus_wins() -> None:
    optics = Optics(Perturbations(out_of_focus=1.0, rbc=1.0), (10, 10))
    assert {optics.look(i) for i in range(50)} == {Look.OUT_OF_FOCUS}
    assert {Optics(Perturbations(rbc=1.0), (10, 10)).look(i) for i in range(50)} == {Look.RBC}
    assert {Optics(Perturbations(), (10, 10)).look(i) for i in range(50)} == {Look.PLAIN}


SUITE = Perturbations(defocus=1.5, drift=0.2, vignette=0.3, noise=6, out_of_focus=0.3, rbc=0.5)


def test_the_same_seed_renders_the_same_frames_and_another_seed_others() -> None:
    def frames(seed: int) -> list[np.ndarray]:
        world = _world(1)
        renderer = Renderer.for_world(world, RenderConfig(perturb=SUITE.with_seed(seed)))
        return [renderer.render(world.step()) for _ in range(4)]

    a, b, c = frames(5), frames(5), frames(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_the_clean_camera_renders_exactly_as_before() -> None:
    world = _world()
    snap = world.step()
    plain = Renderer.for_world(world).render(snap)
    clean = Renderer.for_world(world, RenderConfig(perturb=Perturbations(drop=0.5, latency=3)))
    assert np.array_equal(plain, clean.render(snap))  # transport perturbations draw nothing
