"""The runs page (issue 16, item 14) in Debian's Chromium: the list's controller, targets,
outcome and note-and-tags columns and its filters; a note and tags edited on the run's page
(refused in words without the token, checked at the field, saved with it); the replay's
overlays (targets with γ, waypoints, the robot and the safety zones, drawn over the frame by
the live view's code) and the run's events as markers on the replay timeline; downloads
named by run and start time, and a CSV whose headers carry units."""

from __future__ import annotations

import json
import re
from typing import Any

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import TOKEN, Console, Server, shot
from tests.frontend.dash import wait_for
from tests.frontend.rest import RestOperator
from tests.frontend.test_daily import downloads_are_named

pytestmark = pytest.mark.browser
TARGETS = [(260.0, 160.0), (360.0, 310.0)]
WAYPOINT = (210.0, 110.0)
AMBER = (255, 176, 0)  # the overlay's target colour (#ffb000)
GREEN = (63, 185, 80)  # the overlay's robot colour (#3fb950)
# Pixels of the overlay canvas (not the frame under it) of a colour near a page point [CSS px].
COUNT_COLOUR = """([px, py, half, rgb]) => {
  const c = document.getElementById("replay-overlay");
  const box = c.getBoundingClientRect();
  const [x, y, k] = [px - box.left, py - box.top, c.width / box.width];
  const d = c.getContext("2d").getImageData(Math.round((x - half) * k), Math.round((y - half) * k),
    Math.round(2 * half * k), Math.round(2 * half * k)).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (d[i + 3] > 200 && Math.abs(d[i] - rgb[0]) < 40 && Math.abs(d[i + 1] - rgb[1]) < 40
        && Math.abs(d[i + 2] - rgb[2]) < 40) n += 1;
  }
  return n;
}"""


def a_finished_run(server: Server) -> dict[str, Any]:
    """A run on a fresh sim world: two targets, a waypoint, one obstacle inflated during the
    run; it ends with all targets reached."""
    server.restart()
    http, rest = server.http, RestOperator(server, "rest-runs")
    rest.arm(targets=TARGETS, waypoints=[WAYPOINT])
    run_id = int(rest.call("POST", "runs", {"note": "runs page"}).json()["run_id"])
    wait_for(lambda: http.get(f"/api/runs/{run_id}").json()["n_telemetry"] > 0, 20, "a row")
    row = http.get(f"/api/runs/{run_id}/telemetry/{2**40}").json()
    assert row["obstacles"], "the dense scene has obstacles, and they are filed"
    rest.call("PUT", f"obstacles/{row['obstacles'][0]['id']}/inflation", {"delta": 12})
    rest.give_back()

    def ended() -> Any:
        run = http.get(f"/api/runs/{run_id}").json()
        return run["status"] != "running" and run

    run = wait_for(ended, 90, "the run's end")  # a generous freeze bound: it takes ~20 s here
    assert (run["status"], run["reason"]) == ("success", "all targets reached"), run
    return dict(run)


def _picture(pg: Page, frame_w: float) -> tuple[float, float, float]:
    """Left, top [CSS px, page] and scale [CSS px per frame px] of the replay picture."""
    box = pg.locator("#replay-img").bounding_box()
    assert box is not None
    nw, nh = pg.locator("#replay-img").evaluate("i => [i.naturalWidth, i.naturalHeight]")
    k = min(box["width"] / nw, box["height"] / nh)
    left = box["x"] + (box["width"] - nw * k) / 2
    top = box["y"] + (box["height"] - nh * k) / 2
    return left, top, nw * k / frame_w


def _drawn(pg: Page) -> dict[str, Any]:
    text = pg.locator("#replay-overlay").get_attribute("data-drawn")
    return dict(json.loads(text)) if text else {}


def test_runs_list_notes_replay_overlays_and_timeline_markers(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    run = a_finished_run(server)
    run_id = run["id"]
    http = server.http
    frame_w = float(server.state()["frame_size"][0])

    # the list: controller, targets, outcome reason and note; filters
    pg.goto(f"{server.url}/#/runs")
    row = pg.locator(f"#runs-table tbody tr[data-run-id='{run_id}']")
    expect(row.locator("[data-col=reason]")).to_have_text("all targets reached")
    expect(row.locator("[data-col=controller]")).to_have_text(re.compile(r"^AGP"))
    expect(row.locator("[data-col=targets]")).to_have_text("2 +1 wp")
    expect(row.locator("[data-col=note]")).to_have_text("runs page")
    controller = str(run["params"]["controller"])
    other = next(c for c in ("none", "rule", "rl") if c != controller)
    pg.select_option("#runs-controller", other)
    expect(row).to_have_count(0)
    pg.select_option("#runs-controller", controller)
    expect(row).to_have_count(1)
    pg.select_option("#runs-controller", "")

    # the note and tags: no token → refused in words, the typed text kept
    row.click()
    expect(pg.locator("#run-detail")).to_have_attribute("data-shown", str(run_id))
    note, tags = pg.locator("#run-note-edit"), pg.locator("#run-tags-edit")
    expect(note).to_have_value("runs page")
    note.fill("replayed: clean pass through the gap")
    tags.fill("phantom, bad tag!")
    expect(pg.locator("#run-tags-msg")).to_contain_text('"tag!" is not a tag')
    expect(tags).to_have_attribute("aria-invalid", "true")
    tags.fill("phantom, gap-2")
    expect(pg.locator("#run-tags-msg")).to_be_hidden()
    pg.click("#run-annotate-save")
    expect(pg.locator("#run-annotate-status")).to_contain_text("enter the access token first")
    expect(note).to_have_value("replayed: clean pass through the gap")
    assert http.get(f"/api/runs/{run_id}").json()["tags"] == []
    pg.evaluate(f"sessionStorage.setItem('parkour.token', {json.dumps(TOKEN)})")
    pg.click("#run-annotate-save")
    expect(pg.locator("#run-annotate-status")).to_have_text("saved")
    stored = http.get(f"/api/runs/{run_id}").json()
    assert stored["note"] == "replayed: clean pass through the gap"
    assert stored["tags"] == ["phantom", "gap-2"]
    expect(row.locator("[data-col=note]")).to_contain_text("replayed: clean pass")
    expect(row.locator(".tag[data-tag='gap-2']")).to_have_count(1)
    expect(pg.locator("#run-tags-shown .tag")).to_have_count(2)
    pg.fill("#runs-text", "#gap-2")
    expect(pg.locator("#runs-table tbody tr")).to_have_count(1)
    pg.fill("#runs-text", "#gap")  # a tag filter matches whole tags
    expect(pg.locator("#runs-table tbody tr")).to_have_count(0)
    pg.fill("#runs-text", "")

    # the replay's overlays at its first frame: the targets with γ, the waypoint, the robot
    img = pg.locator("#replay-img")
    wait_for(lambda: img.get_attribute("data-seq"), 15, "the first frame", pg)
    wait_for(lambda: _drawn(pg).get("seq") is not None, 10, "the overlay", pg)
    drawn = _drawn(pg)
    assert (drawn["targets"], drawn["waypoints"], drawn["robot"]) == (2, 1, True), drawn
    assert drawn["gamma"] == run["params"]["arrival_radius"] and drawn["zones"] > 0, drawn
    left, top, scale = _picture(pg, frame_w)
    for x, y in TARGETS:
        near = pg.evaluate(COUNT_COLOUR, [left + x * scale, top + y * scale, 14, AMBER])
        assert near > 20, (x, y, near)  # the target's marker
    filed = http.get(f"/api/runs/{run_id}/telemetry/{drawn['seq']}").json()
    rx, ry = filed["robot"]["x"], filed["robot"]["y"]
    radius = max(8.0, float(run["params"]["robot_radius"]) * scale + 4)
    ring = pg.evaluate(COUNT_COLOUR, [left + rx * scale, top + ry * scale, radius + 3, GREEN])
    assert ring > 10, ring
    empty = pg.evaluate(COUNT_COLOUR, [left + 5, top + 5, 4, AMBER])
    assert empty == 0  # no amber where nothing is drawn
    legend = pg.locator("#replay-legend")
    expect(legend).to_contain_text("2 targets with γ")
    expect(legend).to_contain_text("Not in this recording")

    # the events on the timeline: a click on T2 seeks there; both targets then show reached
    marks = pg.locator("#replay-marks .replay-mark")
    kinds = marks.evaluate_all("bs => bs.map((b) => b.dataset.kind)")
    for kind in ("run_started", "waypoint_reached", "target_reached", "run_ended"):
        assert kind in kinds, kinds
    assert kinds.count("target_reached") == 2
    lefts = marks.evaluate_all("bs => bs.map((b) => parseFloat(b.style.left))")
    # the first filed frame can be captured a little before the start is logged (a few % of
    # this short run); the end is the last row's
    assert lefts == sorted(lefts) and lefts[0] < 15 and lefts[-1] > 95, lefts
    boxes = [b for b in (m.bounding_box() for m in marks.all()) if b is not None]
    for i, a in enumerate(boxes):  # none hides another, so each can be clicked
        for b in boxes[i + 1 :]:
            apart = a["x"] + a["width"] <= b["x"] or b["x"] + b["width"] <= a["x"]
            assert apart or a["y"] + a["height"] <= b["y"] or b["y"] + b["height"] <= a["y"]
    t2 = pg.locator("#replay-marks .replay-mark[data-kind='target_reached']", has_text="T2")
    rel = float(t2.get_attribute("data-rel") or "nan")
    t2.click()
    shown = pg.locator("#replay-time")

    def at() -> float:
        return float(shown.inner_text().split(" / ")[0])

    wait_for(lambda: abs(at() - rel) < 0.5, 5, "the replay at T2's run time", pg)
    # the overlay is the filed row's at the picture shown: T2's frame, or the newest archived
    # one before it (a busy encoder drops frames, so under load that can be much earlier); its
    # reached targets are that row's own, its waypoints and inflation the events' until then
    wait_for(lambda: _drawn(pg).get("seq") == int(img.get_attribute("data-seq") or -1), 15,
             "the overlay of the frame shown", pg)  # fmt: skip
    drawn = _drawn(pg)
    filed = http.get(f"/api/runs/{run_id}/telemetry/{drawn['seq']}").json()
    expected = 2 if filed["mode"] == "arrived" else min(2, filed["target_index"])
    assert drawn["reached"] == expected, (drawn, filed["mode"], filed["target_index"])
    events = http.get(f"/api/runs/{run_id}/events").json()
    until = [e for e in events if e["t"] <= filed["t_capture"]]
    passed = 1 if expected else sum(e["kind"] == "waypoint_reached" for e in until)
    inflated = any((e["data"] or {}).get("action") == "set_inflation" for e in until)
    assert (drawn["waypointsReached"], drawn["inflated"]) == (passed, int(inflated)), drawn
    last = http.get(f"/api/runs/{run_id}/telemetry/{2**40}").json()
    assert drawn["seq"] <= last["seq"]
    shot(pg, "21-runs-replay-overlays")

    # downloads: named by run and start; the CSV's headers carry units
    head = downloads_are_named(pg, run_id, run["started_at"])
    assert "distance [px]" in head and "speed [µm/s]" in head
    assert console.errors == [] or all("401" in e for e in console.errors), console.errors
