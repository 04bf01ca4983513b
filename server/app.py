"""The FastAPI application: ``create_app(settings)`` wires the store, the workers and the routes."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from solvers.runfile import granflow_version

from .auth import require_token
from .datadir import DataDirLock
from .deps import Services
from .dispatcher import Dispatcher
from .routers import jobs, scenes, sessions, sweeps
from .runfiles import RunReaders, seal
from .sessions import SessionManager
from .settings import Settings
from .shutdown import on_exit_signals
from .store import JobStore
from .workers import make_backend

__all__ = ["create_app"]

log = logging.getLogger("granflow.server")

_STATIC = Path(__file__).parent / "static"
"""The live page's HTML, JavaScript and CSS (served at ``/`` and ``/static``)."""

_REAP_PERIOD = 5.0
"""Seconds between sweeps for idle sessions."""


def create_app(settings: Settings | None = None) -> FastAPI:
    """The granflow service for ``settings`` (default: from ``GRANFLOW_*`` environment variables).

    The data directory is locked (DataDirInUseError if another server holds it) and the
    job store opened (jobs a crash left running are settled) here; the dispatcher starts
    with the app's lifespan and stops with it, and a SIGINT/SIGTERM ends streams and
    stops jobs at once.
    """
    settings = settings or Settings()
    data_lock = DataDirLock(settings.data_dir)
    store = JobStore(settings.store_path)
    readers = RunReaders()
    dispatcher = Dispatcher(store, make_backend(settings), settings.runs_dir, readers)
    settled = store.recover(requeue=settings.requeue_interrupted)
    for job_id in settled if settings.dask_scheduler else []:
        # a Dask task outlives the server: tell it to stop (a re-run waits for it to end)
        dispatcher.backend.cancel(job_id)
    for job_id in settled if not settings.requeue_interrupted else []:
        # the writer died mid-run: its last frame may be partial, keep the ones before it
        path = dispatcher.run_path(job_id)
        frames, t = readers.frames_on_disk(path, writer_active=True)
        if path.is_file():
            seal(path, frames)
        store.record_frames(job_id, t, frames)
    if settled:
        log.warning(
            "%d job(s) were running when the server last stopped: %s",
            len(settled),
            "re-queued" if settings.requeue_interrupted else "marked interrupted",
        )
    services = Services(
        settings=settings,
        store=store,
        dispatcher=dispatcher,
        sessions=SessionManager(settings.max_sessions, settings.session_idle_timeout),
        readers=readers,
    )

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        dispatcher.start()
        reaper = asyncio.create_task(_reap_sessions(services.sessions))
        try:
            with on_exit_signals(lambda: (readers.closing.set(), dispatcher.shutting_down())):
                yield
        finally:
            reaper.cancel()
            services.sessions.close_all()
            dispatcher.stop()
            store.close()
            data_lock.release()

    # only a server with a token documents (and enforces) bearer security
    protected = [Depends(require_token)] if settings.api_token is not None else []
    app = FastAPI(
        title="granflow",
        version=granflow_version(),
        lifespan=lifespan,
        description="Granular chute flow simulations over HTTP: jobs, live frame streams, "
        "Gymnasium sessions and sweeps. SI units throughout.",
        openapi_url=None,
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.services = services
    app.add_exception_handler(RequestValidationError, _invalid_request)
    for module in (jobs, sweeps, sessions, scenes):
        app.include_router(module.router, dependencies=protected)

    # the live page: static files, no token (its API calls carry the token the user enters)
    app.mount("/static", StaticFiles(directory=_STATIC), name="static")

    @app.get("/", include_in_schema=False)
    def live_page() -> FileResponse:
        return FileResponse(_STATIC / "index.html", media_type="text/html")

    @app.get("/healthz", tags=["service"])
    def healthz() -> dict[str, str]:
        """Liveness probe; never needs a token."""
        return {"status": "ok"}

    @app.get("/openapi.json", include_in_schema=False, dependencies=protected)
    def openapi() -> dict[str, Any]:
        return app.openapi()

    @app.get("/docs", include_in_schema=False, dependencies=protected)
    def docs() -> HTMLResponse:
        return get_swagger_ui_html(openapi_url="/openapi.json", title="granflow API")

    return app


async def _invalid_request(request: Request, exc: RequestValidationError) -> JSONResponse:
    """422 naming each invalid field; the offending input is not echoed (it may hold NaN)."""
    detail = [{"loc": list(e["loc"]), "msg": e["msg"], "type": e["type"]} for e in exc.errors()]
    return JSONResponse({"detail": detail}, status_code=422)


async def _reap_sessions(manager: SessionManager) -> None:
    while True:
        await asyncio.sleep(_REAP_PERIOD)
        closed = await asyncio.to_thread(manager.reap)
        if closed:
            log.info("closed %d idle session(s)", closed)
