"""The sweep folder: ``sweep.json`` (swept keys and values), the base
``scene.toml``, ``points/<index>/`` (one result folder a point) and
``summary.parquet`` (the sweep table)."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import polars as pl

from ..folder import clean_leftovers
from ..folder.files import atomic_bytes, json_safe, write_json
from ..result import granrs_version
from ..scene import Scene
from .table import POINT_COLUMN, rows_to_frame

__all__ = ["SWEEP_FILE", "POINTS_DIR", "open_sweep_folder", "point_folder", "swept_keys", "write_summary_table"]

#: The sweep's description in its output folder: swept keys and values.
SWEEP_FILE = "sweep.json"
#: The folder of the points' result folders.
POINTS_DIR = "points"


def point_folder(root: Path, index: int) -> Path:
    """The result folder of point ``index`` of the sweep folder ``root``."""
    return root / POINTS_DIR / str(int(index))


def open_sweep_folder(root: Path, base: Scene, keys: Sequence[str], points: Sequence[Mapping[str, Any]]) -> None:
    """Create (or reopen) a sweep folder: checked writable, leftovers of
    killed points removed, the base scene and the grid recorded."""
    if (root / "summary.json").is_file() and not (root / SWEEP_FILE).is_file():
        raise FileExistsError(f"{root} holds the result of a run, not a sweep; choose another folder")
    (root / POINTS_DIR).mkdir(parents=True, exist_ok=True)
    clean_leftovers(root / POINTS_DIR)
    grid: dict[str, list[Any]] = {}
    for key in keys:
        seen: dict[str, Any] = {}
        for point in points:
            seen.setdefault(json.dumps(json_safe(point[key]), sort_keys=True), json_safe(point[key]))
        grid[key] = list(seen.values())
    write_json(
        root / SWEEP_FILE,
        {"keys": list(keys), "values": grid, "points": len(points), "granrs_version": granrs_version()},
    )
    atomic_bytes(root / "scene.toml", base.to_toml().encode("utf-8"))


def write_summary_table(rows: dict[int, dict[str, Any]], keys: Sequence[str], out: Path | None) -> pl.DataFrame:
    """The sweep table of ``rows`` (by point index), written as
    ``out/summary.parquet`` when ``out`` is given."""
    frame = rows_to_frame([rows[i] for i in sorted(rows)], first=[POINT_COLUMN, *keys])
    if out is not None:
        tmp = out / ".summary.parquet.tmp"
        frame.write_parquet(tmp)
        os.replace(tmp, out / "summary.parquet")
    return frame


def swept_keys(root: Path) -> list[str]:
    """The swept keys recorded in ``root/sweep.json`` (empty if absent)."""
    try:
        keys = json.loads((root / SWEEP_FILE).read_text(encoding="utf-8")).get("keys", [])
    except (OSError, ValueError, AttributeError):
        return []
    return [k for k in keys if isinstance(k, str)]
