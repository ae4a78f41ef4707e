"""Manual drive (issue #17): the operator's heading and speed, through the same coil guard as
the autonomous loop.

``POST /api/manual`` refreshes the command of a manual run (``POST /api/runs`` with
``{"kind": "manual"}``); each frame drives the latest unexpired one, clamped to the rig's
limits, and the deadman zeroes the coils when it is not refreshed for ``ttl_s``
(:class:`backend.loop.safety.Deadman`).  It needs the token and the control lease (which it
renews), like every control route.  Refreshes come many times a second, so they are not
control events; the run's telemetry files each frame's command.
"""

from __future__ import annotations

import time
from typing import Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from backend.loop.safety import DEADMAN_S
from backend.loop.status import ActionRejected
from backend.service.core import Service
from backend.service.deps import CONTROL_STATUSES, ControlDep, ServiceDep
from backend.service.errors import BODY_STATUSES, GUARD_STATUSES, documented
from backend.service.schemas import ManualIn

router = APIRouter(prefix="/api/manual", tags=["manual"], responses=documented(*GUARD_STATUSES))


class ManualOut(BaseModel):
    """The manual drive now: the manual run (None: none active), whether a command drives
    the coils, its heading [rad] and speed fraction, how long it still does [s], and the
    deadman's TTL and bound [s]."""

    model_config = ConfigDict(extra="forbid")

    run_id: int | None
    driving: bool = Field(description="an unexpired command drives the coils")
    heading: float | None = Field(description="[rad]")
    speed: float = Field(description="fraction of f, 0..1")
    assist: bool = Field(description="the collision veto assists the command")
    expires_in_s: float = Field(description="until the deadman zeroes the coils [s]")
    ttl_s: float = Field(description="a refresh drives the coils for this long [s]")
    deadman_s: float = Field(description="the coils are at zero within this of the last refresh")
    zeroed_at: float | None = Field(description="the last manual zero (stop or deadman) [epoch s]")
    zero_reason: Literal["manual stop", "deadman"] | None
    zero_after_refresh_s: float | None = Field(
        description="how long after the last refresh that zero came [s]"
    )


def manual_out(service: Service) -> ManualOut:
    deadman = service.runner.deadman
    cmd, zero = deadman.current(), deadman.last_zero
    left = 0.0 if cmd is None else max(0.0, cmd.expires - time.monotonic())
    return ManualOut(
        run_id=deadman.run_id,
        driving=cmd is not None,
        heading=None if cmd is None else cmd.heading,
        speed=0.0 if cmd is None else cmd.speed,
        assist=cmd is not None and cmd.assist,
        expires_in_s=round(left, 4),
        ttl_s=deadman.ttl_s,
        deadman_s=DEADMAN_S,
        zeroed_at=None if zero is None else zero.t,
        zero_reason=None if zero is None else zero.reason,
        zero_after_refresh_s=None if zero is None else round(zero.after_refresh_s, 4),
    )


@router.get("")
def get_manual(service: ServiceDep) -> ManualOut:
    return manual_out(service)


@router.post("", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 409))
async def drive(body: ManualIn, service: ServiceDep, client: ControlDep) -> ManualOut:
    """Drive by hand: roll toward ``heading`` at ``speed`` × f for the next ``ttl_s`` (refresh
    it faster than that while driving; ``speed`` 0 zeroes the coils at once; a ``seq`` below
    the client's newest is a late arrival and is ignored).  409: a drive while no manual
    run is running or the E-stop is latched (a stop is always accepted).  Answered on the event
    loop, not a worker thread: it never blocks longer than a command in flight (at most
    ``ESTOP_LOCK_WAIT_S``)."""
    try:
        service.runner.manual_drive(body.heading, body.speed, client, body.seq, body.assist)
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc
    return manual_out(service)
