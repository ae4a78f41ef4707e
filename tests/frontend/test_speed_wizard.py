"""The speed-model wizard in Debian's Chromium (issue #17): on the sim rig, the lease holder
selects the robot, runs a short sweep, sees the points and the fit plotted against Fig. 8D,
and accepts it; the server then uses the fit (state, the wizard's model) with the coils at
zero, and "Rig's own" goes back.  A viewer cannot start one."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import TOKEN, Console, Server, shot
from tests.frontend.dash import Dash, wait_for

pytestmark = pytest.mark.browser
START = (60.0, 60.0)  # the dense scene's robot start [px]
REST = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "speed-setup"}


def select_robot(server: Server) -> None:
    """A fresh world (the shared one's cells may have pushed the robot off its start), and
    the robot selected at START."""
    server.restart()
    http = server.http
    assert http.post("/api/lease", json={"takeover": True}, headers=REST).is_success
    assert http.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=REST).is_success
    assert http.delete("/api/lease", headers=REST).is_success
    wait_for(lambda: server.state()["robot"], 10, "the tracked robot")


def test_the_wizard_sweeps_fits_and_accepts_on_the_sim_rig(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    select_robot(server)
    dash = Dash(pg, server).open()
    pg.click("#speed-h")
    panel = pg.locator("#speed-panel")
    expect(pg.locator("#speed-start")).to_be_disabled()  # a viewer
    expect(pg.locator("#speed-hint")).to_be_hidden()  # the robot is selected
    dash.take_control()
    expect(pg.locator("#speed-start")).to_be_enabled()
    pg.fill("#speed-freqs", "10,20,30,40")
    pg.fill("#speed-frames", "10")
    pg.click("#speed-start")
    assert dash.wait_posts("POST calibration/speed", 1) == {
        "frequencies_hz": [10, 20, 30, 40], "amplitude_mt": 5, "frames": 10
    }  # fmt: skip
    expect(pg.locator("#speed-cancel")).to_be_enabled()  # while it runs
    expect(panel).to_have_attribute("data-phase", "fitted", timeout=60_000)
    plot = pg.locator("#speed-plot")
    expect(plot).to_have_attribute("data-points", "4")
    expect(plot).to_have_attribute("data-fit", "true")
    expect(plot.locator("canvas")).to_have_count(1)
    series = pg.evaluate("parkour.speed.chart.series.map((s) => s.label)")
    assert series[1:] == ["measured", "fit", "Fig. 8D"]
    measured = pg.evaluate("parkour.speed.chart.data[1].filter((v) => v !== null)")
    assert len(measured) == 4 and all(v > 0 for v in measured), measured  # it rolled each time
    expect(pg.locator("#speed-progress")).to_have_text(re.compile(r"^fit: κ 0\.\d{4}, f_so "))
    assert not server.state()["coils_active"]  # zero at the end
    shot(pg, "31-speed-wizard")

    pg.click("#speed-accept")
    expect(panel).to_have_attribute("data-phase", "idle")
    expect(pg.locator("#speed-status")).to_have_text(re.compile(r"^κ 0\.\d{4}, f_so "))
    expect(pg.locator("#speed-model")).to_have_text(re.compile(r"^in use: κ 0\.\d{4}"))
    model = server.state()["speed_model"]
    assert model is not None and model["kappa"] > 0 and model["radius_um"] == 5.0
    assert server.http.get("/api/calibration/speed").json()["model"] == model

    pg.click("#speed-reset")  # the rig's own model again
    expect(pg.locator("#speed-model")).to_have_text("in use: the rig's own model")
    assert server.state()["speed_model"] is None
    assert not console.errors, console.errors
    print(f"sim rig: measured {[round(v, 1) for v in measured]} µm/s at 10-40 Hz, "
          f"accepted κ {model['kappa']:.4f}")  # fmt: skip
