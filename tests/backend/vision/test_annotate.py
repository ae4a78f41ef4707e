import cv2
import numpy as np
from numpy.typing import NDArray

from backend.vision import Overlay, Perceiver, RobotState, annotate
from backend.vision.annotate import (
    GREEN,
    GREY,
    ORANGE,
    YELLOW,
    draw_q_compass,
    hud_lines,
    raw_frame,
)
from backend.vision.synthetic import Scene, Truth
from hardware.protocols import Frame

#: What the ``still`` fixture (conftest.py) gives: the scene, its rendered frame, the truth.
Still = tuple[Scene, NDArray[np.uint8], Truth]


def _has_colour(
    image: NDArray[np.uint8], colour: tuple[int, int, int], region: tuple[int, int, int, int]
) -> bool:
    x0, y0, x1, y1 = region
    patch = image[y0:y1, x0:x1].astype(int)
    return bool((np.abs(patch - np.array(colour)).sum(axis=2) < 60).any())


def test_annotation_draws_on_a_copy(still: Still) -> None:
    _, image, truth = still
    assert truth.robot is not None
    perceiver = Perceiver()
    perceiver.select_robot(truth.robot)
    perc = perceiver.process(Frame(image, 0.0, 0))
    assert perc.robot.state is RobotState.TRACKING
    before = image.copy()
    target = (60.0, 440.0)
    overlay = Overlay(
        path=[[10, 470], [300, 470], [600, 460]],
        waypoints=[[300, 470]],
        targets=[target],
        operator_waypoints=[[200, 465]],
        case_label="Case I",
        fps=24.8,
    )
    out = annotate(image, perc, overlay)
    np.testing.assert_array_equal(image, before)  # input untouched
    assert out.shape == image.shape and out.dtype == np.uint8
    ob = perc.obstacles[0]
    x, y = round(ob.center[0] + ob.radius), round(ob.center[1])
    assert _has_colour(out, GREEN, (x - 2, y - 2, x + 3, y + 3))  # safety zone, green
    tx, ty = int(target[0]), int(target[1])
    assert _has_colour(out, YELLOW, (tx - 10, ty - 10, tx + 11, ty + 11))  # target, yellow
    lines = hud_lines(perc, overlay)
    assert any("fps" in s for s in lines) and any("Case I" in s for s in lines)
    assert any("contours" in s for s in lines)


def test_annotating_a_gray_frame_gives_bgr(still: Still) -> None:
    _, image, _ = still
    gray = image[:, :, 0].copy()
    perc = Perceiver().process(Frame(gray, 0.0, 0))
    out = annotate(gray, perc)
    assert out.shape == (*gray.shape, 3)


def test_max_width_downscales_and_draws_at_scaled_coordinates(still: Still) -> None:
    _, image, truth = still
    perc = Perceiver().process(Frame(image, 0.0, 0))
    target = (60.0, 440.0)
    width = image.shape[1] // 2
    out = annotate(image, perc, Overlay(targets=[target]), max_width=width)
    s = width / image.shape[1]
    assert out.shape[1] == width and abs(out.shape[0] - image.shape[0] * s) <= 1
    ob = perc.obstacles[0]
    x, y = round((ob.center[0] + ob.radius) * s), round(ob.center[1] * s)
    assert _has_colour(out, GREEN, (x - 2, y - 2, x + 3, y + 3))  # zone drawn where it lands
    tx, ty = round(target[0] * s), round(target[1] * s)
    assert _has_colour(out, YELLOW, (tx - 6, ty - 6, tx + 7, ty + 7))
    assert annotate(image, perc, max_width=10 * image.shape[1]).shape == image.shape


def test_raw_frame_is_the_scaled_picture_with_nothing_drawn(still: Still) -> None:
    _, image, _ = still
    np.testing.assert_array_equal(raw_frame(image), image)
    assert raw_frame(image) is not image  # a copy: the camera's buffer is never shared
    gray = image[:, :, 0].copy()
    np.testing.assert_array_equal(raw_frame(gray)[:, :, 1], gray)
    half = raw_frame(image, image.shape[1] // 2)
    size = (image.shape[1] // 2, round(image.shape[0] / 2))
    np.testing.assert_array_equal(half, cv2.resize(image, size, interpolation=cv2.INTER_LINEAR))


def test_the_q_compass_draws_each_action_in_its_direction_with_its_verdict() -> None:
    img = np.zeros((200, 200, 3), np.uint8)
    q = (0.0, 1.0, 9.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)  # 45° best, but vetoed: 315° taken
    draw_q_compass(img, (100, 100), 10, q, vetoed=(2,), thick=1)

    def at(angle_deg: float, r: float, colour: tuple[int, int, int]) -> bool:
        """The pixel r [px] out at angle_deg is (near) that colour (lines are antialiased)."""
        a = np.radians(angle_deg)
        x, y = round(100 + r * np.cos(a)), round(100 + r * np.sin(a))
        return _has_colour(img, colour, (x, y, x + 1, y + 1))

    # bars start 12 px out and are 30 px × (0.15 + 0.85 · (Q − Q_min) / (Q_max − Q_min)) long
    assert at(45, 20, GREY)  # vetoed: grey, however high its Q
    assert at(315, 20, ORANGE) and at(315, 33, ORANGE)  # taken: the allowed one of highest Q
    assert not at(315, 40, ORANGE)  # its Q is 7/9 of the way: 24 px long
    assert at(90, 16, YELLOW)  # action 3 (90°, down the image): allowed, not taken
    assert at(0, 16, YELLOW) and not at(0, 23, YELLOW)  # action 1: Q 1 of 9, 7 px long
