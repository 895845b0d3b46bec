"""The result folder written atomically, :class:`ResultFolder`: a partial
folder next to the destination, everything written into it, one rename at
the commit (the rules are in :mod:`granrs.folder`); and :class:`StreamSink`,
through which the core streams a run into one."""

from __future__ import annotations

import errno
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa

from .checkpoint import (
    CHECKPOINT_FILES,
    CHECKPOINT_INFO_TMP,
    Checkpoint,
    has_checkpoint,
    read_checkpoint,
    write_checkpoint,
)
from .files import atomic_bytes, json_safe, json_text
from .parts import PART_BYTES, ROW_GROUP_ROWS, TableWriter, write_table
from .siblings import (
    ASIDE,
    PARTIAL,
    alive,
    clean_leftovers,
    is_empty_dir,
    is_result_folder,
    own_tag,
    parse_sibling,
    remove_tree,
)

__all__ = ["OWNER_FILE", "ResultFolder", "StreamSink"]

#: What the folder was opened for; lets ``--resume`` commit to the right
#: place with the right overwrite rule. Removed before the commit.
OWNER_FILE = ".granrs-partial.json"


class StreamSink:
    """What the core calls while it streams a run into a folder: rows of
    each table as Arrow batches, and checkpoints of its state."""

    def __init__(self, folder: ResultFolder) -> None:
        self.folder = folder

    def batch(self, table: str, batch: Any) -> None:
        self.folder.table_writer(table).write_batch(batch)

    def checkpoint(self, blob: bytes, rows: Mapping[str, int] | None = None) -> None:
        self.folder.write_checkpoint(blob, rows)

    def rows(self) -> dict[str, int]:
        """Rows received so far, per table."""
        return {name: writer.rows for name, writer in self.folder.writers.items()}


class ResultFolder:
    """A result folder written atomically (see the module doc).

    >>> with ResultFolder("out/run", metadata={"units": "scaled"}) as folder:
    ...     folder.write_table("energy", frame)
    ...     folder.summary = {"steps": 10}
    # out/run now holds energy.parquet and summary.json, or nothing at all

    ``__exit__`` commits when the block ends normally and removes the
    partial folder on an exception - unless it holds a checkpoint, then it
    is kept for ``--resume``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        overwrite: bool = False,
        metadata: Mapping[str, str] | None = None,
    ) -> None:
        self.target = Path(os.path.abspath(path))
        if not self.target.name:
            raise ValueError(f"{path}: not usable as a result folder")
        self.overwrite = bool(overwrite)
        self.metadata: dict[str, str] = {str(k): str(v) for k, v in (metadata or {}).items()}
        self.writers: dict[str, TableWriter] = {}
        self._whole: dict[str, None] = {}  # tables written whole, in order
        self._work: Path | None = None
        self._summary: Mapping[str, Any] | None = None
        self._summary_text: str | None = None
        self._checkpoint_rows: dict[str, int] | None = None
        self._resumed = False
        self._state = "new"

    # -- lifecycle ----------------------------------------------------------

    @staticmethod
    def check_destination(path: str | os.PathLike[str], overwrite: bool = False) -> Path:
        """Refuse a destination a commit could not replace; returns it as an
        absolute path. FileExistsError for a non-empty ``path`` without
        ``overwrite`` (or, with it, one that is not granrs output);
        NotADirectoryError for a file."""
        target = Path(os.path.abspath(path))
        if target.is_symlink() or target.exists():
            if not target.is_dir() or target.is_symlink():
                raise NotADirectoryError(errno.ENOTDIR, "exists and is not a folder", str(target))
            if not is_empty_dir(target):
                if not overwrite:
                    raise FileExistsError(
                        errno.EEXIST, "exists and is not empty (use overwrite / --overwrite)", str(target)
                    )
                if not is_result_folder(target):
                    raise FileExistsError(
                        errno.EEXIST,
                        "is not a granrs result folder, so it is not overwritten; remove it yourself",
                        str(target),
                    )
        return target

    def open(self) -> ResultFolder:
        """Check the destination and create the partial folder (which proves
        the parent writable). Idempotent."""
        if self._state != "new":
            return self
        parent = self.target.parent
        parent.mkdir(parents=True, exist_ok=True)
        clean_leftovers(parent, self.target.name)
        self.check_destination(self.target, self.overwrite)
        work = parent / f".{self.target.name}{PARTIAL}{own_tag()}"
        work.mkdir()
        self._work = work
        self._state = "open"
        self._write_owner()
        return self

    def _write_owner(self) -> None:
        owner = {"target": self.target.name, "overwrite": self.overwrite, "metadata": self.metadata}
        atomic_bytes(self.work / OWNER_FILE, json.dumps(owner).encode("utf-8"))

    @classmethod
    def open_partial(cls, path: str | os.PathLike[str]) -> ResultFolder:
        """Take over the partial folder ``path`` of a run that is not
        running any more, to finish it (``--resume``). Its table writers
        start at the checkpoint's row counts (see the module doc)."""
        source = Path(os.path.abspath(path))
        tagged = parse_sibling(source)
        if tagged is None or tagged.kind != "partial" or not source.is_dir():
            raise ValueError(f"{source}: not a partial result folder")
        if alive(tagged.host, tagged.pid):
            raise RuntimeError(f"{source}: its run (pid {tagged.pid} on {tagged.host}) may still be running")
        try:
            owner = json.loads((source / OWNER_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            owner = {}
        folder = cls(
            source.parent / tagged.target,
            overwrite=bool(owner.get("overwrite", False)),
            metadata=owner.get("metadata") or {},
        )
        work = source.parent / f".{tagged.target}{PARTIAL}{own_tag()}"
        # The rename is the claim: a second resumer finds the source gone.
        os.rename(source, work)
        folder._work = work
        folder._state = "open"
        folder._resumed = True
        folder._write_owner()
        for stale in work.glob(".*.tmp"):
            if stale.name != CHECKPOINT_INFO_TMP:
                stale.unlink(missing_ok=True)
        checkpoint = folder.checkpoint()
        folder._checkpoint_rows = dict(checkpoint.rows) if checkpoint is not None else {}
        return folder

    @property
    def work(self) -> Path:
        """The partial folder everything is written into."""
        if self._work is None:
            raise RuntimeError("the result folder is not open")
        return self._work

    @property
    def resumed(self) -> bool:
        return self._resumed

    def __repr__(self) -> str:
        # what a reader needs to know of a writer: where it goes, how far it is
        tables = [*self._whole, *(n for n in self.writers if n not in self._whole)]
        where = f", writing in {self._work.name}" if self._state == "open" and self._work is not None else ""
        return (
            f"ResultFolder({str(self.target)!r}, {self._state}{where}, "
            f"tables=[{', '.join(tables)}], overwrite={self.overwrite})"
        )

    def __enter__(self) -> ResultFolder:
        return self.open()

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._state != "open":
            return
        if exc_type is None:
            self.commit()
        elif self._work is not None and has_checkpoint(self._work):
            self.flush()
            self._state = "kept"
        else:
            self.abort()

    # -- content ------------------------------------------------------------

    def file(self, name: str) -> Path:
        """The path of ``name`` inside the partial folder (for writers of
        their own, e.g. figures)."""
        return self.work / name

    def write_bytes(self, name: str, data: bytes) -> Path:
        target = self.file(name)
        atomic_bytes(target, data)
        return target

    def write_text(self, name: str, text: str) -> Path:
        return self.write_bytes(name, text.encode("utf-8"))

    def write_json(self, name: str, value: Any) -> Path:
        return self.write_text(name, json_text(value))

    @property
    def summary(self) -> Mapping[str, Any] | None:
        return self._summary

    @summary.setter
    def summary(self, value: Mapping[str, Any] | None) -> None:
        """The run's summary: written as summary.json at the commit (last)
        and added as ``summary`` metadata to every table finished after
        this."""
        self._summary = None if value is None else dict(value)
        if value is None:
            self.metadata.pop("summary", None)
        else:
            self.metadata["summary"] = json.dumps(json_safe(value), allow_nan=False, sort_keys=True)

    def write_table(self, name: str, data: Any, metadata: Mapping[str, str] | None = None) -> Path:
        """Write a whole table as ``<name>.parquet`` (tmp + rename)."""
        final = write_table(self.file(f"{name}.parquet"), data, {**self.metadata, **(metadata or {})})
        self._whole[name] = None
        return final

    def table_writer(
        self,
        name: str,
        *,
        schema: pa.Schema | None = None,
        rows_per_part: int = ROW_GROUP_ROWS,
        part_bytes: int = PART_BYTES,
    ) -> TableWriter:
        """The streaming writer of table ``name`` (one per name: asking again
        returns the same writer)."""
        writer = self.writers.get(name)
        if writer is None:
            writer = TableWriter(self, name, schema, rows_per_part, part_bytes)
            if self._checkpoint_rows is not None:
                writer.truncate(min(self._checkpoint_rows.get(name, 0), writer.rows))
            self.writers[name] = writer
        return writer

    def discard_tables(self) -> None:
        """Forget every table and the checkpoint: a resumed run that starts
        again from t = 0 writes them anew."""
        self.writers.clear()
        self._whole.clear()
        self._checkpoint_rows = None
        for entry in self.work.iterdir():
            if entry.name.endswith(".parquet") or entry.name.endswith(".parquet.tmp"):
                entry.unlink(missing_ok=True)
        for name in CHECKPOINT_FILES:
            self.file(name).unlink(missing_ok=True)

    @property
    def tables(self) -> list[str]:
        """The tables in the folder: those its writers finished (merged),
        then those written whole."""
        names = [name for name, writer in self.writers.items() if writer.finished]
        return names + [name for name in self._whole if name not in names]

    def sink(self) -> StreamSink:
        """The object the core streams a run into."""
        return StreamSink(self)

    def flush(self) -> None:
        """Close a part file of every writer that holds rows in memory."""
        for writer in self.writers.values():
            if not writer.finished:
                writer.flush()

    # -- checkpoints --------------------------------------------------------

    def write_checkpoint(self, blob: bytes, rows: Mapping[str, int] | None = None) -> None:
        """Record the core's state ``blob`` and the row count of each table
        at that state (default: every writer's rows now, after a flush)."""
        self.flush()
        counts = {name: w.rows for name, w in self.writers.items()} if rows is None else dict(rows)
        for name, count in counts.items():
            writer = self.writers.get(name)
            if writer is not None and count > writer.rows:
                raise ValueError(f"checkpoint counts {count} rows of {name!r}, only {writer.rows} were written")
        write_checkpoint(self.work, blob, counts)

    def checkpoint(self) -> Checkpoint | None:
        """The last complete checkpoint in the folder, or None."""
        return read_checkpoint(self.work)

    # -- the end ------------------------------------------------------------

    def commit(self, summary: Mapping[str, Any] | None = None) -> Path:
        """Finish every table, write summary.json last, drop the
        checkpoint, and rename the folder into place. Returns the target."""
        if self._state != "open":
            raise RuntimeError(f"cannot commit a result folder that is {self._state}")
        if summary is not None:
            self.summary = summary
        for writer in self.writers.values():
            writer.finish()
        if self._summary is not None:
            self._summary_text = json_text(self._summary)
            self.write_text("summary.json", self._summary_text)
        for name in (*CHECKPOINT_FILES, OWNER_FILE):
            self.file(name).unlink(missing_ok=True)
        try:
            self._swap_in()
        except OSError:
            # Still a partial folder of this process: say so, for --resume.
            self._write_owner()
            raise
        self._state = "committed"
        clean_leftovers(self.target.parent, self.target.name, keep_checkpoints=False)
        return self.target

    @property
    def committed_summary(self) -> dict[str, Any] | None:
        """After :meth:`commit`: summary.json as written (what reading it
        back gives), or None when the folder got no summary."""
        if self._state != "committed":
            raise RuntimeError(f"the result folder is {self._state}, not committed")
        return None if self._summary_text is None else json.loads(self._summary_text)

    def _swap_in(self) -> None:
        work, target = self.work, self.target
        try:
            # Replaces an empty folder; fails on a non-empty one.
            os.rename(work, target)
            return
        except OSError as err:
            if err.errno not in (errno.ENOTEMPTY, errno.EEXIST) or not self.overwrite:
                if err.errno in (errno.ENOTEMPTY, errno.EEXIST):
                    raise FileExistsError(
                        errno.EEXIST, f"appeared while the run was written; the new result stays in {work}", str(target)
                    ) from err
                raise
        self.check_destination(target, overwrite=True)
        aside = target.parent / f".{target.name}{ASIDE}{own_tag()}"
        os.rename(target, aside)
        try:
            os.rename(work, target)
        except OSError:
            os.rename(aside, target)
            raise
        remove_tree(aside)

    def abort(self) -> None:
        """Remove the partial folder; the destination is left as it was."""
        if self._work is not None and self._state in ("open", "kept"):
            remove_tree(self._work)
        self._state = "aborted"
