"""Request bodies of the granflow HTTP API and the stored job spec; the response bodies
the client shares live in :mod:`granflow_wire.schemas` and are re-exported here."""

from __future__ import annotations

import inspect
import json
import typing
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

import gymnasium
from gymnasium.envs.registration import load_env_creator
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    TypeAdapter,
    ValidationError,
    model_validator,
)

from granflow_wire.schemas import (
    FIELD_NAMES,
    JOB_STATES,
    TERMINAL_STATES,
    EncodedArray,
    ErrorBody,
    FieldName,
    FrameEvent,
    Grid,
    JobList,
    JobState,
    JobStatus,
    NDJSONEnd,
    ResetResponse,
    SessionInfo,
    SolverKind,
    StepResponse,
    StreamEnd,
    SweepRow,
    SweepStatus,
)
from solvers import PRESETS, InletSwitch, Scene, preset
from solvers.diagnostics import DIAGNOSTIC_NAMES
from solvers.errors import GranflowError
from solvers.overrides import SceneOverrideError, override_scene
from solvers.registry import SOLVER_KINDS, SOLVERS, config_model
from solvers.scene import MAX_OBSTACLES

__all__ = [
    "ENV_NAMESPACE",
    "FIELD_NAMES",
    "JOB_STATES",
    "OBJECTIVES",
    "TERMINAL_STATES",
    "EncodedArray",
    "EnvRun",
    "ErrorBody",
    "FieldName",
    "FrameEvent",
    "Grid",
    "JobList",
    "JobRequest",
    "JobSpec",
    "JobState",
    "JobStatus",
    "NDJSONEnd",
    "RequestError",
    "ResetRequest",
    "ResetResponse",
    "SessionCreate",
    "SessionInfo",
    "SolverConfig",
    "SolverKind",
    "StepRequest",
    "StepResponse",
    "StreamEnd",
    "SweepRequest",
    "SweepRow",
    "SweepStatus",
    "granflow_env_ids",
    "resolve_env_kwargs",
    "resolve_scene",
    "strict_config",
]

OBJECTIVES = ("V_pa", "V_pa_wet", *DIAGNOSTIC_NAMES, "mass", "mass_in", "mass_out")
"""Diagnostics every solver reports, so a sweep may report any of them per point."""

PresetName = Literal[tuple(sorted(PRESETS))]
Key = Annotated[str, Field(min_length=1, max_length=200)]
"""A field name or dotted scene path in a request."""


class RequestError(GranflowError, ValueError):
    """A request that names something invalid; ``errors`` are pydantic-style errors whose
    ``loc`` starts at the request body."""

    def __init__(self, errors: list[dict[str, Any]]):
        super().__init__("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors))
        self.errors = errors


def _errors(exc: ValidationError, *prefix: str | int) -> list[dict[str, Any]]:
    return [
        {"loc": [*prefix, *e["loc"]], "msg": e["msg"], "type": e["type"]}
        for e in exc.errors(include_url=False, include_context=False, include_input=False)
    ]


def strict_config(kind: str, config: dict[str, Any], *prefix: str | int) -> BaseModel:
    """``config`` validated strictly into solver ``kind``'s config model; RequestError whose
    locations start with ``prefix`` (e.g. ``("config",)``)."""
    infinite = []
    for name, value in config.items():
        try:
            json.dumps(value, allow_nan=False)
        except ValueError:
            infinite.append({"loc": [*prefix, name], "msg": "Input should be a finite number", "type": "finite_number"})
    if infinite:
        raise RequestError(infinite)
    try:
        return config_model(kind).model_validate_json(json.dumps(config, allow_nan=False), strict=True)
    except ValidationError as exc:
        raise RequestError(_errors(exc, *prefix)) from None


def resolve_scene(scene: Any, *prefix: str | int) -> Scene:
    """A preset name or a JSON scene object validated strictly (never a file: no request
    value may name a path); RequestError at ``prefix`` otherwise."""
    if isinstance(scene, str):
        if scene not in PRESETS:
            raise RequestError([{"loc": list(prefix), "type": "enum",
                                 "msg": f"must be a preset name ({', '.join(sorted(PRESETS))}) "
                                        "or a Scene object; the server reads no files named in requests"}])
        return preset(scene)
    try:
        return Scene.model_validate_json(json.dumps(scene, allow_nan=False), strict=True)
    except ValidationError as exc:
        raise RequestError(_errors(exc, *prefix)) from None
    except (TypeError, ValueError) as exc:
        raise RequestError([{"loc": list(prefix), "msg": str(exc), "type": "json_type"}]) from None


class _Body(BaseModel):
    """Request bodies: unknown fields, NaN and infinities are rejected."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# -- jobs -----------------------------------------------------------------------


def _config_kind(config: Any) -> str | None:
    for name, kind in SOLVERS.items():
        if isinstance(config, kind.config_model()):
            return name
    return None


SolverConfig = Annotated[
    Union[tuple(Annotated[SOLVERS[k].config_model(), Tag(k)] for k in SOLVER_KINDS)],  # noqa: UP007
    Discriminator(_config_kind),
]
"""The config model of one solver kind, tagged with the kind's name."""


class JobSpec(BaseModel):
    """A resolved job as stored and handed to a worker; ``config`` is the config model of
    the kind ``solver`` names (a stored ``{"solver", "config": {...}}`` is read into it)."""

    solver: SolverKind
    scene: Scene
    config: SolverConfig
    fields: list[FieldName]

    @model_validator(mode="before")
    @classmethod
    def _config_of_kind(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("config"), dict) and data.get("solver") in SOLVERS:
            data = dict(data, config=config_model(data["solver"]).model_validate(data["config"]))
        return data


class JobRequest(_Body):
    """A simulation to run: a scene (inline or a preset name), a solver and its config.

    ``t_end``, ``output_interval`` and ``inlet_schedule`` override the scene's values.
    ``fields`` are the fields streamed by default (the run file always holds h, u, v).
    """

    scene: Scene | None = None
    preset: PresetName | None = None
    solver: SolverKind = "continuum"
    config: dict[Key, Any] = Field(
        default_factory=dict,
        description="fields of the solver's config: " + ", ".join(
            f"{SOLVERS[k].config_model().__name__} for {k!r}" for k in SOLVER_KINDS),
    )
    inlet_schedule: Annotated[list[InletSwitch], Field(max_length=1000)] | None = None
    t_end: Annotated[float, Field(gt=0.0, le=1e4)] | None = None
    """End time, s."""
    output_interval: Annotated[float, Field(gt=0.0, le=1e4)] | None = None
    """Simulated time between frames, s."""
    fields: list[FieldName] = Field(default_factory=lambda: list(FIELD_NAMES), min_length=1, max_length=3)

    # the rule of _one_source, for clients that validate against the OpenAPI schema
    model_config = ConfigDict(json_schema_extra={"oneOf": [
        {"required": ["scene"], "properties": {"scene": {"type": "object"}, "preset": {"type": "null"}}},
        {"required": ["preset"], "properties": {"preset": {"type": "string"}, "scene": {"type": "null"}}},
    ]})

    @model_validator(mode="after")
    def _one_source(self) -> JobRequest:
        if (self.scene is None) == (self.preset is None):
            raise ValueError("give exactly one of 'scene' (a Scene object) or 'preset' (a name)")
        return self

    def resolve(self) -> JobSpec:
        """The fully specified job; raises RequestError naming the offending field."""
        scene = self.scene if self.scene is not None else preset(self.preset)
        overrides = self.model_dump(mode="json", include={"t_end", "output_interval", "inlet_schedule"},
                                    exclude_none=True)
        try:
            scene = override_scene(scene, overrides, "the job's t_end, output_interval and inlet_schedule",
                                   strict=True)
        except SceneOverrideError as exc:
            raise RequestError([dict(e, loc=["scene", *e["loc"]]) for e in exc.errors]) from None
        return JobSpec(
            solver=self.solver,
            scene=scene,
            config=strict_config(self.solver, self.config, "config"),
            fields=list(dict.fromkeys(self.fields)),
        )


# -- sessions ---------------------------------------------------------------------

ENV_NAMESPACE = "granflow/"


def granflow_env_ids() -> list[str]:
    """Env ids this server can make (importing ``granflow_env`` registers them)."""
    try:
        import granflow_env  # noqa: F401
    except ImportError:
        return []
    return sorted(k for k in gymnasium.registry if k.startswith(ENV_NAMESPACE))


_ENV_IDS = tuple(granflow_env_ids())
EnvId = Literal[_ENV_IDS] if _ENV_IDS else Annotated[str, Field(max_length=200)]


@dataclass(frozen=True)
class EnvRun:
    """What a session's env will run: the solver kind, the scene and the config model."""

    kind: str
    scene: Scene
    config: BaseModel


def resolve_env_kwargs(env_id: str, kwargs: dict[str, Any]) -> tuple[dict[str, Any], EnvRun]:
    """The keyword arguments of ``gymnasium.make(env_id, ...)`` validated strictly against the
    env's own signature (``scene`` a preset name or Scene object, ``config`` the solver's
    config fields), and what the env will run; RequestError at ``["kwargs", name, ...]``."""
    env_class = load_env_creator(gymnasium.spec(env_id).entry_point)
    hints = typing.get_type_hints(env_class.__init__)
    defaults = {name: p.default for name, p in inspect.signature(env_class).parameters.items()}
    errors: list[dict[str, Any]] = []
    resolved: dict[str, Any] = {}
    for name, value in kwargs.items():
        if name not in hints or name in ("self", "return"):
            errors.append({"loc": ["kwargs", name], "type": "extra_forbidden",
                           "msg": f"not a keyword of {env_id}; it takes {', '.join(sorted(defaults))}"})
            continue
        try:
            if name == "scene":
                resolved[name] = resolve_scene(value, "kwargs", "scene")
            elif name == "solver":
                resolved[name] = TypeAdapter(SolverKind).validate_python(value, strict=True)
            elif name != "config":
                resolved[name] = TypeAdapter(hints[name]).validate_json(json.dumps(value), strict=True)
        except ValidationError as exc:
            errors.extend(_errors(exc, "kwargs", name))
        except (RequestError, TypeError, ValueError) as exc:
            errors.extend(exc.errors if isinstance(exc, RequestError)
                          else [{"loc": ["kwargs", name], "msg": str(exc), "type": "value_error"}])
    n_obstacles = resolved.get("n_obstacles")
    if isinstance(n_obstacles, int) and n_obstacles > MAX_OBSTACLES:
        errors.append({"loc": ["kwargs", "n_obstacles"], "type": "less_than_equal",
                       "msg": f"at most {MAX_OBSTACLES} obstacles (as in a scene), got {n_obstacles}"})
    if not errors and resolved.get("reward_kwargs"):
        errors = _reward_kwargs_errors(resolved.get("reward", defaults.get("reward")), defaults.get("reward"),
                                       resolved["reward_kwargs"])
    if errors:
        raise RequestError(errors)
    kind = resolved.get("solver", defaults.get("solver", "continuum"))
    scene = resolved.get("scene", defaults.get("scene"))
    scene = scene if isinstance(scene, Scene) else preset(scene)
    config = kwargs.get("config")
    if config is not None and not isinstance(config, dict):
        raise RequestError([{"loc": ["kwargs", "config"], "msg": "must be an object of the solver's config "
                             "fields", "type": "dict_type"}])
    config = strict_config(kind, config or {}, "kwargs", "config")
    return resolved | {"scene": scene, "config": config}, EnvRun(kind, scene, config)


def _reward_kwargs_errors(reward: Any, default: Any, reward_kwargs: dict[str, Any]) -> list[dict[str, Any]]:
    """Errors at ``["kwargs", "reward_kwargs", name]`` for each keyword the named reward does
    not take or of the wrong type (the env binds them at construction but calls the reward
    only at its first step). Unknown reward names are the env's to refuse."""
    from granflow_env.rewards import CHUTE_REWARDS, PLACEMENT_REWARDS

    known = next((m for m in (CHUTE_REWARDS, PLACEMENT_REWARDS) if default in m), {})
    if not isinstance(reward, str) or reward not in known:
        return []
    fn = known[reward]
    params = list(inspect.signature(fn).parameters)[1:]  # the first is the step's outcome
    hints = typing.get_type_hints(fn)
    errors: list[dict[str, Any]] = []
    for name, value in reward_kwargs.items():
        loc = ["kwargs", "reward_kwargs", name]
        if name not in params:
            taken = ", ".join(params) or "no keywords"
            errors.append({"loc": loc, "type": "extra_forbidden",
                           "msg": f"not a parameter of reward {reward!r}; it takes {taken}"})
            continue
        try:
            TypeAdapter(hints.get(name, Any)).validate_json(json.dumps(value), strict=True)
        except ValidationError as exc:
            errors.extend(_errors(exc, *loc))
    return errors


class SessionCreate(_Body):
    env_id: EnvId = Field(description="a registered granflow env")
    kwargs: dict[Key, Any] = Field(
        default_factory=dict,
        description="keyword arguments of gymnasium.make; scene is a preset name or a Scene "
        "object, config the solver's config fields",
    )


def _integral(value: Any) -> Any:
    """A JSON number with no fractional part (``956090.0``) as an int: JSON Schema's integer."""
    return int(value) if isinstance(value, float) and value.is_integer() and abs(value) < 2**63 else value


class ResetRequest(_Body):
    seed: Annotated[int, BeforeValidator(_integral), Field(ge=0, le=2**63 - 1)] | None = None
    options: dict[Key, Any] | None = None


class StepRequest(_Body):
    action: Any = Field(description="a number, a list, or an EncodedArray {shape, dtype, data}")


# -- sweeps -----------------------------------------------------------------------


class SweepRequest(_Body):
    """One job per point: ``base`` with scene fields replaced.

    Keys are dotted scene paths, e.g. ``"obstacles.0.center"`` or ``"inlet.h0"``.
    ``grid`` takes the Cartesian product of its value lists; ``points`` lists the
    replacements one by one. ``objective`` names the diagnostic reported per point.
    """

    base: JobRequest
    grid: Annotated[dict[Key, Annotated[list[Any], Field(min_length=1)]], Field(min_length=1)] | None = None
    points: Annotated[list[dict[Key, Any]], Field(min_length=1)] | None = None
    objective: Literal[OBJECTIVES] = "ssd_over_d"

    @model_validator(mode="after")
    def _one_kind(self) -> SweepRequest:
        if (self.grid is None) == (self.points is None):
            raise ValueError("give exactly one of 'grid' or 'points'")
        return self
