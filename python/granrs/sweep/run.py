"""Running a sweep: :func:`sweep` checks the grid, opens the sweep folder,
reads finished points back, runs the others on an executor and keeps the
sweep table up to date."""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import polars as pl

from ..progress import SweepProgress
from ..scene import Scene, SceneError, SceneLike, as_scene
from .executors import default_workers, run_dask, run_threads
from .grid import check_sweep, prepare_points, sweep_points
from .layout import open_sweep_folder, point_folder, write_summary_table
from .point import Measure, PointOutcome, point_signature, stored_summary
from .table import POINT_COLUMN, STATUS_COLUMN, summary_row

__all__ = ["sweep", "TABLE_INTERVAL"]

#: summary.parquet is rewritten at most this often (seconds) while a sweep
#: runs, and always at its end.
TABLE_INTERVAL = 1.0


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
    tables: Sequence[str] | None = None,
    strict: bool = False,
) -> pl.DataFrame:
    """Run every point of the grid over ``params`` (``{dotted key: values}``).

    Returns one row per point: ``point`` (the index), one column per swept
    key (named by the key), the summary fields (see
    :func:`granrs.metrics.summarize`), ``status`` (``"ok"``,
    ``"refused"`` or ``"failed"``) and ``error`` - null when the point
    ran, else ``"refused: <message>"`` or ``"failed: <message>"`` (a bad
    point never raises).

    Locally, ``workers`` worker threads (default :func:`default_workers`:
    one per core plus one; ``chunk_size`` is the old name of this argument)
    each run one point at a time in the Rust core, GIL released, on the
    core's pool of one thread per core. With ``client`` (a
    ``dask.distributed.Client``), every point is a dask task instead
    (:func:`run_point` on a worker), and ``workers`` is ignored.

    With ``out``, each point is written as soon as it finishes (by the
    thread or dask worker that ran it): its tables as
    ``out/points/<index>/<table>.parquet`` (read them all back with
    :func:`sweep_tables`), ``scene.toml``, ``point.json`` and
    ``summary.json``; ``out/summary.parquet`` is rewritten as points finish
    (at most once a second, and at the end). A later call with the same scene and values reads finished
    points back (those with ``summary.json`` written for the same scene)
    instead of running them; failed points leave no summary.json, so they
    run again.

    ``measure(result) -> {name: value}`` adds fields of your own to each
    point's row (and summary.json), computed where the point ran, e.g. a
    number reduced from the granules table; it must be picklable for dask.
    ``tables`` names the tables written per point (default: all recorded;
    ``[]``: none, only summary.json, scene.toml and point.json).

    Every point's scene is validated before any point runs. A swept key
    refused at every point (misspelt, or not a key of this scene) raises
    SceneError naming it, once; with ``strict=True`` so does a value
    refused at every point that has it (see :func:`check_sweep`). Other
    refused points are rows with their error.

    ``progress=True`` draws a progress bar with an ETA on stderr. Ctrl-C
    stops starting new points, waits for those running (the core cannot
    stop a point run from a worker thread), writes the table and re-raises.
    """
    base = as_scene(scene)
    points = sweep_points(params)
    keys = list(params)
    prepared = prepare_points(base, points)
    check_sweep(base, params, values=strict, _prepared=(points, prepared))
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        open_sweep_folder(out_dir, base, keys, points)

    rows: dict[int, dict[str, Any]] = {}
    pending: list[tuple[int, Scene, dict[str, Any]]] = []
    for index, (values, point_scene) in enumerate(zip(points, prepared)):
        head: dict[str, Any] = {POINT_COLUMN: index, **values}
        if isinstance(point_scene, SceneError):
            # Same wording as the core's refusals from simulate_many.
            rows[index] = PointOutcome.refusal(point_scene).row(head)
            continue
        signature = point_signature(point_scene, values, measure)
        if out_dir is not None:
            stored = stored_summary(point_folder(out_dir, index), signature)
            if stored is not None:
                rows[index] = summary_row(head, stored)
                continue
        pending.append((index, point_scene, signature))

    refused = sum(1 for row in rows.values() if row.get(STATUS_COLUMN) == "refused")
    bar = SweepProgress(bool(progress), len(points), len(rows) - refused, refused)

    last_table = [0.0]

    def finished(index: int, outcome: PointOutcome) -> None:
        rows[index] = outcome.row({POINT_COLUMN: index, **points[index]})
        # the point itself is on disk already; the table follows at most
        # every TABLE_INTERVAL seconds (rebuilding it is O(points))
        if out_dir is not None and time.monotonic() - last_table[0] >= TABLE_INTERVAL:
            write_summary_table(rows, keys, out_dir)
            last_table[0] = time.monotonic()
        bar.update(failed=not outcome.ok)

    def point_dir(index: int) -> str | None:
        return None if out_dir is None else str(point_folder(out_dir, index))

    bar.draw(force=True)
    try:
        if not pending:
            pass
        elif client is not None:
            run_dask(client, pending, point_dir, finished, measure, tables)
        else:
            n = workers if workers is not None else chunk_size
            n = n if n is not None and n > 0 else default_workers()
            run_threads(min(n, len(pending)), pending, point_dir, finished, measure, tables)
    except KeyboardInterrupt:
        bar.close()
        write_summary_table(rows, keys, out_dir)
        raise
    bar.close()
    return write_summary_table(rows, keys, out_dir)
