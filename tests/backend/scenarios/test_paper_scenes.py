"""The scenarios of issue #14 item 4 (rectangles, flow-channel, blood): the registry, the
pump switch, and oracle zones that agree with the camera pipeline's (the disk scenes'
physics, unchanged by rectangles, is pinned in ``tests/hardware/sim/test_paper_scenes.py``)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from backend.cli.main import main
from backend.loop.pipeline import observation
from backend.scenarios.detection import inside_frame, match
from backend.scenarios.oracle import OracleObserver, discretised, physical_clearance, rect_zones
from backend.scenarios.perception_error import Cause, PerceptionProbe
from backend.scenarios.pipeline_mode import PipelineDriver
from backend.scenarios.registry import SCENARIOS, get_scenario
from backend.scenarios.types import RunConfig
from backend.vision.config import (
    CellConfig,
    PerceptionConfig,
    RobotConfig,
    SegmentConfig,
    ThresholdMethod,
)
from backend.vision.perceive import Perceiver
from backend.vision.types import Perception, RobotEstimate, RobotState
from hardware.protocols import Frame
from hardware.sim.perturb import Perturbations
from hardware.sim.pump import SimPump
from hardware.sim.rects import Rects, signed_distance
from hardware.sim.render import RenderConfig, Renderer
from hardware.sim.robot import PRESETS, RollingRobot, Scale
from hardware.sim.scenes import SCENES
from hardware.sim.world import World, WorldSnapshot
from planners.navigation.types import NavObservation


def _rects(pos: object, vel: object, half: object, angle: object, static: object) -> Rects:
    f = np.float64
    return Rects(np.array(pos, f), np.array(vel, f), np.array(half, f), np.array(angle, f),
                 np.array(static, bool))  # fmt: skip


R = 25.0


def test_the_new_scenes_are_scenarios_with_their_figures() -> None:
    helps = {name: SCENARIOS[name].help for name in ("rectangles", "flow-channel", "blood")}
    assert "Fig. S9B" in helps["rectangles"]
    assert "Fig. 8A" in helps["flow-channel"] and "µL/min" in helps["flow-channel"]
    assert "Fig. 7H" in helps["blood"] and "red blood cells" in helps["blood"]


@pytest.mark.parametrize(("name", "rate"), [("flow-channel", 2.4), ("blood", 9.6)])
def test_the_scenario_pump_sets_the_rate_through_the_cross_section(name: str, rate: float) -> None:
    spec = replace(get_scenario(name), flow_ul_min=rate)
    pump = SimPump(spec.scene(0).world)
    assert pump.status().rate_ul_min == pytest.approx(rate)
    assert pump.mean_speed_um_s == pytest.approx(rate * 1e9 / 60 / (1000.0 * 200.0))


def test_a_scene_without_a_channel_refuses_a_pump_rate() -> None:
    with pytest.raises(ValueError, match="no channel"):
        replace(get_scenario("rectangles"), flow_ul_min=1.0).scene(0)


@pytest.mark.parametrize(
    ("argv", "reason"),
    [
        (["flow-channel", "--flow-ul-min", "fast"], "needs a number of µL/min"),
        (["flow-channel", "--flow-ul-min", "nan"], "finite rate"),
        (["blood", "--flow-ul-min", "100"], "within ±48"),
        (["rectangles", "--flow-ul-min", "2"], "rectangles has no channel"),
    ],
)
def test_a_bad_flow_rate_exits_2_with_the_reason(
    argv: list[str], reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(["sim", *argv, "--max-frames", "2"])
    except SystemExit as exc:  # argparse's own exit for a bad switch value
        code = int(exc.code or 0)
    assert code == 2
    assert reason in capsys.readouterr().err


def test_the_flow_rate_reaches_the_runs_and_the_summary(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "flow-channel", "--flow-ul-min", "0", "--max-frames", "3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["flow_ul_min"] == 0.0
    # no flow: the robot rolls at v_roll alone, 7.232 px/frame toward the downstream target
    assert summary["per_run"][0]["path_length"] == pytest.approx(3 * 7.232, rel=1e-3)


@pytest.mark.parametrize("name", ["rectangles", "flow-channel", "blood"])
@pytest.mark.parametrize("mode", ["oracle", "pipeline"])
def test_each_new_scene_runs_in_both_modes(
    name: str, mode: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", name, "--mode", mode, "--max-frames", "12", "--json"]) == 0
    run = json.loads(capsys.readouterr().out)["per_run"][0]
    driven = sum(run["modes"].get(m, 0) for m in ("global", "escape", "hold"))
    assert run["frames"] == 12 and driven >= 10  # the robot was found and driven


def _static_world(rects: Rects) -> World:
    robot = RollingRobot(np.array([80.0, 700.0]), R, Scale.for_robot(5.0, R),
                         PRESETS["no-flow-35hz"])  # fmt: skip
    return World((800, 800), robot, rects=rects)


def _pipeline_observation(world: World) -> NavObservation:
    img = Renderer.for_world(world).render(world.snapshot())
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(radius=R)))
    perceiver.select_robot((80.0, 700.0))
    obs = observation(perceiver.process(Frame(img, 0.0, 0)), 10.0)
    assert obs is not None
    return obs


def _sorted(centers: np.ndarray, *cols: np.ndarray) -> np.ndarray:
    rows = np.c_[centers, *cols]
    return rows[np.lexsort((rows[:, 1], rows[:, 0]))]


def test_a_compact_rectangle_gets_the_eq_2_circle_the_pipeline_gives_its_blob() -> None:
    rects = _rects([[200, 200], [500, 220], [300, 520], [620, 560]], np.zeros((4, 2)),
                   [[30, 25], [50, 12], [20, 20], [45, 30]], [0.0, 0.6, math.pi / 4, 2.0],
                   [True] * 4)  # fmt: skip
    z = rect_zones(rects, R, 10.0, (800, 800), CellConfig())
    ext = rects.extent
    half_d = np.hypot(*ext.T)  # ½·d of the bounding box (Eq. 2)
    reach = np.maximum(half_d / math.sqrt(2), rects.circumradius)
    assert z.radii == pytest.approx(np.maximum(half_d + R, reach + R + 10.0))
    assert z.body == pytest.approx(reach + R)  # the contact radius bounds the rectangle
    assert (z.radii - R >= rects.circumradius - 1e-9).all()  # the zone holds the rectangle
    assert (z.body[:2] > half_d[:2] / math.sqrt(2) + R + 1.0).all()  # the box's is too short
    obs = _pipeline_observation(_static_world(rects))
    oracle = _sorted(z.centers, z.radii, z.body)
    assert obs.body_radii is not None
    seen = _sorted(obs.centers, obs.radii, obs.body_radii)
    assert seen.shape == oracle.shape
    assert seen[:, :2] == pytest.approx(oracle[:, :2], abs=1.5)  # the box is whole pixels
    assert (seen[:, 2:] <= oracle[:, 2:] + 1.5).all()  # the pipeline's are no larger


def test_an_elongated_rectangle_gets_the_pipelines_grid_cells() -> None:
    rects = _rects([[300, 300], [500, 550]], np.zeros((2, 2)), [[60, 8], [50, 10]], [0.2, 1.5],
                   [True, True])  # fmt: skip
    cfg = CellConfig()
    z = rect_zones(rects, R, 10.0, (800, 800), cfg)
    assert z.radii == pytest.approx(0.5 * math.sqrt(2) * cfg.g + R)  # r_cell, no buffer
    assert z.body == pytest.approx(0.5 * math.sqrt(2) * cfg.g + R)  # up to the cell's corners
    obs = _pipeline_observation(_static_world(rects))
    assert obs.radii == pytest.approx(0.5 * math.sqrt(2) * cfg.g + R)
    assert abs(len(obs.centers) - len(z.centers)) <= 2
    gap = np.hypot(*(obs.centers[:, None, :] - z.centers[None, :, :]).transpose(2, 0, 1))
    assert gap.min(axis=1).max() <= 2.0  # every pipeline cell has its oracle twin
    # every outline point of each rectangle is covered by some cell's safety zone
    c = rects.corners()
    for k in range(2):
        for i in range(4):
            for t in np.linspace(0.0, 1.0, 30):
                p = c[k, i] + t * (c[k, (i + 1) % 4] - c[k, i])
                assert (np.hypot(*(z.centers - p).T) <= z.radii - R).any()


def test_the_oracle_sees_rectangles_and_measures_the_true_clearance() -> None:
    rects = _rects([[300, 300]], [[3.0, 4.0]], [[40, 20]], [0.0], [False])
    world = _static_world(rects)
    world.robot.pos[:] = (300.0, 360.0)  # 40 px below the long face
    snap: WorldSnapshot = world.snapshot()
    obs = OracleObserver(snap).observe(snap, 10.0)
    assert len(obs.centers) == 1 and obs.velocities[0].tolist() == [3.0, 4.0]
    delta = 10.0 + 5.0  # v_m + the rectangle's speed
    half_d = math.hypot(40, 20)
    # axis-aligned, its circumradius is ½·d: the zone is the contact radius plus δ
    assert obs.radii[0] == pytest.approx(half_d + R + delta)
    assert obs.body_radii is not None and obs.body_radii[0] == pytest.approx(half_d + R)
    assert physical_clearance(snap) == pytest.approx(40.0 - R)
    assert float(signed_distance(snap.robot_pos, snap.rects)[0, 0]) == pytest.approx(40.0)


def test_the_perception_probe_names_a_rectangle_collision_as_such() -> None:
    rects = _rects([[300, 300]], [[0.0, 0.0]], [[40, 20]], [0.0], [True])
    world = _static_world(rects)
    world.robot.pos[:] = (300.0, 350.0)
    truth = world.snapshot()
    probe = PerceptionProbe(seed=3)
    probe.world(truth)
    est = RobotEstimate(RobotState.TRACKING, position=(300.0, 350.0), radius=R)
    perc = Perception(0, 0.0, (800, 800), est, (), {})
    probe.frame(perc, observation(perc, 10.0), -math.pi / 2, "global", False, truth, truth)
    tally = probe.finish(replace(truth, frame=1, collisions=1))
    assert [c.cause for c in tally.collisions] == [Cause.RECTANGLE]


def test_the_oracle_discretises_the_rectangles_the_pipeline_would() -> None:
    cfg = CellConfig()
    rects = _rects(
        [[200, 200], [200, 400], [5, 600], [500, 500]],
        np.zeros((4, 2)),
        [[20, 15], [40, 10], [20, 15], [80, 70]],  # compact, elongated, at the border, large
        [0.0, 0.0, 0.0, 0.0],
        [True] * 4,
    )
    assert discretised(rects, (800, 800), cfg).tolist() == [False, True, True, True]
    off = cfg.model_copy(update={"elongated": False, "border": False, "large": False})
    assert not discretised(rects, (800, 800), off).any()


def _cell_recall(perceiver: Perceiver, scene_name: str, seed: int, frames: int) -> float:
    """Recall of the cells wholly inside the frame over ``frames`` rendered frames."""
    scene = SCENES[scene_name](seed)
    perturb = scene.camera(Perturbations().with_seed(seed))
    renderer = Renderer.for_world(scene.world, RenderConfig(perturb=perturb))
    found = cells = 0
    for k in range(frames):
        snap = scene.world.snapshot()
        img = renderer.render(snap)
        if k == 0:
            perceiver.select_robot((float(snap.robot_pos[0]), float(snap.robot_pos[1])))
        perc = perceiver.process(Frame(img, snap.t, snap.frame))
        size = (float(img.shape[1]), float(img.shape[0]))
        det = np.array([ob.center for ob in perc.obstacles], float).reshape(-1, 2)
        c, r = snap.obstacle_pos, snap.obstacle_radius
        inside = inside_frame(c, r, size)
        cells += int(inside.sum())
        found += int(inside[match(det, c, r, size).cols].sum())
        scene.world.step()
    return found / cells


def test_blood_keeps_the_tumbling_cells_the_default_minimum_area_loses() -> None:
    """A red cell seen nearly edge-on is a blob under the default 30 px²; the blood scene's rig
    keeps blobs down to a tenth of a face-on cell (≈ 12 px² at 0.625 µm/px)."""
    scene = SCENES["blood"](7)
    assert scene.min_area is not None
    assert scene.min_area == pytest.approx(0.1 * math.pi * (3.91 / 0.625) ** 2, rel=1e-3)
    assert SCENES["flow-channel"](7).min_area is None  # no cells: the default stands
    assert SCENES["dense-fixed-target"](7).min_area is None
    robot = RobotConfig(radius=float(scene.world.snapshot().robot_radius))
    own = PerceptionConfig(robot=robot, segment=SegmentConfig(min_area=scene.min_area))
    default = PerceptionConfig(robot=robot)
    assert default.segment.min_area == 30.0
    kept, lost = (
        _cell_recall(Perceiver(own), "blood", 7, 4),
        _cell_recall(Perceiver(default), "blood", 7, 4),
    )
    assert kept >= 0.97 and lost <= 0.92, (kept, lost)


def test_pipeline_mode_segments_with_the_scenes_own_minimum_area() -> None:
    for name, expected in (("blood", SCENES["blood"](0).min_area), ("dense-fixed-target", 30.0)):
        spec = get_scenario(name)
        driver = PipelineDriver(SCENES[name](0), spec, RunConfig(), seed=0)
        assert driver.pipeline.perceiver.config.segment.min_area == expected
        assert driver.pipeline.perceiver.config.segment.flat_field_px == 0.0


def test_pipeline_mode_segments_with_the_runs_flat_field_and_checks_it() -> None:
    spec = get_scenario("blood")
    cfg = RunConfig(flat_field_px=150.0, threshold=ThresholdMethod.ADAPTIVE)
    flat = PipelineDriver(SCENES["blood"](0), spec, cfg, seed=0)
    segment = flat.pipeline.perceiver.config.segment
    assert segment.flat_field_px == 150.0 and segment.min_area == SCENES["blood"](0).min_area
    assert segment.method is ThresholdMethod.ADAPTIVE
    with pytest.raises(ValueError, match="flat_field_px"):
        PipelineDriver(SCENES["blood"](0), spec, RunConfig(flat_field_px=-1.0), seed=0)
