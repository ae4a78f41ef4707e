"""The Pump panel in Debian's Chromium (issue #20), on a sim rig with a pump (the straight
channel of Fig. 8A): it shows the pump's rate, ū and link; a viewer sees Set and Stop
disabled with the reason; the lease holder sets a flow, sees a refusal inline, and after an
E-stop the panel shows the pump stopped."""

from __future__ import annotations

import re
from collections.abc import Iterator

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import TOKEN, Console, Server
from tests.frontend.dash import Dash

pytestmark = pytest.mark.browser
OP = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "pump-test"}


@pytest.fixture(scope="module")
def channel(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A server of its own on the channel scene: its rig has a (simulated) pump."""
    srv = Server(tmp_path_factory.mktemp("channel"), env={"PARKOUR_SIM_SCENE": "channel"})
    yield srv
    srv.stop()


def test_the_pump_panel_sets_the_flow_and_shows_it_stopped_after_an_estop(
    page: tuple[Page, Console], channel: Server
) -> None:
    pg, console = page
    dash = Dash(pg, channel).open()
    panel = pg.locator("#pump-panel")
    expect(panel).to_be_visible()  # the rig has a pump
    pg.click("#pump-h")  # open it
    line = pg.locator("#pump-line")
    expect(line).to_have_text("stopped · 0.00 µL/min · ū 0 µm/s · link ok")
    expect(pg.locator("#pump-set")).to_be_disabled()
    expect(pg.locator("#pump-why")).to_have_text("Take control to set the pump.")
    dash.take_control()
    expect(pg.locator("#pump-set")).to_be_enabled()
    expect(pg.locator("#pump-why")).to_have_text("")

    pg.fill("#pump-rate", "0.54")  # ū = Q/A through the sim chip's 150 × 200 µm² channel
    pg.click("#pump-set")
    expect(line).to_have_text("pumping · 0.54 µL/min · ū 300 µm/s · link ok")
    assert channel.http.get("/api/pump").json()["running"] is True
    pg.fill("#pump-rate", "500")
    pg.click("#pump-set")
    expect(pg.locator("#pump-why")).to_have_text(
        re.compile(r"^Refused: flow rate 500(\.0)? µL/min is outside ±100 µL/min$")
    )
    expect(line).to_contain_text("pumping · 0.54 µL/min")  # the refused rate changed nothing

    pg.click("#estop")
    expect(line).to_have_text(re.compile(r"^stopped · 0\.00 µL/min"), timeout=15_000)
    expect(pg.locator("#pump-set")).to_be_disabled()
    expect(pg.locator("#pump-why")).to_contain_text("E-stop is latched")
    assert channel.http.get("/api/pump").json()["running"] is False
    assert channel.http.post("/api/lease", json={"takeover": True}, headers=OP).is_success
    assert channel.http.post("/api/estop/clear", headers=OP).is_success
    refused = "Failed to load resource: the server responded with a status of 422"
    assert [e for e in console.errors if not e.startswith(refused)] == []
    assert len(console.errors) == 1  # the refusal provoked above
