"""``/v1/sweeps``: one job per point of a grid or list of scene changes, and their results table."""

from __future__ import annotations

import itertools
from collections import Counter
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, status
from pydantic import ValidationError

from solvers import Scene

from ..deps import ERROR_RESPONSES, ID_PATTERN, ServicesDep, strict_body, unprocessable
from ..limits import check_job_limits
from ..schemas import JobSpec, SweepRequest, SweepRow, SweepStatus
from .jobs import queue_jobs, validated_spec

__all__ = ["expand_points", "router", "set_path"]

router = APIRouter(prefix="/v1/sweeps", tags=["sweeps"], responses=ERROR_RESPONSES)


def expand_points(body: SweepRequest) -> list[dict[str, Any]]:
    """The sweep's points: the Cartesian product of ``grid`` (keys in order), or ``points``."""
    if body.points is not None:
        return body.points
    keys = list(body.grid)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*body.grid.values())]


def set_path(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set the value at a dotted path (``"obstacles.0.center"``) of a scene dict."""
    keys = dotted.split(".")
    node: Any = data
    for depth, key in enumerate(keys):
        last = depth == len(keys) - 1
        if isinstance(node, list):
            if not (key.isdigit() and int(key) < len(node)):
                raise KeyError(f"{'.'.join(keys[: depth + 1])!r}: no item {key} in a list of {len(node)}")
            key = int(key)
        elif not (isinstance(node, dict) and key in node):
            raise KeyError(f"{'.'.join(keys[: depth + 1])!r} is not a scene field")
        if last:
            node[key] = value
        else:
            node = node[key]


def point_spec(base: JobSpec, point: dict[str, Any], index: int, services) -> JobSpec:
    data = base.scene.model_dump(mode="json")
    try:
        for key, value in point.items():
            set_path(data, key, value)
        spec = base.model_copy(update={"scene": Scene.model_validate(data)})
        check_job_limits(spec, services.settings)
    except KeyError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"point {index}: {exc.args[0]}") from None
    except ValidationError as exc:
        error = unprocessable(exc)
        error.detail = [dict(e, loc=["point", index, *e["loc"]]) for e in error.detail]
        raise error from None
    except ValueError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"point {index}: {exc}") from None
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
    dependencies=[strict_body(SweepRequest)],
)
def create_sweep(body: SweepRequest, services: ServicesDep) -> SweepStatus:
    """Queue one job per point; 422 names the point and field that does not make a valid scene."""
    points = expand_points(body)
    limit = services.settings.max_sweep_points
    if len(points) > limit:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"the sweep has {len(points)} points, over the server limit max_sweep_points = {limit}",
        )
    base = validated_spec(body.base, services)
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
