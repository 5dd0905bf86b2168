"""The JSON of the result files: one encoder, one decoder of its numbers, one reader and
one writer.

Result files hold plain JSON: :func:`to_jsonable` turns NumPy scalars and arrays into
Python values and non-finite floats into the strings ``"inf"``, ``"-inf"``, ``"nan"``;
:func:`as_float` reads any such number back.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["to_jsonable", "as_float", "read_json", "write_json"]


def to_jsonable(v):
    """``v`` with NumPy scalars/arrays as Python values and non-finite floats as strings."""
    if isinstance(v, dict):
        return {str(k): to_jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [to_jsonable(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else str(f)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.ndarray):
        return to_jsonable(v.tolist())
    return v


def as_float(value) -> float:
    """A float from a JSON value: numbers, ``None`` (NaN) and the strings ``"inf"``,
    ``"-inf"``, ``"nan"`` that :func:`to_jsonable` writes."""
    return math.nan if value is None else float(value)


def read_json(path, *keys: str) -> dict:
    """A JSON object file that has every key of ``keys``.

    Raises
    ------
    ValueError
        ``"<path>: ..."`` when the file is not a JSON object or lacks a key.
    """
    try:
        value = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a JSON file ({exc})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path}: not a JSON object")
    missing = [k for k in keys if k not in value]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)}")
    return value


def write_json(value, path) -> None:
    """Write ``value`` (already JSON-ready, e.g. through :func:`to_jsonable`) to ``path``,
    indented by one space, as every result file is."""
    with open(path, "w") as fh:
        json.dump(value, fh, indent=1)
