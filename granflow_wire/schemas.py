"""Response bodies of the granflow HTTP API, job states and the names both sides use."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from solvers.registry import SOLVER_KINDS

__all__ = [
    "FIELD_NAMES",
    "JOB_STATES",
    "STREAM_FIELD_NAMES",
    "TERMINAL_STATES",
    "EncodedArray",
    "ErrorBody",
    "FieldName",
    "FrameEvent",
    "Grid",
    "GridObstacle",
    "JobList",
    "JobState",
    "JobStatus",
    "NDJSONEnd",
    "ResetResponse",
    "SessionInfo",
    "SolverKind",
    "StepResponse",
    "StreamEnd",
    "StreamFieldName",
    "SweepRow",
    "SweepStatus",
]

FIELD_NAMES = ("h", "u", "v")
STREAM_FIELD_NAMES = (*FIELD_NAMES, "surface_height", "solid_fraction")
"""Fields a stream can send: every run's h, u, v and the DEM's extra per-frame fields."""
JOB_STATES = ("queued", "running", "done", "failed", "cancelled", "interrupted")
TERMINAL_STATES = frozenset({"done", "failed", "cancelled", "interrupted"})

FieldName = Literal[FIELD_NAMES]  # type: ignore[valid-type]  # pydantic reads the tuple; mypy needs literals
StreamFieldName = Literal[STREAM_FIELD_NAMES]  # type: ignore[valid-type]  # pydantic reads the tuple; mypy needs literals
JobState = Literal[JOB_STATES]  # type: ignore[valid-type]  # pydantic reads the tuple; mypy needs literals
SolverKind = Literal[SOLVER_KINDS]  # type: ignore[valid-type]  # pydantic reads the tuple; mypy needs literals
"""The solver kinds of :data:`solvers.registry.SOLVERS`."""


class ErrorBody(BaseModel):
    """Every 4xx/5xx answer: ``detail`` says what was wrong (and which field or limit)."""

    detail: Any


class JobStatus(BaseModel):
    """Where a job stands."""

    id: str
    status: JobState
    solver: SolverKind | None = Field(description="null when the job's stored record is unreadable")
    scene: str = Field(description="scene name")
    sweep_id: str | None = None
    created_at: float = Field(description="submission time, Unix seconds")
    t: float = Field(description="simulated time reached, s")
    t_end: float | None = Field(description="simulated end time, s; null when the job's stored record is unreadable")
    progress: float = Field(ge=0.0, le=1.0, description="t / t_end")
    frames: int = Field(ge=0, description="frames on disk")
    wall_time: float | None = Field(default=None, description="seconds since the job started running")
    error: str | None = None
    summary: dict[str, float | None] | None = Field(
        default=None, description="V_pa and diagnostics of the last frame (null where undefined)"
    )


class JobList(BaseModel):
    jobs: list[JobStatus]


class EncodedArray(BaseModel):
    """A numpy array: raw little-endian bytes, base64-encoded."""

    model_config = ConfigDict(extra="forbid")

    shape: list[Annotated[int, Field(ge=0)]]
    dtype: str = Field(description="numpy dtype string, e.g. '<f4'")
    data: str = Field(description="base64 of the array's bytes in C order")


class GridObstacle(BaseModel):
    """One obstacle's cross-section as the scene gives it, m: a cylinder's ``center`` and
    ``diameter``, or a polygon's ``vertices`` (counter-clockwise)."""

    shape: Literal["cylinder", "polygon"]
    center: tuple[float, float] | None = None
    diameter: float | None = None
    vertices: list[tuple[float, float]] | None = None


class Grid(BaseModel):
    """Cell-centre coordinates x (nx,) and y (ny,), m, and the obstacle mask (ny, nx) of a
    run; the obstacles' shapes and the per-frame fields the run file holds (what a stream of
    this run can send)."""

    x: EncodedArray
    y: EncodedArray
    solid: EncodedArray
    obstacles: list[GridObstacle] = Field(default_factory=list, description="the scene's obstacles, in scene order")
    fields: list[StreamFieldName] = Field(default_factory=lambda: list(FIELD_NAMES),
                                          description="per-frame fields in the run file")


class FrameEvent(BaseModel):
    """One frame of a run, as streamed (SSE ``event: frame`` data, or one NDJSON line)."""

    index: int = Field(ge=0, description="frame number in the run file (the SSE event id)")
    t: float
    V_pa: float | None
    inlet: bool
    diagnostics: dict[str, float | None]
    fields: dict[str, EncodedArray]


class StreamEnd(BaseModel):
    """Last event of a stream (SSE ``event: end``; NDJSON line ``{"end": {...}}``)."""

    status: JobState
    frames: int
    error: str | None = None


class NDJSONEnd(BaseModel):
    """The last line of an NDJSON stream."""

    end: StreamEnd


class SessionInfo(BaseModel):
    id: str
    env_id: str
    observation_space: dict[str, Any]
    action_space: dict[str, Any]
    metadata: dict[str, Any]
    idle_timeout: float = Field(description="seconds of inactivity before the session is closed")


class ResetResponse(BaseModel):
    observation: Any
    info: dict[str, Any]


class StepResponse(BaseModel):
    observation: Any
    reward: float | None
    terminated: bool
    truncated: bool
    info: dict[str, Any]


class SweepRow(BaseModel):
    index: int
    job_id: str
    status: JobState
    params: dict[str, Any]
    objective: float | None
    diagnostics: dict[str, float | None] | None


class SweepStatus(BaseModel):
    id: str
    objective: str
    counts: dict[str, int] = Field(description="jobs per status")
    rows: list[SweepRow]
