import json

import pytest

from backend.cli.main import main

PARTS = ("archive", "video", "db")


@pytest.mark.slow
def test_bench_storage_reports_what_a_short_run_wrote(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "storage", "--seconds", "2", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["exit"].startswith("abort: operator stop")  # it ran until the bench stopped it
    assert 1.5 < r["seconds"] < 30
    assert r["frames"] > 0 and r["video_frames"] > 0
    assert r["settings"]["stream"] == [1024, 1024] and r["settings"]["camera_fps"] == 25
    for table in ("bytes", "per_hour", "per_frame", "at_camera"):
        assert all(r[table][k] > 0 for k in PARTS), (table, r[table])
        assert r[table]["total"] == sum(r[table][k] for k in PARTS)
    for k in PARTS:
        assert r["per_hour"][k] == pytest.approx(r["bytes"][k] * 3600 / r["seconds"], abs=1)
        assert r["per_frame"][k] == pytest.approx(r["bytes"][k] / r["frames"], abs=1)
    # a JPEG of the 1024² stream is tens of kB, a telemetry row far less
    assert 10_000 < r["per_frame"]["archive"] < 1_000_000
    assert r["per_frame"]["db"] < r["per_frame"]["archive"]


def test_bench_storage_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "storage", "--seconds", "0"]) == 2
    assert "--seconds" in capsys.readouterr().err
