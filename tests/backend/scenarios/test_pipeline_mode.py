"""Pipeline mode through the hard-camera suite: the pipeline sees frame n − k after a latency of
k, never a dropped frame, and the coils keep the last command meanwhile; every processed frame
is scored; the same seed gives the same run."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from backend.loop.contract import Controller, StepOutput
from backend.scenarios.episode import run_scenario
from backend.scenarios.pipeline_mode import RECLICK_FRAMES, PipelineDriver
from backend.scenarios.registry import get_scenario
from backend.scenarios.types import RunConfig
from backend.vision.types import RobotState
from hardware.protocols import Frame
from hardware.sim.perturb import Perturbations
from tests.backend.sim_fixtures import TINY


def _driver(camera: Perturbations, seed: int = 1) -> tuple[PipelineDriver, list[int]]:
    """A pipeline driver of the tiny scene that records the seq of every frame it processes."""
    cfg = RunConfig(Controller.RULE, mode="pipeline", camera=camera)
    driver = PipelineDriver(TINY.build(seed), TINY, cfg, seed)
    seen: list[int] = []
    process = driver.pipeline.process

    def recording(frame: Frame, active: bool) -> StepOutput:
        if active:
            seen.append(frame.seq)
        return process(frame, active)

    driver.pipeline.process = recording  # type: ignore[method-assign]
    return driver, seen


def _drive(driver: PipelineDriver, frames: int) -> list[Any]:
    world, steps = driver.scene.world, []
    snap = world.snapshot()
    for _ in range(frames):
        step = driver.act(snap)
        steps.append(step)
        world.apply(step.command)
        snap = world.step()
    return steps


@pytest.mark.parametrize("k", [1, 3])
def test_after_a_latency_of_k_the_pipeline_processes_frame_n_minus_k(k: int) -> None:
    driver, seen = _driver(Perturbations(latency=k))
    steps = _drive(driver, 12)
    assert seen == list(range(12 - k))
    assert all(s.command.is_off and s.detection is None for s in steps[:k])
    assert all(s.detection is not None for s in steps[k:])
    lag = [s.detection.lag_error for s in steps[k:]]
    err = [s.detection.robot_error for s in steps[k:]]
    assert max(err) < 3.0 and max(lag) > 2 * k  # the robot has rolled on meanwhile


def test_dropped_frames_are_never_processed_and_the_last_command_is_kept() -> None:
    camera = Perturbations(drop=0.3, seed=1)
    driver, seen = _driver(camera)
    steps = _drive(driver, 40)
    kept = [n for n in range(40) if not camera.dropped(n)]
    assert seen == kept and len(kept) < 36
    for n in range(1, 40):
        if camera.dropped(n):
            assert steps[n].detection is None and steps[n].command == steps[n - 1].command
            assert set(steps[n].stage_ms) == {"render"}


#: Every perturbation but vignetting at once (with it too, the robot in the tiny scene's corner
#: is too dim to select: its bright half falls to the background's level).
SUITE = Perturbations(defocus=1.5, drift=0.2, noise=6, drop=0.05, latency=1, out_of_focus=0.2,
                      rbc=0.3, touching=1)  # fmt: skip


def test_the_same_seed_gives_the_same_perturbed_run() -> None:
    cfg = RunConfig(Controller.RULE, mode="pipeline", max_frames=25, camera=SUITE)
    a, b = run_scenario(TINY, 2, cfg), run_scenario(TINY, 2, cfg)
    assert a.trajectory == b.trajectory and a.modes == b.modes and a.detection == b.detection
    assert a.trajectory[-1] != a.trajectory[0] and a.detection.summary().robot_found_rate > 0.9
    c = run_scenario(TINY, 3, cfg)
    assert c.trajectory != a.trajectory
    assert a.detection.frames == 25 - 1 - sum(SUITE.with_seed(2).dropped(n) for n in range(24))


def test_a_clean_pipeline_run_detects_the_tiny_scene_well() -> None:
    r = run_scenario(TINY, 1, RunConfig(Controller.RULE, mode="pipeline", max_frames=30))
    s = r.detection.summary()
    assert s.frames == 30 and s.robot_found_rate == 1.0
    assert s.obstacle_recall > 0.95 and s.obstacle_precision > 0.95
    assert s.robot_error_p95 is not None and s.robot_error_p95 < 2.0
    assert np.isfinite(r.min_clearance)


def test_an_untracked_robot_is_clicked_again_after_reclick_frames() -> None:
    driver, _ = _driver(Perturbations())
    steps = _drive(driver, 10)
    assert driver.clicks == [0] and not steps[-1].command.is_off
    driver.pipeline.perceiver.clear_robot()  # as if the tracker had lost it
    steps = _drive(driver, RECLICK_FRAMES + 5)
    assert driver.clicks == [0, 10 + RECLICK_FRAMES]
    off = [s.command.is_off for s in steps]
    assert all(off[:RECLICK_FRAMES]) and not any(off[RECLICK_FRAMES + 1 :])
    assert driver.pipeline.perception is not None
    assert driver.pipeline.perception.robot.state is RobotState.TRACKING


def test_a_bead_against_a_vessel_wall_is_selected_and_tracked() -> None:
    """The mask merges the bead with the wall band; the click finds it by its cap."""
    spec = get_scenario("wall-contact")
    cfg = RunConfig(Controller.RULE, mode="pipeline")
    driver = PipelineDriver(spec.build(1000), spec, cfg, 1000)
    steps = _drive(driver, 6)
    assert driver.clicks == [0]
    for s in steps:
        assert s.detection is not None and s.detection.robot_found
        assert s.detection.robot_error is not None and s.detection.robot_error < 2.0
