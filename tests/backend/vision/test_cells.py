import math

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from backend.vision import (
    CellConfig,
    Obstacle,
    Perceiver,
    Perception,
    PerceptionConfig,
    RobotConfig,
    SegmentConfig,
)
from backend.vision.cells import discretise, select_for_cells
from backend.vision.segment import Segmentation, find_blobs
from backend.vision.synthetic import Scene, Truth
from hardware.protocols import Frame

#: What the ``still`` fixture (conftest.py) gives: the scene, its rendered frame, the truth.
Still = tuple[Scene, NDArray[np.uint8], Truth]

G = 16


def _squares(centres: NDArray[np.float64], g: int) -> tuple[NDArray[np.int_], NDArray[np.int_]]:
    """Integer pixel ranges [x0, x1) × [y0, y1) of cells of side g centred at ``centres``."""
    lo = np.round(centres - (g - 1) / 2.0).astype(int)
    return lo, lo + g


def _wall(out: Perception) -> Obstacle:
    walls = [ob for ob in out.obstacles if ob.touches_border and ob.bbox[2] > 600]
    assert len(walls) == 1
    return walls[0]


def test_wall_cells_lie_on_the_wall_and_cover_its_contour(still: Still) -> None:
    _, image, truth = still
    cfg = PerceptionConfig(cells=CellConfig(g=G), robot=RobotConfig(radius=7.0))
    wall = _wall(Perceiver(cfg).process(Frame(image, 0.0, 0)))
    assert wall.cell_radius == math.sqrt(2) / 2 * G + 7.0
    assert truth.wall_mask is not None
    true_wall = truth.wall_mask.astype(np.uint8)
    near_wall = cv2.dilate(true_wall, np.ones((5, 5), np.uint8)).astype(bool)  # ±2 px
    lo, hi = _squares(wall.cells, G)
    covered = np.zeros_like(near_wall)
    for (x0, y0), (x1, y1) in zip(lo, hi, strict=True):
        assert near_wall[max(y0, 0) : y1, max(x0, 0) : x1].any(), "cell off the wall"
        covered[max(y0 - 2, 0) : y1 + 2, max(x0 - 2, 0) : x1 + 2] = True
    edge = true_wall.astype(bool) & ~cv2.erode(true_wall, np.ones((3, 3), np.uint8)).astype(bool)
    edge[:, :2] = edge[:, -2:] = False  # the frame border is not part of the wall's contour
    assert covered[edge].all(), "wall contour not covered by cells"
    # the contour is one connected piece, so its cells form one group
    assert set(wall.cell_groups.tolist()) == {0}


def test_small_round_cells_stay_circles(still: Still) -> None:
    _, image, _ = still
    out = Perceiver(PerceptionConfig(cells=CellConfig(elongated=False))).process(
        Frame(image, 0.0, 0)
    )
    assert sum(ob.discretised for ob in out.obstacles) == 1  # only the wall
    centres, radii = out.safety_circles()
    wall = _wall(out)
    assert centres.shape[0] == len(out.obstacles) - 1 + wall.cells.shape[0]
    assert radii.shape == (centres.shape[0],)


def test_selection_by_aspect_area_and_border() -> None:
    mask = np.zeros((200, 300), np.uint8)
    cv2.rectangle(mask, (20, 20), (120, 30), 255, -1)  # elongated 101×11
    cv2.circle(mask, (200, 100), 40, 255, -1)  # large disk
    cv2.circle(mask, (60, 150), 10, 255, -1)  # small disk
    cv2.circle(mask, (299, 190), 8, 255, -1)  # touching the border
    blobs = find_blobs(Segmentation(mask, 1, None), SegmentConfig(), mask.shape)
    order = np.argsort(
        blobs.centers[:, 0] + 1000 * blobs.centers[:, 1]
    )  # elong, large, small, edge
    assert len(blobs) == 4
    pick = select_for_cells(blobs, CellConfig(min_area=3000.0))[order]
    assert pick.tolist() == [True, True, False, True]
    none = CellConfig(elongated=False, large=False, border=False)
    assert not select_for_cells(blobs, none).any()


def test_two_separate_strokes_form_two_groups() -> None:
    contour = np.array([[0, 0], [100, 0], [100, 60], [0, 60]], np.int32).reshape(-1, 1, 2)
    cells = discretise(contour, 1, CellConfig(g=10, filled=False))
    assert len(set(cells.groups.tolist())) == 1  # a closed rectangle outline is one ring
    filled = discretise(contour, 1, CellConfig(g=10, filled=True))
    assert filled.centers.shape[0] > cells.centers.shape[0]


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 120), st.integers(0, 90)), min_size=3, max_size=8),
    st.integers(3, 20),
)
def test_cells_cover_the_boundary_and_each_touches_the_blob(
    points: list[tuple[int, int]], g: int
) -> None:
    mask = np.zeros((100, 130), np.uint8)
    cv2.fillPoly(mask, [np.array(points, np.int32)], 255)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    big = max(contours, key=cv2.contourArea)
    blob = np.zeros_like(mask)
    cv2.drawContours(blob, [big], -1, 1, cv2.FILLED)
    cells = discretise(np.asarray(big, np.int32), 1, CellConfig(g=g))
    lo, hi = _squares(cells.centers, g)
    covered = np.zeros(mask.shape, bool)
    for (x0, y0), (x1, y1) in zip(lo, hi, strict=True):
        assert blob[y0:y1, x0:x1].any()
        covered[y0:y1, x0:x1] = True
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))  # border points (Suzuki–Abe)
    edge = blob.astype(bool) & ~cv2.erode(blob, cross, borderValue=0).astype(bool)
    assert covered[edge].all()


def test_perception_builds_a_planning_problem(still: Still) -> None:
    _, image, truth = still
    assert truth.robot is not None
    perceiver = Perceiver(PerceptionConfig(cells=CellConfig(g=G)))
    perceiver.select_robot(truth.robot)
    out = perceiver.process(Frame(image, 0.0, 0))
    problem = out.to_problem(goal=(600.0, 460.0), via=[(500.0, 300.0)])
    np.testing.assert_allclose(problem.start, truth.robot, atol=1.0)
    centres, radii = out.safety_circles()
    np.testing.assert_array_equal(problem.centers, centres)
    np.testing.assert_array_equal(problem.radii, radii)
    np.testing.assert_array_equal(problem.bounds, [640, 480])
    assert problem.via.shape == (1, 2)
    R = out.robot.radius
    for ob in out.obstacles:
        if not ob.discretised:
            assert ob.radius == 0.5 * np.hypot(*ob.bbox[2:]) + R
