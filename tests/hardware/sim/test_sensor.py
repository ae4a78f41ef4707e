"""The simulated camera's settings (issue #17): exposure sets brightness and motion smear, gain
sets brightness and noise; a setting it does not have, or a value out of range, is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.protocols import Camera, CameraSettings, UnsupportedSetting
from hardware.sim.camera import SIM_LIMITS, SimCamera
from hardware.sim.render import NOMINAL_EXPOSURE_MS, RenderConfig, Renderer, Sensor
from hardware.sim.scenes import open_field
from hardware.sim.world import World


def _scene(seed: int = 0) -> World:
    return open_field(seed, size=(400, 300), n_dynamic=6, n_static=1, radius_range=(10, 20),
                      robot_radius=10.0, robot_speed=4.0).world  # fmt: skip


def _gray(image: np.ndarray) -> np.ndarray:
    return image[..., 0].astype(np.float64)


def test_the_nominal_sensor_renders_the_frame_as_before() -> None:
    world = _scene()
    snap = world.step()
    plain = Renderer.for_world(world).render(snap)
    nominal = Renderer.for_world(world).render(snap, Sensor())
    np.testing.assert_array_equal(plain, nominal)


@pytest.mark.parametrize("factor", [0.25, 0.5, 0.8])
def test_brightness_scales_with_exposure_and_with_gain(factor: float) -> None:
    """Unsaturated, the signal is linear in exposure × gain (noise has zero mean)."""
    world = _scene()
    snap = world.step()
    base = _gray(Renderer.for_world(world).render(snap)).mean()
    exposed = Sensor(exposure_ms=NOMINAL_EXPOSURE_MS * factor)
    by_exposure = _gray(Renderer.for_world(world).render(snap, exposed)).mean()
    assert by_exposure / base == pytest.approx(factor, rel=0.02)
    # a gain of 20·log10(1/factor) dB on top brings the brightness back
    gained = Sensor(exposure_ms=NOMINAL_EXPOSURE_MS * factor, gain_db=-20 * math.log10(factor))
    back = _gray(Renderer.for_world(world).render(snap, gained)).mean()
    assert back / base == pytest.approx(1.0, rel=0.02)


def test_gain_amplifies_the_noise_as_well_as_the_signal() -> None:
    """A quarter of the exposure at +12 dB is as bright as the nominal frame and four times as
    noisy; the noise is measured as the difference of two noise seeds over the same scene."""
    world = _scene()
    snap = world.step()

    def noise(sensor: Sensor) -> tuple[float, float]:
        a, b = (_gray(Renderer.for_world(world, RenderConfig(seed=k)).render(snap, sensor))
                for k in (1, 2))  # fmt: skip
        return a.mean(), float((a - b)[20:-20, 20:-20].std())

    quarter = Sensor(exposure_ms=NOMINAL_EXPOSURE_MS / 4, gain_db=20 * math.log10(4.0))
    (mean0, noise0), (mean1, noise1) = noise(Sensor()), noise(quarter)
    assert mean1 == pytest.approx(mean0, rel=0.02)
    assert noise1 / noise0 == pytest.approx(4.0, rel=0.1)


def test_a_long_exposure_smears_moving_cells() -> None:
    """A cell that moves between frames leaves a ghost at a long exposure (as bright overall
    as the nominal frame), and nothing changes where nothing moved."""
    world = _scene()
    short, long = Renderer.for_world(world), Renderer.for_world(world)
    sensor = Sensor(exposure_ms=40.0, gain_db=-20 * math.log10(20.0))
    assert sensor.smear == pytest.approx((40.0 - NOMINAL_EXPOSURE_MS) / 80.0)
    first = world.step()
    short.render(first)
    long.render(first, sensor)
    second = world.step()
    moved = [math.dist(p, q) for p, q in zip(first.obstacle_pos, second.obstacle_pos, strict=True)]
    assert max(moved) > 1.0, "the scene's dynamic cells move"
    diff = np.abs(_gray(long.render(second, sensor)) - _gray(short.render(second)))
    assert diff.max() > 40.0  # a ghost where a cell was
    assert np.median(diff) < 6.0


def test_the_sim_camera_has_exposure_and_gain_and_refuses_the_rest() -> None:
    cam = SimCamera(_scene(), Renderer.for_world(_scene()), mode="lockstep")
    _: Camera = cam  # the twin is a Camera (mypy strict checks it)
    assert set(cam.limits()) == {"exposure_ms", "gain_db"} == set(SIM_LIMITS)
    assert cam.settings() == CameraSettings(exposure_ms=NOMINAL_EXPOSURE_MS, gain_db=0.0)
    before = _gray(cam.read(1.0).image).mean()
    assert cam.configure(CameraSettings(exposure_ms=1.0)).exposure_ms == 1.0
    assert _gray(cam.read(1.0).image).mean() == pytest.approx(before / 2, rel=0.05)
    with pytest.raises(UnsupportedSetting, match="does not support fps"):
        cam.configure(CameraSettings(fps=30.0))
    with pytest.raises(UnsupportedSetting, match="auto_exposure"):
        cam.configure(CameraSettings(auto_exposure=True))
    with pytest.raises(ValueError, match="outside"):
        cam.configure(CameraSettings(gain_db=30.0))
    with pytest.raises(ValueError, match="finite"):
        cam.configure(CameraSettings(exposure_ms=math.nan))
    with pytest.raises(UnsupportedSetting):  # refused whole: the valid part is not applied
        cam.configure(CameraSettings(exposure_ms=3.0, fps=30.0))
    assert cam.settings().exposure_ms == 1.0
    cam.close()
