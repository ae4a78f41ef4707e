"""The Segmentation panel in Debian's Chromium (issue #17 item 4), on the sim rig with the
product pipeline: the mask view shows what the loop thresholds, a control moved on the page
changes the mask and the object count as it moves, Auto brings the sim's polarity back, a bad
value stays in its field with its unit, and a viewer sees it all read-only (but may look)."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import Console, Server, shot
from tests.frontend.dash import Dash, wait_for

pytestmark = pytest.mark.browser


def counts(pg: Page) -> dict[str, str]:
    """What the panel's count line says, as data: objects, level, foreground, seq."""
    found: dict[str, str] = pg.locator("#seg-counts").evaluate("e => ({...e.dataset})")
    return found


def newer_mask(pg: Page, seq: int) -> dict[str, str]:
    """The count line of a mask of a frame at least two after ``seq`` (one may be in flight)."""

    def shown() -> dict[str, str] | None:
        c = counts(pg)
        return c if c.get("foreground") and int(c.get("seq") or -1) > seq + 2 else None

    return dict(wait_for(shown, what=f"a mask newer than frame {seq}", page=pg))


def test_the_mask_follows_the_controls_and_auto_brings_the_polarity_back(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    dash = Dash(pg, server).open()
    pg.click("#seg-h")
    expect(pg.locator("#seg-panel")).to_have_attribute("data-polarity", "dark")
    for control in ("#seg-polarity", "#seg-method", "#seg-threshold", "#seg-min_area", "#seg-auto"):
        expect(pg.locator(control)).to_be_disabled()  # a viewer: read-only
    pg.select_option("#seg-view", "mask")  # but a viewer may look
    expect(pg.locator("#live-canvas")).to_have_attribute("data-view", "mask")
    first = newer_mask(pg, -3)
    objects, fg = int(first["objects"]), float(first["foreground"])
    assert objects > 5 and 0.01 < fg < 0.3, first  # cells on a bright background
    expect(pg.locator("#seg-counts")).to_contain_text(f"{objects} objects · level ")

    dash.take_control()
    expect(pg.locator("#seg-threshold")).to_be_enabled()
    slider = pg.locator("#seg-threshold")
    otsu = int(first["level"])
    shown = pg.locator("#seg-threshold-value")
    expect(shown).to_have_text(re.compile(r"^\d+ \(auto\)$"))  # Otsu's level, frame by frame
    assert abs(int((shown.text_content() or "").split()[0]) - otsu) <= 3
    assert abs(int(slider.input_value()) - otsu) <= 3  # the slider starts from it
    for level in (100, 60, 20):  # dragged down: ever fewer pixels are dark enough
        slider.fill(str(level))
    expect(pg.locator("#seg-panel")).to_have_attribute("data-method", "fixed")  # by moving it
    expect(pg.locator("#seg-method")).to_have_value("fixed")
    expect(pg.locator("#seg-threshold-value")).to_have_text("20")

    def on_server() -> int | None:  # the last frame the loop had segmented when it had 20
        seg = server.http.get("/api/segmentation").json()
        return int(seg["seq"]) if seg["settings"]["threshold"] == 20 and seg["seq"] > 0 else None

    # a frame in the loop's hands then may still have the old level, and the page's masks may
    # lag the loop by many frames: wait for one newer than the server's, not the page's
    since = wait_for(on_server, what="the slider's last value on the server", page=pg)
    dark = newer_mask(pg, since)
    assert dark["level"] == "20" and float(dark["foreground"]) < fg / 2, (first, dark)
    assert int(dark["objects"]) < objects, (first, dark)
    shot(pg, "31-segmentation-mask")

    pg.select_option("#seg-polarity", "bright")  # the background becomes the object
    pg.select_option("#seg-method", "otsu")
    expect(pg.locator("#seg-panel")).to_have_attribute("data-polarity", "bright")
    pg.click("#seg-auto")
    expect(pg.locator("#seg-auto-result")).to_contain_text("dark, otsu", timeout=30_000)
    expect(pg.locator("#seg-polarity")).to_have_value("dark")
    expect(pg.locator("#seg-method")).to_have_value("otsu")
    back = newer_mask(pg, int(counts(pg)["seq"]))
    # about as many as at the start (cells drift in and out of view; Auto's min area drops specks)
    assert abs(int(back["objects"]) - objects) <= max(3, objects // 5), (first, back)
    assert float(back["foreground"]) < 0.3, back

    pg.select_option("#seg-view", "overlay")  # the mask tinted over the frame
    expect(pg.locator("#live-canvas")).to_have_attribute("data-view", "overlay")
    tinted = newer_mask(pg, int(counts(pg)["seq"]))
    assert 0.01 < float(tinted["foreground"]) < 0.3, tinted
    shot(pg, "32-segmentation-overlay")
    pg.click("#seg-h")  # shut: the toolbar's badge says the view is not the raw frame
    badge = pg.locator("#seg-badge")
    expect(badge).to_have_text("Overlay view ✕")
    badge.click()
    expect(pg.locator("#live-canvas")).to_have_attribute("data-view", "raw")
    expect(badge).to_be_hidden()
    expect(pg.locator("#seg-view")).to_have_value("raw")
    assert not console.errors, console.errors


def test_a_bad_value_stays_in_its_field_with_its_unit(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    Dash(pg, server).open().take_control()
    pg.click("#seg-h")
    area = pg.locator("#seg-min_area")
    expect(area).to_be_enabled()
    area.fill("-5")
    area.press("Enter")
    area.blur()
    msg = pg.locator("#seg-min_area-msg")
    expect(msg).to_be_visible()
    expect(msg).to_contain_text("Min area must be a number between 0 and 500000 px²")
    expect(area).to_have_value("-5")  # kept while the server's value is polled
    pg.wait_for_timeout(2500)  # one poll of the panel (every 2 s) has come and gone
    expect(area).to_have_value("-5")
    assert server.http.get("/api/segmentation").json()["settings"]["min_area"] == 30.0
    grid = pg.locator("#seg-grid")
    grid.fill("7.5")
    grid.dispatch_event("change")
    expect(pg.locator("#seg-grid-msg")).to_contain_text("Grid g must be a whole number")
    area.fill("250")
    area.dispatch_event("change")
    expect(msg).to_be_hidden()
    wait_for(
        lambda: server.http.get("/api/segmentation").json()["settings"]["min_area"] == 250.0,
        what="the fixed min area on the server", page=pg,
    )  # fmt: skip
    flat = pg.locator("#seg-flat_field")
    flat.fill("5000")
    flat.dispatch_event("change")
    expect(pg.locator("#seg-flat_field-msg")).to_contain_text(
        "Flat field must be a number between 0 and 3000 px"
    )
    flat.fill("200")
    flat.dispatch_event("change")
    wait_for(
        lambda: server.http.get("/api/segmentation").json()["settings"]["flat_field"] == 200.0,
        what="the flat field on the server", page=pg,
    )  # fmt: skip
    expect(pg.locator("#seg-flat_field-msg")).to_be_hidden()
    assert not console.errors, console.errors
