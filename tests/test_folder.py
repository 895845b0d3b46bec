"""Atomic result folders, streamed tables, checkpoints and reading results
back (granrs.folder, Result.read, granrs.load).

The folder invariant every test here protects: under NAME a reader finds no
folder, the previous complete result, or the new complete result - never
files of two runs, never a partial file.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from polars.testing import assert_frame_equal

import granrs
from granrs.folder import (
    ResultFolder,
    clean_leftovers,
    is_result_folder,
    partial_folders,
    table_metadata,
)
from granrs.sweep import SweepResult
from scenes import chain_scene


def dead_pid() -> int:
    """The pid of a process that has exited and been reaped."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def host() -> str:
    from granrs.folder.siblings import host as this_host

    return this_host()


def batch(start: int, stop: int) -> pa.RecordBatch:
    t = np.arange(start, stop, dtype=np.float64)
    return pa.record_batch({"t": t, "x": t * 2.0})


def hidden(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


# -- whole folders ----------------------------------------------------------


def test_a_folder_appears_only_when_committed(tmp_path: Path) -> None:
    target = tmp_path / "run"
    with ResultFolder(target, metadata={"units": "scaled"}) as folder:
        folder.summary = {"steps": 2}
        folder.write_table("energy", pl.DataFrame({"t": [0.0, 1.0]}))
        assert not target.exists()
        assert folder.work.parent == tmp_path and folder.work.name.startswith(".run.partial-")
    assert sorted(p.name for p in target.iterdir()) == ["energy.parquet", "summary.json"]
    assert json.loads((target / "summary.json").read_text()) == {"steps": 2}
    meta = table_metadata(target / "energy.parquet")
    assert meta["units"] == "scaled" and json.loads(meta["summary"]) == {"steps": 2}
    assert hidden(tmp_path) == []


def test_an_exception_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "run"
    with pytest.raises(RuntimeError, match="boom"):
        with ResultFolder(target) as folder:
            folder.write_table("energy", pl.DataFrame({"t": [0.0]}))
            raise RuntimeError("boom")
    assert not target.exists()
    assert hidden(tmp_path) == []


def test_a_non_empty_target_is_refused_unless_overwrite(tmp_path: Path) -> None:
    target = tmp_path / "run"
    with ResultFolder(target) as folder:
        folder.write_text("scene.toml", "a = 1\n")
        folder.summary = {"run": "A"}
    with pytest.raises(FileExistsError):
        ResultFolder(target).open()
    assert hidden(tmp_path) == []
    with ResultFolder(target, overwrite=True) as folder:
        folder.summary = {"run": "B"}
    # the old folder went whole: no scene.toml of run A beside B's summary
    assert sorted(p.name for p in target.iterdir()) == ["summary.json"]
    assert json.loads((target / "summary.json").read_text()) == {"run": "B"}
    assert hidden(tmp_path) == []


def test_an_empty_folder_is_taken_and_a_foreign_one_never_overwritten(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with ResultFolder(tmp_path / "empty") as folder:
        folder.summary = {}
    assert is_result_folder(tmp_path / "empty")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    with pytest.raises(FileExistsError, match="not a granrs result folder"):
        ResultFolder(mine, overwrite=True).open()
    assert (mine / "thesis.tex").read_text() == "precious"
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError):
        ResultFolder(tmp_path / "file", overwrite=True).open()


def test_an_unwritable_parent_fails_before_any_work(tmp_path: Path) -> None:
    if os.geteuid() == 0:
        # root writes anywhere; a file in the way makes the parent unusable instead
        (tmp_path / "blocked").write_text("")
        parent = tmp_path / "blocked"
    else:
        parent = tmp_path / "ro"
        parent.mkdir()
        parent.chmod(0o500)
    with pytest.raises(OSError):
        ResultFolder(parent / "run").open()


def test_leftovers_of_dead_runs_are_cleaned_or_ignored(tmp_path: Path) -> None:
    pid = dead_pid()
    dead = tmp_path / f".run.partial-{host()}-{pid}-aaaa"
    dead.mkdir()
    (dead / ".energy.parquet.tmp").write_bytes(b"torn")
    resumable = tmp_path / f".run.partial-{host()}-{pid}-bbbb"
    resumable.mkdir()
    (resumable / "checkpoint.bin").write_bytes(b"state")
    elsewhere = tmp_path / f".run.partial-some-other-host-{pid}-cccc"
    elsewhere.mkdir()
    other = tmp_path / f".other.partial-{host()}-{pid}-dddd"
    other.mkdir()
    with ResultFolder(tmp_path / "run") as folder:
        # the dead partial is gone, the resumable one kept, the other host's
        # and the other target's untouched
        assert not dead.exists() and resumable.exists() and elsewhere.exists() and other.exists()
        folder.summary = {}
    # a commit supersedes what was kept for --resume
    assert not resumable.exists()
    assert elsewhere.exists() and other.exists()


def test_a_result_set_aside_by_a_killed_overwrite_is_put_back(tmp_path: Path) -> None:
    aside = tmp_path / f".run.old-{host()}-{dead_pid()}-eeee"
    aside.mkdir()
    (aside / "summary.json").write_text("{}")
    assert clean_leftovers(tmp_path, "run") == [tmp_path / "run"]
    assert (tmp_path / "run" / "summary.json").is_file() and not aside.exists()


# -- streamed tables --------------------------------------------------------


class CArray:
    """Only the Arrow PyCapsule array interface, like a batch from the core."""

    def __init__(self, batch: pa.RecordBatch) -> None:
        self._batch = batch

    def __arrow_c_array__(self, requested_schema: Any = None) -> Any:
        return self._batch.__arrow_c_array__(requested_schema)


def test_streamed_batches_become_closed_parts_then_one_table(tmp_path: Path) -> None:
    target = tmp_path / "run"
    with ResultFolder(target, metadata={"granrs_version": "x", "scene": "t_end = 1.0\n", "units": "si"}) as folder:
        writer = folder.table_writer("energy", rows_per_part=250)
        writer.write_batch(batch(0, 100))  # a RecordBatch
        writer.write_batch(pa.Table.from_batches([batch(100, 200)]))  # a Table
        writer.write_batch(CArray(batch(200, 300)))  # __arrow_c_array__
        writer.write_batch(pl.DataFrame(batch(300, 400).to_pydict()))  # __arrow_c_stream__
        parts = writer.parts()
        assert [p.name for p in parts] == ["energy.part-000001.parquet"]
        assert pq.read_table(parts[0]).num_rows == 300  # every part is a whole file
        assert writer.rows == 400
        folder.summary = {"steps": 400}
    table = pq.read_table(target / "energy.parquet")
    assert table.column("t").to_pylist() == [float(i) for i in range(400)]
    assert sorted(p.name for p in target.iterdir()) == ["energy.parquet", "summary.json"]
    meta = table_metadata(target / "energy.parquet")
    assert {k: meta[k] for k in ("granrs_version", "scene", "units")} == {
        "granrs_version": "x",
        "scene": "t_end = 1.0\n",
        "units": "si",
    }
    assert json.loads(meta["summary"]) == {"steps": 400}


def test_a_merged_table_has_bounded_row_groups(tmp_path: Path) -> None:
    with ResultFolder(tmp_path / "run") as folder:
        writer = folder.table_writer("granules", rows_per_part=50_000)
        for start in range(0, 200_000, 20_000):
            writer.write_batch(batch(start, start + 20_000))
    meta = pq.ParquetFile(tmp_path / "run" / "granules.parquet").metadata
    assert meta.num_rows == 200_000
    assert max(meta.row_group(i).num_rows for i in range(meta.num_row_groups)) <= 65_536


def test_batches_of_another_shape_are_refused(tmp_path: Path) -> None:
    with ResultFolder(tmp_path / "run") as folder:
        writer = folder.table_writer("energy")
        writer.write_batch(batch(0, 3))
        with pytest.raises(ValueError, match="columns"):
            writer.write_batch(pa.record_batch({"y": [1.0]}))
        # an int column where doubles were is cast, not refused
        writer.write_batch(pa.record_batch({"t": pa.array([3, 4], pa.int64()), "x": [6.0, 8.0]}))
    assert pq.read_table(tmp_path / "run" / "energy.parquet").column("t").to_pylist() == [0.0, 1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize("keep", [0, 30, 100, 130, 250, 300])
def test_truncate_keeps_the_first_rows(tmp_path: Path, keep: int) -> None:
    with ResultFolder(tmp_path / "run") as folder:
        writer = folder.table_writer("energy", rows_per_part=100)
        for start in range(0, 300, 50):
            writer.write_batch(batch(start, start + 50))
        writer.write_batch(batch(300, 320))  # still in memory
        writer.truncate(keep)
        assert writer.rows == keep
        writer.write_batch(batch(1000, 1010))
    t = pq.read_table(tmp_path / "run" / "energy.parquet").column("t").to_pylist()
    assert t == [float(i) for i in range(keep)] + [float(i) for i in range(1000, 1010)]


def test_a_table_without_rows_or_schema_is_not_written(tmp_path: Path) -> None:
    with ResultFolder(tmp_path / "run") as folder:
        folder.table_writer("field")
        folder.table_writer("energy", schema=pa.schema([("t", pa.float64())]))
    assert not (tmp_path / "run" / "field.parquet").exists()
    assert pq.read_table(tmp_path / "run" / "energy.parquet").num_rows == 0


# -- checkpoints and resume -------------------------------------------------

KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np, pyarrow as pa
    from granrs.folder import ResultFolder

    def batch(a, b):
        t = np.arange(a, b, dtype=np.float64)
        return pa.record_batch({"t": t, "x": t * 2.0})

    folder = ResultFolder(sys.argv[1], metadata={"scene": "t_end = 1.0\\n"}).open()
    folder.write_text("scene.toml", "t_end = 1.0\\n")
    energy = folder.table_writer("energy", rows_per_part=64)
    interface = folder.table_writer("interface", rows_per_part=64)
    for start in range(0, 1000, 10):
        energy.write_batch(batch(start, start + 10))
        if start % 20 == 0:
            interface.write_batch(batch(start, start + 10))
        if start == 290:
            folder.write_checkpoint(b"state at t = 300")
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_a_killed_run_resumes_from_its_checkpoint(tmp_path: Path) -> None:
    target = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(target)], capture_output=True, text=True)
    assert proc.returncode == -9, proc.stderr
    assert not target.exists()
    [partial] = partial_folders(target)
    assert not partial.alive and partial.has_checkpoint
    # every closed part of the killed run reads whole
    for part in partial.path.glob("*.part-*.parquet"):
        pq.read_table(part)
    # a new run of the same target does not take the resumable folder away
    clean_leftovers(tmp_path, "run")
    assert partial.path.exists()

    folder = ResultFolder.open_partial(partial.path)
    assert not partial.path.exists() and folder.resumed
    checkpoint = folder.checkpoint()
    assert checkpoint is not None and checkpoint.blob == b"state at t = 300"
    assert checkpoint.rows == {"energy": 300, "interface": 150}
    energy, interface = folder.table_writer("energy"), folder.table_writer("interface")
    assert (energy.rows, interface.rows) == (300, 150)
    for start in range(300, 1000, 10):
        energy.write_batch(batch(start, start + 10))
        if start % 20 == 0:
            interface.write_batch(batch(start, start + 10))
    folder.commit(summary={"resumed": True})
    assert sorted(p.name for p in target.iterdir()) == [
        "energy.parquet",
        "interface.parquet",
        "scene.toml",
        "summary.json",
    ]
    assert pq.read_table(target / "energy.parquet").column("t").to_pylist() == [float(i) for i in range(1000)]
    expected = [float(i) for s in range(0, 1000, 20) for i in range(s, s + 10)]
    assert pq.read_table(target / "interface.parquet").column("t").to_pylist() == expected
    assert table_metadata(target / "energy.parquet")["scene"] == "t_end = 1.0\n"
    assert hidden(tmp_path) == []


ENDLESS_WRITER = textwrap.dedent(
    """
    import sys
    import numpy as np, pyarrow as pa
    from granrs.folder import ResultFolder

    folder = ResultFolder(sys.argv[1]).open()
    writer = folder.table_writer("granules", rows_per_part=20_000)
    start = 0
    while True:
        t = np.arange(start, start + 5_000, dtype=np.float64)
        writer.write_batch(pa.record_batch({"t": t, "u": np.sin(t), "v": np.cos(t)}))
        start += 5_000
    """
)


def test_a_writer_killed_mid_part_leaves_only_whole_parts(tmp_path: Path) -> None:
    import signal
    import time

    target = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", ENDLESS_WRITER, str(target)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120.0

    def parts() -> list[Path]:
        return [p for d in partial_folders(target) for p in d.path.glob("granules.part-*.parquet")]

    while len(parts()) < 3:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        assert time.monotonic() < deadline, "the writer wrote no parts"
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not target.exists()
    rows = 0
    for part in sorted(parts()):
        rows += pq.read_table(part).num_rows  # never torn: written as .tmp, then renamed
    assert rows % 20_000 == 0 and rows >= 60_000
    # without a checkpoint a resumed folder starts its tables empty
    [partial] = partial_folders(target)
    folder = ResultFolder.open_partial(partial.path)
    assert folder.table_writer("granules").rows == 0
    assert not list(folder.work.glob(".*.tmp"))
    folder.abort()


def test_a_checkpoint_torn_between_its_two_files_is_completed(tmp_path: Path) -> None:
    folder = ResultFolder(tmp_path / "run").open()
    folder.table_writer("energy").write_batch(batch(0, 10))
    folder.write_checkpoint(b"first")
    folder.table_writer("energy").write_batch(batch(10, 20))
    folder.write_checkpoint(b"second")
    # as if killed after the blob was renamed and before its row counts were
    info = json.loads(folder.file("checkpoint.json").read_text())
    folder.file("checkpoint.json").rename(folder.file(".checkpoint.json.tmp"))
    folder.file("checkpoint.json").write_text(json.dumps({**info, "sha256": "0" * 64, "rows": {"energy": 10}}))
    checkpoint = folder.checkpoint()
    assert checkpoint is not None and checkpoint.blob == b"second" and checkpoint.rows == {"energy": 20}
    # a blob that matches neither is no checkpoint
    folder.file("checkpoint.bin").write_bytes(b"garbage")
    assert folder.checkpoint() is None
    folder.abort()
    assert hidden(tmp_path) == []


def test_a_live_partial_is_not_taken_over(tmp_path: Path) -> None:
    folder = ResultFolder(tmp_path / "run").open()
    with pytest.raises(RuntimeError, match="may still be running"):
        ResultFolder.open_partial(folder.work)
    folder.abort()


# -- reading results back ---------------------------------------------------


def test_a_written_result_reads_back_the_same(tmp_path: Path) -> None:
    res = granrs.simulate(chain_scene(granules=True), progress=False)
    out = res.write(tmp_path / "run")
    back = granrs.load(out)
    assert isinstance(back, granrs.Result) and back.path == out
    assert back._frames == {}  # nothing read yet
    assert back.scene == res.scene
    for key, value in res.summary.items():
        assert back.summary[key] == pytest.approx(value) if isinstance(value, float) else back.summary[key] == value
    assert back.summary["granrs_version"] == granrs.__version__
    for name, frame in res.tables.items():
        assert_frame_equal(back.table(name), frame)
    assert back.field is None
    lazy = back.scan("granules")
    assert isinstance(lazy, pl.LazyFrame)
    assert lazy.filter(pl.col("granule") == 0).collect().height == res.granules.filter(pl.col("granule") == 0).height
    # every table carries the run's provenance
    meta = table_metadata(out / "energy.parquet")
    assert meta["granrs_version"] == granrs.__version__ and meta["units"] == "scaled"
    assert granrs.Scene.from_toml_str(meta["scene"]) == res.scene
    assert json.loads(meta["summary"])["steps"] == res.summary["steps"]
    assert granrs.Result.read(out).summary == back.summary


def test_simulate_out_returns_the_result_load_gives(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scene = granrs.Scene(chain_scene(interface=True, granules=True))
    written: list[str] = []
    real_write_text = ResultFolder.write_text

    def spy(self: ResultFolder, name: str, text: str) -> Path:
        written.append(name)
        return real_write_text(self, name, text)

    built: list[object] = []
    real_init = granrs.Scene.__init__

    def counting_init(self: granrs.Scene, data: object) -> None:
        built.append(data)
        real_init(self, data)  # type: ignore[arg-type]

    monkeypatch.setattr(ResultFolder, "write_text", spy)
    monkeypatch.setattr(granrs.Scene, "__init__", counting_init)
    res = granrs.simulate(scene, progress=False, out=tmp_path / "run")
    monkeypatch.undo()
    # scene.toml once, and the scene neither read back nor validated again
    assert written.count("scene.toml") == 1 and built == []
    assert (tmp_path / "run" / "scene.toml").read_text(encoding="utf-8") == scene.to_toml()
    assert res._frames == {}  # tables are read from the folder when asked for
    back = granrs.load(tmp_path / "run")
    assert isinstance(res, granrs.Result) and isinstance(back, granrs.Result)
    assert res.path == back.path == (tmp_path / "run").absolute()
    assert res.scene == back.scene == scene
    assert res.summary == back.summary and res.stats == back.stats
    assert list(res.tables) == list(back.tables) == ["energy", "interface", "granules"]
    for name, frame in back.tables.items():
        assert_frame_equal(res.table(name), frame)
    assert repr(res) == repr(back)
    assert res.provenance() == back.provenance()


def test_reading_what_is_not_a_result(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="summary.json"):
        granrs.load(tmp_path)


def test_a_sweep_folder_loads_as_one_object(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    scene = chain_scene()
    scene["t_end"] = 20.0
    table = granrs.sweep(scene, {"chains.0.mass_ratio": [0.3, 0.6, -1.0]}, out=out, tables=True)
    res = granrs.load(out)
    assert isinstance(res, SweepResult)
    assert res.keys == ["chains.0.mass_ratio"] and len(res) == 3
    assert res.finished == [0, 1]
    assert_frame_equal(res.table.drop("wall_seconds"), table.drop("wall_seconds"))
    assert res.scene == granrs.Scene(scene)
    assert res.info["values"] == {"chains.0.mass_ratio": [0.3, 0.6, -1.0]}
    point = res[1]
    assert isinstance(point, granrs.Result) and point.scene == granrs.Scene(scene).with_values(
        {"chains.0.mass_ratio": 0.6}
    )
    assert set(res.results()) == {0, 1}
    with pytest.raises(KeyError):
        res[2]
    energy = res.tables("energy")
    assert energy["point"].unique().sort().to_list() == [0, 1]
    with pytest.raises(ValueError, match="sweep folder"):
        granrs.Result.read(out)
    # a killed sweep has no summary.parquet yet: its finished chunks are read
    (out / "summary.parquet").unlink()
    assert granrs.load(out).table.filter(pl.col("error").is_null())["point"].to_list() == [0, 1]
