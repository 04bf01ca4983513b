"""The granflow HTTP service: jobs, live streams, sessions and sweeps over FastAPI."""

from .app import create_app
from .settings import Settings

__all__ = ["Settings", "create_app"]
