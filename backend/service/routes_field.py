"""Field tests (issue #17, the browser's ``parkour rig field``): one rotating field (α, β, f,
B0) and/or a uniform field (a per-axis coil test) held on an idle rig for at most
``MAX_FIELD_TEST_S``, then zeroed by the runner's timer whatever the page does.

``POST /api/field`` starts one (409 while the E-stop is latched or a run is active; the rig's
limits clamp it), ``DELETE`` zeroes at once, ``GET`` says what holds the coils.  Starting
needs the token and the control lease; stopping needs only the token, like the E-stop needs
nothing.
"""

from __future__ import annotations

import math
import time
from typing import Annotated

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from backend.loop.field_test import MAX_FIELD_TEST_S
from backend.loop.status import MAX_AMPLITUDE_MT, MAX_FREQUENCY_HZ, ActionRejected
from backend.service.core import Service
from backend.service.deps import (
    AUTHED_STATUSES,
    CONTROL_STATUSES,
    AuthedDep,
    ControlDep,
    ServiceDep,
)
from backend.service.errors import BODY_STATUSES, GUARD_STATUSES, WRITE_STATUSES, documented
from backend.service.schemas import Strict
from hardware.protocols import FieldCommand

router = APIRouter(prefix="/api/field", tags=["field"], responses=documented(*GUARD_STATUSES))

#: One component of a uniform field [mT].
Component = Annotated[float, Field(ge=-MAX_AMPLITUDE_MT, le=MAX_AMPLITUDE_MT)]


class FieldIn(Strict):
    """A field to hold for ``seconds``: rotating (B0 > 0) and/or uniform."""

    alpha_deg: float = Field(default=0.0, ge=-360.0, le=360.0, description="axis azimuth α [°]")
    beta_deg: float = Field(default=90.0, ge=0.0, le=180.0, description="axis tilt β [°]")
    frequency_hz: float = Field(default=0.0, ge=0.0, le=MAX_FREQUENCY_HZ, description="f [Hz]")
    amplitude_mt: float = Field(default=0.0, ge=0.0, le=MAX_AMPLITUDE_MT, description="B0 [mT]")
    uniform_mt: list[Component] | None = Field(
        default=None, min_length=3, max_length=3,
        description=f"a static (Bx, By, Bz) [mT], each within ±{MAX_AMPLITUDE_MT:g}",
    )  # fmt: skip
    seconds: float = Field(gt=0.0, le=MAX_FIELD_TEST_S, description="time limit [s]")

    def command(self) -> FieldCommand:
        uniform = None if self.uniform_mt is None else (
            self.uniform_mt[0], self.uniform_mt[1], self.uniform_mt[2]
        )  # fmt: skip
        return FieldCommand(
            math.radians(self.alpha_deg), math.radians(self.beta_deg),
            self.frequency_hz, self.amplitude_mt, uniform,
        )  # fmt: skip


class FieldOut(BaseModel):
    """The field test holding the coils (``active`` False: none), as applied after the clamp."""

    model_config = ConfigDict(extra="forbid")

    active: bool
    alpha_deg: float | None = None
    beta_deg: float | None = None
    frequency_hz: float | None = None
    amplitude_mt: float | None = None
    uniform_mt: list[float] | None = None
    remaining_s: float = Field(default=0.0, description="until the timer zeroes the coils [s]")
    client: str | None = None


def field_out(service: Service) -> FieldOut:
    info = service.runner.field_test
    if info is None:
        return FieldOut(active=False)
    c = info.command
    return FieldOut(
        active=True,
        alpha_deg=round(math.degrees(c.alpha), 6),
        beta_deg=round(math.degrees(c.beta), 6),
        frequency_hz=c.frequency,
        amplitude_mt=c.amplitude,
        uniform_mt=None if c.uniform is None else list(c.uniform),
        remaining_s=round(max(0.0, info.until - time.monotonic()), 3),
        client=info.client,
    )


@router.get("")
def get_field(service: ServiceDep) -> FieldOut:
    return field_out(service)


@router.post("", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 409))
async def start_field(body: FieldIn, service: ServiceDep, client: ControlDep) -> FieldOut:
    """Hold a field for ``seconds`` on an idle rig (409: E-stop latched, a run active, or a
    speed calibration sweeping)."""
    if service.wizard.running:
        raise HTTPException(409, "a speed calibration is running: cancel it first")
    command = body.command()
    try:
        await service.wait(service.runner.start_field_test(command, body.seconds, client))
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc
    service.log_control(client, "field_test", **body.model_dump())
    return field_out(service)


@router.delete("", responses=documented(*AUTHED_STATUSES, *WRITE_STATUSES))
def stop_field(service: ServiceDep, client: AuthedDep) -> FieldOut:
    """Zero the coils now (any client with the token; nothing to stop is not an error)."""
    service.runner.stop_field_test(client)
    return field_out(service)
