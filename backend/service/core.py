"""What the lifespan builds and keeps on ``app.state.service``."""

from __future__ import annotations

import asyncio
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TypeVar

from pydantic import JsonValue

from backend.experiments.manager import ProtocolManager
from backend.loop.pump_control import PumpControl
from backend.loop.runner import Runner
from backend.messages import EventKind, Severity
from backend.recording.store import Store
from backend.rig import Rig
from backend.service.broadcast import Broadcaster
from backend.service.lease import ControlLease
from backend.service.live import LiveHub
from backend.service.operator_state import StateSaver
from backend.service.protocol import PROTOCOL, VERSION, Binary, FrameLayout, ServerInfo, Size
from backend.service.retention import Pruner
from backend.service.speed_wizard import SpeedWizard
from backend.settings import Settings
from backend.vision.tuning import SegmentationSettings

T = TypeVar("T")
ACTION_TIMEOUT_S = 10.0


@dataclass
class Service:
    settings: Settings
    rig: Rig
    store: Store
    runner: Runner
    hub: LiveHub
    broadcaster: Broadcaster
    lease: ControlLease
    pruner: Pruner
    saver: StateSaver  # the operator's state across restarts
    wizard: SpeedWizard  # the speed-model calibration (Fig. 8D)
    protocols: ProtocolManager  # unattended protocols (backend.experiments)
    #: the rig's own segmentation (None: the pipeline has none to tune)
    segmentation_own: SegmentationSettings | None = None
    pump: PumpControl | None = None  # the rig's syringe pump, on its own thread

    def log_control(self, client: str, action: str, **payload: JsonValue) -> None:
        """Every control action is an event carrying the client identity."""
        message = f"{client}: {action}"
        self.runner.event(
            EventKind.CONTROL, Severity.INFO, message, client, action=action, **payload
        )

    async def wait(self, fut: Future[T]) -> T:
        """Await a runner action (applied between cycles on the worker thread)."""
        return await asyncio.wait_for(asyncio.wrap_future(fut), ACTION_TIMEOUT_S)

    @property
    def um_per_px(self) -> float:
        """The image scale now [µm/px]: the operator's (``PUT /api/camera/scale``), else the
        rig's."""
        return self.runner.status.um_per_px or self.rig.um_per_px

    def server_info(self) -> ServerInfo:
        """What a ``/ws`` client is told first: the rig, frame and stream sizes [px], the scale
        [µm/px], the camera rate [Hz] and the binary frame layout."""
        width, height = self.rig.frame_size
        scale = min(1.0, self.settings.stream_max_width / width)
        return ServerInfo(
            op="serverInfo",
            protocol=PROTOCOL,
            version=VERSION,
            rig=self.rig.name,
            frame=Size(width=width, height=height),
            stream=Size(width=round(width * scale), height=round(height * scale)),
            um_per_px=self.um_per_px,
            fps=self.rig.fps,
            binary=Binary(frame=FrameLayout(opcode=1, header="<BIdd", fields=list(FRAME_FIELDS))),
            token_required=self.settings.auth_required,
        )


FRAME_FIELDS = ("opcode:u8", "seq:u32", "t_capture:f64 epoch s", "t_sent:f64 epoch s")
