"""``/v1/sweeps``: one job per point of a grid or list of scene changes, and their results table."""

from __future__ import annotations

import itertools
import json
import math
from collections import Counter
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, status

from solvers.overrides import SceneOverrideError, override_scene

from ..deps import ERROR_RESPONSES, ID_PATTERN, ServicesDep, documented_body, json_body, unprocessable
from ..limits import LimitError, check_job_limits
from ..schemas import JobSpec, SweepRequest, SweepRow, SweepStatus
from .jobs import queue_jobs, validated_spec

__all__ = ["count_points", "expand_points", "router", "sweep_spec_bytes"]

router = APIRouter(prefix="/v1/sweeps", tags=["sweeps"], responses=ERROR_RESPONSES)


def count_points(body: SweepRequest) -> int:
    """How many points the sweep has: the product of the grid's value counts, or the points
    listed; counted without building them."""
    if body.points is not None:
        return len(body.points)
    return math.prod(len(values) for values in body.grid.values())


def expand_points(body: SweepRequest) -> list[dict[str, Any]]:
    """The sweep's points: the Cartesian product of ``grid`` (keys in order), or ``points``."""
    if body.points is not None:
        return body.points
    keys = list(body.grid)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*body.grid.values())]


def sweep_spec_bytes(base: JobSpec, points: list[dict[str, Any]]) -> int:
    """Bytes of job spec the sweep expands to, bounded from above without building a point:
    per point, the base spec as JSON plus the point's changes as JSON."""
    base_bytes = len(base.model_dump_json())
    return sum(base_bytes + len(json.dumps(point, separators=(",", ":"))) for point in points)


def point_spec(base: JobSpec, point: dict[str, Any], index: int, services) -> JobSpec:
    """The job of sweep point ``index``: ``base`` with the point's scene overrides, within limits."""
    try:
        scene = override_scene(base.scene, point, f"point {index}", strict=True)
        spec = base.model_copy(update={"scene": scene})
        check_job_limits(spec, services.settings)
    except SceneOverrideError as exc:
        detail = [dict(e, loc=["body", "points", index, *e["loc"]], msg=f"point {index}: {e['msg']}")
                  for e in exc.errors]
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, detail) from None
    except LimitError as exc:
        raise unprocessable(LimitError(f"point {index}: {exc}")) from None
    return spec


def sweep_status(sweep_id: str, services) -> SweepStatus:
    objective = services.store.sweep_objective(sweep_id)
    if objective is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no sweep with id {sweep_id}")
    jobs = services.store.list(sweep_id=sweep_id, limit=services.settings.max_sweep_points)
    rows = [
        SweepRow(
            index=j.sweep_index,
            job_id=j.id,
            status=j.status,
            params=j.sweep_params or {},
            objective=(j.summary or {}).get(objective),
            diagnostics=j.summary,
        )
        for j in jobs
    ]
    return SweepStatus(id=sweep_id, objective=objective, counts=dict(Counter(j.status for j in jobs)), rows=rows)


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=SweepStatus,
    openapi_extra=documented_body(SweepRequest),
)
def create_sweep(body: json_body(SweepRequest), services: ServicesDep) -> SweepStatus:
    """Queue one job per point; 422 names the point and field that does not make a valid scene,
    or the limit (``max_sweep_points``, ``max_sweep_obstacles`` and ``max_sweep_bytes``,
    checked before any point is built)."""
    count = count_points(body)
    limit = services.settings.max_sweep_points
    if count > limit:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"the sweep has {count:.4g} points, over the server limit max_sweep_points = {limit} "
            "(GRANFLOW_MAX_SWEEP_POINTS)",
        )
    base = validated_spec(body.base, services, "base")
    points = expand_points(body)
    obstacles = sum(len(p["obstacles"]) if isinstance(p.get("obstacles"), list) else len(base.scene.obstacles)
                    for p in points)
    limit = services.settings.max_sweep_obstacles
    if obstacles > limit:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"the sweep's points carry {obstacles} obstacles in all, over the server limit "
            f"max_sweep_obstacles = {limit} (GRANFLOW_MAX_SWEEP_OBSTACLES)",
        )
    spec_bytes = sweep_spec_bytes(base, points)
    limit = services.settings.max_sweep_bytes
    if spec_bytes > limit:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"the sweep's points expand to about {spec_bytes} bytes of job spec in all, over the "
            f"server limit max_sweep_bytes = {limit} (GRANFLOW_MAX_SWEEP_BYTES)",
        )
    specs = [point_spec(base, point, k, services) for k, point in enumerate(points)]
    _, sweep_id = queue_jobs(services, specs, sweep_objective=body.objective, params=points)
    return sweep_status(sweep_id, services)


@router.get("/{sweep_id}", response_model=SweepStatus)
def get_sweep(
    sweep_id: Annotated[str, Path(pattern=ID_PATTERN, description="sweep id")],
    services: ServicesDep,
) -> SweepStatus:
    """Each point's parameters, job status, objective and last-frame diagnostics."""
    return sweep_status(sweep_id, services)


@router.post("/{sweep_id}/cancel", response_model=SweepStatus)
def cancel_sweep(
    sweep_id: Annotated[str, Path(pattern=ID_PATTERN, description="sweep id")],
    services: ServicesDep,
) -> SweepStatus:
    """Cancel every job of the sweep in one request: queued ones at once, running ones after
    their current frame (frames are kept); finished ones are unchanged."""
    if services.store.sweep_objective(sweep_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no sweep with id {sweep_id}")
    for job_id in services.store.cancel_sweep(sweep_id):
        services.dispatcher.cancel(job_id)
    services.dispatcher.wake()
    return sweep_status(sweep_id, services)
