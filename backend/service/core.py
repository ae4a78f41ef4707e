"""What the lifespan builds and keeps on ``app.state.service``."""

from __future__ import annotations

import asyncio
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any, TypeVar

from backend.loop.runner import Runner
from backend.messages import EventKind, Severity
from backend.recording.store import Store
from backend.rig import Rig
from backend.service.broadcast import Broadcaster
from backend.service.lease import ControlLease
from backend.service.live import LiveHub
from backend.service.retention import Pruner
from backend.settings import Settings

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

    def log_control(self, client: str, action: str, **payload: Any) -> None:
        """Every control action is an event carrying the client identity."""
        message = f"{client}: {action}"
        self.runner.event(
            EventKind.CONTROL, Severity.INFO, message, client, action=action, **payload
        )

    async def wait(self, fut: Future[T]) -> T:
        """Await a runner action (applied between cycles on the worker thread)."""
        return await asyncio.wait_for(asyncio.wrap_future(fut), ACTION_TIMEOUT_S)

    def server_info(self) -> dict[str, Any]:
        width, height = self.rig.frame_size
        max_w = self.settings.stream_max_width
        scale = min(1.0, max_w / width)
        return {
            "op": "serverInfo",
            "protocol": "parkour-ws",
            "version": 1,
            "rig": self.rig.name,
            "frame": {"width": width, "height": height},
            "stream": {"width": round(width * scale), "height": round(height * scale)},
            "um_per_px": self.rig.um_per_px,
            "fps": self.rig.fps,
            "binary": {"frame": {"opcode": 1, "header": "<BIdd", "fields": FRAME_FIELDS}},
            "token_required": self.settings.auth_required,
        }


FRAME_FIELDS = ["opcode:u8", "seq:u32", "t_capture:f64 epoch s", "t_sent:f64 epoch s"]
