"""Parameter sweeps: a grid over scene keys, run in chunks of points - each
chunk one call into the Rust core (points edited, validated, run and
summarised there, GIL released) on local worker threads or as a task of a
dask cluster - with every finished chunk written at once.

Modules
-------

* :mod:`granrs.sweep.run` - :func:`sweep`, the whole sweep;
* :mod:`granrs.sweep.grid` - the grid as the core takes it (:class:`Grid`) and :func:`check_sweep`;
* :mod:`granrs.sweep.chunks` - one chunk of points: :func:`run_chunk`;
* :mod:`granrs.sweep.point` - one point alone: :func:`run_point`, :class:`PointOutcome`;
* :mod:`granrs.sweep.executors` - local worker threads or a dask cluster;
* :mod:`granrs.sweep.table` - the sweep table's rows and columns;
* :mod:`granrs.sweep.layout` - the sweep folder (sweep.json, summary/ and tables/ datasets);
* :mod:`granrs.sweep.result` - :class:`SweepResult` and :func:`sweep_tables`.
"""

from __future__ import annotations

from .executors import default_workers
from .chunks import run_chunk
from .grid import Grid, check_sweep, sweep_points
from .layout import SWEEP_FILE
from .point import Measure, PointOutcome, run_point
from .result import SweepResult, sweep_tables
from .run import TABLE_INTERVAL, sweep
from .table import ERROR_COLUMN, POINT_COLUMN, STATUS_COLUMN, rows_to_frame

__all__ = [
    "sweep",
    "sweep_points",
    "Grid",
    "run_chunk",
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
