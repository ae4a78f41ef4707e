"""The FastAPI service: ``create_app(settings, rig=None)`` builds the app; see :mod:`.app`."""

from backend.service.app import create_app

__all__ = ["create_app"]
