"""The types shared by the scenario episode and its two drivers (oracle and pipeline): what to
run and what one frame decided.  Kept apart so that the drivers never import the episode."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

from backend.loop.contract import AnnotatedImage, Controller, NavSettings
from backend.scenarios.detection import FrameDetection
from backend.vision.config import ThresholdMethod
from hardware.protocols import FieldCommand
from hardware.sim.perturb import Perturbations
from hardware.sim.world import WorldSnapshot

__all__ = ["Driver", "DriverMode", "DriverStep", "NavSettings", "PerceptionFixes", "RunConfig"]

DriverMode = Literal["oracle", "pipeline"]


@dataclass(frozen=True, slots=True)
class PerceptionFixes:
    """Pipeline mode's perception fixes of issue #14 item 2, each switchable so that what it
    buys can be measured (``parkour bench perception-error --fixes``): ``manoeuvre`` restarts an
    obstacle track's velocity fit at a bounce (:class:`backend.vision.config.TrackConfig`
    ``manoeuvre_px``), ``buffer`` puts the one-frame buffer δ = v_m + v̂_c,max in the safety
    zones (:func:`backend.loop.pipeline.observation`), ``robot`` reports the robot where it was
    measured (α = 1 in its α–β filter, :class:`backend.vision.config.RobotConfig`) instead of
    15 % of the way back toward the prediction, which lags a turn.  All three are the
    product's defaults; ``none`` is the pipeline before them."""

    manoeuvre: bool = True
    buffer: bool = True
    robot: bool = True

    @classmethod
    def parse(cls, text: str) -> PerceptionFixes:
        """``none``, ``all`` or a comma-separated subset of ``manoeuvre,buffer,robot``."""
        names = {n.strip() for n in text.split(",") if n.strip()}
        if names == {"all"}:
            return cls()
        if names == {"none"}:
            return cls(manoeuvre=False, buffer=False, robot=False)
        unknown = names - set(FIXES)
        if unknown or not names:
            raise ValueError(f"unknown fix {sorted(unknown)[0] if unknown else text!r}; "
                             f"choose none, all or any of {', '.join(FIXES)}")  # fmt: skip
        return cls(**{n: n in names for n in FIXES})

    def describe(self) -> str:
        return ",".join(n for n in FIXES if getattr(self, n)) or "none"


FIXES = ("manoeuvre", "buffer", "robot")


@dataclass(frozen=True, slots=True)
class RunConfig:
    """What to run: controller, local-only (``use_global=False``), driver, frame budget,
    whether the navigator's collision veto is on (off = the paper's controllers alone), the
    navigator settings, the simulated camera's perturbations (pipeline mode only; their
    seed is the run's), the perception fixes (pipeline mode only), the segmentation's flat-field
    feature size [px] (0 = off) and threshold method (None = the default; both pipeline mode
    only, :class:`backend.vision.config.SegmentConfig`) and whether oracle mode's zones are the
    paper's (``paper_zones``, :class:`backend.scenarios.oracle.OracleObserver`)."""

    controller: Controller = Controller.RULE
    use_global: bool = True
    mode: DriverMode = "oracle"
    max_frames: int | None = None  # None: the scenario's budget
    safety_filter: bool = True  # the navigator's collision veto (planners.navigation.veto)
    nav: NavSettings = field(default_factory=NavSettings)
    camera: Perturbations = field(default_factory=Perturbations)
    fixes: PerceptionFixes = field(default_factory=PerceptionFixes)
    paper_zones: bool = False
    flat_field_px: float = 0.0
    threshold: ThresholdMethod | None = None


@dataclass(frozen=True, slots=True)
class DriverStep:
    """One frame's decision: command, navigator mode, target index, stage times [ms], the
    annotated frame, or the function drawing it (drawn only when a sink wants frames), and in
    pipeline mode the detection of the frame it acted on (None: no frame arrived)."""

    command: FieldCommand
    mode: str
    target_index: int
    finished: bool
    stage_ms: dict[str, float]
    image: AnnotatedImage | None = None
    detection: FrameDetection | None = None


class Driver(Protocol):
    """Turns the current world snapshot into a field command (oracle or full pipeline)."""

    def act(self, snap: WorldSnapshot) -> DriverStep: ...
