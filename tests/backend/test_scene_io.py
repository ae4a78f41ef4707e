import json
from pathlib import Path

import numpy as np
import pytest

from backend.scene_io import SceneError, load_scene, parse_scene

SCENE = {
    "width": 2000,
    "height": 2000,
    "robot_radius": 25,
    "start": [60, 60],
    "goal": [1940, 1940],
    "obstacles": [{"x": 400, "y": 300, "r": 50, "inflate": 10}],
    "waypoints": [[900, 200]],
}


def test_safety_radius_is_r_plus_robot_plus_inflate() -> None:
    problem = parse_scene(SCENE).to_problem()
    np.testing.assert_allclose(problem.radii, [85.0])
    np.testing.assert_allclose(problem.via, [[900, 200]])


@pytest.mark.parametrize(
    ("patch", "needle"),
    [
        ({"obstacles": [{"x": 1, "y": 1, "r": -5}]}, "obstacles.0.r"),
        ({"start": [1]}, "start"),
        ({"goal": [1, 2, 3]}, "same number"),
        ({"width": 0}, "width"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_bad_scenes_give_one_line_reasons(patch: dict[str, object], needle: str) -> None:
    with pytest.raises(SceneError) as err:
        parse_scene({**SCENE, **patch})
    assert needle in str(err.value)
    assert "\n" not in str(err.value)


def test_nan_and_malformed_json_are_rejected(tmp_path: Path) -> None:
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(SCENE).replace("400", "NaN"))
    with pytest.raises(SceneError, match="non-finite"):
        load_scene(bad)
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(SceneError, match="not valid JSON"):
        load_scene(broken)
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "missing.json")
