"""Live segmentation tuning (issue #17 item 4): the operator's settings and the mask tap.

:class:`SegmentationSettings` is the part of :class:`~backend.vision.config.PerceptionConfig`
an operator tunes while looking at the mask: polarity, threshold method, fixed level
[gray level], smallest blob [px²], the wall grid's cell side g [px] and the flat field's
feature size [px] (0 = off; :func:`backend.vision.segment.flatten`).  It is typed and
bounded once here, for the REST body, the saved operator state, the run record and
``parkour detect``.

:class:`MaskTap` hands the latest frame's foreground mask to whoever asked for it (the
dashboard's mask and overlay views) without slowing the loop: the perceiver copies its mask
only while someone asked within :data:`MASK_DEMAND_S`, and nothing is drawn or encoded on the
loop's thread.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from backend.vision.config import PerceptionConfig, Polarity, ThresholdMethod

#: The largest smallest-blob area the operator may set [px²] (a 5 MP frame's tenth).
MAX_MIN_AREA = 500_000.0
#: The largest flat-field feature size the operator may set [px] (a 5 MP frame's side).
MAX_FLAT_FIELD = 3000.0
#: A mask request keeps the perceiver copying masks this long [s] (the view polls faster).
MASK_DEMAND_S = 2.0


class SegmentationSettings(BaseModel):
    """What the Segmentation panel tunes; every value is bounded (422 at the REST boundary).

    ``threshold`` is used by the ``fixed`` method only (Otsu and triangle find their level on
    every frame; ``adaptive`` thresholds each pixel against its neighbourhood).  ``hsv``
    polarity keeps pixels inside the HSV box of :class:`~backend.vision.config.SegmentConfig`
    and ignores method and threshold.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    polarity: Polarity = Field(
        default=Polarity.DARK_ON_BRIGHT,
        description="dark: objects darker than the background (bright field); bright: "
        "brighter (fluorescence, dark field); hsv: inside the HSV box",
    )
    method: ThresholdMethod = Field(
        default=ThresholdMethod.OTSU,
        description="fixed: the threshold below; otsu, triangle: found on every frame; "
        "adaptive: the local mean",
    )
    threshold: Annotated[int, Field(ge=0, le=255)] = Field(
        default=128, description="the fixed method's level [gray level, 0-255]"
    )
    min_area: Annotated[float, Field(ge=0.0, le=MAX_MIN_AREA)] = Field(
        default=30.0, description="smaller blobs are ignored [px²]"
    )
    grid: Annotated[int, Field(ge=2, le=512)] = Field(
        default=24, description="cell side g of walls and large contours [px]"
    )
    flat_field: Annotated[float, Field(ge=0.0, le=MAX_FLAT_FIELD)] = Field(
        default=0.0,
        description="divide the illumination out first, keeping features up to this size "
        "[px] (a vignette, a drifting lamp); 0 = off",
    )


def settings_of(config: PerceptionConfig) -> SegmentationSettings:
    """The tunable part of ``config``."""
    seg = config.segment
    return SegmentationSettings(
        polarity=seg.polarity,
        method=seg.method,
        threshold=seg.threshold,
        min_area=seg.min_area,
        grid=config.cells.g,
        flat_field=seg.flat_field_px,
    )


def with_settings(config: PerceptionConfig, settings: SegmentationSettings) -> PerceptionConfig:
    """``config`` with ``settings`` in place of its tunable part (the rest kept)."""
    segment = config.segment.model_copy(
        update={
            "polarity": settings.polarity,
            "method": settings.method,
            "threshold": settings.threshold,
            "min_area": settings.min_area,
            "flat_field_px": settings.flat_field,
        }
    )
    cells = config.cells.model_copy(update={"g": settings.grid})
    return config.model_copy(update={"segment": segment, "cells": cells})


@dataclass(frozen=True, slots=True)
class MaskFrame:
    """One frame's foreground mask (255 = object, robot included) at 1/``scale`` of the frame,
    the frame's ``seq`` and (H, W) ``shape`` [px], the global ``level`` it was thresholded at
    (None for adaptive and HSV) and the number of ``objects`` found (the robot not counted)."""

    seq: int
    mask: NDArray[np.uint8]
    scale: int
    shape: tuple[int, int]
    level: int | None
    objects: int


class MaskTap:
    """The newest :class:`MaskFrame`, kept only while someone wants it.

    :meth:`wanted` (the loop, once per frame) is one clock read and a compare; only then does
    the loop copy its mask and :meth:`publish` it (a reference swap).  A reader calls
    :meth:`ask` and reads :attr:`latest` from any thread.
    """

    def __init__(self, demand_s: float = MASK_DEMAND_S) -> None:
        self.demand_s = demand_s
        self._until = 0.0  # monotonic [s]
        self._frame: MaskFrame | None = None

    def wanted(self) -> bool:
        return time.monotonic() < self._until

    def ask(self) -> None:
        """Keep masks coming for :attr:`demand_s` from now."""
        self._until = time.monotonic() + self.demand_s

    @property
    def latest(self) -> MaskFrame | None:
        return self._frame

    def publish(self, frame: MaskFrame) -> None:
        self._frame = frame
