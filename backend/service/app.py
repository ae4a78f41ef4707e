"""App factory: ``create_app(settings, rig=None)``.

The lifespan builds the rig (unless one is given), the store, the live hub and the runner, and
keeps them on ``app.state.service``; on exit the runner stops (coils to zero, the active run
ends ``abort: shutdown``).  uvicorn turns SIGTERM into that same lifespan exit.  ``/docs``
(Swagger UI) loads its script and style from ``frontend/vendor/`` (``frontend/build.sh``), never
from a CDN, so it works offline; ReDoc is disabled.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from backend.loop.runner import Runner, RunnerConfig
from backend.messages import EventKind, Severity
from backend.recording.store import Store
from backend.rig import Rig, build_rig, software_version
from backend.service import routes_control, routes_runs, ws
from backend.service.broadcast import Broadcaster
from backend.service.core import Service
from backend.service.lease import ControlLease
from backend.service.limits import BodySizeLimit, OriginGuard
from backend.service.live import LiveHub
from backend.settings import Settings, get_settings

log = logging.getLogger(__name__)
#: Swagger UI's assets as the frontend mount serves them (copied by ``frontend/build.sh``).
DOCS_ASSETS = {
    "js": "/vendor/swagger-ui-bundle.js",
    "css": "/vendor/swagger-ui.css",
    "favicon": "/vendor/favicon-32x32.png",
}


def create_app(settings: Settings | None = None, rig: Rig | None = None) -> FastAPI:
    """Build the app; ``settings`` default to :func:`get_settings`, ``rig`` to the settings'."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        service = _start(settings, rig, asyncio.get_running_loop())
        app.state.service = service
        try:
            yield
        finally:
            _stop(service)

    app = FastAPI(
        title="Vascular Parkour",
        version=software_version(),
        description="Closed-loop microrobot navigation: live stream, operator actions, runs.",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    app.dependency_overrides[get_settings] = lambda: settings
    app.include_router(routes_control.router)
    app.include_router(routes_runs.router)
    app.include_router(ws.router)
    _add_docs(app)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_request_bytes)
    app.add_middleware(OriginGuard, allowed=settings.cors_origins)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "X-Client-Id"],
        )
    if (settings.frontend_dir / "index.html").is_file():
        app.mount("/", StaticFiles(directory=settings.frontend_dir, html=True), name="frontend")
    return app


def _add_docs(app: FastAPI) -> None:
    """``GET /docs``: Swagger UI on same-origin assets (no CDN, no online validator)."""

    @app.get("/docs", include_in_schema=False)
    async def swagger_ui(request: Request) -> HTMLResponse:
        root = str(request.scope.get("root_path", "")).rstrip("/")
        return get_swagger_ui_html(
            openapi_url=root + (app.openapi_url or "/openapi.json"),
            title=f"{app.title} - Swagger UI",
            swagger_js_url=root + DOCS_ASSETS["js"],
            swagger_css_url=root + DOCS_ASSETS["css"],
            swagger_favicon_url=root + DOCS_ASSETS["favicon"],
            swagger_ui_parameters={"validatorUrl": None},
        )


def _start(settings: Settings, rig: Rig | None, loop: asyncio.AbstractEventLoop) -> Service:
    rig = rig or build_rig(settings)
    store = Store(settings.db_path, settings.telemetry_batch_rows, settings.telemetry_flush_s)
    for run_id in store.recovered:
        log.warning("run %d was interrupted by a crash: marked fail: interrupted", run_id)
    broadcaster = Broadcaster(loop, settings.ws_send_timeout_s)
    hub = LiveHub(broadcaster, settings, store)
    config = RunnerConfig(
        lost_robot_frames=settings.lost_robot_frames,
        camera_timeout_s=settings.camera_timeout_s,
        stale_frame_s=settings.stale_frame_s,
        monotonic_clock=rig.monotonic_clock,
        rig=rig.info,
        software_version=software_version(),
    )
    runner = Runner(rig.camera, rig.coils, rig.build_pipeline(), store, config, hub)
    runner.start()
    runner.event(EventKind.STARTUP, Severity.INFO, f"service started on rig {rig.name}")
    lease = ControlLease()
    lease.watch(hub.on_lease)  # lease changes reach every WebSocket client at once
    return Service(settings, rig, store, runner, hub, broadcaster, lease)


def _stop(service: Service) -> None:
    service.runner.close()
    service.hub.close()
    service.rig.close()
    service.store.close()
