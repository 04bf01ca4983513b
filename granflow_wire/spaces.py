"""Gymnasium spaces as JSON, so a remote env rebuilds its observation and action spaces exactly."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from .encoding import decode_array, encode_array

__all__ = ["action_from_json", "space_from_json", "space_to_json"]


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """Box, Discrete, MultiBinary, MultiDiscrete, Dict and Tuple spaces as JSON."""
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "low": encode_array(space.low),
            "high": encode_array(space.high),
            "dtype": np.dtype(space.dtype).str,
        }
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "n": np.asarray(space.n).tolist()}
    if isinstance(space, spaces.MultiDiscrete):
        return {
            "type": "MultiDiscrete",
            "nvec": encode_array(space.nvec),
            "start": encode_array(space.start),
        }
    if isinstance(space, spaces.Dict):
        return {"type": "Dict", "spaces": {k: space_to_json(s) for k, s in space.spaces.items()}}
    if isinstance(space, spaces.Tuple):
        return {"type": "Tuple", "spaces": [space_to_json(s) for s in space.spaces]}
    raise TypeError(f"cannot describe a {type(space).__name__} space over HTTP")


def space_from_json(obj: dict[str, Any]) -> spaces.Space:
    """Inverse of :func:`space_to_json`."""
    kind = obj["type"]
    if kind == "Box":
        return spaces.Box(
            low=decode_array(obj["low"]),
            high=decode_array(obj["high"]),
            dtype=np.dtype(obj["dtype"]),
        )
    if kind == "Discrete":
        return spaces.Discrete(obj["n"], start=obj["start"])
    if kind == "MultiBinary":
        return spaces.MultiBinary(obj["n"])
    if kind == "MultiDiscrete":
        return spaces.MultiDiscrete(decode_array(obj["nvec"]), start=decode_array(obj["start"]))
    if kind == "Dict":
        return spaces.Dict({k: space_from_json(s) for k, s in obj["spaces"].items()})
    if kind == "Tuple":
        return spaces.Tuple([space_from_json(s) for s in obj["spaces"]])
    raise ValueError(f"unknown space type {kind!r}")


def action_from_json(space: spaces.Space, value: Any) -> Any:
    """An action of ``space`` from JSON (number, list or encoded array); ValueError if invalid."""
    if isinstance(space, spaces.Dict):
        if not isinstance(value, dict) or set(value) != set(space.spaces):
            raise ValueError(f"action must be an object with the keys {sorted(space.spaces)}")
        return {k: action_from_json(s, value[k]) for k, s in space.spaces.items()}
    if isinstance(space, spaces.Tuple):
        if not isinstance(value, list) or len(value) != len(space.spaces):
            raise ValueError(f"action must be a list of {len(space.spaces)} items")
        return tuple(action_from_json(s, v) for s, v in zip(space.spaces, value, strict=True))
    if isinstance(value, dict):
        raw = decode_array(value)
    elif isinstance(value, bool) or not isinstance(value, int | float | list):
        raise ValueError("action must be a number, a list of numbers or an encoded array")
    else:
        try:
            raw = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action {value!r} is not a number or a regular list") from None
    if isinstance(space, spaces.Discrete) and np.ndim(raw) != 0:
        raise ValueError(f"action must be one integer in [{space.start}, {space.start + space.n})")
    action: Any = raw.astype(space.dtype)
    if not np.array_equal(action.astype(np.float64), raw.astype(np.float64)):
        raise ValueError(f"action {value!r} does not fit the action dtype {np.dtype(space.dtype)}")
    if isinstance(space, spaces.Discrete):
        action = np.int64(action)
    if not space.contains(action):
        raise ValueError(f"action is outside the action space {space}")
    return action
