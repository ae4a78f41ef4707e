"""Manual drive in Debian's Chromium (issue #17): the keyboard and a synthetic gamepad move the
sim robot the way they are pushed, the coils go to zero on letting go (measured on the server:
``/api/state``'s ``coils_active``), the gamepad's E-STOP button latches, and a viewer without
the lease cannot drive.

How soon the coils are at zero is bounded here by :data:`LATE_S`, a freeze detector that a busy
CI machine cannot fail; the watchdog's own bound (``DEADMAN_S``, 150 ms) is a figure of
``parkour bench safety``."""

from __future__ import annotations

from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from backend.loop.safety import MANUAL_TTL_S
from tests.frontend.conftest import TOKEN, Console, Server
from tests.frontend.dash import Dash, wait_for

pytestmark = pytest.mark.browser
LATE_S = 1.0  # zeroed later than this after letting go: the page or the watchdog is stuck
START = (60.0, 60.0)  # the dense scene's robot start [px]
REST = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "manual-setup"}
PAD = """
window.__pad = {
  id: "synthetic pad", index: 0, connected: true, mapping: "standard", timestamp: 0,
  axes: [0, 0, 0, 0],
  buttons: Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 })),
};
navigator.getGamepads = () => [window.__pad];
"""


def select_robot(server: Server) -> tuple[float, float]:
    """A fresh world (the shared one's cells may have pushed the robot off its start), and
    the robot selected at START."""
    server.restart()
    http = server.http
    assert http.post("/api/lease", json={"takeover": True}, headers=REST).is_success
    assert http.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=REST).is_success
    assert http.delete("/api/lease", headers=REST).is_success
    robot = wait_for(lambda: server.state()["robot"], 10, "the tracked robot")
    return float(robot[0]), float(robot[1])


def robot_at(server: Server) -> tuple[float, float]:
    x, y = server.state()["robot"]
    return float(x), float(y)


def seconds_until_coils_off(pg: Page, server: Server) -> float:
    """From the moment the page let go (its own clock, ``releasedAt`` [epoch ms]) until the
    server zeroed the coils (its own record of the last manual zero, ``zeroed_at`` [epoch s];
    one host, one clock), once the server says nothing drives them.  Negative: the deadman
    had them at zero already (the page's refreshes were late)."""
    released = wait_for(lambda: pg.evaluate("window.parkour.manual.releasedAt"), 5, "let go")

    def at_zero() -> Any:
        m = server.http.get("/api/manual").json()
        off = not m["driving"] and not server.state()["coils_active"]
        return off and m["zeroed_at"] is not None and m

    zero = wait_for(at_zero, 5, "the coils at zero")
    if zero["zero_reason"] == "deadman":
        assert MANUAL_TTL_S <= zero["zero_after_refresh_s"] <= LATE_S, zero
    return float(zero["zeroed_at"]) - released / 1e3


def moved(server: Server, start: tuple[float, float], axis: int, sign: float) -> Any:
    now = robot_at(server)
    return (now[axis] - start[axis]) * sign > 30.0 and now


def test_keyboard_and_gamepad_drive_the_robot_and_letting_go_zeroes_the_coils(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    x0, y0 = select_robot(server)
    pg.add_init_script(PAD)
    dash = Dash(pg, server).open()
    dash.take_control()
    pg.click("#manual-h")  # the panel opens (it starts closed, to leave the side its room)
    pg.click("#manual-start")
    run_id = wait_for(lambda: server.state()["run_id"], 10, "the manual run", pg)
    expect(pg.locator("#manual-pad")).to_have_attribute("data-active", "true")

    # the keyboard: away from the nearer side wall of the 2000 px arena
    key, sign = ("d", 1.0) if x0 < 1000 else ("a", -1.0)
    pg.locator("#live-canvas").focus()
    pg.keyboard.down(key)
    # freeze bounds: a busy machine's frames can be stale (older than 0.25 s) for a while,
    # and a stale frame holds the coils at zero
    said = server.said
    wait_for(lambda: server.state()["coils_active"], 20, "the coils driven", pg, said)
    start = robot_at(server)
    wait_for(lambda: moved(server, start, 0, sign), 20, f"the robot driven by {key!r}", pg, said)
    drives = [body for what, body in dash.posts if what == "POST manual" and body["speed"] > 0]
    assert drives and all(body["assist"] is True for body in drives)  # "Assisted" by default
    pg.evaluate("window.parkour.manual.releasedAt = null")
    pg.keyboard.up(key)
    off_after_key = seconds_until_coils_off(pg, server)
    assert off_after_key <= LATE_S, off_after_key

    # the gamepad's left stick: up or down, away from the nearer wall
    sy = 1.0 if robot_at(server)[1] < 1000 else -1.0
    start = robot_at(server)
    pg.evaluate(f"window.__pad.axes = [0, {sy}, 0, 0]")
    wait_for(lambda: moved(server, start, 1, sy), 20, "the robot driven by the stick", pg, said)
    expect(pg.locator("#manual-gamepad")).to_have_text("gamepad: synthetic pad")
    pg.evaluate("window.parkour.manual.releasedAt = null")
    pg.evaluate("window.__pad.axes = [0, 0, 0, 0]")
    off_after_stick = seconds_until_coils_off(pg, server)
    assert off_after_stick <= LATE_S, off_after_stick

    # the run is the operator's manual run, with telemetry
    events = server.http.get(f"/api/runs/{run_id}/events").json()
    assert {"run_kind": "manual"} in [e["data"] for e in events if e["kind"] == "run_started"]
    assert server.http.get(f"/api/runs/{run_id}").json()["n_telemetry"] > 10

    # the gamepad's E-STOP button latches, with or without a run
    pg.evaluate("window.__pad.buttons[1] = { pressed: true, touched: true, value: 1 }")
    wait_for(lambda: server.state()["estop"], 5, "the E-stop from the gamepad", pg)
    pg.evaluate("window.__pad.buttons[1] = { pressed: false, touched: false, value: 0 }")
    wait_for(lambda: server.state()["run_id"] is None, 10, "the run ended by the E-stop", pg)
    assert not server.state()["coils_active"]
    run = server.http.get(f"/api/runs/{run_id}").json()
    assert (run["status"], run["reason"]) == ("abort", "E-stop")
    assert not console.errors, console.errors
    print(f"coils off {off_after_key * 1e3:.0f} ms after the key, "
          f"{off_after_stick * 1e3:.0f} ms after the stick")  # fmt: skip


def test_a_viewer_without_the_lease_cannot_drive(browser: Browser, server: Server) -> None:
    select_robot(server)
    http = server.http
    assert http.post("/api/lease", json={"takeover": True}, headers=REST).is_success
    assert http.post("/api/runs", json={"kind": "manual"}, headers=REST).status_code == 201
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    try:
        pg = context.new_page()
        dash = Dash(pg, server).open()
        expect(pg.locator("#manual-start")).to_be_disabled()
        expect(pg.locator("#manual-pad")).to_have_attribute("data-active", "false")
        pg.locator("#live-canvas").focus()
        pg.keyboard.down("d")
        for _ in range(5):  # held for half a second: nothing is sent, nothing drives
            pg.wait_for_timeout(100)
            assert not server.state()["coils_active"]
        pg.keyboard.up("d")
        assert dash.last_post("POST manual") is None
        status = pg.evaluate(
            """async () => (await fetch("/api/manual", { method: "POST",
                headers: { "Content-Type": "application/json" },
                body: JSON.stringify({ heading: 0, speed: 1 }) })).status"""
        )
        assert status == 401  # no token: a viewer
        other = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "another-operator"}
        r = http.post("/api/manual", json={"heading": 0, "speed": 1}, headers=other)
        assert r.status_code == 403 and "lease" in r.json()["detail"]  # a token, no lease
        assert not server.state()["coils_active"]
    finally:
        context.close()


def test_a_field_test_holds_a_field_for_its_time_limit_and_zero_ends_it(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    dash = Dash(pg, server).open()
    pg.click("#manual-h")
    expect(pg.locator("#field-apply")).to_be_disabled()  # a viewer
    dash.take_control()
    expect(pg.locator("#field-apply")).to_be_enabled()
    pg.fill("#field-f", "10")
    pg.fill("#field-b0", "2")
    pg.fill("#field-seconds", "1.5")
    pg.click("#field-apply")
    status = pg.locator("#field-status")
    expect(status).to_contain_text("B₀ 2 mT at 10 Hz")
    assert dash.last_post("POST field") == {"alpha_deg": 0, "beta_deg": 90, "frequency_hz": 10,
                                            "amplitude_mt": 2, "seconds": 1.5}  # fmt: skip
    wait_for(lambda: server.state()["coils_active"], what="the field on", page=pg)
    # the server's timer ends it: nothing the page does
    wait_for(lambda: not server.state()["coils_active"], what="the timer's zero", page=pg)
    expect(status).to_have_text("coils at zero")

    pg.fill("#field-seconds", "30")
    pg.click(".field-axis[data-axis='1']")  # the Y pair alone
    expect(status).to_contain_text("uniform (0, 1, 0) mT")
    wait_for(lambda: server.state()["coils_active"], what="the Y pair on", page=pg)
    pg.click("#field-zero")
    expect(status).to_have_text("coils at zero")
    assert not server.state()["coils_active"]
    assert not console.errors, console.errors
