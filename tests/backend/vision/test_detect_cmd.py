import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from backend.cli.main import main
from backend.vision.synthetic import Renderer, Truth

from .conftest import coins, still_scene


@pytest.fixture
def image_file(tmp_path: Path) -> tuple[Path, Truth]:
    image, truth = Renderer(still_scene()).frame(0)
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), image)
    return path, truth


def test_detect_json_with_robot_and_annotation(
    image_file: tuple[Path, Truth], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, truth = image_file
    out_png = tmp_path / "annotated.png"
    assert truth.robot is not None
    x, y = truth.robot
    code = main(["detect", str(path), "--robot", f"{x},{y}", "--out", str(out_png), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["robot"]["state"] == "tracking"
    assert abs(data["robot"]["position"][0] - x) < 1.0
    assert len(data["obstacles"]) == len(truth.centers) + 1  # cells + wall
    annotated = cv2.imread(str(out_png))
    assert annotated is not None
    assert annotated.shape == (480, 640, 3)
    original = cv2.imread(str(path))
    assert original is not None
    corner = (slice(0, 40), slice(0, 120))  # --out keeps the burned-in HUD, top left
    assert np.abs(annotated[corner].astype(int) - original[corner]).mean() > 10


def test_detect_text_summary(
    image_file: tuple[Path, Truth], capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = image_file
    assert main(["detect", str(path)]) == 0
    assert "obstacles in" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--robot", "900,10"], "outside"),
        (["--robot", "320,470"], "no blob"),
        (["--robot", "1;2"], "X,Y"),
        (["--grid", "1"], "bad option"),
    ],
)
def test_detect_bad_input_exits_2(
    image_file: tuple[Path, Truth],
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    words: str,
) -> None:
    path, _ = image_file
    assert main(["detect", str(path), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err


def test_detect_unreadable_image_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    assert main(["detect", str(bad)]) == 2
    assert main(["detect", str(tmp_path / "missing.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("parkour: error: cannot") for line in err)


def test_detect_auto_finds_the_24_coins(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "coins.png"
    cv2.imwrite(str(path), coins())
    assert main(["detect", str(path)]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("0 obstacles")  # the defaults
    assert main(["detect", str(path), "--auto"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("auto: polarity bright, method otsu (level ")
    assert lines[-1].startswith("24 obstacles")
    assert main(["detect", str(path), "--auto", "--json", "--grid", "8"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["obstacles"]) == out["auto"]["objects"] == 24
    assert out["auto"]["settings"]["polarity"] == "bright" and out["auto"]["settings"]["grid"] == 8


def test_detect_auto_on_a_blank_image_says_why(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "blank.png"
    cv2.imwrite(str(path), np.full((64, 64), 128, np.uint8))
    assert main(["detect", str(path), "--auto"]) == 2
    assert "no polarity and method finds objects" in capsys.readouterr().err
