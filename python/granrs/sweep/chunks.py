"""A chunk of a sweep's points: consecutive run positions of the grid (see
:meth:`Grid.point_at`), run in the core in one call - edits applied and
validated, points on a pool of threads, summaries built there - and handed
back as one table of rows; with a folder, written as one part of each
dataset. With a ``measure``, the points run one by one in Python instead
(the measure needs each point's Result)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import polars as pl

from .. import _core
from ..result import to_polars
from ..scene import SceneError
from .grid import Grid
from .layout import SweepFolder
from .point import Measure, PointOutcome, point_result
from .table import ERROR_COLUMN, POINT_COLUMN, STATUS_COLUMN, rows_to_frame

__all__ = ["Chunk", "run_chunk", "plan_chunk_size", "failed_chunk", "MAX_CHUNKS", "TABLE_CHUNK_BYTES"]

#: A sweep is cut into at most this many chunks (more on a dask cluster:
#: eight per worker thread), so that its folder holds few files whatever
#: the number of points.
MAX_CHUNKS = 32

#: A chunk that keeps tables holds at most about this many bytes of them.
TABLE_CHUNK_BYTES = 256 << 20

#: A chunk holds at least this much work (the base scene's
#: ``info()["work_estimate"]`` a point; a unit is ~6 ns on this project's
#: 2-core test machine, so ~0.3 s): a chunk costs 2-4 ms of its own (the
#: core call, its rows' table, its part file), which 32 chunks of 4000
#: points of 0.25 ms paid 7-10% for (benchmarks/sweep_efficiency.py --scale).
CHUNK_WORK = 5e7


@dataclass(frozen=True)
class Chunk:
    """Chunk ``index``: run positions ``start`` to ``stop`` (excluded)."""

    index: int
    start: int
    stop: int

    @property
    def points(self) -> int:
        return self.stop - self.start


def plan_chunk_size(
    points: int,
    chunks: int,
    table_bytes: float | None = None,
    work: float | None = None,
    min_chunks: int = 1,
) -> int:
    """Points a chunk: ``points`` in at most ``chunks`` chunks, and at least
    :data:`CHUNK_WORK` of ``work`` (a point's) in each, but in at least
    ``min_chunks`` chunks (a cluster's workers each get some); fewer points
    a chunk when each keeps ``table_bytes`` of tables."""
    size = max(1, math.ceil(points / max(1, chunks)))
    if work is not None and work > 0:
        size = max(size, math.ceil(CHUNK_WORK / work))
    size = min(size, max(1, math.ceil(points / max(1, min_chunks))))
    if table_bytes:
        size = min(size, max(1, int(TABLE_CHUNK_BYTES // max(1.0, table_bytes))))
    return size


def _with_swept(frame: pl.DataFrame, grid: Grid) -> pl.DataFrame:
    """``point``, the swept values (they win over summary fields of the same
    name, e.g. ``t_end``), the summary fields, ``status`` and ``error``."""
    points = frame[POINT_COLUMN].to_numpy()
    gone = {POINT_COLUMN, *grid.keys}
    # one frame built from its columns: a drop and an hstack of frames
    # took twice as long, a sixth of a chunk's own cost
    rest = [s for s in frame.iter_columns() if s.name not in gone]
    return pl.DataFrame([frame[POINT_COLUMN].cast(pl.Int64), *grid.columns(points), *rest])


def failed_chunk(grid: Grid, chunk: Chunk, err: BaseException) -> pl.DataFrame:
    """The rows of a chunk whose task raised (a dask worker that died)."""
    outcome = PointOutcome.failure(err, name_type=True)
    points = grid.point_at(np.arange(chunk.start, chunk.stop))
    frame = pl.DataFrame(
        {
            POINT_COLUMN: pl.Series(points, dtype=pl.Int64),
            STATUS_COLUMN: [outcome.status] * len(points),
            ERROR_COLUMN: [outcome.error] * len(points),
        }
    )
    return _with_swept(frame, grid)


def _core_chunk(
    grid: Grid, chunk: Chunk, threads: int | None, tables: Sequence[str] | None, progress: Any
) -> tuple[pl.DataFrame, dict[str, list[Any]]]:
    summary, raw = _core.sweep_chunk(
        *grid.core_args(),
        chunk.start,
        chunk.stop,
        threads=threads,
        tables=None if tables is None else list(tables),
        progress=progress,
    )
    return to_polars(summary), {name: list(pieces) for name, pieces in raw.items()}


def _measured_chunk(
    grid: Grid, chunk: Chunk, measure: Measure, tables: Sequence[str] | None, progress: Any
) -> tuple[pl.DataFrame, dict[str, list[Any]]]:
    rows: list[dict[str, Any]] = []
    kept: dict[str, list[Any]] = {}
    for n, index in enumerate(grid.point_at(np.arange(chunk.start, chunk.stop)).tolist()):
        head = {POINT_COLUMN: index}
        try:
            scene, _ = grid.point_scene(index)
        except SceneError as err:
            rows.append(PointOutcome.refusal(err).row(head))
            continue
        outcome, result = point_result(scene, measure)
        rows.append(outcome.row(head))
        if result is not None:
            for name, frame in result.tables.items():
                if tables is None or name in tables:
                    kept.setdefault(name, []).append(
                        frame.select(pl.lit(index, dtype=pl.Int64).alias(POINT_COLUMN), pl.all()).to_arrow()
                    )
        if progress is not None:
            progress(n + 1, chunk.points)
    return rows_to_frame(rows, first=[POINT_COLUMN]), kept


def run_chunk(
    grid: Grid,
    chunk: Chunk,
    folder: SweepFolder | None = None,
    *,
    threads: int | None = None,
    tables: Sequence[str] | None = (),
    measure: Measure | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> pl.DataFrame:
    """Run one chunk; its rows (``point``, the swept values, the summary
    fields, ``status``, ``error``). With ``folder``, its tables (those
    named in ``tables``; None: every recorded one) and then its summary
    part are written there - by whoever runs this function, a local thread
    or a dask worker (which then needs the same file system)."""
    if measure is None:
        frame, kept = _core_chunk(grid, chunk, threads, tables if folder is not None else (), progress)
    else:
        frame, kept = _measured_chunk(grid, chunk, measure, tables if folder is not None else (), progress)
    frame = _with_swept(frame, grid)
    if folder is not None:
        folder.write_chunk(chunk.index, frame, kept)
    return frame


def dask_chunk(
    grid: Grid,
    chunk: Chunk,
    folder: SweepFolder | None,
    tables: Sequence[str] | None,
    measure: Measure | None,
) -> pl.DataFrame:
    """:func:`run_chunk` as a dask task: on the worker's threads. Response
    kernels are cached per process, so a worker reuses them across its
    chunks."""
    threads: int | None = None
    try:
        from distributed import get_worker

        threads = int(get_worker().state.nthreads)
    except (ImportError, ValueError, AttributeError):
        pass  # not on a worker: the core's pool, one thread per core it may use
    return run_chunk(grid, chunk, folder, threads=threads, tables=tables, measure=measure)
