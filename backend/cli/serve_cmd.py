"""``parkour serve [--rig sim|CONFIG] [--host 127.0.0.1] [--port 8000] [--data-dir DIR]
[--params FILE]``.

Starts the FastAPI service under uvicorn and prints its URL.  Binding anything but loopback
needs ``PARKOUR_TOKEN``.  SIGTERM and Ctrl-C end the lifespan: coils to zero, run aborted.
``--params`` (or ``PARKOUR_PARAMS_FILE``) starts the loop with a parameter file's settings,
``parkour tune``'s ``best.toml``: they win over the operator's saved ones.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from backend.cli.errors import UsageError


def register(sub: Any) -> None:
    p = sub.add_parser("serve", help="run the dashboard backend (loop, stream, REST, store)")
    p.add_argument("--rig", help='"sim" (default) or a rig config file')
    p.add_argument("--host", help="interface to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="TCP port (default 8000)")
    p.add_argument("--data-dir", type=Path, help="runs, telemetry and video (default ./data)")
    p.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="start with a parameter file's settings ([params], e.g. parkour tune's best.toml)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn
    from pydantic import ValidationError

    from backend.settings import BindRefused, Settings, check_bind

    given = {
        "rig": args.rig,
        "host": args.host,
        "port": args.port,
        "data_dir": args.data_dir,
        "params_file": args.params,
    }
    try:
        settings = Settings(**{k: v for k, v in given.items() if v is not None})
        check_bind(settings)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "settings"
        raise UsageError(f"invalid setting {where}: {first['msg']}") from exc
    except BindRefused as exc:
        raise UsageError(str(exc)) from exc
    check_data_dir(settings.data_dir)
    if settings.params_file is not None:
        print(params_line(settings.params_file), flush=True)
    if settings.rig != "sim" and not Path(settings.rig).is_file():
        raise UsageError(f"rig config {settings.rig} not found (use --rig sim)")

    from backend.rig import build_rig, load_factory
    from backend.service import create_app
    from backend.service.ws import AbortableWebSockets
    from hardware.protocols import DeviceFault

    try:
        load_factory(settings.pipeline)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    print(
        f"opening the rig {settings.rig!r} (the first start on a machine also compiles the "
        "AGP planner: about 15 s)",
        flush=True,
    )
    try:  # open the devices before serving, so a missing camera or port is one clear line
        rig = build_rig(settings)
    except (DeviceFault, OSError, ValueError) as exc:
        raise UsageError(f"cannot open the rig {settings.rig!r}: {exc}") from exc
    app = create_app(settings, rig)
    host = f"[{settings.host}]" if ":" in settings.host else settings.host
    print(f"Vascular Parkour on http://{host}:{settings.port}/  (rig {settings.rig})", flush=True)
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        ws_max_size=settings.ws_max_message_bytes,
        ws_per_message_deflate=False,  # deflating JPEG frames per client costs ms, saves nothing
        ws=AbortableWebSockets.for_settings(settings),  # stalled or flooding clients are reset
        timeout_graceful_shutdown=3,
        log_level="info",
    )
    return 0


def check_data_dir(data_dir: Path) -> None:
    """The data dir must exist (or be creatable) and take a file: else one line, exit 2."""
    import tempfile

    try:
        data_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=data_dir):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise UsageError(f"data dir {data_dir} is not writable: {reason}") from exc


def params_line(path: Path) -> str:
    """What the served loop takes from the parameter file at ``path`` (UsageError when the
    file is bad), and what it leaves: the settings only a simulated episode has."""
    from backend.param_file import SIM_ONLY, ParamFileError, load_params

    try:
        given = load_params(path).given()
    except ParamFileError as exc:
        raise UsageError(str(exc)) from exc
    used = ", ".join(f"{k} = {v}" for k, v in given.items() if k not in SIM_ONLY) or "nothing"
    line = f"parameters from {path}: {used}"
    left = [k for k in SIM_ONLY if k in given]
    return line + (f" (not used by serve: {', '.join(left)})" if left else "")
