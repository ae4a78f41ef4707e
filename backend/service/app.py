"""App factory: ``create_app(settings, rig=None)``.

The lifespan builds the rig (unless one is given), the store, the live hub, the runner and the
pump's thread (when the rig has a pump), and keeps them on ``app.state.service``; on exit the
runner stops (coils to zero, the active run ends ``abort: shutdown``) and the pump stops.
uvicorn turns SIGTERM into that same lifespan exit.  The operator's state (targets, waypoints,
inflation, robot selection, loop parameters) is restored at start and saved while the service
runs (:mod:`backend.service.operator_state`); the lease is not, and no run is resumed.
``/docs`` (Swagger UI) loads its script and style from ``frontend/vendor/``
(``frontend/build.sh``), never from a CDN, so it works offline; ReDoc is disabled.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.experiments.flow import PumpFlow
from backend.experiments.manager import ProtocolManager
from backend.experiments.progress import ProtocolProgress
from backend.experiments.sweep_run import sweep_context
from backend.experiments.watch import Fanout, TrialWatch
from backend.loop.pump_control import PumpControl
from backend.loop.runner import Runner, RunnerConfig
from backend.messages import EventKind, RunState, Severity
from backend.param_file import load_params
from backend.recording.store import Store
from backend.rig import Rig, build_rig, software_version
from backend.service import (
    routes_calibration,
    routes_camera,
    routes_control,
    routes_field,
    routes_manual,
    routes_media,
    routes_protocols,
    routes_pump,
    routes_runs,
    routes_segmentation,
    ws,
)
from backend.service.broadcast import Broadcaster
from backend.service.core import Service
from backend.service.lease import ControlLease, LeaseWatchdog
from backend.service.limits import BodySizeLimit, FailureThrottle, HostOriginGuard
from backend.service.live import LiveHub
from backend.service.operator_state import Loaded, OperatorState, StateSaver, load_state
from backend.service.protocol import ProtocolMessage
from backend.service.restore import Restorer, restored_config
from backend.service.retention import Pruner
from backend.service.schemas import CameraIn
from backend.service.segmentation import (
    restored_segmentation,
    rig_segmentation,
    saved_segmentation,
)
from backend.service.speed_wizard import SpeedWizard
from backend.settings import Settings, get_settings
from backend.vision.tuning import SegmentationSettings
from hardware.protocols import DeviceFault, UnsupportedSetting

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
        service, restorer = _start(settings, rig, asyncio.get_running_loop())
        app.state.service = service
        watchdog = LeaseWatchdog(service.lease, lambda who, s: _lease_expired(service, who, s))
        watchdog.start()
        try:
            yield
        finally:
            watchdog.close()
            if restorer is not None:
                restorer.close()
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
    app.state.auth_throttle = FailureThrottle(settings.auth_failures_per_min)
    _add_error_handlers(app)
    app.include_router(routes_control.router)
    app.include_router(routes_runs.router)
    app.include_router(routes_manual.router)
    app.include_router(routes_camera.router)
    app.include_router(routes_segmentation.router)
    app.include_router(routes_field.router)
    app.include_router(routes_pump.router)
    app.include_router(routes_calibration.router)
    app.include_router(routes_media.router)
    app.include_router(routes_protocols.router)
    app.include_router(ws.router)
    _add_docs(app)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_request_bytes)
    app.add_middleware(HostOriginGuard, hosts=settings.allowed_hosts, origins=settings.cors_origins)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "X-Client-Id"],
        )
    _mount_frontend(app, settings.frontend_dir)
    return app


#: What the dashboard is made of; the rest of ``frontend/`` (package.json, build.sh,
#: node_modules/, README) is never served.
FRONTEND_DIRS = ("css", "js", "vendor")


def _mount_frontend(app: FastAPI, root: Path) -> None:
    index = root / "index.html"
    if not index.is_file():
        return

    @app.get("/", include_in_schema=False)
    @app.get("/index.html", include_in_schema=False)
    async def dashboard() -> FileResponse:
        return FileResponse(index, media_type="text/html")

    for name in FRONTEND_DIRS:
        if (root / name).is_dir():
            app.mount(f"/{name}", StaticFiles(directory=root / name), name=f"frontend-{name}")


def _add_error_handlers(app: FastAPI) -> None:
    """Every 4xx body is plain JSON: the echoed input of a 422 is made JSON-safe (NaN,
    Infinity, lone surrogates become text), and an integer too large for SQLite is a 422."""

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": _json_safe(list(exc.errors()))}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code in (204, 304):
            return Response(status_code=exc.status_code, headers=exc.headers)
        body = {"detail": _json_safe(exc.detail)}
        return JSONResponse(body, status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(OverflowError)
    async def overflow(request: Request, exc: OverflowError) -> JSONResponse:
        return JSONResponse({"detail": f"a number is out of range: {exc}"}, status_code=422)


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, str):
        return value.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(value, dict):
        return {str(_json_safe(k)): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if value is None or isinstance(value, bool | int | float):
        return value
    return _json_safe(str(value))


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


def _start(
    settings: Settings, rig: Rig | None, loop: asyncio.AbstractEventLoop
) -> tuple[Service, Restorer | None]:
    rig = rig or build_rig(settings)
    store = Store(settings.db_path, settings.telemetry_batch_rows, settings.telemetry_flush_s)
    for run_id in store.recovered:
        log.warning("run %d was interrupted by a crash: marked fail: interrupted", run_id)
    broadcaster = Broadcaster(loop, settings.ws_send_timeout_s)
    hub = LiveHub(broadcaster, settings, store)
    loaded = load_state(settings.operator_state_path)
    config = RunnerConfig(
        lost_robot_frames=settings.lost_robot_frames,
        camera_timeout_s=settings.camera_timeout_s,
        stale_frame_s=settings.stale_frame_s,
        monotonic_clock=rig.monotonic_clock,
        rig=rig.info,
        software_version=software_version(),
        um_per_px=rig.um_per_px,
        coil_currents=None if rig.coil_model is None else rig.coil_model.axis_currents,
    )
    config = restored_config(config, loaded.state, rig.name)
    params = None if settings.params_file is None else load_params(settings.params_file)
    if params is not None:  # the file's values win over the saved ones
        config = replace(config, params=params.loop_params(config.params))
        log.info("parameters from %s: %s", settings.params_file, params.given())
    rig.apply_speed_model(config.speed_model)  # the simulator rolls by the accepted fit
    presets = {o.name: o.um_per_px for o in rig.objectives}
    if config.objective is not None and presets.get(config.objective) != config.um_per_px:
        config = replace(config, objective=None)  # no longer this rig's, or not at that scale
    watch = TrialWatch()  # a protocol's per-frame measures, after the hub
    pipeline = rig.build_pipeline(params)
    runner = Runner(rig.camera, rig.coils, pipeline, store, config, Fanout(hub, watch))
    pump = _start_pump(rig, runner)
    if loaded.state is not None and loaded.state.estop:  # latched before the first frame
        runner.estop("the restart (latched at shutdown)")
    own, not_restored = _start_segmentation(runner, rig, loaded.state)
    runner.start()
    runner.event(EventKind.STARTUP, Severity.INFO, f"service started on rig {rig.name}")
    if not_restored is not None:
        log.warning("%s", not_restored)
        runner.event(EventKind.OPERATOR_STATE_REFUSED, Severity.WARNING, not_restored)
    if loaded.state is not None and loaded.state.camera is not None:
        _restore_camera(runner, rig, loaded.state.camera)
    if loaded.problem is not None:
        _state_refused(runner, loaded)
    lease = ControlLease(settings.lease_ttl_s)
    lease.watch(hub.on_lease)  # lease changes reach every WebSocket client at once
    pruner = Pruner(settings, store, lambda: runner.status.run_id)
    hub.on_run_end = pruner.request
    pruner.request()
    saver = StateSaver(
        settings.operator_state_path,
        lambda: runner.status,
        hub.obstacle_centres,
        lambda ok, why: _state_health(runner, ok, why),
        camera=rig.camera.settings,
        rig_um_per_px=rig.um_per_px,
        segmentation=lambda: saved_segmentation(runner.tunable, rig.name, own),
        rig_name=rig.name,
    )
    wizard = SpeedWizard(
        runner,
        lambda: runner.status.um_per_px or rig.um_per_px,
        broadcaster.publish_threadsafe,
        rig.apply_speed_model,
        rig.robot_radius_um,
        rig.frame_time,
    )
    hub.frame_listeners.append(wizard.on_frame)
    flow = None if pump is None else PumpFlow(pump)
    protocols = ProtocolManager(
        runner, store, watch, lambda: runner.status.frame_size or rig.frame_size, flow=flow,
        publish=lambda p: broadcaster.publish_threadsafe(protocol_message(p)),
        sweeps=sweep_context(runner, rig, pump, flow),
        busy=lambda: "a speed calibration is running: cancel it first" if wizard.running else None,
    )  # fmt: skip
    service = Service(
        settings, rig, store, runner, hub, broadcaster, lease, pruner, saver, wizard, protocols,
        own, pump=pump,
    )  # fmt: skip
    return service, _restore(service, loaded.state)


def _start_segmentation(
    runner: Runner, rig: Rig, state: OperatorState | None
) -> tuple[SegmentationSettings | None, str | None]:
    """Before the worker starts: the pipeline segments with the saved settings when they were
    tuned on this rig and its own are unchanged, else with the rig's own.  Returns the rig's
    own (None: nothing to tune) and why the saved ones were not restored."""
    tunable = runner.tunable
    if tunable is None:
        return None, None
    own = rig_segmentation(tunable.segmentation(), rig.segmentation)
    start, not_restored = restored_segmentation(state, rig.name, own)
    tunable.set_segmentation(start)  # no worker thread yet: nothing else touches the pipeline
    return own, not_restored


def _start_pump(rig: Rig, runner: Runner) -> PumpControl | None:
    """The rig's pump on its own thread, stopped by every E-stop (before the restart's)."""
    if rig.pump is None:
        return None
    pump = PumpControl(rig.pump, runner.event, lambda: runner.status.estop,
                       rig.max_pump_rate_ul_min, rig.channel_area_um2)  # fmt: skip
    runner.add_estop_hook(pump.stop_soon)
    pump.start()
    return pump


def _restore(service: Service, state: OperatorState | None) -> Restorer | None:
    """Put the saved operator state back (on a thread of its own); the saver starts after it,
    or at once when nothing was saved."""
    if state is None:
        service.saver.start()
        return None
    restorer = Restorer(
        service.runner, state, service.rig.frame_size, service.hub.obstacles, service.saver.start
    )
    restorer.start()
    return restorer


def _restore_camera(runner: Runner, rig: Rig, saved: CameraIn) -> None:
    """The saved camera settings, as far as this rig's camera has them; a warning names what
    was left out (a setting another camera had, a value out of this one's range)."""
    given = saved.model_dump(exclude_none=True)
    has = rig.camera.limits()
    kept = {name: value for name, value in given.items() if name in has}
    problems = [f"{name} (this camera has none)" for name in given if name not in has]
    try:
        rig.camera.configure(CameraIn.model_validate(kept).settings())
    except (UnsupportedSetting, ValueError, DeviceFault) as exc:
        problems.append(str(exc))
        kept = {}
    if problems:
        message = f"camera settings not restored: {'; '.join(problems)}"
        log.warning("%s", message)
        runner.event(EventKind.OPERATOR_STATE_REFUSED, Severity.WARNING, message)
    if kept:
        log.info("camera settings restored: %s", kept)


def _state_refused(runner: Runner, loaded: Loaded) -> None:
    aside = f"; kept as {loaded.kept_as.name}" if loaded.kept_as is not None else ""
    message = f"operator state not restored: {loaded.problem}{aside}; starting empty"
    log.warning("%s", message)
    runner.event(EventKind.OPERATOR_STATE_REFUSED, Severity.WARNING, message)


def _state_health(runner: Runner, ok: bool, why: str | None) -> None:
    if ok:
        runner.event(EventKind.OPERATOR_STATE_SAVED, Severity.INFO, "operator state saved again")
    else:
        message = f"operator state not saved: {why}; kept in memory and retried"
        runner.event(EventKind.OPERATOR_STATE_UNSAVED, Severity.WARNING, message)


def _lease_expired(service: Service, holder: str, silent_s: float) -> None:
    """A silent holder lost the lease: a running run pauses (coils at zero), and says why;
    a protocol's run goes on (a protocol runs unattended; anyone may still press the E-stop)."""
    runner = service.runner
    running = runner.status.state == RunState.RUNNING
    if service.protocols.owns_run(runner.status.run_id):
        reason = f"no heartbeat for {silent_s:.1f} s: the protocol's run goes on unattended"
        runner.event(EventKind.LEASE_EXPIRED, Severity.WARNING, reason, holder)
        log.warning("control lease of %s expired: %s", holder, reason)
        return
    if running:
        runner.pause()  # zeroes the coils between cycles on the worker thread
    run_id = runner.status.run_id
    what = f"run {run_id} paused, coils at zero" if running else "no run was active"
    reason = f"no heartbeat for {silent_s:.1f} s (lease TTL {service.lease.ttl_s:g} s): {what}"
    run = run_id if running else None
    service.runner.event(EventKind.LEASE_EXPIRED, Severity.WARNING, reason, holder, run=run)
    log.warning("control lease of %s expired: %s", holder, reason)


def protocol_message(progress: ProtocolProgress) -> ProtocolMessage:
    return ProtocolMessage(op="protocol", progress=progress)


def _stop(service: Service) -> None:
    service.protocols.close()  # first: its run ends abort: shutdown, and no other starts
    service.wizard.close()  # a sweep's coils at zero before the runner goes
    service.runner.close()
    if service.pump is not None:
        service.pump.close()  # stopped before the rig closes its devices
    service.saver.close()  # the final state, after the runner's last change
    service.hub.close()
    service.rig.close()
    service.store.close()
