"""Deployment files against the app they deploy (no Docker engine here, so no image is built).

Each test reads what Docker would read (the Dockerfile's instructions, the compose file as
YAML) and checks it against the service itself: the settings those variables produce, the
parser that runs the command, the route the health check probes, the port and the data
directory the app really uses.
"""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path, PurePosixPath
from typing import Any

import pytest
import yaml

from backend.cli import serve_cmd
from backend.cli.main import build_parser
from backend.settings import REPO_ROOT, BindRefused, Settings, check_bind, is_loopback
from tests.backend.service.support import client_for

TOKEN = "a-long-random-test-token"


def _instructions() -> list[tuple[str, str]]:
    """The Dockerfile as (INSTRUCTION, arguments), continuation lines joined, comments dropped."""
    text = (REPO_ROOT / "Dockerfile").read_text()
    logical = re.sub(r"\\\n", " ", text)
    out = []
    for line in logical.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.append((word.upper(), rest.strip()))
    return out


def _only(name: str) -> str:
    values = [args for word, args in _instructions() if word == name]
    assert len(values) == 1, f"expected one {name}, found {values}"
    return values[0]


def _image_env() -> dict[str, str]:
    env: dict[str, str] = {}
    for word, args in _instructions():
        if word == "ENV":
            for pair in args.split():
                key, _, value = pair.partition("=")
                env[key] = value
    return env


def _copied() -> dict[str, PurePosixPath]:
    """Build-context source → absolute path in the image, for every COPY."""
    workdir, copied = PurePosixPath("/"), {}
    for word, args in _instructions():
        if word == "WORKDIR":
            workdir = workdir / args
        elif word == "COPY":
            *sources, dest = args.split()
            for src in sources:
                target = workdir / dest
                copied[src] = target / src if dest.endswith("/") else target
    return copied


def _settings(env: dict[str, str], monkeypatch: pytest.MonkeyPatch) -> Settings:
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    return Settings(_env_file=None)  # type: ignore[call-arg]


def _compose() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((REPO_ROOT / "docker-compose.yml").read_text())
    return data


def _compose_env(svc: dict[str, Any]) -> dict[str, str]:
    """The service's environment as compose passes it, with a token supplied in ``.env``."""
    required = re.compile(r"\$\{PARKOUR_TOKEN:\?[^}]*\}")
    return {k: required.sub(TOKEN, str(v)) for k, v in svc["environment"].items()}


def _volumes(svc: dict[str, Any]) -> dict[PurePosixPath, tuple[str, str]]:
    """Container path → (source, mode) of each short-syntax volume."""
    out = {}
    for spec in svc["volumes"]:
        source, target, *mode = spec.split(":")
        out[PurePosixPath(target)] = (source, mode[0] if mode else "rw")
    return out


def test_image_command_is_parkour_serve() -> None:
    argv = json.loads(_only("CMD"))
    scripts = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert argv[0] in scripts
    assert build_parser().parse_args(argv[1:]).func is serve_cmd.run


def test_image_environment_binds_all_interfaces_only_with_a_token(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    settings = _settings(_image_env(), monkeypatch)
    assert not is_loopback(settings.host) and settings.rig == "sim"
    with pytest.raises(BindRefused):
        check_bind(settings)
    monkeypatch.setenv("PARKOUR_TOKEN", TOKEN)
    check_bind(Settings(_env_file=None))  # type: ignore[call-arg]


def test_image_holds_the_packages_the_dashboard_and_the_data_volume(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    settings = _settings(_image_env(), monkeypatch)
    copied = _copied()
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())
    packages = [p.rstrip("*") for p in project["tool"]["setuptools"]["packages"]["find"]["include"]]
    assert {"pyproject.toml", project["project"]["readme"], *packages} <= set(copied)
    assert copied["frontend"] == PurePosixPath(settings.frontend_dir)
    assert json.loads(_only("VOLUME")) == [str(settings.data_dir)]
    assert int(_only("EXPOSE")) == settings.port


def test_healthcheck_probes_a_route_that_answers_without_credentials(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    settings = _settings(_image_env(), monkeypatch)
    url = re.search(r"http://([\d.]+):(\d+)(/[\w/]*)", _only("HEALTHCHECK"))
    assert url, "the health check should probe the service over HTTP"
    host, port, path = url.groups()
    assert is_loopback(host) and int(port) == settings.port
    with client_for(tmp_path, token=TOKEN) as client:  # the container always has a token
        assert client.get(path).status_code == 200


def test_default_service_runs_the_sim_rig_on_a_published_loopback_port(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    svc = _compose()["services"]["parkour"]
    assert (REPO_ROOT / svc["build"] / "Dockerfile").is_file() and "profiles" not in svc
    assert re.fullmatch(r"\$\{PARKOUR_TOKEN:\?.+\}", svc["environment"]["PARKOUR_TOKEN"])
    settings = _settings(_compose_env(svc), monkeypatch)
    assert settings.rig == "sim"
    check_bind(settings)
    (published,) = svc["ports"]
    host_ip, _, container_port = published.split(":")
    assert is_loopback(host_ip) and int(container_port) == settings.port
    assert svc["stop_signal"] == "SIGTERM"  # uvicorn turns it into the lifespan exit: coils off


@pytest.mark.parametrize("name", ["parkour", "parkour-real"])
def test_runs_live_on_the_named_volume(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    compose = _compose()
    svc = compose["services"][name]
    settings = _settings(_compose_env(svc), monkeypatch)
    source, mode = _volumes(svc)[PurePosixPath(settings.data_dir)]
    assert source in compose["volumes"] and mode == "rw"


def test_real_rig_profile_reads_its_config_and_reaches_the_devices(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    svc = _compose()["services"]["parkour-real"]
    assert svc["profiles"] == ["real"]
    settings = _settings(_compose_env(svc), monkeypatch)
    rig = PurePosixPath(settings.rig)
    mounts = [(t, src, mode) for t, (src, mode) in _volumes(svc).items() if rig.is_relative_to(t)]
    assert len(mounts) == 1, f"{rig} should lie in exactly one mount"
    _, source, mode = mounts[0]
    assert source.startswith("./") and mode == "ro"
    inside = [d.split(":")[1] for d in svc["devices"]]
    assert any(d.startswith("/dev/ttyACM") for d in inside)  # the Mega 2560 enumerates as ACM
    assert any(d.startswith("/dev/video") for d in inside)
    assert {"dialout", "video"} <= set(svc["group_add"])  # the groups owning those nodes
