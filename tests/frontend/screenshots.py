"""The README's screenshots, made again: ``docs/dashboard.png`` (1280×800, the operator's page
during a run on the sim rig, HUD open) and ``docs/phone.png`` (390×844, a viewer's phone).

Run from the checkout (a fresh ``parkour serve --rig sim`` on a free port, Debian's Chromium)::

    PYTHONPATH=. .venv/bin/python -m tests.frontend.screenshots [--out docs]

The run goes from the dense scene's robot start to the far corner.  The desktop shot shows the
first fresh (not stale) frame with an escape zone and its label: the page is held at that
telemetry message (no later message reaches its store or view) for the shot; with no escape in
40 s it shows the run as it is then.  The phone shot is a viewer's page after that, as it is.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from playwright.sync_api import Page, sync_playwright

from backend.settings import REPO_ROOT
from tests.frontend.conftest import CHROMIUM, CHROMIUM_ARGS, TOKEN, Server
from tests.frontend.dash import Dash, wait_for

REST = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "screenshots"}
START, GOAL = (60.0, 60.0), (1800.0, 1800.0)  # the dense scene's robot start; a far target
# At the first fresh telemetry with an escape zone, draw it and hold the page there: no later
# message reaches the store or the view, so every panel shows that same moment.
HOLD_AT_ESCAPE = """() => {
  window.__held = false;
  parkour.store.subscribe((s) => {
    const t = s.telemetry || {};
    if (window.__held || t.stale || !t.escape_zone || !t.case || t.case === "none") return;
    window.__held = true;
    parkour.view.draw();
    parkour.store.set = () => {};
    parkour.view.setBitmap = () => {};
  }, { name: "screenshot-hold", keys: ["telemetry"] });
}"""


def _set_up(server: Server) -> None:
    """Robot at START and one target over REST; the lease given back for the page to take."""
    http = server.http
    assert http.post("/api/lease", json={"takeover": True}, headers=REST).is_success
    assert http.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=REST).is_success
    assert http.post("/api/targets", json={"x": GOAL[0], "y": GOAL[1]}, headers=REST).is_success
    wait_for(lambda: server.state()["robot"] is not None, what="robot selected")
    assert http.delete("/api/lease", headers=REST).is_success


def _desktop(page: Page, server: Server, out: Path) -> None:
    dash = Dash(page, server).open()
    page.evaluate("localStorage.setItem('parkour.hud', 'open')")
    dash.open()
    dash.take_control("screenshots")
    page.fill("#run-note", "dense scene, AGP + rule")
    page.click("#run-start")
    wait_for(lambda: server.state()["state"] == "running", 10, "the run", page)
    page.evaluate(HOLD_AT_ESCAPE)
    deadline = time.monotonic() + 40
    while time.monotonic() < deadline and not page.evaluate("window.__held"):
        page.wait_for_timeout(100)
    page.wait_for_timeout(300)  # the held moment's last redraws
    page.mouse.move(0, 400)  # no hover highlight in the picture
    page.screenshot(path=str(out / "dashboard.png"))


def _phone(page: Page, server: Server, out: Path) -> None:
    Dash(page, server).open()
    page.wait_for_timeout(1500)  # a few frames and plot samples
    page.screenshot(path=str(out / "phone.png"))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs", help="directory")
    out = parser.parse_args(argv).out
    with tempfile.TemporaryDirectory() as data, sync_playwright() as pw:
        server = Server(Path(data))
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            _set_up(server)
            desk = browser.new_context(viewport={"width": 1280, "height": 800})
            _desktop(desk.new_page(), server, out)
            phone = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True)
            _phone(phone.new_page(), server, out)
        finally:
            browser.close()
            server.stop()
    print(f"wrote {out / 'dashboard.png'} and {out / 'phone.png'}")


if __name__ == "__main__":
    main()
