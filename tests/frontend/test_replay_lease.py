"""Run replay from the frame archive (play, speed, scrubber, plot cursor, values at the frame)
and lease changes pushed to another browser over ``/ws``, in Debian's Chromium."""

from __future__ import annotations

import json
import math
import re
import time
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, WebSocket, expect

from tests.frontend.conftest import Console, Server, shot
from tests.frontend.dash import Dash, wait_for
from tests.frontend.rest import FAR, RestOperator

pytestmark = pytest.mark.browser


def a_recorded_run(server: Server) -> dict[str, Any]:
    """The newest ended run with ≥ 20 archived frames, else a 2.5 s run made over REST."""
    for run in server.http.get("/api/runs").json():
        frames = server.http.get(f"/api/runs/{run['id']}/frames")
        if run["status"] != "running" and frames.is_success and frames.json()["count"] >= 20:
            return dict(run)
    server.restart()  # a fresh sim world: the robot is back at START
    rest = RestOperator(server, "rest-setup")
    rest.arm(targets=[FAR])
    run_id = int(rest.call("POST", "runs", {}).json()["run_id"])
    beat = [time.monotonic()]

    def recorded() -> bool:  # renew the lease meanwhile: a silent holder loses it (and the run)
        if time.monotonic() - beat[0] > 2:
            beat[0] = time.monotonic()
            rest.take()
        return server.state()["seq"] > 0 and _n_frames(server, run_id) >= 60

    wait_for(recorded, 20, "frames")
    rest.call("POST", "runs/current/stop")
    wait_for(lambda: server.http.get(f"/api/runs/{run_id}").json()["status"] != "running", 10)
    return dict(server.http.get(f"/api/runs/{run_id}").json())


def _n_frames(server: Server, run_id: int) -> int:
    r = server.http.get(f"/api/runs/{run_id}/frames")
    return int(r.json()["count"]) if r.is_success else 0


def test_replay_plays_frames_in_sync_with_the_plots(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    run = a_recorded_run(server)
    manifest = server.http.get(f"/api/runs/{run['id']}/frames").json()
    segments = f"/api/runs/{run['id']}/video"  # the mp4v segments stay downloadable
    wait_for(lambda: any(s["n_frames"] for s in server.http.get(segments).json()["segments"]))
    pg.goto(f"{server.url}/#/runs/{run['id']}")
    img = pg.locator("#replay-img")
    scrub = pg.locator("#replay-scrub")
    first = wait_for(lambda: img.get_attribute("data-seq"), 10, "the first frame", pg)
    assert int(first) == manifest["first_seq"]
    assert img.evaluate("i => i.naturalWidth") == manifest["width"]
    expect(pg.locator("#video-segments a").first).to_have_attribute("href", re.compile(r"\.mp4$"))
    # the run's H.264 video plays in the page's own <video> element
    video = "document.querySelector('#run-video')"
    expect(pg.locator("#run-video")).to_have_attribute("src", re.compile(r"/video/0\.mp4$"))
    pg.evaluate(f"{video}.muted = true; {video}.play()")
    wait_for(lambda: pg.evaluate(f"{video}.currentTime") > 0.2, what="the video playing", page=pg)
    assert pg.evaluate(f"{video}.error") is None and pg.evaluate(f"{video}.videoWidth") > 0
    pg.evaluate(f"{video}.pause()")
    cursor = pg.locator(".run-plots .uplot").first

    pg.select_option("#replay-speed", "4")
    pg.click("#replay-play")
    expect(pg.locator("#replay-play")).to_have_attribute("aria-pressed", "true")
    wait_for(lambda: int(scrub.input_value()) > 10, 10, "the scrubber to move", pg)
    pg.click("#replay-play")  # pause
    expect(pg.locator("#replay-play")).to_have_text("▶ Play")
    shown = int(wait_for(lambda: img.get_attribute("data-seq"), 15, "a frame", pg))
    assert shown > int(first)
    row = int(scrub.input_value())
    seq_at_row = int(pg.locator("#replay-now dd[data-key='Frame']").inner_text())
    wait_for(lambda: cursor.get_attribute("data-cursor-seq") == str(seq_at_row), 15, "cursor", pg)
    wait_for(lambda: int(img.get_attribute("data-seq") or -1) <= seq_at_row, 15, "frame ≤ row", pg)
    assert seq_at_row - int(img.get_attribute("data-seq") or -1) < 10  # the nearest earlier one

    n = int(scrub.get_attribute("max") or 0)
    paused = img.get_attribute("data-seq")
    far = n // 4 if row > n // 2 else 3 * n // 4  # a quarter of the run from the paused row:
    scrub.fill(str(far))  # another archived frame; image, cursor and values follow
    mid_seq = int(pg.locator("#replay-now dd[data-key='Frame']").inner_text())
    assert mid_seq != seq_at_row
    wait_for(lambda: cursor.get_attribute("data-cursor-seq") == str(mid_seq), 15, "cursor", pg)
    wait_for(lambda: img.get_attribute("data-seq") not in (None, paused), 15, "new image", pg)
    a = server.http.get(f"/api/runs/{run['id']}/frames/{first}.jpg").content
    b = server.http.get(f"/api/runs/{run['id']}/frames/{img.get_attribute('data-seq')}.jpg")
    assert b.content != a  # the image really changed, not only its label
    expect(pg.locator("#replay-now dd[data-key='Distance']")).to_contain_text("µm")
    shot(pg, "11-replay")
    assert console.errors == []


def _lease_messages(ws: WebSocket, into: list[dict[str, Any]]) -> None:
    def on_frame(payload: str | bytes) -> None:
        if isinstance(payload, str) and (msg := json.loads(payload)).get("op") == "lease":
            into.append(msg)

    ws.on("framereceived", on_frame)


def test_lease_changes_reach_another_browser_at_once(
    page: tuple[Page, Console], server: Server, browser: Browser
) -> None:
    pg, _ = page
    viewer_ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    try:
        vpg = viewer_ctx.new_page()
        pushed: list[dict[str, Any]] = []
        vpg.on("websocket", lambda ws: _lease_messages(ws, pushed))
        Dash(vpg, server).open()
        operator = Dash(pg, server).open()
        operator.take_control()
        holder = server.state()["lease"]["holder"]
        # inside the 15 s fallback poll: only the /ws push can be this quick (10 s: a loaded
        # machine delays the push, never by the poll's period)
        name = holder.split("@")[0]
        expect(vpg.locator("#st-lease")).to_have_text(f"lease {name}", timeout=10000)
        expect(vpg.locator("#st-lease")).to_have_attribute("title", re.compile(re.escape(holder)))
        assert pushed[-1]["holder"] == holder and math.isfinite(pushed[-1]["since"])
        pg.click("#lease-release")
        expect(vpg.locator("#st-lease")).to_have_text("lease free", timeout=10000)
        expect(pg.locator("#access-mode")).to_have_text("read-only")
        assert pushed[-1]["holder"] is None
    finally:
        viewer_ctx.close()
