"""Both pages at 1280×800: no horizontal overflow, the E-STOP and the main panels on screen,
every visible control named for assistive technology, and the event log's severity filter."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import Console, Server
from tests.frontend.dash import Dash, wait_for

pytestmark = pytest.mark.browser

UNNAMED = """() => [...document.querySelectorAll("button, input, select, a[href], canvas")]
  .filter((el) => el.offsetParent !== null || el.tagName === "CANVAS")
  .filter((el) => !el.closest("[role=figure][aria-label]"))  // a plot's canvases
  .filter((el) => !(el.getAttribute("aria-label") || el.getAttribute("aria-labelledby")
    || el.labels?.length || el.title || el.textContent.trim()))
  .map((el) => el.outerHTML.slice(0, 120))"""
OFF_SCREEN = """(ids) => ids.filter((id) => {
  const r = document.getElementById(id).getBoundingClientRect();
  return !(r.width > 0 && r.height > 0 && r.left >= 0 && r.top >= 0
    && r.right <= innerWidth && r.bottom <= innerHeight);
})"""


CLIPPED = """() => [".topbar", ".statusbar", ".stat", ".side", ".panel", "#now-list", ".toolbar",
    ".run-buttons button", ".params label", "#access-mode", "#lease-take", "#coils", "#estop"]
  .flatMap((sel) => [...document.querySelectorAll(sel)])
  .filter((el) => el.offsetParent !== null)
  .filter((el) => el.scrollWidth > el.clientWidth + 1 || el.scrollHeight > el.clientHeight + 1)
  .map((el) => el.id || el.className)"""


def test_pages_fit_1280x800_and_every_control_is_named(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    Dash(pg, server).open()
    assert pg.evaluate("document.documentElement.scrollWidth") <= 1280
    assert pg.evaluate("document.documentElement.scrollHeight") <= 800
    panels = [
        "estop",
        "live-canvas",
        "run-start",
        "now-list",
        "statusbar",
        "live-plots",
        "event-log",
    ]
    assert pg.evaluate(OFF_SCREEN, panels) == []
    assert pg.evaluate(CLIPPED) == []
    assert pg.evaluate(UNNAMED) == []
    expect(pg.locator("[role=figure][aria-label^='Plot: Distance']")).to_have_count(1)

    info = pg.locator("#event-log li[data-severity='info']")
    wait_for(lambda: info.count() > 0, 10, "info events in the log", pg)
    pg.uncheck(".sev-filter input[data-sev='info']")
    expect(info).to_have_count(0)
    for sev in pg.locator("#event-log li").evaluate_all(
        "els => els.map((e) => e.dataset.severity)"
    ):
        assert sev in ("warning", "error")
    pg.check(".sev-filter input[data-sev='info']")
    wait_for(lambda: info.count() > 0, 5, "info events back", pg)
    pg.fill("#ev-filter", "startup")  # the text filter narrows to matching kinds/messages
    expect(pg.locator("#event-log li").first).to_have_attribute("data-kind", "startup")
    assert set(
        pg.locator("#event-log li").evaluate_all("els => els.map((e) => e.dataset.kind)")
    ) == {"startup"}

    pg.click("#nav-runs")
    expect(pg.locator("#runs-table")).to_be_visible()
    assert pg.evaluate(OFF_SCREEN, ["estop", "runs-table", "run-detail"]) == []
    assert pg.evaluate(UNNAMED) == []
    assert console.errors == []
