"""Perception: microscope frames → obstacles with stable ids, safety zones and a tracked
microrobot (paper: Environmental Information; Noncircular obstacles and boundaries).

No web imports.  Entry point: ``Perceiver(config).process(frame) -> Perception``.
"""

from backend.vision.annotate import Overlay, annotate
from backend.vision.config import (
    CellConfig,
    PerceptionConfig,
    Polarity,
    RobotConfig,
    SegmentConfig,
    ThresholdMethod,
    TrackConfig,
)
from backend.vision.perceive import Perceiver
from backend.vision.types import (
    Obstacle,
    Perception,
    RobotEstimate,
    RobotState,
    VisionError,
    um_per_px,
)

__all__ = [
    "CellConfig",
    "Obstacle",
    "Overlay",
    "Perceiver",
    "Perception",
    "PerceptionConfig",
    "Polarity",
    "RobotConfig",
    "RobotEstimate",
    "RobotState",
    "SegmentConfig",
    "ThresholdMethod",
    "TrackConfig",
    "VisionError",
    "annotate",
    "um_per_px",
]
