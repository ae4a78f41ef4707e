"""The live coil-current graph in Debian's Chromium (issue #17, the lab's PyQt tool had one):
while the robot is driven by hand toward +x, the plot's x and z pairs carry current and the y
pair none (a roll toward +x rotates the field in the x–z plane); letting go brings all three
back to zero."""

from __future__ import annotations

from typing import Any

import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import Console, Server
from tests.frontend.dash import Dash, wait_for
from tests.frontend.test_speed_wizard import select_robot

pytestmark = pytest.mark.browser
LAST = "(i) => { const d = parkour.plots.charts.currents.data; const n = d[0].length; " \
    "return n ? d[i + 1][n - 1] : null; }"  # fmt: skip


def plotted(pg: Page) -> list[Any]:
    """The newest (x, y, z) point the graph holds [A]."""
    return [pg.evaluate(LAST, i) for i in range(3)]


def test_the_coil_current_graph_moves_while_driving(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, console = page
    select_robot(server)
    dash = Dash(pg, server).open()
    expect(pg.locator("[role=figure][aria-label='Plot: Coil currents [A]']")).to_have_count(1)
    wait_for(lambda: plotted(pg) == [0, 0, 0], 20, "zero currents while idle", pg)
    dash.take_control()
    pg.click("#manual-h")
    pg.click("#manual-start")
    wait_for(lambda: server.state()["run_id"], 10, "the manual run", pg)
    expect(pg.locator("#manual-pad")).to_have_attribute("data-active", "true")
    pg.locator("#live-canvas").focus()
    pg.keyboard.down("d")  # toward +x, away from the near wall at x = 0

    def driven() -> list[Any] | None:
        x, y, z = plotted(pg)
        return [x, y, z] if x and z and x > 0 and z > 0 and y == 0 else None

    x, y, z = wait_for(driven, 20, "the x and z pairs' currents on the graph", pg, server.said)
    pg.keyboard.up("d")
    wait_for(lambda: plotted(pg) == [0, 0, 0], 20, "zero currents after letting go", pg)
    # the sim rig's coils (Table S3): B0 2 mT over the x (medium) and z (small) pairs' mT/A
    assert x > z > 0, (x, z)
    assert not console.errors, console.errors
    print(f"driving toward +x: {x:.3f} A (x), {y:.3f} A (y), {z:.3f} A (z)")
