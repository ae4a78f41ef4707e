"""Only the loop's domain errors become 4xx answers; a programming error is a 500, never a
plausible 404 or 422 (the API used to map any KeyError to 404 and any ValueError to 422)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.loop.contract import InvalidEdit, SelectionError, UnknownObstacle
from backend.loop.status import ActionRejected
from backend.service.errors import http_errors
from tests.backend.service.support import OP, client_for, service


@pytest.mark.parametrize(
    ("exc", "code"),
    [
        (UnknownObstacle(7), 404),
        (ActionRejected("busy"), 409),
        (SelectionError("no robot near (3, 4)"), 422),
        (InvalidEdit("order must be a permutation of 0..2"), 422),
        (TimeoutError(), 503),
    ],
)
def test_domain_errors_map_to_their_status(exc: Exception, code: int) -> None:
    with pytest.raises(Exception) as caught, http_errors():
        raise exc
    assert getattr(caught.value, "status_code", None) == code


@pytest.mark.parametrize("exc", [KeyError(1), ValueError("bug"), IndexError("bug")])
def test_builtin_errors_are_not_mapped(exc: Exception) -> None:
    with pytest.raises(type(exc)), http_errors():
        raise exc


def test_a_bug_in_an_action_answers_500_and_the_loop_lives_on(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        pipeline = service(c).runner.pipeline

        def buggy(obstacle_id: int, delta: float) -> None:
            raise KeyError("a programming error, not an unknown obstacle")

        pipeline.set_inflation = buggy  # type: ignore[method-assign]
        quiet = TestClient(c.app, raise_server_exceptions=False)
        r = quiet.put("/api/obstacles/0/inflation", json={"delta": 1.0}, headers=OP)
        assert r.status_code == 500
        seq = service(c).runner.status.seq
        assert service(c).runner.submit(lambda: None).result(10) is None
        assert service(c).runner.alive and service(c).runner.status.seq >= seq
