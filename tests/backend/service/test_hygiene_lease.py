"""The lease has a TTL (a silent holder's run pauses with the coils at zero, and says why),
named tokens bind the identity, and wrong tokens are throttled with an event."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from pydantic import SecretStr, ValidationError

from backend.service.lease import ControlLease
from backend.settings import Settings
from hardware.sim.coils import SimCoils
from tests.backend.service.support import OP, arm, auth, client_for, poll, service


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_lease_expires_unless_the_holder_heartbeats() -> None:
    clock = Clock()
    lease = ControlLease(ttl_s=10.0, clock=clock)
    changes: list[str | None] = []
    lease.watch(lambda state: changes.append(state.holder))
    lease.acquire("alice")
    for _ in range(5):  # 25 s of heartbeats every 5 s
        clock.now += 5.0
        assert lease.expire() is None
        assert lease.touch("alice") and not lease.touch("bob")
    assert lease.expires_in() == pytest.approx(10.0)
    clock.now += 9.9
    assert lease.expire() is None
    clock.now += 0.2
    expired = lease.expire()
    assert expired is not None and expired[0] == "alice"
    assert expired[1] == pytest.approx(10.1)
    assert lease.state.holder is None and lease.expires_in() is None
    assert changes == ["alice", None]
    assert lease.expire() is None


def events_of(c: Any, kind: str) -> list[Any]:
    events = c.get("/api/events", params={"limit": 10_000}).json()
    return [e for e in events if e["kind"] == kind]


def control_events(c: Any, action: str) -> list[Any]:
    return [e for e in events_of(c, "control") if (e["data"] or {}).get("action") == action]


def test_a_silent_holder_pauses_the_run_with_coils_at_zero(tmp_path: Path) -> None:
    with client_for(tmp_path, lease_ttl_s=1.0) as c:
        arm(c)
        c.put("/api/targets", json={"points": [[390, 290]]}, headers=OP)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        coils = service(c).rig.coils
        assert isinstance(coils, SimCoils)
        poll(lambda: coils.apply_count > 2)
        # the operator goes silent: nothing but viewers' reads from here on
        poll(lambda: c.get("/api/state").json()["state"] == "paused", timeout=30)
        assert coils.last_command.is_off
        assert c.get("/api/lease").json()["holder"] is None
        [expired] = poll(lambda: events_of(c, "lease_expired"), timeout=30)
        reason = expired["message"]
        assert expired["severity"] == "warning" and expired["data"]["run"] == run_id
        assert f"run {run_id} paused, coils at zero" in reason and "no heartbeat" in reason
        assert c.get(f"/api/runs/{run_id}").json()["status"] == "running"  # paused, not ended
        r = c.post("/api/runs/current/resume", headers=OP)
        assert r.status_code == 403 and "no control lease" in r.text


def test_heartbeats_keep_the_lease_and_report_its_ttl(tmp_path: Path) -> None:
    with client_for(tmp_path, lease_ttl_s=30.0) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        lease = c.get("/api/lease").json()
        assert lease["ttl_s"] == 30.0 and 0 < lease["expires_in_s"] <= 30.0
        n = len(control_events(c, "lease_acquire"))
        for _ in range(3):
            assert c.post("/api/lease", json={}, headers=OP).status_code == 200
            assert c.post("/api/lease", json={"renew": True}, headers=OP).status_code == 200
        renew_and_take = {"renew": True, "takeover": True}
        assert c.post("/api/lease", json=renew_and_take, headers=OP).status_code == 200
        assert len(control_events(c, "lease_acquire")) == n  # heartbeats are not logged


def test_a_heartbeat_after_a_release_never_takes_the_lease_back(tmp_path: Path) -> None:
    """A tab's heartbeat may cross its own release (a loaded CI machine interleaved them):
    ``renew`` only renews, so the released lease stays free."""
    with client_for(tmp_path, lease_ttl_s=30.0) as c:
        r = c.post("/api/lease", json={"renew": True}, headers=OP)
        assert r.status_code == 200 and r.json()["holder"] is None  # a free lease is not taken
        assert c.get("/api/lease").json()["holder"] is None
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.delete("/api/lease", headers=OP).status_code == 200
        r = c.post("/api/lease", json={"renew": True}, headers=OP)
        assert r.status_code == 200 and r.json()["holder"] is None  # the tab sees it let go
        assert c.get("/api/lease").json()["holder"] is None
        assert len(control_events(c, "lease_acquire")) == 1


def test_named_tokens_bind_the_identity(tmp_path: Path) -> None:
    with client_for(tmp_path, tokens="alice=tok-a,bob=tok-b") as c:
        as_alice = auth("tok-a", "bob")  # alice's token, claiming to be bob
        assert c.post("/api/lease", json={}, headers=as_alice).status_code == 200
        assert c.get("/api/lease").json()["holder"] == "alice"
        assert c.get("/api/state", headers=as_alice).json()["you"] == "alice"
        as_bob = auth("tok-b", "alice")
        r = c.post("/api/targets", json={"x": 1, "y": 1}, headers=as_bob)
        assert r.status_code == 403 and "held by alice" in r.text
        viewer = {"X-Client-Id": "alice"}
        assert c.get("/api/state", headers=viewer).json()["you"] == "alice@testclient"
        assert c.post("/api/lease", json={}, headers=viewer).status_code == 401
        r = c.post("/api/lease", json={"takeover": True}, headers=as_bob)
        assert r.status_code == 200 and r.json()["holder"] == "bob"
        takeover = [e for e in c.get("/api/events").json() if e["kind"] == "lease_takeover"]
        assert takeover[-1]["message"] == "bob took control from alice"
        with c.websocket_connect("/ws") as ws:
            assert ws.receive_json()["token_required"] is True


def test_wrong_tokens_are_throttled_with_one_event(tmp_path: Path) -> None:
    with client_for(tmp_path, token="s3cret", auth_failures_per_min=5) as c:
        for _ in range(5):
            assert c.post("/api/lease", json={}, headers=auth("guess")).status_code == 401
        r = c.post("/api/lease", json={}, headers=auth("s3cret"))
        assert r.status_code == 429 and r.headers["retry-after"] == "60"
        for _ in range(20):
            assert c.post("/api/lease", json={}, headers=auth("guess")).status_code == 429
        [event] = events_of(c, "auth_throttled")
        assert event["client"] == "testclient" and "throttled" in event["message"]
        assert c.post("/api/estop", headers=OP).status_code == 200  # the E-stop stays open


@pytest.mark.parametrize("field", ["token", "tokens"])
@pytest.mark.parametrize("value", ["   ", "\t", " padded "])
def test_blank_tokens_are_refused(field: str, value: str) -> None:
    text = value if field == "token" else f"alice={value}"
    with pytest.raises(ValidationError, match="blank or has surrounding whitespace"):
        if field == "token":
            Settings(token=SecretStr(text))
        else:
            Settings(tokens=SecretStr(text))


def test_malformed_named_tokens_are_refused() -> None:
    for text in ("alice", "al ice=t", "a@b=t", "alice=t,bob=t", "alice=t,alice=u", ","):
        with pytest.raises(ValidationError):
            Settings(tokens=SecretStr(text))
    named = Settings(tokens=SecretStr("alice=t1, bob=t2")).named_tokens
    assert named == {"t1": "alice", "t2": "bob"}
