"""Parameter sweeps: a grid over scene keys, run in parallel - on local
worker threads (each point in the Rust core, GIL released) or on a dask
cluster - with every finished point written at once.

Modules
-------

* :mod:`granrs.sweep.run` - :func:`sweep`, the whole sweep;
* :mod:`granrs.sweep.grid` - the points of the grid and :func:`check_sweep`;
* :mod:`granrs.sweep.point` - one point: :func:`run_point`, :class:`PointOutcome`;
* :mod:`granrs.sweep.executors` - local worker threads or a dask cluster;
* :mod:`granrs.sweep.table` - the sweep table's rows and columns;
* :mod:`granrs.sweep.layout` - the sweep folder (sweep.json, points/, summary.parquet);
* :mod:`granrs.sweep.result` - :class:`SweepResult` and :func:`sweep_tables`.
"""

from __future__ import annotations

from .executors import default_workers
from .grid import check_sweep, sweep_points
from .layout import SWEEP_FILE
from .point import Measure, PointOutcome, run_point
from .result import SweepResult, sweep_tables
from .run import TABLE_INTERVAL, sweep
from .table import ERROR_COLUMN, POINT_COLUMN, STATUS_COLUMN, rows_to_frame

__all__ = [
    "sweep",
    "sweep_points",
    "sweep_tables",
    "run_point",
    "PointOutcome",
    "rows_to_frame",
    "check_sweep",
    "SweepResult",
    "default_workers",
    "Measure",
    "POINT_COLUMN",
    "ERROR_COLUMN",
    "STATUS_COLUMN",
    "SWEEP_FILE",
    "TABLE_INTERVAL",
]
