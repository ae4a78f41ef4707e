"""Protocol routes (issue #20): start a protocol that runs unattended, follow it, pause,
resume, skip or abort it, and its report with the CSV, Parquet and figure exports.

Starting and steering a protocol needs the token and the control lease, like every control
route; reading needs neither.  A protocol is an ordinary list of runs of the runner (each
tagged with the protocol's id, trial and repeat), so the E-stop stops it as it stops any run.
Its progress is also pushed on ``/ws`` (``op: protocol``).  The dashboard starts one from a
file's text (``POST /api/protocols/text``), pasted or picked among the bundled examples
(``GET /api/protocols/examples``).  Downloads are named
``protocol-000003_report.csv`` and so on."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, HTTPException, Query, Response
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from backend.experiments import sweep_report as sweeps
from backend.experiments.manager import (
    ProtocolEnded,
    ProtocolInvalid,
    ProtocolManager,
    ProtocolRefused,
    UnknownProtocol,
)
from backend.experiments.progress import ProtocolProgress, ProtocolRecord
from backend.experiments.spec import (
    AnyProtocol,
    ProtocolFileError,
    ProtocolSpec,
    load_protocol,
    parse_protocol,
    place,
)
from backend.experiments.thread import ProtocolThread
from backend.service.core import Service
from backend.service.deps import CONTROL_STATUSES, ControlDep, ServiceDep
from backend.service.errors import BODY_STATUSES, GUARD_STATUSES, documented
from backend.service.schemas import PathId, QueryOffset, Strict
from backend.settings import REPO_ROOT

router = APIRouter(prefix="/api/protocols", tags=["protocols"],
                   responses=documented(*GUARD_STATUSES))  # fmt: skip
#: A request to the running protocol: the lease, no such protocol, or not running.
STEER = documented(*CONTROL_STATUSES, 404, 409)
READ = documented(404, 422)
#: The bundled protocols, offered in this order on the dashboard.
EXAMPLES = REPO_ROOT / "docs" / "examples"
EXAMPLE_ORDER = {"protocol": 0, "speed": 1, "flow": 2}
#: The longest protocol text taken [characters] (the 100 trials of the largest file fit).
MAX_TEXT_CHARS = 200_000
FILES = {"csv": "text/csv", "parquet": "application/vnd.apache.parquet",
         "svg": "image/svg+xml", "pdf": "application/pdf"}  # fmt: skip


@contextmanager
def _errors() -> Iterator[None]:
    try:
        yield
    except ProtocolInvalid as exc:
        raise HTTPException(422, str(exc)) from exc  # each problem named by its field
    except (ProtocolRefused, ProtocolEnded) as exc:
        raise HTTPException(409, str(exc)) from exc
    except UnknownProtocol as exc:
        raise HTTPException(404, f"no protocol {exc.args[0]}") from exc


def _manager(service: Service) -> ProtocolManager:
    return service.protocols


@router.post("", status_code=201,
             responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 409))  # fmt: skip
def start_protocol(
    body: Annotated[AnyProtocol, Body()], service: ServiceDep, client: ControlDep
) -> ProtocolProgress:
    """Start a protocol: a list of trials (``docs/examples/protocol.toml``), or a built-in
    characterisation, ``kind`` ``speed`` (Fig. 8D, ``docs/examples/speed.toml``) or ``flow``
    (Fig. 8G, ``docs/examples/flow.toml``); it runs unattended until it ends, and the lease's
    expiry does not pause it.  422: invalid, or points outside the frame, or a flow on a rig
    without a pump (each problem named by its field); 409: a protocol, a run or a field test
    is active, or the E-stop is latched."""
    repeats = body.n_repeats if isinstance(body, ProtocolSpec) else body.n_steps
    service.log_control(client, "protocol_start", name=body.name, protocol_kind=body.kind,
                        repeats=repeats)  # fmt: skip
    with _errors():
        return _manager(service).start(body, client)


@router.get("", responses=documented(422))
def list_protocols(
    service: ServiceDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: QueryOffset = 0,
) -> list[ProtocolProgress]:
    """The protocols, newest first, with their progress."""
    return _manager(service).list(limit, offset)


class ProtocolText(Strict):
    """A protocol file's text, as pasted or picked on the dashboard: TOML or JSON."""

    text: str = Field(min_length=1, max_length=MAX_TEXT_CHARS)
    format: Literal["toml", "json"] = "toml"


class ProtocolExample(BaseModel):
    """A protocol bundled with the software (``docs/examples/``): its file, name, kind and
    text, to load on the dashboard."""

    model_config = ConfigDict(extra="forbid")

    file: str
    name: str
    kind: str
    text: str


@router.get("/examples")
def protocol_examples() -> list[ProtocolExample]:
    """The bundled example protocols: a list of trials, the speed characterisation (Fig. 8D)
    and the flow characterisation (Fig. 8G); none when the examples are not installed."""
    out = []
    for path in sorted(EXAMPLES.glob("*.toml"), key=lambda p: EXAMPLE_ORDER.get(p.stem, 99)):
        try:
            spec = load_protocol(path)
        except ProtocolFileError:
            continue  # a broken example is not offered (its test fails)
        out.append(ProtocolExample(file=path.name, name=spec.name, kind=spec.kind,
                                   text=path.read_text(encoding="utf-8")))  # fmt: skip
    return out


@router.post("/text", status_code=201,
             responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 409))  # fmt: skip
def start_protocol_text(
    body: ProtocolText, service: ServiceDep, client: ControlDep
) -> ProtocolProgress:
    """Start a protocol from its file's text (the dashboard's Protocol panel), as ``POST
    /api/protocols`` does.  422: not valid TOML or JSON (the reason, with its line), or each
    invalid field as pydantic's issue at ``body.text.<field>``, or the rig's problems."""
    try:
        spec = parse_protocol(body.text, body.format)
    except ProtocolFileError as exc:
        raise HTTPException(422, str(exc)) from exc
    except ValidationError as exc:
        issues = [{**e, "loc": ("body", "text", *place(e["loc"]))}
                  for e in exc.errors(include_url=False, include_context=False)]  # fmt: skip
        raise RequestValidationError(issues) from exc
    return start_protocol(spec, service, client)


@router.get("/{protocol_id}", responses=READ)
def get_protocol(protocol_id: PathId, service: ServiceDep) -> ProtocolRecord:
    """A protocol's spec and progress: trial k of n, repeat, ETA [s], every attempt."""
    with _errors():
        return _manager(service).get(protocol_id)


def _steer(service: Service, protocol_id: int, client: str, action: str) -> ProtocolThread:
    service.log_control(client, f"protocol_{action}", protocol=protocol_id)
    with _errors():
        return _manager(service).running(protocol_id)


@router.post("/{protocol_id}/pause", responses=STEER)
def pause_protocol(
    protocol_id: PathId, service: ServiceDep, client: ControlDep
) -> ProtocolProgress:
    """Pause: the run under way pauses (coils at zero), or the next does not start."""
    run = _steer(service, protocol_id, client, "pause")
    run.pause()
    return run.progress


@router.post("/{protocol_id}/resume", responses=STEER)
def resume_protocol(
    protocol_id: PathId, service: ServiceDep, client: ControlDep
) -> ProtocolProgress:
    run = _steer(service, protocol_id, client, "resume")
    run.resume()
    return run.progress


@router.post("/{protocol_id}/skip", responses=STEER)
def skip_protocol(protocol_id: PathId, service: ServiceDep, client: ControlDep) -> ProtocolProgress:
    """Skip the repeat under way (its run ends ``abort``; filed ``skipped``), or the next one
    while resting or paused between repeats."""
    run = _steer(service, protocol_id, client, "skip")
    run.skip(client)
    return run.progress


@router.post("/{protocol_id}/abort", responses=STEER)
def abort_protocol(
    protocol_id: PathId, service: ServiceDep, client: ControlDep
) -> ProtocolProgress:
    """Abort: the run under way ends ``abort: protocol N aborted: by …`` (coils at zero)
    and no other starts."""
    run = _steer(service, protocol_id, client, "abort")
    run.abort(f"by {client}")
    return run.progress


@router.get("/{protocol_id}/report", responses=READ)
def protocol_report(protocol_id: PathId, service: ServiceDep) -> sweeps.AnyReport:
    """A list of trials: per-attempt rows, each trial's success rate with its 95 % Wilson
    interval, the time to target [s] and the path against the plan.  A characterisation: its
    points as rows and the fitted parameters with their standard errors."""
    with _errors():
        return sweeps.report_of(_manager(service).get(protocol_id))


def _download(protocol_id: int, service: Service, suffix: str, body: bytes) -> Response:
    name = f"protocol-{protocol_id:06d}_{suffix}"
    headers = {"Content-Disposition": f'attachment; filename="{name}"'}
    return Response(body, media_type=FILES[suffix.rsplit(".", 1)[1]], headers=headers)


def _file_docs(kind: str) -> dict[int | str, dict[str, Any]]:
    binary = {"schema": {"type": "string", "format": "binary"}}
    return {200: {"description": kind, "content": {FILES[kind]: binary}}, **READ}


@router.get("/{protocol_id}/report.csv", response_class=Response, responses=_file_docs("csv"))
def protocol_csv(protocol_id: PathId, service: ServiceDep) -> Response:
    """The report's rows as CSV: one per attempt (:data:`backend.experiments.report.COLUMNS`),
    or a characterisation's points (:func:`backend.experiments.sweep_report.columns`)."""
    report = protocol_report(protocol_id, service)
    return _download(protocol_id, service, "report.csv", sweeps.to_csv(report).encode())


@router.get("/{protocol_id}/report.parquet", response_class=Response,
            responses=_file_docs("parquet"))  # fmt: skip
def protocol_parquet(protocol_id: PathId, service: ServiceDep) -> Response:
    report = protocol_report(protocol_id, service)
    return _download(protocol_id, service, "report.parquet", sweeps.to_parquet(report))


@router.get("/{protocol_id}/figure.{fmt}", response_class=Response,
            responses={**_file_docs("svg"), 200: {"description": "the figure", "content": {
                FILES["svg"]: {"schema": {"type": "string", "format": "binary"}},
                FILES["pdf"]: {"schema": {"type": "string", "format": "binary"}}}}})  # fmt: skip
def protocol_figure(
    protocol_id: PathId, fmt: Literal["svg", "pdf"], service: ServiceDep
) -> Response:
    """The report's figure for a paper: success rates with their intervals and times to
    target, or a characterisation's points with its fitted model (Fig. 8D, 8G)."""
    with _errors():
        record = _manager(service).get(protocol_id)
    report = sweeps.report_of(record)
    body = sweeps.figure(report, record.result, fmt)
    return _download(protocol_id, service, f"figure.{fmt}", body)
