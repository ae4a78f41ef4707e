"""Turn the loop's domain exceptions into HTTP errors with a clear reason.

Only the loop's :class:`~backend.loop.contract.OperatorError`s, :class:`ActionRejected` and a
runner that does not answer are mapped; any other exception is a programming error and reaches
the client as a 500, with its traceback in the log, never as a plausible 404 or 422.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from fastapi import HTTPException

from backend.loop.contract import OperatorError, SelectionError, UnknownObstacle
from backend.loop.status import ActionRejected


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
