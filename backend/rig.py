"""Build the rig (camera + coils + an optional pump + pipeline factory) from the settings.

``rig = "sim"`` gives :class:`hardware.sim.camera.SimCamera` and
:class:`hardware.sim.coils.SimCoils` on one seeded :mod:`hardware.sim` world, and a
:class:`hardware.sim.pump.SimPump` when the scene has a channel (``phantom``, ``channel``);
any other value is the path of a real-rig config read by :mod:`hardware.rig_config` (lazy
import), whose optional ``[pump]`` section adds an NE-1000 syringe pump.  The
pipeline comes from ``settings.pipeline`` (``module:callable``, default
``backend.loop.pipeline:build_pipeline``), imported lazily and called with a
:class:`PipelineContext`.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from backend.loop.contract import (
    FramePipeline,
    NavSettings,
    PipelineContext,
    PipelineFactory,
    SpeedModel,
)
from backend.param_file import Params
from backend.settings import REPO_ROOT, Settings
from hardware.protocols import Camera, CoilDriver, Frame, Pump

if TYPE_CHECKING:
    from hardware.magnetics.helmholtz import HelmholtzRig
    from hardware.rig_config import ObjectiveConfig
    from hardware.sim.world import World


@dataclass
class Rig:
    """Devices plus the pipeline factory; ``monotonic_clock`` is False when frames carry a
    simulated capture time (then frame age cannot be measured and staleness is not checked).
    ``pump`` (None: the rig has none) feeds a channel of cross-section ``channel_area_um2``
    [µm²], at most ``max_pump_rate_ul_min`` [µL/min] either way; ``coil_model`` maps a field
    to coil currents (the telemetry's ``currents``); ``objectives`` are the scale presets the
    Camera panel offers (``[[optics.objectives]]``); ``robot_radius_um`` is the bead radius R
    [µm] a speed calibration fits with by default."""

    name: str
    camera: Camera
    coils: CoilDriver
    frame_size: tuple[int, int]
    um_per_px: float
    fps: float
    pipeline_factory: PipelineFactory
    settings: Settings
    world: World | None = None
    monotonic_clock: bool = True
    info: dict[str, Any] = field(default_factory=dict)
    pump: Pump | None = None
    channel_area_um2: float | None = None
    max_pump_rate_ul_min: float = 100.0
    #: the rig's own segmentation where it differs from the pipeline's defaults (its config's
    #: ``[segmentation]``; none on the simulated rig)
    segmentation: dict[str, Any] = field(default_factory=dict)
    coil_model: HelmholtzRig | None = None
    objectives: tuple[ObjectiveConfig, ...] = ()
    robot_radius_um: float = 5.0  # the paper's 10 µm beads
    #: φ at an image point [px]: the local flow over the channel's mean ū (the simulated
    #: channel's own; None: unknown, a flow characterisation then takes 1 or its own factor)
    flow_profile: Callable[[tuple[float, float]], float] | None = None
    _own_rolling: tuple[float, float] | None = field(default=None, init=False, repr=False)

    def frame_time(self, frame: Frame) -> float:
        """When ``frame`` was taken on the clock the robot moves by [s]: the camera's capture
        time, except on the simulated rig, where each frame is one world step Δ (a paced sim
        camera stamps wall time, and falls behind it on a busy machine)."""
        if self.world is None:
            return frame.t_capture
        return frame.seq * self.world.dt

    def apply_speed_model(self, model: SpeedModel | None) -> None:
        """On the simulated rig, the world's robot rolls by ``model`` (slope κ, step-out f_so)
        from the next frame on, or by its own again (None); a real robot has its own."""
        if self.world is None:
            return
        params = self.world.robot.params
        if self._own_rolling is None:
            self._own_rolling = (params.kappa, params.step_out_hz)
        kappa, step_out = self._own_rolling if model is None else (model.kappa, model.step_out_hz)
        self.world.set_rolling(kappa, step_out)

    def build_pipeline(self, params: Params | None = None) -> FramePipeline:
        """The pipeline, its navigator set by ``params`` (a parameter file) where it says."""
        speed = None if self.world is None else self.world.speed_for_frequency
        given = {} if params is None else params.given()
        ctx = PipelineContext(
            frame_size=self.frame_size,
            um_per_px=self.um_per_px,
            fps=self.fps,
            stream_max_width=self.settings.stream_max_width,
            speed_model=speed,
            world=self.world,
            nav=NavSettings() if params is None else params.nav_settings(NavSettings()),
            safety_filter=bool(given.get("veto", True)),
        )
        return self.pipeline_factory(ctx)

    def close(self) -> None:
        """Coils to zero and closed, pump stopped and closed, camera closed (each best
        effort)."""
        try:
            self.coils.zero()
        finally:
            try:
                self.coils.close()
            finally:
                try:
                    if self.pump is not None:
                        self.pump.close()
                finally:
                    self.camera.close()


def load_factory(spec: str) -> PipelineFactory:
    """Import ``module:callable`` (lazily, so the web app imports no pipeline at start-up)."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"pipeline must be 'module:callable', not {spec!r}")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        raise ValueError(f"pipeline module {module_name} not found (PARKOUR_PIPELINE)") from exc
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ValueError(f"{module_name} has no callable {attr!r} (PARKOUR_PIPELINE)")
    return cast(PipelineFactory, factory)


def build_rig(settings: Settings) -> Rig:
    if settings.rig == "sim":
        return build_sim_rig(settings)
    return build_real_rig(settings, Path(settings.rig))


def build_sim_rig(settings: Settings, world: World | None = None) -> Rig:
    """The simulated rig on ``world`` (default: the settings' scene and seed)."""
    from hardware.magnetics.helmholtz import HelmholtzRig
    from hardware.rig_config import PAPER_OBJECTIVES
    from hardware.sim.camera import SimCamera
    from hardware.sim.coils import SimCoils
    from hardware.sim.perturb import Perturbations
    from hardware.sim.pump import SimPump, has_channel
    from hardware.sim.render import RenderConfig, Renderer

    if world is None:
        world = _sim_world(settings.sim_scene, settings.sim_seed)
    perturb = Perturbations.parse(settings.sim_perturb).with_seed(settings.sim_seed)
    renderer = Renderer.for_world(world, RenderConfig(perturb=perturb))  # ValueError: bad text
    camera = SimCamera(world, renderer, mode=settings.sim_camera_mode)
    pump = SimPump(world) if has_channel(world) else None
    return Rig(
        name="sim",
        camera=camera,
        coils=SimCoils(world),
        frame_size=(int(world.size[0]), int(world.size[1])),
        um_per_px=float(world.robot.scale.um_per_px),
        fps=1.0 / world.dt,
        pipeline_factory=load_factory(settings.pipeline),
        settings=settings,
        world=world,
        monotonic_clock=settings.sim_camera_mode == "paced",
        info={"rig": "sim", "scene": settings.sim_scene, "seed": settings.sim_seed,
              "camera_mode": settings.sim_camera_mode, "pipeline": settings.pipeline,
              "perturb": perturb.describe()},
        pump=pump,
        channel_area_um2=None if pump is None else pump.channel.area_um2,
        flow_profile=None if pump is None else pump.profile,
        coil_model=HelmholtzRig(),  # the paper's coils (Table S3) and limits
        objectives=PAPER_OBJECTIVES,  # the paper's camera behind the common objectives
        robot_radius_um=world.robot.params.radius_um,
    )  # fmt: skip


def _sim_world(scene: str, seed: int) -> World:
    from hardware.sim import scenes

    if scene == "phantom":
        return scenes.vascular_phantom(seed).world
    if scene == "channel":
        return scenes.flow_channel(seed).world
    return scenes.dense_field(seed, moving_target=scene == "moving-target").world


def build_real_rig(settings: Settings, config_path: Path) -> Rig:
    """Real devices from a rig config (:mod:`hardware.rig_config`, imported lazily).

    The frame size comes from the config, or else from one frame read at start-up.
    """
    if not config_path.is_file():
        raise FileNotFoundError(f"rig config {config_path} not found (use --rig sim)")
    from hardware.rig_config import load_rig_config

    cfg = load_rig_config(config_path)
    camera = cfg.open_camera()
    try:
        width, height = cfg.camera.width, cfg.camera.height
        if width is None or height is None:
            height, width = camera.read(cfg.camera.timeout_s).image.shape[:2]
        coils = cfg.open_coils()
    except Exception:
        camera.close()
        raise
    try:
        pump = cfg.open_pump()
    except Exception:
        coils.close()
        camera.close()
        raise
    return Rig(
        name=f"real:{config_path.name}",
        camera=camera,
        coils=coils,
        frame_size=(int(width), int(height)),
        um_per_px=cfg.optics.um_per_px,
        fps=cfg.camera.fps or 25.0,
        pipeline_factory=load_factory(settings.pipeline),
        settings=settings,
        info={"rig": "real", "config": str(config_path), "pipeline": settings.pipeline,
              **cfg.model_dump(mode="json")},
        segmentation=cfg.segmentation.model_dump(exclude_none=True),
        pump=pump,
        channel_area_um2=None if cfg.pump is None else cfg.pump.channel_area_um2,
        max_pump_rate_ul_min=100.0 if cfg.pump is None else cfg.pump.max_rate_ul_min,
        coil_model=cfg.helmholtz(),
        objectives=cfg.optics.objectives,
    )  # fmt: skip


@lru_cache
def software_version() -> str:
    """Package version plus the git commit when run from a checkout."""
    try:
        version = importlib.metadata.version("vascular-parkour")
    except importlib.metadata.PackageNotFoundError:
        version = "0+unknown"
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=2,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return version
    return f"{version}+g{sha}" if sha else version
