"""A sweep folder read back: :class:`SweepResult` (:func:`granrs.load`) and
:func:`sweep_tables`, one table of every finished point concatenated -
lazily, from the datasets of the chunked layout (:mod:`granrs.sweep.layout`),
or from the point folders of a sweep written before it."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import polars as pl

from ..result import Result, folder_scene
from ..scene import Scene
from .grid import Grid
from .layout import POINTS_DIR, SUMMARY_DIR, SWEEP_FILE, TABLES_DIR, chunk_parts, point_folder, swept_keys
from .table import ERROR_COLUMN, POINT_COLUMN, STATUS_COLUMN, rows_to_frame, summary_row, sweep_frame

__all__ = ["SweepResult", "sweep_tables"]

#: Columns of the sweep table that are not summary fields.
_NOT_SUMMARY = (POINT_COLUMN, STATUS_COLUMN, ERROR_COLUMN, "dropped")


def _chunked(root: Path) -> bool:
    return (root / SUMMARY_DIR).is_dir()


def _scan_all(paths: list[Path]) -> pl.LazyFrame | None:
    scans = [pl.scan_parquet(p) for p in paths]
    if not scans:
        return None
    return scans[0] if len(scans) == 1 else pl.concat(scans, how="diagonal_relaxed")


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
    if _chunked(root):
        return SweepResult.read(root).tables(table, lazy=lazy)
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

    ``table`` has one row per point, as :func:`sweep` returned it (read
    from the summary parts when first used; :meth:`scan` is the same table
    as a LazyFrame); the finished points read back as
    :class:`~granrs.Result` by index (``res[3]``, ``res.results()``), and
    :meth:`tables` gives one table of every finished point.
    """

    def __init__(
        self,
        path: Path,
        table: pl.DataFrame | None,
        keys: list[str],
        scene: Scene | None,
        info: dict[str, Any],
    ) -> None:
        self.path = path
        self._table = table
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
        table = None if _chunked(root) else cls._legacy_table(root, keys)
        return cls(root, table, keys, folder_scene(root), info)

    # -- the sweep table ----------------------------------------------------

    def _summary_parts(self) -> dict[int, Path]:
        return chunk_parts(self.path / SUMMARY_DIR)

    def scan(self) -> pl.LazyFrame:
        """The sweep table as a LazyFrame over its part files (a folder of
        the layout before chunks: the table itself)."""
        if not _chunked(self.path):
            return self.table.lazy()
        scan = _scan_all(list(self._summary_parts().values()))
        if scan is None:
            return rows_to_frame([], first=[POINT_COLUMN, *self.keys]).lazy()
        return scan

    @property
    def table(self) -> pl.DataFrame:
        """One row per point that finished (a killed sweep: those of its
        finished chunks), in point order."""
        if self._table is None:
            self._table = sweep_frame([self.scan().collect()], self.keys)
        return self._table

    @staticmethod
    def _legacy_table(root: Path, keys: list[str]) -> pl.DataFrame:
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

    # -- points -------------------------------------------------------------

    @property
    def finished(self) -> list[int]:
        """Indices of the points that ran."""
        if not _chunked(self.path):
            points = self.path / POINTS_DIR
            if not points.is_dir():
                return []
            return sorted(int(p.name) for p in points.iterdir() if p.name.isdigit() and (p / "summary.json").is_file())
        return self.table.filter(pl.col(STATUS_COLUMN) == "ok")[POINT_COLUMN].to_list()

    def _grid(self) -> Grid:
        base = self.info.get("base")
        if self.scene is None or not isinstance(base, str):
            raise KeyError(f"{self.path}: the base scene is not readable, so no point's scene can be built")
        values = self.info.get("values", {})
        return Grid(base, self.scene.to_json(), tuple(self.keys), tuple(tuple(values[k]) for k in self.keys))

    def point(self, index: int) -> Result:
        """The result of point ``index`` (KeyError if it did not finish):
        its summary row, its tables when the sweep kept them (read now,
        only that point's rows), and its scene."""
        if not _chunked(self.path):
            folder = point_folder(self.path, index)
            if not (folder / "summary.json").is_file():
                raise KeyError(f"point {index} of {self.path} has no result")
            return Result.read(folder)
        rows = self.scan().filter(pl.col(POINT_COLUMN) == index).collect()
        if rows.height == 0 or rows[STATUS_COLUMN][0] != "ok":
            raise KeyError(f"point {index} of {self.path} has no result")
        row = rows.row(0, named=True)
        summary = {k: v for k, v in row.items() if k not in _NOT_SUMMARY and "." not in k}
        tables: dict[str, object] = {}
        for name in self.table_names():
            scan = self._scan_table(name)
            if scan is not None:
                frame = scan.filter(pl.col(POINT_COLUMN) == index).drop(POINT_COLUMN).collect()
                if frame.height:
                    tables[name] = frame
        scene, _ = self._grid().point_scene(index)
        return Result.from_summary(tables, summary, scene)

    __getitem__ = point

    def results(self) -> dict[int, Result]:
        """Every finished point's result by index."""
        return {i: self.point(i) for i in self.finished}

    # -- tables -------------------------------------------------------------

    def table_names(self) -> list[str]:
        """The tables the sweep kept for its points."""
        folder = self.path / TABLES_DIR
        names = [p.name for p in folder.iterdir() if p.is_dir()] if folder.is_dir() else []
        return [n for n in TABLE_ORDER if n in names] + sorted(n for n in names if n not in TABLE_ORDER)

    def _scan_table(self, table: str) -> pl.LazyFrame | None:
        finished = self._summary_parts()
        parts = [p for c, p in chunk_parts(self.path / TABLES_DIR / table).items() if c in finished]
        return _scan_all(parts)

    def tables(self, table: str = "energy", lazy: bool = False) -> pl.DataFrame | pl.LazyFrame:
        """One table (``energy``, ``interface``, ``granules``, ``field``) of
        every finished point, concatenated: ``point`` and the swept values
        (a swept key named like a column of the table, e.g. ``boundary``,
        is called ``swept.<key>``), then the table's columns. ``lazy=True``
        returns a LazyFrame (nothing is read until it is collected)."""
        if not _chunked(self.path):
            return sweep_tables(self.path, table, lazy=lazy)
        scan = self._scan_table(table)
        if scan is None:
            raise FileNotFoundError(f"no finished point of {self.path} recorded the {table!r} table")
        columns = scan.collect_schema().names()
        others = [pl.col(c) for c in columns if c != POINT_COLUMN]
        combined = scan.select(pl.col(POINT_COLUMN), *self._grid().expressions(columns), *others)
        return combined if lazy else combined.collect()

    def __len__(self) -> int:
        return self.table.height

    def __repr__(self) -> str:
        failed = (
            self.table.filter(pl.col(ERROR_COLUMN).is_not_null()).height if ERROR_COLUMN in self.table.columns else 0
        )
        return f"SweepResult({str(self.path)!r}, keys={self.keys}, points={len(self)}, failed={failed})"


#: The order the tables are listed in.
TABLE_ORDER = ("energy", "interface", "granules", "field")
