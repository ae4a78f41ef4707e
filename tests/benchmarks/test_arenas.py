from pathlib import Path

import numpy as np

from backend.scene_io import load_scene
from benchmarks.generators import (
    ARENA_COUNTS,
    arena_path,
    load_arenas,
    make_arena,
    random_problems,
    write_arenas,
)
from planners.geometry import point_clearance


def test_stored_arenas_match_the_generator(tmp_path: Path) -> None:
    written = write_arenas(tmp_path)
    for path, count in zip(written, ARENA_COUNTS, strict=True):
        assert path.read_text() == arena_path(count).read_text()


def test_arenas_follow_the_paper() -> None:
    arenas = load_arenas()
    assert sorted(arenas) == [10, 20, 30, 40, 50, 60]
    for count, scene in arenas.items():
        p = scene.to_problem()
        assert (scene.width, scene.height) == (2000, 2000)
        assert len(scene.obstacles) == count
        assert all(o.r == 50 for o in scene.obstacles)
        np.testing.assert_array_equal(p.radii, 75.0)
        assert p.start[0] < 200 and p.start[1] < 200
        assert p.goal[0] > 1800 and p.goal[1] > 1800
        assert point_clearance(np.stack([p.start, p.goal]), p.centers, p.radii).min() > 0


def test_generator_is_seeded() -> None:
    assert make_arena(20) == make_arena(20)
    assert make_arena(20, seed=1) != make_arena(20, seed=2)
    assert load_scene(arena_path(10)) == make_arena(10)


def test_random_scenes_cover_every_direction() -> None:
    problems = random_problems(400, seed=3)
    again = random_problems(400, seed=3)
    assert all(np.array_equal(a.centers, b.centers) for a, b in zip(problems, again, strict=True))
    d = np.array([p.goal - p.start for p in problems])
    assert (d[:, 0] == 0).any() and (d[:, 1] == 0).any() and (d[:, 0] < 0).any()
    counts = [len(p.radii) for p in problems]
    assert min(counts) < 10 and max(counts) > 60
    for p in problems:
        ends = np.stack([p.start, p.goal])
        assert point_clearance(ends, p.centers, p.radii).min() > 0
