"""The sweep table: one row per point - ``point``, the swept values, the
point's summary fields, ``status`` and ``error`` - and its typed columns."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import polars as pl

from ..folder.files import json_safe

__all__ = ["POINT_COLUMN", "ERROR_COLUMN", "STATUS_COLUMN", "rows_to_frame", "summary_row", "sweep_frame"]

#: Columns that come before the swept parameters in every sweep table.
POINT_COLUMN = "point"
ERROR_COLUMN = "error"
#: How each point ended: ``"ok"``, ``"refused"`` or ``"failed"`` (the
#: column before ``error``; :class:`PointOutcome`).
STATUS_COLUMN = "status"


def _polars_column(name: str, values: Sequence[Any]) -> pl.Series:
    present = [v for v in values if v is not None]
    if not present:
        # Unmeasurable everywhere (e.g. no breather): numbers are what the
        # column would hold, and a typed column concatenates with later sweeps.
        return pl.Series(name, values, dtype=pl.Float64)
    if all(isinstance(v, bool) for v in present):
        return pl.Series(name, values, dtype=pl.Boolean)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pl.Series(name, values, dtype=pl.Int64)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pl.Series(name, [None if v is None else float(v) for v in values], dtype=pl.Float64)
    if all(isinstance(v, str) for v in present):
        return pl.Series(name, values, dtype=pl.Utf8)
    if all(isinstance(v, list) for v in present):
        try:
            if all(isinstance(x, (int, float)) and not isinstance(x, bool) for v in present for x in v):
                if all(isinstance(x, int) for v in present for x in v):
                    return pl.Series(name, values, dtype=pl.List(pl.Int64))
                return pl.Series(
                    name, [None if v is None else [float(x) for x in v] for v in values], dtype=pl.List(pl.Float64)
                )
            return pl.Series(name, values, strict=False)
        except (TypeError, ValueError, pl.exceptions.PolarsError):
            pass
    # Mixed kinds: keep the information as JSON text rather than fail the sweep.
    return pl.Series(name, [None if v is None else json.dumps(json_safe(v)) for v in values], dtype=pl.Utf8)


def rows_to_frame(rows: Sequence[Mapping[str, Any]], first: Sequence[str] = ()) -> pl.DataFrame:
    """One DataFrame from rows with differing keys (missing -> null); the
    ``first`` columns lead, the status and error columns end. A row without
    a status (a table written before the column existed) gets the one its
    error says."""
    names: list[str] = list(first)
    for row in rows:
        names.extend(k for k in row if k not in names)
    for tail in (STATUS_COLUMN, ERROR_COLUMN):
        if tail in names:
            names.remove(tail)
        names.append(tail)
    if not rows:
        return pl.DataFrame(
            {n: pl.Series(n, [], dtype=pl.Utf8) if n in (STATUS_COLUMN, ERROR_COLUMN) else [] for n in names}
        )
    rows = [row if row.get(STATUS_COLUMN) is not None else {**row, STATUS_COLUMN: _status_of(row)} for row in rows]
    frame = pl.DataFrame([_polars_column(n, [json_safe(row.get(n)) for row in rows]) for n in names])
    return frame.with_columns(pl.col(STATUS_COLUMN).cast(pl.Utf8), pl.col(ERROR_COLUMN).cast(pl.Utf8))


def _status_of(row: Mapping[str, Any]) -> str:
    """The status of a row that has only an error text (an older table)."""
    error = row.get(ERROR_COLUMN)
    if error is None:
        return "ok"
    return "refused" if str(error).startswith("refused") else "failed"


def summary_row(head: Mapping[str, Any], summary: Mapping[str, Any]) -> dict[str, Any]:
    row = dict(head)
    for key, value in summary.items():
        # The swept value wins over a summary field of the same name (t_end);
        # the version that wrote a stored point would make a re-read table
        # differ from the table of the run.
        if key not in row and key != ERROR_COLUMN and key != "granrs_version":
            row[key] = value
    row[STATUS_COLUMN] = "ok"
    row[ERROR_COLUMN] = None
    return row


def sweep_frame(frames: Iterable[pl.DataFrame], keys: Sequence[str]) -> pl.DataFrame:
    """Chunks' rows as one sweep table in point order: ``point``, the swept
    keys, the summary fields, ``status`` and ``error`` last."""
    parts = [f for f in frames if f.height]
    if not parts:
        return pl.DataFrame(
            {
                POINT_COLUMN: pl.Series([], dtype=pl.Int64),
                **{k: pl.Series([], dtype=pl.Float64) for k in keys},
                STATUS_COLUMN: pl.Series([], dtype=pl.Utf8),
                ERROR_COLUMN: pl.Series([], dtype=pl.Utf8),
            }
        )
    frame = pl.concat(parts, how="diagonal_relaxed") if len(parts) > 1 else parts[0]
    head = [POINT_COLUMN, *keys]
    tail = [c for c in ("dropped", STATUS_COLUMN, ERROR_COLUMN) if c in frame.columns]
    middle = [c for c in frame.columns if c not in head and c not in tail]
    return frame.select([*head, *middle, *tail]).sort(POINT_COLUMN)
