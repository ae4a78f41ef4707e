"""Daily work at the dashboard (issue 16): progress and outcome of a run, plots that can be read
(ticks, gaps, the stage legend, backfill for a viewer who joins mid-run, event markers), the
runs page (columns, filter, file names named by run and start time), opt-in notifications and
per-panel redraws.

The runs are set up over REST by a holder that then gives the lease back, so every page here is
a viewer: following a run needs no control."""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from functools import partial
from typing import Any

import pytest
from playwright.sync_api import Browser, BrowserContext, Page, expect

from tests.frontend.conftest import Console, Server, shot
from tests.frontend.dash import Dash, wait_for
from tests.frontend.rest import RestOperator

pytestmark = pytest.mark.browser
# A Notification that records what the page asks of it (permission "default" until asked).
STUB_NOTIFICATION = """
window.__notes = []; window.__permissionRequests = 0;
class FakeNotification {
  constructor(title, opts = {}) { window.__notes.push({ title, body: opts.body, tag: opts.tag }); }
  static requestPermission() {
    window.__permissionRequests += 1; FakeNotification.permission = "granted";
    return Promise.resolve("granted");
  }
}
FakeNotification.permission = "default";
window.Notification = FakeNotification;
"""
TICKS = """(name) => {
  const u = parkour.plots.charts[name]; const ax = u.axes[0];
  const ctx = document.createElement("canvas").getContext("2d"); ctx.font = ax.font[0];
  return (ax._splits || []).map((t, i) => {
    const w = ctx.measureText(ax._values[i]).width / devicePixelRatio;
    const x = u.valToPos(t, "x");
    return { text: ax._values[i], left: x - w / 2, right: x + w / 2 };
  });
}"""


@pytest.fixture
def notifying(browser: Browser) -> Iterator[BrowserContext]:
    ctx = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    ctx.grant_permissions(["notifications"])
    ctx.add_init_script(STUB_NOTIFICATION)
    yield ctx
    ctx.close()


def redrawn_since(pg: Page, count: int) -> bool:
    """True once "Now" has been drawn ``count`` times."""
    return bool(pg.evaluate("parkour.store.renders.now") >= count)


def assert_telemetry_redraws_only_now(pg: Page, tries: int = 5) -> None:
    """Per-panel redraws: ten telemetry messages redraw "Now", never the access or run panel.
    A window in which a state message arrived (a legitimate redraw: the camera's health
    flips on a loaded machine) proves nothing, so it is tried again."""
    window = """() => ({ ...parkour.store.renders, state: parkour.store.get().seen.state,
        lease: parkour.store.get().seen.lease })"""
    for _ in range(tries):
        before = pg.evaluate(window)
        wait_for(partial(redrawn_since, pg, before["now"] + 10), 10, "telemetry", pg)
        after = pg.evaluate(window)
        if (after["state"], after["lease"]) != (before["state"], before["lease"]):
            continue
        assert after["access"] == before["access"], (before, after)
        assert after["runPanel"] == before["runPanel"], (before, after)
        return
    raise AssertionError(f"a state or lease message in each of {tries} telemetry windows")


def test_a_watched_run_shows_progress_reached_points_markers_and_its_outcome(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    server.restart()  # a fresh sim world: the robot where the scene puts it
    Dash(pg, server).open()
    rest = RestOperator(server, "rest-daily")
    rest.arm(targets=[(260, 160), (360, 310)], waypoints=[(210, 110)])
    strip = pg.locator("#progress")
    expect(strip).to_contain_text("2 targets set")

    expect(pg.locator("#waypoint-list li")).to_have_count(1)  # the whole arm has arrived
    assert_telemetry_redraws_only_now(pg)

    run_id = rest.start("daily: two targets")
    expect(pg.locator("#pg-run")).to_have_text(f"Run {run_id}")
    expect(pg.locator("#pg-target")).to_have_text(re.compile(r"^target [12] of 2$"))
    expect(pg.locator("#pg-elapsed")).to_have_text(re.compile(r"^elapsed \d+:\d\d$"))
    banner = pg.locator("#outcome-banner")
    expect(banner).to_be_visible(timeout=40000)
    expect(banner).to_have_attribute("data-status", "success")
    expect(pg.locator("#outcome-text")).to_have_text(
        re.compile(rf"^Run {run_id}: Success \(all targets reached\) after \d+:\d\d$")
    )
    expect(pg.locator(".toast").last).to_contain_text(f"Run {run_id}: Success")
    expect(pg.locator("#outcome-link")).to_have_attribute("href", f"#/runs/{run_id}")
    expect(pg.locator("#pg-target")).to_have_text("2 of 2 targets reached")
    expect(pg.locator("#target-list li[data-reached='true']")).to_have_count(2)
    expect(pg.locator("#waypoint-list li[data-reached='true']")).to_have_count(1)
    kinds = pg.evaluate("parkour.plots.markers.map((m) => m.label)")
    for label in ("▶", "W1", "T1", "T2", "■"):
        assert label in kinds, kinds
    shot(pg, "20-run-outcome")

    # the distance plot: a null row where the run began, so no line joins idle and the run
    gap = pg.evaluate(
        f"""() => {{ const rows = parkour.plots.rows;
        const i = rows.findIndex((r) => r.run === {run_id});
        return i > 0 && rows[i - 1].gap === true; }}"""
    )
    assert gap
    assert pg.evaluate("parkour.plots.charts.distance.series[1].spanGaps") is False
    for name in ("distance", "speed", "stages", "fps"):
        ticks = pg.evaluate(TICKS, name)
        assert ticks, name
        for a, b in zip(ticks, ticks[1:], strict=False):
            assert b["left"] - a["right"] >= 8, (name, a, b)
    # the stage legend: every visible stage inside its box, the rest in the chooser
    stages = pg.locator(".plot[data-plot='stages']")
    box = stages.bounding_box()
    assert box is not None
    items = stages.locator(".u-legend .u-series:not(.u-off)")
    assert 2 <= items.count() - 1 <= 6  # the x series is the first, hidden
    for item in items.all()[1:]:
        r = item.bounding_box()
        assert r is not None and r["y"] + r["height"] <= box["y"] + box["height"] + 0.5, r
    stages.locator(".stage-pick summary").click()
    choices = stages.locator(".stage-pick input[type=checkbox]")
    assert choices.count() >= 10
    unticked = stages.locator(".stage-pick input:not(:checked)").first
    stage = unticked.get_attribute("data-stage")
    unticked.check()
    expect(stages.locator(".u-legend .u-series:not(.u-off)", has_text=str(stage))).to_have_count(1)
    assert console.errors == []

    # the runs page: the run's controller, targets, reason and note; filters; file names
    pg.click("#nav-runs")
    row = pg.locator(f"#runs-table tbody tr[data-run-id='{run_id}']")
    expect(row.locator("[data-col=reason]")).to_have_text("all targets reached")
    expect(row.locator("[data-col=controller]")).to_have_text(re.compile(r"^AGP"))
    expect(row.locator("[data-col=targets]")).to_have_text("2 +1 wp")
    pg.select_option("#runs-status", "fail")
    expect(row).to_have_count(0)
    pg.select_option("#runs-status", "success")
    expect(row).to_have_count(1)
    pg.fill("#runs-text", "no such words")
    expect(pg.locator("#runs-table tbody tr")).to_have_count(0)
    pg.fill("#runs-text", "")
    row.click()
    expect(pg.locator("#run-detail")).to_have_attribute("data-shown", str(run_id))
    downloads_are_named(pg, run_id, server.http.get(f"/api/runs/{run_id}").json()["started_at"])


def downloads_are_named(pg: Page, run_id: int, started_at: float) -> str:
    """The open run's CSV and first video segment download as run-000012_<start UTC>_…csv and
    run-000012.mp4; the CSV's header line back."""
    stem = f"run-{run_id:06d}_" + time.strftime("%Y-%m-%dT%H-%MZ", time.gmtime(started_at))
    with pg.expect_download() as dl:
        pg.click("#csv-download")
    assert dl.value.suggested_filename == f"{stem}_telemetry.csv"
    head = dl.value.path().read_text().splitlines()[0]
    assert head.startswith("seq,t [s],t_capture [epoch s],time_utc [ISO 8601],"), head
    segment = pg.locator("#video-segments a").first
    video = re.compile(rf"^run-{run_id:06d}(_part-01)?\.mp4$")
    expect(segment).to_have_attribute("download", video)
    with pg.expect_download() as dl:
        segment.click()
    assert video.fullmatch(dl.value.suggested_filename), dl.value.suggested_filename
    return head


def _notes(pg: Page) -> list[dict[str, Any]]:
    return list(pg.evaluate("window.__notes"))


def test_a_late_viewer_gets_backfilled_plots_and_opt_in_notifications_for_estop_and_link(
    notifying: BrowserContext, server: Server
) -> None:
    http = server.http
    far = (1800.0, 1800.0)  # a long run: the viewer joins while it is under way
    rest = RestOperator(server, "rest-daily")
    rest.arm(targets=[far])
    pg = notifying.new_page()
    console = Console(pg)
    Dash(pg, server).open()
    bell = pg.locator("#notify-toggle")
    expect(bell).to_have_text("Alerts off")
    assert pg.evaluate("window.__permissionRequests") == 0  # never asked without a click
    bell.click()
    expect(bell).to_have_attribute("aria-pressed", "true")
    assert pg.evaluate("window.__permissionRequests") == 1

    run_id = rest.start("daily: late viewer")
    wait_for(lambda: http.get(f"/api/runs/{run_id}").json()["n_telemetry"] > 20, 20, "run rows")
    late_ctx = notifying.browser.new_context(viewport={"width": 1280, "height": 800})  # type: ignore[union-attr]
    try:
        late = late_ctx.new_page()
        Dash(late, server).open()
        # a page that opens on a busy machine takes a while to get its first state: wait for
        # it (20 s) as long as the other waits here, not Playwright's default 5 s
        expect(late.locator("#pg-run")).to_have_text(f"Run {run_id}", timeout=20_000)
        expect(late.locator("#pg-elapsed")).not_to_have_text("elapsed 0:00", timeout=20_000)
        older = """() => parkour.plots.rows
          .filter((r) => !r.gap && r.t < parkour.plots.firstLive).length"""
        wait_for(
            lambda: late.evaluate(older) >= 15, 10, "stored rows before the first live one", late
        )
        assert late.evaluate("parkour.plots.markers.some((m) => m.kind === 'run_started')")
    finally:
        late_ctx.close()

    rest.call("POST", "estop")
    wait_for(lambda: any(n["title"] == "E-STOP" for n in _notes(pg)), 10, "E-STOP note", pg)
    wait_for(lambda: any(n["title"] == f"Run {run_id} aborted" for n in _notes(pg)), 10, "run", pg)
    expect(pg.locator("#outcome-banner")).to_have_attribute("data-status", "abort")
    expect(pg.locator("#outcome-text")).to_contain_text(f"Run {run_id}: Aborted (E-stop)")
    assert pg.evaluate("parkour.plots.markers.some((m) => m.kind === 'estop')")
    pg.evaluate("parkour.link.drop()")
    wait_for(lambda: any(n["tag"] == "link-lost" for n in _notes(pg)), 10, "link-lost note", pg)
    expect(pg.locator("#st-conn")).to_have_text("connected", timeout=20000)
    bell.click()  # off again: nothing more is shown
    expect(bell).to_have_text("Alerts off")
    count = len(_notes(pg))
    pg.evaluate("parkour.link.drop()")
    expect(pg.locator("#link-banner")).to_be_visible()
    expect(pg.locator("#st-conn")).to_have_text("connected", timeout=20000)
    assert len(_notes(pg)) == count
    rest.take()
    rest.call("POST", "estop/clear")
    rest.give_back()
    assert console.page_errors == []
