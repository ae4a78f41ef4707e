"""Dependencies (``Annotated`` aliases): settings, service, client identity, auth, lease.

Identity: a request carrying a named token (``PARKOUR_TOKENS``) *is* that name, whatever its
``X-Client-Id``; anyone else is ``<X-Client-Id>@<remote host>`` (a per-tab id of the client's
choosing, with no claim to a named operator's identity).  Wrong tokens are counted per remote
host; past ``auth_failures_per_min`` the host gets 429 until its allowance refills, and the
moment it is throttled is an event.
"""

from __future__ import annotations

import logging
import re
import secrets
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request, status

from backend.messages import EventKind, Severity
from backend.service.core import Service
from backend.service.limits import FailureThrottle
from backend.settings import Settings, get_settings

log = logging.getLogger(__name__)
SettingsDep = Annotated[Settings, Depends(get_settings)]
CLIENT_ID = re.compile(r"^[\w.@:-]{1,64}$", re.ASCII)
AuthorizationHeader = Annotated[str | None, Header()]


def get_service(request: Request) -> Service:
    service: Service = request.app.state.service
    return service


ServiceDep = Annotated[Service, Depends(get_service)]


def _bearer(authorization: str | None) -> bytes | None:
    scheme, _, given = (authorization or "").partition(" ")
    return given.encode("utf-8", "replace") if scheme.lower() == "bearer" else None


def token_name(settings: Settings, authorization: str | None) -> str | None:
    """The operator name whose ``PARKOUR_TOKENS`` entry this bearer token is, if any."""
    given = _bearer(authorization)
    if given is None:
        return None
    found = None
    for token, name in settings.named_tokens.items():  # compare with every one: no early exit
        if secrets.compare_digest(given, token.encode()):
            found = name
    return found


def _remote(request: Request) -> str:
    return request.client.host if request.client else "unknown"


def client_identity(
    request: Request,
    settings: SettingsDep,
    x_client_id: Annotated[str | None, Header()] = None,
    authorization: AuthorizationHeader = None,
) -> str:
    """A named token's name, else ``<X-Client-Id>@<remote host>``."""
    if x_client_id is not None and not CLIENT_ID.match(x_client_id):
        raise HTTPException(422, "X-Client-Id must be 1-64 characters of [A-Za-z0-9_.@:-]")
    name = token_name(settings, authorization)
    if name is not None:
        return name
    return f"{x_client_id or 'anon'}@{_remote(request)}"


ClientDep = Annotated[str, Depends(client_identity)]
#: What a route with :data:`ClientDep` may answer for it: a malformed ``X-Client-Id``.
CLIENT_STATUSES = (422,)


def _valid_token(settings: Settings, authorization: str | None) -> bool:
    if token_name(settings, authorization) is not None:
        return True
    expected, given = settings.token_value, _bearer(authorization)
    return (
        expected is not None
        and given is not None
        and secrets.compare_digest(given, expected.encode())
    )


def require_token(
    request: Request,
    settings: SettingsDep,
    client: ClientDep,
    authorization: AuthorizationHeader = None,
) -> str:
    """Control endpoints need ``Authorization: Bearer <token>`` when a token is configured."""
    if not settings.auth_required:
        return client
    throttle: FailureThrottle = request.app.state.auth_throttle
    remote = _remote(request)
    if throttle.throttled(remote):
        raise HTTPException(
            status.HTTP_429_TOO_MANY_REQUESTS,
            "too many wrong tokens from this address; try again in a minute",
            headers={"Retry-After": "60"},
        )
    if _valid_token(settings, authorization):
        return client
    if throttle.fail(remote):
        _log_throttled(request, remote, settings.auth_failures_per_min)
    raise HTTPException(
        status.HTTP_401_UNAUTHORIZED,
        "a valid bearer token is required for control (viewers are read-only)",
        headers={"WWW-Authenticate": "Bearer"},
    )


def _log_throttled(request: Request, remote: str, per_min: float) -> None:
    message = f"wrong bearer tokens from {remote}: throttled (over {per_min:g}/min)"
    try:
        service = get_service(request)
        service.runner.event(EventKind.AUTH_THROTTLED, Severity.WARNING, message, remote)
        log.warning("%s", message)
    except Exception as exc:  # a failing event log never lets the guessing through
        log.error("%s (event not stored: %s)", message, exc)


AuthedDep = Annotated[str, Depends(require_token)]
#: What a route with :data:`AuthedDep` may answer for it: no or wrong token, throttled.
AUTHED_STATUSES = (*CLIENT_STATUSES, 401, 429)


def require_control(service: ServiceDep, client: AuthedDep) -> str:
    """Token (if configured) and the control lease, which this request renews."""
    if not service.lease.touch(client):
        holder = service.lease.state.holder
        reason = (
            f"control lease held by {holder}; POST /api/lease with takeover=true"
            if holder
            else "no control lease: POST /api/lease first"
        )
        raise HTTPException(status.HTTP_403_FORBIDDEN, reason)
    return client


ControlDep = Annotated[str, Depends(require_control)]
#: What a route with :data:`ControlDep` may answer for it: the token's, and no lease.
CONTROL_STATUSES = (*AUTHED_STATUSES, 403)
