"""Service settings, read from ``GRANFLOW_*`` environment variables or given in Python."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings"]


class Settings(BaseSettings):
    """Where the service listens, where it keeps runs, who runs jobs and what it accepts.

    Every field can be set from the environment with the ``GRANFLOW_`` prefix, e.g.
    ``GRANFLOW_DATA_DIR``, ``GRANFLOW_WORKERS``, ``GRANFLOW_DASK_SCHEDULER``,
    ``GRANFLOW_API_TOKEN``.
    """

    model_config = SettingsConfigDict(env_prefix="GRANFLOW_", extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    """Interface uvicorn binds to."""
    port: Annotated[int, Field(ge=0, le=65535)] = 8000
    """TCP port uvicorn listens on."""
    data_dir: Path = Path("granflow-data")
    """Directory holding the job store (``jobs.sqlite``) and run files (``runs/<id>.h5``);
    made absolute (from the working directory) when the settings are created, so every
    worker writes where the server reads."""
    workers: Annotated[int, Field(ge=1, le=256)] = 2
    """Local worker processes (ignored when a Dask scheduler is given)."""
    worker_threads: Annotated[int, Field(ge=1, le=256)] | None = None
    """numba threads per local worker (default: cores / workers, at least 1)."""
    dask_scheduler: str | None = None
    """Address of a Dask distributed scheduler, e.g. ``tcp://10.0.0.5:8786``; jobs then
    run on its workers, which must see ``data_dir`` at the same path."""
    dask_slots: Annotated[int, Field(ge=1, le=4096)] | None = None
    """Jobs running at once on the Dask cluster (default: its total worker threads)."""
    api_token: SecretStr | None = None
    """When set, every endpoint except ``/healthz`` requires ``Authorization: Bearer <token>``."""
    requeue_interrupted: bool = False
    """On start-up, put jobs a crash left ``running`` back in the queue instead of marking
    them ``interrupted`` (their run file is then rewritten from t = 0)."""
    session_idle_timeout: Annotated[float, Field(gt=0.0)] = 600.0
    """Seconds after which an unused session is closed."""
    session_warm_hosts: Annotated[int, Field(ge=0, le=64)] = 1
    """Session host processes kept started (numba's thread pool up, the envs imported) for the
    next session creations; each one taken is replaced. 0 starts a host per creation."""
    max_cells: Annotated[int, Field(ge=1)] = 4_000_000
    """Largest continuum compute grid (cells) and observation grid a job may ask for."""
    max_particles: Annotated[int, Field(ge=1)] = 2_000_000
    """Largest estimated DEM particle count a job may ask for."""
    max_t_end: Annotated[float, Field(gt=0.0)] = 20.0
    """Longest simulated time a job may ask for, s."""
    max_frames: Annotated[int, Field(ge=1)] = 20_000
    """Most frames (t_end / output_interval) a job may ask for."""
    max_queued_jobs: Annotated[int, Field(ge=1)] = 1000
    """Most jobs waiting in the queue; further submissions get 429."""
    max_sessions: Annotated[int, Field(ge=1)] = 16
    """Most open sessions; further creations get 429."""
    max_sweep_points: Annotated[int, Field(ge=1)] = 1000
    """Most points one sweep may expand to."""
    max_sweep_obstacles: Annotated[int, Field(ge=1)] = 20_000
    """Most obstacles one sweep may carry in all its points together (each is checked for
    overlaps when the sweep is created and read back with every listing of it)."""
    max_sweep_bytes: Annotated[int, Field(ge=1024)] = 10_000_000
    """Most bytes of job spec (scene and config as JSON) one sweep may expand to in all its
    points together, counted before any point is built: each point as the base's spec plus
    the point's own changes. Bounds what a small sweep of a large scene stores and lists."""
    max_request_bytes: Annotated[int, Field(ge=1024)] = 1_000_000
    """Largest request body, bytes; larger ones get 413 before they are read."""
    request_read_timeout: Annotated[float, Field(gt=0.0, le=3600.0)] = 10.0
    """Seconds a client has to send a whole request (headers and body) once it has started,
    or once it has connected; the connection is closed after that."""
    allowed_hosts: list[str] = ["127.0.0.1", "localhost", "::1"]
    """Host names (``Host`` header, port ignored) the server answers; others get 400, so a
    web page on a foreign domain that resolves to this machine (DNS rebinding) is refused.
    ``*.example.org`` matches subdomains, ``*`` any host. Set it when serving beyond
    loopback, e.g. ``GRANFLOW_ALLOWED_HOSTS='["sim.example.org"]'``."""
    cors_origins: list[str] = []
    """Origins (``https://app.example.org``) whose pages may call the API from a browser;
    requests carrying any other ``Origin`` than the server's own get 403."""
    disk_reserve_bytes: Annotated[int, Field(ge=0)] = 32 * 2**20
    """Free disk kept in the data directory beyond every run file's estimated size: a job is
    refused (or fails before starting) when its run file would eat into it, and running jobs
    are stopped (failed, reason given) when free space falls below it, so that the job store
    can always record what happened."""

    @field_validator("data_dir", mode="after")
    @classmethod
    def _absolute(cls, data_dir: Path) -> Path:
        return data_dir.expanduser().resolve()

    @property
    def numba_threads(self) -> int:
        """numba threads per worker: ``worker_threads``, or cores / workers (at least 1)."""
        return self.worker_threads or max(1, (os.cpu_count() or 1) // self.workers)

    @property
    def store_path(self) -> Path:
        return self.data_dir / "jobs.sqlite"

    @property
    def runs_dir(self) -> Path:
        return self.data_dir / "runs"
