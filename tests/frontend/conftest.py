"""Fixtures for the browser tests: a real ``parkour serve`` on the sim rig (free port, temp data
dir) and Debian's Chromium driven by Playwright.  Never runs ``playwright install``."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import (
    Browser,
    ConsoleMessage,
    Page,
    Playwright,
    expect,
    sync_playwright,
)

from backend.settings import REPO_ROOT
from hardware.sim.render import NOMINAL_EXPOSURE_MS

# Every `expect` waits on the page's own state, and returns as soon as it holds; on a CI
# machine with CPU hogs the dashboard can take longer than Playwright's default 5 s to get
# there, so the suite waits up to 15 s.
expect.set_options(timeout=15_000)

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
TOKEN = "browser-test-token"
ARTIFACTS = REPO_ROOT / "test-artifacts"
VENDOR = REPO_ROOT / "frontend" / "vendor" / "uPlot.iife.min.js"
# The product pipeline (perception → AGP → escape) by default; the tests choose their click
# points from the server's own state and telemetry, so PARKOUR_TEST_PIPELINE may name another.
PIPELINE = os.environ.get("PARKOUR_TEST_PIPELINE", "backend.loop.pipeline:build_pipeline")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """``parkour serve --rig sim`` as a subprocess with a bearer token configured."""

    def __init__(
        self, data: Path, port: int | None = None, env: dict[str, str] | None = None
    ) -> None:
        self.data = data
        self.port = port or free_port()
        self.extra_env = env or {}  # e.g. PARKOUR_SIM_SCENE for a rig with a pump
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = data / f"serve-{self.port}.log"
        env = os.environ | {
            "PYTHONPATH": str(REPO_ROOT),
            "PARKOUR_PIPELINE": PIPELINE,
            "PARKOUR_TOKEN": TOKEN,
            "PARKOUR_STREAM_MAX_WIDTH": "512",
            "PARKOUR_TELEMETRY_BATCH_ROWS": "10",
        }
        env |= self.extra_env
        cmd = [sys.executable, "-m", "backend.cli.main", "serve", "--rig", "sim", "--host",
               "127.0.0.1", "--port", str(self.port), "--data-dir", str(data)]  # fmt: skip
        with self.log.open("ab") as out:
            self.proc = subprocess.Popen(
                cmd, env=env, cwd=REPO_ROOT, stdout=out, stderr=subprocess.STDOUT
            )
        self.http = httpx.Client(base_url=self.url, timeout=10)
        self._wait_up()

    def _wait_up(self) -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.log.read_text()
            with contextlib.suppress(httpx.TransportError):
                if self.http.get("/api/state").status_code == 200:
                    return
            time.sleep(0.2)
        raise AssertionError(f"server did not start:\n{self.log.read_text()}")

    def restart(self, keep_operator_state: bool = False) -> None:
        """SIGTERM, then a fresh process on the same port and data directory; without
        ``keep_operator_state`` the saved targets, robot and parameters are deleted first, so
        the new process starts as a fresh one would (no robot selected)."""
        self.stop()
        if not keep_operator_state:
            (self.data / "operator_state.json").unlink(missing_ok=True)
        self.__init__(self.data, self.port, self.extra_env)  # type: ignore[misc]

    def state(self) -> dict[str, Any]:
        return dict(self.http.get("/api/state").json())

    def said(self) -> dict[str, Any]:
        """What the server says of its loop, its manual command and its last events: for the
        message of a wait that timed out."""
        st = self.state()
        keys = ("state", "run_id", "robot", "coils_active", "camera_ok", "fps", "estop")
        events = self.http.get("/api/events", params={"limit": 8}).json()
        return {
            "state": {k: st.get(k) for k in keys},
            "manual": self.http.get("/api/manual").json(),
            "events": [f"{e['kind']}: {e['message']}" for e in events],
        }

    def reset(self) -> None:
        """The operator state a test may leave behind, gone: no run, no E-stop, no targets or
        waypoints, the sim camera's nominal exposure and gain, the rig's scale and segmentation,
        no speed sweep or fitted speed model, the lease free (the server is shared by the whole
        session)."""
        deadline = time.monotonic() + 30
        op = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "test-reset"}
        assert self.http.post("/api/lease", json={"takeover": True}, headers=op).is_success
        for protocol in self.http.get("/api/protocols", params={"limit": 5}).json():
            if protocol["state"] not in ("completed", "stopped", "aborted"):  # it would go on
                self.http.post(f"/api/protocols/{protocol['id']}/abort", headers=op)
        if self.state()["run_id"] is not None:
            self.http.post("/api/runs/current/stop", headers=op)
        self.http.post("/api/estop/clear", headers=op)
        self.http.delete("/api/calibration/speed", headers=op)  # a sweep left running
        while (speed := self.http.get("/api/calibration/speed").json())["phase"] == "running":
            assert time.monotonic() < deadline, "the speed sweep did not end"
            time.sleep(0.05)
        if speed["phase"] != "idle":
            assert self.http.post("/api/calibration/speed/discard", headers=op).is_success
        if speed["model"] is not None:
            assert self.http.delete("/api/calibration/speed/model", headers=op).is_success
        nominal = {"exposure_ms": NOMINAL_EXPOSURE_MS, "gain_db": 0.0}
        assert self.http.put("/api/camera", json=nominal, headers=op).is_success
        rig = {"um_per_px": self.http.get("/api/camera/scale").json()["rig_um_per_px"]}
        assert self.http.put("/api/camera/scale", json=rig, headers=op).is_success
        own = self.http.get("/api/segmentation").json()["rig"]  # the rig's own segmentation
        assert self.http.put("/api/segmentation", json=own, headers=op).is_success
        for name in ("targets", "waypoints"):
            assert self.http.delete(f"/api/{name}", headers=op).is_success
        while self.state()["run_id"] is not None:
            assert time.monotonic() < deadline, "the run did not stop"
            time.sleep(0.05)
        assert self.http.delete("/api/lease", headers=op).is_success

    def stop(self) -> None:
        self.http.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert VENDOR.is_file(), "run frontend/build.sh (make does) to vendor uPlot first"
    srv = Server(tmp_path_factory.mktemp("dashboard"))
    yield srv
    srv.stop()


@pytest.fixture(autouse=True)
def _fresh_operator_state(request: pytest.FixtureRequest) -> None:
    """Every test that uses the shared server starts from the same operator state."""
    if "server" in request.fixturenames:
        server: Server = request.getfixturevalue("server")
        server.reset()


@pytest.fixture(scope="session")
def playwright() -> Iterator[Playwright]:
    assert Path(CHROMIUM).is_file(), "apt-get install -y chromium (make test does)"
    with sync_playwright() as pw:
        yield pw


@pytest.fixture(scope="session")
def browser(playwright: Playwright) -> Iterator[Browser]:
    b = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
    yield b
    b.close()


class Console:
    """Console errors and uncaught page errors of one page."""

    def __init__(self, page: Page) -> None:
        self.errors: list[str] = []
        self.page_errors: list[str] = []
        page.on("console", self._console)
        page.on("pageerror", lambda exc: self.page_errors.append(str(exc)))

    def _console(self, msg: ConsoleMessage) -> None:
        if msg.type == "error":
            self.errors.append(msg.text)


@pytest.fixture
def page(browser: Browser) -> Iterator[tuple[Page, Console]]:
    context = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    pg = context.new_page()
    console = Console(pg)
    yield pg, console
    context.close()
    assert not console.page_errors, console.page_errors


def shot(page: Page, name: str) -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path
