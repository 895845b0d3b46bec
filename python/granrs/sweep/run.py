"""Running a sweep: :func:`sweep` checks the grid in the core, opens the
sweep folder, keeps its finished chunks, runs the others on an executor
and gathers the sweep table."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

from ..folder.parts import write_table
from ..progress import SweepProgress
from ..scene import SceneLike, as_scene
from .chunks import MAX_CHUNKS, Chunk, plan_chunk_size
from .executors import cluster_threads, default_workers, run_dask, run_local
from .grid import Grid, check_sweep
from .layout import SweepFolder
from .point import Measure
from .table import STATUS_COLUMN, sweep_frame

__all__ = ["sweep", "TABLE_INTERVAL", "SUMMARY_FILE"]

#: Kept for scripts that read it: summary.parquet is no longer rewritten
#: while a sweep runs (each chunk writes its own part), only at the end.
TABLE_INTERVAL = 1.0

#: The whole sweep table in one file, written when a sweep ends.
SUMMARY_FILE = "summary.parquet"


def _tables_asked(tables: Sequence[str] | bool | None) -> Sequence[str] | None:
    """The tables a sweep writes: none by default, every recorded one for
    True (the core's None), else those named."""
    if tables is None or tables is False:
        return ()
    if tables is True:
        return None
    if isinstance(tables, str):
        return (tables,)
    return tuple(tables)


def _measure_name(measure: Any) -> str | None:
    if measure is None:
        return None
    return f"{getattr(measure, '__module__', '?')}.{getattr(measure, '__qualname__', repr(measure))}"


def _base_info(base: Any) -> dict[str, Any]:
    """The base scene's plan (work and table estimates), empty if the base
    itself does not compile (its points may: a sweep can repair a key)."""
    try:
        return dict(base.info())
    except Exception:  # noqa: BLE001 - any refusal: plan without it
        return {}


def sweep(
    scene: SceneLike,
    params: Mapping[str, Iterable[Any]],
    out: str | os.PathLike[str] | None = None,
    progress: bool = False,
    chunk_size: int | None = None,
    *,
    workers: int | None = None,
    client: Any = None,
    measure: Measure | None = None,
    tables: Sequence[str] | bool | None = None,
    strict: bool = False,
    points_per_chunk: int | None = None,
) -> pl.DataFrame:
    """Run every point of the grid over ``params`` (``{dotted key: values}``).

    Returns one row per point: ``point`` (the index), one column per swept
    key (named by the key), the summary fields (see
    :func:`granrs.metrics.summarize`; built in the core), ``status``
    (``"ok"``, ``"refused"`` or ``"failed"``) and ``error`` - null when the
    point ran, else ``"refused: <message>"`` or ``"failed: <message>"`` (a
    bad point never raises). In a sweep over ``boundary.kind``, keys a
    point's kind does not take are dropped there and named in its
    ``dropped`` column.

    The points run in chunks (``points_per_chunk``; default: the grid in
    at most 32 chunks of at least :data:`~granrs.sweep.chunks.CHUNK_WORK`
    estimated work each, at least eight per worker thread on a cluster),
    each one call
    into the core: edits applied and validated there, the points on
    ``workers`` threads (default :func:`default_workers`, one per core;
    ``chunk_size`` is the old name of this argument), their summaries
    built there. With ``client`` (a ``dask.distributed.Client``) every
    chunk is a dask task on a worker's threads instead.

    With ``out``, each chunk is written as it finishes (by the thread or
    dask worker that ran it): its rows as ``out/summary/chunk-<c>.parquet``,
    and with ``tables`` (names, or True for every recorded one; default
    none) each table of its points as ``out/tables/<table>/chunk-<c>.parquet``
    with a ``point`` column. ``out/summary.parquet`` is the whole table,
    written at the end. A later call with the same scene, values, tables
    and measure runs only the chunks that did not finish (or had a failed
    point). :func:`granrs.load` reads the folder back.

    ``measure(result) -> {name: value}`` adds fields of your own to each
    point's row; such a sweep runs its points one by one in Python (each
    needs its Result), and ``measure`` must be picklable for dask.

    Every point's scene is validated (in the core, in parallel) before any
    point runs. A swept key refused at every point (misspelt, or not a key
    of this scene) raises SceneError naming it, once; with ``strict=True``
    so does a value refused at every point that has it (see
    :func:`check_sweep`). Other refused points are rows with their error.

    ``progress=True`` draws a progress bar with an ETA on stderr. Ctrl-C
    stops the running chunk at once (its points are not kept), and is
    raised; finished chunks stay in ``out``.
    """
    base = as_scene(scene)
    grid = Grid.of(base, params)
    keys = list(grid.keys)
    n_workers = workers if workers is not None else chunk_size
    n_workers = n_workers if n_workers is not None and n_workers > 0 else default_workers()
    refused = check_sweep(base, params, values=strict, _grid=grid, _threads=n_workers)
    wanted = _tables_asked(tables)
    total = len(grid)
    out_dir = Path(out) if out is not None else None
    if points_per_chunk is not None and points_per_chunk > 0:
        size = int(points_per_chunk)
    else:
        threads = cluster_threads(client) if client is not None else 1
        chunks_at_most = MAX_CHUNKS if client is None else max(MAX_CHUNKS, 8 * threads)
        info = _base_info(base)
        table_bytes = None
        if out_dir is not None and wanted != ():
            table_bytes = float(info.get("memory_tables") or 0.0)
        # a cluster's tasks: eight a worker thread at least, to balance them
        min_chunks = 1 if client is None else 8 * threads
        work = info.get("work_estimate")
        size = plan_chunk_size(total, chunks_at_most, table_bytes, work, min_chunks)
    folder = None
    done: dict[int, pl.DataFrame] = {}
    if out_dir is not None:
        extra = {"tables": None if wanted is None else list(wanted), "measure": _measure_name(measure)}
        folder = SweepFolder.open(out_dir, base, keys, grid.values, size, extra)
        size = int(folder.info["chunk_size"])
        done = folder.finished_chunks()
    chunks = [Chunk(c, c * size, min(total, (c + 1) * size)) for c in range(math.ceil(total / size))]
    done = {c: f for c, f in done.items() if c < len(chunks) and f.height == chunks[c].points}
    pending = [c for c in chunks if c.index not in done]

    refused_before = sum(int((f[STATUS_COLUMN] == "refused").sum()) for f in done.values())
    skipped = sum(f.height for f in done.values()) - refused_before
    pending_points = {int(p) for c in pending for p in grid.point_at(np.arange(c.start, c.stop))} if refused else set()
    refused_pending = sum(1 for i, _ in refused if i in pending_points)
    bar = SweepProgress(bool(progress), total, skipped, refused_before + refused_pending)
    frames = dict(done)

    def finished(chunk: Chunk, rows: pl.DataFrame) -> None:
        frames[chunk.index] = rows
        status = rows[STATUS_COLUMN]
        bar.advance(int((status != "refused").sum()), int((status == "failed").sum()))

    bar.draw(force=True)
    try:
        if client is not None and pending:
            run_dask(client, grid, pending, folder, finished, tables=wanted, measure=measure)
        elif pending:
            run_local(
                grid,
                pending,
                folder,
                finished,
                workers=n_workers,
                tables=wanted,
                measure=measure,
                progress=bar.chunk if bar.enabled else None,
            )
    finally:
        bar.close()
    table = sweep_frame((frames[c] for c in sorted(frames)), keys)
    if folder is not None:
        write_table(out_dir / SUMMARY_FILE, table.to_arrow(), folder.metadata)  # type: ignore[operator]
    return table
