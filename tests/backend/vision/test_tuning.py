"""The tunable segmentation settings (:mod:`backend.vision.tuning`): bounds with units, the
round trip through :class:`PerceptionConfig`, the triangle method, and the mask tap that
copies the mask only while someone asks for it."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from backend.vision import Perceiver, PerceptionConfig
from backend.vision.config import Polarity, SegmentConfig, ThresholdMethod
from backend.vision.segment import foreground_mask, to_gray, triangle_level
from backend.vision.synthetic import Renderer
from backend.vision.tuning import MaskTap, SegmentationSettings, settings_of, with_settings
from hardware.protocols import Frame

from .conftest import still_scene


@pytest.mark.parametrize(
    ("field", "value", "why"),
    [
        ("threshold", 256, "less than or equal to 255"),
        ("threshold", -1, "greater than or equal to 0"),
        ("threshold", 1.5, "integer"),
        ("min_area", -0.1, "greater than or equal to 0"),
        ("min_area", 1e6, "less than or equal to 500000"),
        ("min_area", float("inf"), "finite"),
        ("min_area", float("nan"), "finite"),
        ("grid", 1, "greater than or equal to 2"),
        ("grid", 513, "less than or equal to 512"),
        ("flat_field", -1.0, "greater than or equal to 0"),
        ("flat_field", 3001.0, "less than or equal to 3000"),
        ("flat_field", float("inf"), "finite"),
        ("polarity", "grey", "'dark', 'bright' or 'hsv'"),
        ("method", "mean", "'fixed', 'otsu', 'triangle' or 'adaptive'"),
        ("colour", 1, "Extra inputs"),
    ],
)
def test_out_of_bounds_values_are_refused_with_the_reason(
    field: str, value: object, why: str
) -> None:
    with pytest.raises(ValidationError, match=why):
        SegmentationSettings.model_validate({field: value})


def test_every_bound_says_its_unit() -> None:
    props = SegmentationSettings.model_json_schema()["properties"]
    assert "[gray level" in props["threshold"]["description"]
    assert "[px²]" in props["min_area"]["description"]
    assert "[px]" in props["grid"]["description"]
    assert "[px]" in props["flat_field"]["description"]


def test_the_settings_round_trip_through_the_perception_config() -> None:
    base = PerceptionConfig(segment=SegmentConfig(open_px=2, max_area_fraction=0.3), um_per_px=0.5)
    assert settings_of(base) == SegmentationSettings()  # the defaults agree
    tuned = SegmentationSettings(
        polarity=Polarity.BRIGHT_ON_DARK, method=ThresholdMethod.TRIANGLE, threshold=17,
        min_area=250.0, grid=12, flat_field=180.0,
    )  # fmt: skip
    config = with_settings(base, tuned)
    assert settings_of(config) == tuned
    assert (config.segment.min_area, config.cells.g) == (250.0, 12)
    assert config.segment.flat_field_px == 180.0
    assert (config.segment.open_px, config.segment.max_area_fraction) == (2, 0.3)
    assert config.um_per_px == 0.5


def test_the_triangle_method_thresholds_at_its_own_level() -> None:
    image, _ = Renderer(still_scene()).frame(0)
    gray = to_gray(image)
    cfg = SegmentConfig(method=ThresholdMethod.TRIANGLE)
    seg = foreground_mask(image, gray, cfg)
    assert seg.level == triangle_level(gray)
    assert np.array_equal(seg.mask > 0, _opened(gray <= seg.level, cfg))


def _opened(mask: np.ndarray, cfg: SegmentConfig) -> np.ndarray:
    import cv2

    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.open_px + 1,) * 2)
    return cv2.morphologyEx(mask.astype(np.uint8) * 255, cv2.MORPH_OPEN, k) > 0


def test_the_perceiver_copies_its_mask_only_while_asked_and_keeps_the_robot() -> None:
    scene = still_scene()
    renderer = Renderer(scene)
    perceiver = Perceiver()
    image, truth = renderer.frame(0)
    perceiver.process(Frame(image, 0.0, 0))
    assert perceiver.tap.latest is None and not perceiver.tap.wanted()
    perceiver.tap.ask()
    assert truth.robot is not None
    perceiver.select_robot(truth.robot)
    perceiver.process(Frame(image, 0.04, 1))
    image, _ = renderer.frame(2)
    result = perceiver.process(Frame(image, 0.08, 2))  # the robot is tracked and erased here
    shown = perceiver.tap.latest
    assert shown is not None and shown.seq == 2
    assert shown.objects == len(result.obstacles) and shown.level == perceiver.level
    x, y = (int(round(v)) for v in result.robot.position or (0, 0))
    assert shown.mask[y // shown.scale, x // shown.scale] == 255  # not erased from the view


def test_a_mask_tap_stops_wanting_after_its_demand_window() -> None:
    tap = MaskTap(demand_s=0.0)
    tap.ask()
    assert not tap.wanted()
    tap = MaskTap(demand_s=60.0)
    tap.ask()
    assert tap.wanted()
