"""Single files written whole: bytes, text and JSON, each under a temporary
name and renamed, so that a reader never finds a half-written file (see
:mod:`granrs.folder`)."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["atomic_bytes", "json_safe", "json_text", "write_json"]


def atomic_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through ``.<name>.tmp`` and a rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def json_safe(value: Any) -> Any:
    """``value`` with non-finite floats replaced by None (JSON has no NaN)
    and numpy scalars/arrays turned into Python values."""
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return json_safe(tolist())
    return str(value)


def json_text(value: Any) -> str:
    """The text of a JSON file granrs writes: :func:`json_safe`, indented,
    with a final newline."""
    return json.dumps(json_safe(value), indent=2, allow_nan=False) + "\n"


def write_json(path: Path, value: Any) -> None:
    """Write JSON atomically: readers never see a half-written file (a sweep
    takes an existing summary.json as "this point is done")."""
    atomic_bytes(path, json_text(value).encode("utf-8"))
