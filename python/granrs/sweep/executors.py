"""Where a sweep's chunks run: here, one chunk after another, each on a
pool of worker threads in the core (GIL released); or as tasks of a dask
cluster. Each finished chunk is handed to a callback as it ends."""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Sequence
from typing import Any

import polars as pl

from .chunks import Chunk, dask_chunk, failed_chunk, run_chunk
from .grid import Grid
from .layout import SweepFolder
from .point import Measure

__all__ = ["default_workers", "run_local", "run_dask", "cluster_threads"]

#: ``finished(chunk, rows)``: a chunk's rows, as it ends.
Finished = Callable[[Chunk, pl.DataFrame], None]


def default_workers() -> int:
    """Worker threads of a local sweep: one per core. A chunk's points run
    on them in the core; writing a chunk takes milliseconds against its
    seconds of points, so no thread is kept aside for it."""
    return _cpu_count()


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def run_local(
    grid: Grid,
    chunks: Sequence[Chunk],
    folder: SweepFolder | None,
    finished: Finished,
    *,
    workers: int,
    tables: Sequence[str] | None,
    measure: Measure | None,
    progress: Callable[[int, int], Any] | None,
) -> None:
    for chunk in chunks:
        finished(
            chunk,
            run_chunk(grid, chunk, folder, threads=workers, tables=tables, measure=measure, progress=progress),
        )


def cluster_threads(client: Any) -> int:
    """Worker threads of a dask cluster (1 if it cannot tell)."""
    try:
        return max(1, sum(int(n) for n in client.nthreads().values()))
    except Exception:  # noqa: BLE001 - an unusual client still runs the sweep
        return 1


def run_dask(
    client: Any,
    grid: Grid,
    chunks: Sequence[Chunk],
    folder: SweepFolder | None,
    finished: Finished,
    *,
    tables: Sequence[str] | None,
    measure: Measure | None,
) -> None:
    try:
        from distributed import as_completed
    except ImportError as err:  # pragma: no cover - a client without distributed is unlikely
        raise ImportError("sweep(client=...) needs dask.distributed (pip install 'dask[distributed]')") from err
    # the grid travels once to each worker, not once a task
    shared = client.scatter(grid, broadcast=True)
    tag = uuid.uuid4().hex
    futures = {
        client.submit(
            dask_chunk, shared, chunk, folder, tables, measure, key=f"granrs-chunk-{tag}-{chunk.index}"
        ): chunk
        for chunk in chunks
    }
    try:
        for future in as_completed(list(futures)):
            chunk = futures[future]
            try:
                rows = future.result()
            except Exception as err:  # noqa: BLE001 - e.g. a dask worker that died: the chunk's rows say so
                rows = failed_chunk(grid, chunk, err)
            finished(chunk, rows)
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
