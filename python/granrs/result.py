"""The result of one run: tables as polars DataFrames, plus a summary;
written to and read back from a result folder."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import polars as pl
import pyarrow.parquet as pq

from .folder import ResultFolder
from .folder.files import json_safe, write_json
from .metrics import summarize
from .scene import Scene, SceneError

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["Result", "TABLE_NAMES", "to_polars", "json_safe", "write_json", "granrs_version", "streamed_result"]

#: Tables the core can record, in the order they are written.
TABLE_NAMES: tuple[str, ...] = ("energy", "interface", "granules", "field")


def granrs_version() -> str:
    """The installed granrs version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("granrs")
    except PackageNotFoundError:
        from . import _core

        return str(getattr(_core, "__version__", "0+unknown"))


def folder_scene(root: Path) -> Scene | None:
    """The scene.toml of a result or sweep folder, or None: absent, or
    written by a granrs that took keys this one refuses (the tables and
    summary still read)."""
    if not (root / "scene.toml").is_file():
        return None
    try:
        return Scene.from_toml(root / "scene.toml")
    except SceneError:
        return None


class _ParquetSource:
    """A table on disk, read when first asked for."""

    __slots__ = ("path",)

    def __init__(self, path: Path) -> None:
        self.path = path


def to_polars(table: object) -> pl.DataFrame:
    """A polars DataFrame from an Arrow table object (zero-copy through the
    Arrow C stream interface)."""
    if isinstance(table, pl.DataFrame):
        return table
    try:
        return pl.DataFrame(table)  # type: ignore[arg-type]  # any __arrow_c_stream__ object
    except (TypeError, ValueError):
        # Older polars without PyCapsule support: go through pyarrow.
        import pyarrow as pa

        frame = pl.from_arrow(pa.table(table))
        assert isinstance(frame, pl.DataFrame)
        return frame


class Result:
    """Tables and statistics of one run.

    Tables the scene did not ask for are None. Each DataFrame is built on
    first access and cached.
    """

    def __init__(
        self,
        tables: Mapping[str, object],
        stats: Mapping[str, Any],
        scene: Scene | None = None,
    ) -> None:
        self._raw: dict[str, object] = dict(tables)
        self._frames: dict[str, pl.DataFrame] = {}
        self._stats: dict[str, Any] = dict(stats)
        self._summary: dict[str, Any] | None = None
        self._scene = scene
        self._path: Path | None = None

    def table(self, name: str) -> pl.DataFrame | None:
        """The table ``name`` (energy, interface, granules, field), or None
        if it was not recorded."""
        if name in self._frames:
            return self._frames[name]
        raw = self._raw.get(name)
        if raw is None:
            return None
        frame = pl.read_parquet(raw.path) if isinstance(raw, _ParquetSource) else to_polars(raw)
        self._frames[name] = frame
        # Drop the Arrow object: its stream may be consumable only once.
        self._raw[name] = frame
        return frame

    @property
    def energy(self) -> pl.DataFrame | None:
        """``t, chain_kinetic, chain_potential, interface_potential, boundary,
        total`` (+ per-chain ``chain_kinetic_<j>``, ... with 2+ chains)."""
        return self.table("energy")

    @property
    def interface(self) -> pl.DataFrame | None:
        """``t, chain, overlap, force, w_contact, power, w_velocity,
        breather_energy, last_velocity`` per chain."""
        return self.table("interface")

    @property
    def granules(self) -> pl.DataFrame | None:
        """Long format ``t, chain, granule, u, v, force``."""
        return self.table("granules")

    @property
    def field(self) -> pl.DataFrame | None:
        """Boundary field snapshots ``t, x, y, w``."""
        return self.table("field")

    @property
    def tables(self) -> dict[str, pl.DataFrame]:
        """The recorded tables by name."""
        out: dict[str, pl.DataFrame] = {}
        for name in [*TABLE_NAMES, *(n for n in self._raw if n not in TABLE_NAMES)]:
            frame = self.table(name)
            if frame is not None:
                out[name] = frame
        return out

    def scan(self, name: str) -> pl.LazyFrame | None:
        """The table ``name`` as a LazyFrame - scanned from its Parquet file
        for a result read from disk, so a filter or a column selection reads
        only what it needs. None if the table was not recorded."""
        raw = self._raw.get(name)
        if isinstance(raw, _ParquetSource) and name not in self._frames:
            return pl.scan_parquet(raw.path)
        frame = self.table(name)
        return None if frame is None else frame.lazy()

    @property
    def path(self) -> Path | None:
        """The folder a result was read from (None for a fresh run)."""
        return self._path

    @property
    def stats(self) -> dict[str, Any]:
        """The core's run statistics, unchanged (for a result read from
        disk: its summary, which holds every statistic)."""
        return dict(self._stats)

    @property
    def summary(self) -> dict[str, Any]:
        """Stats plus energy partition and breather metrics (see
        :func:`granrs.metrics.summarize`), as written to summary.json."""
        if self._summary is None:
            self._summary = summarize(self._stats, self.tables)
        return dict(self._summary)

    def annotate(self, key: str, value: Any) -> None:
        """Add an entry to the summary (and so to summary.json), e.g. the
        ``accuracy_check`` of ``granrs run --check-accuracy``."""
        summary = self.summary
        summary[key] = value
        self._summary = summary

    @property
    def scene(self) -> Scene | None:
        """The scene that was run."""
        return self._scene

    def provenance(self) -> dict[str, str]:
        """Parquet key-value metadata of every table this result writes:
        ``granrs_version``, ``scene`` (TOML text) and ``units``."""
        meta = {"granrs_version": granrs_version()}
        if self._scene is not None:
            meta["scene"] = self._scene.to_toml()
        units = self._stats.get("units")
        if units is None and self._scene is not None:
            units = self._scene.get("units", None)
        if units is not None:
            meta["units"] = str(units)
        return meta

    def write(
        self,
        directory: str | os.PathLike[str],
        tables: Iterable[str] | None = None,
        *,
        overwrite: bool = False,
    ) -> Path:
        """Write ``<table>.parquet`` for each recorded table (or only those
        named in ``tables``), ``scene.toml`` and last ``summary.json``
        (NaN-free) as the folder ``directory``, atomically: it appears
        complete or not at all (see :mod:`granrs.folder`). A non-empty
        ``directory`` is refused (FileExistsError) unless ``overwrite``."""
        with ResultFolder(directory, overwrite=overwrite, metadata=self.provenance()) as folder:
            self.write_into(folder, tables)
        return folder.target

    def write_into(self, folder: ResultFolder, tables: Iterable[str] | None = None) -> None:
        """Write this result into an open :class:`~granrs.folder.ResultFolder`
        (summary.json follows at its commit)."""
        wanted = None if tables is None else set(tables)
        self.describe_into(folder)
        for name, frame in self.tables.items():
            if wanted is None or name in wanted:
                folder.write_table(name, frame)

    def describe_into(self, folder: ResultFolder, *, scene_toml: bool = True) -> None:
        """Everything of this result an open folder needs besides its
        tables: the provenance metadata, the summary (written at commit)
        and scene.toml (``scene_toml=False``: the caller has written it
        already)."""
        folder.metadata.update(self.provenance())
        folder.summary = {**self.summary, "granrs_version": granrs_version()}
        if self._scene is not None and scene_toml:
            folder.write_text("scene.toml", self._scene.to_toml())

    @classmethod
    def read(cls, directory: str | os.PathLike[str]) -> Result:
        """A result folder written by :meth:`write` or ``granrs run``, back
        as a Result: the summary and scene at once, each table read from
        its Parquet file when first asked for (:meth:`scan` for a lazy
        query). A sweep folder is refused here; :func:`granrs.load` reads
        both."""
        root = Path(directory)
        if (root / "sweep.json").is_file():
            raise ValueError(f"{root} is a sweep folder; read it with granrs.load")
        summary_path = root / "summary.json"
        if not summary_path.is_file():
            raise FileNotFoundError(f"{root}: no summary.json, so not a complete granrs result")
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
        if not isinstance(summary, dict):
            raise ValueError(f"{summary_path}: not a summary")
        scene = folder_scene(root)
        names = [p.stem for p in root.glob("*.parquet") if not p.name.startswith(".") and ".part-" not in p.name]
        return cls._on_disk(root, names, summary, scene)

    @classmethod
    def committed(cls, folder: ResultFolder, scene: Scene | None) -> Result:
        """The Result of ``folder`` just committed with the tables, summary
        and ``scene`` written into it - what :meth:`read` of its target
        gives, built from what the writer knows instead of read back."""
        summary = folder.committed_summary
        if summary is None:
            raise ValueError(f"{folder.target}: committed without a summary, so not a complete granrs result")
        return cls._on_disk(folder.target, folder.tables, summary, scene)

    @classmethod
    def from_summary(
        cls, tables: Mapping[str, object], summary: Mapping[str, Any], scene: Scene | None, path: Path | None = None
    ) -> Result:
        """A result whose summary is known (a sweep point read back): its
        stats are its summary."""
        result = cls(tables, summary, scene)
        result._summary = dict(summary)
        result._path = path
        return result

    @classmethod
    def _on_disk(cls, root: Path, names: Sequence[str], summary: dict[str, Any], scene: Scene | None) -> Result:
        """A result whose tables ``names`` are ``root/<name>.parquet``, read
        when first asked for; its stats are its summary."""
        ordered = [n for n in TABLE_NAMES if n in names]
        ordered += sorted(n for n in set(names) if n not in TABLE_NAMES)
        result = cls({n: _ParquetSource(root / f"{n}.parquet") for n in ordered}, summary, scene)
        result._summary = dict(summary)
        result._path = root
        return result

    # -- display ------------------------------------------------------------

    def _table_shapes(self) -> list[tuple[str, int | None, int | None]]:
        """``(name, rows, columns)`` of each recorded table, in the order of
        :attr:`tables`; a table still on disk is not read for it (its Parquet
        footer holds the shape), None where the file cannot be read."""
        names = [n for n in TABLE_NAMES if self._raw.get(n) is not None]
        names += [n for n, raw in self._raw.items() if raw is not None and n not in TABLE_NAMES]
        shapes: list[tuple[str, int | None, int | None]] = []
        for name in names:
            raw = self._raw[name]
            if isinstance(raw, _ParquetSource) and name not in self._frames:
                try:
                    meta = pq.ParquetFile(raw.path).metadata
                    shapes.append((name, meta.num_rows, meta.num_columns))
                except OSError:
                    shapes.append((name, None, None))
            else:
                frame = self.table(name)
                assert frame is not None
                shapes.append((name, frame.height, frame.width))
        return shapes

    def _description(self) -> tuple[str, list[tuple[str, str]]]:
        """A title and ``(label, text)`` rows saying what this result is -
        what :meth:`__repr__` and :meth:`_repr_html_` show."""
        summary = self.summary
        name = self._scene.name if self._scene is not None else summary.get("name")
        title = f"granrs.Result {name!r}" if isinstance(name, str) else "granrs.Result"
        rows: list[tuple[str, str]] = []
        scene = self._scene
        if scene is not None:
            kind = scene.get("boundary.kind", "?")
            # the summary says what ran (a preset may choose the responses)
            representation = summary.get("boundary_kind") or scene.get("boundary.representation", "modes")
            if representation == "response":
                kind += " (contact responses)"
            chains = scene.get("chains", [])
            rows.append(
                (
                    "scene",
                    f"{kind}, {len(chains)} chain{'s' if len(chains) != 1 else ''}, "
                    f"t_end {_short(scene.get('t_end', None))}, {scene.get('units', '?')} units",
                )
            )
        run = f"method {_short(summary.get('method'))}, dt {_short(summary.get('dt'))}"
        if summary.get("extrapolation"):
            run += f" and {_short(summary.get('dt_fine'))}, extrapolated ({summary['extrapolation']})"
        run += f", {_short(summary.get('steps'))} steps"
        if summary.get("modes"):
            run += f", {_short(summary['modes'])} modes"
        if isinstance(summary.get("wall_seconds"), (int, float)):
            run += f", {summary['wall_seconds']:.3g} s"
        rows.append(("run", run))
        fractions = []
        for key, label in (
            ("transmitted_fraction", "transmitted"),
            ("reflected_fraction", "reflected"),
            ("interface_fraction", "interface"),
        ):
            text = f"{label} {_short(summary.get(key))}"
            estimate = summary.get(f"{key}_error")
            if isinstance(estimate, (int, float)):
                # the run's own error estimate of this fraction
                text += f" +- {estimate:.1e}"
            fractions.append(text)
        e_in, dissipated = summary.get("e_in"), summary.get("e_dissipated_end")
        if isinstance(dissipated, (int, float)) and isinstance(e_in, (int, float)) and e_in > 0 and dissipated:
            fractions.append(f"dissipated {_short(dissipated / e_in)}")
        rows.append(("fractions", ", ".join(fractions) + f" of E_in = {_short(e_in)}"))
        # every error figure the summary holds (energy, flux, kernel, ...)
        shown = {f"{key}_error" for key in ("transmitted_fraction", "reflected_fraction", "interface_fraction")}
        errors = [
            f"{key} {_short(value)}"
            for key, value in summary.items()
            if "error" in key.split("_") and key not in shown and (value is None or isinstance(value, (int, float)))
        ]
        rows.append(("errors", ", ".join(errors) if errors else "none recorded"))
        check = summary.get("accuracy_check")
        if isinstance(check, Mapping):
            parts = []
            for what in ("step", "boundary"):
                part = check.get(what)
                if not isinstance(part, Mapping):
                    continue
                if "kernel_error" in part:
                    parts.append(f"{what}: kernel error {_short(part['kernel_error'])}")
                else:
                    change = (part.get("difference") or {}).get("transmitted_fraction")
                    parts.append(f"{what}: transmitted changes by {_short(change)}")
            rows.append(("accuracy check", "; ".join(parts)))
        for warning in summary.get("warnings") or []:
            rows.append(("warning", str(warning)))
        tables = [
            f"{n} ({_short(r)} x {_short(c)})" if r is not None else f"{n} (unreadable)"
            for n, r, c in self._table_shapes()
        ]
        rows.append(("tables", ", ".join(tables) if tables else "none"))
        if self._path is not None:
            rows.append(("folder", str(self._path)))
        return title, rows

    def __repr__(self) -> str:
        title, rows = self._description()
        width = max(len(label) for label, _ in rows)
        return "\n".join([title, *(f"  {label:<{width}}  {text}" for label, text in rows)])

    def _repr_html_(self) -> str:
        """What :meth:`__repr__` says, as a table for Jupyter."""
        from html import escape

        title, rows = self._description()
        body = "".join(
            f"<tr><th style='text-align:left'>{escape(label)}</th><td style='text-align:left'>{escape(text)}</td></tr>"
            for label, text in rows
        )
        return f"<div><strong>{escape(title)}</strong><table>{body}</table></div>"


def _short(value: Any) -> str:
    """A summary value in a few characters: floats to 4 significant digits."""
    if isinstance(value, float) and not isinstance(value, bool):
        return f"{value:.4g}"
    return "n/a" if value is None else str(value)


#: Rows per table that the summary and figures of a streamed run read whole;
#: a longer table is read every k-th row (and its last row), so that a run
#: of any length is summarised in bounded memory.
SUMMARY_ROWS = 1_000_000

#: The tables a streamed run's summary and figures read back.
SUMMARY_TABLES = ("energy", "interface", "granules")


def streamed_result(folder: ResultFolder, stats: Mapping[str, Any], scene: Scene | None) -> Result:
    """The Result of a run streamed into an open ``folder``: its tables
    read from the part files written so far (before they are merged, so
    that the summary can go into every table's metadata). A table longer
    than ``SUMMARY_ROWS`` is read every k-th row (rows of one time together)
    plus its last rows; the summary then says so in ``summary_stride``."""
    tables: dict[str, object] = {}
    stride = 1
    for name, writer in folder.writers.items():
        writer.flush()
        if name not in SUMMARY_TABLES:
            # never read for the summary or the figures (a field of
            # 4096 x 4096 snapshots read back took 7 GB); the Result reads
            # it from the folder when asked
            continue
        parts = writer.parts()
        if not parts:
            continue
        total = sum(pq.ParquetFile(p).metadata.num_rows for p in parts)
        if total <= SUMMARY_ROWS:
            tables[name] = pl.read_parquet([str(p) for p in parts])
            continue
        k = -(-total // SUMMARY_ROWS)
        stride = max(stride, k)
        kept, t_last, seen = [], None, 0
        for p in parts:
            frame = pl.read_parquet(p)
            # every k-th distinct time of the whole table (counted across
            # parts): the rows of one time (chains, granules) stay together
            times = frame["t"].unique(maintain_order=True)
            keep = times.gather_every(k, offset=(-seen) % k)
            seen += times.len()
            kept.append(frame.filter(pl.col("t").is_in(keep.implode())))
            t_last = frame.filter(pl.col("t") == frame["t"][-1])
            del frame
        if t_last is not None:
            kept.append(t_last)
        tables[name] = pl.concat(kept).unique(maintain_order=True)
    if stride > 1:
        stats = {**stats, "summary_stride": stride}
    return Result(tables, stats, scene)
