"""JSON encoding of numpy data for the wire: arrays as base64 little-endian bytes, NaN as null.

Shared by the server (frames, session observations) and the Python client (see granflow_wire).
"""

from __future__ import annotations

import base64
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["decode_array", "decode_value", "encode_array", "encode_value", "finite_or_none"]

_ARRAY_KEYS = {"shape", "dtype", "data"}


def encode_array(array: np.ndarray) -> dict[str, Any]:
    """``{"shape", "dtype", "data"}`` with the array's bytes little-endian, C order, base64."""
    array = np.asarray(array)
    little = array.astype(array.dtype.newbyteorder("<"), copy=False)
    return {
        "shape": list(array.shape),
        "dtype": little.dtype.str,
        "data": base64.b64encode(np.ascontiguousarray(little).tobytes()).decode("ascii"),
    }


def decode_array(obj: Mapping[str, Any]) -> np.ndarray:
    """Inverse of :func:`encode_array`; raises ValueError naming what is malformed."""
    if not isinstance(obj, Mapping) or set(obj) != _ARRAY_KEYS:
        raise ValueError("an encoded array is an object with exactly the keys shape, dtype, data")
    shape, dtype, data = obj["shape"], obj["dtype"], obj["data"]
    if not (isinstance(shape, list) and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)):
        raise ValueError(f"shape must be a list of non-negative integers, got {shape!r}")
    try:
        dt = np.dtype(dtype) if isinstance(dtype, str) else None
    except TypeError:
        dt = None
    if dt is None:
        raise ValueError(f"dtype {dtype!r} is not a numpy dtype string such as '<f4'")
    if dt.kind not in "biuf":
        raise ValueError(f"dtype must be a boolean, integer or float type, got {dtype!r}")
    try:
        raw = base64.b64decode(data, validate=True) if isinstance(data, str) else None
    except ValueError:
        raw = None
    if raw is None:
        raise ValueError("data is not valid base64")
    count = math.prod(shape)
    if len(raw) != count * dt.itemsize:
        raise ValueError(f"data holds {len(raw)} bytes but shape {shape} of {dt.str} needs {count * dt.itemsize}")
    return np.frombuffer(raw, dtype=dt).reshape(shape).astype(dt.newbyteorder("="))


def finite_or_none(value: float | np.floating) -> float | None:
    """A float for JSON: NaN and infinities (undefined diagnostics) become null."""
    value = float(value)
    return value if math.isfinite(value) else None


def encode_value(value: Any) -> Any:
    """Any env observation or info value as JSON: arrays encoded, NaN as null, recursively."""
    if isinstance(value, np.ndarray):
        return encode_array(value)
    if isinstance(value, Mapping):
        return {str(k): encode_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [encode_value(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return finite_or_none(value)
    if value is None or isinstance(value, str):
        return value
    return str(value)


def decode_value(value: Any) -> Any:
    """Inverse of :func:`encode_value` for arrays (other values are returned as they are)."""
    if isinstance(value, Mapping):
        if set(value) == _ARRAY_KEYS:
            return decode_array(value)
        return {k: decode_value(v) for k, v in value.items()}
    if isinstance(value, list):
        return [decode_value(v) for v in value]
    return value
