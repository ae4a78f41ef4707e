"""Dependencies (``Annotated`` aliases): settings, service, client identity, auth, lease."""

from __future__ import annotations

import re
import secrets
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request, status

from backend.service.core import Service
from backend.settings import Settings, get_settings

SettingsDep = Annotated[Settings, Depends(get_settings)]
CLIENT_ID = re.compile(r"^[\w.@:-]{1,64}$")


def get_service(request: Request) -> Service:
    service: Service = request.app.state.service
    return service


ServiceDep = Annotated[Service, Depends(get_service)]


def client_identity(request: Request, x_client_id: Annotated[str | None, Header()] = None) -> str:
    """``<X-Client-Id>@<remote host>``; the id is chosen by the client (e.g. one per tab)."""
    if x_client_id is not None and not CLIENT_ID.match(x_client_id):
        raise HTTPException(422, "X-Client-Id must be 1-64 characters of [A-Za-z0-9_.@:-]")
    host = request.client.host if request.client else "unknown"
    return f"{x_client_id or 'anon'}@{host}"


ClientDep = Annotated[str, Depends(client_identity)]


def require_token(
    settings: SettingsDep, client: ClientDep, authorization: Annotated[str | None, Header()] = None
) -> str:
    """Control endpoints need ``Authorization: Bearer <token>`` when a token is configured."""
    expected = settings.token_value
    if expected is None:
        return client
    scheme, _, given = (authorization or "").partition(" ")
    if scheme.lower() != "bearer" or not secrets.compare_digest(given.encode(), expected.encode()):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "a valid bearer token is required for control (viewers are read-only)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return client


AuthedDep = Annotated[str, Depends(require_token)]


def require_control(service: ServiceDep, client: AuthedDep) -> str:
    """Token (if configured) and the control lease; returns the client identity."""
    lease = service.lease.state
    if lease.holder != client:
        reason = (
            f"control lease held by {lease.holder}; POST /api/lease with takeover=true"
            if lease.holder
            else "no control lease: POST /api/lease first"
        )
        raise HTTPException(status.HTTP_403_FORBIDDEN, reason)
    return client


ControlDep = Annotated[str, Depends(require_control)]
