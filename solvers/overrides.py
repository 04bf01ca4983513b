"""Scene overrides: the one way a job, a sweep point, an env reset or the CLI changes scene fields.

``overrides`` maps Scene fields to new values (``{"inlet": {"h0": 0.01}, "t_end": 0.5}``);
a key may be a dotted path into the scene, with list items by index
(``"obstacles.0.center"``). A mapping value is merged into the field's current value,
except a mapping that names a friction ``law``, which replaces the law with all its
parameters. The result is validated by the :class:`~solvers.Scene` schema, so an unknown
field or a value out of range fails naming the field and the allowed range.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from pydantic import ValidationError

from .errors import GranflowError
from .scene import Scene

__all__ = ["SceneOverrideError", "override_scene"]


class SceneOverrideError(GranflowError, ValueError):
    """Overrides that do not make a valid scene.

    ``errors`` holds pydantic's errors (``loc``, ``msg``, ``type``) when the schema refused
    the result, else a single error naming the path that is not a scene field (or the message).
    """

    def __init__(self, message: str, errors: list[dict[str, Any]] | None = None):
        super().__init__(message)
        self.errors = errors if errors is not None else [{"loc": (), "msg": message, "type": "value_error"}]


def _merge(base: Any, update: Any) -> Any:
    if isinstance(base, dict) and isinstance(update, Mapping) and "law" not in update:
        merged = dict(base)
        for key, value in update.items():
            merged[key] = _merge(base.get(key), value)
        return merged
    return update


def _set_path(data: dict[str, Any], dotted: str, value: Any, source: str) -> None:
    """Merge ``value`` into the field at the dotted path ``dotted`` of a scene dict."""
    keys = dotted.split(".")
    node: Any = data
    for depth, key in enumerate(keys):
        here = ".".join(keys[: depth + 1])
        if isinstance(node, list):
            if not (key.isdigit() and int(key) < len(node)):
                message = f"{here!r}: no item {key} in a list of {len(node)}"
                raise SceneOverrideError(f"{source}: {message}",
                                         [{"loc": tuple(keys[: depth + 1]), "msg": message, "type": "list_index"}])
            key = int(key)
        elif not isinstance(node, dict) or key not in node:
            message = f"{here!r} is not a scene field"
            raise SceneOverrideError(f"{source}: {message}",
                                     [{"loc": tuple(keys[: depth + 1]), "msg": message, "type": "extra_forbidden"}])
        if depth == len(keys) - 1:
            node[key] = _merge(node[key], value)
        else:
            node = node[key]


def override_scene(scene: Scene, overrides: Mapping[str, Any] | None,
                   source: str = "reset(options=...)", *, strict: bool = False) -> Scene:
    """``scene`` with ``overrides`` applied and validated (the scene itself when there are none).

    ``source`` names where the overrides came from in error messages. ``strict``
    validates as the HTTP API does: values must be JSON of the field's own type (no
    ``"0.3"`` for a number, no ``true`` for 1.0); the overrides must then be JSON-native.
    Raises :class:`SceneOverrideError`.
    """
    if not overrides:
        return scene
    if not isinstance(overrides, Mapping):
        raise SceneOverrideError(f"{source} must be a mapping of Scene fields, got {overrides!r}",
                                 [{"loc": (), "msg": "must be a mapping of Scene fields", "type": "dict_type"}])
    data = scene.model_dump(mode="json")
    for key, value in overrides.items():
        _set_path(data, str(key), value, source)
    try:
        if strict:
            try:
                text = json.dumps(data, allow_nan=False)
            except (TypeError, ValueError) as err:
                raise SceneOverrideError(f"{source}: values must be finite JSON numbers, strings, "
                                         f"lists or objects ({err})",
                                         [{"loc": (), "msg": str(err), "type": "json_type"}]) from None
            return Scene.model_validate_json(text, strict=True)
        return Scene.model_validate(data)
    except ValidationError as err:
        errors = err.errors(include_url=False, include_context=False, include_input=False)
        raise SceneOverrideError(f"{source} gives an invalid scene: {err}", errors) from err
