"""Renderer, SimCamera and SimCoils."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from hardware.protocols import Camera, CameraTimeout, CoilDriver, DeviceFault, FieldCommand
from hardware.sim.camera import SimCamera
from hardware.sim.coils import SimCoils
from hardware.sim.render import RenderConfig, Renderer
from hardware.sim.scenes import Scene, open_field, vascular_phantom


def _small_scene(seed: int = 0) -> Scene:  # 400×300 px arena, a few cells
    return open_field(seed, size=(400, 300), n_dynamic=6, n_static=1, radius_range=(10, 20),
                      robot_radius=10.0, robot_speed=4.0)  # fmt: skip


def test_render_shape_dtype_and_determinism() -> None:
    w = _small_scene().world
    snap = w.step()
    a = Renderer.for_world(w, RenderConfig(scale=0.5, seed=3)).render(snap)
    b = Renderer.for_world(w, RenderConfig(scale=0.5, seed=3)).render(snap)
    c = Renderer.for_world(w, RenderConfig(scale=0.5, seed=4)).render(snap)
    assert a.shape == (150, 200, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_cells_dark_with_bright_halo_on_bright_background() -> None:
    w = _small_scene().world
    snap = w.snapshot()
    img = Renderer.for_world(w, RenderConfig(noise_sigma=0.0)).render(snap)[..., 0].astype(int)
    i = int(np.argmax(snap.obstacle_radius))
    (x, y), r = snap.obstacle_pos[i], snap.obstacle_radius[i]
    bg = np.median(img)
    assert bg > 170
    assert img[round(y), round(x + 0.7 * r)] < bg - 80  # dark body
    halo = img[round(y), round(x + r - 1) : round(x + r + 4)]
    assert halo.max() > bg + 10  # bright halo just outside the rim
    rx, ry = snap.robot_pos.round().astype(int)
    ring = img[ry, rx - 6 : rx + 7]
    assert ring.min() < 60 and ring.max() > 200  # Janus: one dark and one bright half


def test_phantom_walls_render_dark() -> None:
    w = vascular_phantom(0).world
    assert w.phantom is not None
    img = Renderer.for_world(w).render(w.snapshot())
    wall = w.phantom.wall > 0
    lumen = w.phantom.lumen > 0
    assert img[..., 1][wall].mean() < 90 < 150 < img[..., 1][lumen].mean()


def test_sim_camera_lockstep_steps_world_and_times_out_when_closed() -> None:
    w = _small_scene().world
    cam = SimCamera(w, Renderer.for_world(w), mode="lockstep")
    _: Camera = cam  # the twin is a Camera (mypy strict checks it)
    f0, f1 = cam.read(0.1), cam.read(0.1)
    assert (f0.seq, f1.seq) == (0, 1) and f1.t_capture == pytest.approx(2 * w.dt)
    assert w.frame == 2
    cam.close()
    with pytest.raises(CameraTimeout):
        cam.read(0.1)


def test_sim_camera_paced_delivers_new_frames_then_timeout_after_close() -> None:
    w = _small_scene().world
    cam = SimCamera(w, Renderer.for_world(w), mode="paced")
    try:
        frames = [cam.read(2.0) for _ in range(3)]
        assert [f.seq for f in frames] == sorted({f.seq for f in frames})
        assert frames[-1].t_capture > frames[0].t_capture
        assert frames[0].image.shape == (300, 400, 3)
    finally:
        cam.close()
    t0 = time.monotonic()
    with pytest.raises(CameraTimeout):
        cam.read(1.0)
    assert time.monotonic() - t0 < 0.5


def test_sim_camera_free_running_times_out_without_new_frame() -> None:
    w = _small_scene().world
    cam = SimCamera(w, Renderer.for_world(w), mode="free")
    f = cam.read(2.0)
    assert f.seq >= 0
    cam.close()
    with pytest.raises(CameraTimeout):
        cam.read(0.05)


def test_sim_coils_apply_zero_and_faults() -> None:
    w = _small_scene().world
    coils = SimCoils(w)
    _: CoilDriver = coils  # the twin is a CoilDriver (mypy strict checks it)
    cmd = FieldCommand.roll_toward(math.pi / 2, 20.0, 5.0)
    coils.apply(cmd)
    assert coils.last_command == cmd and w.robot.command == cmd
    y0 = w.robot.pos[1]
    w.step()
    assert w.robot.pos[1] > y0  # rolls toward +y
    coils.zero()
    assert coils.zero_count == 1 and w.robot.command.is_off
    p = w.robot.pos.copy()
    w.step()
    np.testing.assert_allclose(w.robot.pos, p)
    coils.fail_apply = True
    with pytest.raises(DeviceFault):
        coils.apply(cmd)
    assert w.robot.command.is_off
    coils.fail_apply, coils.fail_zero = False, True
    coils.apply(cmd)
    with pytest.raises(DeviceFault):
        coils.zero()
    assert coils.zero_count == 2
    coils.fail_zero = False
    coils.close()
    assert w.robot.command.is_off and coils.zero_count == 3
    with pytest.raises(DeviceFault):
        coils.apply(cmd)
