"""Operator REST routes: state, lease, robot, targets, waypoints, inflation, params, E-stop."""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query

from backend.loop.contract import InvalidEdit
from backend.loop.status import Point
from backend.messages import Event, EventKind, Severity
from backend.service.core import Service
from backend.service.deps import (
    AUTHED_STATUSES,
    CLIENT_STATUSES,
    CONTROL_STATUSES,
    AuthedDep,
    ClientDep,
    ControlDep,
    ServiceDep,
)
from backend.service.errors import (
    ACTION_STATUSES,
    BODY_STATUSES,
    GUARD_STATUSES,
    WRITE_STATUSES,
    documented,
    http_errors,
)
from backend.service.lease import LeaseHeld
from backend.service.protocol import protocol_schema
from backend.service.responses import (
    EstopOut,
    InflationOut,
    LeaseHolder,
    LeaseOut,
    ParamsOut,
    ProtocolSchema,
    RobotOut,
    StateOut,
    TargetsOut,
    WaypointsOut,
)
from backend.service.schemas import (
    InflationIn,
    LeaseIn,
    OrderIn,
    ParamsIn,
    PathId,
    PointAdd,
    PointIn,
    PointsIn,
    QueryOffset,
)

log = logging.getLogger(__name__)
router = APIRouter(prefix="/api", tags=["control"], responses=documented(*GUARD_STATUSES))
#: A runner action that changes something: its body, the token and lease, and the loop's answer.
EDIT = documented(*BODY_STATUSES, *CONTROL_STATUSES, *ACTION_STATUSES)


def check_in_frame(service: Service, x: float, y: float) -> None:
    width, height = service.runner.status.frame_size or service.rig.frame_size
    if not (0 <= x < width and 0 <= y < height):
        raise HTTPException(422, f"({x:g}, {y:g}) is outside the {width}×{height} px frame")


@router.get("/protocol.schema.json")
def ws_protocol_schema() -> ProtocolSchema:
    """The JSON Schema of every message the server sends on ``/ws`` (docs/protocol.md)."""
    return ProtocolSchema.model_validate(protocol_schema())


@router.get("/state", responses=documented(*CLIENT_STATUSES))
def get_state(service: ServiceDep, client: ClientDep) -> StateOut:
    """The runner's status, the lease, whether the operator's state is saved (it survives a
    restart; the lease does not), who you are, the rig and its scale [µm/px]."""
    return StateOut.model_validate(
        {
            **service.runner.status.to_dict(),
            "lease": _holder(service),
            "operator_state_saved": service.saver.ok,
            "operator_state_error": service.saver.error,
            "you": client,
            "rig": service.rig.info,
            "um_per_px": service.um_per_px,
        }
    )


@router.get("/events", responses=documented(422))
def recent_events(
    service: ServiceDep,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 200,
    after_id: QueryOffset = 0,
) -> list[Event]:
    """The event log across runs (newest ``limit``, oldest first); poll with ``after_id``."""
    return service.store.recent_events(limit, after_id)


def _holder(service: Service) -> LeaseHolder:
    lease = service.lease.state
    return LeaseHolder(
        holder=lease.holder, since=lease.since, previous=lease.previous, reason=lease.reason
    )


@router.get("/lease")
def get_lease(service: ServiceDep) -> LeaseOut:
    """The holder, since when [epoch s], whom a takeover displaced and why, and how long a
    silent holder keeps it [s]."""
    return LeaseOut(
        **_holder(service).model_dump(),
        ttl_s=service.lease.ttl_s,
        expires_in_s=service.lease.expires_in(),
    )


@router.post("/lease", responses=documented(*BODY_STATUSES, *AUTHED_STATUSES, *WRITE_STATUSES, 409))
def acquire_lease(body: LeaseIn, service: ServiceDep, client: AuthedDep) -> LeaseOut:
    """Take the lease, or renew it: the holder's heartbeat (every few seconds; a holder silent
    for ``ttl_s`` loses it, and a running run pauses with the coils at zero).  A takeover's
    ``reason`` goes into its event and to the displaced operator (``op: lease`` on ``/ws``).
    The lease is never restored after a restart: take it again.  A heartbeat sends ``renew``:
    it only renews, never takes a free lease, and answers with the lease as it is, so a
    heartbeat that crosses its own tab's release never takes the lease back."""
    renewed = service.lease.touch(client)
    if body.renew:  # a heartbeat only renews (no event); the answer says who holds it now
        return get_lease(service)
    if renewed and not body.takeover:
        return get_lease(service)  # a heartbeat: no event
    try:
        previous = service.lease.acquire(client, body.takeover, body.reason)
    except LeaseHeld as exc:
        raise HTTPException(409, str(exc)) from exc
    if previous is not None:
        why = f": {body.reason}" if body.reason else ""
        message = f"{client} took control from {previous}{why}"
        service.runner.event(
            EventKind.LEASE_TAKEOVER, Severity.WARNING, message, client,
            previous=previous, reason=body.reason,
        )  # fmt: skip
    service.log_control(client, "lease_acquire", takeover=body.takeover, reason=body.reason)
    return get_lease(service)


@router.delete("/lease", responses=documented(*CONTROL_STATUSES))
def release_lease(service: ServiceDep, client: ControlDep) -> LeaseOut:
    service.lease.release(client)
    service.log_control(client, "lease_release")
    return get_lease(service)


@router.post("/robot", responses=EDIT)
async def select_robot(body: PointIn, service: ServiceDep, client: ControlDep) -> RobotOut:
    """Select the robot nearest the click [px]; its centre as the tracker found it."""
    check_in_frame(service, body.x, body.y)
    service.log_control(client, "select_robot", x=body.x, y=body.y)
    with http_errors():
        robot = await service.wait(service.runner.select_robot(body.x, body.y))
    return RobotOut(robot=robot)


PointsOut = TargetsOut | WaypointsOut


def _point_routes(name: str, model: type[TargetsOut] | type[WaypointsOut]) -> None:
    """add / remove / clear / reorder / replace for ``targets`` and ``waypoints``."""
    answer: dict[str, Any] = {"response_model": model, "responses": EDIT}

    async def edit(service: Service, client: str, action: str, fn: Any, **log: Any) -> PointsOut:
        service.log_control(client, f"{name}_{action}", **log)
        with http_errors():
            points = await service.wait(service.runner.edit_points(name, fn))
        return model.model_validate({name: points})

    @router.get(f"/{name}", name=f"list_{name}", response_model=model)
    def list_points(service: ServiceDep) -> PointsOut:
        return model.model_validate({name: getattr(service.runner.status, name)})

    @router.post(f"/{name}", name=f"add_{name}", **answer)
    async def add(body: PointAdd, service: ServiceDep, client: ControlDep) -> PointsOut:
        check_in_frame(service, body.x, body.y)

        def fn(pts: list[Point]) -> list[Point]:
            pts.insert(len(pts) if body.index is None else body.index, (body.x, body.y))
            return pts

        return await edit(service, client, "add", fn, x=body.x, y=body.y, index=body.index)

    @router.put(f"/{name}", name=f"replace_{name}", **answer)
    async def put(body: PointsIn, service: ServiceDep, client: ControlDep) -> PointsOut:
        for x, y in body.points:
            check_in_frame(service, x, y)
        return await edit(
            service, client, "replace", lambda _: list(body.points), n=len(body.points)
        )

    @router.delete(f"/{name}/{{index}}", name=f"remove_{name}", **answer)
    async def remove(index: PathId, service: ServiceDep, client: ControlDep) -> PointsOut:
        def fn(pts: list[Point]) -> list[Point]:
            if not 0 <= index < len(pts):
                raise InvalidEdit(f"no {name[:-1]} {index}: there are {len(pts)}")
            del pts[index]
            return pts

        return await edit(service, client, "remove", fn, index=index)

    @router.delete(f"/{name}", name=f"clear_{name}", **answer)
    async def clear(service: ServiceDep, client: ControlDep) -> PointsOut:
        return await edit(service, client, "clear", lambda _: [])

    @router.put(f"/{name}/order", name=f"reorder_{name}", **answer)
    async def reorder(body: OrderIn, service: ServiceDep, client: ControlDep) -> PointsOut:
        def fn(pts: list[Point]) -> list[Point]:
            if sorted(body.order) != list(range(len(pts))):
                raise InvalidEdit(f"order must be a permutation of 0..{len(pts) - 1}")
            return [pts[i] for i in body.order]

        return await edit(service, client, "reorder", fn, order=body.order)


_point_routes("targets", TargetsOut)
_point_routes("waypoints", WaypointsOut)


@router.put("/obstacles/{obstacle_id}/inflation", responses={**EDIT, **documented(404)})
async def set_inflation(
    obstacle_id: PathId, body: InflationIn, service: ServiceDep, client: ControlDep
) -> InflationOut:
    """Widen one obstacle's safety zone by δ [px] (404: no such obstacle in the last frame)."""
    service.log_control(client, "set_inflation", obstacle=obstacle_id, delta=body.delta)
    with http_errors():
        await service.wait(service.runner.set_inflation(obstacle_id, body.delta))
    return InflationOut(obstacle=obstacle_id, delta=body.delta)


@router.get("/params")
def get_params(service: ServiceDep) -> ParamsOut:
    st = service.runner.status.to_dict()
    return ParamsOut.model_validate({**st["params"], "lost_robot_frames": st["lost_robot_frames"]})


@router.put("/params", responses=EDIT)
async def put_params(body: ParamsIn, service: ServiceDep, client: ControlDep) -> ParamsOut:
    changes = body.model_dump(exclude_none=True)
    lost = changes.pop("lost_robot_frames", None)
    params = replace(service.runner.status.params, **changes)
    service.log_control(client, "set_params", **body.model_dump(exclude_none=True, mode="json"))
    with http_errors():
        await service.wait(service.runner.set_params(params, lost))
    return get_params(service)


@router.post("/estop", responses=documented(*CLIENT_STATUSES, *WRITE_STATUSES))
def estop(service: ServiceDep, client: ClientDep) -> EstopOut:
    """E-stop: anyone who can see the rig may press it, with no token and no lease (clearing it
    needs control).  It latches and zeroes the coils first; the control event is logged after,
    and a failure to log never undoes the stop."""
    service.runner.estop(client)
    try:
        service.log_control(client, "estop")
    except Exception as exc:
        log.error("E-stop by %s latched, but its control event was not stored: %s", client, exc)
    return EstopOut(estop=True)


@router.post("/estop/clear", responses=documented(*CONTROL_STATUSES))
def clear_estop(service: ServiceDep, client: ControlDep) -> EstopOut:
    service.log_control(client, "estop_clear")
    service.runner.clear_estop(client)
    return EstopOut(estop=False)
