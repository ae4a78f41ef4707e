"""schemathesis against every documented operation, with the token and the lease, on the sim
rig, for a bounded number of examples: no request may answer 500 and every body is JSON."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from pydantic import SecretStr
from requests.structures import CaseInsensitiveDict

from backend.service import create_app
from backend.settings import Settings
from tests.backend.fakes import make_rig
from tests.backend.service.support import auth

TOKEN = "s3cret-token"
HEADERS = auth(TOKEN, "fuzz")


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    tmp: Path = tmp_path_factory.mktemp("fuzz")
    # a long TTL: the fuzzer's own pace must not expire the lease between examples
    config = Settings(
        data_dir=tmp, frontend_dir=tmp / "none", token=SecretStr(TOKEN), lease_ttl_s=3600
    )
    with TestClient(create_app(config, make_rig(config))) as c:
        yield c


def call(client: TestClient, case: schemathesis.Case[Any]) -> None:
    if client.get("/api/lease").json()["holder"] != "fuzz":  # the fuzzer may release it
        client.post("/api/lease", json={"takeover": True}, headers=HEADERS)
    case.headers = CaseInsensitiveDict({**dict(case.headers or {}), **HEADERS})
    kwargs = case.as_transport_kwargs(base_url="http://testserver")
    kwargs.pop("cookies", None)  # the API uses none
    response = client.request(**kwargs)
    assert response.status_code < 500, (case.as_curl_command(), response.text)
    if response.status_code >= 400:
        response.json()  # every 4xx body is JSON


def test_no_input_gives_a_500(client: TestClient) -> None:
    schema = schemathesis.openapi.from_dict(client.get("/openapi.json").json())
    fuzz = settings(
        max_examples=12,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        derandomize=True,
        database=None,
    )
    operations = [result.ok() for result in schema.get_all_operations()]  # type: ignore[union-attr]  # an Err would raise here, which is the failure we want
    assert len(operations) > 20
    for operation in operations:
        fuzz(given(operation.as_strategy())(lambda case: call(client, case)))()
