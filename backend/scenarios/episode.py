"""Headless scenario runs (``parkour sim``): one seeded world, one navigator, many frames.

Two drivers close the loop (ARCHITECTURE.md):

* ``oracle`` — the world's true state → :class:`planners.navigation.navigator.Navigator`
  (fast, for batch statistics; :mod:`backend.scenarios.oracle`);
* ``pipeline`` — rendered frames → the product :class:`backend.loop.pipeline.VisionPipeline`
  (perception, tracking, navigator, annotation), exactly what the operator runs.

Collisions are counted by the world (robot overlapping an obstacle's physical radius, or the
wall).  A run ends when every target is reached or after ``max_frames``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from backend.loop.contract import drawn
from backend.loop.controllers import make_global_planner
from backend.scenarios.detection import DetectionTally
from backend.scenarios.oracle import OracleObserver, physical_clearance
from backend.scenarios.perception_error import PerceptionErrorTally
from backend.scenarios.pipeline_mode import PipelineDriver
from backend.scenarios.registry import ScenarioSpec
from backend.scenarios.settings import escape_controller, nav_config
from backend.scenarios.types import Driver, DriverStep, RunConfig
from hardware.protocols import FieldCommand
from hardware.sim.scenes import Scene, with_touching
from hardware.sim.world import WorldSnapshot
from planners.escape.types import EscapeController
from planners.navigation.navigator import Navigator
from planners.navigation.types import Mode, NavObservation

FrameSink = Callable[[np.ndarray], None]


@dataclass(slots=True)
class RunResult:
    """Per-run record (the ``per_run`` entries of the ``--json`` summary)."""

    seed: int
    reached: bool = False
    targets_reached: int = 0
    frames: int = 0
    frames_to_target: int | None = None
    collisions: int = 0
    collision_frames: list[int] = field(default_factory=list)
    wall_collisions: int = 0
    contact_frames: int = 0
    path_length: float = 0.0
    min_clearance: float = float("inf")
    modes: dict[str, int] = field(default_factory=dict)
    stage_ms: dict[str, list[float]] = field(default_factory=dict)
    trajectory: list[tuple[float, float]] = field(default_factory=list)
    distance: list[float] = field(default_factory=list)
    detection: DetectionTally = field(default_factory=DetectionTally)  # pipeline mode only
    perception: PerceptionErrorTally = field(default_factory=PerceptionErrorTally)  # pipeline

    @property
    def collision_free(self) -> bool:
        return self.collisions == 0 and self.wall_collisions == 0

    def to_json(self) -> dict[str, object]:
        return {
            "seed": self.seed,
            "reached": self.reached,
            "collision_free": self.collision_free,
            "targets_reached": self.targets_reached,
            "frames": self.frames,
            "frames_to_target": self.frames_to_target,
            "collisions": self.collisions,
            "collision_frames": self.collision_frames,
            "wall_collisions": self.wall_collisions,
            "contact_frames": self.contact_frames,
            "path_length": round(self.path_length, 3),
            "min_clearance": _finite(self.min_clearance),
            "modes": self.modes,
            "stage_ms": {k: _percentiles(v) for k, v in self.stage_ms.items()},
            **({"detection": asdict(self.detection.summary())} if self.detection.frames else {}),
            **self._perception_json(),
        }

    def _perception_json(self) -> dict[str, object]:
        """Pipeline mode: this run's collision causes (the pooled figures are the summary's)."""
        if not self.perception.frames:
            return {}
        s = self.perception.summary()
        return {"perception": {"causes": s.causes,
                               "collisions": [asdict(c) for c in s.collisions]}}  # fmt: skip


def _finite(x: float) -> float | None:
    return round(x, 3) if np.isfinite(x) else None


def _percentiles(values: Iterable[float]) -> dict[str, float]:
    a = np.asarray(list(values), dtype=np.float64)
    if len(a) == 0:
        return {"p50": 0.0, "p99": 0.0, "max": 0.0}
    p50, p99 = np.percentile(a, [50, 99])
    return {"p50": round(float(p50), 4), "p99": round(float(p99), 4), "max": round(a.max(), 4)}


class OracleDriver:
    """True state → navigator → command; stage ``nav`` = planning + escape [ms].  ``escape``
    replaces the run's escape controller (a learner's, :mod:`backend.scenarios.nav_escape_env`)."""

    def __init__(
        self,
        scene: Scene,
        spec: ScenarioSpec,
        cfg: RunConfig,
        render: bool = False,
        escape: EscapeController | None = None,
    ) -> None:
        snap = scene.world.snapshot()
        self.scene = scene
        self.render = render
        self.observer = OracleObserver(snap, spec.wall_grid, paper=cfg.paper_zones)
        planner = make_global_planner(spec.alpha, cfg.use_global)
        controller = escape if escape is not None else escape_controller(cfg)
        self.navigator = Navigator(planner, controller, nav_config(spec, cfg))
        self.navigator.set_targets(snap.targets)

    def act(self, snap: WorldSnapshot) -> DriverStep:
        t0 = time.perf_counter()
        obs = self.observe(snap)
        return self.act_on(snap, obs, (time.perf_counter() - t0) * 1e3)

    def observe(self, snap: WorldSnapshot) -> NavObservation:
        """The navigator's observation of ``snap`` (its targets moved to the snapshot's), at
        the current target's speed."""
        nav = self.navigator
        nav.move_targets(snap.targets)
        k = min(nav.target_index, len(self.scene.speeds_px) - 1)
        return self.observer.observe(snap, self.scene.speeds_px[k])

    def act_on(self, snap: WorldSnapshot, obs: NavObservation, observe_ms: float) -> DriverStep:
        """The navigator's step on ``obs`` (of ``snap``, or what a model of the camera made of
        it: :mod:`backend.scenarios.nav_escape_env`) and its command."""
        nav = self.navigator
        t1 = time.perf_counter()
        d = nav.step(obs)
        t2 = time.perf_counter()
        k = min(nav.target_index, len(self.scene.speeds_px) - 1)
        cmd = (
            FieldCommand.off()
            if d.heading is None
            else FieldCommand.roll_toward(
                d.heading, self.scene.frequencies_hz[k], self.scene.amplitude_mt
            )
        )
        stages = {
            "observe": observe_ms,
            "nav": d.plan_ms + d.escape_ms,
            "plan": d.plan_ms,
            "escape": d.escape_ms,
            "navigator": (t2 - t1) * 1e3,
            "navigator_cpu": d.cpu_ms,
        }
        image = None
        if self.render:
            from backend.scenarios.overlay import draw_oracle

            image = draw_oracle(self.scene, snap, d)
        return DriverStep(cmd, str(d.mode), nav.target_index, d.mode is Mode.ARRIVED, stages, image)


@dataclass(frozen=True, slots=True)
class SeedJob:
    """One seed of a scenario, as a picklable job for the batch executor; ``settings``
    overrides the scenario's AGP α, arrival radius γ [px] or wall grid g [px]."""

    scenario: str
    seed: int
    cfg: RunConfig
    settings: tuple[tuple[str, Any], ...] = ()


def run_seed(job: SeedJob) -> RunResult:
    """:func:`run_scenario` for one :class:`SeedJob` (no video; runs in any worker)."""
    from backend.scenarios.registry import get_scenario

    spec = replace(get_scenario(job.scenario), **dict(job.settings))
    return run_scenario(spec, job.seed, job.cfg)


def make_driver(
    scene: Scene, spec: ScenarioSpec, cfg: RunConfig, render: bool = False, seed: int = 0
) -> Driver:
    """The oracle or pipeline driver for ``cfg.mode`` (``seed`` seeds the camera's
    perturbations)."""
    if cfg.mode == "oracle":
        return OracleDriver(scene, spec, cfg, render)
    return PipelineDriver(scene, spec, cfg, seed)


def run_scenario(
    spec: ScenarioSpec,
    seed: int,
    cfg: RunConfig,
    sink: FrameSink | None = None,
    *,
    render: bool = False,
) -> RunResult:
    """Run one seeded episode; ``sink`` receives every annotated frame (oracle mode renders
    them only with ``render``)."""
    scene = with_touching(spec.scene(seed), cfg.camera.touching, seed)
    world = scene.world
    driver = make_driver(scene, spec, cfg, render, seed)
    result = RunResult(seed)
    snap = world.snapshot()
    result.trajectory.append((float(snap.robot_pos[0]), float(snap.robot_pos[1])))
    budget = cfg.max_frames or spec.max_frames
    for frame in range(budget):
        step = driver.act(snap)
        _record_step(result, step, snap)
        if sink is not None and step.image is not None:
            sink(drawn(step.image))
        if step.finished:
            result.reached = True
            result.frames_to_target = frame
            break
        world.apply(step.command)
        before = snap.collisions + snap.wall_collisions
        prev = snap.robot_pos
        snap = world.step()
        _record_world(result, snap, prev, before)
    result.frames = int(snap.frame)
    if isinstance(driver, PipelineDriver):
        result.perception = driver.probe.finish(snap)
    return result


def _record_step(result: RunResult, step: DriverStep, snap: WorldSnapshot) -> None:
    result.modes[step.mode] = result.modes.get(step.mode, 0) + 1
    result.targets_reached = max(result.targets_reached, step.target_index)
    for name, ms in step.stage_ms.items():
        result.stage_ms.setdefault(name, []).append(ms)
    if step.detection is not None:
        result.detection.add(step.detection)
    k = min(step.target_index, len(snap.targets) - 1)
    result.distance.append(float(np.linalg.norm(snap.targets[k] - snap.robot_pos)))


def _record_world(result: RunResult, snap: WorldSnapshot, prev: np.ndarray, before: int) -> None:
    if snap.collisions + snap.wall_collisions > before:
        result.collision_frames.append(int(snap.frame))
    result.collisions = int(snap.collisions)
    result.wall_collisions = int(snap.wall_collisions)
    result.contact_frames = int(snap.contact_frames)
    result.path_length += float(np.linalg.norm(snap.robot_pos - prev))
    result.min_clearance = min(result.min_clearance, physical_clearance(snap))
    result.trajectory.append((float(snap.robot_pos[0]), float(snap.robot_pos[1])))
