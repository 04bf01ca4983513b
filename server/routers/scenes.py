"""``/v1/scenes``: the preset scenes, and validation of a scene without running it."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status
from pydantic import BaseModel

from solvers import PRESETS, Scene, preset

from ..deps import ERROR_RESPONSES, ServicesDep, documented_body, json_body, unprocessable
from ..limits import LimitError, check_scene_limits

__all__ = ["router"]

router = APIRouter(prefix="/v1/scenes", tags=["scenes"], responses=ERROR_RESPONSES)


class PresetList(BaseModel):
    presets: list[str]


class SceneReport(BaseModel):
    """A validated scene and what follows from it."""

    scene: Scene
    obs_shape: tuple[int, int]
    """(ny, nx) of the observation grid."""
    mass_flow_rate: float
    """Inlet mass flow while on, kg/s."""
    mirror_line: float | None
    """y of the symmetry line, m, or null."""
    one_dimensional: bool


@router.get("", response_model=PresetList)
def list_presets() -> PresetList:
    """Names of the preset scenes."""
    return PresetList(presets=sorted(PRESETS))


@router.get("/{name}", response_model=Scene)
def get_preset(name: str) -> Scene:
    """The preset scene ``name``."""
    if name not in PRESETS:
        raise HTTPException(
            status.HTTP_404_NOT_FOUND,
            f"unknown preset {name!r}; known presets: {', '.join(sorted(PRESETS))}",
        )
    return preset(name)


@router.post("/validate", response_model=SceneReport, openapi_extra=documented_body(Scene))
def validate_scene(scene: json_body(Scene), services: ServicesDep) -> SceneReport:
    """Check a scene (422 naming the field or server limit) and report grid, mass flow, symmetry."""
    try:
        check_scene_limits(scene, services.settings)
    except LimitError as exc:
        raise unprocessable(exc) from None
    return SceneReport(
        scene=scene,
        obs_shape=scene.obs_shape(),
        mass_flow_rate=scene.mass_flow_rate(),
        mirror_line=scene.mirror_line(),
        one_dimensional=scene.is_one_dimensional(),
    )
