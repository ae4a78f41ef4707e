"""schemathesis against every documented operation on the sim rig, for a bounded number of
examples, each sent by the operator (token and lease), a viewer (no token) or an intruder
(token, no lease): no request answers 500, and every answer is one the schema documents (its
status, its media type, its body's schema).  Then call sequences by the operator: the state
machine schemathesis infers from the response models (a run id from ``POST /api/runs`` feeds
``GET /api/runs/{run_id}``, …), under the same checks."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import SecretStr
from requests.structures import CaseInsensitiveDict
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from schemathesis.specs.openapi.schemas import OpenApiSchema

from backend.service import create_app
from backend.settings import Settings
from tests.backend.fakes import GOAL, START, make_rig
from tests.backend.service.support import auth

TOKEN = "s3cret-token"
HEADERS = auth(TOKEN, "fuzz")
#: Who sends a case: the lease holder, a viewer with no token, a token holder without the lease.
ROLES = {
    "operator": HEADERS,
    "viewer": {"X-Client-Id": "viewer"},
    "intruder": auth(TOKEN, "intruder"),
}
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
]
#: The suite profile (derandomized, no deadline), fewer examples: the fuzz stays bounded.
FUZZ = settings(max_examples=8, suppress_health_check=list(HealthCheck), database=None)


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    tmp: Path = tmp_path_factory.mktemp("fuzz")
    # a long TTL: the fuzzer's own pace must not expire the lease between examples; and no
    # throttling, or the viewers' missing tokens would soon answer everyone 429
    config = Settings(
        data_dir=tmp,
        frontend_dir=tmp / "none",
        token=SecretStr(TOKEN),
        lease_ttl_s=3600,
        auth_failures_per_min=1e9,
    )
    with TestClient(create_app(config, make_rig(config))) as c:
        yield c


def without_tuples(node: Any) -> Any:
    """The schema with each homogeneous tuple (``prefixItems: [A, A]``, 2020-12) spelled as
    ``items: A`` with its fixed length: the same arrays.  schemathesis 4.32 rewrites a response
    schema's ``prefixItems`` into draft-4 ``items: [A, A]``, then refuses that under its
    OpenAPI 3.1 (2020-12) validator (cf. schemathesis/schemathesis#3842)."""
    if isinstance(node, list):
        return [without_tuples(v) for v in node]
    if not isinstance(node, dict):
        return node
    out = {k: without_tuples(v) for k, v in node.items() if k != "prefixItems"}
    if "prefixItems" in node:
        first, *rest = node["prefixItems"]
        assert "items" not in node and all(r == first for r in rest), node  # homogeneous only
        assert node["minItems"] == node["maxItems"] == len(rest) + 1, node
        out["items"] = without_tuples(first)
    return out


@pytest.fixture(scope="module")
def schema(client: TestClient) -> OpenApiSchema:
    loaded = schemathesis.openapi.from_dict(without_tuples(client.get("/openapi.json").json()))
    assert isinstance(loaded, OpenApiSchema)
    return loaded


def send_lease(client: TestClient) -> None:
    """The operator holds the lease (the fuzzer may have released it, or an intruder taken it
    over)."""
    if client.get("/api/lease").json()["holder"] != "fuzz@testclient":
        taken = client.post("/api/lease", json={"takeover": True}, headers=HEADERS)
        assert taken.status_code == 200, taken.text


def send(
    client: TestClient, case: schemathesis.Case[Any], role: str = "operator"
) -> schemathesis.Response:
    """``case`` sent by ``role``, while the operator holds the lease."""
    send_lease(client)
    case.headers = CaseInsensitiveDict({**dict(case.headers or {}), **ROLES[role]})
    if role == "viewer":
        case.headers.pop("Authorization", None)  # a viewer's generated header stays out too
    kwargs = case.as_transport_kwargs(base_url="http://testserver")
    kwargs.pop("cookies", None)  # the API uses none
    if isinstance(kwargs.get("data"), bytes | str):  # a raw body is httpx's ``content``
        kwargs["content"] = kwargs.pop("data")
    return schemathesis.Response.from_any(client.request(**kwargs))


def test_every_operation_answers_as_documented(client: TestClient, schema: OpenApiSchema) -> None:
    operations = [result.ok() for result in schema.get_all_operations()]  # type: ignore[union-attr]  # an Err would raise here, which is the failure we want
    assert len(operations) > 30
    for operation in operations:

        def check(case: schemathesis.Case[Any], role: str) -> None:
            case.validate_response(send(client, case, role), checks=CHECKS)

        FUZZ(given(operation.as_strategy(), st.sampled_from(sorted(ROLES)))(check))()


def ready(client: TestClient) -> None:
    """Let a run start: the operator's lease, no E-stop, no active run, a robot selected and a
    target set (a step before may have changed any of them); looping over the targets, so a
    run ends only when a step ends it, never at a moment of the loop's choosing."""
    send_lease(client)
    state = client.get("/api/state").json()
    if state["estop"]:
        client.post("/api/estop/clear", headers=HEADERS)
    if state["run_id"] is not None:
        client.post("/api/runs/current/stop", headers=HEADERS)
    if state["robot"] is None:
        client.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=HEADERS)
    client.put("/api/targets", json={"points": [GOAL, START]}, headers=HEADERS)
    client.put("/api/params", json={"loop_targets": True}, headers=HEADERS)


def test_call_sequences_answer_as_documented(client: TestClient, schema: OpenApiSchema) -> None:
    # What a run has recorded so far (frames, video, CSV) depends on the loop's timing, and
    # a sequence must replay alike: those reads are fuzzed above, not chained here.  Nor is
    # the bench console's routes (manual drive, field tests, camera, clips, snapshots): their
    # links took the draws the sequences need to start an auto run, and manual commands need
    # a manual run; nor protocols, which start runs of their own (the stateless fuzz above
    # covers them all).
    excluded = (
        r"/(frames|video|telemetry\.csv)|^/api/(manual|field|camera|clips|snapshots|protocols)"
    )
    workflow = schema.exclude(path_regex=excluded).as_state_machine()
    linked = [name for name in dir(workflow) if name.startswith("POST_api_runs___201_")]
    assert linked, "no link from a started run's id: the response models name no ids"
    answers: list[tuple[str, int]] = []

    class Sequences(workflow):  # type: ignore[misc, valid-type]  # a class built at run time
        def setup(self) -> None:
            ready(client)

        def call(self, case: schemathesis.Case[Any], **kwargs: Any) -> schemathesis.Response:
            response = send(client, case)
            answers.append((f"{case.method} {case.operation.path}", response.status_code))
            return response

        def validate_response(
            self, response: schemathesis.Response, case: schemathesis.Case[Any], **kwargs: Any
        ) -> None:
            case.validate_response(response, checks=CHECKS)

    Sequences.run(settings=settings(FUZZ, max_examples=8, stateful_step_count=6))
    started = answers.count(("POST /api/runs", 201))
    found = [a for a in answers if "{run_id}" in a[0] and a[1] in (200, 409)]
    assert started and found, answers  # sequences got past "select the robot first", to a run
