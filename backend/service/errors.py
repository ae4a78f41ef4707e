"""Turn the loop's domain exceptions into HTTP errors with a clear reason, and document every
error status a route can answer (:func:`documented`, for ``responses=``).

Only the loop's :class:`~backend.loop.contract.OperatorError`s, :class:`ActionRejected` and a
runner that does not answer are mapped; any other exception is a programming error and reaches
the client as a 500, with its traceback in the log, never as a plausible 404 or 422.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from fastapi import HTTPException

from backend.loop.contract import OperatorError, SelectionError, UnknownObstacle
from backend.loop.status import ActionRejected
from backend.service.responses import ErrorBody, ValidationErrorBody

#: What a runner action (:func:`http_errors`) may answer besides success.
ACTION_STATUSES = (409, 422, 503)
#: What every request may answer: the Host guard (``backend/service/limits.py``).
GUARD_STATUSES = (400,)
#: What a request with a body may answer besides its own statuses.
BODY_STATUSES = (413, 422)
#: What a state-changing request may answer: the cross-site guard, or the lease.
WRITE_STATUSES = (403,)

STATUS_DOCS: dict[int, str] = {
    400: "The Host header names no host this server serves (PARKOUR_ALLOWED_HOSTS).",
    401: "No or wrong bearer token (control needs one when a token is configured).",
    403: "Another client holds the control lease, none is held, or a cross-site request.",
    404: "No such run, obstacle, video segment, frame archive or frame.",
    409: "Conflicts with the runner's state (E-stop latched, a run active or not, shutdown), "
    "or the rig lacks the device (no pump).",
    413: "The request body is larger than PARKOUR_MAX_REQUEST_BYTES.",
    422: "Invalid input: malformed, out of range, unknown fields, or not applicable now.",
    429: "Too many wrong tokens from this address: retry after Retry-After [s].",
    503: "The runner did not answer in time, no camera frame has arrived yet, or the pump "
    "refused or did not answer.",
    507: "The data disk refused the file (full, read-only): nothing was kept.",
}


def documented(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` for these error statuses: a description and the error body of each
    (always ``{"detail": …}``; a 422 may list pydantic's issues)."""
    return {
        status: {
            "model": ValidationErrorBody if status == 422 else ErrorBody,
            "description": STATUS_DOCS[status],
        }
        for status in sorted(set(statuses))
    }


@contextmanager
def http_errors() -> Iterator[None]:
    """UnknownObstacle → 404, ActionRejected → 409, other OperatorErrors → 422, no answer → 503."""
    try:
        yield
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc
    except UnknownObstacle as exc:
        raise HTTPException(404, str(exc)) from exc
    except SelectionError as exc:
        raise HTTPException(422, str(exc) or "no robot near that point") from exc
    except OperatorError as exc:
        raise HTTPException(422, str(exc)) from exc
    except TimeoutError as exc:
        raise HTTPException(503, "the runner did not answer in time") from exc
