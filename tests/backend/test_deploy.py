"""Deployment files: the compose file's structure and the Dockerfile (no Docker engine here)."""

from __future__ import annotations

from typing import Any

import yaml

from backend.settings import REPO_ROOT


def _compose() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((REPO_ROOT / "docker-compose.yml").read_text())
    return data


def test_default_service_runs_the_sim_rig_on_a_data_volume() -> None:
    compose = _compose()
    svc = compose["services"]["parkour"]
    assert svc["build"] == "." and "profiles" not in svc
    env = svc["environment"]
    assert env["PARKOUR_RIG"] == "sim" and env["PARKOUR_DATA_DIR"] == "/data"
    assert env["PARKOUR_HOST"] == "0.0.0.0" and env["PARKOUR_TOKEN"].startswith("${PARKOUR_TOKEN:?")
    assert svc["ports"] == ["127.0.0.1:8000:8000"]
    assert "parkour-data:/data" in svc["volumes"] and "parkour-data" in compose["volumes"]
    assert svc["stop_signal"] == "SIGTERM"


def test_real_rig_profile_passes_serial_and_camera_through() -> None:
    svc = _compose()["services"]["parkour-real"]
    assert svc["profiles"] == ["real"]
    assert "/dev/ttyACM0:/dev/ttyACM0" in svc["devices"]
    assert any(d.startswith("/dev/video") for d in svc["devices"])
    assert {"dialout", "video"} <= set(svc["group_add"])
    assert svc["environment"]["PARKOUR_RIG"] != "sim"
    assert "parkour-data:/data" in svc["volumes"]


def test_dockerfile_serves_with_data_volume() -> None:
    text = (REPO_ROOT / "Dockerfile").read_text()
    lines = [line.strip() for line in text.splitlines()]
    assert lines[0].startswith("#") and any(x.startswith("FROM python:3.11") for x in lines)
    assert 'CMD ["parkour", "serve"]' in lines and "EXPOSE 8000" in lines
    assert 'VOLUME ["/data"]' in lines and "PARKOUR_DATA_DIR=/data \\" in lines
    assert "USER parkour" in lines
