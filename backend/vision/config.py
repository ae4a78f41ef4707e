"""Perception settings (validated with pydantic; units [px], [px²], [frames]).

One frozen model per stage, gathered in :class:`PerceptionConfig`, so the web settings
and the CLI build the same object.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class Polarity(StrEnum):
    """What counts as foreground."""

    DARK_ON_BRIGHT = "dark"  # bright-field: cells darker than the background
    BRIGHT_ON_DARK = "bright"  # fluorescence: cells brighter than the background
    HSV_RANGE = "hsv"  # dyed cells and particles: pixels inside an HSV box


class ThresholdMethod(StrEnum):
    """How the gray level that splits foreground from background is found."""

    FIXED = "fixed"  # ``threshold``, as given
    OTSU = "otsu"  # per frame, Otsu's: the level that best separates two classes
    TRIANGLE = "triangle"  # per frame, the triangle method: for one dominant background peak
    ADAPTIVE = "adaptive"  # per pixel, the local mean minus ``adaptive_c``


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class SegmentConfig(_Frozen):
    """Thresholding, clean-up and blob filtering (paper: Environmental Information).

    ``downscale`` thresholds and finds contours on an image reduced by that integer factor
    (0 = automatic: 2 above ``auto_pixels`` pixels, else 1); boxes are then whole multiples
    of the factor [px].
    ``flat_field_px`` > 0 divides the illumination out of the gray image before a gray-level
    threshold (:func:`backend.vision.segment.flatten`): a vignette or a lamp's drift no longer
    moves the global threshold.  It must exceed the largest dark feature (an obstacle, a cluster
    of touching ones, a wall's width) [px]: a larger one would be taken for illumination and
    fade from the mask.  0 (the default) = off.
    """

    polarity: Polarity = Polarity.DARK_ON_BRIGHT
    method: ThresholdMethod = ThresholdMethod.OTSU
    threshold: Annotated[int, Field(ge=0, le=255)] = 128
    adaptive_block: Annotated[int, Field(ge=3)] = 51
    adaptive_c: float = 10.0
    hsv_low: tuple[int, int, int] = (0, 80, 40)
    hsv_high: tuple[int, int, int] = (179, 255, 255)
    open_px: Annotated[int, Field(ge=0, le=15)] = 1
    close_px: Annotated[int, Field(ge=0, le=15)] = 0
    min_area: NonNeg = 30.0
    max_area_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    downscale: Annotated[int, Field(ge=0, le=8)] = 0
    auto_pixels: Annotated[int, Field(ge=1)] = 2_500_000
    flat_field_px: NonNeg = 0.0

    def scale_for(self, shape: tuple[int, int]) -> int:
        """The downscale factor used for a frame of ``shape`` (H, W)."""
        if self.downscale:
            return self.downscale
        return 2 if shape[0] * shape[1] > self.auto_pixels else 1

    @model_validator(mode="after")
    def _check(self) -> SegmentConfig:
        if self.adaptive_block % 2 == 0:
            raise ValueError("adaptive_block must be odd")
        if any(lo > hi for lo, hi in zip(self.hsv_low, self.hsv_high, strict=True)):
            raise ValueError("hsv_low must not exceed hsv_high")
        return self


class CellConfig(_Frozen):
    """Which contours become g×g grid cells (paper: Noncircular obstacles and boundaries).

    A contour is discretised when it is elongated (aspect ≥ ``min_aspect``), large
    (area ≥ ``min_area``) or touches the frame border, each switchable.  ``filled`` keeps cells
    holding any blob pixel instead of only contour (boundary) pixels.
    """

    g: Annotated[int, Field(ge=2, le=512)] = 24
    elongated: bool = True
    min_aspect: Annotated[float, Field(ge=1.0)] = 2.5
    large: bool = True
    min_area: NonNeg = 20000.0
    border: bool = True
    filled: bool = False


class RobotConfig(_Frozen):
    """Click selection and the α–β tracker of the microrobot.

    ``alpha`` = 1 reports the robot where it was measured (the filter's velocity still
    predicts the search window and bridges missed frames); a smaller α pulls the estimate back
    toward the prediction, which lags every turn (α = 0.85 until issue #14: robot error p95
    1.8 px against 0.2 px in pipeline mode, docs/benchmarks.md).
    ``dark_threshold`` (optional) measures the robot in its search window from
    ``gray < dark_threshold`` (an opaque Ni-capped bead is darker than cells), which keeps it
    separable from a touching cell; otherwise the shared mask is used.
    """

    click_radius: Pos = 40.0
    radius: NonNeg | None = None  # R [px]; None = measured from the selected blob
    alpha: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    beta: Annotated[float, Field(gt=0.0, le=2.0)] = 0.3
    gate: Pos = 30.0
    area_ratio: Annotated[float, Field(gt=1.0)] = 1.4
    lost_after: Annotated[int, Field(ge=1)] = 10
    window: Annotated[int, Field(ge=2)] = 15
    dark_threshold: Annotated[int, Field(ge=1, le=255)] | None = None
    erase_margin: NonNeg = 3.0


class TrackConfig(_Frozen):
    """Hungarian obstacle association with a distance gate [px] and velocity window.

    A sample whose box diagonal differs from the track's by more than ``size_tolerance``
    (relative) is treated as occluded or merged for up to ``max_odd`` frames.  A sample further
    than ``manoeuvre_px`` [px] (and ``manoeuvre_sigmas`` × the track's RMS residual) from the
    track's prediction is a change of motion, a bounce: the velocity fit restarts from the
    track's last sample, so the new velocity is known a frame later instead of after half a
    window (None: never restart).
    """

    gate: Pos = 40.0
    max_missed: Annotated[int, Field(ge=0)] = 5
    max_occluded: Annotated[int, Field(ge=0)] = 50
    size_tolerance: Annotated[float, Field(gt=0.0)] = 0.15
    max_odd: Annotated[int, Field(ge=0)] = 25
    window: Annotated[int, Field(ge=2)] = 15
    edge_margin: NonNeg = 2.0
    manoeuvre_px: Pos | None = 2.0
    manoeuvre_sigmas: NonNeg = 4.0


class PerceptionConfig(_Frozen):
    """All perception settings; ``um_per_px`` is display-only (pixels are used internally)."""

    segment: SegmentConfig = SegmentConfig()
    cells: CellConfig = CellConfig()
    robot: RobotConfig = RobotConfig()
    track: TrackConfig = TrackConfig()
    um_per_px: Pos | None = None
