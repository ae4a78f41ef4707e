from collections.abc import Iterator

import numpy as np
import pytest
from numpy.typing import NDArray

from backend.vision import (
    Obstacle,
    Perceiver,
    Perception,
    PerceptionConfig,
    RobotConfig,
    RobotState,
    VisionError,
)
from backend.vision.synthetic import Ellipse, Renderer, Scene, Truth
from hardware.protocols import Frame

from .video import CELLS, FRAMES, ROBOT, isolated, video_scene

#: What the ``still`` fixture (conftest.py) gives: the scene, its rendered frame, the truth.
Still = tuple[Scene, NDArray[np.uint8], Truth]

VideoRun = list[tuple[int, Truth, Perception]]


def _run_video(
    config: PerceptionConfig, halo: bool = True
) -> Iterator[tuple[int, Truth, Perception]]:
    renderer = Renderer(video_scene(halo))
    perceiver = Perceiver(config)
    perceiver.select_robot(ROBOT.at(0))
    for t in range(FRAMES):
        image, truth = renderer.frame(t)
        yield t, truth, perceiver.process(Frame(image, t / 25, t))


@pytest.fixture(scope="module", params=[True, False], ids=["halos", "merging"])
def video_run(request: pytest.FixtureRequest) -> VideoRun:
    cfg = PerceptionConfig(robot=RobotConfig(dark_threshold=70))
    return list(_run_video(cfg, halo=request.param))


def test_robot_coasts_through_merged_blobs_without_a_dark_threshold() -> None:
    cfg = PerceptionConfig(robot=RobotConfig(lost_after=30))
    coasted = 0
    for _, truth, out in _run_video(cfg, halo=False):
        r = out.robot
        assert r.state is RobotState.TRACKING
        assert r.position is not None and truth.robot is not None
        assert np.hypot(r.position[0] - truth.robot[0], r.position[1] - truth.robot[1]) < 3.0
        coasted += not r.measured
    assert coasted >= 10  # the crossings really merged the robot with cells


def test_robot_is_tracked_through_every_crossing(video_run: VideoRun) -> None:
    for t, truth, out in video_run:
        r = out.robot
        assert r.state is RobotState.TRACKING, f"frame {t}"
        assert r.position is not None and truth.robot is not None
        assert np.hypot(r.position[0] - truth.robot[0], r.position[1] - truth.robot[1]) < 2.0
        for ob in out.obstacles:  # the robot is never an obstacle
            assert np.hypot(ob.center[0] - truth.robot[0], ob.center[1] - truth.robot[1]) > 8
        if t >= 20:
            vx, vy = r.window_velocity
            assert np.hypot(vx - 2.0, vy - 0.3) <= 0.1 * np.hypot(2.0, 0.3)


def _isolated_matches(video_run: VideoRun) -> Iterator[tuple[int, int, Obstacle]]:
    """(t, cell index, obstacle) for every isolated truth cell and its detection."""
    for t, truth, out in video_run:
        iso = isolated(truth, out.shape)
        for k in np.flatnonzero(iso):
            d = [np.hypot(*(np.subtract(ob.center, truth.centers[k]))) for ob in out.obstacles]
            j = int(np.argmin(d))
            assert d[j] < 1.5, f"cell {k} missed at frame {t}"
            yield t, int(k), out.obstacles[j]


def test_ids_are_stable_without_swaps(video_run: VideoRun) -> None:
    ids: dict[int, set[int]] = {}
    for _, k, ob in _isolated_matches(video_run):
        ids.setdefault(k, set()).add(ob.id)
    assert set(ids) == set(range(len(CELLS)))
    assert all(len(v) == 1 for v in ids.values()), ids
    owners = [next(iter(v)) for v in ids.values()]
    assert len(set(owners)) == len(owners)


def test_velocities_within_ten_percent(video_run: VideoRun) -> None:
    run: dict[int, int] = {}
    checked = 0
    last_t: dict[int, int] = {}
    for t, k, ob in _isolated_matches(video_run):
        run[k] = run.get(k, 0) + 1 if last_t.get(k) == t - 1 else 1
        last_t[k] = t
        if run[k] < 16:
            continue
        v_true = np.array(CELLS[k].velocity)
        err = np.hypot(*(np.array(ob.velocity) - v_true))
        assert err <= max(0.1 * np.hypot(*v_true), 0.05), (t, k, ob.velocity, v_true)
        checked += 1
    assert checked > 400


def test_births_and_deaths_at_the_frame_edge() -> None:
    enter = Ellipse((-14.0, 60.0), (12.0, 12.0), 0.0, (2.0, 0.0))
    leave = Ellipse((200.0, 160.0), (12.0, 10.0), 0.0, (2.5, 0.0))
    renderer = Renderer(Scene(320, 240, (enter, leave), None, None, seed=2))
    perceiver = Perceiver()
    ids_enter, gone_at = set(), None
    for t in range(60):
        image, truth = renderer.frame(t)
        out = perceiver.process(Frame(image, 0.0, t))
        near = [ob for ob in out.obstacles if abs(ob.center[1] - 60) < 5]
        if t >= 6:  # ≥ 8 px of it visible
            assert len(near) == 1
            ids_enter.add(near[0].id)
        if t == 40:  # fully inside for ~25 frames: its velocity is the true one
            assert np.hypot(near[0].velocity[0] - 2.0, near[0].velocity[1]) < 0.2
            leaving_id = next(ob.id for ob in out.obstacles if abs(ob.center[1] - 160) < 5)
        if t > 40 and gone_at is None and truth.centers[1, 0] - 12 > 320:
            gone_at = t
            assert leaving_id not in perceiver.tracker.tracks  # died as soon as it left
    assert len(ids_enter) == 1  # born once at the edge, kept while entering
    assert gone_at is not None


def test_inflation_sticks_to_the_moving_cell() -> None:
    renderer = Renderer(video_scene())
    perceiver = Perceiver()
    target = None
    for t in range(40):
        image, truth = renderer.frame(t)
        out = perceiver.process(Frame(image, 0.0, t))
        if t == 5:
            ob = min(
                out.obstacles, key=lambda o: np.hypot(*np.subtract(o.center, truth.centers[6]))
            )
            target = ob.id
            perceiver.inflation[target] = 30.0
    mine = [ob for ob in out.obstacles if ob.id == target]
    assert len(mine) == 1
    assert np.hypot(*np.subtract(mine[0].center, truth.centers[6])) < 1.5
    assert mine[0].radius == pytest.approx(0.5 * mine[0].diameter + 30.0)
    assert all(ob.inflation == 0.0 for ob in out.obstacles if ob.id != target)


def test_robot_lost_after_n_frames_and_reacquired() -> None:
    renderer = Renderer(video_scene())
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(lost_after=4, dark_threshold=70)))
    perceiver.select_robot(ROBOT.at(0))
    image, _ = renderer.frame(0)
    perceiver.process(Frame(image, 0.0, 0))
    blank = np.full_like(image, 200)
    states = [perceiver.process(Frame(blank, 0.0, i)).robot for i in range(1, 7)]
    assert [s.state for s in states[:3]] == [RobotState.TRACKING] * 3
    assert not states[0].measured and states[0].missed == 1
    assert states[3].state is RobotState.LOST and states[5].state is RobotState.LOST
    image, truth = renderer.frame(3)  # the robot reappears near where it was lost
    back = perceiver.process(Frame(image, 0.0, 7)).robot
    assert back.state is RobotState.TRACKING and back.measured
    assert back.position is not None and truth.robot is not None
    assert np.hypot(back.position[0] - truth.robot[0], back.position[1] - truth.robot[1]) < 1.5


def test_robot_short_loss_is_bridged_by_the_filter() -> None:
    renderer = Renderer(video_scene())
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(dark_threshold=70)))
    perceiver.select_robot(ROBOT.at(0))
    for t in range(30):
        image, truth = renderer.frame(t)
        if t in (20, 21, 22):
            image = np.full_like(image, 200)
        r = perceiver.process(Frame(image, 0.0, t)).robot
        assert r.state is RobotState.TRACKING
    assert r.measured
    assert r.position is not None and truth.robot is not None
    assert np.hypot(r.position[0] - truth.robot[0], r.position[1] - truth.robot[1]) < 2.0


@pytest.mark.parametrize("dark_threshold", [70, None], ids=["gray", "mask"])
def test_a_robot_that_stops_while_unseen_is_found_where_it_was_last_seen(
    dark_threshold: int | None,
) -> None:
    """A fast robot (8 px/frame) goes unseen for 5 frames and stops meanwhile, as it does
    when the loop zeroes the coils on a miss: the coasting prediction runs 40 px past it, but
    the search where it was last seen finds it before it counts as lost."""
    fast = Ellipse((60.0, 240.0), (12.0, 12.0), 0.0, (8.0, 0.0))
    renderer = Renderer(Scene(640, 480, (), fast, None, noise=4.0, blur=1.0, seed=3))
    config = RobotConfig(lost_after=10, dark_threshold=dark_threshold)
    perceiver = Perceiver(PerceptionConfig(robot=config))
    perceiver.select_robot(fast.at(0))
    for t in range(10):
        perceiver.process(Frame(renderer.frame(t)[0], t / 25, t))
    stopped, truth = renderer.frame(10)
    blank = np.full_like(stopped, int(np.median(stopped)))
    for t in range(10, 15):
        assert not perceiver.process(Frame(blank, t / 25, t)).robot.measured
    back = perceiver.process(Frame(stopped, 15 / 25, 15)).robot
    assert back.state is RobotState.TRACKING and back.measured
    assert back.position is not None and truth.robot is not None
    assert np.hypot(back.position[0] - truth.robot[0], back.position[1] - truth.robot[1]) < 1.5


def test_after_dropped_frames_the_gate_widens_with_the_gap() -> None:
    """Twenty camera frames dropped while the robot turned: it is 42 px from the constant-
    velocity prediction, past the 30 px gate of one frame but inside 30·√21 px."""
    renderer = Renderer(video_scene())
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(dark_threshold=70)))
    perceiver.select_robot(ROBOT.at(0))
    for t in range(10):
        perceiver.process(Frame(renderer.frame(t)[0], t / 25, t))
    image, truth = renderer.frame(30)
    assert truth.robot is not None
    turned = np.roll(image, 42, axis=0)  # the robot 42 px below where it would be
    got = perceiver.process(Frame(turned, 30 / 25, 30)).robot
    assert got.state is RobotState.TRACKING and got.measured and got.position is not None
    # the α–β estimate moves α = 0.85 of the way to the measurement
    off = np.hypot(got.position[0] - truth.robot[0], got.position[1] - truth.robot[1] - 42)
    assert off < 0.15 * 42 + 1.5


def test_default_mask_tracking_without_dark_threshold(still: Still) -> None:
    _, image, truth = still
    assert truth.robot is not None
    perceiver = Perceiver()
    perceiver.select_robot((truth.robot[0] + 5, truth.robot[1] - 5))
    out = perceiver.process(Frame(image, 0.0, 0))
    assert out.robot.state is RobotState.TRACKING
    assert out.robot.position is not None
    assert (
        np.hypot(out.robot.position[0] - truth.robot[0], out.robot.position[1] - truth.robot[1])
        < 1.0
    )
    assert out.robot.radius == pytest.approx(12.0, abs=1.0)
    assert len(out.obstacles) == len(truth.centers) + 1  # cells + wall, robot excluded


@pytest.mark.parametrize(
    ("click", "words"),
    [
        ((700.0, 10.0), "outside"),
        ((-1.0, 10.0), "outside"),
        ((float("nan"), 1.0), "outside"),
        ((320.0, 470.0), "no blob"),
    ],
)
def test_bad_clicks_raise_and_keep_state(
    still: Still, click: tuple[float, float], words: str
) -> None:
    _, image, _ = still
    perceiver = Perceiver()
    perceiver.select_robot(click)
    with pytest.raises(VisionError, match=words):
        perceiver.process(Frame(image, 0.0, 0))
    assert perceiver.process(Frame(image, 0.0, 1)).robot.state is RobotState.UNSELECTED


def test_planning_problem_needs_a_tracked_robot(still: Still) -> None:
    _, image, _ = still
    out = Perceiver().process(Frame(image, 0.0, 0))
    with pytest.raises(VisionError, match="no tracked robot"):
        out.to_problem(goal=(1.0, 1.0))
