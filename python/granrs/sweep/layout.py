"""The sweep folder: ``sweep.json`` (swept keys and values, the chunking),
the base ``scene.toml``, and one dataset per table - files that grow with
chunks of points, not with points:

* ``summary/chunk-<c>.parquet``: the sweep table's rows of chunk ``c``
  (one row per point), written last of the chunk's files, so that a chunk
  with its summary part is finished;
* ``tables/<table>/chunk-<c>.parquet``: only when asked, that table of
  every point of chunk ``c`` that ran, led by a ``point`` column.

Every part is written under a temporary name and renamed. Sweep folders
of granrs before this layout (``points/<index>/``, one result folder a
point) still read (:mod:`granrs.sweep.result`).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import polars as pl
import pyarrow as pa

from ..folder.files import atomic_bytes, json_safe, write_json
from ..folder.parts import write_table
from ..result import granrs_version
from ..scene import Scene

__all__ = [
    "SWEEP_FILE",
    "POINTS_DIR",
    "SUMMARY_DIR",
    "TABLES_DIR",
    "SweepFolder",
    "point_folder",
    "swept_keys",
    "chunk_parts",
]

#: The sweep's description in its output folder: swept keys and values.
SWEEP_FILE = "sweep.json"
#: The folder of the summary table's part files.
SUMMARY_DIR = "summary"
#: The folder of the per-point tables' datasets, one folder per table.
TABLES_DIR = "tables"
#: The folder of the points' result folders in sweep folders of granrs
#: before the chunked layout.
POINTS_DIR = "points"

_CHUNK_RE = re.compile(r"^chunk-(\d{6,})\.parquet$")


def _chunk_name(chunk: int) -> str:
    return f"chunk-{chunk:06d}.parquet"


def point_folder(root: Path, index: int) -> Path:
    """The result folder of point ``index`` in a sweep folder of the
    layout before chunks (``points/<index>/``)."""
    return root / POINTS_DIR / str(int(index))


def chunk_parts(directory: Path) -> dict[int, Path]:
    """The part files in ``directory`` by chunk."""
    if not directory.is_dir():
        return {}
    found = {}
    for entry in directory.iterdir():
        match = _CHUNK_RE.match(entry.name)
        if match:
            found[int(match[1])] = entry
    return dict(sorted(found.items()))


def swept_keys(root: Path) -> list[str]:
    """The swept keys recorded in ``root/sweep.json`` (empty if absent)."""
    try:
        keys = json.loads((root / SWEEP_FILE).read_text(encoding="utf-8")).get("keys", [])
    except (OSError, ValueError, AttributeError):
        return []
    return [k for k in keys if isinstance(k, str)]


def sweep_signature(base: Scene, keys: Sequence[str], values: Sequence[Sequence[Any]], extra: Mapping[str, Any]) -> str:
    """What a finished chunk belongs to: the base scene, the grid and how
    the points are measured and written. A folder of another signature is
    started again."""
    text = json.dumps(
        {"scene": base.to_json(), "keys": list(keys), "values": json_safe([list(v) for v in values]), **extra},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class SweepFolder:
    """The sweep folder ``root`` opened for one sweep (see the module doc):
    which chunks are finished, and the writing of a chunk's parts.

    A folder holding another sweep (other scene, values, chunking, tables
    or measure) has its parts removed when opened: its points are not
    these points. A chunk counts as finished when its summary part exists
    and none of its points failed (a failed point may succeed on another
    machine or version: its chunk runs again, whole).
    """

    def __init__(self, root: Path, info: dict[str, Any], metadata: dict[str, str]) -> None:
        self.root = root
        self.info = info
        self.metadata = metadata

    @classmethod
    def open(
        cls,
        root: Path,
        base: Scene,
        keys: Sequence[str],
        values: Sequence[Sequence[Any]],
        chunk_size: int,
        extra: Mapping[str, Any],
    ) -> SweepFolder:
        """Open ``root`` for this sweep; ``chunk_size`` points a chunk unless
        the folder holds this sweep already, whose chunking is kept
        (``info["chunk_size"]``)."""
        if (root / "summary.json").is_file() and not (root / SWEEP_FILE).is_file():
            raise FileExistsError(f"{root} holds the result of a run, not a sweep; choose another folder")
        signature = sweep_signature(base, keys, values, extra)
        old: dict[str, Any] = {}
        try:
            old = json.loads((root / SWEEP_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            pass
        root.mkdir(parents=True, exist_ok=True)
        if old.get("signature") == signature and isinstance(old.get("chunk_size"), int) and old["chunk_size"] > 0:
            chunk_size = old["chunk_size"]
        else:
            for part in chunk_parts(root / SUMMARY_DIR).values():
                part.unlink()
            for table in (root / TABLES_DIR).iterdir() if (root / TABLES_DIR).is_dir() else []:
                for part in chunk_parts(table).values():
                    part.unlink()
        (root / SUMMARY_DIR).mkdir(exist_ok=True)
        # parts a killed writer left half-written (never read: their names
        # are not chunk names)
        for folder in [root / SUMMARY_DIR, *((root / TABLES_DIR).iterdir() if (root / TABLES_DIR).is_dir() else [])]:
            for stale in folder.glob(".chunk-*.tmp") if folder.is_dir() else []:
                stale.unlink(missing_ok=True)
        info = {
            "keys": list(keys),
            "values": {k: json_safe(list(v)) for k, v in zip(keys, values)},
            "points": _points(values),
            "base": json.dumps(base.to_dict(defaults=False)),
            "chunk_size": chunk_size,
            **json_safe(dict(extra)),
            "signature": signature,
            "layout": "chunks",
            "granrs_version": granrs_version(),
        }
        write_json(root / SWEEP_FILE, info)
        atomic_bytes(root / "scene.toml", base.to_toml().encode("utf-8"))
        metadata = {
            "granrs_version": granrs_version(),
            "scene": base.to_toml(),
            "units": str(base.get("units", "scaled")),
            "sweep": json.dumps(info),
        }
        return cls(root, info, metadata)

    def finished_chunks(self) -> dict[int, pl.DataFrame]:
        """The summary rows of every finished chunk, by chunk."""
        done = {}
        for chunk, part in chunk_parts(self.root / SUMMARY_DIR).items():
            try:
                frame = pl.read_parquet(part)
            except (OSError, pl.exceptions.PolarsError):
                continue
            if "status" in frame.columns and not (frame["status"] == "failed").any():
                done[chunk] = frame
        return done

    def write_chunk(self, chunk: int, summary: pl.DataFrame, tables: Mapping[str, Sequence[Any]]) -> None:
        """The chunk's tables, then its summary part (which marks it finished)."""
        name = _chunk_name(chunk)
        for table, pieces in tables.items():
            if not pieces:
                continue
            folder = self.root / TABLES_DIR / table
            folder.mkdir(parents=True, exist_ok=True)
            write_table(folder / name, _one_table(pieces), self.metadata)
        write_table(self.root / SUMMARY_DIR / name, summary.to_arrow(), self.metadata)


def _points(values: Sequence[Sequence[Any]]) -> int:
    n = 1
    for v in values:
        n *= len(v)
    return n


def _one_table(pieces: Sequence[Any]) -> pa.Table:
    tables = [p if isinstance(p, pa.Table) else pa.table(p) for p in pieces]
    return tables[0] if len(tables) == 1 else pa.concat_tables(tables, promote_options="permissive")
