"""Where a sweep's points run: local worker threads (each point in the
Rust core, GIL released) or a dask cluster; each finished point is handed
to a callback as it ends."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Any

from ..scene import Scene
from .point import Measure, PointOutcome, run_point

__all__ = ["default_workers", "run_threads", "run_dask"]


def default_workers() -> int:
    """Worker threads of a local sweep: one per core, plus one. The core's
    pool (rayon, one thread per core) computes at most one point per core;
    the extra thread keeps a point queued there while a finished point's
    summary and tables are built and written in Python, so that no core
    waits for that (measured: no loss, and 1-3% faster with tables
    written, on 2 cores - benchmarks/sweep_efficiency.py)."""
    return _cpu_count() + 1


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def outcome_of(future: Any) -> PointOutcome:
    try:
        outcome = future.result()
    except Exception as err:  # noqa: BLE001 - e.g. a dask worker that died
        return PointOutcome.failure(err, name_type=True)
    if not isinstance(outcome, PointOutcome):
        return PointOutcome.failure(f"a worker returned {type(outcome).__name__}, not a point outcome")
    return outcome


def run_threads(
    workers: int,
    pending: Sequence[tuple[int, Scene, dict[str, Any]]],
    point_dir: Any,
    finished: Any,
    measure: Measure | None,
    tables: Sequence[str] | None,
) -> None:
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="granrs-sweep")
    futures = {pool.submit(run_point, s, point_dir(i), sig, measure, tables): i for i, s, sig in pending}
    waiting = set(futures)
    try:
        while waiting:
            done, waiting = wait(waiting, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=futures.__getitem__):
                finished(futures[future], outcome_of(future))
    except KeyboardInterrupt:
        for future in waiting:
            future.cancel()
        running = [f for f in waiting if not f.cancelled()]
        if running:
            print(
                f"\ngranrs sweep: interrupted; waiting for the {len(running)} running point(s) to finish",
                file=sys.stderr,
                flush=True,
            )
        pool.shutdown(wait=True)
        for future in running:
            finished(futures[future], outcome_of(future))
        raise
    pool.shutdown(wait=True)


def run_dask(
    client: Any,
    pending: Sequence[tuple[int, Scene, dict[str, Any]]],
    point_dir: Any,
    finished: Any,
    measure: Measure | None,
    tables: Sequence[str] | None,
) -> None:
    try:
        from distributed import as_completed
    except ImportError as err:  # pragma: no cover - a client without distributed is unlikely
        raise ImportError("sweep(client=...) needs dask.distributed (pip install 'dask[distributed]')") from err
    futures = {
        client.submit(run_point, s.to_json(), point_dir(i), sig, measure, tables, pure=False): i
        for i, s, sig in pending
    }
    try:
        for future in as_completed(list(futures)):
            finished(futures[future], outcome_of(future))
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
