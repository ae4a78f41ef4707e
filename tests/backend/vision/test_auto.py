"""The segmentation auto (:mod:`backend.vision.auto`): a known answer on a real photograph that
scikit-image ships (24 coins), the polarity of synthetic bright-field frames and of their
negative, the triangle method where Otsu cuts through a vignetted background, the speck
floor, and a frame with nothing to find."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from backend.vision import Perceiver, PerceptionConfig
from backend.vision.auto import NoSegmentation, auto_segment
from backend.vision.config import Polarity, ThresholdMethod
from backend.vision.synthetic import Renderer
from backend.vision.tuning import SegmentationSettings, with_settings
from hardware.protocols import Frame

from .conftest import COINS, coins, still_scene


def perceived(image: NDArray[np.uint8], settings: SegmentationSettings) -> int:
    """Obstacles the pipeline's perceiver finds in ``image`` with ``settings``."""
    config = with_settings(PerceptionConfig(), settings)
    return len(Perceiver(config).process(Frame(image, 0.0, 0)).obstacles)


def test_auto_counts_the_24_coins_of_skimage() -> None:
    image = coins()
    assert perceived(image, SegmentationSettings()) == 0  # the defaults (dark) find nothing
    result = auto_segment(image, SegmentationSettings())
    s = result.settings
    assert (s.polarity, s.method) == (Polarity.BRIGHT_ON_DARK, ThresholdMethod.OTSU)
    assert result.chosen.objects == COINS
    assert perceived(image, s) == COINS  # what the loop then sees
    dark = [c for c in result.candidates if c.polarity is Polarity.DARK_ON_BRIGHT]
    assert any(c.refused and "background" in c.refused for c in dark)


def test_the_speck_floor_drops_what_otsu_alone_counts_too() -> None:
    image = coins()
    otsu = SegmentationSettings(polarity=Polarity.BRIGHT_ON_DARK)
    assert perceived(image, otsu) == COINS + 1  # a 47 px² speck at the default 30 px²
    s = auto_segment(image, otsu).settings
    assert 47 < s.min_area < 1000  # a tenth of the median coin (~1400 px²)
    high = auto_segment(image, otsu.model_copy(update={"min_area": 2000.0})).settings
    assert high.min_area == 2000.0  # the caller's floor is never lowered


def test_bright_field_frames_are_dark_objects_and_their_negative_bright() -> None:
    image, truth = Renderer(still_scene()).frame(0)
    objects = len(truth.centers) + 2  # the cells, the wall and the unselected robot
    base = SegmentationSettings(grid=16)
    s = auto_segment(image, base).settings
    assert s.polarity is Polarity.DARK_ON_BRIGHT and s.grid == 16
    assert perceived(image, s) == objects
    negative = auto_segment(255 - image, base)
    assert negative.settings.polarity is Polarity.BRIGHT_ON_DARK
    assert negative.chosen.objects == objects


def vignetted(seed: int = 1) -> tuple[NDArray[np.uint8], int]:
    """Five small dark disks on a noisy background that is bright in the middle and falls off
    towards the corners: one wide, skewed background peak."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:300, 0:400]
    image = 170 + 40 * np.exp(-(((xx - 200) / 180) ** 2 + ((yy - 150) / 150) ** 2))
    image = image + rng.normal(0, 6, image.shape)
    centres = [(50, 50), (300, 80), (200, 200), (350, 250), (100, 240)]
    for x, y in centres:
        image[(xx - x) ** 2 + (yy - y) ** 2 < 64] = 120
    return np.clip(image, 0, 255).astype(np.uint8), len(centres)


def test_triangle_wins_where_otsu_splits_the_background() -> None:
    image, n = vignetted()
    result = auto_segment(image, SegmentationSettings())
    assert result.settings.method is ThresholdMethod.TRIANGLE
    assert result.settings.polarity is Polarity.DARK_ON_BRIGHT
    assert result.chosen.objects == n and result.chosen.stability == 1.0
    otsu = next(
        c for c in result.candidates
        if (c.polarity, c.method) == (Polarity.DARK_ON_BRIGHT, ThresholdMethod.OTSU)
    )  # fmt: skip
    assert otsu.level > result.chosen.level + 10  # Otsu's level lies inside the background
    assert perceived(image, result.settings) == n


def test_a_uniform_frame_has_nothing_to_find() -> None:
    with pytest.raises(NoSegmentation, match="no polarity and method finds objects"):
        auto_segment(np.full((64, 64), 128, np.uint8), SegmentationSettings())
