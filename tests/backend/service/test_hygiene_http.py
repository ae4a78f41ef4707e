"""REST hygiene: non-finite floats, oversized integers and lone surrogates get a 422 with a
JSON body (never a 500), ``Origin: null`` is refused, and the static mount serves only the
dashboard's own files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.backend.service.support import OP, client_for, service

BIG = 2**63
NON_FINITE = ["NaN", "Infinity", "-Infinity", "1e309"]
FLOAT_BODIES = [
    ("post", "/api/robot", '{{"x": {v}, "y": 10}}'),
    ("post", "/api/targets", '{{"x": 10, "y": {v}}}'),
    ("post", "/api/waypoints", '{{"x": {v}, "y": 10}}'),
    ("put", "/api/targets", '{{"points": [[{v}, 1]]}}'),
    ("put", "/api/waypoints", '{{"points": [[1, {v}]]}}'),
    ("put", "/api/obstacles/0/inflation", '{{"delta": {v}}}'),
    *(
        ("put", "/api/params", f'{{{{"{name}": {{v}}}}}}')
        for name in ("alpha", "robot_radius", "arrival_radius", "frequency", "amplitude")
    ),
]


def json_422(r: object) -> dict[str, object]:
    assert r.status_code == 422, (r.status_code, r.text)  # type: ignore[attr-defined]
    body: dict[str, object] = json.loads(r.content)  # type: ignore[attr-defined]
    return body


@pytest.mark.parametrize("value", NON_FINITE)
def test_every_float_field_refuses_non_finite_numbers(tmp_path: Path, value: str) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        for method, url, template in FLOAT_BODIES:
            body = template.format(v=value)
            r = c.request(
                method, url, content=body, headers=OP | {"content-type": "application/json"}
            )
            assert "finite" in json.dumps(json_422(r)), (url, body)
        assert c.get("/api/state").status_code == 200


def test_integers_are_bounded(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        cases = [
            ("get", f"/api/events?after_id={BIG}", None),
            ("get", f"/api/runs?offset={BIG}", None),
            ("get", f"/api/runs/{BIG}", None),
            ("get", f"/api/runs/{BIG}/events", None),
            ("delete", f"/api/targets/{BIG}", None),
            ("delete", f"/api/waypoints/{BIG * 4}", None),
            ("put", f"/api/obstacles/{BIG}/inflation", {"delta": 1}),
            ("post", "/api/targets", {"x": 1, "y": 1, "index": BIG}),
            ("put", "/api/targets/order", {"order": [BIG]}),
        ]
        for method, url, body in cases:
            json_422(c.request(method, url, json=body, headers=OP))


def test_a_lone_surrogate_is_a_422_with_a_json_body(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        body = b'{"note": "\\ud800 bad"}'
        r = c.post("/api/runs", content=body, headers=OP | {"content-type": "application/json"})
        assert "surrogate" in json.dumps(json_422(r))
        ctype = OP | {"content-type": "application/json"}
        r = c.put("/api/params", content=b'{"alpha": 1, "\\udfff": 2}', headers=ctype)
        json_422(r)


def test_origin_null_is_refused_on_state_changing_requests(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        r = c.post("/api/lease", json={}, headers=OP | {"Origin": "null"})
        assert r.status_code == 403 and "cross-origin" in r.json()["detail"]
        assert service(c).lease.state.holder is None
        r = c.post("/api/lease", json={}, headers=OP | {"Origin": "http://testserver.evil"})
        assert r.status_code == 403


def test_the_static_mount_serves_only_the_dashboard(tmp_path: Path) -> None:
    front = tmp_path / "frontend"
    for rel, text in {
        "index.html": "<h1>dash</h1>",
        "js/main.js": "export {};",
        "css/app.css": "body{}",
        "vendor/uPlot.min.css": "x{}",
        "package.json": "{}",
        "build.sh": "#!/bin/sh",
        "README.md": "# notes",
        "node_modules/uplot/package.json": "{}",
    }.items():
        (front / rel).parent.mkdir(parents=True, exist_ok=True)
        (front / rel).write_text(text)
    with client_for(tmp_path) as c:
        assert c.get("/").text == "<h1>dash</h1>"
        assert c.get("/index.html").text == "<h1>dash</h1>"
        for ok in ("/js/main.js", "/css/app.css", "/vendor/uPlot.min.css"):
            assert c.get(ok).status_code == 200, ok
        for hidden in (
            "/package.json",
            "/build.sh",
            "/README.md",
            "/node_modules/uplot/package.json",
            "/js/../package.json",
            "/js/%2e%2e/package.json",
        ):
            assert c.get(hidden).status_code == 404, hidden
