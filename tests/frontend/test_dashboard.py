"""The dashboard in Debian's Chromium against a real ``parkour serve`` on the sim rig.

One server and one browser per session (the product pipeline unless PARKOUR_TEST_PIPELINE
says otherwise); every test opens its own context (its own tab identity), so taking control
is an explicit lease takeover each time.  Click points come from the server's state and
telemetry, never from what a particular pipeline happens to detect.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import re
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.frontend.conftest import Console, Server, shot
from tests.frontend.dash import Dash, wait_for

pytestmark = pytest.mark.browser
START = (60.0, 60.0)  # the dense scene's robot start [px]


def canvas_digest(page: Page) -> str:
    data = page.locator("#live-canvas").evaluate("c => c.toDataURL('image/png')")
    return hashlib.sha1(data.encode()).hexdigest()


def test_page_loads_without_console_errors_and_frames_change_the_canvas(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    dash = Dash(pg, server).open()
    first = canvas_digest(pg)
    wait_for(lambda: canvas_digest(pg) != first, 10, "a new frame on the canvas")
    expect(pg.locator("#st-stream")).not_to_have_text("stream — fps")
    expect(pg.locator("#access-mode")).to_have_text("read-only (token needed)")
    expect(pg.locator("#estop")).to_be_visible()
    assert dash.canvas("frameW") == "2000"
    shot(pg, "01-live-read-only")
    assert console.errors == []


def test_zoom_keeps_clicks_exact(page: tuple[Page, Console], server: Server) -> None:
    pg, _ = page
    server.restart()  # no robot selected yet (there is no API to unselect one)
    dash = Dash(pg, server).open()
    dash.take_control()
    dash.mode("t")
    box = pg.locator("#live-canvas").bounding_box()
    assert box is not None
    fit = min(box["width"] / 2000, box["height"] / 2000)  # aspect-preserving fit [CSS px/px]
    p = tuple(float(round(v)) for v in dash.to_client(700, 500))  # wheel events: whole px
    pg.mouse.click(*p)
    before = dash.wait_posts("POST targets", 1)
    for _ in range(6):
        pg.mouse.move(*p)
        pg.mouse.wheel(0, -300)
    zoom = float(dash.canvas("zoom"))
    assert zoom > 4, zoom
    assert float(dash.canvas("scale")) == pytest.approx(fit * zoom, rel=1e-3)
    pg.mouse.click(*p)  # same screen point: zooming kept the frame point under the cursor
    after = dash.wait_posts("POST targets", 2)
    tol = 1.0 / (fit * zoom) + 0.02
    assert before["x"] == pytest.approx(700, abs=1 / fit)
    assert after["x"] == pytest.approx(before["x"], abs=tol)
    assert after["y"] == pytest.approx(before["y"], abs=tol)
    dx, dy = 40, -25  # CSS px → frame px through the zoomed scale
    pg.mouse.click(p[0] + dx, p[1] + dy)
    moved = dash.wait_posts("POST targets", 3)
    assert moved["x"] - after["x"] == pytest.approx(dx / (fit * zoom), abs=0.05)
    assert moved["y"] - after["y"] == pytest.approx(dy / (fit * zoom), abs=0.05)
    targets = wait_for(lambda: len(server.state()["targets"]) == 3 and server.state()["targets"])
    assert targets[0] == pytest.approx([before["x"], before["y"]], abs=0.01)
    expect(pg.locator("#target-list li")).to_have_count(3)
    shot(pg, "02-zoomed-targets")
    pg.click("#run-start")  # no robot selected yet: the server's 409 reason is shown
    expect(pg.locator(".toast").last).to_have_text("Start rejected: select the robot first")
    pg.click("#zoom-fit")
    dash.mode("r")
    dash.click_frame(2100, 1000)  # in the margin right of the frame: the server's 422 reason
    expect(pg.locator(".toast").last).to_contain_text(
        "Rejected: (2100, 1000) is outside the 2000×2000 px frame"
    )
    assert server.state()["robot"] is None
    alpha = server.state()["params"]["alpha"]
    pg.fill("#p-alpha", "0.5")  # below the server's bound: kept, explained at the field, not sent
    pg.press("#p-alpha", "Enter")
    pg.locator("#live-canvas").focus()
    expect(pg.locator("#p-alpha-msg")).to_have_text("α must be between 1 and 50; you entered 0.5.")
    expect(pg.locator("#p-alpha")).to_have_value("0.5")
    expect(pg.locator("#p-alpha")).to_have_attribute("aria-invalid", "true")
    assert dash.last_post("PUT params") is None
    pg.fill("#p-alpha", f"{alpha:g}")  # fixed: the message goes, the value is sent
    pg.press("#p-alpha", "Enter")
    expect(pg.locator("#p-alpha-msg")).to_be_hidden()
    assert dash.wait_posts("PUT params", 1) == {"alpha": alpha}
    pg.click("#targets-clear")
    wait_for(lambda: server.state()["targets"] == [], what="targets cleared")
    pg.click("#zoom-fit")
    assert float(dash.canvas("zoom")) == pytest.approx(1.0)


def test_inflate_a_clicked_cell_by_wheel_and_slider_then_remove(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    dash = Dash(pg, server).open()
    dash.take_control()
    cell = _still_obstacle(pg)
    key = str(cell["id"])
    dash.mode("i")
    dash.click_frame(*cell["center"])
    expect(pg.locator("#inflate-value")).to_have_text(f"0 px (#{cell['id']})")
    pg.mouse.move(*dash.to_client(*cell["center"]))
    zoom = dash.canvas("zoom")
    for _ in range(5):
        pg.mouse.wheel(0, -100)  # wheel up: δ += 2 px per notch, no zoom in this mode
    wait_for(lambda: server.state()["inflation"].get(key) == 10, 5, "δ = 10 from the wheel")
    assert dash.canvas("zoom") == zoom
    pg.locator("#inflate-delta").fill("40")
    wait_for(lambda: server.state()["inflation"].get(key) == 40, 5, "δ = 40 from the slider")
    assert dash.wait_posts(f"PUT obstacles/{key}/inflation", 2) == {"delta": 40}  # debounced
    shot(pg, "03-inflated-cell")
    dash.mode("x")
    dash.click_frame(cell["center"][0] + cell["radius"] + 30, cell["center"][1])  # in the zone
    wait_for(lambda: server.state()["inflation"].get(key) == 0, 5, "inflation removed")


def test_select_robot_set_target_start_reaches_target_and_csv_downloads(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    server.restart()  # a fresh sim world: idle cells nudge the undriven robot off its start
    dash = Dash(pg, server).open()
    dash.take_control()
    dash.mode("r")
    dash.click_frame(*START)
    robot = wait_for(lambda: _robot_near(server, START), what="robot selected on the server")
    dash.mode("t")
    goal = (robot[0] + 300.0, robot[1] + 200.0)
    dash.click_frame(*goal)
    wait_for(lambda: len(server.state()["targets"]) == 1, what="target on the server")
    assert server.state()["targets"][0] == pytest.approx(list(goal), abs=1.0)
    expect(pg.locator("#target-list li")).to_have_count(1)
    shot(pg, "04-robot-and-target")
    pg.click("#run-start")
    expect(pg.locator("#st-run")).to_contain_text("running", timeout=5000)
    pg.wait_for_timeout(1000)
    shot(pg, "05-running")
    run = wait_for(lambda: _last_run(server, "success"), 30, "the run to reach its target")
    shot(pg, "06-run-complete")
    ended = pg.locator("#event-log li[data-kind='run_complete']").last  # the runner's own
    expect(ended).to_contain_text(f"run {run['id']} ended: success")

    pg.click("#nav-runs")
    row = pg.locator(f"#runs-table tbody tr[data-run-id='{run['id']}']")
    expect(row).to_contain_text("success")
    expect(pg.locator("#estop")).to_be_visible()
    row.click()
    link = pg.locator("#csv-download")
    expect(link).to_be_visible()
    with pg.expect_download() as dl:
        link.click()
    text = dl.value.path().read_text()
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == server.http.get(f"/api/runs/{run['id']}").json()["n_telemetry"] > 10
    assert {"seq", "t_capture [epoch s]", "distance [px]"} <= set(rows[0])  # headers name units
    # where the run ended (after it, idle cells may still nudge the undriven robot)
    final = (float(rows[-1]["robot.x [px]"]), float(rows[-1]["robot.y [px]"]))
    assert math.dist(final, goal) <= server.state()["params"]["arrival_radius"] + 15
    expect(pg.locator(".run-plots .plot")).to_have_count(3)


def _last_run(server: Server, status: str) -> dict[str, Any] | None:
    runs = server.http.get("/api/runs").json()
    return dict(runs[0]) if runs and runs[0]["status"] == status else None


def _robot_near(server: Server, point: tuple[float, float], tol: float = 80) -> Any:
    robot = server.state()["robot"]
    return robot if robot is not None and math.dist(robot, point) < tol else None


def _still_obstacle(pg: Page) -> dict[str, Any]:
    """The obstacle that moved least over 0.4 s of live telemetry (whatever the pipeline)."""
    query = "(parkour.store.get().telemetry || {}).obstacles || []"
    before = {o["id"]: o for o in wait_for(lambda: pg.evaluate(query), what="obstacles", page=pg)}
    pg.wait_for_timeout(400)
    after = [o for o in pg.evaluate(query) if o["id"] in before]
    assert after, "no obstacle kept its id over 0.4 s"
    return dict(min(after, key=lambda o: math.dist(o["center"], before[o["id"]]["center"])))


def test_estop_stops_the_run_and_zeroes_the_coils(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    dash = Dash(pg, server).open()
    dash.take_control()
    if server.state()["robot"] is None:  # this test must not depend on the ones before it
        dash.mode("r")
        dash.click_frame(*START)
        wait_for(lambda: server.state()["robot"], what="robot selected on the server")
    pg.click("#targets-clear")
    wait_for(lambda: server.state()["targets"] == [])
    dash.mode("t")
    dash.click_frame(1800, 1800)
    wait_for(lambda: len(server.state()["targets"]) == 1)
    start = server.state()["robot"]
    pg.click("#run-start")
    wait_for(lambda: server.state()["state"] == "running", 5, "running")
    wait_for(lambda: math.dist(server.state()["robot"], start) > 40, 10, "the robot to roll")
    assert server.state()["coils_active"] is True
    pressed_before = pg.locator("#event-log li[data-kind='estop']").count()  # earlier tests'
    pg.locator("#live-canvas").focus()
    pg.keyboard.press("Space")
    st = wait_for(lambda: (s := server.state())["estop"] and s["state"] == "idle" and s, 5)
    run = server.http.get("/api/runs").json()[0]
    assert (run["status"], run["reason"]) == ("abort", "E-stop")
    assert st["coils_active"] is False  # the runner zeroed the coils
    pg.wait_for_timeout(1000)  # and nothing drives them again while the E-stop is latched
    assert server.state()["coils_active"] is False
    expect(pg.locator("#st-run")).to_have_text("run E-STOP latched")
    expect(pg.locator("#run-start")).to_be_disabled()
    expect(pg.locator("#event-log li[data-kind='estop']")).to_have_count(pressed_before + 1)
    shot(pg, "08-estop")
    pg.click("#estop-clear")
    wait_for(lambda: not server.state()["estop"], 5, "E-stop cleared")
    expect(pg.locator("#run-start")).to_be_enabled()


def test_second_context_is_read_only(
    page: tuple[Page, Console], server: Server, browser: Browser
) -> None:
    pg, _ = page
    operator = Dash(pg, server).open()
    operator.take_control()
    holder = server.state()["lease"]["holder"]
    viewer_ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    try:
        vpg = viewer_ctx.new_page()
        viewer = Dash(vpg, server).open()
        expect(vpg.locator("#access-mode")).to_have_text("read-only (token needed)")
        expect(vpg.locator("#lease-take")).to_be_disabled()
        expect(vpg.locator("#run-start")).to_be_disabled()
        expect(vpg.locator("#p-alpha")).to_be_disabled()
        expect(vpg.locator("#st-lease")).to_have_text(f"lease {holder.split('@')[0]}")
        before = server.state()["targets"]
        viewer.mode("t")
        viewer.click_frame(1000, 1000)
        expect(vpg.locator(".toast")).to_contain_text("Read-only")
        assert viewer.posts == [] and server.state()["targets"] == before
        vpg.fill("#token-input", "browser-test-token")
        vpg.click("#token-save")
        expect(vpg.locator("#access-mode")).to_have_text("read-only")
        expect(vpg.locator("#lease-take")).to_have_text("Take over…")
        expect(vpg.locator("#lease-take")).to_have_attribute("title", re.compile(re.escape(holder)))
        shot(vpg, "09-second-viewer-read-only")
        assert server.state()["lease"]["holder"] == holder
    finally:
        viewer_ctx.close()


def test_a_dead_link_looks_dead_and_the_state_comes_back_from_the_server(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    dash = Dash(pg, server).open()
    dash.take_control()
    expect(pg.locator("#st-camera")).to_have_text("camera ok")
    expect(pg.locator("#p-alpha")).to_be_enabled()
    runs_before = server.http.get("/api/runs").json()
    server.stop()
    banner = pg.locator("#link-banner")
    expect(banner).to_be_visible(timeout=3000)
    expect(banner).to_have_attribute("role", "alert")
    expect(banner).to_contain_text("DISCONNECTED")
    expect(pg.locator("#link-last")).to_contain_text(re.compile(r"Last data at \d\d:\d\d:\d\d"))
    for item in pg.locator(".stat").all():  # nothing still claims to be fine
        expect(item).not_to_have_text(re.compile(r"\bok\b|\byou\b|running"))
    expect(pg.locator("#st-camera")).to_have_attribute("data-stale", "true")
    expect(pg.locator("#st-camera")).to_have_attribute("data-age", re.compile(r" ago$"))
    expect(pg.locator("#coils")).to_have_text("COILS ?")
    expect(pg.locator("#access-mode")).to_have_text("offline")
    for control in ("#p-alpha", "#p-controller", "#targets-clear", "#lease-release"):
        expect(pg.locator(control)).to_be_disabled()
    expect(pg.locator("#estop")).to_be_enabled()  # the E-STOP is never disabled
    shot(pg, "10-disconnected")
    server.restart()
    expect(banner).to_be_hidden(timeout=20000)
    expect(pg.locator("#st-conn")).to_have_text("connected")
    expect(pg.locator("#st-camera")).to_have_attribute("data-stale", "false")
    # the restarted server's own state, not what this page last knew
    expect(pg.locator("#st-lease")).to_have_text("lease free")
    expect(pg.locator("#access-mode")).to_have_text("read-only")
    expect(pg.locator("#p-alpha")).to_be_disabled()
    expect(pg.locator("#coils")).to_have_text("COILS OFF")
    first = canvas_digest(pg)
    wait_for(lambda: canvas_digest(pg) != first, 10, "frames after the restart")
    assert [r["id"] for r in server.http.get("/api/runs").json()] == [r["id"] for r in runs_before]
