"""What the operator state keeps of the segmentation, and when it is restored
(:mod:`backend.service.segmentation`): only on the rig it was tuned on, while that rig's own
settings are unchanged; a bad rig config value is named at start-up."""

from __future__ import annotations

import pytest

from backend.service.operator_state import OperatorState, SavedSegmentation
from backend.service.segmentation import (
    restored_segmentation,
    rig_segmentation,
    saved_segmentation,
)
from backend.vision.config import Polarity, ThresholdMethod
from backend.vision.tuning import MaskTap, SegmentationSettings

OWN = SegmentationSettings()
TUNED = SegmentationSettings(polarity=Polarity.BRIGHT_ON_DARK, threshold=90, grid=12)


class Tunable:
    """A pipeline's segmentation, as the service reads it."""

    def __init__(self, settings: SegmentationSettings) -> None:
        self.settings = settings

    def segmentation(self) -> SegmentationSettings:
        return self.settings

    def set_segmentation(self, settings: SegmentationSettings) -> None:
        self.settings = settings

    def mask_tap(self) -> MaskTap:
        return MaskTap()

    def threshold_level(self) -> int | None:
        return None


def state(saved: SavedSegmentation | None) -> OperatorState:
    return OperatorState(segmentation=saved)


def test_only_a_tuning_that_is_not_the_rigs_own_is_kept() -> None:
    assert saved_segmentation(Tunable(OWN), "sim", OWN) is None
    kept = saved_segmentation(Tunable(TUNED), "sim", OWN)
    assert kept == SavedSegmentation(settings=TUNED, rig="sim", rig_settings=OWN)
    assert saved_segmentation(None, "sim", OWN) is None  # nothing to tune


def test_restored_on_the_same_rig_while_its_own_is_unchanged() -> None:
    saved = SavedSegmentation(settings=TUNED, rig="real:lab.toml", rig_settings=OWN)
    assert restored_segmentation(state(saved), "real:lab.toml", OWN) == (TUNED, None)
    assert restored_segmentation(state(None), "sim", OWN) == (OWN, None)
    assert restored_segmentation(None, "sim", OWN) == (OWN, None)


def test_dropped_on_another_rig_or_once_the_rigs_own_changed() -> None:
    saved = SavedSegmentation(settings=TUNED, rig="real:lab.toml", rig_settings=OWN)
    start, why = restored_segmentation(state(saved), "sim", OWN)
    assert start == OWN and why is not None and "tuned on rig real:lab.toml" in why
    changed = OWN.model_copy(update={"method": ThresholdMethod.TRIANGLE})
    start, why = restored_segmentation(state(saved), "real:lab.toml", changed)
    assert start == changed and why is not None
    assert "the rig's own changed" in why and "otsu" in why and "triangle" in why


def test_the_rigs_own_is_the_pipelines_defaults_under_its_config() -> None:
    own = rig_segmentation(OWN, {"polarity": "bright", "min_area": 80.0})
    assert (own.polarity, own.min_area, own.grid) == (Polarity.BRIGHT_ON_DARK, 80.0, OWN.grid)
    with pytest.raises(ValueError, match=r"\[segmentation\] min_area: .*500000"):
        rig_segmentation(OWN, {"min_area": 1e7})
