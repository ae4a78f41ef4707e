"""``/openapi.json`` documents every answer of every operation: each status has a typed body
(a model with named fields, or a file's media type), and the statuses that the guards and
dependencies answer (Host 400, token 401/429, lease or cross-site 403, body 413, input 422) are
listed wherever they apply."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient
from pydantic import BaseModel, TypeAdapter

import backend.service as service_package
from backend.service import create_app
from backend.service.deps import client_identity, require_control, require_token
from backend.service.protocol import State
from backend.service.responses import StateOut
from backend.settings import Settings

Spec = dict[str, Any]
METHODS = ("get", "put", "post", "delete", "patch")


APP = create_app(Settings(data_dir=Path("unused"), frontend_dir=Path("unused")))


@pytest.fixture(scope="module")
def spec() -> Spec:
    body: Spec = TestClient(APP).get("/openapi.json").json()  # no lifespan: nothing is built
    return body


def operations(spec: Spec) -> Iterator[tuple[str, Spec]]:
    for path, item in spec["paths"].items():
        for method in METHODS:
            if method in item:
                yield f"{method.upper()} {path}", item[method]


def resolve(spec: Spec, schema: Spec) -> Spec:
    while "$ref" in schema:
        schema = spec["components"]["schemas"][schema["$ref"].rsplit("/", 1)[-1]]
    return schema


def untyped(spec: Spec, schema: Spec) -> bool:
    """An empty schema, a free-form object (no named fields), or a list or union of those."""
    schema = resolve(spec, schema)
    if not schema:
        return True
    if "anyOf" in schema or "oneOf" in schema:
        return any(untyped(spec, s) for s in schema.get("anyOf") or schema["oneOf"])
    if schema.get("type") == "array":
        return untyped(spec, schema.get("items", {}))
    return schema.get("type") == "object" and not schema.get("properties")


def body_problems(spec: Spec, status: str, answer: Spec) -> list[str]:
    content: Spec = answer.get("content") or {}
    if not content:
        return [f"{status}: no body documented"]
    problems = []
    for media, entry in content.items():
        schema = entry.get("schema")
        if schema is None:
            problems.append(f"{status} {media}: no schema")
        elif media == "application/json" and untyped(spec, schema):
            problems.append(f"{status} {media}: untyped body {schema}")
        elif media != "application/json" and schema.get("type") != "string":
            problems.append(f"{status} {media}: a file body is a string, not {schema}")
    return problems


def test_every_status_of_every_operation_has_a_typed_body(spec: Spec) -> None:
    problems = {
        name: found
        for name, op in operations(spec)
        if (
            found := [
                p
                for status, answer in op["responses"].items()
                for p in body_problems(spec, status, answer)
            ]
        )
    }
    assert not problems, problems
    assert len(list(operations(spec))) > 30  # the walk saw the whole API


#: What each dependency may answer (backend/service/deps.py).
DEPENDENCY_STATUSES: dict[Callable[..., Any], set[str]] = {
    client_identity: {"422"},  # a malformed X-Client-Id
    require_token: {"401", "429"},  # no or wrong token; too many wrong ones
    require_control: {"403"},  # no lease
}


def calls(dependant: Dependant) -> Iterator[Callable[..., Any] | None]:
    yield dependant.call
    for dep in dependant.dependencies:
        yield from calls(dep)


def expected_statuses(route: APIRoute, method: str) -> set[str]:
    """What the guards and dependencies may answer, read off the route's own inputs."""
    dependant = route.dependant
    expected = {"400"}  # the Host guard answers every request
    if dependant.body_params:
        expected |= {"413", "422"}  # too large; invalid
    if dependant.path_params or dependant.query_params or dependant.header_params:
        expected.add("422")
    if method != "GET":
        expected.add("403")  # a cross-site request is refused
    for call in calls(dependant):
        expected |= DEPENDENCY_STATUSES.get(call, set()) if call else set()
    return expected


def rest_routes() -> Iterator[APIRoute]:
    """The routes of every ``backend/service/routes_*.py`` router."""
    for info in pkgutil.iter_modules(service_package.__path__):
        if info.name.startswith("routes_"):
            router = importlib.import_module(f"backend.service.{info.name}").router
            yield from (r for r in router.routes if isinstance(r, APIRoute))


def test_the_guards_statuses_are_documented_wherever_they_apply(spec: Spec) -> None:
    routes = [r for r in rest_routes() if r.include_in_schema]
    missing = {}
    for route in routes:
        (method,) = route.methods or {"?"}
        documented = set(spec["paths"][route.path_format][method.lower()]["responses"])
        if gap := expected_statuses(route, method) - documented:
            missing[f"{method} {route.path_format}"] = sorted(gap)
    assert not missing, missing
    assert len(routes) == len(list(operations(spec)))


def test_every_error_answers_with_a_detail(spec: Spec) -> None:
    for name, op in operations(spec):
        for status, answer in op["responses"].items():
            if int(status) >= 400:
                schema = resolve(spec, answer["content"]["application/json"]["schema"])
                assert schema["required"] == ["detail"], (name, status)


def test_every_operation_has_a_success_answer(spec: Spec) -> None:
    for name, op in operations(spec):
        assert any(s.startswith("2") for s in op["responses"]), name


def shape(model: type[BaseModel], name: str) -> Spec:
    """The JSON Schema of one field, references inlined, titles and descriptions dropped."""
    annotation = model.model_fields[name].annotation
    assert annotation is not None
    schema = TypeAdapter(annotation).json_schema()
    defs = schema.pop("$defs", {})

    def plain(node: Any) -> Any:
        if isinstance(node, dict):
            if "$ref" in node:
                return plain(defs[node["$ref"].rsplit("/", 1)[-1]])
            return {k: plain(v) for k, v in node.items() if k not in ("title", "description")}
        if isinstance(node, list):
            return [plain(v) for v in node]
        return node

    shaped: Spec = plain(schema)
    return shaped


def test_rest_state_has_the_fields_of_the_ws_state_message() -> None:
    """``GET /api/state`` is the ``op: state`` message (less the envelope) plus lease, the
    operator state's save health, you, rig and scale: a field added to one and not the
    other, or typed apart, fails here."""
    ws = [k for k in State.model_fields if k not in ("op", "t")]
    assert {k: shape(StateOut, k) for k in ws if k in StateOut.model_fields} == {
        k: shape(State, k) for k in ws
    }
    extra = {"lease", "operator_state_saved", "operator_state_error", "you", "rig"}
    assert set(StateOut.model_fields) - set(ws) == extra
