"""Turn runner-side exceptions into HTTP errors with a clear reason."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from fastapi import HTTPException

from backend.loop.contract import SelectionError
from backend.loop.status import ActionRejected


@contextmanager
def http_errors() -> Iterator[None]:
    """SelectionError/ValueError/IndexError → 422, KeyError → 404, ActionRejected → 409."""
    try:
        yield
    except ActionRejected as exc:
        raise HTTPException(409, str(exc)) from exc
    except SelectionError as exc:
        raise HTTPException(422, str(exc) or "no robot near that point") from exc
    except KeyError as exc:
        raise HTTPException(404, f"unknown id {exc.args[0] if exc.args else ''}") from exc
    except (ValueError, IndexError) as exc:
        raise HTTPException(422, str(exc)) from exc
    except TimeoutError as exc:
        raise HTTPException(503, "the runner did not answer in time") from exc
