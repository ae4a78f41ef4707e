"""The speed-model wizard (issue #17, ``parkour calibrate speed`` from the dashboard):
:mod:`backend.service.speed_wizard` sweeps the frequency on the idle rig and fits κ and f_so
(paper Fig. 8D).

``GET /api/calibration/speed`` says where it is (also pushed as ``op: speedCalibration``);
``POST`` starts a sweep (409: E-stop latched, the rig not idle, no robot selected or a sweep
running); ``DELETE`` cancels one (the coils go to zero at once; nothing to cancel is not an
error); ``POST …/accept`` puts the fit to use (409: no fit waits), ``POST …/discard`` forgets
it (409 while a sweep runs), and ``DELETE …/model`` goes back to the rig's own model.
Everything but reading needs the token and the control lease, except the cancel, which needs
only the token (as stopping a field test).
"""

from __future__ import annotations

import asyncio
import math

from fastapi import APIRouter, HTTPException
from pydantic import Field, field_validator

from backend.loop.status import MAX_AMPLITUDE_MT, MAX_FREQUENCY_HZ, ActionRejected
from backend.service.deps import (
    AUTHED_STATUSES,
    CONTROL_STATUSES,
    AuthedDep,
    ControlDep,
    ServiceDep,
)
from backend.service.errors import BODY_STATUSES, GUARD_STATUSES, WRITE_STATUSES, documented
from backend.service.protocol import SpeedCalibration
from backend.service.schemas import Strict
from backend.service.speed_wizard import SweepPlan

router = APIRouter(
    prefix="/api/calibration/speed", tags=["calibration"], responses=documented(*GUARD_STATUSES)
)
DEFAULT_FREQUENCIES = (10.0, 20.0, 30.0, 40.0, 50.0, 55.0, 60.0, 65.0, 70.0, 80.0, 90.0)


class SweepIn(Strict):
    """A speed sweep: 3 to 40 distinct frequencies in (0, f_max] [Hz], the field B0 [mT],
    frames measured and discarded per step, and the bead radius R [µm] (default: the rig's)."""

    frequencies_hz: list[float] = Field(
        default=list(DEFAULT_FREQUENCIES), min_length=3, max_length=40, description="[Hz]"
    )
    amplitude_mt: float = Field(default=5.0, gt=0.0, le=MAX_AMPLITUDE_MT, description="[mT]")
    frames: int = Field(default=40, ge=3, le=500, description="frames fitted per step")
    settle_frames: int = Field(default=5, ge=0, le=200, description="frames discarded per step")
    radius_um: float | None = Field(default=None, gt=0.0, le=1000.0, description="R [µm]")

    @field_validator("frequencies_hz")
    @classmethod
    def _frequencies(cls, values: list[float]) -> list[float]:
        if not all(math.isfinite(f) and 0.0 < f <= MAX_FREQUENCY_HZ for f in values):
            raise ValueError(f"every frequency must lie in (0, {MAX_FREQUENCY_HZ:g}] Hz")
        if len(set(values)) < 3:
            raise ValueError("give at least 3 distinct frequencies")
        return values


@router.get("")
def get_calibration(service: ServiceDep) -> SpeedCalibration:
    return service.wizard.status()


@router.post("", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 409))
def start_calibration(body: SweepIn, service: ServiceDep, client: ControlDep) -> SpeedCalibration:
    """Sweep the frequency with the selected robot on the idle rig (409 with the reason)."""
    active = service.protocols.active
    if active is not None:  # its fields are the runner's, as the sweep's would be
        raise HTTPException(409, f"protocol {active.id} is running: abort it first")
    radius = body.radius_um or service.rig.robot_radius_um
    plan = SweepPlan(tuple(body.frequencies_hz), body.amplitude_mt, body.frames,
                     body.settle_frames, radius)  # fmt: skip
    try:
        status = service.wizard.start(plan, client)
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc
    service.log_control(client, "speed_calibration", **body.model_dump())
    return status


@router.delete("", responses=documented(*AUTHED_STATUSES, *WRITE_STATUSES))
def cancel_calibration(service: ServiceDep, client: AuthedDep) -> SpeedCalibration:
    """Cancel a running sweep: the coils go to zero now (nothing running is not an error)."""
    service.wizard.cancel(f"cancelled by {client}")
    return service.wizard.status()


@router.post("/accept", responses=documented(*CONTROL_STATUSES, 409, 503))
async def accept_calibration(service: ServiceDep, client: ControlDep) -> SpeedCalibration:
    """Use the fit: the navigator's v_m and the simulator follow it, the operator state keeps
    it for this rig, and every later run's parameters log it (409: no fit waits)."""
    try:
        model = await asyncio.to_thread(service.wizard.accept, client)
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc
    except TimeoutError as exc:
        raise HTTPException(503, "the runner did not answer in time") from exc
    service.log_control(client, "speed_model", kappa=model.kappa, step_out_hz=model.step_out_hz)
    return service.wizard.status()


@router.post("/discard", responses=documented(*CONTROL_STATUSES, 409))
def discard_calibration(service: ServiceDep, client: ControlDep) -> SpeedCalibration:
    """Forget the sweep and its fit; the model in use stays (409 while a sweep runs)."""
    try:
        return service.wizard.discard()
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc


@router.delete("/model", responses=documented(*CONTROL_STATUSES, 503))
async def reset_model(service: ServiceDep, client: ControlDep) -> SpeedCalibration:
    """Go back to the rig's own speed model (the simulator's preset; on a real rig, the
    robot's measured speed)."""
    try:
        await asyncio.to_thread(service.wizard.reset)
    except TimeoutError as exc:
        raise HTTPException(503, "the runner did not answer in time") from exc
    service.log_control(client, "speed_model", reset=True)
    return service.wizard.status()
