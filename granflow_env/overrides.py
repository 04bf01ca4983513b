"""Per-episode scene overrides: ``reset(options=...)`` changes scene fields for one episode.

``options`` holds Scene fields (``{"inlet": {"h0": 0.01}, "obstacles": [...],
"friction": {"law": "mu_ib"}}``). Nested mappings are merged into the base scene's
values, except a mapping that names a friction ``law``, which replaces the law with
all its parameters. The result is validated by the :class:`~solvers.Scene` schema, so
an unknown field or a value out of range fails with pydantic's message naming the
field and the allowed range.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import ValidationError

from solvers import Scene

__all__ = ["SceneOverrideError", "override_scene"]


class SceneOverrideError(ValueError):
    """``reset(options=...)`` asked for an invalid scene."""


def _merge(base: Any, update: Any) -> Any:
    if isinstance(base, dict) and isinstance(update, Mapping) and "law" not in update:
        merged = dict(base)
        for key, value in update.items():
            merged[key] = _merge(base.get(key), value)
        return merged
    return update


def override_scene(scene: Scene, overrides: Mapping[str, Any] | None,
                   source: str = "reset(options=...)") -> Scene:
    """``scene`` with ``overrides`` applied and validated (the scene itself when there are none).

    ``source`` names where the overrides came from in error messages.
    """
    if not overrides:
        return scene
    if not isinstance(overrides, Mapping):
        raise SceneOverrideError(f"{source} must be a mapping of Scene fields, got {overrides!r}")
    data = _merge(scene.model_dump(mode="json"), overrides)
    try:
        return Scene.model_validate(data)
    except ValidationError as err:
        raise SceneOverrideError(f"{source} gives an invalid scene: {err}") from err
