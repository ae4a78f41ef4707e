"""The camera panel in Debian's Chromium (issue #17): on the sim rig, a shorter exposure darkens
the streamed frame (its histogram's mean, measured in the page), Auto brings it back, and the
frame rate the sim camera lacks is shown as not supported; a viewer cannot change anything."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import Console, Server, shot
from tests.frontend.dash import Dash, wait_for

pytestmark = pytest.mark.browser


def page_mean(pg: Page) -> float:
    """The histogram's mean gray level of the frame on the live view (0–255), once drawn."""
    value = pg.locator("#cam-histogram").get_attribute("data-mean")
    return float(value) if value else float("nan")


def settle(pg: Page, near: float | None = None) -> float:
    """The page's mean once two readings 1 s apart agree (the stream has caught up), and
    within 8 % of ``near`` when given."""

    def steady() -> float | None:
        a = page_mean(pg)
        pg.wait_for_timeout(1000)
        b = page_mean(pg)
        ok = abs(a - b) < 3 and (near is None or abs(b - near) <= 0.08 * near)
        return b if ok else None

    return float(wait_for(steady, 30, f"the frame's mean to settle (near {near})", pg))


def test_exposure_darkens_the_frame_and_auto_brings_it_back(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    dash = Dash(pg, server).open()
    pg.click("#camera-h")
    expect(pg.locator("#camera-panel")).to_have_attribute("data-camera", "SimCamera")
    expect(pg.locator("#cam-exposure_ms")).to_be_disabled()  # a viewer: nothing to change
    fps_row = pg.locator(".cam-row", has=pg.locator("#cam-fps"))
    expect(fps_row).to_have_attribute("data-supported", "false")
    expect(pg.locator("#cam-fps-value")).to_have_text("not supported by SimCamera")
    before = settle(pg)
    assert 150 < before < 230, before

    dash.take_control()
    slider = pg.locator("#cam-exposure_ms")
    expect(slider).to_be_enabled()
    expect(pg.locator("#cam-fps")).to_be_disabled()
    expect(pg.locator("#cam-exposure_ms-value")).to_have_text("2.00 ms")
    slider.fill(str(-0.1))  # log10 of 0.79 ms: the slider is logarithmic
    slider.dispatch_event("change")
    expect(pg.locator("#cam-exposure_ms-value")).to_have_text("0.79 ms")

    def sent() -> float | None:  # the slider snaps to its steps from log10(0.05 ms)
        value = server.http.get("/api/camera").json()["settings"]["exposure_ms"]
        return value if abs(value - 0.79) < 0.01 else None

    exposure = float(wait_for(sent, what="the exposure sent", page=pg))
    dim = settle(pg, before * exposure / 2.0)
    pg.click("#cam-auto")
    result = pg.locator("#cam-auto-result")
    expect(result).to_have_text(re.compile(r"^mean \d+ at \d+\.\d\d ms$"), timeout=30_000)
    back = settle(pg, before)
    exposure = server.http.get("/api/camera").json()["settings"]["exposure_ms"]
    assert 1.6 < exposure < 2.4, exposure  # about the nominal 2 ms it started at
    shot(pg, "30-camera-panel")
    assert not console.errors, console.errors
    print(f"page mean {before:.1f} → {dim:.1f} at 0.79 ms → {back:.1f} after Auto "
          f"({exposure:.2f} ms)")  # fmt: skip


def test_a_clip_recorded_on_demand_plays_on_the_runs_page_and_a_snapshot_is_kept(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    Dash(pg, server).open().take_control()  # the token (recording needs no lease)
    pg.click("#camera-h")
    record = pg.locator("#clip-record")
    record.click()
    expect(record).to_have_attribute("aria-pressed", "true")
    expect(pg.locator("#rec-badge")).to_have_text("● REC clip 1")  # seen with the panel shut
    seq = int(pg.evaluate("parkour.store.get().lastSeq"))
    wait_for(lambda: pg.evaluate("parkour.store.get().lastSeq") > seq + 40, what="frames", page=pg)
    pg.click("#rec-badge")  # stops it
    expect(record).to_have_attribute("aria-pressed", "false")
    expect(pg.locator("#rec-badge")).to_be_hidden()
    expect(record).to_have_text("● Record clip")

    with pg.expect_download() as shot_file:
        pg.click("#snapshot")
    stem = pg.locator("#snapshot").get_attribute("data-stem") or ""
    assert re.match(r"^snap_\d{4}-\d\d-\d\dT\d\d-\d\d-\d\dZ_seq-\d{6,}$", stem), stem
    assert shot_file.value.suggested_filename == f"{stem}_view.png"  # the view as seen
    assert server.http.get(f"/api/snapshots/{stem}.png").headers["content-type"] == "image/png"
    assert server.http.get(f"/api/snapshots/{stem}.json").json()["op"] == "telemetry"

    def finished() -> list[dict[str, str]]:  # the last segment is finalised in the background
        return list(server.http.get("/api/clips").json()["files"])

    clip = wait_for(finished, what="the clip's file")[0]
    pg.goto(f"{server.url}/#/runs")
    pg.click(f"#clips-list a[data-clip='{clip['name']}']")
    video = "document.querySelector('#clip-video')"
    pg.evaluate(f"{video}.muted = true; {video}.play()")
    wait_for(lambda: pg.evaluate(f"{video}.currentTime") > 0.2, what="the clip playing", page=pg)
    assert pg.evaluate(f"{video}.error") is None and pg.evaluate(f"{video}.videoWidth") > 0
    assert not console.errors, console.errors


def test_a_scale_measured_on_the_view_reaches_the_hud_and_the_server(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    dash = Dash(pg, server).open()
    dash.take_control()
    pg.click("#camera-h")
    rig_scale = server.http.get("/api/camera/scale").json()["rig_um_per_px"]
    expect(pg.locator("#cam-scale-source")).to_have_text("µm/px (the rig's)")
    before = dash.transform()
    pg.click("#cam-measure")
    pg.mouse.move(*dash.to_client(300, 300))
    pg.mouse.down()
    pg.mouse.move(*dash.to_client(400, 300), steps=5)
    pg.mouse.move(*dash.to_client(500, 300), steps=5)
    pg.mouse.up()
    assert dash.transform() == before  # the drag measured, it did not pan the view
    expect(pg.locator("#cam-measure-px")).to_have_text(
        re.compile(r"^19\d\.\d px long|^20\d\.\d px")
    )
    length = float((pg.locator("#cam-measure-px").text_content() or "0").split(" ")[0])
    pg.fill("#cam-measure-um", "130")
    pg.click("#cam-measure-apply")
    expected = round(130 / length, 5)

    def applied() -> float | None:
        value = float(server.state()["um_per_px"])
        return value if abs(value - expected) < 1e-4 else None

    wait_for(applied, what="the measured scale on the server", page=pg)
    expect(pg.locator("#cam-scale-source")).to_have_text(f"µm/px (rig: {rig_scale:g})")
    # the HUD's scale bar follows at once: the pushed serverInfo
    scale = pg.locator('#hud [data-hud="scale"]')

    def bar_matches() -> bool:
        bar = float(scale.locator(".hud-bar").evaluate("e => e.getBoundingClientRect().width"))
        um = float(scale.get_attribute("data-um") or 0)
        return abs(bar - um / expected * dash.transform()[0]) <= 0.02 * bar

    wait_for(bar_matches, what="the HUD's bar at the new scale", page=pg)
    assert not console.errors, console.errors


def test_an_objective_preset_sets_the_scale_for_the_hud_and_the_server(
    page: tuple[Page, Console], server: Server
) -> None:
    """Choosing one of the rig's objectives sets its µm/px as the measuring tool does."""
    pg, console = page
    dash = Dash(pg, server).open()
    pg.click("#camera-h")
    select = pg.locator("#cam-objective")
    expect(select).to_be_disabled()  # a viewer chooses nothing
    dash.take_control()
    expect(select).to_be_enabled()
    expect(select.locator("option")).to_have_count(5)  # by hand + the sim rig's four
    select.select_option("20x")

    def applied() -> bool:
        st = server.state()
        return bool(st["objective"] == "20x" and abs(st["um_per_px"] - 0.1725) < 1e-9)

    wait_for(applied, what="the 20x preset on the server", page=pg)
    expect(pg.locator("#cam-scale-source")).to_have_text("µm/px (20x)")
    expect(pg.locator("#cam-scale")).to_have_value("0.1725")
    scale = pg.locator('#hud [data-hud="scale"]')

    def bar_matches() -> bool:
        bar = float(scale.locator(".hud-bar").evaluate("e => e.getBoundingClientRect().width"))
        um = float(scale.get_attribute("data-um") or 0)
        return abs(bar - um / 0.1725 * dash.transform()[0]) <= 0.02 * bar

    wait_for(bar_matches, what="the HUD's bar at the 20x scale", page=pg)
    pg.fill("#cam-scale", "0.5")
    pg.click("#cam-scale-set")  # a value by hand is no preset's
    expect(select).to_have_value("")
    expect(pg.locator("#cam-scale-source")).to_have_text(re.compile(r"^µm/px \(rig: "))
    assert not console.errors, console.errors
