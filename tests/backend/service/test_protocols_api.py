"""``/api/protocols`` through TestClient on the sim test rig: a protocol of 3 trials × 5
repeats runs unattended (issue #20's "done when"), its runs are tagged, its report exports,
and bad protocols get their status and reason."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
from fastapi.testclient import TestClient

from backend.messages import EventKind
from tests.backend.fakes import START
from tests.backend.service.support import OP, client_for, poll, service

#: Three short trials of five repeats: out and back, right, then down (the sim test world's
#: robot starts at START; each repeat ends where the next one starts).  A repeat that a
#: loaded machine fails (a camera timeout) is retried.
RETRY = {"on_failure": "retry", "retries": 2}
PROTOCOL: dict[str, Any] = {
    "name": "three by five",
    "trials": [
        {"name": "out and back", "robot": {"rule": "nearest", "at": START},
         "targets": [[110, 60], START], "repeats": 5, "stop": {"time_limit_s": 30}, **RETRY},
        {"name": "right", "targets": [[100, 100], START], "repeats": 5, "rest_s": 0.05, **RETRY},
        {"name": "down", "targets": [[60, 110], START], "repeats": 5, **RETRY},
    ],
}  # fmt: skip


def lease(c: TestClient) -> None:
    assert c.post("/api/lease", json={}, headers=OP).status_code == 200


def ended(c: TestClient, protocol_id: int, timeout: float = 100.0) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        body: dict[str, Any] = c.get(f"/api/protocols/{protocol_id}").json()
        return body if body["progress"]["state"] in ("completed", "stopped", "aborted") else None

    result: dict[str, Any] = poll(done, timeout)
    return result


def test_three_trials_of_five_repeats_run_unattended_through_rest(tmp_path: Path) -> None:
    with client_for(tmp_path, lease_ttl_s=3.0) as c:  # the lease lapses: it runs on
        lease(c)
        r = c.post("/api/protocols", json=PROTOCOL, headers=OP)
        assert r.status_code == 201, r.text
        pid = r.json()["id"]
        assert (r.json()["n_trials"], r.json()["n_repeats"]) == (3, 15)
        body = ended(c, pid)
        progress = body["progress"]
        assert progress["state"] == "completed", progress["reason"]
        assert progress["done"] == 15 and progress["eta_s"] is None
        attempts = progress["attempts"]
        last = {(a["trial"], a["repeat"]): a for a in attempts}
        assert list(last) == [(k, r) for k in range(3) for r in range(5)]
        assert all(a["outcome"] == "success" for a in last.values()), attempts
        runs = {run["id"]: run for run in c.get("/api/runs?limit=100").json()}
        for a in attempts:  # each attempt is a run of the store, tagged with its trial
            run = runs[a["run_id"]]
            tag = (run["protocol_id"], run["protocol_trial"], run["protocol_repeat"])
            assert tag == (pid, a["trial"], a["repeat"])
            assert run["status"] == ("success" if a["outcome"] == "success" else "fail")
        # two legs of 40-50 px, each ends γ = 20 px early
        assert all(a["path_px"] > 30 for a in last.values())
        svc = service(c)
        assert not svc.runner.status.coils_active and svc.runner.status.run_id is None
        kinds = [e.kind for e in svc.store.events()]
        assert EventKind.LEASE_EXPIRED in kinds and EventKind.RUN_PAUSED not in kinds
        assert kinds.count(EventKind.PROTOCOL_ENDED) == 1
        report = c.get(f"/api/protocols/{pid}/report").json()
        assert report["overall"]["successes"] == report["overall"]["n"] == 15
        assert 0.78 < report["overall"]["ci_low"] < 0.8 and report["overall"]["ci_high"] == 1.0
        assert [t["n"] for t in report["trials"]] == [5, 5, 5]
        exports(c, pid, [a["trial"] for a in attempts])
        listed = c.get("/api/protocols").json()
        assert [(p["id"], p["state"]) for p in listed] == [(pid, "completed")]


def exports(c: TestClient, pid: int, trials: list[int]) -> None:
    """The report's files: one row per attempt (``trials``: each attempt's trial)."""
    r = c.get(f"/api/protocols/{pid}/report.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert f"protocol-{pid:06d}_report.csv" in r.headers["content-disposition"]
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert len(rows) == len(trials) and sum(row["counted"] == "True" for row in rows) == 15
    r = c.get(f"/api/protocols/{pid}/report.parquet")
    table = pq.read_table(io.BytesIO(r.content))
    assert table.column("trial").to_pylist() == trials
    assert sum(table.column("counted").to_pylist()) == 15
    svg = c.get(f"/api/protocols/{pid}/figure.svg")
    assert svg.headers["content-type"] == "image/svg+xml" and b"<svg" in svg.content
    pdf = c.get(f"/api/protocols/{pid}/figure.pdf")
    assert pdf.content.startswith(b"%PDF")
    assert c.get(f"/api/protocols/{pid}/figure.png").status_code == 422


def test_bad_protocols_get_a_clear_4xx(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/protocols", json=PROTOCOL, headers=OP).status_code == 403  # lease
        lease(c)
        bad = {**PROTOCOL, "trials": [{**PROTOCOL["trials"][0], "repeats": 0}]}
        r = c.post("/api/protocols", json=bad, headers=OP)
        assert r.status_code == 422
        # the kind it was validated as comes first (no `kind`: a list of trials)
        assert r.json()["detail"][0]["loc"] == ["body", "trials", "trials", 0, "repeats"]
        typo = {**PROTOCOL, "trials": [{**PROTOCOL["trials"][0], "repeat": 3}]}
        assert c.post("/api/protocols", json=typo, headers=OP).status_code == 422
        outside = {**PROTOCOL, "trials": [{"targets": [[5000, 10]]}]}
        r = c.post("/api/protocols", json=outside, headers=OP)
        assert r.status_code == 422
        assert (
            r.json()["detail"] == "trials[0].targets[0]: (5000, 10) is outside the 400×300 px frame"
        )
        flow = {**PROTOCOL, "trials": [{**PROTOCOL["trials"][0], "flow_ul_min": 5.0}]}
        r = c.post("/api/protocols", json=flow, headers=OP)
        assert r.status_code == 422
        assert r.json()["detail"] == "flow_ul_min is set, but this rig has no pump"
        assert c.get("/api/protocols/99").status_code == 404
        assert c.post("/api/protocols/99/abort", headers=OP).status_code == 404
        slow = {"name": "slow", "trials": [{"robot": {"rule": "nearest", "at": START},
                                           "targets": [[300, 220]], "repeats": 3}]}  # fmt: skip
        pid = c.post("/api/protocols", json=slow, headers=OP).json()["id"]
        r = c.post("/api/protocols", json=PROTOCOL, headers=OP)
        assert r.status_code == 409 and f"protocol {pid} is running" in r.json()["detail"]
        r = c.post(f"/api/protocols/{pid}/abort", headers=OP)
        assert r.status_code == 200
        assert ended(c, pid)["progress"]["state"] == "aborted"
        r = c.post(f"/api/protocols/{pid}/skip", headers=OP)
        assert r.status_code == 409 and "has ended" in r.json()["detail"]


def test_the_estop_through_rest_aborts_the_protocol_and_marks_its_run(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        lease(c)
        long = {"name": "long", "trials": [{"robot": {"rule": "nearest", "at": START},
                                           "targets": [[300, 220]], "repeats": 5}]}  # fmt: skip
        pid = c.post("/api/protocols", json=long, headers=OP).json()["id"]
        poll(lambda: service(c).runner.status.coils_active)  # the first repeat drives
        assert c.post("/api/estop", headers={"X-Client-Id": "viewer"}).status_code == 200
        progress = ended(c, pid)["progress"]
        assert (progress["state"], progress["reason"]) == ("aborted", "E-stop")
        (attempt,) = progress["attempts"]
        assert attempt["outcome"] == "aborted"
        run = c.get(f"/api/runs/{attempt['run_id']}").json()
        assert (run["status"], run["reason"], run["protocol_id"]) == ("abort", "E-stop", pid)
        state = c.get("/api/state").json()
        assert state["estop"] and not state["coils_active"] and state["run_id"] is None
        assert len(service(c).store.protocol_runs(pid)) == 1  # nothing started after it


def test_a_protocol_starts_from_its_file_s_text_and_the_examples_are_served(
    tmp_path: Path,
) -> None:
    with client_for(tmp_path) as c:
        examples = c.get("/api/protocols/examples").json()
        assert [(e["file"], e["kind"]) for e in examples] == [
            ("protocol.toml", "trials"), ("speed.toml", "speed"), ("flow.toml", "flow"),
        ]  # fmt: skip
        assert examples[1]["text"].startswith("# A built-in characterisation")
        text = {"text": examples[0]["text"]}
        assert c.post("/api/protocols/text", json=text, headers=OP).status_code == 403  # lease
        lease(c)
        r = c.post("/api/protocols/text", json=text, headers=OP)  # the dense field's points
        assert r.status_code == 422 and "outside the 400×300 px frame" in r.json()["detail"]
        r = c.post("/api/protocols/text", json={"text": 'name = "x"\ntrials = ['}, headers=OP)
        assert r.status_code == 422 and r.json()["detail"].startswith("not valid toml: ")
        bad = 'name = "x"\n[[trials]]\ntargets = [[10, 10]]\nrepeats = 0\n'
        r = c.post("/api/protocols/text", json={"text": bad}, headers=OP)
        assert r.status_code == 422
        (issue,) = r.json()["detail"]
        assert issue["loc"] == ["body", "text", "trials", 0, "repeats"]  # without the kind
        assert issue["msg"] == "Input should be greater than or equal to 1"
        r = c.post("/api/protocols/text", json={"text": "{}", "format": "json"}, headers=OP)
        assert r.status_code == 422 and {"name", "trials"} <= {
            i["loc"][-1] for i in r.json()["detail"]
        }
        good = {"name": "from text", "trials": [{"robot": {"rule": "nearest", "at": START},
                                                 "targets": [[300, 220]]}]}  # fmt: skip
        r = c.post("/api/protocols/text", json={"text": json.dumps(good), "format": "json"},
                   headers=OP)  # fmt: skip
        assert r.status_code == 201, r.text
        pid = r.json()["id"]
        assert c.post(f"/api/protocols/{pid}/abort", headers=OP).status_code == 200
        assert ended(c, pid)["progress"]["name"] == "from text"
