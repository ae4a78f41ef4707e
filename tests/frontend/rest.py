"""A second operator over REST, who arms the sim rig and starts runs before a page looks.

Each call takes the lease (a takeover), and :meth:`RestOperator.start` gives it back once the
run is under way, so the page under test is a viewer until it takes control itself."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import httpx

from tests.frontend.conftest import TOKEN, Server
from tests.frontend.dash import wait_for

START = (60.0, 60.0)  # the dense scene's robot start [px]
FAR = (1800.0, 1800.0)  # across the dense scene: a long run that meets cells on the way [px]
Point = tuple[float, float]


class RestOperator:
    def __init__(self, server: Server, client_id: str) -> None:
        self.server = server
        self.headers = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": client_id}

    def call(self, method: str, path: str, json: Any = None, check: bool = True) -> httpx.Response:
        """One control request, asserted to succeed unless ``check`` is False."""
        r = self.server.http.request(method, f"/api/{path}", json=json, headers=self.headers)
        assert r.is_success or not check, f"{method} /api/{path}: {r.status_code} {r.text}"
        return r

    def take(self) -> None:
        self.call("POST", "lease", {"takeover": True})

    def give_back(self) -> None:
        self.call("DELETE", "lease")

    def arm(
        self, targets: Iterable[Point], waypoints: Iterable[Point] = (), robot: Point = START
    ) -> None:
        """The lease, the robot selected at ``robot``, and exactly these targets and waypoints
        [px]; the lease is kept (for :meth:`start`, or edits in between)."""
        self.take()
        self.call("POST", "robot", {"x": robot[0], "y": robot[1]})
        wait_for(lambda: self.server.state()["robot"] is not None, what="the robot selected")
        for kind, points in (("targets", targets), ("waypoints", waypoints)):
            self.call("DELETE", kind)
            for x, y in points:
                self.call("POST", kind, {"x": x, "y": y})

    def start(self, note: str = "") -> int:
        """Start the armed run and give the lease back; the run's id.  The lease is renewed
        first: a holder silent for its TTL has lost it (a busy machine, a long wait)."""
        self.take()
        run_id = int(self.call("POST", "runs", {"note": note}).json()["run_id"])
        self.give_back()
        return run_id
