"""A sweep folder read back: :class:`SweepResult` (:func:`granrs.load`) and
:func:`sweep_tables`, one table of every finished point concatenated."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import polars as pl

from ..result import Result, folder_scene
from ..scene import Scene
from .layout import POINTS_DIR, SWEEP_FILE, point_folder, swept_keys
from .table import ERROR_COLUMN, POINT_COLUMN, rows_to_frame, summary_row

__all__ = ["SweepResult", "sweep_tables"]


def sweep_tables(
    out: str | os.PathLike[str],
    table: str = "energy",
    lazy: bool = False,
) -> pl.DataFrame | pl.LazyFrame:
    """One table (``energy``, ``interface``, ``granules``, ``field``) of every
    finished point of the sweep written to ``out``, concatenated: the
    point's rows with ``point`` and the swept parameters as leading columns
    (from ``out/summary.parquet``; a swept key named like a column of the
    table, e.g. ``boundary``, is called ``swept.<key>``). Points that failed
    or did not record the table are left out. ``lazy=True`` returns a LazyFrame (nothing is read
    until it is collected)."""
    root = Path(out)
    summary = pl.read_parquet(root / "summary.parquet")
    keys = [k for k in swept_keys(root) if k in summary.columns]
    frames: list[pl.LazyFrame] = []
    for row in summary.filter(pl.col(ERROR_COLUMN).is_null()).iter_rows(named=True):
        path = point_folder(root, row[POINT_COLUMN]) / f"{table}.parquet"
        if not path.is_file():
            continue
        scan = pl.scan_parquet(path)
        columns = scan.collect_schema().names()
        leading = [pl.lit(row[POINT_COLUMN], dtype=pl.Int64).alias(POINT_COLUMN)]
        # a swept key named like a column of the table (e.g. "boundary") is "swept.<key>"
        leading += [pl.lit(row[k], dtype=summary.schema[k]).alias(f"swept.{k}" if k in columns else k) for k in keys]
        frames.append(scan.select([*leading, pl.all()]))
    if not frames:
        raise FileNotFoundError(f"no finished point of {root} recorded the {table!r} table")
    combined = pl.concat(frames, how="vertical_relaxed")
    return combined if lazy else combined.collect()


class SweepResult:
    """A sweep folder read back as one object (:func:`granrs.load`).

    ``table`` has one row per point, as :func:`sweep` returned it; the
    finished points read back as :class:`~granrs.Result` by index
    (``res[3]``, ``res.results()``), and :meth:`tables` concatenates one
    table of every finished point.
    """

    def __init__(
        self, path: Path, table: pl.DataFrame, keys: list[str], scene: Scene | None, info: dict[str, Any]
    ) -> None:
        self.path = path
        self.table = table
        self.keys = keys
        self.scene = scene
        self.info = info

    @classmethod
    def read(cls, directory: str | os.PathLike[str]) -> SweepResult:
        root = Path(directory)
        try:
            info = json.loads((root / SWEEP_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise FileNotFoundError(f"{root}: no readable {SWEEP_FILE}, so not a sweep folder") from err
        keys = [k for k in info.get("keys", []) if isinstance(k, str)]
        return cls(root, cls._table(root, keys), keys, folder_scene(root), info)

    @staticmethod
    def _table(root: Path, keys: list[str]) -> pl.DataFrame:
        """summary.parquet, with the rows of points finished after it was
        last written (a killed sweep) taken from their folders."""
        table = pl.read_parquet(root / "summary.parquet") if (root / "summary.parquet").is_file() else None
        known = set() if table is None else set(table.filter(pl.col(ERROR_COLUMN).is_null())[POINT_COLUMN].to_list())
        extra: dict[int, dict[str, Any]] = {}
        for point in (root / POINTS_DIR).iterdir() if (root / POINTS_DIR).is_dir() else []:
            if not point.name.isdigit() or int(point.name) in known:
                continue
            try:
                summary = json.loads((point / "summary.json").read_text(encoding="utf-8"))
                signature = json.loads((point / "point.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            head = {POINT_COLUMN: int(point.name), **dict(signature.get("values", {}))}
            extra[int(point.name)] = summary_row(head, summary)
        if not extra:
            return table if table is not None else rows_to_frame([], first=[POINT_COLUMN, *keys])
        rows = {} if table is None else {r[POINT_COLUMN]: r for r in table.iter_rows(named=True)}
        rows.update(extra)
        return rows_to_frame([rows[i] for i in sorted(rows)], first=[POINT_COLUMN, *keys])

    @property
    def finished(self) -> list[int]:
        """Indices of the points with a complete result folder."""
        points = self.path / POINTS_DIR
        if not points.is_dir():
            return []
        return sorted(int(p.name) for p in points.iterdir() if p.name.isdigit() and (p / "summary.json").is_file())

    def point(self, index: int) -> Result:
        """The result of point ``index`` (KeyError if it did not finish)."""
        folder = point_folder(self.path, index)
        if not (folder / "summary.json").is_file():
            raise KeyError(f"point {index} of {self.path} has no result")
        return Result.read(folder)

    __getitem__ = point

    def results(self) -> dict[int, Result]:
        """Every finished point's result by index (tables read lazily)."""
        return {i: self.point(i) for i in self.finished}

    def tables(self, table: str = "energy", lazy: bool = False) -> pl.DataFrame | pl.LazyFrame:
        """One table of every finished point, concatenated (see
        :func:`sweep_tables`)."""
        return sweep_tables(self.path, table, lazy=lazy)

    def __len__(self) -> int:
        return self.table.height

    def __repr__(self) -> str:
        failed = (
            self.table.filter(pl.col(ERROR_COLUMN).is_not_null()).height if ERROR_COLUMN in self.table.columns else 0
        )
        return f"SweepResult({str(self.path)!r}, keys={self.keys}, points={len(self)}, failed={failed})"
