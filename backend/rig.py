"""Build the rig (camera + coils + pipeline factory) from the settings.

``rig = "sim"`` gives :class:`hardware.sim.camera.SimCamera` and
:class:`hardware.sim.coils.SimCoils` on one seeded :mod:`hardware.sim` world; any other value
is the path of a real-rig config read by :mod:`hardware.rig_config` (lazy import).  The
pipeline comes from ``settings.pipeline`` (``module:callable``, default
``backend.loop.pipeline:build_pipeline``), imported lazily and called with a
:class:`PipelineContext`.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import subprocess
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from backend.loop.contract import FramePipeline, PipelineContext, PipelineFactory
from backend.settings import REPO_ROOT, Settings
from hardware.protocols import Camera, CoilDriver

if TYPE_CHECKING:
    from hardware.sim.world import World


@dataclass
class Rig:
    """Devices plus the pipeline factory; ``monotonic_clock`` is False when frames carry a
    simulated capture time (then frame age cannot be measured and staleness is not checked)."""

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

    def build_pipeline(self) -> FramePipeline:
        speed = None if self.world is None else self.world.speed_for_frequency
        ctx = PipelineContext(
            frame_size=self.frame_size,
            um_per_px=self.um_per_px,
            fps=self.fps,
            stream_max_width=self.settings.stream_max_width,
            speed_model=speed,
            world=self.world,
        )
        return self.pipeline_factory(ctx)

    def close(self) -> None:
        """Coils to zero and closed, camera closed (each best effort)."""
        try:
            self.coils.zero()
        finally:
            self.coils.close()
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
    from hardware.sim.camera import SimCamera
    from hardware.sim.coils import SimCoils
    from hardware.sim.perturb import Perturbations
    from hardware.sim.render import RenderConfig, Renderer

    if world is None:
        world = _sim_world(settings.sim_scene, settings.sim_seed)
    perturb = Perturbations.parse(settings.sim_perturb).with_seed(settings.sim_seed)
    renderer = Renderer.for_world(world, RenderConfig(perturb=perturb))  # ValueError: bad text
    camera = SimCamera(world, renderer, mode=settings.sim_camera_mode)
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
    )  # fmt: skip


def _sim_world(scene: str, seed: int) -> World:
    from hardware.sim import scenes

    if scene == "phantom":
        return scenes.vascular_phantom(seed).world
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
