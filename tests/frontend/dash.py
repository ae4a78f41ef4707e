"""A page object for the dashboard: connect, take control, click in frame pixels."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from playwright.sync_api import Page, Request, expect

from tests.frontend.conftest import TOKEN, Server

#: The shortest wait [s]: every wait here is a freeze bound, and on a busy CI machine (two CPU
#: hogs beside the suite and its browser) what takes milliseconds here can take seconds.  The
#: same as Playwright's ``expect`` timeout in this suite.
MIN_WAIT_S = 15.0


def wait_for(
    pred: Callable[[], Any],
    timeout: float = MIN_WAIT_S,
    what: str = "condition",
    page: Page | None = None,
    explain: Callable[[], Any] | None = None,
) -> Any:
    """Poll ``pred``; with ``page``, wait through Playwright so its events keep arriving.  On
    a timeout the error carries ``explain()`` (what the server said, say).  ``timeout`` [s]
    is at least :data:`MIN_WAIT_S`."""
    timeout = max(timeout, MIN_WAIT_S)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        if page is not None:
            page.wait_for_timeout(100)
        else:
            time.sleep(0.1)
    why = f": {explain()}" if explain is not None else ""
    raise AssertionError(f"timed out after {timeout} s waiting for {what}{why}")


class Dash:
    def __init__(self, page: Page, server: Server) -> None:
        self.page = page
        self.server = server
        self.posts: list[tuple[str, Any]] = []
        page.on("request", self._record)

    def _record(self, req: Request) -> None:
        if req.method in ("POST", "PUT", "DELETE") and "/api/" in req.url:
            body = req.post_data_json if req.post_data else None
            self.posts.append((f"{req.method} {req.url.split('/api/', 1)[1]}", body))

    def open(self, hash_: str = "#/live") -> Dash:
        self.page.goto(self.server.url + "/" + hash_)
        expect(self.page.locator("#st-conn")).to_have_text("connected", timeout=15000)
        self.wait_view()
        return self

    def wait_view(self) -> None:
        wait_for(lambda: self.canvas("frameW"), what="frame size from serverInfo")

    def canvas(self, key: str) -> Any:
        return self.page.locator("#live-canvas").evaluate(f"c => c.dataset.{key} || null")

    def take_control(self, reason: str = "browser test") -> None:
        """Token, then the lease; a takeover from another tab is confirmed with ``reason``."""
        self.page.fill("#token-input", TOKEN)
        self.page.click("#token-save")
        expect(self.page.locator("#lease-take")).to_be_enabled()
        self.page.click("#lease-take")
        badge, dialog = self.page.locator("#access-mode"), self.page.locator("#takeover-dialog")
        wait_for(
            lambda: dialog.is_visible() or badge.inner_text() == "in control",
            10,
            "control or the takeover dialog",
            self.page,
        )
        if dialog.is_visible():
            self.page.fill("#takeover-reason", reason)
            self.page.click("#takeover-confirm")
        expect(badge).to_have_text("in control")

    def transform(self) -> tuple[float, float, float]:
        return (float(self.canvas("scale")), float(self.canvas("tx")), float(self.canvas("ty")))

    def to_client(self, x: float, y: float) -> tuple[float, float]:
        box = self.page.locator("#live-canvas").bounding_box()
        assert box is not None
        s, tx, ty = self.transform()
        return box["x"] + tx + x * s, box["y"] + ty + y * s

    def click_frame(self, x: float, y: float) -> None:
        self.page.mouse.click(*self.to_client(x, y))

    def mode(self, key: str) -> None:
        self.page.locator("#live-canvas").focus()
        self.page.keyboard.press(key)

    def wait_posts(self, what: str, n: int) -> Any:
        """Wait until ``n`` requests ``what`` (e.g. "POST targets") went out; the last body."""
        wait_for(lambda: len([w for w, _ in self.posts if w == what]) >= n, 10, what, self.page)
        return self.last_post(what)

    def last_post(self, prefix: str) -> Any:
        hits = [body for what, body in self.posts if what.startswith(prefix)]
        return hits[-1] if hits else None
