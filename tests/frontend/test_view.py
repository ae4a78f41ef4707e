"""The live view (issue 16, "The view"): the stream carries the raw frame and the page draws the
HUD, the planned path and the escape zone itself; a robot click the tracker refuses is shown
at the click.  Against a real ``parkour serve`` on the sim rig, in Debian's Chromium."""

from __future__ import annotations

import json
import math
import re
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.frontend.conftest import Console, Server, shot
from tests.frontend.dash import Dash, wait_for
from tests.frontend.rest import FAR, RestOperator

pytestmark = pytest.mark.browser
CASES = re.compile(
    r"^Escape: (obstacle ahead \(Case I\)|inside a safety zone \(Case II\)"
    r"|learned policy \(RL\)|holding, no safe move)$"
)
# Record, after every HUD redraw, the case line it shows and what the overlay drew.
RECORD = """() => {
  window.__seen = [];
  parkour.store.subscribe((s) => {
    const line = document.querySelector('#hud [data-hud="case"]');
    const tel = s.telemetry || {};
    if (tel.case && tel.case !== "none") {
      parkour.view.draw();
      window.__seen.push({ case: tel.case, zone: tel.escape_zone, policy: tel.policy,
        hud: line.hidden ? null
        : line.textContent, overlay: JSON.parse(parkour.view.canvas.dataset.overlay || "{}") });
    }
  }, { name: "test-escapes", keys: ["telemetry"] });
}"""
# In one synchronous step (no message lands in between): the telemetry's path, five points along
# its longest leg on screen, and the canvas there drawn with and without the overlay.
PIXELS = """() => {
  const v = parkour.view; const c = v.canvas; const dpr = c.width / c.clientWidth;
  const path = (parkour.store.get().telemetry || {}).path || [];
  let best = null;
  for (let i = 1; i < path.length; i++) {
    const [a, b] = [path[i - 1], path[i]];
    const d = Math.hypot(b[0] - a[0], b[1] - a[1]);
    if (!best || d > best.d) best = { d, a, b };
  }
  const pts = [0.3, 0.4, 0.5, 0.6, 0.7].map((f) => v.t.toScreen(
    best.a[0] + f * (best.b[0] - best.a[0]), best.a[1] + f * (best.b[1] - best.a[1])));
  const brightest = (d) => {  // the 3×3 pixels around a point: the line's antialiased edge
    let best = [0, 0, 0];    // may fall on the centre one
    for (let i = 0; i < d.length; i += 4) {
      if (Math.min(d[i], d[i + 1], d[i + 2]) > Math.min(...best)) best = [d[i], d[i + 1], d[i + 2]];
    }
    return best;
  };
  const read = () => pts.map(([sx, sy]) => brightest(c.getContext("2d")
    .getImageData(Math.round(sx * dpr) - 1, Math.round(sy * dpr) - 1, 3, 3).data));
  v.draw(); const drawn = read(); const overlay = JSON.parse(c.dataset.overlay);
  const hook = v.hooks.drawOverlay; v.hooks.drawOverlay = null; v.draw(); const raw = read();
  v.hooks.drawOverlay = hook; v.draw();
  return { vertices: path.length, drawn, raw, overlay };
}"""
# Mean gray level of the drawn frame (no overlay) in a frame-pixel box, and of the whole frame.
MEAN = """([x0, y0, x1, y1]) => {
  const v = parkour.view; const c = v.canvas; const dpr = c.width / c.clientWidth;
  const hook = v.hooks.drawOverlay; v.hooks.drawOverlay = null; v.draw();
  const box = (a, b, w, h) => {
    const [sx, sy] = v.t.toScreen(a, b);
    const n = (len) => Math.max(1, Math.round(len * v.t.scale * dpr));
    const d = c.getContext("2d")
      .getImageData(Math.round(sx * dpr), Math.round(sy * dpr), n(w), n(h)).data;
    let sum = 0; for (let i = 0; i < d.length; i += 4) sum += (d[i] + d[i + 1] + d[i + 2]) / 3;
    return sum / (d.length / 4);
  };
  const [fw, fh] = v.frameSize;
  const out = { corner: box(x0, y0, x1 - x0, y1 - y0), whole: box(0, 0, fw, fh) };
  v.hooks.drawOverlay = hook; v.draw();
  return out;
}"""


def _start_run(server: Server) -> int:
    """A fresh world, the robot at START, one target across the scene, a run; lease given back."""
    server.restart()
    rest = RestOperator(server, "rest-view")
    rest.arm(targets=[FAR])
    return rest.start("view test")


def test_while_the_dqn_steers_its_nine_q_values_ring_the_robot(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    server.restart()
    rest = RestOperator(server, "rest-view")
    rest.take()
    rest.call("PUT", "params", {"controller": "rl"})
    rest.arm(targets=[FAR])
    run_id = rest.start("view test: the DQN's compass")
    Dash(pg, server).open()
    pg.evaluate(RECORD)
    drawn = "() => JSON.parse(parkour.view.canvas.dataset.overlay || '{}').compass"
    wait_for(lambda: pg.evaluate(drawn) == 0, 30, "a frame steered by AGP, with no compass", pg)
    _force_an_escape(server, run_id)
    steered = "window.__seen.filter((s) => s.policy).length >= 3 && window.__seen"
    seen = wait_for(lambda: pg.evaluate(steered), 60, "the DQN steering", pg, server.said)
    server.restart()  # the rule again, and no inflation
    for s in seen:
        if s["policy"]:
            assert s["case"] in ("rl", "hold") and s["overlay"]["compass"] == 9, s
            assert len(s["policy"]["q"]) == len(s["policy"]["allowed"]) == 9
        else:
            assert s["overlay"]["compass"] == 0, s
    assert console.errors == []


def _force_an_escape(server: Server, run_id: int) -> int:
    """The obstacle nearest the robot inflated until its safety zone holds the robot, with
    150 px to spare: the navigator escapes (Case II) for a while from the next frame on,
    whatever path the run would have taken (a run may well meet no cell at all)."""
    http = server.http

    def row() -> Any:
        r = http.get(f"/api/runs/{run_id}/telemetry/{2**40}")
        return r.is_success and r.json()["obstacles"] and r.json()

    obstacles = wait_for(row, 20, "a filed row with obstacles")["obstacles"]
    robot = server.state()["robot"]
    near = min(obstacles, key=lambda o: math.dist(o["center"], robot))
    # r_i = ½·d_i + R + δ_i (Eq. 2) ≥ the distance + R + 150 px
    delta = math.dist(near["center"], robot) - near["radius"] + 150.0
    rest = RestOperator(server, "rest-view")
    rest.take()
    rest.call("PUT", f"obstacles/{near['id']}/inflation", {"delta": min(1000.0, delta)})
    rest.give_back()
    return int(near["id"])


def _telemetry(pg: Page) -> dict[str, Any]:
    return dict(pg.evaluate("parkour.store.get().telemetry || {}"))


def test_the_hud_panel_shows_the_loop_in_words_and_toggles_with_its_button_and_key(
    page: tuple[Page, Console], server: Server, browser: Browser
) -> None:
    pg, console = page
    run_id = _start_run(server)
    dash = Dash(pg, server).open()
    hud, button = pg.locator("#hud"), pg.locator("#hud-toggle")
    expect(hud).to_be_visible()  # open by default on a desktop
    expect(button).to_have_attribute("aria-pressed", "true")
    pg.evaluate(RECORD)
    expect(hud.locator('[data-hud="fps"]')).to_have_text(re.compile(r"^loop \d+\.\d fps · stream"))
    expect(hud.locator('[data-hud="robot"]')).to_have_text(re.compile(r"^tracked at \d+, \d+ px"))
    expect(hud.locator('[data-hud="controller"]')).to_have_text(re.compile(r"^AGP"))
    for stage in ("pipeline", "perception", "navigate", "coils"):
        expect(hud.locator(f'.hud-stages dd[data-stage="{stage}"]')).to_have_text(
            re.compile(r"^\d+\.\d+$")
        )
    scale = hud.locator('[data-hud="scale"]')
    expect(scale).to_contain_text(re.compile(r"\d+ (µm|mm)"))
    bar = float(scale.locator(".hud-bar").evaluate("e => e.getBoundingClientRect().width"))
    um, per_px = float(scale.get_attribute("data-um") or 0), server.state()["um_per_px"]
    assert bar == pytest.approx(um / per_px * dash.transform()[0], rel=0.02)  # µm → CSS px
    # the case in plain words, on the HUD and by the zone that triggered it
    inflated = _force_an_escape(server, run_id)
    on_hud = "window.__seen.some((s) => s.hud) && window.__seen"
    seen = wait_for(lambda: pg.evaluate(on_hud), 60, "an escape on the HUD", pg, server.said)
    server.reset()  # the run stopped, and the inflation taken back (the track may be gone)
    rest = RestOperator(server, "rest-view")
    rest.take()
    rest.call("PUT", f"obstacles/{inflated}/inflation", {"delta": 0}, check=False)
    rest.give_back()
    for s in [s for s in seen if s["hud"]]:
        assert CASES.match(s["hud"]), s
        assert s["overlay"]["escape"] == s["hud"]  # the same words by the zone on the view
    # readable at Fit: a fixed CSS size, whatever the zoom
    size = "getComputedStyle(document.querySelector('#hud')).fontSize"
    assert pg.evaluate(size) == "12.5px"
    pg.locator("#live-canvas").focus()
    pg.keyboard.press("+")
    assert pg.evaluate(size) == "12.5px"
    assert pg.evaluate("parkour.view.t.zoom") > 1.2
    pg.click("#zoom-fit")

    button.click()  # off by its button; kept off after a reload
    expect(hud).to_be_hidden()
    expect(button).to_have_attribute("aria-pressed", "false")
    dash.open()
    expect(hud).to_be_hidden()
    pg.locator("#live-canvas").focus()
    pg.keyboard.press("h")  # on by its key; kept on after a reload
    expect(hud).to_be_visible()
    dash.open()
    expect(hud).to_be_visible()
    expect(button).to_have_attribute("aria-pressed", "true")
    assert console.errors == []

    phone = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True)
    try:  # on a phone the HUD starts closed (it would cover the small view); its button is there
        ppg = phone.new_page()
        Dash(ppg, server).open()
        expect(ppg.locator("#hud-toggle")).to_be_visible()
        expect(ppg.locator("#hud")).to_be_hidden()
    finally:
        phone.close()


def test_the_path_is_drawn_by_the_client_over_the_raw_frame(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    _start_run(server)
    Dash(pg, server).open()
    wait_for(lambda: len(_telemetry(pg).get("path", [])) >= 2, 30, "a planned path", pg)
    px = pg.evaluate(PIXELS)
    assert px["vertices"] >= 2 and px["overlay"]["path"] == px["vertices"]  # the server's plan
    white = [p for p in px["drawn"] if min(p) >= 225]  # the path's white core (a dot on the
    assert len(white) >= 4, px  # leg may hide it under its dark rim at one point)
    # not in the streamed frame (a point may fall on a cell's bright halo or the robot)
    assert sum(min(p) >= 225 for p in px["raw"]) <= 1, px
    # no HUD burned in where the server drew it (a darkened box, top left of the frame)
    mean = pg.evaluate(MEAN, [0, 0, 1600, 300])
    assert mean["corner"] > 0.75 * mean["whole"], mean
    shot(pg, "20-client-path")


def test_a_failed_robot_selection_shows_at_the_click(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    dash = Dash(pg, server).open()
    dash.take_control()
    blobs = [o["center"] for o in wait_for(lambda: _telemetry(pg).get("obstacles"), page=pg)]
    robot = server.state()["robot"]
    blobs += [robot] if robot else []
    empty = max(
        ((x, y) for x in range(150, 1900, 25) for y in range(150, 1900, 25)),
        key=lambda p: min(math.dist(p, c) for c in blobs),
    )
    assert min(math.dist(empty, c) for c in blobs) > 60, "no empty spot in the scene"
    dash.mode("r")
    dash.click_frame(*empty)
    note = pg.locator(".click-note")
    expect(note).to_be_visible()
    expect(note).to_have_text(re.compile(r"^✕ Robot not selected: no blob within 40 px of "))
    expect(note).to_have_attribute("role", "alert")
    box = note.bounding_box()
    cx, cy = dash.to_client(*empty)
    assert box is not None
    assert 0 <= box["x"] - cx <= 30 and abs(box["y"] + box["height"] / 2 - cy) <= 4  # at the click
    expect(pg.locator(".toast").last).to_contain_text("no blob within 40 px")
    posted = dash.last_post("POST robot")
    assert posted == {"x": pytest.approx(empty[0], abs=1.5), "y": pytest.approx(empty[1], abs=1.5)}
    assert pg.evaluate("parkour.store.get().robot") != [posted["x"], posted["y"]]  # not shown
    shot(pg, "21-selection-refused")
    expect(note).to_be_hidden(timeout=10_000)  # short-lived
    overlay = json.loads(dash.canvas("overlay") or "{}")
    assert "path" in overlay
