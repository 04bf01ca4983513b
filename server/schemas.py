"""Request and response bodies of the granflow HTTP API (pydantic v2, reusing ``solvers.Scene``)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from solvers import PRESETS, InletSwitch, Scene, config_model, preset

__all__ = [
    "FIELD_NAMES",
    "TERMINAL_STATES",
    "EncodedArray",
    "ErrorBody",
    "FrameEvent",
    "Grid",
    "JobList",
    "JobRequest",
    "JobSpec",
    "JobStatus",
    "ResetRequest",
    "ResetResponse",
    "SessionCreate",
    "SessionInfo",
    "StepRequest",
    "StepResponse",
    "StreamEnd",
    "SweepRequest",
    "SweepRow",
    "SweepStatus",
]

FIELD_NAMES = ("h", "u", "v")
TERMINAL_STATES = frozenset({"done", "failed", "cancelled", "interrupted"})

FieldName = Literal["h", "u", "v"]
JobState = Literal["queued", "running", "done", "failed", "cancelled", "interrupted"]
SolverKind = Literal["continuum", "dem", "lammps"]


class _Body(BaseModel):
    """Request bodies: unknown fields, NaN and infinities are rejected."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ErrorBody(BaseModel):
    """Every 4xx/5xx answer: ``detail`` says what was wrong (and which field or limit)."""

    detail: Any


# -- jobs -----------------------------------------------------------------------


class JobRequest(_Body):
    """A simulation to run: a scene (inline or a preset name), a solver and its config.

    ``t_end``, ``output_interval`` and ``inlet_schedule`` override the scene's values.
    ``fields`` are the fields streamed by default (the run file always holds h, u, v).
    """

    scene: Scene | None = None
    preset: str | None = Field(default=None, description=f"one of {sorted(PRESETS)}")
    solver: SolverKind = "continuum"
    config: dict[str, Any] = Field(
        default_factory=dict, description="solver config (ContinuumConfig or DEMConfig fields)"
    )
    inlet_schedule: list[InletSwitch] | None = None
    t_end: Annotated[float, Field(gt=0.0, le=1e4)] | None = None
    """End time, s."""
    output_interval: Annotated[float, Field(gt=0.0, le=1e4)] | None = None
    """Simulated time between frames, s."""
    fields: list[FieldName] = Field(default_factory=lambda: list(FIELD_NAMES), min_length=1)

    @model_validator(mode="after")
    def _one_source(self) -> JobRequest:
        if (self.scene is None) == (self.preset is None):
            raise ValueError("give exactly one of 'scene' (a Scene object) or 'preset' (a name)")
        if self.preset is not None and self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; known presets: {', '.join(sorted(PRESETS))}")
        return self

    def resolve(self) -> JobSpec:
        """The fully specified job; raises ValueError naming the offending field."""
        scene = self.scene if self.scene is not None else preset(self.preset)
        overrides = {
            name: getattr(self, name)
            for name in ("t_end", "output_interval", "inlet_schedule")
            if getattr(self, name) is not None
        }
        if overrides:
            data = scene.model_dump() | {
                k: (v if k != "inlet_schedule" else [s.model_dump() for s in v]) for k, v in overrides.items()
            }
            scene = Scene.model_validate(data)
        try:
            model = config_model(self.solver)
        except ImportError:
            raise ValueError(f"solver {self.solver!r} is not available on this server") from None
        config = model.model_validate(self.config)
        return JobSpec(
            solver=self.solver,
            scene=scene,
            config=config.model_dump(mode="json"),
            fields=list(dict.fromkeys(self.fields)),
        )


class JobSpec(BaseModel):
    """A resolved job as stored and handed to a worker."""

    solver: SolverKind
    scene: Scene
    config: dict[str, Any]
    fields: list[FieldName]


class JobStatus(BaseModel):
    """Where a job stands."""

    id: str
    status: JobState
    solver: SolverKind
    scene: str = Field(description="scene name")
    sweep_id: str | None = None
    created_at: float = Field(description="submission time, Unix seconds")
    t: float = Field(description="simulated time reached, s")
    t_end: float = Field(description="simulated end time, s")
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


class Grid(BaseModel):
    """Cell-centre coordinates x (nx,) and y (ny,), m, and the obstacle mask (ny, nx) of a run."""

    x: EncodedArray
    y: EncodedArray
    solid: EncodedArray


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


# -- sessions ---------------------------------------------------------------------


class SessionCreate(_Body):
    env_id: str = Field(description="a registered granflow env, e.g. granflow/Chute-v0", max_length=200)
    kwargs: dict[str, Any] = Field(default_factory=dict, description="keyword arguments of gymnasium.make")


class SessionInfo(BaseModel):
    id: str
    env_id: str
    observation_space: dict[str, Any]
    action_space: dict[str, Any]
    metadata: dict[str, Any]
    idle_timeout: float = Field(description="seconds of inactivity before the session is closed")


class ResetRequest(_Body):
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] | None = None
    options: dict[str, Any] | None = None


class ResetResponse(BaseModel):
    observation: Any
    info: dict[str, Any]


class StepRequest(_Body):
    action: Any = Field(description="a number, a list, or an EncodedArray {shape, dtype, data}")


class StepResponse(BaseModel):
    observation: Any
    reward: float | None
    terminated: bool
    truncated: bool
    info: dict[str, Any]


# -- sweeps -----------------------------------------------------------------------


class SweepRequest(_Body):
    """One job per point: ``base`` with scene fields replaced.

    Keys are dotted scene paths, e.g. ``"obstacles.0.center"`` or ``"inlet.h0"``.
    ``grid`` takes the Cartesian product of its value lists; ``points`` lists the
    replacements one by one. ``objective`` names the diagnostic reported per point.
    """

    base: JobRequest
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] | None = None
    points: list[dict[str, Any]] | None = None
    objective: str = Field(default="ssd_over_d", max_length=100)

    @model_validator(mode="after")
    def _one_kind(self) -> SweepRequest:
        if (self.grid is None) == (self.points is None):
            raise ValueError("give exactly one of 'grid' or 'points'")
        if self.points is not None and not self.points:
            raise ValueError("points must hold at least one point")
        return self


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
