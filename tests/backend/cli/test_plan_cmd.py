import json
from collections.abc import Mapping
from pathlib import Path

import pytest

from backend.cli.main import main

SCENE = {
    "width": 1000,
    "height": 600,
    "robot_radius": 10,
    "start": [50, 300],
    "goal": [950, 300],
    "obstacles": [{"x": 500, "y": 310, "r": 60, "inflate": 5}],
}


def write(tmp_path: Path, data: str | Mapping[str, object], name: str = "scene.json") -> str:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


@pytest.mark.parametrize("planner", ["agp", "optimal"])
def test_plan_prints_the_contract_object(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], planner: str
) -> None:
    assert main(["plan", write(tmp_path, SCENE), "--planner", planner]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"planner", "status", "length", "elapsed_ms", "nodes", "waypoints"}
    assert out["planner"] == planner and out["status"] in ("exact", "repaired")
    assert out["nodes"][0] == [50, 300] and out["waypoints"][-1] == [950, 300]
    assert out["length"] > 900


def test_options_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "out.png"
    code = main(
        ["plan", write(tmp_path, SCENE), "--alpha", "3", "--spacing", "25", "--plot", str(png)]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    steps = [
        ((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5
        for a, b in zip(out["waypoints"], out["waypoints"][1:], strict=False)
    ]
    assert max(steps) <= 25 + 1e-9
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_path_exits_3(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocked = dict(SCENE, goal=[500, 310])
    assert main(["plan", write(tmp_path, blocked)]) == 3
    assert json.loads(capsys.readouterr().out)["status"] == "goal_in_collision"


BAD = {
    "invalid JSON": "{not json",
    "missing field": json.dumps({k: v for k, v in SCENE.items() if k != "goal"}),
    "negative radius": json.dumps(dict(SCENE, obstacles=[{"x": 1, "y": 2, "r": -3}])),
    "NaN": json.dumps(SCENE).replace("950", "NaN", 1),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    assert main(["plan", write(tmp_path, BAD[case])]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("parkour: error: ") and captured.err.count("\n") == 1


@pytest.mark.parametrize(
    "args", [["--planner", "nope"], ["--spacing", "0"], ["--alpha", "nan"], ["--missing-file"]]
)
def test_bad_options_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str]
) -> None:
    scene = write(tmp_path, SCENE)
    argv = (
        ["plan", str(tmp_path / "absent.json")]
        if args == ["--missing-file"]
        else ["plan", scene, *args]
    )
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("parkour: error: ") and err.count("\n") == 1


SCENE_3D = {
    "width": 1000,
    "height": 1000,
    "depth": 1000,
    "robot_radius": 5,
    "start": [10, 10, 10],
    "goal": [900, 900, 900],
    "obstacles": [{"x": 450, "y": 450, "z": 460, "r": 60}, {"x": 300, "y": 320, "z": 280, "r": 40}],
}


def test_3d_scene_goes_to_agp3d_and_plots(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    png = tmp_path / "scene3d.png"
    assert main(["plan", write(tmp_path, SCENE_3D), "--planes", "8", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["planner"] == "agp3d" and out["status"] in ("exact", "repaired")
    assert out["waypoints"][0] == SCENE_3D["start"] and out["waypoints"][-1] == SCENE_3D["goal"]
    assert png.stat().st_size > 10_000


def test_2d_only_planner_on_3d_scene_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plan", write(tmp_path, SCENE_3D), "--planner", "optimal"]) == 2
    assert "2D" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("patch", "name"),
    [
        ({"goal": [1200, 300]}, "goal"),
        ({"start": [50, -1]}, "start"),
        ({"waypoints": [[400, 100], [500, 700]]}, "waypoints.1"),
    ],
)
def test_point_outside_the_frame_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], patch: dict[str, object], name: str
) -> None:
    assert main(["plan", write(tmp_path, dict(SCENE, **patch))]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert f"{name} (" in captured.err and "outside the 1000 × 600 px frame" in captured.err


@pytest.mark.parametrize("planner", ["agp", "optimal", "wastar"])
def test_waypoint_in_a_zone_names_its_index(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], planner: str
) -> None:
    # waypoint 0 is clear, waypoint 1 lies inside the obstacle's zone
    scene = dict(SCENE, waypoints=[[300, 100], [500, 330]])
    assert main(["plan", write(tmp_path, scene), "--planner", planner]) == 3
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "waypoint_in_collision" and out["waypoint_index"] == 1


def test_clear_waypoints_are_visited_and_carry_no_index(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = dict(SCENE, waypoints=[[300, 100], [700, 500]])
    assert main(["plan", write(tmp_path, scene)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "waypoint_index" not in out and out["status"] in ("exact", "repaired")
    for w in ([300, 100], [700, 500]):
        assert w in out["waypoints"]
