"""The product FramePipeline on simulated frames: selection, commands, arrival, robot lost."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from backend.loop.contract import (
    Controller,
    LoopParams,
    SelectionError,
    SpeedModel,
    UnknownObstacle,
)
from backend.loop.pipeline import VisionPipeline, observation
from backend.scenarios.episode import run_scenario
from backend.scenarios.types import RunConfig
from backend.vision.config import PerceptionConfig, RobotConfig
from hardware.protocols import FieldCommand, Frame
from hardware.sim.render import Renderer
from hardware.sim.robot import PRESETS, rolling_speed
from hardware.sim.scenes import Scene
from models.escape_env import DIRECTIONS
from planners.escape.types import EscapeCase
from planners.navigation.types import Mode
from tests.backend.sim_fixtures import TINY


def _setup(seed: int = 1) -> tuple[VisionPipeline, Renderer, Scene]:
    scene = TINY.build(seed)
    params = LoopParams(robot_radius=10.0, frequency=scene.frequencies_hz[0])
    pipe = VisionPipeline(
        params, PerceptionConfig(robot=RobotConfig(radius=10.0)), robot_speed_px=8.0
    )
    return pipe, Renderer.for_world(scene.world), scene


def test_selection_errors_and_inactive_frames() -> None:
    pipe, renderer, scene = _setup()
    with pytest.raises(SelectionError):
        pipe.select_robot(10.0, 10.0)  # no frame yet
    snap = scene.world.snapshot()
    out = pipe.process(Frame(renderer.render(snap), 0.0, 0), active=False)
    assert out.command.is_off and out.telemetry.mode is Mode.IDLE
    assert out.image().shape == (500, 500, 3)
    with pytest.raises(SelectionError):
        pipe.select_robot(900.0, 10.0)
    with pytest.raises(UnknownObstacle, match="12345"):
        pipe.set_inflation(12345, 10.0)


def test_active_frame_rolls_toward_the_plan() -> None:
    pipe, renderer, scene = _setup()
    snap = scene.world.snapshot()
    frame = Frame(renderer.render(snap), 0.0, 0)
    pipe.process(frame, active=False)
    x, y = snap.robot_pos
    assert pipe.select_robot(float(x), float(y)) == (float(x), float(y))
    pipe.set_targets([(float(t[0]), float(t[1])) for t in snap.targets])
    out = pipe.process(frame, active=True)
    tel = out.telemetry
    assert tel.mode in (Mode.GLOBAL, Mode.ESCAPE) and not out.command.is_off
    assert out.command.frequency == pytest.approx(scene.frequencies_hz[0])
    assert math.isclose(out.command.beta, math.pi / 2)
    assert tel.n_obstacles >= 1 and "total" in tel.stage_ms
    obs = observation(pipe._last, 8.0)  # type: ignore[arg-type]
    assert obs is not None and np.allclose(obs.robot, snap.robot_pos, atol=8.0)  # < R
    if tel.mode is Mode.GLOBAL and not tel.vetoed:
        goal = np.asarray(tel.steer_point) - obs.robot
        assert abs(out.command.heading - math.atan2(goal[1], goal[0])) < 0.01  # rounded


def test_robot_lost_turns_the_field_off_once() -> None:
    pipe, renderer, scene = _setup()
    snap = scene.world.snapshot()
    frame = Frame(renderer.render(snap), 0.0, 0)
    pipe.process(frame, active=False)
    pipe.select_robot(float(snap.robot_pos[0]), float(snap.robot_pos[1]))
    pipe.set_targets([(450.0, 450.0)])
    pipe.process(frame, active=True)
    blank = Frame(np.full((500, 500, 3), 205, np.uint8), 0.0, 1)
    outs = [pipe.process(blank, active=True) for _ in range(15)]
    assert outs[-1].robot_lost and outs[-1].command.is_off
    assert sum(e.kind == "robot_lost" for o in outs for e in o.events) == 1


def test_pipeline_mode_end_to_end_arrives() -> None:
    r = run_scenario(TINY, 1, RunConfig(Controller.RULE, mode="pipeline"))
    assert r.reached and r.collision_free
    assert {"perception", "navigate", "total", "render"} <= set(r.stage_ms)


def test_speed_in_um_per_s_uses_the_camera_frame_rate() -> None:
    scene = TINY.build(1)
    renderer = Renderer.for_world(scene.world)
    start = scene.world.snapshot().robot_pos
    scene.world.apply(FieldCommand.roll_toward(0.0, scene.frequencies_hz[0], 5.0))
    frames = []
    for seq in range(12):
        frames.append(Frame(renderer.render(scene.world.snapshot()), 0.0, seq))
        scene.world.step()
    speeds = {}
    for fps in (25.0, 50.0):
        cfg = PerceptionConfig(robot=RobotConfig(radius=10.0), um_per_px=2.0)
        pipe = VisionPipeline(LoopParams(robot_radius=10.0), cfg, fps=fps)
        pipe.process(frames[0], active=False)
        pipe.select_robot(float(start[0]), float(start[1]))
        tel = [pipe.process(frame, active=False).telemetry for frame in frames[1:]][-1]
        speeds[fps] = (tel.speed_px_frame, tel.speed_um_s)
    (px25, um25), (px50, um50) = speeds[25.0], speeds[50.0]
    assert px25 == px50 and isinstance(px25, float) and px25 > 0  # same frames [px/frame]
    assert isinstance(um25, float) and isinstance(um50, float)
    assert um50 == pytest.approx(2 * um25, rel=1e-3)  # twice the frame rate, twice the µm/s


def test_every_navigator_event_name_has_its_own_event_kind() -> None:
    """The navigator's event names (planners cannot import the backend's enum) each map to a
    kind of their own, so none reaches the log as the catch-all ``navigation``."""
    import ast
    import inspect

    from backend.messages import EventKind
    from planners.navigation import global_plan, handoff, navigator

    names = set()
    for module in (navigator, global_plan, handoff):
        for node in ast.walk(ast.parse(inspect.getsource(module))):
            if not (isinstance(node, ast.Tuple) and len(node.elts) == 2):
                continue
            first, second = node.elts
            if not (isinstance(first, ast.Constant) and isinstance(first.value, str)):
                continue
            if isinstance(second, ast.Constant | ast.JoinedStr | ast.Name):
                names.add(first.value)
    assert {"target_reached", "escape_enter", "hold", "over_budget"} <= names
    assert all(EventKind.of_navigator(n) is not EventKind.NAVIGATION for n in names), names


def test_assist_vetoes_a_manual_heading_into_a_perceived_cell_and_keeps_a_clear_one() -> None:
    """On a rendered frame: a heading straight at the nearest perceived cell is turned (or
    held) by the veto, clear headings are kept; no frame or no robot: hold."""
    pipe, renderer, scene = _setup()
    assert pipe.assist(0.0, 1.0) == (None, True)  # no frame yet
    snap = scene.world.snapshot()
    frame = Frame(renderer.render(snap), 0.0, 0)
    pipe.process(frame, active=False)
    assert pipe.assist(0.0, 1.0) == (None, True)  # no robot selected
    pipe.select_robot(float(snap.robot_pos[0]), float(snap.robot_pos[1]))
    pipe.process(frame, active=False)
    obs = observation(pipe._last, 8.0)  # type: ignore[arg-type]
    assert obs is not None and len(obs.centers) > 0
    gaps = np.linalg.norm(obs.centers - obs.robot, axis=1) - obs.contact_radii
    near = obs.centers[int(np.argmin(gaps))]
    towards = math.atan2(near[1] - obs.robot[1], near[0] - obs.robot[0])
    pipe.robot_speed_px = max(8.0, float(gaps.min()))  # reaches the cell within the horizon
    heading, vetoed = pipe.assist(towards, 1.0)
    assert vetoed and (heading is None or abs(math.remainder(heading - towards, 2 * math.pi)) > 0.1)
    pipe.robot_speed_px = 1.0  # slow: in this open scene some headings are clear, kept as asked
    kept = [h for h in np.linspace(-math.pi, math.pi, 16, endpoint=False)
            if pipe.assist(float(h), 1.0) == (float(h), False)]  # fmt: skip
    assert kept, "every heading vetoed in the open"


def test_set_scale_changes_the_reported_scale_from_the_next_frame() -> None:
    pipe, renderer, scene = _setup()
    frame = Frame(renderer.render(scene.world.snapshot()), 0.0, 0)
    assert pipe.perceiver.process(frame).um_per_px is None
    pipe.set_scale(0.65)
    assert pipe.perceiver.process(frame).um_per_px == 0.65


@pytest.mark.parametrize("controller", [Controller.RL, Controller.RULE])
def test_the_dqn_s_q_values_reach_the_telemetry_while_it_steers(controller: Controller) -> None:
    pipe, renderer, scene = _setup()
    pipe.set_params(replace(pipe.params, controller=controller))
    snap = scene.world.snapshot()
    frame = Frame(renderer.render(snap), 0.0, 0)
    pipe.process(frame, active=False)
    x, y = snap.robot_pos
    pipe.select_robot(float(x), float(y))
    pipe.set_targets([(float(t[0]), float(t[1])) for t in snap.targets])
    tel = pipe.process(frame, active=True).telemetry
    assert tel.mode is Mode.GLOBAL and tel.policy is None
    near = min(tel.obstacles, key=lambda o: math.dist(o.center, (x, y)))
    # the zone r + R + δ reaches 3 px past the robot's centre: escape from the next frame
    pipe.set_inflation(near.id, math.dist(near.center, (x, y)) - near.radius - 10.0 + 3.0)
    pipe.process(frame, active=True)
    tel = pipe.process(frame, active=True).telemetry
    assert tel.mode is Mode.ESCAPE, tel.mode
    if controller is Controller.RULE:
        assert tel.policy is None
        return
    assert tel.case is EscapeCase.RL and tel.policy is not None
    q, allowed = tel.policy.q, tel.policy.allowed
    assert len(q) == len(allowed) == 9 and any(allowed)
    best = max((a for a in range(9) if allowed[a]), key=lambda a: q[a])
    assert best >= 1 and tel.steer_point is not None and tel.robot_xy is not None
    step = np.subtract(tel.steer_point, tel.robot_xy)  # the action taken: best allowed Q
    np.testing.assert_allclose(step / np.hypot(*step), DIRECTIONS[best], atol=0.01)


def test_a_fitted_speed_model_sets_the_navigators_speed_until_reset() -> None:
    """v_m [px/frame] = the fit's v(f) [µm/s] / scale [µm/px] / frame rate [Hz], over the
    rig's own model; None gives the rig's back.  The model is the simulator's (Adler)."""
    truth = PRESETS["characterisation"]
    model = SpeedModel(truth.kappa, truth.step_out_hz, truth.radius_um)
    for f in (0.0, 10.0, 59.0, 60.0, 61.0, 90.0):
        assert model.speed_um_s(f) == pytest.approx(rolling_speed(truth, f), rel=1e-12)
    pipe = VisionPipeline(LoopParams(frequency=40.0), speed_model=lambda f: 3.0, fps=25.0)
    no_perception = None  # the fitted and the rig's models need no frame
    assert pipe._speed(no_perception) == 3.0  # type: ignore[arg-type]
    pipe.set_scale(0.5)
    pipe.set_speed_model(model)
    v = pipe._speed(no_perception)  # type: ignore[arg-type]
    assert v == pytest.approx(rolling_speed(truth, 40.0) / 0.5 / 25.0)  # 86.7 µm/s → 6.9 px
    pipe.set_speed_model(None)
    assert pipe._speed(no_perception) == 3.0  # type: ignore[arg-type]
