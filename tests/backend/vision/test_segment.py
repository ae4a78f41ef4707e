from collections.abc import Sequence

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from backend.vision import Obstacle, Perceiver, PerceptionConfig, SegmentConfig, VisionError
from backend.vision.config import CellConfig, Polarity, ThresholdMethod
from backend.vision.segment import (
    Blobs,
    check_image,
    find_blobs,
    flat_gray,
    flatten,
    foreground_mask,
    to_gray,
)
from backend.vision.synthetic import Scene, Truth
from hardware.protocols import Frame

#: What the ``still`` fixture (conftest.py) gives: the scene, its rendered frame, the truth.
Still = tuple[Scene, NDArray[np.uint8], Truth]


def _match(obstacles: Sequence[Obstacle], centre: NDArray[np.float64]) -> tuple[Obstacle, float]:
    d = [np.hypot(ob.center[0] - centre[0], ob.center[1] - centre[1]) for ob in obstacles]
    i = int(np.argmin(d))
    return obstacles[i], d[i]


@pytest.mark.parametrize("method", ["otsu", "fixed", "adaptive"])
def test_centres_within_1px_and_safety_radii_within_2px(still: Still, method: str) -> None:
    scene, image, truth = still
    R = 9.0
    cfg = PerceptionConfig(
        segment=SegmentConfig(
            method=ThresholdMethod(method), threshold=150, adaptive_block=101, adaptive_c=25
        ),
        cells=CellConfig(elongated=False),
    )
    cfg = cfg.model_copy(update={"robot": cfg.robot.model_copy(update={"radius": R})})
    out = Perceiver(cfg).process(Frame(image, 0.0, 0))
    for centre, (hw, hh) in zip(truth.centers, truth.half_extents, strict=True):
        ob, dist = _match(out.obstacles, centre)
        assert dist <= 1.0
        expected = 0.5 * np.hypot(2 * hw, 2 * hh) + R
        assert ob.radius == pytest.approx(expected, abs=2.0)
        assert ob.radius == pytest.approx(0.5 * np.hypot(*ob.bbox[2:]) + R)


def test_bright_on_dark_fluorescence(still: Still) -> None:
    _, image, truth = still
    inverted = 255 - image
    cfg = PerceptionConfig(segment=SegmentConfig(polarity=Polarity.BRIGHT_ON_DARK))
    out = Perceiver(cfg).process(Frame(inverted, 0.0, 0))
    for centre in truth.centers:
        assert _match(out.obstacles, centre)[1] <= 1.0


def test_hsv_range_finds_only_dyed_cells() -> None:
    image = np.full((200, 300, 3), 220, np.uint8)
    cv2.circle(image, (80, 100), 20, (40, 40, 200), -1)  # red dyed cell (BGR)
    cv2.circle(image, (200, 100), 20, (90, 90, 90), -1)  # unstained gray cell
    seg = SegmentConfig(polarity=Polarity.HSV_RANGE, hsv_low=(0, 120, 80), hsv_high=(10, 255, 255))
    gray = to_gray(image)
    blobs = find_blobs(foreground_mask(image, gray, seg), seg, gray.shape)
    assert len(blobs) == 1
    np.testing.assert_allclose(blobs.centers[0], [80, 100], atol=0.5)


def test_holes_are_not_obstacles_and_area_limits_apply() -> None:
    image = np.full((300, 300), 230, np.uint8)
    cv2.circle(image, (150, 150), 60, 40, 12)  # a ring: one external contour, hole ignored
    cv2.circle(image, (30, 30), 2, 40, -1)  # speck below min_area
    seg = SegmentConfig(method=ThresholdMethod.FIXED, threshold=128, min_area=50.0, open_px=0)
    blobs = find_blobs(foreground_mask(image, image, seg), seg, image.shape)
    assert len(blobs) == 1
    np.testing.assert_allclose(blobs.centers[0], [150, 150], atol=0.5)
    small_max = seg.model_copy(update={"max_area_fraction": 0.01})
    assert len(find_blobs(foreground_mask(image, image, small_max), small_max, image.shape)) == 0


def test_a_downscaled_mask_keeps_centres_within_its_factor(still: Still) -> None:
    _, image, truth = still
    cfg = PerceptionConfig(segment=SegmentConfig(downscale=2))
    out = Perceiver(cfg).process(Frame(image, 0.0, 0))
    for centre, (hw, hh) in zip(truth.centers, truth.half_extents, strict=True):
        ob, dist = _match(out.obstacles, centre)
        assert dist <= 2.0
        assert ob.radius == pytest.approx(0.5 * np.hypot(2 * hw, 2 * hh), abs=2.0)


def test_automatic_downscale_only_for_large_frames() -> None:
    seg = SegmentConfig()
    assert seg.scale_for((480, 640)) == 1
    assert seg.scale_for((2048, 2448)) == 2
    assert SegmentConfig(downscale=3).scale_for((480, 640)) == 3


@pytest.mark.parametrize(
    ("image", "words"),
    [
        (np.zeros((0, 0, 3), np.uint8), "empty"),
        (np.zeros((5, 400, 3), np.uint8), "smaller"),
        (np.zeros((100, 100, 4), np.uint8), "BGR"),
        (np.zeros((100, 100, 3, 1), np.uint8), "BGR"),
        (np.zeros((100, 100, 3), np.float32), "dtype"),
        ([[1, 2], [3, 4]], "numpy"),
    ],
)
def test_bad_images_raise_clear_errors(image: object, words: str) -> None:
    with pytest.raises(VisionError, match=words):
        check_image(image)
    with pytest.raises(VisionError, match=words):
        # deliberately not a uint8 array: Perceiver must reject it at run time
        Perceiver().process(Frame(image, 0.0, 0))  # type: ignore[arg-type]


def test_gray_input_is_accepted(still: Still) -> None:
    _, image, truth = still
    out = Perceiver().process(Frame(to_gray(image), 0.0, 0))
    assert _match(out.obstacles, truth.centers[0])[1] <= 1.0


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError):
        SegmentConfig(adaptive_block=50)
    for bad in (-1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError):
            SegmentConfig(flat_field_px=bad)
    with pytest.raises(ValueError):
        SegmentConfig(hsv_low=(100, 0, 0), hsv_high=(10, 255, 255))


def _vignetted(
    polarity: Polarity = Polarity.DARK_ON_BRIGHT, v: float = 0.6
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """Cells of radius 20 px (one in a corner) on a field × (1 − v·ρ²/2), the simulated
    microscope's vignette (hardware.sim.perturb), and the mask of the field ≥ 6 px from any
    cell.  Dark cells (60) on a bright field (220), or bright ones (200) on a dark one (80)."""
    h, w = 400, 600
    field, cell = (220.0, 60.0) if polarity is Polarity.DARK_ON_BRIGHT else (80.0, 200.0)
    img = np.full((h, w), field)
    clear = np.ones((h, w), np.uint8)
    for x, y in DISKS:
        cv2.circle(img, (x, y), 20, cell, -1)
        cv2.circle(clear, (x, y), 26, 0, -1)
    yy, xx = np.mgrid[0:h, 0:w]
    rho2 = (2 * xx / w - 1) ** 2 + (2 * yy / h - 1) ** 2
    return np.clip(img * (1 - v * rho2 / 2), 0, 255).astype(np.uint8), clear.astype(bool)


DISKS = ((40, 40), (150, 120), (300, 200), (450, 300))


def _finds_the_cells(blobs: Blobs) -> bool:
    """Exactly the cells of :func:`_vignetted`: centres within 1 px, boxes 41 ± 2 px."""
    if len(blobs) != len(DISKS):
        return False
    for x, y in DISKS:
        i = int(np.argmin(np.hypot(blobs.centers[:, 0] - x, blobs.centers[:, 1] - y)))
        near = np.hypot(blobs.centers[i, 0] - x, blobs.centers[i, 1] - y) <= 1.0
        if not (near and (np.abs(blobs.bbox[i, 2:] - 41) <= 2).all()):
            return False
    return True


@pytest.mark.parametrize("polarity", [Polarity.DARK_ON_BRIGHT, Polarity.BRIGHT_ON_DARK])
def test_a_flat_field_divides_a_vignette_out_and_keeps_the_cells(polarity: Polarity) -> None:
    image, _ = _vignetted(polarity)
    plain = SegmentConfig(polarity=polarity, min_area=100.0)
    flat = plain.model_copy(update={"flat_field_px": 100.0})
    # the global threshold takes the dim corners for cells, or cuts the corner cell short
    for seg, expected in ((plain, False), (flat, True)):
        gray = flat_gray(image, seg)
        blobs = find_blobs(foreground_mask(image, gray, seg), seg, image.shape)
        assert _finds_the_cells(blobs) is expected
    assert (flat_gray(image, plain) == image).all()  # no flat field: the gray image itself
    hsv = flat.model_copy(update={"polarity": Polarity.HSV_RANGE})
    assert (flat_gray(image, hsv) == image).all()  # the HSV box reads no gray level


def test_a_flat_field_levels_the_field() -> None:
    image, clear = _vignetted()
    out = flatten(image, 100.0, Polarity.DARK_ON_BRIGHT)
    spread = np.percentile(out[clear], 99) - np.percentile(out[clear], 1)
    raw = np.percentile(image[clear], 99) - np.percentile(image[clear], 1)
    assert raw >= 80 and spread <= 0.5 * raw  # measured 36 against 88
    assert np.percentile(out[~clear], 50) < 0.5 * np.percentile(out[clear], 1)  # cells stay dark


def test_a_feature_wider_than_the_flat_field_fades() -> None:
    image = np.full((400, 600), 220, np.uint8)
    cv2.circle(image, (300, 200), 120, 60, -1)  # 240 px across, the flat field keeps ≤ 100
    out = flatten(image, 100.0, Polarity.DARK_ON_BRIGHT)
    assert out[200, 300] > 150  # its middle reads as field: the documented limit
