"""Protocols in Debian's Chromium (issue #20's "done when"): a sim protocol of 3 trials × 5
repeats, started over REST, is watched on the live page's Protocol panel (trial k of n, the
ETA) and aborted from it in the middle; the aborted trial's run is marked so, the coils are
at zero, and the Protocols page shows the report with its exports."""

from __future__ import annotations

import re
from typing import Any

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import Console, Server
from tests.frontend.dash import Dash, wait_for
from tests.frontend.rest import START, RestOperator

pytestmark = pytest.mark.browser
#: Short round trips from the dense scene's start, so each repeat takes seconds.
OUT = [(130.0, 60.0), (60.0, 130.0), (130.0, 130.0)]
PROTOCOL: dict[str, Any] = {
    "name": "browser: 3 × 5",
    "trials": [
        {"name": f"leg {k + 1}", "targets": [list(out), list(START)], "repeats": 5,
         "stop": {"time_limit_s": 90}, **({"robot": {"rule": "nearest", "at": START}} if k == 0
                                          else {})}
        for k, out in enumerate(OUT)
    ],
}  # fmt: skip


def protocol(server: Server, pid: int) -> dict[str, Any]:
    body: dict[str, Any] = server.http.get(f"/api/protocols/{pid}").json()
    return body


# Its own waits add up to more than the suite's 120 s per test (a repeat alone may take 120 s
# on a loaded machine), so it gets a bound of its own.
@pytest.mark.timeout(360)
def test_a_watched_protocol_is_aborted_from_its_panel(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    server.restart()  # a fresh sim world: the robot where the scene puts it
    dash = Dash(pg, server).open()
    panel = pg.locator("#protocol-panel")
    expect(panel).to_be_hidden()
    rest = RestOperator(server, "rest-protocol")
    rest.take()
    r = rest.call("POST", "protocols", PROTOCOL)
    pid = int(r.json()["id"])
    # Paused at once, so that what the panels show cannot run ahead of the checks: on a fast
    # machine a repeat takes about a second and the 15 of them can end before a page loads.
    rest.call("POST", f"protocols/{pid}/pause")
    rest.give_back()
    wait_for(lambda: protocol(server, pid)["progress"]["state"] == "paused", 30, "paused", pg)
    expect(panel).to_be_visible()
    expect(pg.locator("#proto-name")).to_have_text(f"Protocol {pid}: browser: 3 × 5")
    where = pg.locator("#proto-where")
    expect(where).to_have_text(re.compile(r"^trial 1 of 3 · repeat 1 of 5$"))
    expect(pg.locator("#proto-state")).to_have_text("paused")
    expect(pg.locator("#proto-eta")).to_have_text(re.compile(r"^ETA \d+:\d\d$"))
    expect(pg.locator("#proto-abort")).to_be_disabled()  # a viewer cannot steer it
    dash.take_control()
    expect(pg.locator("#proto-abort")).to_be_enabled()

    phone = pg.context.browser.new_context(viewport={"width": 390, "height": 844})  # type: ignore[union-attr]
    try:  # on a phone the panel shows the same, and the page does not scroll sideways
        ppg = phone.new_page()
        Dash(ppg, server).open()
        expect(ppg.locator("#proto-where")).to_have_text("trial 1 of 3 · repeat 1 of 5")
        assert ppg.evaluate("document.documentElement.scrollWidth") <= 390
        box = ppg.locator("#protocol-panel").bounding_box()
        assert box is not None and box["x"] >= 0 and box["x"] + box["width"] <= 390
    finally:
        phone.close()

    def paused_mid_run() -> bool:  # a repeat done, the next one's run under way, paused
        p = protocol(server, pid)["progress"]
        cur = p["current"]
        ran = len(p["attempts"]) >= 1 and cur is not None and cur["run_id"] is not None
        return bool(ran and p["state"] == "paused")

    pause = pg.locator("#proto-pause")
    for _ in range(5):  # resumed from the panel, then paused again in the middle of a run
        expect(pause).to_have_text("Resume")
        pause.click()
        expect(pause).to_have_text("Pause")
        wait_for(lambda: protocol(server, pid)["progress"]["attempts"], 120, "a repeat done", pg,
                 explain=lambda: protocol(server, pid)["progress"])  # fmt: skip
        pause.click()
        wait_for(lambda: protocol(server, pid)["progress"]["state"] == "paused", 30, "paused", pg)
        if paused_mid_run():
            break  # (the pause can land between two repeats; then go on to the next run)
    assert paused_mid_run(), protocol(server, pid)["progress"]
    expect(where).to_have_text(re.compile(r"^trial [1-3] of 3 · repeat [2-5] of 5|^trial [23]"))
    pg.once("dialog", lambda d: d.accept())
    pg.click("#proto-abort")
    expect(pg.locator("#proto-state")).to_have_text("aborted", timeout=30_000)
    expect(pg.locator("#proto-abort")).to_be_hidden()  # nothing left to steer

    p = protocol(server, pid)["progress"]
    assert p["state"] == "aborted" and p["reason"].startswith(f"protocol {pid} aborted: by ")
    last = p["attempts"][-1]
    assert last["outcome"] == "aborted" and last["run_id"] is not None
    run = server.http.get(f"/api/runs/{last['run_id']}").json()
    assert (run["status"], run["protocol_id"]) == ("abort", pid)
    assert run["reason"].startswith(f"protocol {pid} aborted: by ")
    assert (run["protocol_trial"], run["protocol_repeat"]) == (last["trial"], last["repeat"])
    state = server.state()
    assert not state["coils_active"] and state["run_id"] is None and state["state"] == "idle"
    # the repeats before it ended by themselves (among moving cells not every one succeeds)
    assert all(a["outcome"] != "aborted" for a in p["attempts"][:-1]), p["attempts"]

    pg.click("#proto-report")
    expect(pg.locator("#view-protocols")).to_be_visible()
    expect(pg.locator("#protocol-state")).to_have_attribute("data-state", "aborted")
    rows = pg.locator("#protocol-attempts tbody tr")
    expect(rows).to_have_count(len(p["attempts"]))
    expect(rows.last).to_have_attribute("data-outcome", "aborted")
    for name in ("report.csv", "report.parquet", "figure.svg", "figure.pdf"):
        link = pg.locator(f"a.proto-export[href='/api/protocols/{pid}/{name}']")
        expect(link).to_have_count(1)
        assert server.http.get(f"/api/protocols/{pid}/{name}").status_code == 200
    expect(pg.locator(f"#protocols-table tr[data-id='{pid}']")).to_contain_text("aborted")
    pg.click("#nav-live")
    pg.click("#proto-dismiss")
    expect(panel).to_be_hidden()
    pg.click("#nav-runs")  # the runs page links to the protocols
    pg.click("#nav-protocols")
    expect(pg.locator(f"#protocols-table tr[data-id='{pid}']")).to_be_visible()
    assert console.errors == []
