"""The syringe pump (issue #20): the flow through the chip's channel, for an operator and for
the protocol runner.

``GET /api/pump`` says whether the rig has a pump and what it last reported (rate [µL/min],
pumping or not, its fault) with the channel's mean flow speed ū = Q / A [µm/s]; it never waits
on the pump.  ``PUT /api/pump`` sets a rate (signed: > 0 infuses, < 0 withdraws, 0 stops); it
needs the token and the control lease, and is a control event.  A rate that is not finite or
lies outside the rig's ``±max_rate_ul_min`` is a 422, a rig without a pump or a latched E-stop
a 409, and a pump that refuses or does not answer a 503 with its reason (also a ``pump_fault``
event).  The E-stop stops the pump (without waiting on it), and so does shutdown.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from backend.loop.pump_control import PumpControl
from backend.loop.status import ActionRejected
from backend.service.deps import CONTROL_STATUSES, ControlDep, ServiceDep
from backend.service.errors import BODY_STATUSES, GUARD_STATUSES, documented
from backend.service.schemas import Strict
from hardware.protocols import PumpFault

router = APIRouter(prefix="/api/pump", tags=["pump"], responses=documented(*GUARD_STATUSES))
#: The widest rate a request may carry [µL/min]; the rig's own limit is usually far lower.
MAX_RATE_UL_MIN = 1e5
#: Longest a request waits for the pump's answer [s] (its driver times out well before).
PUMP_WAIT_S = 10.0


class PumpIn(Strict):
    """The flow rate to set: > 0 infuses, < 0 withdraws, 0 stops."""

    rate_ul_min: float = Field(ge=-MAX_RATE_UL_MIN, le=MAX_RATE_UL_MIN, description="[µL/min]")


class PumpOut(BaseModel):
    """The pump as last reported (``present`` False: the rig has none)."""

    model_config = ConfigDict(extra="forbid")

    present: bool
    rate_ul_min: float = Field(default=0.0, description="the set rate [µL/min] (signed)")
    running: bool = False
    ok: bool = True
    fault: str | None = Field(default=None, description="why not ok")
    mean_speed_um_s: float | None = Field(
        default=None, description="the channel's mean flow speed ū = Q/A [µm/s], if known"
    )
    max_rate_ul_min: float | None = Field(default=None, description="the rig's limit [µL/min]")


def pump_out(pump: PumpControl | None) -> PumpOut:
    if pump is None:
        return PumpOut(present=False)
    s = pump.status
    return PumpOut(present=True, rate_ul_min=s.rate_ul_min, running=s.running, ok=s.ok,
                   fault=s.fault, mean_speed_um_s=pump.mean_speed_um_s(s.rate_ul_min),
                   max_rate_ul_min=pump.max_rate_ul_min)  # fmt: skip


@router.get("")
def get_pump(service: ServiceDep) -> PumpOut:
    return pump_out(service.pump)


@router.put("", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 409, 503))
async def set_pump(body: PumpIn, service: ServiceDep, client: ControlDep) -> PumpOut:
    """Set the flow rate (409: no pump, or E-stop latched; 503: the pump failed)."""
    pump = service.pump
    if pump is None:
        raise HTTPException(409, "this rig has no pump (add [pump] to its rig config)")
    try:
        fut = pump.set_flow(body.rate_ul_min, client)
        await asyncio.wait_for(asyncio.wrap_future(fut), PUMP_WAIT_S)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from exc
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc
    except PumpFault as exc:
        raise HTTPException(503, f"pump fault: {exc}") from exc
    except TimeoutError as exc:
        raise HTTPException(503, "the pump did not answer in time") from exc
    service.log_control(client, "pump", rate_ul_min=body.rate_ul_min)
    return pump_out(pump)
