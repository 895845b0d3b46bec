"""Tables written as Parquet: a whole table at once (:func:`write_table`),
or streamed as closed part files ``<name>.part-000001.parquet``, ... that
:meth:`TableWriter.finish` merges into ``<name>.parquet`` (see
:mod:`granrs.folder`, Tables); and the key-value metadata they carry."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = [
    "ROW_GROUP_ROWS",
    "PART_BYTES",
    "TableHome",
    "TableWriter",
    "iter_parts",
    "table_metadata",
    "write_table",
]

#: Rows per row group of a merged table, and per part file by default.
ROW_GROUP_ROWS = 65_536
#: A part is written once its gathered batches hold this many bytes, even
#: with fewer rows (wide tables such as ``field``).
PART_BYTES = 64 << 20

_PART_RE = re.compile(r"^(?P<table>.+)\.part-(?P<index>\d{6,})\.parquet$")


class TableHome(Protocol):
    """What a :class:`TableWriter` needs of its folder
    (:class:`granrs.folder.ResultFolder` is one)."""

    @property
    def work(self) -> Path: ...

    @property
    def metadata(self) -> dict[str, str]: ...


def table_metadata(path: str | os.PathLike[str]) -> dict[str, str]:
    """The key-value metadata of a Parquet table written by granrs (without
    pyarrow's own ``ARROW:schema``)."""
    raw = pq.read_schema(path).metadata or {}
    out = {}
    for key, value in raw.items():
        name = key.decode("utf-8", "replace")
        if not name.startswith("ARROW:"):
            out[name] = value.decode("utf-8", "replace")
    return out


def _batches_of(data: Any) -> list[pa.RecordBatch]:
    """Record batches from anything Arrow-shaped the core or a user hands
    over."""
    if isinstance(data, pa.RecordBatch):
        return [data]
    if isinstance(data, pa.Table):
        return data.to_batches()
    if hasattr(data, "__arrow_c_array__"):
        return [pa.record_batch(data)]
    if hasattr(data, "__arrow_c_stream__"):
        from_stream = getattr(pa.RecordBatchReader, "from_stream", None)
        if from_stream is not None:
            return list(from_stream(data))
        return pa.table(data).to_batches()
    to_arrow = getattr(data, "to_arrow", None)
    if callable(to_arrow):
        return _batches_of(to_arrow())
    raise TypeError(f"not an Arrow record batch or stream: {type(data).__name__}")


def _arrow_table(data: Any) -> pa.Table:
    if isinstance(data, pa.Table):
        return data
    to_arrow = getattr(data, "to_arrow", None)
    if callable(to_arrow) and not hasattr(data, "__arrow_c_array__"):
        table = to_arrow()
        if isinstance(table, pa.Table):
            return table
    batches = _batches_of(data)
    if not batches:
        raise ValueError("an Arrow stream without batches has no schema to write")
    return pa.Table.from_batches(batches)


def _with_metadata(schema: pa.Schema, metadata: Mapping[str, str]) -> pa.Schema:
    merged = dict(schema.metadata or {})
    merged.update({k.encode("utf-8"): str(v).encode("utf-8") for k, v in metadata.items()})
    return schema.with_metadata(merged)


def write_table(path: Path, data: Any, metadata: Mapping[str, str]) -> Path:
    """Write a whole table (see :meth:`granrs.folder.ResultFolder.write_table`) to ``path``
    with ``metadata``, through a temporary name and a rename."""
    table = _arrow_table(data)
    table = table.replace_schema_metadata(_with_metadata(table.schema.remove_metadata(), metadata).metadata)
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp, row_group_size=ROW_GROUP_ROWS)
    os.replace(tmp, path)
    return path


class TableWriter:
    """One table written as closed part files, merged by :meth:`finish`.

    Get one from :meth:`granrs.folder.ResultFolder.table_writer`.
    """

    def __init__(
        self,
        folder: TableHome,
        name: str,
        schema: pa.Schema | None = None,
        rows_per_part: int = ROW_GROUP_ROWS,
        part_bytes: int = PART_BYTES,
    ) -> None:
        if not name or "/" in name or name.startswith("."):
            raise ValueError(f"not a table name: {name!r}")
        self.folder = folder
        self.name = name
        self.rows_per_part = max(1, int(rows_per_part))
        self.part_bytes = max(1, int(part_bytes))
        self._schema: pa.Schema | None = schema.remove_metadata() if schema is not None else None
        self._buffer: list[pa.RecordBatch] = []
        self._buffered_rows = 0
        self._buffered_bytes = 0
        self._finished: Path | None = None
        self._adopt_existing()

    # -- state on disk ------------------------------------------------------

    @property
    def _dir(self) -> Path:
        return self.folder.work

    @property
    def final_path(self) -> Path:
        return self._dir / f"{self.name}.parquet"

    def parts(self) -> list[Path]:
        """The closed part files, in order."""
        return iter_parts(self._dir, self.name)

    def _part_path(self, index: int) -> Path:
        return self._dir / f"{self.name}.part-{index:06d}.parquet"

    def _next_index(self) -> int:
        parts = self.parts()
        if not parts:
            return 1
        match = _PART_RE.match(parts[-1].name)
        assert match is not None
        return int(match["index"]) + 1

    def _adopt_existing(self) -> None:
        """Pick up what an earlier process left for this table (resume)."""
        for stale in self._dir.glob(f".{self.name}.*.tmp"):
            stale.unlink(missing_ok=True)
        if self.final_path.exists():
            # The merge completed; parts still present were about to be
            # removed and hold the same rows.
            for part in self.parts():
                part.unlink()
            os.replace(self.final_path, self._part_path(1))
        parts = self.parts()
        self._rows_on_disk = sum(pq.ParquetFile(p).metadata.num_rows for p in parts)
        if parts and self._schema is None:
            self._schema = pq.read_schema(parts[0]).remove_metadata()

    @property
    def rows(self) -> int:
        """Rows written so far (in part files and not yet flushed)."""
        return self._rows_on_disk + self._buffered_rows

    @property
    def schema(self) -> pa.Schema | None:
        """The table's schema: given, or that of its first batch."""
        return self._schema

    # -- writing ------------------------------------------------------------

    def write_batch(self, batch: Any) -> None:
        """Append the rows of ``batch`` (see the module doc for what it may
        be). Each batch must have the table's columns; types are cast to
        the first batch's where Arrow can."""
        if self._finished is not None:
            raise RuntimeError(f"table {self.name!r} is finished")
        for piece in _batches_of(batch):
            if self._schema is None:
                self._schema = piece.schema.remove_metadata()
            elif not piece.schema.equals(self._schema, check_metadata=False):
                if piece.schema.names != self._schema.names:
                    raise ValueError(
                        f"table {self.name!r}: batch columns {piece.schema.names} differ from {self._schema.names}"
                    )
                piece = pa.Table.from_batches([piece]).cast(self._schema).combine_chunks().to_batches()[0]
            if piece.num_rows == 0:
                continue
            self._buffer.append(piece)
            self._buffered_rows += piece.num_rows
            self._buffered_bytes += piece.nbytes
            if self._buffered_rows >= self.rows_per_part or self._buffered_bytes >= self.part_bytes:
                self.flush()

    def flush(self) -> None:
        """Write the gathered batches as one closed part file."""
        if not self._buffer:
            return
        assert self._schema is not None
        table = pa.Table.from_batches(self._buffer, schema=self._schema)
        final = self._part_path(self._next_index())
        tmp = final.with_name(f".{final.name}.tmp")
        pq.write_table(table, tmp, row_group_size=ROW_GROUP_ROWS)
        os.replace(tmp, final)
        self._rows_on_disk += table.num_rows
        self._buffer, self._buffered_rows, self._buffered_bytes = [], 0, 0

    def truncate(self, rows: int) -> None:
        """Keep only the first ``rows`` rows (resume from a checkpoint)."""
        if rows < 0 or rows > self.rows:
            raise ValueError(f"table {self.name!r}: cannot truncate {self.rows} rows to {rows}")
        if self._finished is not None:
            raise RuntimeError(f"table {self.name!r} is finished")
        if rows >= self._rows_on_disk:
            keep = rows - self._rows_on_disk
            kept: list[pa.RecordBatch] = []
            for piece in self._buffer:
                if keep <= 0:
                    break
                kept.append(piece.slice(0, min(keep, piece.num_rows)))
                keep -= kept[-1].num_rows
            self._buffer = kept
            self._buffered_rows = sum(b.num_rows for b in kept)
            self._buffered_bytes = sum(b.nbytes for b in kept)
            return
        self._buffer, self._buffered_rows, self._buffered_bytes = [], 0, 0
        seen = 0
        for part in self.parts():
            count = pq.ParquetFile(part).metadata.num_rows
            if seen >= rows:
                part.unlink()
            elif seen + count > rows:
                self._cut_part(part, rows - seen)
            seen += count
        self._rows_on_disk = rows

    def _cut_part(self, part: Path, keep: int) -> None:
        source = pq.ParquetFile(part)
        tmp = part.with_name(f".{part.name}.tmp")
        with pq.ParquetWriter(tmp, source.schema_arrow) as out:
            for index in range(source.num_row_groups):
                if keep <= 0:
                    break
                group = source.read_row_group(index)
                group = group.slice(0, min(keep, group.num_rows))
                out.write_table(group)
                keep -= group.num_rows
        os.replace(tmp, part)

    def finish(self, metadata: Mapping[str, str] | None = None) -> Path | None:
        """Merge the parts into ``<name>.parquet`` (with the folder's
        metadata and ``metadata``) and remove them. Returns the file, or
        None when the table got no batch and no schema."""
        if self._finished is not None:
            return self._finished
        self.flush()
        parts = self.parts()
        if self._schema is None:
            return None
        schema = _with_metadata(self._schema, {**self.folder.metadata, **(metadata or {})})
        tmp = self._dir / f".{self.name}.parquet.tmp"
        with pq.ParquetWriter(tmp, schema) as out:
            pending: list[pa.Table] = []
            pending_rows = 0
            for part in parts:
                source = pq.ParquetFile(part)
                for index in range(source.num_row_groups):
                    group = source.read_row_group(index)
                    pending.append(group)
                    pending_rows += group.num_rows
                    if pending_rows >= ROW_GROUP_ROWS:
                        out.write_table(pa.concat_tables(pending), row_group_size=ROW_GROUP_ROWS)
                        pending, pending_rows = [], 0
            if pending:
                out.write_table(pa.concat_tables(pending), row_group_size=ROW_GROUP_ROWS)
            if not parts:
                out.write_table(schema.empty_table())
        os.replace(tmp, self.final_path)
        for part in parts:
            part.unlink(missing_ok=True)
        self._finished = self.final_path
        return self.final_path

    @property
    def finished(self) -> bool:
        return self._finished is not None


def iter_parts(directory: str | os.PathLike[str], table: str) -> list[Path]:
    """The part files of ``table`` in ``directory``, in order."""
    found = []
    for entry in Path(directory).iterdir():
        match = _PART_RE.match(entry.name)
        if match and match["table"] == table:
            found.append((int(match["index"]), entry))
    return [path for _, path in sorted(found)]
