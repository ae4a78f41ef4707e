"""What an operator must be able to trust (issue 16): an edit is never overwritten, the E-STOP
keys never steal a control's keys, a takeover is confirmed and announced with its reason, the
operator's targets come back after a restart, the phone layout shows the E-STOP, the status and
the frame, and a late run-detail answer never replaces a newer one."""

from __future__ import annotations

import json
import re
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, Route, expect

from tests.frontend.conftest import TOKEN, Console, Server, shot
from tests.frontend.dash import Dash, wait_for
from tests.frontend.rest import RestOperator

pytestmark = pytest.mark.browser
REST = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "rest-setup"}
OFF_SCREEN = """(ids) => ids.filter((id) => {
  const r = document.getElementById(id).getBoundingClientRect();
  return !(r.width > 0 && r.height > 0 && r.left >= 0 && r.top >= 0
    && r.right <= innerWidth && r.bottom <= innerHeight);
})"""


def clear_estop(server: Server) -> None:
    """Clear a latched E-stop over REST (it needs control), then give the lease back."""
    http = server.http
    assert http.post("/api/lease", json={"takeover": True}, headers=REST).is_success
    assert http.post("/api/estop/clear", headers=REST).is_success
    assert http.delete("/api/lease", headers=REST).is_success


def estops(dash: Dash) -> int:
    return [what for what, _ in dash.posts].count("POST estop")


def test_a_field_being_typed_in_keeps_its_value_and_is_sent(
    page: tuple[Page, Console], server: Server
) -> None:
    """The issue's repro: change α, Tab, type 30 into R while α's change is in flight."""
    pg, _ = page
    dash = Dash(pg, server).open()
    dash.take_control()
    before = server.state()["params"]
    alpha = 7.5 if before["alpha"] != 7.5 else 8.0
    held: list[Route] = []
    pg.route("**/api/params", held.append)  # hold α's answer until R is being typed in
    pg.fill("#p-alpha", f"{alpha:g}")
    pg.press("#p-alpha", "Tab")
    wait_for(lambda: held, 5, "α's PUT", pg)
    radius = pg.locator("#p-robot_radius")
    expect(radius).to_be_focused()
    pg.keyboard.press("Control+a")
    pg.keyboard.type("30")
    held.pop().continue_()
    pg.unroute("**/api/params")
    wait_for(lambda: server.state()["params"]["alpha"] == alpha, 5, "α applied", pg)
    expect(pg.locator("#p-alpha")).not_to_have_attribute("data-pending", "true")
    expect(pg.locator("#p-alpha")).to_have_value(f"{alpha:g}")
    expect(radius).to_have_value("30")  # neither α's answer nor the state push redrew R
    pg.press("#p-robot_radius", "Tab")
    assert dash.wait_posts("PUT params", 2) == {"robot_radius": 30}
    wait_for(lambda: server.state()["params"]["robot_radius"] == 30, 5, "R applied", pg)
    expect(radius).to_have_value("30")

    pg.fill("#p-robot_radius", "600")  # over the bound: kept with a plain message and the unit
    pg.press("#p-robot_radius", "Tab")
    msg = pg.locator("#p-robot_radius-msg")
    expect(msg).to_have_text("R must be more than 0 px and at most 500 px; you entered 600 px.")
    expect(radius).to_have_value("600")
    pg.fill("#p-robot_radius", "40")  # typing a valid value clears the message at once
    expect(msg).to_be_hidden()
    pg.focus("#p-robot_radius")
    pg.keyboard.press("Escape")  # Esc in a field puts the confirmed value back (no E-STOP)
    expect(radius).to_have_value("30")
    assert estops(dash) == 0 and not server.state()["estop"]

    # leave the shared server as it was (over REST: Enter in a field is test_dashboard's)
    rest = RestOperator(server, "rest-trust")
    rest.take()
    rest.call("PUT", "params", {k: before[k] for k in ("alpha", "robot_radius")})
    rest.give_back()
    assert {k: server.state()["params"][k] for k in ("alpha", "robot_radius")} == {
        k: before[k] for k in ("alpha", "robot_radius")
    }


def test_estop_keys_leave_controls_their_keys_and_viewers_can_press_it(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    dash = Dash(pg, server).open()  # a viewer: no token, no lease
    expect(pg.locator("#estop-note")).to_have_text("no control needed")
    expect(pg.locator("#coils")).to_have_text(re.compile(r"^COILS (ON|OFF)$"))
    info = pg.locator(".sev-filter input[data-sev='info']")
    info.focus()
    pg.keyboard.press("Space")  # a focused checkbox keeps Space
    expect(info).not_to_be_checked()
    info.check()
    pg.focus("#zoom-fit")
    pg.keyboard.press("Space")  # and so does a button
    pg.focus("#ev-filter")
    pg.keyboard.type("a b")  # a text field keeps Space and Esc
    expect(pg.locator("#ev-filter")).to_have_value("a b")
    pg.keyboard.press("Escape")
    pg.focus("#plot-window")
    pg.keyboard.press("Escape")  # and so does a dropdown
    pg.focus("#ev-filter")
    pg.keyboard.press("Control+Shift+Space")  # the documented shortcut works even here
    dash.wait_posts("POST estop", 1)
    assert estops(dash) == 1  # none of the keys before it stopped anything
    wait_for(lambda: server.state()["estop"], 5, "E-stop latched", pg)
    banner = pg.locator("#estop-banner")
    expect(banner).to_be_visible()
    expect(banner).to_have_attribute("role", "alert")
    expect(banner).to_contain_text("E-STOP LATCHED")
    expect(pg.locator("#coils")).to_have_text("COILS OFF")
    expect(pg.locator("#estop-clear")).to_be_disabled()  # clearing needs control
    shot(pg, "12-estop-banner-viewer")
    clear_estop(server)
    expect(banner).to_be_hidden()

    pg.locator("#live-canvas").focus()  # the view is not a control: Space stops
    pg.keyboard.press("Space")
    dash.wait_posts("POST estop", 2)
    wait_for(lambda: server.state()["estop"], 5, "E-stop by Space", pg)
    clear_estop(server)
    expect(banner).to_be_hidden()
    pg.evaluate("document.activeElement.blur()")  # nothing focused: Esc stops
    pg.keyboard.press("Escape")
    dash.wait_posts("POST estop", 3)
    wait_for(lambda: server.state()["estop"], 5, "E-stop by Esc", pg)
    clear_estop(server)
    pg.click("#estop")  # and the button itself, for a viewer without a token
    dash.wait_posts("POST estop", 4)
    wait_for(lambda: server.state()["estop"], 5, "E-stop by the button", pg)
    clear_estop(server)


def test_takeover_asks_for_a_reason_and_tells_the_displaced_operator_who(
    page: tuple[Page, Console], server: Server, browser: Browser
) -> None:
    pg, _ = page
    Dash(pg, server).open().take_control()
    first = server.state()["lease"]["holder"]
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    try:
        vpg = ctx.new_page()
        second = Dash(vpg, server).open()
        vpg.fill("#token-input", TOKEN)
        vpg.click("#token-save")
        dialog = vpg.locator("#takeover-dialog")
        vpg.click("#lease-take")
        expect(dialog).to_be_visible()
        expect(vpg.locator("#takeover-holder")).to_have_text(first)
        vpg.keyboard.press("Escape")  # Esc closes the dialog; it is no E-STOP
        expect(dialog).to_be_hidden()
        vpg.click("#lease-take")
        vpg.click("#takeover-confirm")  # no reason given: asked for one, nothing sent
        expect(vpg.locator("#takeover-msg")).to_be_visible()
        assert second.last_post("POST lease") is None
        vpg.fill("#takeover-reason", "bench check")
        vpg.click("#takeover-confirm")
        expect(vpg.locator("#access-mode")).to_have_text("in control")
        taker = server.state()["lease"]["holder"]
        assert taker != first and estops(second) == 0 and not server.state()["estop"]
        notice = pg.locator("#lease-notice")
        expect(notice).to_be_visible(timeout=3000)
        expect(notice).to_have_attribute("role", "alert")
        expect(pg.locator("#lease-notice-who")).to_have_text(taker)
        expect(pg.locator("#lease-notice-reason")).to_have_text("Reason: “bench check”.")
        expect(pg.locator("#access-mode")).to_have_text("read-only")
        shot(pg, "13-displaced-notice")
        pg.click("#lease-notice-ok")
        expect(notice).to_be_hidden()
    finally:
        ctx.close()


def test_the_dashboard_shows_the_restored_targets_after_a_restart(
    page: tuple[Page, Console], server: Server
) -> None:
    """Targets, waypoints and α come back after a restart; the lease does not."""
    http = server.http
    assert http.post("/api/lease", json={}, headers=REST).is_success
    targets = [[420.0, 380.0], [1500.0, 1200.0]]
    assert http.put("/api/targets", json={"points": targets}, headers=REST).is_success
    assert http.put("/api/waypoints", json={"points": [[900, 800]]}, headers=REST).is_success
    alpha = 7.0 if server.state()["params"]["alpha"] != 7.0 else 8.0
    assert http.put("/api/params", json={"alpha": alpha}, headers=REST).is_success
    server.restart(keep_operator_state=True)
    wait_for(lambda: server.state()["targets"] == targets, 10, "targets restored")
    assert server.state()["lease"]["holder"] is None  # a restart hands control to no one
    pg, console = page
    Dash(pg, server).open()
    expect(pg.locator("#target-list li")).to_have_text(["T1: 420, 380", "T2: 1500, 1200"])
    expect(pg.locator("#waypoint-list li")).to_have_text(["W1: 900, 800"])
    expect(pg.locator("#p-alpha")).to_have_value(f"{alpha:g}")
    expect(pg.locator("#event-log")).to_contain_text("restored 2 targets, 1 waypoint")
    expect(pg.locator("#access-mode")).to_have_text(re.compile("read-only"))
    shot(pg, "14-restored-after-restart")
    assert console.errors == []


def test_phone_shows_estop_status_and_the_latest_frame(server: Server, browser: Browser) -> None:
    ctx = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True)
    try:
        pg = ctx.new_page()
        Dash(pg, server).open()
        assert pg.evaluate("document.documentElement.scrollWidth") <= 390
        expect(pg.locator("#st-run")).to_have_text(re.compile(r"^run "))
        on_screen = ["estop", "coils", "st-conn", "st-run", "st-camera", "live-canvas"]
        assert pg.evaluate(OFF_SCREEN, on_screen) == []
        shot(pg, "14-phone")
    finally:
        ctx.close()


def _fake_run(run_id: int) -> dict[str, Any]:
    return {
        "id": run_id, "status": "success", "reason": "all targets reached", "started_at": 1.7e9,
        "ended_at": 1.7e9 + 5, "operator": "op", "software_version": "test", "n_telemetry": 2,
        "n_frames": 2, "targets": [[1, 2]], "waypoints": [], "params": {"alpha": 6},
    }  # fmt: skip


def test_run_detail_ignores_a_late_answer_and_reports_a_failed_csv(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    held: list[Route] = []
    csv = "seq,t_capture,distance\n1,1700000000.0,10\n2,1700000000.1,9\n"

    def answer(route: Route) -> None:
        url = route.request.url
        run_id = int(re.search(r"/api/runs/(\d+)", url).group(1))  # type: ignore[union-attr]
        if run_id == 901 and url.endswith("/api/runs/901"):
            held.append(route)  # the older run's record arrives late
            return
        if url.endswith("telemetry.csv"):
            if run_id == 903:
                route.fulfill(status=500, body='{"detail": "disk on fire"}')
            else:
                route.fulfill(body=csv, content_type="text/csv")
            return
        body: Any = _fake_run(run_id)
        if url.endswith("/events"):
            body = []
        elif url.endswith("/video"):
            body = {"segments": []}
        elif url.endswith("/frames"):
            route.fulfill(status=404, body='{"detail": "no frame archive"}')
            return
        route.fulfill(body=json.dumps(body), content_type="application/json")

    failed: list[str] = []
    pg.on("requestfailed", lambda req: failed.append(req.url))
    pg.route(re.compile(r"/api/runs/90\d"), answer)
    pg.goto(f"{server.url}/#/runs/901")
    wait_for(lambda: held, 10, "run 901 requested", pg)
    pg.goto(f"{server.url}/#/runs/902")  # selected while 901's record is still on its way
    detail = pg.locator("#run-detail")
    expect(detail).to_have_attribute("data-shown", "902")
    expect(detail.locator("h2").first).to_contain_text("Run 902")
    wait_for(lambda: any(u.endswith("/api/runs/901") for u in failed), 5, "901 aborted", pg)
    pg.goto(f"{server.url}/#/runs/903")
    expect(detail).to_have_attribute("data-shown", "903")
    expect(detail).to_contain_text("Run 903: telemetry CSV: disk on fire")
