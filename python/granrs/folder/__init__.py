"""Result folders that appear complete or not at all.

A run never writes into its destination ``NAME``. :class:`ResultFolder`
creates a hidden sibling ``.NAME.partial-<host>-<pid>-<token>``, everything
is written there, and only :meth:`ResultFolder.commit` renames it to
``NAME``. So a reader of ``NAME`` sees either no folder, the previous
complete result untouched, or the new complete result - never files of two
runs side by side, never a half-written file. The guarantee covers the
death of the writing process (SIGKILL, the OOM killer, a crash), not power
loss: nothing is fsync'ed.

Rules
-----

* Destination: opening the folder creates the partial folder next to
  ``NAME``, so an unwritable parent fails before any work is done (open the
  folder first, then run). A ``NAME`` that exists and is not empty is
  refused (:class:`FileExistsError`) unless ``overwrite=True``; even then
  only a folder that looks like granrs output (it holds ``summary.json``,
  ``sweep.json`` or ``point.json``) is replaced, so a typo
  in ``--out`` cannot delete a user's folder.
* Overwrite: on commit the old ``NAME`` is renamed to
  ``.NAME.old-<host>-<pid>-<token>``, the new folder is renamed to ``NAME``
  and only then is the old one removed. A process killed between the two
  renames leaves no ``NAME`` and the old result aside; the next folder
  opened for ``NAME`` puts it back.
* Leftovers: a partial or set-aside folder records its owner's host and pid
  in its name. When a folder is opened for ``NAME``, partial folders of
  ``NAME`` whose owner is dead (same host, no such process) are removed,
  unless they hold a checkpoint - those are kept for ``--resume`` until a
  later commit to ``NAME`` supersedes them. Folders of another host are left
  alone (their owner cannot be checked) and, being hidden siblings, are
  never read as results.
* Files inside the partial folder are written under a temporary name and
  renamed, so that a resumed run never finds a torn file either.

Tables
------

:meth:`ResultFolder.write_table` writes a whole table (a polars DataFrame,
a pyarrow Table or anything exposing ``__arrow_c_stream__``) as
``<name>.parquet``. :meth:`ResultFolder.table_writer` streams one instead:
``write_batch(batch)`` accepts a ``pyarrow.RecordBatch`` or Table, or any
object exposing ``__arrow_c_array__`` (one batch) or ``__arrow_c_stream__``
(a sequence of batches); batches are gathered until ``rows_per_part`` rows
(or ``part_bytes`` bytes) and written as a closed part file
``<name>.part-000001.parquet``, ``...-000002...``; ``finish()`` merges the
parts in order into ``<name>.parquet`` with a ``ParquetWriter`` - one row
group per ~64k rows, one row group in memory at a time - and removes the
parts. Every table carries the folder's Parquet key-value ``metadata``
(``granrs_version``, ``scene`` as TOML text, ``units``; ``summary`` as JSON
once known, i.e. set before the table is finished).

Checkpoints and resume
----------------------

The core streams its tables while it runs and, every
``output.checkpoint_every`` steps, hands over its state as an opaque blob,
through :func:`granrs.solve.simulate_stream` (which drives
``_core.start_run``)::

    stats = simulate_stream(scene, folder.sink(), checkpoint=None, progress=False)

* ``sink`` is ``folder.sink()`` (:class:`StreamSink`); it is called
  ``sink.batch(table, batch)`` with the rows of ``table`` (``energy``,
  ``interface``, ``granules``, ``field``) in order, each ``batch`` an
  Arrow record batch (``__arrow_c_array__``), holding
  the GIL only for the call; and ``sink.checkpoint(blob)`` with ``bytes``
  once every batch before that state has been handed over;
* ``checkpoint`` is a blob from an earlier ``sink.checkpoint``: the core
  restarts from that state and hands over only the rows after it;
* it returns the same ``stats`` as ``_core.simulate`` and raises
  SceneError, RunError or KeyboardInterrupt as it does; the rows handed
  over before a failure stay in the folder.

:meth:`ResultFolder.write_checkpoint` first flushes every table writer (so
that each row the checkpoint counts is in a closed part file), then writes
``checkpoint.bin`` (the blob) and ``checkpoint.json`` (the row count of
each table at that state, the blob's length and sha256) - each to a
temporary name, the blob renamed first. A process killed between the two
renames leaves ``.checkpoint.json.tmp`` matching the new blob, and reading
the checkpoint completes the step; a blob that matches neither JSON is no
checkpoint.

``granrs run --resume DIR`` finds the dead partial folder of ``DIR``
(:func:`partial_folders`), claims it by renaming it to a partial name of
its own process (:meth:`ResultFolder.open_partial`; two resumers cannot
both win a rename), and reads its ``scene.toml`` and checkpoint. Every
table writer opened on a resumed folder starts truncated to the
checkpoint's row count of its table (0 without a checkpoint; a table
already merged is split back into a part first), so the core, restarted
from the blob, appends exactly the rows after the checkpoint. ``commit``
drops ``checkpoint.*`` from the finished result.

Modules
-------

* :mod:`granrs.folder.atomic` - :class:`ResultFolder` and :class:`StreamSink`;
* :mod:`granrs.folder.siblings` - partial and set-aside folders, their
  owners, :func:`clean_leftovers` and :func:`partial_folders`;
* :mod:`granrs.folder.parts` - :class:`TableWriter` (part files and their
  merge), whole tables, :func:`table_metadata`;
* :mod:`granrs.folder.checkpoint` - ``checkpoint.bin`` and ``checkpoint.json``;
* :mod:`granrs.folder.files` - single files (bytes, text, JSON) written
  atomically, and :func:`json_safe`.
"""

from __future__ import annotations

from .atomic import OWNER_FILE, ResultFolder, StreamSink
from .checkpoint import CHECKPOINT_BLOB, CHECKPOINT_INFO, Checkpoint
from .files import json_safe, write_json
from .parts import PART_BYTES, ROW_GROUP_ROWS, TableWriter, iter_parts, table_metadata
from .siblings import RESULT_MARKERS, PartialFolder, clean_leftovers, is_result_folder, partial_folders

__all__ = [
    "ResultFolder",
    "TableWriter",
    "StreamSink",
    "Checkpoint",
    "PartialFolder",
    "partial_folders",
    "clean_leftovers",
    "table_metadata",
    "is_result_folder",
    "ROW_GROUP_ROWS",
    "iter_parts",
    "json_safe",
    "write_json",
    "PART_BYTES",
    "CHECKPOINT_BLOB",
    "CHECKPOINT_INFO",
    "OWNER_FILE",
    "RESULT_MARKERS",
]
