"""Starting a protocol from the dashboard in Debian's Chromium (issue #20): a viewer sees
Start disabled with the reason; the lease holder picks a bundled example, sees the server's
reasons for a bad file inline in plain words, starts a short speed characterisation (Fig. 8D)
from pasted TOML and watches its progress (step k of n) on the Protocol panel to its end and
its report (the fitted parameters with their standard errors)."""

from __future__ import annotations

import re
from typing import Any

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import Console, Server
from tests.frontend.dash import Dash, wait_for

pytestmark = pytest.mark.browser
#: A short sweep from the dense scene's start (60, 60): three slow steps, rolling ≤ 150 px.
QUICK = """kind = "speed"
name = "browser: quick sweep"
robot = { rule = "nearest", at = [60, 60] }
frequencies_hz = [10, 20, 30]
frames = 10
settle_frames = 2
rest_s = 0.5
"""


def test_a_protocol_starts_from_the_dashboard_and_its_progress_is_watched(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    server.restart()  # a fresh sim world: the robot where the scene puts it
    dash = Dash(pg, server).open()
    pg.click("#proto-load-h")  # open the panel
    expect(pg.locator("#proto-start")).to_be_disabled()
    expect(pg.locator("#proto-start-why")).to_have_text("Take control to start a protocol.")
    dash.take_control()
    expect(pg.locator("#proto-start")).to_be_enabled()

    expect(pg.locator("#proto-example option")).to_have_count(4)  # "paste your own" + 3
    pg.select_option("#proto-example", label="speed vs frequency (Fig. 8D) (speed.toml)")
    expect(pg.locator("#proto-text")).to_have_value(re.compile(r'kind = "speed"'))

    pg.fill("#proto-text", 'name = "bad"\n[[trials]]\ntargets = [[10, 10]]\nrepeats = 0\n')
    pg.click("#proto-start")
    errors = pg.locator("#proto-errors li")
    expect(errors).to_have_text(
        ["trials › #1 › repeats: Input should be greater than or equal to 1"]
    )
    pg.fill("#proto-text", 'name = "far"\n[[trials]]\ntargets = [[5000, 10]]\n')
    pg.click("#proto-start")
    expect(errors).to_have_text(
        ["trials[0].targets[0]: (5000, 10) is outside the 2000×2000 px frame"]
    )

    pg.fill("#proto-text", QUICK)
    expect(pg.locator("#proto-errors")).to_be_hidden()  # editing clears the reasons
    pg.click("#proto-start")
    expect(pg.locator("#protocol-panel")).to_be_visible()
    expect(pg.locator("#proto-name")).to_have_text(
        re.compile(r"^Protocol \d+: browser: quick sweep$")
    )
    pid = int(re.findall(r"\d+", pg.locator("#proto-name").inner_text())[0])
    expect(pg.locator("#proto-where")).to_have_text(re.compile(r"^step [1-3] of 3 · [123]0 Hz$"))

    def ended() -> dict[str, Any] | None:
        p: dict[str, Any] = server.http.get(f"/api/protocols/{pid}").json()["progress"]
        return p if p["state"] in ("completed", "stopped", "aborted") else None

    progress = wait_for(ended, 90, "the sweep's end", pg)
    expect(pg.locator("#proto-state")).to_have_text(progress["state"])
    # among the dense scene's moving cells a step may lose the robot, which stops the sweep
    assert progress["state"] in ("completed", "stopped"), progress["reason"]
    assert progress["attempts"] and progress["attempts"][0]["outcome"] == "success"
    state = server.state()
    assert not state["coils_active"] and state["state"] == "idle"
    pg.click("#proto-report")
    expect(pg.locator("#protocol-state")).to_have_attribute("data-state", progress["state"])
    expect(pg.locator("#protocol-attempts tbody tr")).to_have_count(len(progress["attempts"]))
    if progress["state"] == "completed":  # κ with its error; no step-out below 30 Hz
        kappa = pg.locator("#protocol-fit tr[data-name='kappa'] td")
        expect(kappa.nth(1)).to_have_text(re.compile(r"^± "))
        expect(pg.locator("#protocol-fit tr[data-name='step_out'] td").nth(1)).to_have_text("—")
    refused = "Failed to load resource: the server responded with a status of 422"
    assert [e for e in console.errors if not e.startswith(refused)] == []
    assert len(console.errors) == 2  # the two refusals provoked above
