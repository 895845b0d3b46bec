"""A checkpoint in a partial folder: ``checkpoint.bin`` (the core's state,
an opaque blob) and ``checkpoint.json`` (the row count of each table at
that state, the blob's length and sha256); how the pair is written so that
a killed writer leaves the old checkpoint or the new one, never a mix (see
:mod:`granrs.folder`)."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .files import atomic_bytes

__all__ = [
    "CHECKPOINT_BLOB",
    "CHECKPOINT_INFO",
    "CHECKPOINT_FILES",
    "Checkpoint",
    "has_checkpoint",
    "read_checkpoint",
    "write_checkpoint",
]

CHECKPOINT_BLOB = "checkpoint.bin"
CHECKPOINT_INFO = "checkpoint.json"
#: The JSON written first, renamed into place after the blob.
CHECKPOINT_INFO_TMP = f".{CHECKPOINT_INFO}.tmp"
#: Every file a checkpoint may leave in a folder.
CHECKPOINT_FILES = (CHECKPOINT_BLOB, CHECKPOINT_INFO, CHECKPOINT_INFO_TMP)


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint in a partial folder: the core's state and the row count
    of each table at that state."""

    blob: bytes
    rows: dict[str, int]


def has_checkpoint(path: Path) -> bool:
    """Whether the folder ``path`` holds a checkpoint blob."""
    return (path / CHECKPOINT_BLOB).is_file()


def write_checkpoint(directory: Path, blob: bytes, rows: Mapping[str, int]) -> None:
    """Write the checkpoint ``blob`` with the row counts ``rows``: the JSON
    to a temporary name, the blob renamed into place, then the JSON."""
    info = {
        "rows": {str(k): int(v) for k, v in rows.items()},
        "bytes": len(blob),
        "sha256": hashlib.sha256(blob).hexdigest(),
    }
    info_tmp = directory / CHECKPOINT_INFO_TMP
    info_tmp.write_text(json.dumps(info), encoding="utf-8")
    atomic_bytes(directory / CHECKPOINT_BLOB, bytes(blob))
    os.replace(info_tmp, directory / CHECKPOINT_INFO)


def read_checkpoint(directory: Path) -> Checkpoint | None:
    """The last complete checkpoint in ``directory``, or None. A JSON left
    under its temporary name that matches the blob completes the step the
    writer was killed in."""
    blob_path = directory / CHECKPOINT_BLOB
    if not blob_path.is_file():
        return None
    blob = blob_path.read_bytes()
    digest = hashlib.sha256(blob).hexdigest()
    for candidate in (directory / CHECKPOINT_INFO, directory / CHECKPOINT_INFO_TMP):
        try:
            info = json.loads(candidate.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(info, dict) and info.get("sha256") == digest:
            if candidate.name != CHECKPOINT_INFO:
                os.replace(candidate, directory / CHECKPOINT_INFO)
            rows = info.get("rows") or {}
            return Checkpoint(blob, {str(k): int(v) for k, v in rows.items()})
    return None
